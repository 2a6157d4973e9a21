"""Thousands of bad commands: each is answered, rejected and counted; the sim keeps serving.

On the soft task as well, where every stepped command also brings a well-formed damage report.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from grasp_interface import contract
from grasp_msgs.msg import ArmCommand, Damage, GoalObservation
from grasp_msgs.srv import Reset

pytestmark = pytest.mark.ros

# task: (commands sent, action size, episode length)
TASKS = {"reach": (3000, 3, 50), "soft_pick_and_place": (600, 4, 100)}
# Commands in flight at once: well within the command topic's queue (contract.CONTROL_QOS).
BURST = 8


def _spin_until(node, condition, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)


def _fuzz_command(
    rng: np.random.Generator, seq: int, action_dim: int, session: int, episode: int
) -> tuple[ArmCommand, bool]:
    """A random command and whether the sim must accept it (content only; seqs all increase)."""
    kind = rng.integers(0, 9)
    values = rng.uniform(-1.0, 1.0, action_dim)
    mode = ArmCommand.MODE_ACTION
    valid = True
    if kind == 0:
        values[rng.integers(0, action_dim)] = np.nan
        valid = False
    elif kind == 1:
        values[rng.integers(0, action_dim)] = rng.choice([np.inf, -np.inf])
        valid = False
    elif kind == 2:
        wrong = [n for n in (0, 1, 2, 3, 4, 9, 100) if n != action_dim]
        values = rng.uniform(-1, 1, rng.choice(wrong))
        valid = False
    elif kind == 3:
        mode = int(rng.choice([2, 3, 17, 255]))
        valid = False
    elif kind == 4:
        values[rng.integers(0, action_dim)] = rng.choice([-1e300, 1e300, -7.0, 1.0001])
        valid = False  # out of range
    elif kind == 5:
        mode = ArmCommand.MODE_JOINT_POSITION
        values = rng.uniform(-1, 1, rng.choice([3, 6, 9]))  # joint targets need 7 or 8
        valid = False
    elif kind == 6:
        mode = ArmCommand.MODE_JOINT_POSITION
        values = np.array([0.0, 0.4, 0.0, -1.8, 0.0, 2.2, 0.8])
        values[rng.integers(0, 7)] = rng.choice([-10.0, 10.0])  # beyond the joint limits
        valid = False
    return ArmCommand(
        session=session, episode=episode, seq=seq, mode=mode, values=[float(v) for v in values]
    ), valid


@pytest.mark.parametrize("task", TASKS)
def test_fuzzed_commands(start_node, rclpy_node, task):
    n_messages, action_dim, episode_steps = TASKS[task]
    sim = start_node("grasp_sim", "sim_node", "--ros-args", "-p", f"task:={task}")
    deep = QoSProfile(depth=n_messages * 2, reliability=ReliabilityPolicy.RELIABLE)
    answers: list[GoalObservation] = []
    damage: list[Damage] = []
    rclpy_node.create_subscription(GoalObservation, contract.OBSERVATION.name, answers.append, deep)
    rclpy_node.create_subscription(Damage, contract.DAMAGE.name, damage.append, deep)
    publisher = rclpy_node.create_publisher(ArmCommand, contract.COMMAND.name, deep)
    reset = rclpy_node.create_client(Reset, contract.RESET.name)
    assert reset.wait_for_service(timeout_sec=30.0)
    while publisher.get_subscription_count() == 0:
        rclpy.spin_once(rclpy_node, timeout_sec=0.05)
    future = reset.call_async(Reset.Request(seed=0))
    rclpy.spin_until_future_complete(rclpy_node, future, timeout_sec=10.0)
    session, episode = future.result().session, future.result().observation.episode
    # the reset's first observation goes over the topic too; it answers no command
    _spin_until(rclpy_node, lambda: len(answers) >= 1, timeout=10.0)
    assert [(a.command_seq, a.step) for a in answers] == [(0, 0)]
    answers.clear()

    rng = np.random.default_rng(1234)
    accepted = rejected = 0
    expected_status = {}
    for seq in range(1, n_messages + 1):
        command, valid = _fuzz_command(rng, seq, action_dim, session, episode)
        ok = valid and accepted < episode_steps  # after the last step the episode is over
        accepted += ok
        rejected += not ok
        expected_status[seq] = GoalObservation.STATUS_OK if ok else GoalObservation.STATUS_REJECTED
        publisher.publish(command)
        if seq % BURST == 0:  # the command queue is as deep as the lockstep contract needs
            _spin_until(rclpy_node, lambda n=seq: len(answers) >= n, timeout=10.0)
    _spin_until(rclpy_node, lambda: len(answers) >= n_messages, timeout=10.0)
    assert len(answers) == n_messages, f"{len(answers)} answers:\n{sim.output()[-2000:]}"
    assert {a.command_seq: a.status for a in answers} == expected_status
    for answer in answers:
        assert all(math.isfinite(v) for v in answer.observation)
        if answer.status == GoalObservation.STATUS_REJECTED:
            assert answer.status_message
    stepped = [(a.episode, a.step, a.damaged) for a in answers if a.status == a.STATUS_OK]
    if task == "soft_pick_and_place":
        # One report per stepped command (plus the reset's), agreeing with its observation.
        _spin_until(rclpy_node, lambda: len(damage) >= len(stepped) + 1, timeout=10.0)
        assert [(d.episode, d.step, d.damaged) for d in damage[1:]] == stepped
        for report in damage:
            values = (report.peak_force, report.peak_pressure, report.peak_impact_energy)
            assert all(math.isfinite(v) and v >= 0.0 for v in values)
            assert bool(report.reason) == report.damaged
    else:
        assert damage == [] and not any(flag for _, _, flag in stepped)

    # Still serving: a reset and a good step.
    future = reset.call_async(Reset.Request(seed=5, session=session))
    rclpy.spin_until_future_complete(rclpy_node, future, timeout_sec=10.0)
    assert future.result().success and future.result().session == session
    episode = future.result().observation.episode
    publisher.publish(
        ArmCommand(session=session, episode=episode, seq=1, values=[0.0] * (action_dim - 1) + [1.0])
    )
    _spin_until(rclpy_node, lambda: len(answers) > n_messages + 1, timeout=10.0)
    first, step = answers[n_messages:]  # the reset's observation, then the step's answer
    assert (first.command_seq, first.step) == (0, 0)
    assert step.status == GoalObservation.STATUS_OK and step.step == 1

    sim.stop()
    assert f"{n_messages + 1} commands, {rejected} rejected" in sim.output()
