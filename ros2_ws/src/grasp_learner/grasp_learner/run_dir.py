"""The files of a run directory: ``train`` writes them; ``evaluate``, ``plot`` and ``--resume``
read them. This module is the one place their names are spelt::

    runs/<date>-<task>/
        config.json          preset, hyperparameters, task spec, env namespaces, world size
        manifest.json        what reproduces the run: seed, package versions, source revision,
                             the environments' parameters
        progress.csv         one row per completed epoch
        checkpoint.pt        everything needed to resume exactly (checkpoint.rank<N>.pt: rank N)
        agent.pt             the agent alone, for evaluation
        tensorboard/         TensorBoard event files
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

CONFIG_FILE = "config.json"
"""Preset, hyperparameters, task spec, environment namespaces and world size of the run."""

MANIFEST_FILE = "manifest.json"
"""Seed, task, preset, package versions, source revision and the environments' parameters:
what reproduces the run."""

PROGRESS_FILE = "progress.csv"
"""One row per completed epoch, the trainer's record."""

CHECKPOINT_FILE = "checkpoint.pt"
"""The full training checkpoint (of rank 0 of data-parallel learners)."""

AGENT_FILE = "agent.pt"
"""The agent alone (``DDPGAgent.state_dict()`` and its observation frame), for evaluation."""

TENSORBOARD_DIR = "tensorboard"
"""TensorBoard event files of the run."""


def checkpoint_file(rank: int = 0) -> str:
    """Name of a data-parallel learner's checkpoint: each rank keeps its own buffer and RNGs."""
    return CHECKPOINT_FILE if rank == 0 else f"checkpoint.rank{rank}.pt"


def new_run_dir(runs_dir: Path, task: str) -> Path:
    """A new, empty run directory ``<runs_dir>/<date>-<time>-<task>[-N]``.

    Raises:
        FileExistsError: If no free name was found.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for attempt in range(100):
        run_dir = runs_dir / (f"{stamp}-{task}" + (f"-{attempt}" if attempt else ""))
        try:
            run_dir.mkdir(parents=True)
            return run_dir
        except FileExistsError:
            continue
    raise FileExistsError(f"could not create a new run directory under {runs_dir}")


def read_json(run_dir: Path, name: str) -> Any:
    """The JSON file ``name`` of a run directory.

    Raises:
        OSError: If it cannot be read.
        ValueError: If it is not JSON.
    """
    return json.loads((Path(run_dir) / name).read_text())


def write_json(run_dir: Path, name: str, data: Any) -> None:
    """Writes ``data`` as the JSON file ``name`` of a run directory.

    Through a temporary file renamed over the old one, so that a process killed while writing
    (a resumed run rewrites its ``config.json``) leaves the old file whole, never half of one.
    """
    path = Path(run_dir) / name
    partial = path.with_name(f".{name}.partial")
    partial.write_text(json.dumps(data, indent=2))
    os.replace(partial, path)


def provenance(packages: tuple[str, ...]) -> dict[str, Any]:
    """The manifest entries every run shares: when it started, the Python and ``packages``'
    versions, the source revision (and whether the tree had changes not committed), the domain.
    """
    versions = {}
    for package in packages:
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = None
    revision, dirty = None, None
    # An installed copy lives outside the checkout; the set-up scripts say where that is.
    for where in (os.environ.get("GRASP_ROOT"), str(Path(__file__).resolve().parent)):
        if where and (revision := _git(where, "rev-parse", "HEAD")) is not None:
            status = _git(where, "status", "--porcelain", "--untracked-files=no")
            dirty = None if status is None else bool(status)
            break
    return {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "python": platform.python_version(),
        "packages": versions,
        "git_revision": revision,
        "git_dirty": dirty,
        "ros_domain_id": os.environ.get("ROS_DOMAIN_ID"),
    }


def _git(where: str, *args: str) -> str | None:
    """The output of a git command in ``where``, or None where it fails (no git, no checkout)."""
    try:
        result = subprocess.run(
            ["git", "-C", where, *args], capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return result.stdout.strip() if result.returncode == 0 else None
