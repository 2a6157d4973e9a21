"""What the learner announces for recorders: episode starts and ends, and the run's manifest.

The environments know their own episodes (each publishes an ``EpisodeSummary`` when one ends),
but only the learner knows which are training and which are evaluation episodes, and which run
they belong to. :class:`EpisodeEvents` publishes a ``grasp_msgs/EpisodeEvent`` per environment at
the start and at the end of every rollout; :func:`publish_manifest` latches the run's manifest;
:func:`wait_for_recorders` holds the first episode back until the recorders say they record it
from its first step.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from grasp_interface import contract
from grasp_learner.ros_env import EnvUnavailableError
from grasp_msgs.msg import EpisodeEvent
from grasp_runtime.handshake import Query


class EpisodeEvents:
    """Publishes episode events for a set of environments (a trainer's ``EpisodeListener``).

    Args:
        node: The learner's node; events go to its ``episode_events`` topic.
        namespaces: The environments' namespaces, in the order of the vectorised env's copies.
        task: The task they serve; a learner that learns it from the environments sets
            :attr:`task` once connected, before the first episode.

    Attributes:
        task: The task every event names.
    """

    def __init__(self, node: Node, namespaces: list[str], task: str = "") -> None:
        self._node = node
        self._namespaces = [namespace.strip("/") for namespace in namespaces]
        self.task = task
        self._publisher = contract.create_publisher(node, contract.EPISODE_EVENTS)
        self._episodes = [0] * len(namespaces)
        self._seeds: list[int] = [-1] * len(namespaces)

    def episode_started(self, deterministic: bool, seeds: list[int] | None) -> None:
        """Announces a new episode in every environment, reset with ``seeds`` (None: unseeded)."""
        self._seeds = [-1 if seed is None else int(seed) for seed in (seeds or self._seeds)]
        for index in range(len(self._namespaces)):
            self._publish(index, EpisodeEvent.EVENT_START, deterministic)

    def episode_ended(
        self,
        deterministic: bool,
        steps: int,
        returns: np.ndarray,
        success: np.ndarray,
        aborted: np.ndarray | None = None,
    ) -> None:
        """Announces the end of the current episode in every environment but the ``aborted``
        ones (their environment failed: without an end, a recorder keeps them as incomplete).
        """
        for index in range(len(self._namespaces)):
            if aborted is not None and aborted[index]:
                self._episodes[index] += 1
                continue
            self._publish(
                index,
                EpisodeEvent.EVENT_END,
                deterministic,
                steps=steps,
                episode_return=float(returns[index]),
                is_success=bool(success[index]),
            )
            self._episodes[index] += 1

    def _publish(self, index: int, event: int, deterministic: bool, **end: Any) -> None:
        msg = EpisodeEvent()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.event = event
        msg.phase = EpisodeEvent.PHASE_EVAL if deterministic else EpisodeEvent.PHASE_TRAIN
        msg.episode = self._episodes[index]
        msg.env_namespace = self._namespaces[index]
        msg.task = self.task
        msg.seed = self._seeds[index]
        for name, value in end.items():
            setattr(msg, name, value)
        self._publisher.publish(msg)


def publish_manifest(node: Node, manifest: dict[str, Any]) -> Any:
    """Latches ``manifest`` (JSON in a ``std_msgs/String``) on the node's ``run_manifest`` topic.

    The publisher is transient-local, so a recorder that starts later still receives it. Keep
    the returned publisher alive for as long as the manifest should be offered.

    Raises:
        ValueError: If the manifest does not name ``observation_frame``, the frame the
            environments' positions are in (the task spec's ``goal_frame_id``): episodes loaded
            back from a bag are checked against it.
    """
    if not manifest.get("observation_frame"):
        raise ValueError("a run manifest must name its observation_frame")
    publisher = contract.create_publisher(node, contract.RUN_MANIFEST)
    publisher.publish(String(data=json.dumps(manifest, sort_keys=True)))
    return publisher


SpinUntil = Callable[[Callable[[], bool], float], bool]
"""``RosVecEnv.spin_until``: spins the learner's node until a condition holds or a time passes."""
# Seconds between two questions to a recorder that answered "not yet".
ASK_READY_AGAIN_S = 0.1


def wait_for_recorder_subscriptions(
    node: Node, recorders: int, timeout: float, spin_until: SpinUntil
) -> None:
    """Waits until this node's publishers of the episode events, the run manifest (once
    published), the commands (which the environments subscribe to as well) and a
    demonstrator's expert labels count the
    subscriptions of ``recorders`` recorders: this side of the match, and a sign that the
    recorders are there (a learner checks it before it creates a run directory).

    Args:
        node: The learner's node.
        recorders: How many recorders there must be.
        timeout: Seconds to wait for them.
        spin_until: Spins ``node`` (its environments' executor) while waiting.

    Raises:
        EnvUnavailableError: If they are not all matched within ``timeout`` seconds.
    """
    needed = {
        contract.EPISODE_EVENTS.name: recorders,
        contract.RUN_MANIFEST.name: recorders,
        contract.COMMAND.name: recorders + 1,
        contract.EXPERT_COMMAND.name: recorders,  # a demonstrator's labels
    }

    def unmatched() -> list[str]:
        return [
            publisher.topic_name
            for publisher in node.publishers
            for name, count in needed.items()
            if publisher.topic_name.endswith("/" + name)
            and publisher.get_subscription_count() < count
        ]

    if not spin_until(lambda: not unmatched(), timeout):
        raise EnvUnavailableError(
            f"{recorders} recorder(s) expected, but '{unmatched()[0]}' has too few subscribers "
            f"after {timeout:.0f} s: start `ros2 run grasp_bag record` in this namespace "
            "(or set -p recorders:=0)"
        )


def wait_for_recorders(node: Node, recorders: int, timeout: float, spin_until: SpinUntil) -> None:
    """Waits until ``recorders`` recorders record the next episode from its first step.

    Two sides must agree, and each knows only its own. This node's publishers must count the
    recorders' subscriptions (:func:`wait_for_recorder_subscriptions`); and each recorder must
    answer its ``get_state`` service with ready: it has matched every publisher of what it
    records (this node's among them) and holds the run manifest. The clients are created here,
    after this node's publishers, so a recorder that receives the question has discovered them
    (see :mod:`grasp_runtime.handshake`). Recorders are found by their service's type, so each
    needs a node name of its own.

    Args:
        node: The learner's node, its run manifest latched.
        recorders: How many recorders must be ready.
        timeout: Seconds to wait for them.
        spin_until: Spins ``node`` (its environments' executor) while waiting.

    Raises:
        EnvUnavailableError: If they are not all ready within ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    wait_for_recorder_subscriptions(node, recorders, timeout, spin_until)
    questions = _RecorderQuestions(node)
    try:
        if not spin_until(
            lambda: questions.ready() >= recorders, max(0.0, deadline - time.monotonic())
        ):
            raise EnvUnavailableError(
                f"{recorders} recorder(s) expected, {questions.ready()} ready after "
                f"{timeout:.0f} s: {questions.describe()}"
            )
    finally:
        questions.close()


class _RecorderQuestions:
    """A :class:`~grasp_runtime.handshake.Query` of ``get_state`` to every recorder the graph
    shows, asked again while the answer is "not yet".
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._queries: dict[str, Query] = {}
        self._answers: dict[str, Any] = {}
        self._ready: set[str] = set()
        self._asked_at: dict[str, float] = {}

    def ready(self) -> int:
        """How many recorders have answered ready (asking those that have not)."""
        now = time.monotonic()
        state_type = contract.RECORDER_STATE.type_name
        for name, types in self._node.get_service_names_and_types():
            if state_type in types and name not in self._queries:
                self._queries[name] = Query(self._node, contract.RECORDER_STATE.type, name)
        for name, query in self._queries.items():
            if name in self._ready or now - self._asked_at.get(name, 0.0) < ASK_READY_AGAIN_S:
                continue
            answer = query.poll(now)
            if answer is None:
                continue
            self._answers[name] = answer
            if answer.ready:
                self._ready.add(name)
            else:
                query.ask_again()
                self._asked_at[name] = now
        return len(self._ready)

    def describe(self) -> str:
        """Every recorder found and what it waits for, for an error message."""
        if not self._queries:
            return (
                "no recorder answers get_state: start `ros2 run grasp_bag record` "
                "(or set -p recorders:=0)"
            )
        parts = []
        for name in sorted(self._queries):
            answer = self._answers.get(name)
            if name in self._ready:
                state = "ready"
            elif answer is None:
                state = "no answer"
            else:
                state = "waiting for " + ", ".join(answer.waiting_for)
            if self._node.count_services(name) > 1:
                state += (
                    f"; {self._node.count_services(name)} recorders share this name, give each "
                    "its own (-r __node:=NAME)"
                )
            parts.append(f"{name} ({state})")
        return "; ".join(parts)

    def close(self) -> None:
        for query in self._queries.values():
            query.close()
