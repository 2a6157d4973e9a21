"""`bag play` over real DDS: a bag's messages come back on their topics, byte for byte."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

from grasp_bag import read_episodes, read_messages
from grasp_msgs.msg import EpisodeEvent, GoalObservation
from tests.conftest import ROOT
from tests.unit.test_bag_replay import observation, write_bag

pytestmark = pytest.mark.ros

TYPES = {
    "/env0/observation": GoalObservation,
    "/env0/camera/color/image_raw": Image,
    "/episode_events": EpisodeEvent,
}
# Deep queues, so that nothing is dropped on this side; best effort where the bag's publishers
# offer it (a reliable subscription would not match them).
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)


def _player(bag: Path, log: Path, *args: str) -> subprocess.Popen:
    """`bag play` as its own process, from this source tree, as the pytest run imports it."""
    env = dict(os.environ)
    source = str(ROOT / "ros2_ws" / "src" / "grasp_bag")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [source, env.get("PYTHONPATH")]))
    command = [sys.executable, "-m", "grasp_bag.transport.play", str(bag), *args]
    with log.open("wb") as out:
        return subprocess.Popen(
            command, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )


def _subscribe(node, topics: dict[str, type], prefix: str = "") -> dict[str, list[bytes]]:
    received: dict[str, list[bytes]] = {topic: [] for topic in topics}
    for topic, message_type in topics.items():
        qos = BEST_EFFORT if message_type is Image else RELIABLE
        node.create_subscription(
            message_type, prefix + topic, received[topic].append, qos, raw=True
        )
    return received


def _spin_until(node, done: Callable[[], bool], timeout: float, process=None) -> None:
    import rclpy

    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, "timed out"
        if process is not None and process.poll() is not None:
            rclpy.spin_once(node, timeout_sec=0.2)  # what is still queued
            if not done():
                return
        rclpy.spin_once(node, timeout_sec=0.05)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.kill()
        process.wait()


def test_plays_every_message_back_unchanged_in_order(rclpy_node, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, episodes=2, steps=4)
    recorded = {topic: [m.data for m in read_messages(bag, [topic])] for topic in TYPES}
    received = _subscribe(rclpy_node, TYPES)
    log = tmp_path / "play.log"
    player = _player(bag, log, "--wait-for-subscribers", "30")
    try:
        _spin_until(
            rclpy_node,
            lambda: all(len(received[t]) >= len(recorded[t]) for t in TYPES),
            timeout=60.0,
            process=player,
        )
        assert player.wait(timeout=30) == 0, log.read_text()
    finally:
        _stop(player)
    output = log.read_text()
    total = sum(len(data) for data in recorded.values())
    assert f"played {total} messages" in output and "Traceback" not in output
    for topic in TYPES:  # every message, in order, the same bytes
        assert received[topic] == recorded[topic], topic
    observations = [deserialize_message(d, GoalObservation) for d in received["/env0/observation"]]
    assert observations == [observation("env0", e, s) for e in range(2) for s in range(5)]


def test_one_episode_under_a_prefix_with_clock_looping_until_interrupted(rclpy_node, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, episodes=3, steps=4)
    episode = read_episodes(bag)[1]
    received = _subscribe(rclpy_node, {"/env0/observation": GoalObservation}, prefix="/replay")
    clock: list[Clock] = []
    rclpy_node.create_subscription(Clock, "/clock", clock.append, BEST_EFFORT)
    log = tmp_path / "play.log"
    player = _player(
        bag, log, "--topics", "/env0/observation", "--episode", "1", "--prefix", "/replay",
        "--clock", "50", "--loop", "--rate", "2", "--wait-for-subscribers", "30",
    )  # fmt: skip
    try:
        _spin_until(rclpy_node, lambda: len(received["/env0/observation"]) >= 12, timeout=60.0)
        player.send_signal(signal.SIGINT)
        assert player.wait(timeout=30) == 0, log.read_text()
    finally:
        _stop(player)
    output = log.read_text()
    assert "playing episode 1 of" in output and "stopped after" in output
    assert "Traceback" not in output
    steps = [
        (o.episode, o.step)
        for o in (deserialize_message(d, GoalObservation) for d in received["/env0/observation"])
    ]
    once = [(1, s) for s in range(5)]
    assert steps[:12] == once + once + once[:2]  # the episode alone, over and over
    times = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in clock]
    assert times and all(episode.start_ns <= t <= episode.end_ns for t in times)
