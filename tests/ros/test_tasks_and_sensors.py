"""Every task through the node in both modes; camera images and multi-environment rollouts."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState

from grasp_interface import contract
from grasp_msgs.msg import ArmCommand, EpisodeSummary, GoalObservation
from grasp_msgs.srv import GetTaskSpec, Reset
from tests.conftest import ROOT
from tests.ros.queries import ask

pytestmark = pytest.mark.ros

TASKS = {
    "reach": (6, 3),
    "push": (18, 3),
    "slide": (18, 3),
    "pick_and_place": (19, 4),
    "soft_pick_and_place": (21, 4),
}


def _call(node, client, request):
    assert client.wait_for_service(timeout_sec=30.0)
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    return future.result()


def _reset_client(node, namespace: str):
    """A Reset client the sim node in ``namespace`` has matched: created before a task-spec
    client whose answer says so (grasp_runtime.handshake), so that its one Reset is not lost.
    """
    client = node.create_client(Reset, f"{namespace}/{contract.RESET.name}")
    spec = node.create_client(GetTaskSpec, f"{namespace}/{contract.TASK_SPEC.name}")
    ask(node, spec, GetTaskSpec.Request(), timeout=30.0)
    node.destroy_client(spec)
    return client


@pytest.mark.parametrize("mode", ["lockstep", "free_running"])
@pytest.mark.parametrize("task", sorted(TASKS))
def test_task_runs_through_the_node(start_node, rclpy_node, task, mode):
    start_node("grasp_sim", "sim_node", "--ros-args", "-p", f"task:={task}", "-p", f"mode:={mode}")
    # The reset client comes first: the answer to the task spec, asked after it, then says the
    # sim node has matched it too (grasp_runtime.handshake), and the one Reset is not lost.
    reset_client = rclpy_node.create_client(Reset, "reset")
    spec_client = rclpy_node.create_client(GetTaskSpec, "get_task_spec")
    spec = ask(rclpy_node, spec_client, GetTaskSpec.Request(), timeout=30.0).spec
    assert (spec.observation_dim, spec.action_dim) == TASKS[task]
    answers: list[GoalObservation] = []
    rclpy_node.create_subscription(
        GoalObservation, contract.OBSERVATION.name, answers.append, contract.CONTROL_QOS
    )
    publisher = rclpy_node.create_publisher(ArmCommand, contract.COMMAND.name, contract.CONTROL_QOS)
    reset = _call(rclpy_node, reset_client, Reset.Request(seed=3))
    assert reset.success and len(reset.observation.observation) == spec.observation_dim
    while publisher.get_subscription_count() == 0:
        rclpy.spin_once(rclpy_node, timeout_sec=0.05)
    for seq in range(1, 6):
        command = ArmCommand(
            session=reset.session,
            episode=reset.observation.episode,
            seq=seq,
            values=[0.3] * spec.action_dim,
        )
        publisher.publish(command)
        deadline = time.monotonic() + 10.0
        while not any(a.command_seq == seq for a in answers) and time.monotonic() < deadline:
            rclpy.spin_once(rclpy_node, timeout_sec=0.01)
    mine = [a for a in answers if a.command_seq == 5]
    assert mine and mine[0].status == GoalObservation.STATUS_OK
    assert len(mine[0].observation) == spec.observation_dim
    assert mine[0].episode == reset.observation.episode
    if mode == "lockstep":
        assert mine[0].step == 5
    else:
        assert mine[0].step >= 5  # the latest command is applied on every tick


def test_camera_publishes_rgbd_with_camera_info(start_node, rclpy_node):
    start_node(
        "grasp_sim", "sim_node", "--ros-args", "-p", "task:=pick_and_place",
        "-p", "mode:=free_running", "-p", "camera_rate:=10.0",
        "-p", "camera_width:=64", "-p", "camera_height:=48",
    )  # fmt: skip
    got: dict[str, list] = {"rgb": [], "depth": [], "info": []}
    rclpy_node.create_subscription(
        Image, contract.RGB_IMAGE.name, got["rgb"].append, qos_profile_sensor_data
    )
    rclpy_node.create_subscription(
        Image, contract.DEPTH_IMAGE.name, got["depth"].append, qos_profile_sensor_data
    )
    rclpy_node.create_subscription(
        CameraInfo, contract.DEPTH_INFO.name, got["info"].append, qos_profile_sensor_data
    )
    deadline = time.monotonic() + 30.0
    while min(len(v) for v in got.values()) < 3 and time.monotonic() < deadline:
        rclpy.spin_once(rclpy_node, timeout_sec=0.05)
    rgb, depth, info = got["rgb"][-1], got["depth"][-1], got["info"][-1]
    assert (rgb.encoding, rgb.width, rgb.height, rgb.step) == ("rgb8", 64, 48, 64 * 3)
    assert (depth.encoding, depth.width, depth.height) == ("32FC1", 64, 48)
    assert (info.width, info.height) == (64, 48) and info.k[0] > 0 and info.k[8] == 1.0
    assert rgb.header.frame_id == depth.header.frame_id == info.header.frame_id
    metres = np.frombuffer(bytes(depth.data), dtype=np.float32)
    assert np.all(np.isfinite(metres)) and 0.05 <= metres.min() and metres.max() <= 3.0
    assert len(set(bytes(rgb.data))) > 10  # a picture, not a blank frame


def test_one_learner_drives_two_sim_nodes(ros_domain, tmp_path):
    out = tmp_path / "out.log"
    result = subprocess.run(
        [
            sys.executable, str(ROOT / "scripts" / "run_local.py"), "--envs", "2",
            f"runs_dir:={tmp_path}", "n_epochs:=1", "n_cycles:=2", "n_batches:=2",
            "n_test_rollouts:=2", "success_target:=1.0",
        ],
        stdout=out.open("wb"), stderr=subprocess.STDOUT, timeout=300,
    )  # fmt: skip
    log = out.read_text()
    assert result.returncode == 0, log
    assert "2 environment(s) ['env0', 'env1']" in log
    # 1 epoch x 2 cycles x 2 rollouts x 2 environments x 50 steps of training.
    assert "env steps     400" in log
    assert log.count("sim]: stopping: ") == 2


def test_free_running_sensors_keep_streaming_after_the_episode_ends(start_node, rclpy_node):
    start_node(
        "grasp_sim", "sim_node", "--ros-args", "-p", "mode:=free_running",
        "-p", "camera_rate:=5.0", "-p", "camera_width:=32", "-p", "camera_height:=24",
    )  # fmt: skip
    ended: list[EpisodeSummary] = []
    joints: list[JointState] = []
    frames: list[Image] = []
    rclpy_node.create_subscription(
        EpisodeSummary, contract.EPISODE.name, ended.append, contract.STATE_QOS
    )
    rclpy_node.create_subscription(
        JointState, contract.JOINT_STATES.name, joints.append, contract.STATE_QOS
    )
    subscriptions = [
        rclpy_node.create_subscription(
            Image, contract.RGB_IMAGE.name, frames.append, qos_profile_sensor_data
        )
    ]
    # The node's first episode may end before discovery has matched these subscriptions: once
    # they are, a reset starts the episode whose end this test waits for.
    reset = rclpy_node.create_client(Reset, contract.RESET.name)
    assert reset.wait_for_service(timeout_sec=30.0)
    deadline = time.monotonic() + 30.0
    while subscriptions[0].get_publisher_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(rclpy_node, timeout_sec=0.05)
    started = _call(rclpy_node, reset, Reset.Request(seed=1))
    assert started.success
    episode = started.observation.episode

    def this_one_ended() -> bool:
        return any(summary.episode == episode for summary in ended)

    deadline = time.monotonic() + 30.0
    while not this_one_ended() and time.monotonic() < deadline:  # 50 held steps at 25 Hz
        rclpy.spin_once(rclpy_node, timeout_sec=0.05)
    assert this_one_ended(), "the episode never ended"
    joints.clear()
    frames.clear()
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        rclpy.spin_once(rclpy_node, timeout_sec=0.02)
    # like a robot between episodes: nothing moves, the sensors keep their rates
    assert len(joints) >= 25, len(joints)  # 25 Hz for 2 s, with slack for a loaded machine
    assert len(frames) >= 3, len(frames)  # 5 Hz
    assert len({tuple(j.position) for j in joints}) == 1  # held still


def test_reset_with_grasp_start_holds_the_object_at_the_gripper(start_node, rclpy_node):
    from grasp_learner.ros_env import EnvProtocolError, RosVecEnv

    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env0",
               "-p", "task:=pick_and_place")  # fmt: skip
    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env1", "-p", "task:=push")
    env0 = _reset_client(rclpy_node, "/env0")
    grasped = _call(rclpy_node, env0, Reset.Request(seed=5, start="grasp"))
    assert grasped.success, grasped.message
    obs, cube = (
        np.array(grasped.observation.observation),
        np.array(grasped.observation.achieved_goal),
    )
    assert grasped.observation.header.frame_id == contract.BASE_FRAME
    assert np.linalg.norm(cube - obs[:3]) < 0.003  # the cube's centre at the grasp point
    assert 0.028 < obs[6] < 0.043  # the fingers closed on the 40 mm cube, at the hand's 70 N
    assert cube[2] >= 0.029 and 0.45 <= cube[0] <= 0.75  # lifted, above the table
    refused = _call(
        rclpy_node, _reset_client(rclpy_node, "/env1"), Reset.Request(seed=5, start="grasp")
    )
    assert not refused.success and refused.session == 0
    assert (
        refused.message
        == "start 'grasp' refused: task 'push' blocks the gripper: its fingers stay closed"
    )
    # This probe's session on env0 ends here, so that the learner's side below may open one.
    release = Reset.Request(session=grasped.session, release=True)
    assert _call(rclpy_node, env0, release).success

    # The learner's side: per-environment flags, a held cube that stays held.
    env = RosVecEnv(rclpy_node, ["env0"], connect_timeout=30.0)
    try:
        first = env.reset(seeds=[5], starts=["grasp"])
        np.testing.assert_array_equal(first["observation"][0], obs)  # seeded, as the call above
        for _ in range(3):
            batch, _, _ = env.step(np.zeros((1, 4)))
        gap = np.linalg.norm(batch["achieved_goal"][0] - batch["observation"][0, :3])
        assert gap < 0.003 and abs(batch["achieved_goal"][0, 2] - cube[2]) < 0.003
        plain = env.reset(seeds=[5], starts=["neutral"])
        assert np.linalg.norm(plain["achieved_goal"][0] - plain["observation"][0, :3]) > 0.05
    finally:
        env.close()
    push = RosVecEnv(rclpy_node, ["env1"], connect_timeout=30.0)
    try:
        with pytest.raises(EnvProtocolError, match="refused reset: start 'grasp' refused"):
            push.reset(seeds=[5], starts=["grasp"])
    finally:
        push.close()


def test_reset_with_contact_start_puts_the_gripper_beside_the_cube(start_node, rclpy_node):
    from grasp_learner.ros_env import EnvProtocolError, RosVecEnv

    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env0", "-p", "task:=push")
    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env1",
               "-p", "task:=pick_and_place")  # fmt: skip
    env = RosVecEnv(rclpy_node, ["env0"], connect_timeout=30.0)
    try:
        plain = env.reset(seeds=[5])
        beside = env.reset(seeds=[5], starts=["contact"])
        np.testing.assert_array_equal(beside["desired_goal"], plain["desired_goal"])
        cube = beside["achieved_goal"][0]
        np.testing.assert_array_equal(cube, plain["achieved_goal"][0])
        ee = beside["observation"][0, :3]
        # level with the cube's centre, a few centimetres to one side (base frame)
        assert abs(ee[2] - cube[2]) < 0.001 and 0.03 < np.linalg.norm((ee - cube)[:2]) < 0.07
        assert np.linalg.norm(plain["observation"][0, :3] - cube) > 0.1
        towards = np.append((cube - ee)[:2] / np.linalg.norm((cube - ee)[:2]), 0.0)
        for _ in range(4):  # from rest, within the arm's acceleration limits
            batch, _, _ = env.step(towards[None, :])
        assert np.linalg.norm(batch["achieved_goal"][0] - cube) > 0.02  # pushed at once
    finally:
        env.close()
    pick = RosVecEnv(rclpy_node, ["env1"], connect_timeout=30.0)
    try:
        with pytest.raises(EnvProtocolError, match="refused reset: start 'contact' refused: task "
                           "'pick_and_place' has a gripper that opens"):  # fmt: skip
            pick.reset(seeds=[5], starts=["contact"])
    finally:
        pick.close()


def test_a_dropped_fruit_is_damaged_in_every_message_and_for_the_learner(start_node, rclpy_node):
    from grasp_learner.ros_env import RosVecEnv
    from grasp_msgs.msg import Damage

    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env0",
               "-p", "task:=soft_pick_and_place", "-p", "soft_object:=tomato")  # fmt: skip
    summaries: list[EpisodeSummary] = []
    reports: list[Damage] = []
    rclpy_node.create_subscription(
        EpisodeSummary, "/env0/" + contract.EPISODE.name, summaries.append, contract.STATE_QOS
    )
    deep = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    rclpy_node.create_subscription(Damage, "/env0/" + contract.DAMAGE.name, reports.append, deep)
    env = RosVecEnv(rclpy_node, ["env0"], connect_timeout=30.0)
    try:
        assert env.spec.damage_penalty == 1.0
        assert env.layout[-1].name == "pad_normal_forces"
        first = env.reset(seeds=[2], starts=["grasp"])
        assert not first["damaged"][0]
        flags, rewards = [], []
        # No squeeze of the force-band hand bruises it: lifted high and let go, it lands hard
        # (from 30 cm or more: over 0.3 J against its 0.18 J).
        for t in range(env.spec.max_episode_steps):
            action = [0.0, 0.0, 1.0, 0.0] if t < 20 else [0.0, 0.0, 0.0, 1.0]
            batch, reward, success = env.step(np.array([action]))
            flags.append(bool(batch["damaged"][0]))
            rewards.append(float(reward[0]))
        assert flags[-1] and flags == sorted(flags)  # once damaged, damaged to the end
        assert not success[0] and rewards[-1] <= -env.spec.damage_penalty
        deadline = time.monotonic() + 5.0
        last = env.spec.max_episode_steps
        while time.monotonic() < deadline and not (
            summaries and reports and reports[-1].step == last
        ):
            rclpy.spin_once(rclpy_node, timeout_sec=0.05)
    finally:
        env.close()
    (summary,) = summaries
    assert summary.damaged and summary.peak_force > 0.0 and summary.peak_pressure > 0.0
    assert reports[-1].damaged and reports[-1].reason.startswith("impact")
    assert reports[-1].peak_impact_energy > 0.18
    assert reports[-1].step == env.spec.max_episode_steps


def test_grip_goal_puts_the_peak_grip_in_the_goal_through_the_node(start_node, rclpy_node):
    from grasp_learner.ros_env import RosVecEnv

    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env0",
               "-p", "task:=soft_pick_and_place", "-p", "grip_goal:=true")  # fmt: skip
    env = RosVecEnv(rclpy_node, ["env0"], connect_timeout=30.0)
    try:
        spec = env.spec
        assert (spec.reward_type, spec.goal_dim) == ("sparse_grip_limit", 4)
        assert env.layout[-1].name == "peak_grip_ratio"
        obs = env.reset(seeds=[2], starts=["grasp"])
        assert obs["desired_goal"][0, -1] == 1.0  # the task as posed: up to what damages
        peaks = [float(obs["achieved_goal"][0, -1])]
        for _ in range(10):  # held and lifted: the squeeze registers, and never falls back
            obs, _, _ = env.step(np.array([[0.0, 0.0, 0.5, -1.0]]))
            peaks.append(float(obs["achieved_goal"][0, -1]))
            assert peaks[-1] == float(obs["observation"][0, -1])
        assert peaks == sorted(peaks) and 0.0 < peaks[-1] < 1.0
    finally:
        env.close()


def test_limit_relabelling_is_refused_without_a_grip_limit_in_the_goal(start_node, tmp_path):
    start_node("grasp_sim", "sim_node", "--ros-args", "-p", "task:=pick_and_place")
    learner = start_node("grasp_learner", "train", "--ros-args", "-p", "limit_relabel_p:=0.5",
                         "-p", f"runs_dir:={tmp_path}")  # fmt: skip
    assert learner.popen.wait(timeout=120) != 0
    out = learner.output()
    assert "limit_relabel_p" in out and "grip_goal" in out and "Traceback" not in out, out
