"""Push at equal env steps: what made the report's 8 workers necessary, and which settings matter.

The report trained DDPG + HER with 8 MPI workers whose gradients were averaged: every update
saw 8 x 256 transitions, and the workers collected 8 times the episodes per cycle. This
benchmark separates the factors on Push at equal env steps (``--env-steps``, 150k by default),
each setting with ``--seeds`` seeds through the sim nodes over DDS. The report's open question
(its section 7), the default ``--settings``:

=================  ===========================================================================
``today``          one learner, batch 256, 40 updates per cycle (Table 11's values: the
                   ``push`` preset before contact starts, as every setting of this table and
                   the next)
``batch_2048``     one learner, batch 2048: the averaged gradient of 8 workers, from one buffer
                   (2 torch threads: the update is the bottleneck here, not the sim nodes)
``updates_x2``     one learner, 80 updates per cycle: twice the updates per env step
``learners_2``     2 data-parallel learners (one sim node each), gradients averaged
``hidden_2x16``    one learner with the report's unparallelised networks (its Table 10: 2
                   layers of 16 units, against Table 11's 3 of 256 with the 8 workers)
=================  ===========================================================================

Learner settings that differ between the paper's Table 11 and later DDPG + HER code (mrl's
benchmarks use all three), each against ``today``:

=================  ===========================================================================
``layer_norm``     layer normalisation of every hidden layer of both networks
``action_l2_0.01`` action L2 weight 0.01 instead of 1.0 (the actions' penalty in the actor loss)
``explore_less``   random-action rate 0.2 and noise 0.1 instead of 0.3 and 0.2
``mrl``            all three together
=================  ===========================================================================

The exploration lever (as grasp starts are for PickAndPlace), against ``today``:

===========================  =================================================================
``contact_starts``           the ``push`` preset as it first shipped: half the training
                             episodes start with the closed gripper beside the cube
                             (``contact_start_fraction`` 0.5; test episodes never do), 40
                             updates per cycle; every later setting changes it
``contact_updates_x2``       contact starts and 80 updates per cycle
``contact_0.8``              four in five training episodes start beside the cube
``contact_polyak_0.8``       contact starts, and targets that move 20 % of the way to the
                             networks at each cycle's end instead of 5 % (a target lag of ~5
                             cycles, not ~20)
``contact_critic_x4``        contact starts, 160 critic updates per cycle and an actor step in
                             every second one (80 actor steps per cycle)
``contact_x2_explore_less``  contact starts, 80 updates per cycle, random-action rate 0.2 and
                             noise 0.1: less exploration once the cube moves anyway
``contact_aimed_x2``         contact starts, 80 updates per cycle, and half the contact starts
                             on the side of the cube away from the goal (the sim nodes'
                             ``contact_start_aim`` 0.5)
``contact_x2_movement``      contact starts, 80 updates per cycle, and half of every batch drawn
                             from episodes in proportion to how far their cube moved
                             (``movement_priority`` 0.5): the ``push`` preset before layer
                             normalisation
``contact_x2_movement_0.8``  the same with four in five of every batch drawn by movement
``contact_x2_move_explore``  ``contact_x2_movement`` with more exploration: random-action rate
                             0.4 and noise 0.3 instead of 0.3 and 0.2
``contact_x2_move_l2_0.1``   ``contact_x2_movement`` with action L2 weight 0.1 instead of 1.0
``contact_x2_move_b512``     ``contact_x2_movement`` with batches of 512 transitions instead of
                             256 (2 torch threads, as ``batch_2048``)
``contact_x2_slow_targets``  ``contact_x2_movement`` with targets that move 2 % of the way to
                             the networks at each cycle's end instead of 5 %
``contact_x2_half_cycles``   ``contact_x2_movement`` in cycles of half the size: one rollout
                             per environment and 40 updates, 100 cycles an epoch (the same
                             updates per env step; policy and targets refreshed twice as often)
``contact_x2_gamma_0.95``    ``contact_x2_movement`` with discount 0.95 instead of 0.98 (the
                             critic looks ~20 steps ahead, not ~50; rl-zoo's value for the
                             panda tasks)
``contact_x2_n_step_3``      ``contact_x2_movement`` with 3-step returns (``n_step`` 3, as
                             multi-step HER): reward travels 3 steps back per update
``contact_x2_twin_critics``  ``contact_x2_movement`` with twin critics (clipped double Q, as in
                             TD3) against a single critic's overestimation
``contact_twin_critic_x4``   ``contact_x2_twin_critics`` with 160 critic updates per cycle and
                             an actor step in every second one (as ``contact_critic_x4``): the
                             higher update ratio that clipped double Q is meant to allow
``contact_x2_layer_norm``    ``contact_x2_movement`` with layer normalisation of every hidden
                             layer of both networks (as ``layer_norm``, which ran without
                             contact starts)
``contact_x2_ln_averaged``   ``contact_x2_layer_norm`` tested with the averaged weights
                             (``averaged_policy``): the ``push`` preset on the arm before the
                             limits. It trains as ``contact_x2_layer_norm`` does, whose runs
                             are scored both ways
``episodes_4s``              the ``push`` preset now, on the arm within the Panda's limits in
                             100-step episodes: ``contact_x2_ln_averaged`` in 25 cycles of 160
                             updates an epoch (10k env steps, 0.4 updates per env step)
``episodes_4s_correlated``   ``episodes_4s`` with exploration noise correlated from step to
                             step (``noise_correlation`` 0.9) and action L2 weight 0.1
===========================  =================================================================

Every run is scored on 100 held-out episodes (seed 12345, never a training seed), twice: with
the actor's latest weights and with the averaged ones (its target actor, ``evaluate -p
policy:=averaged``; the learner's ``averaged_policy``). The run's own choice is its
``held_out_success``; a result written before both were scored gets the other one added when
the benchmark reads it. With ``--validate`` every run is also scored with both weights on 300
validation episodes (seed 777, neither a training seed nor the held-out one), and the table says
which weights the validation episodes pick for each setting: a choice made without the held-out
episodes that then score it. It prints a table (median and interquartile range over the seeds of the
held-out success of both policies, wall-clock, updates) with this machine's reference speed,
and writes the curves (median + IQR of the per-epoch test success against env steps) to
``--plot``. Each run lives in ``--work`` under its setting and seed; a run whose directory holds
a finished evaluation is not run again, and a run that was stopped (Ctrl-C, the end of a
session) continues from its last checkpoint exactly (``train --resume``), so the benchmark can
be continued where it stopped, or a setting added later::

    ./grasp bench push --work runs/push --plot docs/figures/push_workers.png
    ./grasp bench push --work runs/push --settings mrl layer_norm --seeds 0 1 2
    ./grasp bench push --work runs/push --settings contact_twin_critic_x4 --seeds 0 1 2 --validate
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import sys
import time
from pathlib import Path

import yaml
from machine import reference_line
from short_training import (
    VALIDATION_EPISODES,
    VALIDATION_SEED,
    held_out_success,
    quartiles,
    result_groups,
    scores_by_policy,
    short_training,
    validation_by_policy,
    validation_pick,
)

from grasp_learner.config import make_config
from grasp_learner.plot import plot_groups
from grasp_learner.run_agent import POLICIES
from grasp_runtime.domains import isolate
from grasp_sim.tasks import Push

TASK = "push"
ENVS = 2
# Every setting is a change to the push preset as it first shipped with contact starts (50
# cycles of 40 updates an epoch, uniform batches), written out here so that a later preset does
# not change what an earlier setting measured. Those settings were measured on the arm before
# the Panda's limits, in 50-step episodes; Push episodes now last 100 steps, so an epoch of 50
# cycles holds 20k env steps (each run still gets the budget's env steps: epochs_for).
CONTACT_PRESET = {
    "contact_start_fraction": "0.5",
    "n_cycles": "50",
    "n_batches": "40",
    "movement_priority": "0",
}


def changed(*params: str) -> list[str]:
    """Learner parameters of CONTACT_PRESET with ``params`` (``name:=value``) changed."""
    values = dict(CONTACT_PRESET)
    for param in params:
        name, value = param.split(":=", 1)
        values[name] = value
    return [f"{name}:={value}" for name, value in values.items()]


# The push preset as it was before contact starts (Table 11's values): the baseline of the
# workers question and of the later code's settings.
WITHOUT_CONTACT = ["contact_start_fraction:=0"]
MRL = ["layer_norm:=true", "action_l2:=0.01", "random_eps:=0.2", "noise_eps:=0.1"]
MOVEMENT_X2 = ["n_batches:=80", "movement_priority:=0.5"]
EPISODES_4S = [
    *MOVEMENT_X2,
    "layer_norm:=true",
    "averaged_policy:=true",
    "n_cycles:=25",
    "n_batches:=160",
]
SETTINGS: dict[str, tuple[list[str], list[str]]] = {
    # name: (learner parameters, launcher options)
    "today": (changed(*WITHOUT_CONTACT), []),
    # At batch 2048 the update, not the sim nodes, holds the run up (117 ms an update on one
    # thread, against 2 % of a core for each sim node), so it gets the otherwise idle second
    # core: threads change the wall-clock, not the algorithm.
    "batch_2048": (changed(*WITHOUT_CONTACT, "batch_size:=2048", "torch_threads:=2"), []),
    "updates_x2": (changed(*WITHOUT_CONTACT, "n_batches:=80"), []),
    "learners_2": (changed(*WITHOUT_CONTACT), ["--learners", "2"]),
    "hidden_2x16": (changed(*WITHOUT_CONTACT, "hidden_sizes:=[16,16]"), []),
    "layer_norm": (changed(*WITHOUT_CONTACT, "layer_norm:=true"), []),
    "action_l2_0.01": (changed(*WITHOUT_CONTACT, "action_l2:=0.01"), []),
    "explore_less": (changed(*WITHOUT_CONTACT, "random_eps:=0.2", "noise_eps:=0.1"), []),
    "mrl": (changed(*WITHOUT_CONTACT, *MRL), []),
    "contact_starts": (changed(), []),
    "contact_updates_x2": (changed("n_batches:=80"), []),
    "contact_0.8": (changed("contact_start_fraction:=0.8"), []),
    "contact_polyak_0.8": (changed("polyak:=0.8"), []),
    "contact_critic_x4": (changed("n_batches:=160", "actor_update_interval:=2"), []),
    "contact_x2_explore_less": (changed("n_batches:=80", "random_eps:=0.2", "noise_eps:=0.1"), []),
    "contact_aimed_x2": (changed("n_batches:=80"), ["--sim-param", "contact_start_aim:=0.5"]),
    "contact_x2_movement": (changed(*MOVEMENT_X2), []),
    "contact_x2_movement_0.8": (changed(*MOVEMENT_X2, "movement_priority:=0.8"), []),
    "contact_x2_move_explore": (changed(*MOVEMENT_X2, "random_eps:=0.4", "noise_eps:=0.3"), []),
    "contact_x2_move_l2_0.1": (changed(*MOVEMENT_X2, "action_l2:=0.1"), []),
    "contact_x2_move_b512": (changed(*MOVEMENT_X2, "batch_size:=512", "torch_threads:=2"), []),
    "contact_x2_slow_targets": (changed(*MOVEMENT_X2, "polyak:=0.98"), []),
    "contact_x2_half_cycles": (
        changed(*MOVEMENT_X2, "n_rollouts_per_cycle:=1", "n_cycles:=100", "n_batches:=40"),
        [],
    ),
    "contact_x2_gamma_0.95": (changed(*MOVEMENT_X2, "gamma:=0.95"), []),
    "contact_x2_n_step_3": (changed(*MOVEMENT_X2, "n_step:=3"), []),
    "contact_x2_twin_critics": (changed(*MOVEMENT_X2, "twin_critics:=true"), []),
    "contact_twin_critic_x4": (
        changed(*MOVEMENT_X2, "twin_critics:=true", "n_batches:=160", "actor_update_interval:=2"),
        [],
    ),
    "contact_x2_layer_norm": (changed(*MOVEMENT_X2, "layer_norm:=true"), []),
    # The push preset as it shipped on the arm before the limits.
    "contact_x2_ln_averaged": (
        changed(*MOVEMENT_X2, "layer_norm:=true", "averaged_policy:=true"),
        [],
    ),
    # On the arm within the limits, in 100-step episodes: the push preset now (half the
    # cycles, of twice the updates: 10k env steps and 0.4 updates per env step as before).
    "episodes_4s": (changed(*EPISODES_4S), []),
    # The same with correlated exploration noise and a tenth of the action penalty.
    "episodes_4s_correlated": (
        changed(*EPISODES_4S, "noise_correlation:=0.9", "action_l2:=0.1"),
        [],
    ),
}
WORKERS_QUESTION = ["today", "batch_2048", "updates_x2", "learners_2", "hidden_2x16"]
RESULT_FILE = "result.json"


def epochs_for(env_steps: int, name: str) -> int:
    """Epochs of a setting that collect ``env_steps`` with ENVS environments."""
    params, _launcher = SETTINGS[name]
    overrides = {key: yaml.safe_load(value) for key, value in (p.split(":=", 1) for p in params)}
    config = make_config(TASK, overrides)
    per_epoch = config.n_cycles * config.n_rollouts_per_cycle * ENVS * Push.max_episode_steps
    return max(1, math.ceil(env_steps / per_epoch))


def resumable(directory: Path) -> Path | None:
    """The run in a setting's directory that was stopped after a checkpoint, if there is one."""
    runs = [path.parent for path in directory.glob("*/config.json")]
    if len(runs) == 1 and any(runs[0].glob("checkpoint*.pt")):
        return runs[0]
    return None


def run_setting(name: str, seed: int, epochs: int, work: Path, validate: bool = False) -> dict:
    """Trains and evaluates one setting and seed, or reads the result of an earlier call and
    adds the scores it lacks.
    """
    directory = work / f"{name}-seed{seed}"
    result_path = directory / RESULT_FILE
    if result_path.is_file():
        result = json.loads(result_path.read_text())
        run_dir = directory / result["run_dir"]
    else:
        run_dir, result = train_setting(name, seed, epochs, directory)
    lacking = "held_out_by_policy" not in result
    if lacking:
        result = score_policies(run_dir, result)
    if validate and "validation_by_policy" not in result:
        result = {**result, "validation_by_policy": validation_by_policy(run_dir, TASK)}
        lacking = True
    if lacking:
        result_path.write_text(json.dumps(result, indent=2) + "\n")
    return result


def train_setting(name: str, seed: int, epochs: int, directory: Path) -> tuple[Path, dict]:
    """Trains one setting and seed in ``directory`` (continuing a stopped run there) and scores
    it on the held-out episodes with its own weights.
    """
    earlier = resumable(directory)
    if earlier is None and directory.exists():  # stopped before its first checkpoint
        shutil.rmtree(directory)
    directory.mkdir(parents=True, exist_ok=True)
    params, launcher = SETTINGS[name]
    if earlier is not None:
        print(f"  {name:14s} seed {seed}: continuing {earlier}", flush=True)
    start = time.perf_counter()
    last = short_training(
        TASK,
        [f"n_epochs:={epochs}", f"seed:={seed}", *params],
        directory,
        ["--envs", str(ENVS), *launcher],
        resume=earlier,
    )
    (run_dir,) = [path.parent for path in directory.glob("*/config.json")]
    return run_dir, {
        "setting": name,
        "seed": seed,
        "run_dir": run_dir.name,
        "env_steps": int(last["env_steps"]),
        "updates": int(last["updates"]),
        "train_wall_s": last["wall_time"],
        "launch_wall_s": time.perf_counter() - start,
        "held_out_success": held_out_success(run_dir, TASK),
    }


def score_policies(run_dir: Path, result: dict) -> dict:
    """``result`` with ``held_out_by_policy``: the held-out success with each of ``evaluate``'s
    POLICIES (the run's own from ``held_out_success``, the other kept in ``held_out_POLICY.txt``).
    """
    own = {"success": result["held_out_success"]}
    scores = scores_by_policy(run_dir, TASK, own=own)
    return {**result, "held_out_by_policy": {p: score["success"] for p, score in scores.items()}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=Path("runs/push"), help="runs go here")
    parser.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=WORKERS_QUESTION)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--env-steps", type=int, default=150_000)
    parser.add_argument("--plot", type=Path, help="PNG of the curves (median + IQR per setting)")
    parser.add_argument(
        "--validate",
        action="store_true",
        help=f"score every run on {VALIDATION_EPISODES} validation episodes (seed "
        f"{VALIDATION_SEED}) with both weights too, to pick the weights without the held-out ones",
    )
    options = parser.parse_args(argv)
    domain, _lease = isolate()  # a ROS domain of its own, held until the benchmark ends
    print(f"ROS domain {domain}")
    print(reference_line())
    print(f"{TASK}: {options.env_steps} env steps per run, {ENVS} sim nodes")
    results: dict[str, list[dict]] = {}
    for name in options.settings:
        epochs = epochs_for(options.env_steps, name)
        print(f"{name}: {epochs} epoch(s)")
        for seed in options.seeds:
            result = run_setting(name, seed, epochs, options.work, options.validate)
            results.setdefault(name, []).append(result)
            latest, averaged = (result["held_out_by_policy"][policy] for policy in POLICIES)
            validation = result.get("validation_by_policy")
            validated = (
                ", validation {:.2f} and {:.2f}".format(*(validation[p] for p in POLICIES))
                if validation
                else ""
            )
            print(
                f"  {name:14s} seed {seed}: held-out success {latest:.2f} (latest weights), "
                f"{averaged:.2f} (averaged){validated}, "
                f"{result['env_steps']} env steps, {result['updates']} updates, "
                f"{result['train_wall_s'] / 60:.1f} min",
                flush=True,
            )
    print(
        "\n| setting | seeds | held-out success, median [IQR]: latest weights | averaged | "
        "weights the validation episodes pick | env steps | updates | wall-clock (min, median) |"
        "\n|---|---|---|---|---|---|---|---|"
    )
    for name, runs in results.items():
        columns = []
        for policy in POLICIES:
            low, median, high = quartiles([run["held_out_by_policy"][policy] for run in runs])
            columns.append(f"{median:.2f} [{low:.2f}, {high:.2f}]")
        minutes = statistics.median(run["train_wall_s"] / 60 for run in runs)
        print(
            f"| {name} | {len(runs)} | {' | '.join(columns)} | {validation_pick(runs) or '-'} | "
            f"{runs[0]['env_steps']} | {runs[0]['updates']} | {minutes:.1f} |"
        )
    if options.plot is not None:
        plot_groups(
            result_groups(options.work, results),
            options.plot,
            x_axis="env_steps",
            title=f"Push: per-epoch test success (10 episodes), {len(options.seeds)} seed(s) each",
        )
        print(f"wrote {options.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
