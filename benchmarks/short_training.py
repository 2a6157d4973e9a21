"""One short training run through ROS, for benchmarks that compare variants of it.

``scripts/run_local.py`` starts the sim node(s) and the learner as separate processes over DDS;
the run's ``progress.csv`` then gives its speed. Start-up and connection are not in the
numbers: the learner's clock starts with training.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

from grasp_learner.run_dir import PROGRESS_FILE

ROOT = Path(__file__).resolve().parents[1]


def short_training(
    task: str,
    params: list[str],
    runs_dir: Path,
    launcher_args: list[str] | None = None,
) -> dict[str, float]:
    """Runs one training to its end and returns its last progress row.

    Args:
        task: The sim nodes' task; the learner uses the task's preset unless ``params`` name one.
        params: Learner parameters, ``name:=value`` (``n_epochs:=...`` keeps it short).
        runs_dir: An empty directory for the run.
        launcher_args: Options of ``run_local.py`` before the task (``--envs 2``, ``--record``).

    Returns:
        The last epoch's record, as floats: ``env_steps_per_s``, ``updates``, ``wall_time``...
    """
    command = [
        sys.executable, str(ROOT / "scripts" / "run_local.py"), *(launcher_args or []),
        "--task", task, f"preset:={task}", "success_target:=none", f"runs_dir:={runs_dir}",
        *params,
    ]  # fmt: skip
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    (progress,) = runs_dir.glob(f"*/{PROGRESS_FILE}")
    last = list(csv.DictReader(progress.open()))[-1]
    return {key: float(value) for key, value in last.items() if value != ""}
