r"""Trained policies that ship with the package, to watch a policy grasp without training one.

Each is a small run directory under ``share/grasp_learner/pretrained/NAME``: ``config.json``
(the hyperparameters it trained with), ``manifest.json`` (the training run's manifest: seed,
task, sim node parameters, package versions, source revision, plus a ``pretrained`` entry with
the command that trained it and its held-out success) and ``agent.pt``, which holds the policy
alone (:func:`grasp_learner.ddpg.policy_state`: the weights its test episodes acted with and the
normaliser statistics, a tenth of a whole agent). ``evaluate --pretrained NAME`` and
``./grasp try NAME`` run one against a sim node.

A policy is only as good as the simulator it was trained in: when the sim changes under one
(``tests/unit/test_pretrained.py`` scores each in-process), it is trained again with the command
its manifest names and exported anew::

    python -m grasp_learner.pretrained export RUN_DIR NAME --command "..." \
        --held-out "0.84 on 100 held-out episodes (seed 12345)" --held-out-success 0.84 \
        [--policy averaged]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Any

from grasp_learner.agent_file import load_agent, save_agent
from grasp_learner.checkpoint import CheckpointError
from grasp_learner.ddpg import policy_state
from grasp_learner.run_agent import POLICIES, policy_overrides
from grasp_learner.run_dir import AGENT_FILE, CONFIG_FILE, MANIFEST_FILE, read_json

PACKAGE = "grasp_learner"
FOLDER = "pretrained"
SOURCE_ROOT = Path(__file__).resolve().parents[1] / FOLDER
"""The policies in the source tree, where ``export`` writes and plain-Python tests read them."""


def root() -> Path:
    """Where the installed package keeps its policies (the source tree's when not installed)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        return Path(get_package_share_directory(PACKAGE)) / FOLDER
    except (ImportError, PackageNotFoundError, ValueError):
        return SOURCE_ROOT


def names(where: Path | None = None) -> list[str]:
    """The names of the shipped policies, sorted."""
    where = root() if where is None else where
    if not where.is_dir():
        return []
    return sorted(p.name for p in where.iterdir() if (p / AGENT_FILE).is_file())


def resolve(name: str, where: Path | None = None) -> Path:
    """The run directory of the policy ``name``.

    Raises:
        ValueError: If no policy has that name (the message lists those there are).
    """
    where = root() if where is None else where
    path = where / name
    if not (path / AGENT_FILE).is_file():
        raise ValueError(f"no pretrained policy {name!r}; there are: {', '.join(names(where))}")
    return path


def export(
    run_dir: Path,
    out_dir: Path,
    command: str,
    held_out: str,
    held_out_success: float,
    policy: str = "run",
) -> Path:
    """Writes the policy of a ``train`` run as a shipped one.

    Args:
        run_dir: The training run (``config.json``, ``manifest.json``, ``agent.pt``).
        out_dir: The directory to write; replaced if it exists.
        command: The command that trained the run, recorded in the manifest.
        held_out: Its held-out result as the docs report it, recorded in the manifest.
        held_out_success: That success rate as a number, which the shipped policy's test holds
            it to.
        policy: The weights to ship: "run" those the run's test episodes acted with (its
            ``averaged_policy``), or one of :data:`grasp_learner.run_agent.POLICIES` (chosen
            on validation episodes, as ``evaluate``'s ``policy`` parameter scores them).

    Returns:
        ``out_dir``.
    """
    config = read_json(run_dir, CONFIG_FILE)
    manifest = read_json(run_dir, MANIFEST_FILE)
    averaged = bool(
        policy_overrides(policy).get(
            "averaged_policy", config["hyperparameters"].get("averaged_policy", False)
        )
    )
    state = policy_state(load_agent(run_dir / AGENT_FILE), averaged)
    if out_dir.exists():
        shutil.rmtree(out_dir)
    out_dir.mkdir(parents=True)
    save_agent(out_dir / AGENT_FILE, state)
    _write_json(out_dir / CONFIG_FILE, config)
    # Paths of the training machine mean nothing elsewhere: keep them relative to the directory
    # that holds the runs directory (the repository, for ./grasp train).
    manifest = _relative(manifest, str(run_dir.resolve().parent.parent) + "/")
    manifest["pretrained"] = {
        "from_run": run_dir.name,
        "command": command,
        "held_out": held_out,
        "held_out_success": float(held_out_success),
        "weights": "target actor (averaged_policy)" if averaged else "actor",
    }
    _write_json(out_dir / MANIFEST_FILE, manifest)
    return out_dir


def _relative(value: Any, prefix: str) -> Any:
    if isinstance(value, str):
        return value.removeprefix(prefix)
    if isinstance(value, dict):
        return {key: _relative(item, prefix) for key, item in value.items()}
    if isinstance(value, list):
        return [_relative(item, prefix) for item in value]
    return value


def _write_json(path: Path, value: Any) -> None:
    path.write_text(json.dumps(value, indent=2, sort_keys=False) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m grasp_learner.pretrained",
        description="List the shipped policies, or export a train run as one.",
    )
    commands = parser.add_subparsers(dest="action", required=True)
    commands.add_parser("list", help="the shipped policies and what trained them")
    out = commands.add_parser("export", help="write a train run's policy as a shipped one")
    out.add_argument("run_dir", type=Path)
    out.add_argument("name")
    out.add_argument("--command", required=True, help="the command that trained the run")
    out.add_argument("--held-out", required=True, help="its held-out result, as documented")
    out.add_argument("--held-out-success", type=float, required=True, help="that success rate")
    out.add_argument(
        "--policy",
        choices=["run", *POLICIES],
        default="run",
        help="the weights to ship (run: those its test episodes acted with)",
    )
    out.add_argument("--to", type=Path, default=SOURCE_ROOT, help="where to write (the source)")
    options = parser.parse_args(argv)
    try:
        if options.action == "export":
            path = export(
                options.run_dir,
                options.to / options.name,
                options.command,
                options.held_out,
                options.held_out_success,
                options.policy,
            )
            size = sum(f.stat().st_size for f in path.iterdir())
            print(f"wrote {path} ({size / 1e3:.0f} kB)")
            return 0
        for name in names():
            info = read_json(resolve(name), MANIFEST_FILE).get("pretrained", {})
            print(f"{name}: {info.get('held_out', '?')}\n    trained by: {info.get('command')}")
        return 0
    except (OSError, ValueError, KeyError, CheckpointError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
