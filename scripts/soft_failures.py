"""Where a soft policy fails: a trained run's policy, in-process, on held-out episodes. Every
damaged episode is sorted by the rule that broke first and, for a squeeze, by whether the fruit
was in the air (the grip's doing) or pressed onto the table by a pad (the arm's doing); every
other failure by what the hand did: it never held the fruit (both pads touching at once), held
it and lost it, or held it to the end short of the goal.

Usage (in ``./grasp shell``)::

    python scripts/soft_failures.py RUN_DIR [--soft-object produce/peach] [--episodes 100]
        [--seed 12345] [--policy run|latest|averaged]

The episodes are those ``evaluate`` scores against one sim node with ``seed:=12345`` (its reset
seeds drawn as it draws them, never a training seed), on the gymnasium env in the robot base
frame, as the sim node serves it; the sim node's other parameters are the run's first
environment's.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from grasp_learner.rollouts import SEED_BOUND, evaluation_rngs
from grasp_learner.run_agent import POLICIES, agent_for, policy_overrides
from grasp_learner.run_dir import MANIFEST_FILE
from grasp_sim.gym_env import GraspGoalEnv

HELD_OUT_SEED = 12345


def kind(reason: str) -> str:
    """The damage's class: its rule, and where the fruit was when a squeeze broke it."""
    rule = reason.split(":", 1)[0]
    if rule in ("pressure", "force"):
        return f"{rule}, {'pressed onto the table' if 'onto the table' in reason else 'in the air'}"
    return rule


def miss(held_ever: bool, held_at_end: bool) -> str:
    """What the hand did in an undamaged episode that missed its goal."""
    if not held_ever:
        return "never held"
    return "held to the end, short of the goal" if held_at_end else "held, then lost"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--soft-object", help="the object to score on (default: the run's)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="evaluate's seed")
    parser.add_argument(
        "--policy",
        choices=["run", *POLICIES],
        default="run",
        help="the weights to act with, as evaluate's policy parameter (run: the run's choice)",
    )
    options = parser.parse_args(argv)
    manifest = json.loads((options.run_dir / MANIFEST_FILE).read_text())
    trained = manifest["environments"][0]["parameters"]
    soft_object = options.soft_object or trained.get("soft_object") or None
    env = GraspGoalEnv(
        task=trained["task"],
        reward_type=trained["reward_type"],
        control_mode=trained["control_mode"],
        soft_object=soft_object,
        grip_goal=bool(trained.get("grip_goal", False)),
    )
    try:
        layout = env.backend.observation_layout()
        agent = agent_for(options.run_dir, env.task_spec, layout, policy_overrides(options.policy))
        seed_rng, rng = evaluation_rngs(options.seed)
        kinds: Counter[str] = Counter()
        misses: Counter[str] = Counter()
        peaks, successes = [], []
        for _ in range(options.episodes):
            # One environment: a batch of one seed, as evaluate draws it.
            obs, _ = env.reset(seed=int(seed_rng.integers(0, SEED_BOUND, size=1)[0]))
            held_ever = held = False
            while True:
                action = agent.act(obs["observation"][None], obs["desired_goal"][None], True, rng)
                obs, _, terminated, truncated, info = env.step(action[0])
                held = all(pad.contact_count > 0 for pad in env.backend.tactile())
                held_ever |= held
                if terminated or truncated:
                    break
            damage = env.backend.damage()
            successes.append(bool(info["is_success"]))
            peaks.append(damage.peak_force)
            if damage.damaged:
                kinds[kind(damage.reason)] += 1
            elif not successes[-1]:
                misses[miss(held_ever, held)] += 1
    finally:
        env.close()
    n = options.episodes
    print(
        f"{options.run_dir.name} on {soft_object or trained['task']}: {n} episodes, "
        f"seed {options.seed}, policy {options.policy}"
    )
    print(
        f"success {np.mean(successes):.2f}, damaged {sum(kinds.values()) / n:.2f}, "
        f"mean peak pad force {np.mean(peaks):.1f} N (median {np.median(peaks):.1f})"
    )
    for name, count in kinds.most_common():
        print(f"  damaged, {name}: {count / n:.2f}")
    for name, count in misses.most_common():
        print(f"  undamaged, {name}: {count / n:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
