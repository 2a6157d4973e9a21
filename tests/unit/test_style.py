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
