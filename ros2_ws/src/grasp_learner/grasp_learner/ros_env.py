"""The learner's side of the grasp ROS interface: N remote environments as one vectorised env.

:class:`RosVecEnv` implements :class:`grasp_learner.vec_env.VecGoalEnv` over DDS. Each
environment is a sim node (or robot driver) under its own namespace. A step publishes one
``ArmCommand`` to every environment, then spins until each has answered with the
``GoalObservation`` that echoes the command's ``seq``, so all environments advance in lockstep
and their observations reach the policy as one batch. An environment that stops answering
raises :class:`EnvUnavailableError` after a timeout instead of hanging, or, with a
``recover_timeout``, costs one episode: its episode is marked failed (:attr:`RosVecEnv.failed`,
for the caller to drop) while the others step on, and the next reset waits for it to come back
under its namespace (restarted, or answering again after a hang) before resetting it. An
environment that ends its episode early (a physics failure: ``terminated`` or ``truncated``
before the step limit) is not stepped again until the next reset and repeats its last answer,
as :class:`grasp_learner.vec_env.InProcessVecEnv` does.

Each environment serves one controller at a time (:mod:`grasp_env_server.session`): the first
reset opens a session, every command carries its token, and :meth:`RosVecEnv.close` ends it. An
environment that serves another learner refuses the reset as busy (:class:`EnvBusyError`).

With ``object_source="camera"`` the object's state in every batch is what a perception node in
each environment's namespace estimated from the camera frame of the same step (its
``object_estimate``, stamped as the observation is), never the environment's ground truth
(:mod:`grasp_learner.object_source`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python

from grasp_interface import contract, messages
from grasp_interface.rewards import DAMAGED
from grasp_interface.spec import TaskSpec
from grasp_learner.object_source import CameraObjectSource, Estimates, validate_object_source
from grasp_learner.vec_env import reset_lists
from grasp_msgs.msg import ArmCommand, GoalObservation, ObjectEstimate
from grasp_msgs.srv import GetTaskSpec, Reset
from grasp_runtime.lockstep import SubscriptionWaiter
from grasp_runtime.process import raise_pending_interrupt

# How often a blocked wait checks whether the environment's node is still there.
_LIVENESS_PERIOD = 0.5
# Estimates kept per environment while their observations are awaited (a few steps' worth).
_ESTIMATES_KEPT = 64


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class EnvUnavailableError(RuntimeError):
    """An environment did not answer (its node died, or was never started)."""


class EnvProtocolError(RuntimeError):
    """An environment refused a command or a reset."""


class EnvBusyError(EnvProtocolError):
    """An environment serves another controller's session."""


@dataclass
class _Remote:
    """One environment: its endpoints and the latest answer received from it."""

    namespace: str
    command_pub: object
    observation_sub: object
    reset_client: object
    spec_client: object
    answer: GoalObservation | None = None
    expected_seq: int = 0
    seq: int = 0
    session: int = 0
    episode: int = -1
    """The environment's number of the current episode (its reset's answer says it); an answer
    of another episode (a hung node's late reply) is not this episode's."""
    failed: str = ""
    """Why the current episode was lost; empty while the environment answers."""
    over: bool = False
    """The environment ended the current episode (its step limit, or early: a physics failure);
    it is not stepped again until the next reset."""
    last: GoalObservation | None = None
    """The latest answer, which stands in for a failed environment's until its next reset."""
    expert_pub: object = None
    """Publisher of the expert's labels (a demonstrator's only, see :class:`RosVecEnv`)."""
    estimate_sub: object = None
    """Subscription to the perception node's estimates (``object_source="camera"`` only)."""
    estimates: dict | None = None
    """The latest estimates by their frame's stamp (ns)."""


def _on_estimate(remote: _Remote, msg: ObjectEstimate) -> None:
    remote.estimates[_stamp_ns(msg.header)] = msg
    while len(remote.estimates) > _ESTIMATES_KEPT:
        del remote.estimates[next(iter(remote.estimates))]


def _json_value(value):
    """A parameter's value as JSON holds it (array parameters arrive as array.array)."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return [item[0] if isinstance(item, bytes) else item for item in value]


def _on_observation(remote: _Remote, msg: GoalObservation) -> None:
    if msg.command_seq == remote.expected_seq and msg.episode == remote.episode:
        remote.answer = msg


class RosVecEnv:
    """Drives ``len(namespaces)`` environments in lockstep through one ROS node.

    Args:
        node: The learner's node; this class spins it (with a private executor) while waiting.
        namespaces: One namespace per environment ("" for the node's own namespace).
        connect_timeout: Seconds to wait for every environment's services at start-up.
        step_timeout: Seconds to wait for an answer before declaring an environment dead.
        poll: Seconds to poll for an answer before sleeping (see ``grasp_runtime.lockstep``).
        recover_timeout: Seconds a reset waits for a failed environment to come back; 0 makes
            a failure end the run (:class:`EnvUnavailableError`) instead.
        expert_labels: A demonstrator's: every :meth:`step` also takes the expert's own actions
            and publishes each beside its command on the environment's ``expert_command`` topic
            (same ``seq``), for a recorder to keep (DART: the command carries injected noise,
            the label what the expert meant).
        object_source: ``"ground_truth"`` (the environment's observation as it comes) or
            ``"camera"`` (the object's fields from each environment's perception node; see the
            module docstring).
        estimate_timeout: Seconds to wait for a step's estimate once its observation arrived;
            a frame without one counts as not seeing the object (:attr:`estimates_missing`).

    Raises:
        ValueError: If ``object_source`` is unknown, or the task's observation has object
            fields the camera cannot stand for.
    """

    def __init__(
        self,
        node: Node,
        namespaces: list[str],
        connect_timeout: float = 30.0,
        step_timeout: float = 10.0,
        poll: float = 0.002,
        recover_timeout: float = 0.0,
        expert_labels: bool = False,
        object_source: str = "ground_truth",
        estimate_timeout: float = 1.0,
    ) -> None:
        if not namespaces:
            raise ValueError("at least one environment namespace is needed")
        self.object_source = validate_object_source(object_source)
        self._estimate_timeout = float(estimate_timeout)
        self.estimates_missing = 0
        """Frames whose estimate did not arrive within ``estimate_timeout`` (camera only)."""
        self._node = node
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)
        self._step_timeout = step_timeout
        self._poll = poll
        self._recover_timeout = recover_timeout
        self._expert_labels = expert_labels
        self.failures = 0
        """Environment failures so far (each cost the episode it happened in)."""
        self.physics_failures = 0
        """Episodes an environment ended early with a physics failure (an object thrown out of
        the workspace, a non-finite state)."""
        self._remotes = [self._connect_endpoints(ns) for ns in namespaces]
        self.num_envs = len(self._remotes)
        self.commands_sent = 0
        self.observations_received = 0
        self._wait_for_services(connect_timeout)
        self.spec = self._fetch_spec()
        self._camera: CameraObjectSource | None = None
        if self.object_source == "camera":
            self._camera = CameraObjectSource(self.spec, self.layout, self.num_envs)
        self._waiter = SubscriptionWaiter(
            node.context, [remote.observation_sub for remote in self._remotes]
        )

    # -- set-up ---------------------------------------------------------------------------------

    def _connect_endpoints(self, namespace: str) -> _Remote:
        node = self._node
        remote = _Remote(
            namespace=namespace,
            command_pub=contract.create_publisher(node, contract.COMMAND, namespace),
            observation_sub=None,
            reset_client=self._client(contract.RESET, namespace),
            spec_client=self._client(contract.TASK_SPEC, namespace),
        )
        if self._expert_labels:
            remote.expert_pub = contract.create_publisher(node, contract.EXPERT_COMMAND, namespace)
        remote.observation_sub = contract.create_subscription(
            node,
            contract.OBSERVATION,
            lambda msg, remote=remote: _on_observation(remote, msg),
            namespace,
        )
        if self.object_source == "camera":
            remote.estimates = {}
            remote.estimate_sub = contract.create_subscription(
                node,
                contract.OBJECT_ESTIMATE,
                lambda msg, remote=remote: _on_estimate(remote, msg),
                namespace,
            )
        return remote

    def _client(self, service: contract.Endpoint, namespace: str):
        return self._node.create_client(
            service.type, contract.join_namespace(namespace, service.name)
        )

    def _describe(self, remote: _Remote) -> str:
        name = remote.namespace or self._node.get_namespace()
        return f"environment '{name}' (ROS_DOMAIN_ID and namespace must match its sim node)"

    def _spin(self, timeout: float) -> None:
        """Serve the node's callbacks for up to ``timeout`` seconds, in a loop that waits on the
        environments: a stop signal not handled yet (see grasp_runtime.process) is raised here.
        """
        raise_pending_interrupt()
        self._executor.spin_once(timeout_sec=timeout)

    def _wait_for_services(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        for remote in self._remotes:
            for client in (remote.reset_client, remote.spec_client):
                while not client.service_is_ready():
                    if time.monotonic() > deadline:
                        raise EnvUnavailableError(
                            f"no answer from {self._describe(remote)}: service "
                            f"'{client.srv_name}' not available after {timeout:.0f} s"
                        )
                    self._spin(0.05)
        # Services are up; make sure the command and observation topics are matched too, so
        # that the first command is not published before the sim subscribes to it.
        for remote in self._remotes:
            while (
                remote.command_pub.get_subscription_count() == 0
                or remote.observation_sub.get_publisher_count() == 0
            ):
                if time.monotonic() > deadline:
                    raise EnvUnavailableError(
                        f"{self._describe(remote)}: command/observation topics not matched "
                        f"after {timeout:.0f} s"
                    )
                self._spin(0.05)
            estimates = remote.estimate_sub
            while estimates is not None and estimates.get_publisher_count() == 0:
                if time.monotonic() > deadline:
                    raise EnvUnavailableError(
                        f"{self._describe(remote)}: object_source camera, but no perception node "
                        f"publishes '{estimates.topic_name}' after {timeout:.0f} s "
                        "(ros2 run grasp_perception perception_node, in the namespace, beside a "
                        "sim node with a camera: -p camera_rate:=25.0)"
                    )
                self._spin(0.05)

    def _wait_future(self, remote: _Remote, client, future):
        """Spin until a service call completes, or fail after the step timeout."""
        deadline = time.monotonic() + self._step_timeout
        while not future.done():
            if time.monotonic() > deadline:
                client.remove_pending_request(future)
                raise EnvUnavailableError(
                    f"{self._describe(remote)} did not answer '{client.srv_name}' within "
                    f"{self._step_timeout:.0f} s"
                )
            self._spin(0.05)
        return future.result()

    def _fetch_spec(self) -> TaskSpec:
        replies = [
            self._wait_future(r, r.spec_client, r.spec_client.call_async(GetTaskSpec.Request()))
            for r in self._remotes
        ]
        specs = [messages.spec_from_msg(reply.spec) for reply in replies]
        if any(spec != specs[0] for spec in specs[1:]):
            raise EnvProtocolError(f"the environments serve different tasks: {specs}")
        try:
            self.layout = messages.layout_from_msg(replies[0].spec)
        except ValueError as error:
            raise EnvProtocolError(f"a malformed observation layout: {error}") from None
        return specs[0]

    def environment_parameters(self) -> list[dict]:
        """Each environment's node and its ROS parameters, for a run's manifest.

        The environments' settings (a sim node's task options, a driver's limits) are not
        the learner's, yet they change what a run learns; a run's files name them through this.
        The node is the one serving the environment's task-spec service; every rclpy or rclcpp
        node answers parameter queries. An environment whose node cannot be found or does not
        answer within the step timeout is listed with ``parameters`` None and the reason.
        """
        return [self._parameters_of(remote) for remote in self._remotes]

    def _parameters_of(self, remote: _Remote) -> dict:
        entry = {"namespace": remote.namespace, "node": None, "parameters": None}
        service = self._node.resolve_service_name(remote.spec_client.srv_name)
        # Which node owns an endpoint reaches the graph apart from the endpoint itself (rmw's
        # discovery-info topic), so a service already answering may have no owner yet.
        deadline = time.monotonic() + self._step_timeout
        while not (owners := self._service_owners(service)) and time.monotonic() < deadline:
            self._spin(0.05)
        if len(owners) != 1:
            entry["error"] = f"{len(owners)} nodes serve '{service}'"
            return entry
        name, namespace = owners[0]
        node_name = namespace.rstrip("/") + "/" + name
        entry["node"] = node_name
        listing = self._node.create_client(ListParameters, f"{node_name}/list_parameters")
        getting = self._node.create_client(GetParameters, f"{node_name}/get_parameters")
        try:
            while not (listing.service_is_ready() and getting.service_is_ready()):
                if time.monotonic() > deadline:
                    entry["error"] = f"'{node_name}' serves no parameter services"
                    return entry
                self._spin(0.05)
            names = self._wait_future(
                remote, listing, listing.call_async(ListParameters.Request())
            ).result.names
            values = self._wait_future(
                remote, getting, getting.call_async(GetParameters.Request(names=names))
            ).values
        except EnvUnavailableError as error:
            entry["error"] = str(error)
            return entry
        finally:
            self._node.destroy_client(listing)
            self._node.destroy_client(getting)
        entry["parameters"] = {
            key: _json_value(parameter_value_to_python(value))
            for key, value in sorted(zip(names, values, strict=True))
        }
        return entry

    def _service_owners(self, service: str) -> list[tuple[str, str]]:
        """The (name, namespace) of every node the graph shows serving ``service``."""
        return [
            (name, namespace)
            for name, namespace in self._node.get_node_names_and_namespaces()
            if any(
                served == service
                for served, _ in self._node.get_service_names_and_types_by_node(name, namespace)
            )
        ]

    # -- VecGoalEnv -----------------------------------------------------------------------------

    def reset(
        self,
        seeds: list[int | None] | None = None,
        starts: list[str] | None = None,
    ) -> dict[str, np.ndarray]:
        """Start a new episode in every environment and return the batched first observation.

        A failed environment is waited for first (up to the recover timeout), then reset with
        the others.

        Args:
            seeds: One seed per environment, or None for unseeded resets.
            starts: One start per environment, sent as ``Reset.start`` unchanged
                (:data:`grasp_interface.backend.STARTS`). None starts all neutral.

        Raises:
            ValueError: If a list's length is not ``num_envs``, or a start is unknown.
            EnvProtocolError: If an environment refuses the reset (e.g. a start its task does
                not serve), with its message.
            EnvUnavailableError: If an environment does not answer (or come back in time).
        """
        seeds, starts = reset_lists(self.num_envs, seeds, starts)
        deadline = time.monotonic() + self._recover_timeout
        while True:
            for remote in self._remotes:
                if remote.failed:
                    self._wait_until_back(remote, deadline)
            try:
                answers = self._reset_all(seeds, starts)
                break
            except EnvUnavailableError as error:
                if not self._recover_timeout or time.monotonic() > deadline:
                    raise
                self._node.get_logger().warning(f"{error}; waiting for it")
        for remote, answer in zip(self._remotes, answers, strict=True):
            if remote.failed:
                self._node.get_logger().info(f"{self._describe(remote)} is back")
                remote.failed = ""
            remote.over = False
            remote.last = answer
        batch = self._batch(answers)
        if self._camera is not None:
            batch = self._camera.reset(batch, self._estimates(answers))
        return batch

    def _reset_all(self, seeds: list, starts: list[str]) -> list[GoalObservation]:
        futures = []
        for remote, seed, start in zip(self._remotes, seeds, starts, strict=True):
            request = Reset.Request(
                seed=-1 if seed is None else int(seed),
                start=start,
                session=remote.session,
                client=self._node.get_fully_qualified_name(),
            )
            futures.append((remote, remote.reset_client.call_async(request)))
        answers = []
        for remote, future in futures:
            try:
                response = self._wait_future(remote, remote.reset_client, future)
            except EnvUnavailableError as error:
                remote.failed = remote.failed or str(error)
                raise
            if not response.success:
                error = EnvBusyError if response.message.startswith("busy") else EnvProtocolError
                raise error(f"{self._describe(remote)} refused reset: {response.message}")
            # A restarted environment (or a lapsed session) hands out a new token.
            remote.session = int(response.session)
            remote.episode = int(response.observation.episode)
            remote.seq = 0
            answers.append(response.observation)
        return answers

    def _wait_until_back(self, remote: _Remote, deadline: float) -> None:
        """Spins until a failed environment's endpoints are matched again (its node restarted,
        or the old one still announced), or raises once ``deadline`` has passed.
        """
        client = remote.reset_client
        while not (
            client.service_is_ready()
            and remote.command_pub.get_subscription_count() > 0
            and remote.observation_sub.get_publisher_count() > 0
        ):
            if time.monotonic() > deadline:
                raise EnvUnavailableError(
                    f"{self._describe(remote)} did not come back within "
                    f"{self._recover_timeout:.0f} s ({remote.failed})"
                )
            self._spin(0.1)

    @property
    def episodes(self) -> np.ndarray:
        """(num_envs,) int: each environment's number of its current episode, as its last reset
        answered (the ``episode`` of its ``EpisodeSummary`` once the episode ends).
        """
        return np.array([remote.episode for remote in self._remotes], dtype=np.int64)

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Serves the node's other callbacks (its own subscriptions) until ``condition()`` holds
        or ``timeout`` seconds have passed; says whether it holds.
        """
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self._spin(0.02)
        return True

    @property
    def failed(self) -> np.ndarray:
        """(num_envs,) bool: the environments whose current episode was lost (they stopped
        answering); cleared by the next reset.
        """
        return np.array([bool(remote.failed) for remote in self._remotes])

    def step(
        self, actions: np.ndarray, expert_actions: np.ndarray | None = None
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """Send one command to every environment and wait for all of their observations.

        ``expert_actions`` (with ``expert_labels`` only, and then required): the expert's own
        action for each command, published on ``expert_command`` just before it.
        """
        actions = np.asarray(actions, dtype=np.float64)
        shape = (self.num_envs, self.spec.action_dim)
        if actions.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got {actions.shape}")
        if self._expert_labels != (expert_actions is not None):
            raise ValueError(
                "expert_actions go with expert_labels=True, and only there"
                if expert_actions is not None
                else "this environment publishes expert labels: step needs expert_actions"
            )
        labels = None if expert_actions is None else np.asarray(expert_actions, np.float64)
        if labels is not None and labels.shape != shape:
            raise ValueError(f"expert_actions must have shape {shape}, got {labels.shape}")
        for index, (remote, action) in enumerate(zip(self._remotes, actions, strict=False)):
            if remote.failed or remote.over:
                continue
            remote.seq += 1
            remote.expected_seq = remote.seq
            remote.answer = None
            command = ArmCommand(
                session=remote.session,
                episode=remote.episode,
                seq=remote.seq,
                mode=ArmCommand.MODE_ACTION,
            )
            command.header.stamp = self._node.get_clock().now().to_msg()
            command.values = messages.to_float_array(action)
            if labels is not None:
                label = ArmCommand(
                    header=command.header,
                    session=command.session,
                    episode=command.episode,
                    seq=command.seq,
                    mode=command.mode,
                    values=messages.to_float_array(labels[index]),
                )
                remote.expert_pub.publish(label)
            remote.command_pub.publish(command)
        answers = []
        for remote in self._remotes:
            if not (remote.failed or remote.over):
                self.commands_sent += 1
                try:
                    remote.last = self._await_answer(remote)
                    self.observations_received += 1
                    self._note_end(remote)
                except EnvUnavailableError as error:
                    if not self._recover_timeout:
                        raise
                    self._fail(remote, str(error))
            answers.append(remote.last)
        rewards = np.array([a.reward for a in answers], dtype=np.float64)
        successes = np.array([a.is_success for a in answers], dtype=bool)
        batch = self._batch(answers)
        if self._camera is not None:
            batch = self._camera.step(batch, self._estimates(answers))
        return batch, rewards, successes

    def estimates_summary(self) -> str:
        """``"; N of M frames saw the object, K estimates missing"`` with the camera source,
        else empty: for the log line that ends a run.
        """
        if self._camera is None:
            return ""
        return (
            f"; {self._camera.frames_seen} of {self._camera.frames} frames saw the object, "
            f"{self.estimates_missing} estimate(s) missing"
        )

    def _estimates(self, answers: list[GoalObservation]) -> Estimates:
        """Each answer's estimate (the one stamped as it is), waited for up to the estimate
        timeout; one that does not come is "not seen".
        """
        stamps = [_stamp_ns(answer.header) for answer in answers]
        deadline = time.monotonic() + self._estimate_timeout
        while not all(
            stamp in remote.estimates or remote.failed
            for remote, stamp in zip(self._remotes, stamps, strict=True)
        ):
            if time.monotonic() > deadline:
                break
            self._spin(0.002)
        seen = np.zeros(self.num_envs, dtype=bool)
        held = np.zeros(self.num_envs, dtype=bool)
        position = np.full((self.num_envs, 3), np.nan)
        for index, (remote, stamp) in enumerate(zip(self._remotes, stamps, strict=True)):
            estimate = remote.estimates.get(stamp)
            if estimate is None:
                self.estimates_missing += 1
                self._node.get_logger().warning(
                    f"{self._describe(remote)}: no object estimate for the frame of its step "
                    f"{answers[index].step} within {self._estimate_timeout:.1f} s: taken as not "
                    "seen",
                    throttle_duration_sec=5.0,
                )
                continue
            seen[index] = bool(estimate.seen)
            held[index] = "hand" in estimate.source  # placed by the closed hand: it is held
            p = estimate.position
            position[index] = (p.x, p.y, p.z)
        return Estimates(seen, position, held)

    def _note_end(self, remote: _Remote) -> None:
        """Marks an environment whose answer ended its episode; says why when it ended early."""
        answer = remote.last
        if not (answer.terminated or answer.truncated):
            return
        remote.over = True
        if answer.status == GoalObservation.STATUS_PHYSICS_ERROR:
            self.physics_failures += 1
            self._node.get_logger().warning(
                f"{self._describe(remote)} ended episode {answer.episode}: "
                f"{answer.status_message}; its last observation stands for the remaining steps "
                "until the next reset"
            )

    def _fail(self, remote: _Remote, reason: str) -> None:
        """Gives up the current episode of one environment; the others step on."""
        remote.failed = reason
        self.failures += 1
        self._node.get_logger().error(
            f"{reason}: its episode is dropped, the other environments go on, and the next reset "
            f"waits up to {self._recover_timeout:.0f} s for it to come back"
        )

    def _await_answer(self, remote: _Remote) -> GoalObservation:
        start = time.monotonic()
        next_liveness = start + _LIVENESS_PERIOD
        while remote.answer is None:
            ready, _ = self._waiter.wait(timeout_s=0.05, poll_s=self._poll)
            for index in ready:
                msg = self._waiter.take(index)
                if msg is not None:
                    _on_observation(self._remotes[index], msg)
            now = time.monotonic()
            if remote.answer is not None:
                break
            if now > next_liveness:
                next_liveness = now + _LIVENESS_PERIOD
                if remote.observation_sub.get_publisher_count() == 0:
                    raise EnvUnavailableError(f"{self._describe(remote)} has gone away")
            if now - start > self._step_timeout:
                raise EnvUnavailableError(
                    f"{self._describe(remote)} sent no observation for command "
                    f"seq={remote.seq} within {self._step_timeout:.0f} s"
                )
        answer = remote.answer
        if answer.status == GoalObservation.STATUS_REJECTED:
            raise EnvProtocolError(
                f"{self._describe(remote)} rejected command seq={remote.seq}: "
                f"{answer.status_message}"
            )
        return answer

    @staticmethod
    def _batch(answers: list[GoalObservation]) -> dict[str, np.ndarray]:
        arrays = [messages.ObservationArrays.from_msg(a) for a in answers]
        batch = {
            key: np.stack([getattr(a, key) for a in arrays])
            for key in ("observation", "achieved_goal", "desired_goal")
        }
        batch[DAMAGED] = np.array([a.damaged for a in answers], dtype=bool)
        return batch

    def release(self, timeout: float = 2.0) -> None:
        """Ends this learner's sessions, so that the environments serve the next one at once
        (rather than after their session timeout). Best effort: an environment that does not
        answer within ``timeout`` seconds keeps the session until it lapses.
        """
        if not self._node.context.ok():  # shut down (Ctrl-C): the sessions will lapse
            return
        futures = []
        for remote in self._remotes:
            if remote.session and remote.reset_client.service_is_ready():
                request = Reset.Request(
                    session=remote.session,
                    release=True,
                    client=self._node.get_fully_qualified_name(),
                )
                futures.append(remote.reset_client.call_async(request))
            remote.session = 0
        deadline = time.monotonic() + timeout
        while futures and not all(f.done() for f in futures) and time.monotonic() < deadline:
            self._executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Ends the sessions and stops spinning the node."""
        try:
            self.release()
        finally:
            self._executor.remove_node(self._node)
            self._executor.shutdown()
