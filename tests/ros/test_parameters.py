"""`train` and `evaluate` describe every parameter, with its range, and refuse one out of range."""

from __future__ import annotations

import dataclasses
import time

import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, ListParameters

from grasp_learner.config import DDPGHERConfig
from grasp_learner.run_dir import CONFIG_FILE, write_json
from grasp_learner.trainer import Trainer
from grasp_learner.vec_env import InProcessVecEnv
from grasp_runtime.params import load_defaults
from tests.ros.queries import ask
from tests.unit.test_learner_core import PointGoalEnv, small_config, sparse_reward

pytestmark = pytest.mark.ros

NUMERIC = (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)
# No environment answers: the node waits this long, which is time enough to ask it.
WAITING = ["-p", "connect_timeout:=120.0"]


def _descriptors(node, process, name: str) -> dict:
    """Every parameter of the node ``name`` with its descriptor, asked over its services."""
    lister = node.create_client(ListParameters, f"/{name}/list_parameters")
    describer = node.create_client(DescribeParameters, f"/{name}/describe_parameters")
    deadline = time.monotonic() + 60
    while not (lister.service_is_ready() and describer.service_is_ready()):
        assert process.popen.poll() is None, process.output()
        assert time.monotonic() < deadline, f"no parameter services of /{name}"
        time.sleep(0.1)
    names = list(ask(node, lister, ListParameters.Request()).result.names)
    described = ask(node, describer, DescribeParameters.Request(names=names)).descriptors
    return {d.name: d for d in described}


def _check_described(descriptors: dict, declared: set[str]) -> None:
    assert declared <= set(descriptors), declared - set(descriptors)
    for name in declared:
        descriptor = descriptors[name]
        assert descriptor.description.strip(), f"{name} has no description"
        if descriptor.type in NUMERIC:
            assert descriptor.integer_range or descriptor.floating_point_range, f"{name}: no range"


def _fails_in_one_line(process, *expected: str) -> None:
    assert process.popen.wait(timeout=60) == 2, process.output()
    # PyBullet prints its build time when imported; everything else is the node's.
    lines = [
        line
        for line in process.output().splitlines()
        if line.strip() and not line.startswith("pybullet build time")
    ]
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    for text in expected:
        assert text in lines[0], lines


def test_train_describes_every_parameter_with_its_range(start_node, rclpy_node):
    learner = start_node("grasp_learner", "train", "--ros-args", *WAITING)
    descriptors = _descriptors(rclpy_node, learner, "learner")
    hyperparameters = {f.name for f in dataclasses.fields(DDPGHERConfig)} - {"n_workers"}
    _check_described(descriptors, set(load_defaults("grasp_learner", "learner.yaml")))
    _check_described(descriptors, hyperparameters)
    port = descriptors["master_port"].integer_range[0]
    assert (port.from_value, port.to_value) == (1, 65535)
    assert "average their gradients" in descriptors["world_size"].description
    batch = descriptors["batch_size"]
    assert batch.description == "Transitions per gradient update." and batch.dynamic_typing
    assert batch.integer_range[0].from_value == 1
    gamma = descriptors["gamma"]
    assert gamma.description == "Discount factor." and gamma.additional_constraints == "in (0, 1)"
    assert (gamma.floating_point_range[0].from_value, gamma.floating_point_range[0].to_value) == (
        0.0,
        1.0,
    )
    assert descriptors["success_target"].additional_constraints == "none, or in (0, 1]"


def test_train_refuses_an_out_of_range_parameter_in_one_line(start_node):
    _fails_in_one_line(
        start_node("grasp_learner", "train", "--ros-args", "-p", "master_port:=70000"),
        "master_port",
        "out of range",
    )
    _fails_in_one_line(
        start_node("grasp_learner", "train", "--ros-args", "-p", "batch_size:=0"),
        "batch_size",
        "out of range",
    )
    # A float given for an integer hyperparameter passes rclpy's range; the config's check
    # applies the same bounds.
    _fails_in_one_line(
        start_node("grasp_learner", "train", "--ros-args", "-p", "batch_size:=0.0"),
        "batch_size must be > 0",
    )


def test_evaluate_describes_every_parameter_with_its_range(start_node, rclpy_node, tmp_path):
    run_dir = tmp_path / "run"
    config = small_config()
    Trainer(InProcessVecEnv(PointGoalEnv, 1), config, sparse_reward).save(run_dir)
    write_json(
        run_dir, CONFIG_FILE, {"preset": "reach", "hyperparameters": dataclasses.asdict(config)}
    )
    evaluator = start_node("grasp_learner", "evaluate", str(run_dir), "--ros-args", *WAITING)
    descriptors = _descriptors(rclpy_node, evaluator, "evaluator")
    declared = {"env_namespaces", "connect_timeout", "step_timeout", "lockstep_poll"}
    _check_described(descriptors, declared | set(load_defaults("grasp_learner", "evaluate.yaml")))
    episodes = descriptors["episodes"].integer_range[0]
    assert episodes.from_value == 1
    assert "camera" in descriptors["camera_timeout"].description


def test_evaluate_refuses_an_out_of_range_parameter_in_one_line(start_node, tmp_path):
    missing = str(tmp_path / "no-run")  # the parameters are checked first
    _fails_in_one_line(
        start_node("grasp_learner", "evaluate", missing, "--ros-args", "-p", "episodes:=0"),
        "episodes",
        "out of range",
    )
    # A float for an integer escapes rclpy's range (it checks values of the declared type);
    # evaluate checks the same range once it has converted the value.
    _fails_in_one_line(
        start_node("grasp_learner", "evaluate", missing, "--ros-args", "-p", "frame_every:=0.0"),
        "frame_every",
    )
    _fails_in_one_line(
        start_node("grasp_learner", "evaluate", missing, "--ros-args", "-p", "camera_timeout:=-1"),
        "parameter 'camera_timeout' must be in 0..",
    )


def test_sim_node_refuses_an_unknown_camera_fidelity_in_one_line(start_node):
    _fails_in_one_line(
        start_node(
            "grasp_sim",
            "sim_node",
            "--ros-args",
            "-p",
            "camera_rate:=5.0",
            "-p",
            "camera_fidelity:=photoreal",
        ),  # fmt: skip
        "fidelity must be one of",
        "photoreal",
    )
