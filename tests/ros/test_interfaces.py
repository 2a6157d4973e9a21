"""grasp_msgs builds, is registered, and its types round-trip through rclpy serialization."""

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from rclpy.serialization import deserialize_message, serialize_message

from grasp_interface import messages
from grasp_interface.spec import TaskSpec as TaskSpecCore
from grasp_msgs.msg import ArmCommand, EpisodeSummary, GoalObservation, TaskSpec
from grasp_msgs.srv import GetTaskSpec, Reset

pytestmark = pytest.mark.ros


def test_packages_are_format_3_and_registered():
    packages = ("grasp_msgs", "grasp_interface", "grasp_runtime", "grasp_env_server", "grasp_sim")
    for package in (*packages, "grasp_learner", "grasp_bag", "grasp_perception"):
        manifest = Path(get_package_share_directory(package)) / "package.xml"
        assert ET.parse(manifest).getroot().get("format") == "3"
    assert (
        Path(get_package_share_directory("grasp_msgs")) / "msg" / "GoalObservation.msg"
    ).is_file()


def _observation() -> GoalObservation:
    msg = GoalObservation(episode=7, step=12, command_seq=345, reward=-1.0, truncated=True)
    msg.header.frame_id = "panda_link0"
    msg.header.stamp.sec = 17
    messages.fill_observation(
        msg,
        {
            "observation": np.array([0.1, -0.2, 0.3, 1e-9, 2.5, -3.0]),
            "achieved_goal": np.array([0.1, -0.2, 0.3]),
            "desired_goal": np.array([0.0, 0.05, 0.2]),
        },
    )
    msg.status = GoalObservation.STATUS_PHYSICS_ERROR
    msg.status_message = "object left the workspace"
    return msg


ODD_SPEC = TaskSpecCore(
    task="pick_and_place",
    reward_type="dense",
    observation_dim=25,
    goal_dim=3,
    action_dim=4,
    action_low=-2.0,
    action_high=3.0,
    distance_threshold=0.07,
    max_episode_steps=123,
    control_dt=0.05,
    control_mode="joints",
    goal_frame_id="panda_link0",
    damage_penalty=0.5,
    arm_action_scale=0.03,
    finger_action_scale=0.1,
    gripper="force_band",
    grip_band=(3.5, 18.0),
)
"""A task spec whose every field but the frame differs from its default."""


@pytest.mark.parametrize(
    "message",
    [
        _observation(),
        ArmCommand(
            session=2**62 + 1, seq=2**40, mode=ArmCommand.MODE_ACTION, values=[0.5, -1.0, 0.25]
        ),
        EpisodeSummary(episode=3, steps=50, episode_return=-37.0, is_success=True, seed=-1),
        messages.spec_to_msg(ODD_SPEC),
        Reset.Request(seed=42, session=7, client="/learner", release=False),
        Reset.Response(success=False, message="bad seed", observation=_observation()),
        Reset.Response(success=True, session=2**63 - 1, observation=_observation()),
        GetTaskSpec.Response(spec=TaskSpec(task="reach", observation_dim=6)),
    ],
    ids=lambda m: type(m).__name__,
)
def test_round_trip(message):
    data = serialize_message(message)
    assert isinstance(data, bytes) and data
    assert deserialize_message(data, type(message)) == message


def test_every_task_spec_field_survives_the_wire():
    # A field the conversion forgot would come back as its default, which ODD_SPEC never holds.
    defaults = [
        f.name for f in dataclasses.fields(TaskSpecCore) if getattr(ODD_SPEC, f.name) == f.default
    ]
    assert defaults == ["goal_frame_id"]  # the contract has one frame
    wire = deserialize_message(serialize_message(messages.spec_to_msg(ODD_SPEC)), TaskSpec)
    assert messages.spec_from_msg(wire) == ODD_SPEC


def test_observation_arrays_survive_the_wire():
    decoded = deserialize_message(serialize_message(_observation()), GoalObservation)
    arrays = messages.ObservationArrays.from_msg(decoded)
    np.testing.assert_array_equal(arrays.observation, [0.1, -0.2, 0.3, 1e-9, 2.5, -3.0])
    assert arrays.desired_goal.dtype == np.float64


def test_reset_seed_defaults_to_continue():
    assert Reset.Request().seed == -1
    assert (Reset.Request().session, Reset.Request().release) == (0, False)  # a new session
