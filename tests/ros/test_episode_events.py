"""The learner announces each episode (start, end, train or eval) and latches its manifest."""

from __future__ import annotations

import json
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String

from grasp_interface import contract
from grasp_msgs.msg import EpisodeEvent

pytestmark = pytest.mark.ros

SHORT = ["-p", "n_epochs:=1", "-p", "n_cycles:=2", "-p", "n_batches:=2",
         "-p", "n_test_rollouts:=3", "-p", "seed:=5",
         "-p", "success_target:=none"]  # fmt: skip


def test_train_publishes_episode_events_and_manifest(start_node, rclpy_node, tmp_path):
    events: list[EpisodeEvent] = []
    rclpy_node.create_subscription(
        EpisodeEvent, contract.EPISODE_EVENTS.name, events.append, contract.EVENT_QOS
    )
    learner = start_node(
        "grasp_learner", "train", "--ros-args", *SHORT, "-p", f"runs_dir:={tmp_path / 'runs'}"
    )
    # The learner announces its first episode as soon as the sim node answers, and the topic
    # keeps nothing for late subscribers: the sim node starts once this probe has discovered
    # the learner's publisher, the learner discovering the sim node only after that.
    deadline = time.monotonic() + 30.0
    while rclpy_node.count_publishers(contract.EPISODE_EVENTS.name) == 0:
        assert learner.popen.poll() is None, learner.output()
        assert time.monotonic() < deadline, "the learner never published episode events"
        time.sleep(0.05)
    start_node("grasp_sim", "sim_node")
    executor = SingleThreadedExecutor()
    executor.add_node(rclpy_node)
    manifests: list[String] = []
    while learner.popen.poll() is None:
        executor.spin_once(timeout_sec=0.05)
        if events and not manifests and len(events) < 3:
            # subscribed after the learner published it: only a latched manifest arrives
            rclpy_node.create_subscription(
                String, contract.RUN_MANIFEST.name, manifests.append, contract.LATCHED_QOS
            )
            manifests.append(None)
    assert learner.popen.returncode == 0, learner.output()
    assert "no target; run saved in" in learner.output()
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:  # the last events may still be in flight
        executor.spin_once(timeout_sec=0.05)

    # 2 cycles x 2 training rollouts, then 3 test rollouts, one environment
    kinds = [(e.event, e.phase) for e in events]
    train, test = EpisodeEvent.PHASE_TRAIN, EpisodeEvent.PHASE_EVAL
    start, end = EpisodeEvent.EVENT_START, EpisodeEvent.EVENT_END
    assert kinds == [(start, train), (end, train)] * 4 + [(start, test), (end, test)] * 3
    assert [e.episode for e in events] == [i for i in range(7) for _ in (0, 1)]
    for first, last in zip(events[::2], events[1::2], strict=True):
        assert first.seed == last.seed >= 0 and first.task == "reach"
        assert last.steps == 50 and first.env_namespace == ""
        assert -50.0 <= last.episode_return <= 0.0
        if last.is_success:  # the last step reached the goal, so it cost nothing
            assert last.episode_return > -50.0

    assert len(manifests) == 2 and manifests[1] is not None, "no latched manifest"
    manifest = json.loads(manifests[1].data)
    assert manifest["task"] == "reach" and manifest["seed"] == 5
    assert manifest["config"]["n_cycles"] == 2 and manifest["packages"]["torch"]
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert manifest["run_dir"] == str(run_dir.resolve())
