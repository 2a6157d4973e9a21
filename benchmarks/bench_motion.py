"""The arm's motion against the real Panda's limits, measured at the physics rate, and its cost.

For each task, episodes of random actions (sideways, after a rise clear of the table) and of
full-speed reversals every 5 steps are stepped in process, and after every 2 ms substep the arm's
joint velocities, the finger positions and the hand's velocity are read. The table gives, over
every episode, the largest 99th percentile and maximum of each joint's speed and acceleration
as a share of its limit (:mod:`grasp_interface.robot_limits`; a share above 1 breaks it), the
hand's acceleration (libfranka's Cartesian limit: 13 m/s²) and speed, and the largest gap
between the two fingers. It then times the motion generator: the planning at each control step
and the per-substep sampling, per control step, beside the whole step.

Usage::

    export PYTHONPATH=ros2_ws/src/grasp_interface:ros2_ws/src/grasp_sim
    python benchmarks/bench_motion.py [--episodes N] [--tasks ...]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import pybullet

from grasp_interface import robot_limits
from grasp_sim.env import GoalEnvCore
from grasp_sim.robot import Panda

TASKS = ("reach", "push", "slide", "pick_and_place")


def actions_of(kind: str, rng: np.random.Generator, steps: int, dim: int) -> np.ndarray:
    if kind == "reversals":
        sign = np.where((np.arange(steps) // 5) % 2 == 0, 1.0, -1.0)
        return np.repeat(sign[:, None], dim, axis=1)
    actions = rng.uniform(-1.0, 1.0, (steps, dim))
    actions[:, 2] = np.where(np.arange(steps) < 8, 1.0, rng.uniform(-0.2, 0.2, steps))
    return actions


def measure(task: str, kind: str, episodes: int) -> dict[str, float]:
    env = GoalEnvCore(task=task)
    sim = env.sim
    body = sim._body(Panda.BODY_NAME)
    joints = list(Panda.ARM_JOINTS) + list(Panda.FINGER_JOINTS)
    samples: list[tuple[list[float], list[float], tuple[float, ...]]] = []

    def record() -> None:
        states = pybullet.getJointStates(body, joints, physicsClientId=sim._id)
        link = pybullet.getLinkState(
            body, Panda.EE_LINK, computeLinkVelocity=1, physicsClientId=sim._id
        )
        samples.append(([s[1] for s in states[:7]], [s[0] for s in states[7:]], link[6]))

    sim.add_substep_hook(record)
    rng = np.random.default_rng(0)
    worst = {"v99": 0.0, "vmax": 0.0, "a99": 0.0, "amax": 0.0, "h99": 0.0, "hmax": 0.0}
    worst.update(speed=0.0, fingers=0.0)
    try:
        for episode in range(episodes):
            env.reset(seed=episode)
            samples.clear()
            for action in actions_of(kind, rng, env.spec.max_episode_steps, env.spec.action_dim):
                env.step(action)
            velocity = np.array([s[0] for s in samples])
            fingers = np.array([s[1] for s in samples])
            hand = np.array([s[2] for s in samples])
            report = robot_limits.motion_report(velocity, sim.timestep)
            hand_acceleration = np.linalg.norm(np.diff(hand, axis=0), axis=1) / sim.timestep
            for key, value in (
                ("v99", report.velocity_p99.max()),
                ("vmax", report.velocity_max.max()),
                ("a99", report.acceleration_p99.max()),
                ("amax", report.acceleration_max.max()),
                ("h99", np.percentile(hand_acceleration, 99)),
                ("hmax", hand_acceleration.max()),
                ("speed", np.linalg.norm(hand, axis=1).max()),
                ("fingers", np.abs(fingers[:, 0] - fingers[:, 1]).max()),
            ):
                worst[key] = max(worst[key], float(value))
    finally:
        env.close()
    return worst


def cost(task: str, episodes: int) -> tuple[float, float, float]:
    """Seconds per control step: the whole step, the plans, the per-substep sampling."""
    env = GoalEnvCore(task=task)
    robot = env._robot
    spent = {"plan": 0.0, "follow": 0.0}

    def timed(name: str, function):
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - start

        return wrapper

    robot._motion.plan = timed("plan", robot._motion.plan)
    hooks = env.sim._before_substep
    hooks[:] = [timed("follow", hook) if hook == robot._follow_motion else hook for hook in hooks]
    rng = np.random.default_rng(1)
    steps = 0
    start = time.perf_counter()
    try:
        for episode in range(episodes):
            env.reset(seed=episode)
            for action in rng.uniform(-1.0, 1.0, (env.spec.max_episode_steps, env.spec.action_dim)):
                env.step(action)
                steps += 1
    finally:
        env.close()
    total = time.perf_counter() - start
    return total / steps, spent["plan"] / steps, spent["follow"] / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6, help="episodes per task and motion")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    options = parser.parse_args()
    print(f"{platform.machine()}, {len(__import__('os').sched_getaffinity(0))} CPUs; "
          f"{options.episodes} episodes per task and motion; shares of the limits")  # fmt: skip
    header = (
        f"{'task':<16}{'motion':<11}{'speed p99/max':>15}{'accel p99/max':>15}"
        f"{'hand m/s² p99/max':>19}{'hand m/s':>10}{'finger gap mm':>15}"
    )
    print(header)
    for task in options.tasks:
        for kind in ("random", "reversals"):
            w = measure(task, kind, options.episodes)
            print(
                f"{task:<16}{kind:<11}{w['v99']:>7.2f}/{w['vmax']:<7.2f}{w['a99']:>7.2f}/"
                f"{w['amax']:<7.2f}{w['h99']:>9.1f}/{w['hmax']:<9.1f}{w['speed']:>10.2f}"
                f"{w['fingers'] * 1000:>15.2f}"
            )
    print("\nmotion generator cost per control step (random actions)")
    for task in options.tasks:
        step, plan, follow = cost(task, options.episodes)
        print(
            f"{task:<16} step {step * 1e3:.2f} ms: planning {plan * 1e3:.2f} ms, sampling at the "
            f"substeps {follow * 1e3:.2f} ms ({(plan + follow) / step:.0%} of the step)"
        )


if __name__ == "__main__":
    main()
