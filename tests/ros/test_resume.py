"""`train --resume RUN_DIR` continues a run through the sim node exactly where it stopped."""

from __future__ import annotations

import csv
import json

import pytest

pytestmark = pytest.mark.ros

SHORT = ["-p", "n_cycles:=2", "-p", "n_batches:=4", "-p", "n_test_rollouts:=2",
         "-p", "success_target:=1.0"]  # fmt: skip
# Wall-clock columns differ between any two runs; everything else must match.
COMPARED = ("epoch", "test_success_rate", "train_success_rate", "mean_q", "critic_loss",
            "actor_loss", "env_steps", "updates")  # fmt: skip


def _train(start_node, *args: str) -> str:
    learner = start_node("grasp_learner", "train", *args)
    assert learner.popen.wait(timeout=300) == 0, learner.output()
    return learner.output()


def _rows(run_dir) -> list[dict]:
    with (run_dir / "progress.csv").open() as stream:
        return [{k: row[k] for k in COMPARED} for row in csv.DictReader(stream)]


def test_resume_reproduces_the_continuation(start_node, tmp_path):
    start_node("grasp_sim", "sim_node")
    straight, split = tmp_path / "straight", tmp_path / "split"
    _train(start_node, "--ros-args", *SHORT, "-p", "n_epochs:=3", "-p", f"runs_dir:={straight}")
    _train(start_node, "--ros-args", *SHORT, "-p", "n_epochs:=1", "-p", f"runs_dir:={split}")
    (run_dir,) = split.iterdir()
    assert len(_rows(run_dir)) == 1
    out = _train(start_node, "--resume", str(run_dir), "--ros-args", "-p", "n_epochs:=3")
    assert "after epoch 1" in out
    (straight_dir,) = straight.iterdir()
    assert _rows(run_dir) == _rows(straight_dir)
    # The run directory says what the run now is: 3 epochs, as the straight one.
    resumed, straight_config = (
        json.loads((d / "config.json").read_text()) for d in (run_dir, straight_dir)
    )
    assert resumed["hyperparameters"] == straight_config["hyperparameters"]
    assert resumed["hyperparameters"]["n_epochs"] == 3
    assert not list(run_dir.glob(".*.partial"))


def test_resume_refuses_a_missing_checkpoint(start_node, tmp_path):
    start_node("grasp_sim", "sim_node")
    learner = start_node("grasp_learner", "train", "--resume", str(tmp_path / "nowhere"))
    assert learner.popen.wait(timeout=60) == 2
    assert "cannot resume" in learner.output() and "Traceback" not in learner.output()


def test_resume_refuses_a_checkpoint_from_the_old_frame(start_node, tmp_path):
    from dataclasses import asdict

    from grasp_learner.checkpoint import save_checkpoint
    from grasp_learner.config import make_config
    from grasp_learner.run_dir import CHECKPOINT_FILE, CONFIG_FILE, MANIFEST_FILE, write_json
    from grasp_learner.trainer_checkpoint import CHECKPOINT_FORMAT

    start_node("grasp_sim", "sim_node")
    run_dir = tmp_path / "old-run"
    run_dir.mkdir()
    hyperparameters = asdict(make_config("reach"))
    write_json(run_dir, CONFIG_FILE, {"preset": "reach", "hyperparameters": hyperparameters})
    write_json(run_dir, MANIFEST_FILE, {})
    # What a checkpoint of the previous version starts with: no observation frame.
    save_checkpoint(run_dir / CHECKPOINT_FILE, {"format": CHECKPOINT_FORMAT, "version": 1})
    learner = start_node("grasp_learner", "train", "--resume", str(run_dir))
    assert learner.popen.wait(timeout=120) == 2, learner.output()
    out = learner.output()
    assert "old table-centred world frame" in out and "retrain it" in out
    assert "Traceback" not in out
