"""The limits of the real Franka Panda and Franka Hand, the one place that states them.

A policy is trained under these, and a backend, simulated or real, must keep its motion within
them: a real Panda aborts a motion that breaks them with a reflex error (for example a
motion-generator acceleration discontinuity), so a policy that leans on faster motion does not
transfer. The simulator's arm follows a jerk-limited trajectory within them
(``grasp_sim.motion``), and the conformance suite checks any backend against them at the physics
(or control-loop) rate.

Sources:
    * Arm: libfranka ``include/franka/rate_limiting.h`` (``kMaxJointVelocity``,
      ``kMaxJointAcceleration``, ``kMaxJointJerk``, ``kMaxTranslationalVelocity``,
      ``kMaxTranslationalAcceleration``, ``kMaxTranslationalJerk``), repeated in frankx
      ``robot.hpp``; joint torques (87 N m for joints 1-4, 12 N m for joints 5-7) from the
      Franka Control Interface documentation's robot and interface specifications.
    * Hand: 80 mm maximum opening and about 70 N continuous grasping force (140 N peak), as the
      Franka Hand's product data states them (quoted from secondary sources); 0.1 m/s largest
      opening speed, frankx ``gripper.hpp`` (``max_speed``). The two fingers are mechanically
      coupled: they move together, mirror images of each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARM_DOF = 7

JOINT_VELOCITY = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
"""Largest joint speeds in rad/s, joints 1-7."""
JOINT_ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
"""Largest joint accelerations in rad/s², joints 1-7."""
JOINT_JERK = (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)
"""Largest joint jerks in rad/s³, joints 1-7."""
JOINT_TORQUE = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
"""Largest joint torques in N m, joints 1-7."""

CARTESIAN_VELOCITY = 1.7
"""Largest translational speed of the hand in m/s (Cartesian motion generators)."""
CARTESIAN_ACCELERATION = 13.0
"""Largest translational acceleration of the hand in m/s² (Cartesian motion generators)."""
CARTESIAN_JERK = 6500.0
"""Largest translational jerk of the hand in m/s³ (Cartesian motion generators)."""

HAND_MAX_WIDTH = 0.08
"""Largest distance between the fingers in metres."""
HAND_CONTINUOUS_FORCE = 70.0
"""Grasping force in N the hand holds continuously: what each finger presses on an object."""
HAND_PEAK_FORCE = 140.0
"""Largest grasping force in N, for short times."""
HAND_MAX_SPEED = 0.1
"""Largest speed in m/s at which the finger width changes (each finger moves at half of it)."""

LIMIT_TOLERANCE = 1.1
"""How far above a limit a measured peak may lie in a backend's check: the p99 of a motion must
stay at or below each limit, its maximum at or below this many times it (a measured acceleration
carries the noise of differentiating measured velocities)."""


@dataclass(frozen=True)
class MotionReport:
    """How a sampled arm motion compares with the joint limits, joint by joint.

    Attributes:
        velocity_p99: 99th percentile of each joint's speed over its limit.
        velocity_max: Largest speed of each joint over its limit.
        acceleration_p99: 99th percentile of each joint's acceleration over its limit.
        acceleration_max: Largest acceleration of each joint over its limit.
        samples: How many velocity samples it rests on.
    """

    velocity_p99: np.ndarray
    velocity_max: np.ndarray
    acceleration_p99: np.ndarray
    acceleration_max: np.ndarray
    samples: int

    def violations(self, tolerance: float = LIMIT_TOLERANCE) -> list[str]:
        """What breaks the limits: a p99 above 1, or a maximum above ``tolerance``."""
        found = []
        for name, p99, peak in (
            ("velocity", self.velocity_p99, self.velocity_max),
            ("acceleration", self.acceleration_p99, self.acceleration_max),
        ):
            for joint in range(len(p99)):
                if p99[joint] > 1.0 or peak[joint] > tolerance:
                    found.append(
                        f"joint {joint + 1} {name}: p99 {p99[joint]:.2f}, max "
                        f"{peak[joint]:.2f} of the limit"
                    )
        return found


def motion_report(velocities: np.ndarray, times: float | np.ndarray) -> MotionReport:
    """Compare sampled arm joint velocities with the limits.

    The accelerations are the velocities' differences: sample at the physics or control-loop
    rate (a 25 Hz observation hides a jerk that lasts a few milliseconds).

    Args:
        velocities: (samples, 7) joint velocities in rad/s, in time order.
        times: The seconds between two samples, or each sample's time (samples,).

    Raises:
        ValueError: If the shape is not (samples >= 2, 7), or the times do not increase.
    """
    velocities = np.asarray(velocities, dtype=np.float64)
    if velocities.ndim != 2 or velocities.shape[1] != ARM_DOF or len(velocities) < 2:
        raise ValueError(f"need (samples >= 2, {ARM_DOF}) velocities, got {velocities.shape}")
    if np.ndim(times) == 0:
        dt = np.full(len(velocities) - 1, float(times))
    else:
        dt = np.diff(np.asarray(times, dtype=np.float64))
        if dt.shape != (len(velocities) - 1,):
            raise ValueError(f"need {len(velocities)} sample times, got {np.shape(times)}")
    if not np.all(dt > 0.0):
        raise ValueError("the sample times must increase")
    speed = np.abs(velocities) / np.asarray(JOINT_VELOCITY)
    acceleration = (
        np.abs(np.diff(velocities, axis=0)) / dt[:, None] / np.asarray(JOINT_ACCELERATION)
    )
    return MotionReport(
        velocity_p99=np.percentile(speed, 99, axis=0),
        velocity_max=speed.max(axis=0),
        acceleration_p99=np.percentile(acceleration, 99, axis=0),
        acceleration_max=acceleration.max(axis=0),
        samples=len(velocities),
    )


def describe() -> str:
    """The limits as a Markdown table, as the contract's documentation shows them."""
    joints = "| quantity | joints 1-7 |\n|---|---|\n"
    for name, values, unit in (
        ("velocity", JOINT_VELOCITY, "rad/s"),
        ("acceleration", JOINT_ACCELERATION, "rad/s²"),
        ("jerk", JOINT_JERK, "rad/s³"),
        ("torque", JOINT_TORQUE, "N m"),
    ):
        joints += f"| {name} ({unit}) | {', '.join(f'{v:g}' for v in values)} |\n"
    hand = (
        f"| hand | {HAND_MAX_WIDTH * 1000:g} mm opening, {HAND_CONTINUOUS_FORCE:g} N continuous "
        f"({HAND_PEAK_FORCE:g} N peak) grasp force, {HAND_MAX_SPEED:g} m/s width speed, "
        "fingers coupled |\n"
    )
    cartesian = (
        f"| hand translation (Cartesian generators) | {CARTESIAN_VELOCITY:g} m/s, "
        f"{CARTESIAN_ACCELERATION:g} m/s², {CARTESIAN_JERK:g} m/s³ |\n"
    )
    return joints + cartesian + hand


if __name__ == "__main__":
    print(describe(), end="")
