"""The README's main command: idempotent set-up, training to the target, Ctrl-C stops all."""

from __future__ import annotations

import re
import shlex
import signal
import subprocess
import sys
import time

import psutil
import pytest

from grasp_learner.checkpoint import load_checkpoint
from tests.conftest import ROOT

pytestmark = pytest.mark.ros


def test_setup_again_does_nothing():
    result = subprocess.run(
        [str(ROOT / "scripts" / "setup.sh")], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert "installing" not in result.stderr and "building" not in result.stderr, result.stderr


def _run_local(tmp_path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(ROOT / "scripts" / "run_local.py"), f"runs_dir:={tmp_path}", *args],
        stdout=(tmp_path / "out.log").open("wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def test_default_run_trains_reach_to_the_target(ros_domain, tmp_path):
    launcher = _run_local(tmp_path)
    status = launcher.wait(timeout=600)
    out = (tmp_path / "out.log").read_text()
    assert status == 0, out
    assert "target 0.95 reached" in out, out
    rows = next(tmp_path.glob("*/progress.csv")).read_text().splitlines()[1:]
    assert float(rows[-1].split(",")[1]) >= 0.95
    assert "exited with status" not in out  # the sim node stopped cleanly


def test_ctrl_c_stops_both_processes(ros_domain, tmp_path):
    launcher = _run_local(tmp_path, "n_epochs:=1000", "success_target:=1.0")
    deadline = time.monotonic() + 60
    while "connected" not in (tmp_path / "out.log").read_text():
        assert time.monotonic() < deadline and launcher.poll() is None
        time.sleep(0.1)
    children = psutil.Process(launcher.pid).children()
    assert len(children) == 2
    launcher.send_signal(signal.SIGINT)
    assert launcher.wait(timeout=30) == 130
    gone, alive = psutil.wait_procs(children, timeout=5)
    assert not alive
    out = (tmp_path / "out.log").read_text()
    assert "interrupted; stopping" in out and "[sim]: stopping" in out
    # An interrupted learner still says what crossed DDS and what failures cost.
    assert re.search(r"\d+ commands sent, \d+ observations received; 0 environment", out), out


def test_two_runs_on_one_machine_each_get_a_domain_of_their_own(monkeypatch, tmp_path):
    # As two users (or a benchmark beside a training) would start them: no ROS_DOMAIN_ID.
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.setenv("PYTHONUNBUFFERED", "1")
    runs = [tmp_path / "a", tmp_path / "b"]
    launchers = []
    for run in runs:
        run.mkdir()
        launchers.append(_run_local(run, "n_epochs:=2", "n_cycles:=3", "success_target:=none"))
    outputs = []
    for run, launcher in zip(runs, launchers, strict=True):
        status = launcher.wait(timeout=300)
        out = (run / "out.log").read_text()
        assert status == 0, out
        outputs.append(out)
    domains = [re.search(r"ROS domain (\d+) \(free on this machine", out) for out in outputs]
    assert all(domains), outputs
    assert domains[0].group(1) != domains[1].group(1)
    for out in outputs:
        assert "rejected command" not in out, out
        assert len(re.findall(r"epoch +\d+.*test success", out)) == 2, out


def test_a_dead_learner_stops_the_sims_and_says_how_to_resume(ros_domain, tmp_path):
    launcher = _run_local(tmp_path, "n_epochs:=1000", "success_target:=1.0", "n_cycles:=2")
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob("*/checkpoint.pt")):
        assert time.monotonic() < deadline and launcher.poll() is None
        time.sleep(0.2)
    (run_dir,) = [path.parent for path in tmp_path.glob("*/config.json")]
    children = psutil.Process(launcher.pid).children()
    (learner,) = [child for child in children if "grasp_learner" in " ".join(child.cmdline())]
    learner.kill()
    assert launcher.wait(timeout=60) != 0
    gone, alive = psutil.wait_procs(children, timeout=5)
    assert not alive  # the sim node went with it
    out = (tmp_path / "out.log").read_text()
    hint = re.search(r"Continue it with:\n  (\./grasp train --resume .*)", out)
    assert hint, out
    command = shlex.split(hint.group(1))
    assert command[3] == str(run_dir)
    # The learner may die between an epoch's checkpoint and its progress row: the checkpoint
    # is what a resume continues from (and rewrites progress.csv to match).
    epochs = load_checkpoint(run_dir / "checkpoint.pt")["counters"]["epoch"]
    # The printed command, run as printed (plus a shorter run), continues the same run.
    resumed = subprocess.run(
        [str(ROOT / command[0]), *command[1:], f"n_epochs:={epochs + 1}"],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"resuming {run_dir} after epoch {epochs}" in resumed.stderr + resumed.stdout
    rows = (run_dir / "progress.csv").read_text().splitlines()[1:]
    assert [int(row.split(",")[0]) for row in rows] == list(range(1, epochs + 2))
