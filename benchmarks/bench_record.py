"""Cost of recording: lockstep steps/s with and without the ``record`` node, and bag size.

Run with ``./grasp bench record [--episodes 10] [--rounds 4] [--task reach]`` (also
``--no-camera``, ``--camera-only``, ``--record-args "name:=value ..."``). A sim node runs in its
own process; this script drives it in lockstep like the learner (random actions, 50-step
episodes, episode events and the run manifest published the way ``train`` publishes them).
Rounds alternate between the recorder running (a ``record`` process, started for the round and
stopped after it) and not, so that load from elsewhere on the machine hits both alike; each
round steps the same number of episodes. This is done with the camera off and with a 128x128
RGB-D frame at every control step. Prints the median steps/s of both, their ratio, the
recorder's CPU time per episode, and the bag size per episode.

``--training`` measures what the issue cares about, the cost to training itself: real short
training runs (``scripts/run_local.py``, sim node + learner over DDS, ``--train-epochs`` epochs
of the task's preset) alternately with and without ``--record all``, comparing the env steps/s
each run's progress.csv reports (updates included; start-up excluded).
"""

from __future__ import annotations

import argparse
import shutil
import signal
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil
import rclpy
from ament_index_python.packages import get_package_prefix
from short_training import short_training

from grasp_interface import contract
from grasp_learner.events import EpisodeEvents, publish_manifest
from grasp_learner.ros_env import RosVecEnv
from grasp_runtime.domains import isolate

NAMESPACE = "env0"


def _executable(package: str, name: str) -> str:
    return str(Path(get_package_prefix(package)) / "lib" / package / name)


def _episodes(env: RosVecEnv, events: EpisodeEvents, count: int, rng) -> float:
    """Steps/s over ``count`` episodes, announced like the trainer announces them."""
    steps = env.spec.max_episode_steps
    start = time.perf_counter()
    for _ in range(count):
        seeds = rng.integers(0, 2**31, size=1).tolist()
        env.reset(seeds)
        events.episode_started(False, seeds)
        returns = np.zeros(1)
        success = np.zeros(1, dtype=bool)
        for _ in range(steps):
            _, rewards, success = env.step(rng.uniform(-1.0, 1.0, (1, env.spec.action_dim)))
            returns += rewards
        events.episode_ended(False, steps, returns, success)
    return count * steps / (time.perf_counter() - start)


def _wait_matched(node, topic: str, subscribers: int, timeout: float = 30.0) -> None:
    # The graph is updated without spinning (spinning here would take the node away from the
    # environment's executor).
    deadline = time.monotonic() + timeout
    while node.count_subscribers(topic) < subscribers:
        if time.monotonic() > deadline:
            raise RuntimeError(f"the recorder did not subscribe to {topic} within {timeout} s")
        time.sleep(0.05)


def _bench(task: str, camera: bool, options, out: Path) -> dict:
    params = ["-p", f"task:={task}", "-r", f"__ns:=/{NAMESPACE}"]
    if camera:
        params += ["-p", "camera_rate:=25.0", "-p", "camera_width:=128", "-p", "camera_height:=128"]
    sim = subprocess.Popen(
        [_executable("grasp_sim", "sim_node"), "--ros-args", *params],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    node = rclpy.create_node("bench_record")
    with_rates, without_rates, cpu_per_episode, bytes_per_episode = [], [], [], []
    try:
        env = RosVecEnv(node, [NAMESPACE], connect_timeout=30.0)
        run_dir = out / f"{task}-camera{int(camera)}"
        run_dir.mkdir(parents=True)
        manifest_publisher = publish_manifest(
            node,
            {"task": task, "run_dir": str(run_dir), "observation_frame": env.spec.goal_frame_id},
        )
        events = EpisodeEvents(node, [NAMESPACE], task)
        rng = np.random.default_rng(0)
        _episodes(env, events, 2, rng)  # warm-up: discovery, first allocations
        observation_topic = f"/{NAMESPACE}/{contract.OBSERVATION.name}"
        for round_ in range(2 * options.rounds):
            recording = round_ % 2 == (round_ // 2) % 2  # on/off, then off/on, ...
            if not recording:
                without_rates.append(_episodes(env, events, options.episodes, rng))
                continue
            bag = f"round{round_}"
            recorder = subprocess.Popen(
                [
                    _executable("grasp_bag", "record"),
                    "--ros-args",
                    "-p",
                    f"env_namespaces:=[{NAMESPACE}]",
                    "-p",
                    f"bag_name:={bag}",
                    *[arg for extra in options.record_args.split() for arg in ("-p", extra)],
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
            try:
                _wait_matched(node, observation_topic, 2)
                time.sleep(1.0)  # the rest of discovery, the manifest, the bag opened
                process = psutil.Process(recorder.pid)
                cpu_before = sum(process.cpu_times()[:2])
                with_rates.append(_episodes(env, events, options.episodes, rng))
                time.sleep(0.5)  # the last messages taken
                cpu = sum(process.cpu_times()[:2]) - cpu_before
                cpu_per_episode.append(cpu / options.episodes)
            finally:
                recorder.send_signal(signal.SIGINT)
                recorder.wait(timeout=30)
            files = list((run_dir / "bags" / bag).glob("*.mcap"))
            bytes_per_episode.append(sum(f.stat().st_size for f in files) / options.episodes)
        env.close()
        del manifest_publisher
    finally:
        node.destroy_node()
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=15)
    return {
        "with": statistics.median(with_rates),
        "without": statistics.median(without_rates),
        "ratios": [w / wo for w, wo in zip(with_rates, without_rates, strict=True)],
        "cpu": statistics.median(cpu_per_episode),
        "bytes": statistics.median(bytes_per_episode),
    }


def _training_run(options, record: bool, camera: bool, runs: Path) -> float:
    """Env steps/s of one short training run, with or without the recorder."""
    launcher = (["--record", "all"] if record else []) + (
        ["--sim-param", "camera_rate:=25.0"] if camera else []
    )
    row = short_training(options.task, [f"n_epochs:={options.train_epochs}"], runs, launcher)
    return row["env_steps_per_s"]


def _training_bench(options, out: Path) -> None:
    settings = (False,) if options.no_camera else (True,) if options.camera_only else (0, 1)
    print(
        f"\n{'camera':14s} {'steps/s off':>12s} {'steps/s rec':>12s} {'ratio':>6s} "
        f"{'(per round)':>26s}"
    )
    for camera in settings:
        plain, recorded = [], []
        for index in range(options.rounds):
            plain.append(_training_run(options, False, camera, out / f"p{camera}{index}"))
            recorded.append(_training_run(options, True, camera, out / f"r{camera}{index}"))
        ratios = [r / p for r, p in zip(recorded, plain, strict=True)]
        label = "128x128 RGB-D" if camera else "off"
        print(
            f"{label:14s} {statistics.median(plain):12.0f} {statistics.median(recorded):12.0f} "
            f"{statistics.median(recorded) / statistics.median(plain):6.3f} "
            f"{' '.join(f'{r:.2f}' for r in ratios):>26s}"
        )
    print(
        f"(medians of {options.rounds} alternating pairs of {options.train_epochs}-epoch "
        f"'{options.task}' trainings, env steps/s from progress.csv)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="reach")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per round")
    parser.add_argument("--rounds", type=int, default=4, help="rounds with and without each")
    parser.add_argument("--no-camera", action="store_true", help="skip the camera runs")
    parser.add_argument("--camera-only", action="store_true", help="skip the camera-off runs")
    parser.add_argument("--record-args", default="", help="extra record parameters, name:=value")
    parser.add_argument(
        "--training", action="store_true", help="compare real training runs instead"
    )
    parser.add_argument("--train-epochs", type=int, default=2, help="epochs per training run")
    options = parser.parse_args()
    domain, _lease = isolate()  # a ROS domain of its own, held until the benchmark ends
    print(f"ROS domain {domain}")
    out = Path(tempfile.mkdtemp(prefix="bench_record-"))
    if options.training:
        try:
            _training_bench(options, out)
        finally:
            shutil.rmtree(out, ignore_errors=True)
        return
    rclpy.init()
    rows = []
    try:
        settings = (False,) if options.no_camera else (True,) if options.camera_only else (0, 1)
        for camera in settings:
            rows.append((camera, _bench(options.task, camera, options, out)))
    finally:
        rclpy.shutdown()
        shutil.rmtree(out, ignore_errors=True)
    print(
        f"\n{'camera':14s} {'steps/s off':>12s} {'steps/s rec':>12s} {'ratio':>6s} "
        f"{'(per round)':>26s} {'rec CPU/ep':>11s} {'bag/episode':>12s}"
    )
    for camera, row in rows:
        label = "128x128 RGB-D" if camera else "off"
        per_round = " ".join(f"{r:.2f}" for r in row["ratios"])
        print(
            f"{label:14s} {row['without']:12.0f} {row['with']:12.0f} "
            f"{row['with'] / row['without']:6.3f} {per_round:>26s} "
            f"{1e3 * row['cpu']:9.0f}ms {row['bytes'] / 1024:9.1f}KiB"
        )
    print(
        f"(medians of {options.rounds} rounds each of {options.episodes} episodes of "
        f"{options.task}, random actions, {psutil.cpu_count()} CPUs; recorder rounds "
        "alternate with plain ones)"
    )


if __name__ == "__main__":
    main()
