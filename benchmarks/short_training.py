"""One short training run through ROS, for benchmarks that compare variants of it.

``scripts/run_local.py`` starts the sim node(s) and the learner as separate processes over DDS;
the run's ``progress.csv`` then gives its speed. Start-up and connection are not in the
numbers: the learner's clock starts with training.
"""

from __future__ import annotations

import csv
import json
import re
import signal
import statistics
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from grasp_learner.run_agent import POLICIES
from grasp_learner.run_dir import PROGRESS_FILE

ROOT = Path(__file__).resolve().parents[1]


def short_training(
    task: str,
    params: list[str],
    runs_dir: Path,
    launcher_args: list[str] | None = None,
    resume: Path | None = None,
) -> dict[str, float]:
    """Runs one training to its end and returns its last progress row.

    Args:
        task: The sim nodes' task; the learner uses the task's preset unless ``params`` name one.
        params: Learner parameters, ``name:=value`` (``n_epochs:=...`` keeps it short).
        runs_dir: An empty directory for the run, or the one that holds ``resume``.
        launcher_args: Options of ``run_local.py`` before the task (``--envs 2``, ``--record``).
        resume: A run directory in ``runs_dir`` with a checkpoint: continue it exactly
            (``train --resume``) to the end ``params`` set, instead of starting a new run. Its
            saved hyperparameters stand; of ``params`` only those a resume may change count.

    Returns:
        The last epoch's record, as floats: ``env_steps_per_s``, ``updates``, ``wall_time``...
    """
    start = ["--resume", str(resume)] if resume is not None else []
    command = [
        sys.executable, str(ROOT / "scripts" / "run_local.py"), *(launcher_args or []), *start,
        "--task", task, f"preset:={task}", "success_target:=none", f"runs_dir:={runs_dir}",
        *params,
    ]  # fmt: skip
    runs_dir.mkdir(parents=True, exist_ok=True)
    log = runs_dir / "launcher.log"  # what the nodes said, for when a run fails
    with log.open("a" if resume is not None else "w") as output:
        launcher = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT)
        try:
            status = launcher.wait()
        except KeyboardInterrupt:
            # subprocess.run would kill the launcher a quarter of a second after a Ctrl-C,
            # leaving its nodes (each in a session of its own) running without it. The launcher
            # takes one stop signal (a terminal's Ctrl-C may have sent it already) and stops
            # them in a bounded time; the run's last checkpoint is then what a resume continues.
            launcher.send_signal(signal.SIGINT)
            launcher.wait()
            raise
    if status:
        tail = "".join(log.read_text(errors="replace").splitlines(keepends=True)[-20:])
        raise RuntimeError(f"training exited with status {status} (log {log}):\n{tail}")
    (progress,) = runs_dir.glob(f"*/{PROGRESS_FILE}")
    last = list(csv.DictReader(progress.open()))[-1]
    return {key: float(value) for key, value in last.items() if value != ""}


HELD_OUT_FILE = "held_out.txt"
"""What :func:`held_out` leaves in the run directory: the commands it ran and the scores printed."""

HELD_OUT_SEED = 12345
"""First seed of the held-out test episodes: training runs draw their episodes from their own
seed's stream (seeds 0, 1, 2, ...), never from this one's."""

VALIDATION_SEED = 777
"""First seed of the validation episodes, for choosing between variants (a setting, a run's
weights) without looking at the held-out episodes that then score the choice; neither a training
seed nor :data:`HELD_OUT_SEED`."""
VALIDATION_EPISODES = 300
"""Validation episodes per score: three times the held-out set, as choices between variants that
differ by a few points need."""


def held_out_success(
    run_dir: Path,
    task: str,
    episodes: int = 100,
    seed: int = HELD_OUT_SEED,
    eval_params: Sequence[str] = (),
    record: str = HELD_OUT_FILE,
) -> float:
    """Success rate of a run's saved policy on held-out episodes (:func:`held_out`)."""
    return held_out(
        run_dir, task, episodes=episodes, seed=seed, eval_params=eval_params, record=record
    )["success"]


def held_out(
    run_dir: Path,
    task: str,
    sim_params: Sequence[str] = (),
    episodes: int = 100,
    seed: int = HELD_OUT_SEED,
    eval_params: Sequence[str] = (),
    record: str = HELD_OUT_FILE,
) -> dict[str, float]:
    """Scores a run's saved policy on held-out episodes through a fresh sim node.

    The same as ``ros2 run grasp_learner evaluate RUN_DIR --ros-args -p episodes:=100 -p
    seed:=12345`` (and ``eval_params``, e.g. ``policy:=averaged``) against ``ros2 run grasp_sim
    sim_node --ros-args -p task:=TASK`` (and ``sim_params``, ``name:=value`` each, e.g.
    ``soft_object:=tomato``).

    The commands and the scores they printed are kept in the run directory's ``record`` file
    (``held_out.txt``), to travel with the run's other files.

    Returns:
        ``success`` (rate), and where the object can be damaged ``damage_rate`` and
        ``mean_peak_force`` (N, the mean over episodes of each episode's peak pad force).

    Raises:
        RuntimeError: If the evaluation fails or prints no success rate.
    """
    lib = Path(get_package_prefix("grasp_sim")) / "lib"
    params = [arg for param in [f"task:={task}", *sim_params] for arg in ("-p", param)]
    sim = subprocess.Popen(
        [str(lib / "grasp_sim" / "sim_node"), "--ros-args", *params],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        evaluate = Path(get_package_prefix("grasp_learner")) / "lib" / "grasp_learner" / "evaluate"
        evaluation = [f"episodes:={episodes}", f"seed:={seed}", *eval_params]
        result = subprocess.run(
            [str(evaluate), str(run_dir), "--ros-args",
             *[arg for param in evaluation for arg in ("-p", param)]],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
    finally:
        sim.send_signal(signal.SIGINT)
        try:
            sim.wait(timeout=15)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.wait()
    match = re.search(r"success rate ([0-9.]+) over (\d+) episodes", result.stdout)
    if result.returncode != 0 or match is None:
        raise RuntimeError(
            f"evaluate {run_dir} failed ({result.returncode}): {result.stderr[-500:]}"
        )
    shown = _shown_path(run_dir)
    scored = re.compile(r" over \d+ episodes$")
    summary = [line for line in result.stdout.splitlines() if scored.search(line)]
    (run_dir / record).write_text(
        f"$ ros2 run grasp_sim sim_node --ros-args {' '.join(params)} &\n"
        f"$ ros2 run grasp_learner evaluate {shown} --ros-args "
        + " ".join(f"-p {param}" for param in evaluation)
        + "\n"
        + "".join(f"{line}\n" for line in summary)
    )
    scores = {"success": float(match.group(1))}
    for key, pattern in (
        ("damage_rate", r"damage rate ([0-9.]+) over"),
        ("mean_peak_force", r"mean peak force ([0-9.]+) N over"),
    ):
        found = re.search(pattern, result.stdout)
        if found:
            scores[key] = float(found.group(1))
    return scores


def own_policy(run_dir: Path) -> str:
    """The key of POLICIES that a run acts with by its own config (its ``averaged_policy``)."""
    hyperparameters = json.loads((run_dir / "config.json").read_text())["hyperparameters"]
    averaged = bool(hyperparameters.get("averaged_policy", False))
    (policy,) = [name for name, means_averaged in POLICIES.items() if means_averaged == averaged]
    return policy


def scores_by_policy(
    run_dir: Path,
    task: str,
    sim_params: Sequence[str] = (),
    episodes: int = 100,
    seed: int = HELD_OUT_SEED,
    record: str = "held_out",
    own: dict[str, float] | None = None,
) -> dict[str, dict[str, float]]:
    """:func:`held_out` scores of a run with each of ``evaluate``'s POLICIES (the weights it can
    act with), each kept in ``RECORD_POLICY.txt``.

    ``own``, where given, is the score the run's own policy (its ``averaged_policy``) already
    has on these episodes: that policy is not evaluated again.
    """
    scores = {}
    for policy in POLICIES:
        if own is not None and policy == own_policy(run_dir):
            scores[policy] = own
        else:
            scores[policy] = held_out(
                run_dir,
                task,
                sim_params,
                episodes=episodes,
                seed=seed,
                eval_params=[f"policy:={policy}"],
                record=f"{record}_{policy}.txt",
            )
    return scores


def validation_by_policy(
    run_dir: Path, task: str, sim_params: Sequence[str] = ()
) -> dict[str, float]:
    """The success on VALIDATION_EPISODES validation episodes (VALIDATION_SEED) with each of
    ``evaluate``'s POLICIES, each kept in ``validation_POLICY.txt``.
    """
    scores = scores_by_policy(
        run_dir, task, sim_params, VALIDATION_EPISODES, VALIDATION_SEED, "validation"
    )
    return {policy: score["success"] for policy, score in scores.items()}


def validation_pick(runs: list[dict]) -> str | None:
    """The weights whose median validation success (``validation_by_policy``) over ``runs`` is
    highest (the latest on a tie); ``None`` unless every run was validated.
    """
    if not all("validation_by_policy" in run for run in runs):
        return None
    medians = {
        policy: statistics.median(run["validation_by_policy"][policy] for run in runs)
        for policy in POLICIES
    }
    return max(POLICIES, key=lambda policy: (medians[policy], policy == "latest"))


def _shown_path(path: Path) -> Path:
    """``path`` as a command run from the current directory would name it: relative where it can."""
    try:
        return path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return path


def quartiles(values: list[float]) -> tuple[float, float, float]:
    """25th, 50th and 75th percentiles (inclusive method; a single value is all three)."""
    if len(values) == 1:
        return values[0], values[0], values[0]
    low, median, high = statistics.quantiles(values, n=4, method="inclusive")
    return low, median, high


def result_groups(work: Path, results: dict[str, list[dict]]) -> dict[str, list[Path]]:
    """The run directories of each setting's results (``work/SETTING-seedN/RUN``), for a plot."""
    return {
        name: [work / f"{name}-seed{run['seed']}" / run["run_dir"] for run in runs]
        for name, runs in results.items()
    }
