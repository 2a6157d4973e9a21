"""The ROS contract between a grasp environment (simulator or robot driver) and a learner.

One source of truth for topic and service names, their QoS, and the conversions between
``grasp_msgs`` messages and numpy arrays. Both nodes import it; neither spells a topic name or a
message layout anywhere else. Names are relative, so a node started under a namespace (one
namespace per environment) serves ``/<ns>/command``, ``/<ns>/observation`` and so on.
"""

from __future__ import annotations

import array
from dataclasses import dataclass

import numpy as np
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from grasp_msgs.msg import GoalObservation
from grasp_msgs.msg import TaskSpec as TaskSpecMsg
from grasp_sim.spec import TaskSpec

COMMAND_TOPIC = "command"
OBSERVATION_TOPIC = "observation"
JOINT_STATES_TOPIC = "joint_states"
EPISODE_TOPIC = "episode"
TACTILE_TOPIC = "tactile"
OBJECT_POSE_TOPIC = "object_pose"
GOAL_POSE_TOPIC = "goal_pose"
RGB_IMAGE_TOPIC = "camera/color/image_raw"
RGB_INFO_TOPIC = "camera/color/camera_info"
DEPTH_IMAGE_TOPIC = "camera/depth/image_raw"
DEPTH_INFO_TOPIC = "camera/depth/camera_info"
RESET_SERVICE = "reset"
TASK_SPEC_SERVICE = "get_task_spec"
GRIPPER_MOVE_ACTION = "gripper/move"
GRIPPER_GRASP_ACTION = "gripper/grasp"
# Published by the learner, in its own namespace: episode starts and ends (grasp_msgs/EpisodeEvent)
# and the run's manifest as JSON (std_msgs/String), for recorders.
EPISODE_EVENT_TOPIC = "episode_events"
RUN_MANIFEST_TOPIC = "run_manifest"

# Lockstep control: every command must arrive and be answered, in order. KEEP_LAST with a depth
# well above the number of commands in flight (one per environment) never drops one.
CONTROL_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=16,
)
# Joint states, poses, tactile and episode summaries: the ROS default (reliable, depth 10), as
# robot_state_publisher and rosbag2 expect.
STATE_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
)

# Camera images: sensor-data QoS (best effort, shallow), like camera drivers: a late frame is
# worth less than the next one.
SENSOR_QOS = qos_profile_sensor_data

# Episode events: few, and a recorder must see every one of them to cut episodes correctly.
EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
)
# The run manifest: latched, so a recorder started after the learner still receives it.
MANIFEST_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)


def to_float_array(values: np.ndarray) -> array.array:
    """Pack a numpy vector for a ``float64[]`` field (rclpy takes ``array('d')`` without copying
    element by element).
    """
    packed = array.array("d")
    packed.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return packed


def from_float_array(values: array.array) -> np.ndarray:
    """View a ``float64[]`` field as a numpy vector (a copy, so the message can be reused)."""
    return np.frombuffer(values, dtype=np.float64).copy()


@dataclass(frozen=True)
class ObservationArrays:
    """The goal-env part of a ``GoalObservation`` as numpy arrays."""

    observation: np.ndarray
    achieved_goal: np.ndarray
    desired_goal: np.ndarray

    @classmethod
    def from_msg(cls, msg: GoalObservation) -> ObservationArrays:
        return cls(
            observation=from_float_array(msg.observation),
            achieved_goal=from_float_array(msg.achieved_goal),
            desired_goal=from_float_array(msg.desired_goal),
        )

    def as_dict(self) -> dict[str, np.ndarray]:
        return {
            "observation": self.observation,
            "achieved_goal": self.achieved_goal,
            "desired_goal": self.desired_goal,
        }


def fill_observation(msg: GoalObservation, obs: dict[str, np.ndarray]) -> GoalObservation:
    """Write a goal-env observation dict into ``msg`` and return it."""
    msg.observation = to_float_array(obs["observation"])
    msg.achieved_goal = to_float_array(obs["achieved_goal"])
    msg.desired_goal = to_float_array(obs["desired_goal"])
    return msg


def spec_to_msg(spec, layout: list[tuple[str, int, int, str]] = ()) -> TaskSpecMsg:
    """Convert a ``grasp_sim.spec.TaskSpec`` and its observation layout into a message."""
    return TaskSpecMsg(
        control_mode=spec.control_mode,
        observation_names=[name for name, _, _, _ in layout],
        observation_starts=[start for _, start, _, _ in layout],
        observation_stops=[stop for _, _, stop, _ in layout],
        observation_units=[unit for _, _, _, unit in layout],
        task=spec.task,
        reward_type=spec.reward_type,
        observation_dim=spec.observation_dim,
        goal_dim=spec.goal_dim,
        action_dim=spec.action_dim,
        action_low=float(spec.action_low),
        action_high=float(spec.action_high),
        distance_threshold=float(spec.distance_threshold),
        max_episode_steps=spec.max_episode_steps,
        control_dt=float(spec.control_dt),
    )


def spec_from_msg(msg: TaskSpecMsg):
    """Convert a ``TaskSpec`` message back into a ``grasp_sim.spec.TaskSpec``."""
    return TaskSpec(
        control_mode=msg.control_mode,
        task=msg.task,
        reward_type=msg.reward_type,
        observation_dim=msg.observation_dim,
        goal_dim=msg.goal_dim,
        action_dim=msg.action_dim,
        action_low=msg.action_low,
        action_high=msg.action_high,
        distance_threshold=msg.distance_threshold,
        max_episode_steps=msg.max_episode_steps,
        control_dt=msg.control_dt,
    )
