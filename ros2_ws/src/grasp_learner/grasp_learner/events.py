"""What the learner announces for recorders: episode starts and ends, and the run's manifest.

The environments know their own episodes (each publishes an ``EpisodeSummary`` when one ends),
but only the learner knows which are training and which are evaluation episodes, and which run
they belong to. :class:`EpisodeEvents` publishes a ``grasp_msgs/EpisodeEvent`` per environment at
the start and at the end of every rollout; :func:`publish_manifest` latches the run's manifest;
:func:`wait_for_recorders` holds the first episode back until the recorders listen.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from grasp_interface import contract
from grasp_learner.ros_env import EnvUnavailableError
from grasp_msgs.msg import EpisodeEvent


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


def wait_for_recorders(node: Node, recorders: int, timeout: float) -> None:
    """Waits until ``recorders`` recorders have matched what they must hear of ``node``: its
    episode events, its run manifest (once published) and its commands (which the environments
    subscribe to as well).

    A recorder subscribes to the episode events only once it has matched the environments'
    publishers (``grasp_bag``'s ``record``), so a matched events subscription is a recorder that
    records the next episode from its first step. The counts are this node's publishers' own
    matches, not the graph's: discovery pairs the processes one by one.

    Raises:
        EnvUnavailableError: If they are not all matched within ``timeout`` seconds.
    """
    needed = {
        contract.EPISODE_EVENTS.name: recorders,
        contract.RUN_MANIFEST.name: recorders,
        contract.COMMAND.name: recorders + 1,
    }
    deadline = time.monotonic() + timeout
    while True:
        missing = [
            publisher.topic_name
            for publisher in node.publishers
            for name, count in needed.items()
            if publisher.topic_name.endswith("/" + name)
            and publisher.get_subscription_count() < count
        ]
        if not missing:
            return
        if time.monotonic() > deadline:
            raise EnvUnavailableError(
                f"{recorders} recorder(s) expected, but '{missing[0]}' has too few subscribers "
                f"after {timeout:.0f} s: start `ros2 run grasp_bag record` in this namespace "
                "(or set -p recorders:=0)"
            )
        time.sleep(0.05)
