"""Lockstep env steps/s through ROS (sim_node in its own process) vs the same env in-process.

Run with ``./grasp bench ros [--tasks reach push] [--steps 1000] [--rounds 3]``. Both sides
step the same task with the same random actions; rounds alternate between them so that load
from elsewhere on the machine hits both alike. Prints steps/s and the ratio ROS / in-process.
In-process is the backend the node serves (:class:`grasp_sim.pybullet_backend.PyBulletBackend`,
base-frame observations), so the ratio is what ROS adds.
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import rclpy
from ament_index_python.packages import get_package_prefix

from grasp_learner.ros_env import RosVecEnv
from grasp_runtime.domains import isolate
from grasp_sim.pybullet_backend import PyBulletBackend

EPISODE = 50


def _in_process(task: str, actions: np.ndarray) -> float:
    env = PyBulletBackend(task=task, reward_type="sparse")
    env.reset(seed=0)
    start = time.perf_counter()
    for i, action in enumerate(actions):
        if i % EPISODE == 0:
            env.reset(seed=i)
        env.step(action)
    rate = len(actions) / (time.perf_counter() - start)
    env.close()
    return rate


def _through_ros(env: RosVecEnv, actions: np.ndarray) -> float:
    start = time.perf_counter()
    for i, action in enumerate(actions):
        if i % EPISODE == 0:
            env.reset([i])
        env.step(action[None])
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", default=["reach", "push", "slide", "pick_and_place"])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--sim-args", default="", help="extra sim_node parameters, name:=value")
    options = parser.parse_args()
    domain, _lease = isolate()  # a ROS domain of its own, held until the benchmark ends
    print(f"ROS domain {domain}")
    sim_exe = Path(get_package_prefix("grasp_sim")) / "lib" / "grasp_sim" / "sim_node"
    rclpy.init()
    node = rclpy.create_node("bench_ros")
    rows = []
    for task in options.tasks:
        params = ["-p", f"task:={task}"]
        for extra in options.sim_args.split():
            params += ["-p", extra]
        sim = subprocess.Popen(
            [str(sim_exe), "--ros-args", *params],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            env = RosVecEnv(node, [""], connect_timeout=30.0)
            rng = np.random.default_rng(0)
            actions = rng.uniform(-1, 1, (options.steps, env.spec.action_dim))
            _through_ros(env, actions[:EPISODE])  # warm-up: discovery, first allocations
            ros, local = [], []
            for _ in range(options.rounds):
                local.append(_in_process(task, actions))
                ros.append(_through_ros(env, actions))
            env.close()
        finally:
            sim.send_signal(signal.SIGINT)
            sim.wait(timeout=15)
        rows.append((task, np.median(local), np.median(ros)))
        # A fresh subscription per task: drop the endpoints of this one.
        node.destroy_node()
        node = rclpy.create_node("bench_ros")
    print(f"\n{'task':16s} {'in-process/s':>13s} {'ROS lockstep/s':>15s} {'ratio':>7s}")
    for task, local, ros in rows:
        print(f"{task:16s} {local:13.0f} {ros:15.0f} {ros / local:7.2f}")
    print(f"(median of {options.rounds} alternating rounds of {options.steps} random steps)")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
