"""Two data-parallel learner processes, each driving its own sim node, averaging over gloo."""

from __future__ import annotations

import csv
import subprocess
import sys
import time

import psutil
import pytest

from tests.conftest import ROOT
from tests.unit.test_distributed import is_loopback

pytestmark = pytest.mark.ros


def test_two_learners_train_reach_together_on_loopback(ros_domain, tmp_path):
    launcher = subprocess.Popen(
        [
            sys.executable,
            str(ROOT / "scripts" / "run_local.py"),
            "--envs",
            "2",
            "--learners",
            "2",
            f"runs_dir:={tmp_path}",
            "n_epochs:=1",
        ],
        stdout=(tmp_path / "out.log").open("wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    # While they train, every socket of every process (DDS and gloo) is on loopback.
    addresses: dict[str, list[str]] = {}
    deadline = time.monotonic() + 120
    while launcher.poll() is None and time.monotonic() < deadline:
        if "epoch   1" in (tmp_path / "out.log").read_text():
            for child in psutil.Process(launcher.pid).children():
                try:
                    connections = child.net_connections(kind="inet")
                except psutil.Error:
                    continue
                addresses[" ".join(child.cmdline()[-12:])] = [
                    c.laddr.ip for c in connections if c.laddr
                ]
            break
        time.sleep(0.2)
    status = launcher.wait(timeout=600)
    out = (tmp_path / "out.log").read_text()
    assert status == 0, out
    assert "learner 0 of 2" in out and "learner 1 of 2" in out, out
    assert len(addresses) == 4, (addresses, out)  # 2 sim nodes, 2 learners
    for command, ips in addresses.items():
        assert ips and all(is_loopback(ip) for ip in ips), (command, ips)

    (run_dir,) = tmp_path.glob("*-reach")
    rows = list(csv.DictReader((run_dir / "progress.csv").open()))
    assert [row["epoch"] for row in rows] == ["1"]  # one log, written by rank 0
    # the epoch counts both learners' steps: 2 learners x 1 env x 10 cycles x 2 rollouts x 50
    assert int(rows[-1]["env_steps"]) == 2 * 1000
    for name in ("checkpoint.pt", "checkpoint.rank1.pt", "agent.pt"):
        assert (run_dir / name).is_file(), name
    # both learners finished the same epochs: they stopped together
    assert out.count("done: test success") == 2, out
