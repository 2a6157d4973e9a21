"""The arm moves and the hand grips as a real Panda can: measured at the physics rate.

The 25 Hz observations hide a jerk that lasts a few milliseconds, so these tests read the joints
after every 2 ms substep (a hook on the simulation's stepping, as a robot's 1 kHz joint states
would show them) and compare with :mod:`grasp_interface.robot_limits`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet
import pytest

from grasp_interface import robot_limits
from grasp_sim.env import GoalEnvCore
from grasp_sim.motion import MARGIN, JointMotion
from grasp_sim.robot import Panda

DT = 0.002


class _Recorder:
    """Arm joint velocities, finger positions and the hand's velocity after every substep."""

    def __init__(self, env: GoalEnvCore) -> None:
        self.sim = env.sim
        self.body = self.sim._body(Panda.BODY_NAME)
        self.episodes: list[dict[str, list]] = []
        self.sim.add_substep_hook(self._record)

    def new_episode(self) -> None:
        self.episodes.append({"velocity": [], "fingers": [], "hand": []})

    def _record(self) -> None:
        if not self.episodes:
            return
        client = self.sim._id
        joints = list(Panda.ARM_JOINTS) + list(Panda.FINGER_JOINTS)
        states = pybullet.getJointStates(self.body, joints, physicsClientId=client)
        link = pybullet.getLinkState(
            self.body, Panda.EE_LINK, computeLinkVelocity=1, physicsClientId=client
        )
        episode = self.episodes[-1]
        episode["velocity"].append([s[1] for s in states[:7]])
        episode["fingers"].append([s[0] for s in states[7:]])
        episode["hand"].append(link[6])


def _free_space_actions(rng: np.random.Generator, kind: str, steps: int) -> np.ndarray:
    """Random sideways actions after a rise (the hand stays clear of the table: a collision is
    a collision, not a motion), or full-speed reversals every 5 steps."""
    if kind == "reversals":
        sign = np.where((np.arange(steps) // 5) % 2 == 0, 1.0, -1.0)
        return np.repeat(sign[:, None], 4, axis=1)
    actions = rng.uniform(-1.0, 1.0, (steps, 4))
    actions[:, 2] = np.where(np.arange(steps) < 8, 1.0, rng.uniform(-0.2, 0.2, steps))
    return actions


@pytest.fixture(scope="module")
def recorded() -> list[dict[str, np.ndarray]]:
    env = GoalEnvCore(task="pick_and_place")
    recorder = _Recorder(env)
    rng = np.random.default_rng(0)
    try:
        for seed, kind in enumerate(["random"] * 4 + ["reversals"] * 2):
            env.reset(seed=seed)
            recorder.new_episode()
            for action in _free_space_actions(rng, kind, env.spec.max_episode_steps):
                env.step(action)
    finally:
        env.close()
    return [{k: np.array(v) for k, v in e.items()} for e in recorder.episodes]


def test_the_arm_stays_within_the_joint_limits_at_every_substep(recorded) -> None:
    for episode in recorded:
        report = robot_limits.motion_report(episode["velocity"], DT)
        assert report.violations() == []
        assert report.samples == 50 * 20


def test_the_hand_stays_within_the_cartesian_acceleration_limit(recorded) -> None:
    for episode in recorded:
        hand = episode["hand"]
        acceleration = np.linalg.norm(np.diff(hand, axis=0), axis=1) / DT
        limit = robot_limits.CARTESIAN_ACCELERATION
        assert np.percentile(acceleration, 99) <= limit
        assert acceleration.max() <= robot_limits.LIMIT_TOLERANCE * limit
        assert np.linalg.norm(hand, axis=1).max() <= robot_limits.CARTESIAN_VELOCITY


def test_the_fingers_move_together_no_faster_than_the_hand_can(recorded) -> None:
    for episode in recorded:
        fingers = episode["fingers"]
        assert np.abs(fingers[:, 0] - fingers[:, 1]).max() < 0.001  # coupled
        width = fingers.sum(axis=1)
        assert width.max() <= robot_limits.HAND_MAX_WIDTH + 0.001
        speed = np.abs(np.diff(width)) / DT
        assert speed.max() <= robot_limits.LIMIT_TOLERANCE * robot_limits.HAND_MAX_SPEED


def test_the_arm_has_the_real_joint_torques() -> None:
    assert Panda.JOINT_FORCES[:7] == robot_limits.JOINT_TORQUE
    assert Panda.FINGER_FORCE == robot_limits.HAND_CONTINUOUS_FORCE
    assert Panda.MAX_FINGER_WIDTH == robot_limits.HAND_MAX_WIDTH


def test_the_trajectory_generator_keeps_its_share_of_the_limits() -> None:
    rng = np.random.default_rng(1)
    motion = JointMotion(np.zeros(7))
    velocities = []
    for _ in range(40):  # a new target every 40 ms, as the control steps give them
        motion.plan(np.asarray(motion.position) + rng.uniform(-0.2, 0.2, 7))
        for _ in range(20):
            motion.advance(DT)
            velocities.append(motion.velocity)
    report = robot_limits.motion_report(np.array(velocities), DT)
    # Differences of sampled velocities: a few percent above the plan's own accelerations.
    assert np.all(report.velocity_max <= MARGIN + 1e-9)
    assert np.all(report.acceleration_max <= MARGIN * 1.02)
    assert report.acceleration_max.max() > 0.5 * MARGIN  # it did use them


def test_a_plan_comes_to_rest_at_its_target() -> None:
    motion = JointMotion(np.zeros(7))
    target = np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.4])
    motion.plan(target)
    for _ in range(1000):
        if not motion.advance(DT):
            break
    np.testing.assert_allclose(motion.position, target, atol=1e-9)
    assert motion.velocity == [0.0] * 7


def test_the_motion_report_finds_a_jump() -> None:
    velocities = np.zeros((100, 7))
    velocities[50:, 1] = 0.1  # 0.1 rad/s in 2 ms: 50 rad/s^2 on joint 2, limit 7.5
    report = robot_limits.motion_report(velocities, DT)
    (violation,) = report.violations()
    assert violation.startswith("joint 2 acceleration")
    with pytest.raises(ValueError, match="samples"):
        robot_limits.motion_report(np.zeros((1, 7)), DT)


def test_the_documented_limits_are_the_modules() -> None:
    text = (Path(__file__).resolve().parents[2] / "docs" / "arm.md").read_text()
    table = text.split("<!-- limits table: python -m grasp_interface.robot_limits -->\n")[1]
    assert table.split("<!-- end of limits table -->")[0] == robot_limits.describe()
