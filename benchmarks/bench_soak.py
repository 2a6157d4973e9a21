"""Soak: a long lockstep training and a free-running sim node, both with the camera on, watched
for leaks: resident memory, open file descriptors and threads of every process, at the start
(after a warm-up) and at the end, and the messages rejected or dropped meanwhile.

Run with ``./grasp bench soak [--minutes 30] [--max-resets 10000]``. It starts, in a ROS domain
of its own, ``./grasp train`` (Reach, one sim node with 25 Hz RGB-D frames, a small replay
buffer so that it is full before the warm-up ends) and a second sim node in free-running mode
(namespace ``free``, camera on) that this script drives like a robot controller: random actions
at the node's control rate, a reset every 40 steps. It stops after ``--minutes`` or once both
together have been reset ``--max-resets`` times, whichever comes first. Goal: every process's
resident memory grows by at most 50 MB, and its descriptors and threads not at all.
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil
import rclpy
from ament_index_python.packages import get_package_prefix
from machine import reference_line

from grasp_learner.ros_env import EnvProtocolError, RosVecEnv
from grasp_runtime.domains import isolate

ROOT = Path(__file__).resolve().parents[1]
EPISODE = 50
# The free-running node applies the latest command at each of its ticks, so now and then it
# steps twice on one of ours: resetting after 40 of our steps ends each of its episodes before
# its own 50-step limit does.
FREE_EPISODE = 40
CAMERA = ["camera_rate:=25.0"]
TRAINING = [
    "n_epochs:=100000", "success_target:=none", "buffer_size:=20000", "n_test_rollouts:=2",
]  # fmt: skip
RSS_GOAL_MB = 50.0


def snapshot(processes: dict[str, psutil.Process]) -> dict[str, tuple[float, int, int]]:
    """Resident memory (MB), open descriptors and threads of each live process."""
    stats = {}
    for name, process in processes.items():
        try:
            with process.oneshot():
                stats[name] = (
                    process.memory_info().rss / 2**20,
                    process.num_fds(),
                    process.num_threads(),
                )
        except psutil.Error:
            pass
    return stats


def training_resets(runs_dir: Path) -> int:
    """Episodes the training has reset so far (training and test), from its progress log."""
    rows = []
    for progress in runs_dir.glob("*/progress.csv"):
        rows = list(csv.DictReader(progress.open()))
    if not rows:
        return 0
    train = int(float(rows[-1]["env_steps"])) // EPISODE
    return train + len(rows) * 2  # n_test_rollouts test episodes per epoch


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--max-resets", type=int, default=10_000)
    parser.add_argument("--warm-up-s", type=float, default=120.0, help="before the first snapshot")
    parser.add_argument("--work", type=Path, help="logs and the training run (default: a tmp dir)")
    options = parser.parse_args()
    domain, _lease = isolate()
    work = options.work or Path(tempfile.mkdtemp(prefix="bench_soak-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"ROS domain {domain}; logs in {work}", flush=True)
    print(reference_line(), flush=True)

    sim = Path(get_package_prefix("grasp_sim")) / "lib" / "grasp_sim" / "sim_node"
    free_log = (work / "free_sim.log").open("wb")
    free = subprocess.Popen(
        [str(sim), "--ros-args", "-r", "__ns:=/free", "-p", "mode:=free_running",
         *[arg for param in CAMERA for arg in ("-p", param)]],
        stdout=free_log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    train_log = (work / "train.log").open("wb")
    training = subprocess.Popen(
        [sys.executable, str(ROOT / "scripts" / "run_local.py"),
         *[arg for param in CAMERA for arg in ("--sim-param", param)],
         f"runs_dir:={work / 'runs'}", *TRAINING],
        stdout=train_log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    rclpy.init()
    node = rclpy.create_node("soak_controller")
    env = RosVecEnv(node, ["free"], connect_timeout=60.0, step_timeout=10.0, recover_timeout=60.0)
    rng = np.random.default_rng(0)
    free_resets = steps = total_steps = early_ends = 0
    episode_over = False
    start = time.monotonic()
    deadline = start + 60.0 * options.minutes
    baseline = None
    processes: dict[str, psutil.Process] = {}
    try:
        while time.monotonic() < deadline:
            if steps % FREE_EPISODE == 0 or episode_over:
                env.reset(seeds=[free_resets])
                free_resets += 1
                steps, episode_over = 0, False
            try:
                env.step(rng.uniform(-1.0, 1.0, (1, env.spec.action_dim)))
            except EnvProtocolError:  # its episode ended before our count did all the same
                early_ends += 1
                episode_over = True
            steps += 1
            total_steps += 1
            if baseline is None and time.monotonic() - start >= options.warm_up_s:
                processes = {"free sim_node": psutil.Process(free.pid)}
                for child in psutil.Process(training.pid).children():
                    kind = "learner" if "grasp_learner" in " ".join(child.cmdline()) else "sim"
                    processes[f"training {kind}"] = child
                processes["launcher"] = psutil.Process(training.pid)
                processes["this controller"] = psutil.Process(os.getpid())
                baseline = snapshot(processes)
                print(f"baseline after {options.warm_up_s:.0f} s", flush=True)
            if total_steps % 500 == 0:
                resets = free_resets + training_resets(work / "runs")
                print(f"{(time.monotonic() - start) / 60:5.1f} min: {resets} resets", flush=True)
                if resets >= options.max_resets:
                    break
        end = snapshot(processes) if baseline is not None else {}
        elapsed = time.monotonic() - start
        resets = free_resets + training_resets(work / "runs")
    finally:
        env.close()
        node.destroy_node()
        rclpy.try_shutdown()
        for process in (training, free):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process in (training, free):
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
        free_log.close()
        train_log.close()

    print(
        f"\nsoak: {elapsed / 60:.1f} min, {resets} resets ({free_resets} of the free-running "
        f"node, {total_steps} of its steps, {early_ends} episode(s) it ended early), camera at "
        "25 Hz on both sim nodes"
    )
    if baseline is None:
        print("ended before the warm-up: no snapshots")
        return 1
    print("| process | RSS MB start -> end (growth) | open fds | threads |\n|---|---|---|---|")
    worst = 0.0
    for name, (rss, fds, threads) in baseline.items():
        if name not in end:
            print(f"| {name} | {rss:.0f} -> gone | {fds} | {threads} |")
            continue
        rss_end, fds_end, threads_end = end[name]
        worst = max(worst, rss_end - rss)
        print(
            f"| {name} | {rss:.1f} -> {rss_end:.1f} ({rss_end - rss:+.2f}) | {fds} -> {fds_end} | "
            f"{threads} -> {threads_end} |"
        )
    logs = (work / "free_sim.log").read_text(errors="replace") + (work / "train.log").read_text(
        errors="replace"
    )
    for line in re.findall(r"stopping: .*", logs):
        print(f"sim node: {line}")
    for line in re.findall(r"\d+ commands sent.*", logs):
        print(f"learner: {line}")
    print(
        f"this controller: {env.commands_sent} commands sent, {env.observations_received} "
        f"observations received, {env.failures} environment failure(s)"
    )
    verdict = "met" if worst <= RSS_GOAL_MB else "NOT met"
    print(f"largest RSS growth {worst:.1f} MB: goal <= {RSS_GOAL_MB:.0f} MB {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
