"""A learner that reads the object from the camera: a sim node with its camera, a perception node
beside it and the learner with ``object_source:=camera``, three processes over DDS."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.ros

TINY = ["-p", "n_epochs:=1", "-p", "n_cycles:=1", "-p", "n_batches:=2", "-p", "n_test_rollouts:=1",
        "-p", "success_target:=1.0", "-p", "preset:=pick_and_place"]  # fmt: skip
SIM = ["--ros-args", "-p", "task:=pick_and_place", "-p", "camera_rate:=25.0"]


def test_a_camera_learner_trains_and_evaluates_on_the_perception_node_s_estimates(
    start_node, tmp_path
):
    start_node("grasp_sim", "sim_node", *SIM)
    start_node("grasp_perception", "perception_node")
    learner = start_node(
        "grasp_learner", "train", "--ros-args", *TINY, "-p", "object_source:=camera",
        "-p", f"runs_dir:={tmp_path / 'runs'}",
    )  # fmt: skip
    assert learner.popen.wait(timeout=300) == 0, learner.output()
    out = learner.output()
    assert "object state from the perception node" in out
    # Every step's frame answered, and the cube in view on most (the arm's random exploration
    # hides it on some).
    found = re.search(r"(\d+) of (\d+) frames saw the object, (\d+) estimate\(s\) missing", out)
    assert found, out
    seen, frames, missing = (int(v) for v in found.groups())
    assert frames >= 100 and missing == 0 and seen >= 0.5 * frames, out
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert json.loads((run_dir / "config.json").read_text())["object_source"] == "camera"
    assert json.loads((run_dir / "manifest.json").read_text())["object_source"] == "camera"

    evaluate = start_node(
        "grasp_learner", "evaluate", str(run_dir), "--ros-args", "-p", "episodes:=1"
    )
    assert evaluate.popen.wait(timeout=120) == 0, evaluate.output()
    assert "the object's state from: camera" in evaluate.output()  # the run's own source


def test_a_camera_learner_refuses_what_would_show_it_ground_truth(start_node, tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    learner = start_node(
        "grasp_learner", "train", "--ros-args", *TINY, "-p", "object_source:=camera",
        "-p", f"demos:=[{bag}]", "-p", f"runs_dir:={tmp_path}",
    )  # fmt: skip
    assert learner.popen.wait(timeout=60) == 2
    assert "demos and bags hold the simulator's object state" in learner.output()
    assert "Traceback" not in learner.output()
    learner = start_node(
        "grasp_learner", "train", "--ros-args", "-p", "object_source:=lidar",
        "-p", f"runs_dir:={tmp_path}",
    )  # fmt: skip
    assert learner.popen.wait(timeout=60) == 2
    assert "object_source must be one of" in learner.output()
    # Without a perception node the learner says which one it waits for.
    start_node("grasp_sim", "sim_node", *SIM)
    learner = start_node(
        "grasp_learner", "train", "--ros-args", *TINY, "-p", "object_source:=camera",
        "-p", "connect_timeout:=5.0", "-p", f"runs_dir:={tmp_path}",
    )  # fmt: skip
    assert learner.popen.wait(timeout=60) != 0
    assert "no perception node publishes" in learner.output(), learner.output()


def test_try_acts_on_the_camera_with_a_varied_scene(ros_domain, tmp_path):
    """`./grasp try NAME --object-source camera`: the shipped policy, trained on the simulator's
    object state, acts on a perception node's estimates of a scene with varied light, colours
    and shadows."""
    strip = tmp_path / "pick_and_place.png"
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_local.py"), "--try", "pick_and_place",
         "--object-source", "camera", "--sim-param", "light_randomisation:=true",
         "--sim-param", "colour_randomisation:=true", "--sim-param", "shadows:=true",
         "episodes:=2", f"frames_png:={strip}"],
        capture_output=True, text=True, timeout=240, cwd=tmp_path,
    )  # fmt: skip
    out = result.stdout + result.stderr
    assert result.returncode == 0, out
    assert "the object's state from: camera" in out
    assert re.search(r"success rate (0\.00|0\.50|1\.00) over 2 episodes", out), out
    assert strip.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", out
    # A sim parameter that is no name:=value pair is refused in one line.
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_local.py"), "--try", "pick_and_place",
         "--sim-param", "shadows"],
        capture_output=True, text=True, timeout=60, cwd=tmp_path,
    )  # fmt: skip
    assert result.returncode == 2 and "name:=value" in result.stderr, result.stderr
