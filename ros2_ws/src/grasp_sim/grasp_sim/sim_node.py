"""``sim_node``: the PyBullet Franka Panda environment behind the grasp ROS interface.

The node holds no task logic: it wires a :class:`grasp_sim.env.GoalEnvCore` to the topics and
services of :mod:`grasp_sim.interface`. In lockstep mode each ``ArmCommand`` advances the
environment by one control step and is answered by one ``GoalObservation`` carrying the
command's ``seq``. Bad commands are answered with ``STATUS_REJECTED`` and counted; the node keeps
serving.
"""

from __future__ import annotations

import math
import signal
import sys
import time

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from grasp_msgs.msg import ArmCommand, EpisodeSummary, GoalObservation
from grasp_msgs.srv import GetTaskSpec, Reset
from grasp_sim import interface
from grasp_sim.env import GoalEnvCore, InvalidActionError
from grasp_sim.params import load_defaults

PACKAGE = "grasp_sim"


class SimNode(Node):
    """Serves one goal-conditioned environment over ROS 2."""

    def __init__(self) -> None:
        super().__init__("sim")
        defaults = load_defaults(PACKAGE, "sim.yaml")
        self.declare_parameter(
            "task", defaults["task"], ParameterDescriptor(description="reach", read_only=True)
        )
        self.declare_parameter(
            "reward_type",
            defaults["reward_type"],
            ParameterDescriptor(description="sparse | dense", read_only=True),
        )
        self.declare_parameter(
            "seed",
            defaults["seed"],
            ParameterDescriptor(description="seed of the first episode when none is requested"),
        )
        self.declare_parameter(
            "frame_id",
            defaults["frame_id"],
            ParameterDescriptor(description="frame of positions in observations (REP-103)"),
        )
        task = self.get_parameter("task").value
        reward_type = self.get_parameter("reward_type").value
        self._frame_id = self.get_parameter("frame_id").value

        self._env = GoalEnvCore(task=task, reward_type=reward_type)
        self._spec = interface.spec_to_msg(self._env.spec)
        self._last_obs = self._env.reset(seed=int(self.get_parameter("seed").value))
        self._episode = 0
        self._episode_seed = int(self.get_parameter("seed").value)
        self._episode_return = 0.0
        self._episode_start = time.monotonic()
        self._episode_over = False
        self._last_seq = 0
        self.commands_received = 0
        self.commands_rejected = 0

        self._obs_pub = self.create_publisher(
            GoalObservation, interface.OBSERVATION_TOPIC, interface.CONTROL_QOS
        )
        self._joint_pub = self.create_publisher(
            JointState, interface.JOINT_STATES_TOPIC, interface.STATE_QOS
        )
        self._episode_pub = self.create_publisher(
            EpisodeSummary, interface.EPISODE_TOPIC, interface.STATE_QOS
        )
        self.create_subscription(
            ArmCommand, interface.COMMAND_TOPIC, self._on_command, interface.CONTROL_QOS
        )
        self.create_service(Reset, interface.RESET_SERVICE, self._on_reset)
        self.create_service(GetTaskSpec, interface.TASK_SPEC_SERVICE, self._on_task_spec)
        spec = self._env.spec
        self.get_logger().info(
            f"serving task '{spec.task}' ({spec.reward_type} reward, observation "
            f"{spec.observation_dim}, goal {spec.goal_dim}, action {spec.action_dim}) in lockstep"
        )

    # -- services -------------------------------------------------------------------------------

    def _on_task_spec(self, request: GetTaskSpec.Request, response: GetTaskSpec.Response):
        response.spec = self._spec
        return response

    def _on_reset(self, request: Reset.Request, response: Reset.Response):
        seed = None if request.seed < 0 else int(request.seed)
        if not self._episode_over and self._env.step_count > 0:
            self._publish_episode_summary(status="reset before the step limit")
        self._last_obs = self._env.reset(seed=seed)
        self._episode += 1
        self._episode_seed = -1 if seed is None else seed
        self._episode_return = 0.0
        self._episode_start = time.monotonic()
        self._episode_over = False
        # A new episode starts a new command stream: a restarted learner counts from 1 again.
        self._last_seq = 0
        response.success = True
        response.observation = self._make_observation(0, 0.0, False, False)
        self._publish_joint_states(response.observation.header.stamp)
        return response

    # -- commands -------------------------------------------------------------------------------

    def _on_command(self, msg: ArmCommand) -> None:
        self.commands_received += 1
        problem = self._check_command(msg)
        if problem is None:
            action = np.frombuffer(msg.values, dtype=np.float64)
            try:
                obs, reward, terminated, truncated, info = self._env.step(action)
            except InvalidActionError as error:
                problem = str(error)
        if problem is not None:
            self.commands_rejected += 1
            self.get_logger().error(
                f"rejected command seq={msg.seq}: {problem} "
                f"({self.commands_rejected} rejected so far)"
            )
            reply = self._make_observation(msg.seq, 0.0, False, self._episode_over)
            reply.status = GoalObservation.STATUS_REJECTED
            reply.status_message = problem
            self._obs_pub.publish(reply)
            return

        self._last_seq = msg.seq
        self._last_obs = obs
        self._episode_return += reward
        reply = self._make_observation(msg.seq, reward, terminated, truncated)
        reply.is_success = bool(info["is_success"])
        physics_error = info.get("physics_error")
        if physics_error:
            reply.status = GoalObservation.STATUS_PHYSICS_ERROR
            reply.status_message = str(physics_error)
            self.get_logger().error(f"episode {self._episode} ended: {physics_error}")
        self._obs_pub.publish(reply)
        self._publish_joint_states(reply.header.stamp)
        if terminated or truncated:
            self._episode_over = True
            self._publish_episode_summary(
                status=str(physics_error or ""), is_success=reply.is_success
            )

    def _check_command(self, msg: ArmCommand) -> str | None:
        """Say what is wrong with a command, or ``None`` when it can be stepped."""
        if msg.mode != ArmCommand.MODE_CARTESIAN_DELTA:
            return f"unsupported control mode {msg.mode}"
        if len(msg.values) != self._spec.action_dim:
            return f"expected {self._spec.action_dim} values, got {len(msg.values)}"
        if not all(math.isfinite(v) for v in msg.values):
            return "values must be finite (got NaN or inf)"
        if msg.seq <= self._last_seq:
            return f"seq {msg.seq} is not after the last accepted seq {self._last_seq}"
        if self._episode_over:
            return "the episode is over; call reset first"
        return None

    # -- messages -------------------------------------------------------------------------------

    def _make_observation(
        self, seq: int, reward: float, terminated: bool, truncated: bool
    ) -> GoalObservation:
        msg = GoalObservation()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self._frame_id
        msg.episode = self._episode
        msg.step = self._env.step_count
        msg.command_seq = seq
        interface.fill_observation(msg, self._last_obs)
        msg.reward = float(reward)
        msg.terminated = terminated
        msg.truncated = truncated
        msg.status = GoalObservation.STATUS_OK
        return msg

    def _publish_joint_states(self, stamp) -> None:
        names, positions, velocities, efforts = self._env.joint_state()
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = list(names)
        msg.position = interface.to_float_array(positions)
        msg.velocity = interface.to_float_array(velocities)
        msg.effort = interface.to_float_array(efforts)
        self._joint_pub.publish(msg)

    def _publish_episode_summary(self, status: str, is_success: bool = False) -> None:
        msg = EpisodeSummary()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.episode = self._episode
        msg.steps = self._env.step_count
        msg.episode_return = self._episode_return
        msg.is_success = is_success
        msg.seed = self._episode_seed
        msg.duration = time.monotonic() - self._episode_start
        msg.status = status
        self._episode_pub.publish(msg)

    def destroy_node(self) -> None:
        self._env.close()
        super().destroy_node()


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args: list[str] | None = None) -> int:
    # Ctrl-C raises KeyboardInterrupt instead of shutting the context down under our feet, so the
    # node can still log how it stopped.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # Ctrl-C and `docker stop` both stop cleanly, even when started from a shell that ignores
    # SIGINT for background jobs.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    try:
        node = SimNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # Wake up now and then so that Python sees Ctrl-C (a wait with no timeout would hold it).
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:  # bad parameters: say so in one line
        print(f"sim_node: {error}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.get_logger().info(
                f"stopping: {node.commands_received} commands, {node.commands_rejected} rejected"
            )
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
