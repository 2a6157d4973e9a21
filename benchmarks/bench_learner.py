"""Where a DDPG + HER epoch spends its time: updates, HER sampling, normalisation, env, DDS.

Run with ``./grasp bench learner [--task push] [--preset push] [--workers 2]``. Each part of the
training loop is timed on its own, in this process, on the task's real dimensions with a
replay buffer filled with random episodes; a sim node in its own process gives the cost of a
lockstep step through DDS. The parts are then weighted by how often one epoch of the preset
runs them, which gives the share of each in an epoch. A second table compares variants of the
gradient update (the dominant part) against the shipped one, measured alternately in the same
process: the update as it was before (critic weight gradients in the actor step), foreach
instead of fused Adam, bfloat16 autocast, actor steps every second update, torch threads, batch
sizes, ``torch.compile`` and, where a CUDA GPU is present, the update on it.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import subprocess
import time
from collections.abc import Callable
from contextlib import contextmanager, nullcontext
from pathlib import Path
from unittest import mock

import numpy as np
import rclpy
import torch
from ament_index_python.packages import get_package_prefix
from machine import reference_line

from grasp_interface.rewards import make_reward_fn
from grasp_learner import ddpg
from grasp_learner.config import make_config
from grasp_learner.ddpg import DDPGAgent
from grasp_learner.her import EpisodeBatch, HerReplayBuffer, TransitionBatch
from grasp_learner.ros_env import RosVecEnv
from grasp_runtime.domains import isolate
from grasp_sim.env import GoalEnvCore


def per_call(fn: Callable[[], object], seconds: float = 2.0) -> float:
    """Median seconds per call of ``fn`` over repeated timed blocks lasting about ``seconds``."""
    fn()  # warm-up: first allocations, lazy initialisation
    start = time.perf_counter()
    calls = 0
    while time.perf_counter() - start < seconds / 10:
        fn()
        calls += 1
    block = max(1, calls)
    samples = []
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline or len(samples) < 3:
        begin = time.perf_counter()
        for _ in range(block):
            fn()
        samples.append((time.perf_counter() - begin) / block)
    return float(np.median(samples))


def ros_step_time(task: str, steps: int) -> float:
    """Seconds per lockstep step through a sim node in its own process (reset included)."""
    sim_exe = Path(get_package_prefix("grasp_sim")) / "lib" / "grasp_sim" / "sim_node"
    sim = subprocess.Popen(
        [str(sim_exe), "--ros-args", "-p", f"task:={task}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    node = rclpy.create_node("bench_learner")
    try:
        env = RosVecEnv(node, [""], connect_timeout=30.0)
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, (steps, 1, env.spec.action_dim))
        env.reset([0])
        start = time.perf_counter()
        for i, action in enumerate(actions):
            if i % env.spec.max_episode_steps == 0:
                env.reset([i])
            env.step(action)
        elapsed = (time.perf_counter() - start) / steps
        env.close()
        return elapsed
    finally:
        node.destroy_node()
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=15)


def local_step_time(task: str, steps: int) -> float:
    """Seconds per step of the same task in this process (reset included)."""
    env = GoalEnvCore(task=task)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, env.spec.action_dim))
    env.reset(seed=0)
    start = time.perf_counter()
    for i, action in enumerate(actions):
        if i % env.spec.max_episode_steps == 0:
            env.reset(seed=i)
        env.step(action)
    elapsed = (time.perf_counter() - start) / steps
    env.close()
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="push")
    parser.add_argument("--preset", default=None, help="hyperparameter preset (default: task's)")
    parser.add_argument("--workers", type=int, default=2, help="environments per learner")
    parser.add_argument("--seconds", type=float, default=2.0, help="timing per measurement")
    parser.add_argument("--steps", type=int, default=1000, help="env steps per env measurement")
    parser.add_argument(
        "--demos",
        action="store_true",
        help="every update also draws demo_batch_size demonstration rows (as train --demos)",
    )
    options = parser.parse_args()
    domain, _lease = isolate()  # a ROS domain of its own, held until the benchmark ends
    print(f"ROS domain {domain}")
    config = make_config(options.preset or options.task, {})
    config = dataclasses.replace(config, n_workers=options.workers)
    torch.set_num_threads(config.torch_threads)

    spec = GoalEnvCore(task=options.task).spec
    horizon = spec.max_episode_steps
    reward_fn = make_reward_fn(spec.reward_type, spec.distance_threshold)
    rng = np.random.default_rng(0)
    n = options.workers

    def random_episodes(count: int) -> EpisodeBatch:
        return EpisodeBatch(
            obs=rng.normal(size=(count, horizon + 1, spec.observation_dim)).astype(np.float32),
            ag=rng.normal(size=(count, horizon + 1, spec.goal_dim)).astype(np.float32),
            g=rng.normal(size=(count, horizon, spec.goal_dim)).astype(np.float32),
            actions=rng.uniform(-1, 1, (count, horizon, spec.action_dim)).astype(np.float32),
        )

    buffer = HerReplayBuffer(
        spec.observation_dim,
        spec.goal_dim,
        spec.action_dim,
        horizon,
        config.buffer_size,
        reward_fn,
        config.future_p,
    )
    buffer.store_episodes(random_episodes(min(buffer.capacity, 2000)))
    agent = DDPGAgent(spec.observation_dim, spec.goal_dim, spec.action_dim, config)
    batch = buffer.sample(config.batch_size, rng)
    demo_batch = buffer.sample(config.demo_batch_size, rng) if options.demos else None
    sample_size = config.batch_size + (config.demo_batch_size if options.demos else 0)
    new = random_episodes(n)
    obs_now = rng.normal(size=(n, spec.observation_dim))
    goal_now = rng.normal(size=(n, spec.goal_dim))

    seconds = options.seconds
    rclpy.init()
    try:
        ros_step = ros_step_time(options.task, options.steps)
    finally:
        rclpy.shutdown()
    parts = {
        # name: (seconds per call, calls per epoch)
        "gradient update": (
            per_call(lambda: agent.update(batch, demo_batch), seconds),
            config.n_cycles * config.n_batches,
        ),
        "HER sampling": (
            per_call(lambda: buffer.sample(sample_size, rng), seconds),
            config.n_cycles * config.n_batches,
        ),
        "normaliser update": (
            per_call(
                lambda: agent.update_normalizers(*buffer.sample_for_normalizer(new, rng)), seconds
            ),
            config.n_cycles * config.n_rollouts_per_cycle,
        ),
        "target update": (per_call(agent.soft_update_targets, seconds), config.n_cycles),
        "policy (batched act)": (
            per_call(lambda: agent.act(obs_now, goal_now, False, rng), seconds),
            (config.n_cycles * config.n_rollouts_per_cycle + -(-config.n_test_rollouts // n))
            * horizon,
        ),
        "storing episodes": (
            per_call(lambda: buffer.store_episodes(new), seconds),
            config.n_cycles * config.n_rollouts_per_cycle,
        ),
    }
    # The learner waits for all its environments' steps; sim nodes run in parallel, so with
    # fewer cores than nodes the wait grows up to n times one step. Report the one-env cost.
    local = local_step_time(options.task, options.steps)
    env_calls = (
        config.n_cycles * config.n_rollouts_per_cycle + -(-config.n_test_rollouts // n)
    ) * horizon
    parts["env physics (1 env)"] = (local, env_calls)
    parts["DDS lockstep overhead"] = (max(0.0, ros_step - local), env_calls)

    total = sum(t * c for t, c in parts.values())
    print(
        f"\nOne epoch of preset '{options.preset or options.task}' on {options.task}, "
        f"{n} env(s), {config.torch_threads} torch thread(s), batch {config.batch_size}, "
        f"nets {list(config.hidden_sizes)}"
    )
    print(f"{'part':24s} {'per call':>10s} {'calls/epoch':>12s} {'s/epoch':>9s} {'share':>7s}")
    for name, (t, calls) in sorted(parts.items(), key=lambda item: -item[1][0] * item[1][1]):
        print(f"{name:24s} {t * 1e3:8.3f}ms {calls:12d} {t * calls:9.2f} {t * calls / total:7.1%}")
    print(f"{'total':24s} {'':10s} {'':12s} {total:9.2f}")
    steps = config.n_cycles * config.n_rollouts_per_cycle * horizon * n
    print(f"=> about {steps / total:.0f} env steps/s of training for this preset")
    print(reference_line())

    compare_updates(agent, config, buffer, rng, seconds, options.demos)


ROUNDS = 5
"""Rounds in which every update variant is timed once, in turn."""


def compare_updates(
    agent: DDPGAgent,
    config,
    buffer: HerReplayBuffer,
    rng: np.random.Generator,
    seconds: float,
    demos: bool,
) -> None:
    """Times variants of the gradient update against the shipped one, alternating in rounds.

    Every variant is a copy of ``agent`` (same weights) updated on fixed sampled batches, so
    only the way the update is computed differs: earlier forms of it, optimiser kernels,
    ``torch.compile``, delayed actor steps, thread counts, batch sizes and, when a CUDA GPU is
    present, the device. ms per update and samples per second (rows of the batch, replay and
    demonstration parts together) are the median of :data:`ROUNDS` rounds.
    """

    def sampled(batch_size: int) -> tuple[TransitionBatch, TransitionBatch | None]:
        demo = buffer.sample(config.demo_batch_size, rng) if demos else None
        return buffer.sample(batch_size, rng), demo

    def copy_of(base: DDPGAgent, **changes) -> DDPGAgent:
        twin = DDPGAgent(
            base.obs_normalizer.size,
            base.goal_normalizer.size,
            base.action_dim,
            dataclasses.replace(base.config, **changes),
        )
        twin.load_state_dict(base.state_dict())
        return twin

    # name: (update function, rows per update)
    variants: dict[str, tuple[Callable[[], object], int]] = {}

    def add(name: str, model: DDPGAgent, batch_size: int = config.batch_size, wrap=None) -> None:
        batch, demo = sampled(batch_size)
        rows = batch_size + (config.demo_batch_size if demos else 0)

        def run() -> object:
            if wrap is None:
                return model.update(batch, demo)
            with wrap():
                return model.update(batch, demo)

        variants[name] = (run, rows)

    add("shipped update", agent)
    # Before: the actor step's backward pass also computed the critic's weight gradients.
    add(
        "critic grads in actor step",
        copy_of(agent),
        wrap=lambda: mock.patch.object(ddpg, "frozen_parameters", lambda _: nullcontext()),
    )
    foreach = copy_of(agent)
    foreach.actor_optim = torch.optim.Adam(
        foreach.actor.parameters(), lr=config.actor_lr, foreach=True
    )
    foreach.critic_optim = torch.optim.Adam(
        foreach.critic.parameters(), lr=config.critic_lr, foreach=True
    )
    add("foreach Adam (not fused)", foreach)
    add("bf16 autocast", copy_of(agent), wrap=lambda: torch.autocast("cpu", dtype=torch.bfloat16))
    add("actor step every 2nd", copy_of(agent, actor_update_interval=2))
    threads = config.torch_threads
    other_threads = 2 if threads == 1 else 1

    @contextmanager
    def other_thread_count():
        torch.set_num_threads(other_threads)
        try:
            yield
        finally:
            torch.set_num_threads(threads)

    add(f"{other_threads} torch thread(s)", copy_of(agent), wrap=other_thread_count)
    for batch_size in (128, 512, 1024):
        add(f"batch {batch_size}", copy_of(agent), batch_size=batch_size)
    compiled = copy_of(agent)
    try:
        for name in ("actor", "critic", "actor_target", "critic_target"):
            setattr(compiled, name, torch.compile(getattr(compiled, name)))
        start = time.perf_counter()
        batch, demo = sampled(config.batch_size)
        compiled.update(batch, demo)
        compiled.update(batch, demo)
        print(f"torch.compile: first two updates took {time.perf_counter() - start:.1f} s")
        add("torch.compile (inductor)", compiled)
    except Exception as error:  # report it and go on: compilation needs a working toolchain
        print(f"torch.compile: failed ({type(error).__name__}: {str(error).splitlines()[0]})")
    if torch.cuda.is_available():
        on_gpu = copy_of(agent, device="cuda")

        def synchronised() -> object:
            stats = on_gpu.update(*sampled_gpu)
            torch.cuda.synchronize()
            return stats

        sampled_gpu = sampled(config.batch_size)
        variants[f"cuda ({torch.cuda.get_device_name()})"] = (
            synchronised,
            config.batch_size + (config.demo_batch_size if demos else 0),
        )
    else:
        print("no CUDA GPU here: the device variant is skipped")

    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(ROUNDS):
        for name, (fn, _) in variants.items():
            times[name].append(per_call(fn, seconds / 2))
    base = float(np.median(times["shipped update"]))
    print(
        f"\n{'update variant':28s} {'ms/update':>10s} {'samples/s':>10s} {'vs shipped':>11s}"
        f"   (batch {config.batch_size}{f' + {config.demo_batch_size} demo' if demos else ''})"
    )
    for name, samples in times.items():
        t = float(np.median(samples))
        rows = variants[name][1]
        print(f"{name:28s} {t * 1e3:10.2f} {rows / t:10.0f} {base / t:10.2f}x")
    print(f"(median of {ROUNDS} alternating rounds; 'vs shipped' is updates per second against it)")


if __name__ == "__main__":
    main()
