"""One formatter, one linter, one line length (ruff.toml), enforced by the test command."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ["ros2_ws/src", "scripts", "tests", "benchmarks"]


def _ruff(*args: str) -> subprocess.CompletedProcess:
    paths = [p for p in SOURCES if (ROOT / p).exists()]
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args, *paths], cwd=ROOT, capture_output=True, text=True
    )


def test_ruff_check():
    result = _ruff("check")
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format():
    result = _ruff("format", "--check")
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_package_is_under_the_repositorys_licence():
    licence = (ROOT / "LICENSE").read_text()
    assert "Apache License" in licence and "Version 2.0, January 2004" in licence
    manifests = sorted((ROOT / "ros2_ws" / "src").glob("*/package.xml"))
    assert manifests
    for manifest in manifests:
        assert "<license>Apache-2.0</license>" in manifest.read_text(), manifest
