"""The recording round trip: train with a recorder, then warm-start a new learner from its bag."""

from __future__ import annotations

import subprocess
import sys

import pytest

from grasp_bag import bag_info, read_episodes, read_manifest
from tests.conftest import ROOT
from tests.unit.test_bag import _rosbags_read

pytestmark = pytest.mark.ros


def test_recorded_training_warm_starts_another_learner(ros_domain, start_node, tmp_path):
    first = subprocess.run(
        [
            sys.executable, str(ROOT / "scripts" / "run_local.py"), "--record", "all",
            f"runs_dir:={tmp_path / 'first'}", "n_epochs:=1", "n_cycles:=3",
            "n_test_rollouts:=4", "seed:=3",
        ],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert first.returncode == 0, first.stdout + first.stderr
    (bag,) = (tmp_path / "first").glob("*-reach/bags/record_*")
    episodes = read_episodes(bag)
    # 3 cycles x 2 training rollouts, then 4 test rollouts; each one complete, start to end
    assert [e.phase for e in episodes] == ["train"] * 6 + ["eval"] * 4
    assert all(e.complete and e.steps == 50 and e.task == "reach" for e in episodes)
    assert read_manifest(bag)["seed"] == 3
    # an independent reader (rosbags, no ROS) deserialises every message of the real run
    by_rosbags = _rosbags_read(bag)
    assert len(by_rosbags) == bag_info(bag).message_count > 10 * 4 * 51

    start_node("grasp_sim", "sim_node")
    learner = start_node(
        "grasp_learner", "train", "--bags", str(bag), "--ros-args",
        "-p", f"runs_dir:={tmp_path / 'second'}", "-p", "n_epochs:=1", "-p", "n_cycles:=1",
        "-p", "n_test_rollouts:=2", "-p", "pretrain_updates:=20",
    )  # fmt: skip
    assert learner.popen.wait(timeout=300) == 0, learner.output()
    assert "prefilled with 10 recorded episode(s) from 1 bag(s)" in learner.output()
    assert "then 20 update(s)" in learner.output()


def test_a_missing_bag_is_a_clear_error(start_node, tmp_path):
    start_node("grasp_sim", "sim_node")
    learner = start_node("grasp_learner", "train", "--bags", str(tmp_path / "nowhere"))
    assert learner.popen.wait(timeout=120) == 2, learner.output()
    assert "nowhere" in learner.output() and "Traceback" not in learner.output()
