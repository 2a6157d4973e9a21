"""Parameter files describe their parameters: defaults, descriptions and ranges."""

import sys
from pathlib import Path

import pytest

from grasp_runtime.params import ParameterInfo, read_parameters

ROOT = Path(__file__).resolve().parents[2]
# Every node's parameter file (presets.yaml holds hyperparameter sets and soft_objects.yaml the
# fruits' physical presets, not node parameters).
DATA_FILES = ("presets.yaml", "soft_objects.yaml")
PARAMETER_FILES = sorted(
    path
    for path in (ROOT / "ros2_ws" / "src").glob("*/config/*.yaml")
    if path.name not in DATA_FILES
)

EXAMPLE = """\
# A node's parameters.
/**:
  ros__parameters:
    # Task to serve.
    task: reach
    # Publication rates in Hz
    # of simulated time.
    # range: 0.0..25.0
    joint_state_rate: 25.0
    pose_rate: 25.0
    # Episodes to run.
    # range: 1..
    episodes: 10
    # A list, no range.
    topics: [a, b]
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "node.yaml"
    path.write_text(text)
    return path


def test_descriptions_and_ranges_come_from_the_comments(tmp_path):
    params = read_parameters(_write(tmp_path, EXAMPLE))
    assert list(params) == ["task", "joint_state_rate", "pose_rate", "episodes", "topics"]
    assert params["task"] == ParameterInfo("task", "reach", "Task to serve.")
    rate = params["joint_state_rate"]
    assert rate.description == "Publication rates in Hz of simulated time."
    assert (rate.low, rate.high) == (0.0, 25.0)
    # A parameter without a comment of its own shares the group's description, not its range.
    assert params["pose_rate"].description == rate.description
    assert (params["pose_rate"].low, params["pose_rate"].high) == (None, None)
    assert (params["episodes"].low, params["episodes"].high) == (1.0, None)


def test_descriptors_carry_the_range_of_the_type(tmp_path):
    params = read_parameters(_write(tmp_path, EXAMPLE))
    rate = params["joint_state_rate"].descriptor(read_only=True)
    assert rate.read_only and rate.description.startswith("Publication rates")
    assert [(r.from_value, r.to_value) for r in rate.floating_point_range] == [(0.0, 25.0)]
    assert not rate.integer_range
    episodes = params["episodes"].descriptor()
    assert [(r.from_value, r.to_value) for r in episodes.integer_range] == [(1, 2**63 - 1)]
    # Dynamically typed numbers (ints accepted for floats) are checked as floats.
    loose = params["episodes"].descriptor(dynamic_typing=True)
    assert loose.floating_point_range[0].to_value == sys.float_info.max
    assert not params["topics"].descriptor().floating_point_range


def test_a_range_on_a_string_is_refused(tmp_path):
    text = EXAMPLE.replace("    # Task to serve.\n", "    # Task to serve.\n    # range: 0..1\n")
    with pytest.raises(ValueError, match="task: a range needs a numeric default"):
        read_parameters(_write(tmp_path, text))["task"].descriptor()


@pytest.mark.parametrize("bound", ["0..x", "nan..1"])
def test_malformed_ranges_name_the_line(tmp_path, bound):
    text = EXAMPLE.replace("# range: 1..", f"# range: {bound}")
    with pytest.raises(ValueError, match=r"node\.yaml:12: range bound"):
        read_parameters(_write(tmp_path, text))


def test_parameters_not_laid_out_one_per_line_are_refused(tmp_path):
    text = "/**:\n  ros__parameters: {task: reach, seed: 0}\n"
    with pytest.raises(ValueError, match=r"not at the top level.*\['seed', 'task'\]"):
        read_parameters(_write(tmp_path, text))


@pytest.mark.parametrize("path", PARAMETER_FILES, ids=lambda p: f"{p.parent.parent.name}/{p.name}")
def test_every_shipped_parameter_is_described(path):
    for info in read_parameters(path).values():
        assert info.description, f"{path.name}: {info.name} has no description"
        info.descriptor()  # a range on a non-number would raise here
