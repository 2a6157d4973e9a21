"""A run's provenance: package versions, and the source revision with its uncommitted changes."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from grasp_learner.run_dir import provenance


def _git(repo: Path, *args: str) -> str:
    command = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args]
    return subprocess.run(command, check=True, capture_output=True, text=True).stdout.strip()


def test_provenance_names_the_revision_and_whether_the_tree_had_changes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    repo = tmp_path / "checkout"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "presets.yaml").write_text("push: {}\n")
    _git(repo, "add", "presets.yaml")
    _git(repo, "commit", "-q", "-m", "presets")
    monkeypatch.setenv("GRASP_ROOT", str(repo))
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")

    clean = provenance(("numpy", "no-such-package-grasp"))
    assert clean["git_revision"] == _git(repo, "rev-parse", "HEAD")
    assert clean["git_dirty"] is False
    assert clean["packages"]["numpy"] and clean["packages"]["no-such-package-grasp"] is None
    assert clean["ros_domain_id"] == "17" and clean["python"].count(".") == 2

    (repo / "presets.yaml").write_text("push: {n_batches: 80}\n")
    assert provenance(())["git_dirty"] is True
    # Files git does not track are not the run's source.
    (repo / "presets.yaml").write_text("push: {}\n")
    (repo / "notes.txt").write_text("scratch\n")
    assert provenance(())["git_dirty"] is False
