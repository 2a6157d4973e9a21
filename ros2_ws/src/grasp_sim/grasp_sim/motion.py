"""Jerk-limited arm motion, as a real Panda's motion generator gives it.

Every control step gives the arm a new joint target. On the robot, a motion generator turns
that target into a trajectory whose velocity, acceleration and jerk stay within libfranka's
limits, sampled at the control loop's rate; a jump to the target would end in a reflex error.
:class:`JointMotion` does the same with Ruckig (the online trajectory generator MoveIt 2 and
frankx use): from the commanded position, velocity and acceleration it plans a time-optimal,
jerk-limited profile that comes to rest at the target, and the physics substeps follow its
samples. A new target re-plans from where the profile is, so the motion stays smooth across
control steps.

The commanded state is the generator's own, as on the robot (the joint controller then tracks
it); teleports (:meth:`JointMotion.reset`) start it anew from the measured joints at rest.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from grasp_interface import robot_limits

_REPLANS = 4
"""Most plans of one target: each scales the accelerations by the hand's excess of the last."""
_RELAX = 1.25
"""How much a plan may raise the acceleration scale the last plan needed, toward 1."""
MARGIN = 0.9
"""The share of each velocity, acceleration and jerk limit the trajectory plans with (as frankx's
``dynamic_rel`` or MoveIt's scaling factors): the joint controller tracking it adds a little on
top, and the measured motion must stay within the limits, not just the commanded one."""


class JointMotion:
    """A jerk-limited trajectory of the arm joints toward the latest target.

    Args:
        positions: The joints' positions at rest (rad) to start from.
        velocity: Largest joint speeds (rad/s); the plan uses :data:`MARGIN` of them.
        acceleration: Largest joint accelerations (rad/s²), likewise.
        jerk: Largest joint jerks (rad/s³), likewise.

    Attributes:
        position: The commanded positions (rad) at the last :meth:`advance`, a list.
        velocity: The commanded velocities (rad/s), a list.
        acceleration: The commanded accelerations (rad/s²), a list.

    Raises:
        ValueError: If the limits are not positive, or their lengths differ.
    """

    def __init__(
        self,
        positions: Sequence[float],
        velocity: Sequence[float] = robot_limits.JOINT_VELOCITY,
        acceleration: Sequence[float] = robot_limits.JOINT_ACCELERATION,
        jerk: Sequence[float] = robot_limits.JOINT_JERK,
    ) -> None:
        dof = len(positions)
        limits = [MARGIN * np.asarray(v, dtype=np.float64) for v in (velocity, acceleration, jerk)]
        if any(v.shape != (dof,) or not np.all(v > 0.0) for v in limits):
            raise ValueError(f"the limits must be {dof} positive numbers each")
        self.dof = dof
        self._otg = Ruckig(dof)
        self._input = InputParameter(dof)
        self._input.max_velocity = limits[0].tolist()
        self._acceleration, self._jerk = limits[1], limits[2]
        self._input.target_velocity = [0.0] * dof
        self._input.target_acceleration = [0.0] * dof
        self._trajectory = Trajectory(dof)
        self._scale = 1.0
        self._time = 0.0
        self._moving = False
        self.position: list[float] = []
        self.velocity: list[float] = []
        self.acceleration: list[float] = []
        self.reset(positions)

    def reset(self, positions: Sequence[float]) -> None:
        """Start from ``positions`` at rest, holding them."""
        self.position = [float(v) for v in positions]
        self.velocity = [0.0] * self.dof
        self.acceleration = [0.0] * self.dof
        self._moving = False
        self._scale = 1.0

    def plan(
        self,
        target: Sequence[float],
        hand_jacobian: np.ndarray | None = None,
        horizon: Sequence[float] = (),
    ) -> None:
        """Plan from the commanded state to rest at ``target`` (rad).

        With the hand's Jacobian, the plan also keeps the hand's translation within
        :data:`MARGIN` of libfranka's Cartesian limits, as a Cartesian motion generator must: the
        joints' accelerations at the ``horizon`` times (the substeps that will run before the
        next target) map through the Jacobian to the hand's, and a plan whose peak is too high
        is made again with every joint's acceleration scaled down by the excess. The jerk limits
        are scaled by a bound that holds for any combination of joints (the sum over joints of
        each one's reach times its limit), which costs little time: jerk only shapes the first
        milliseconds of a change of acceleration.

        Args:
            target: The joint positions to come to rest at.
            hand_jacobian: (3, dof) linear Jacobian of the hand at the arm's pose, or None.
            horizon: Seconds from now at which to check the hand's acceleration.

        Raises:
            ValueError: If Ruckig finds no trajectory (a target that is not finite).
        """
        inp = self._input
        acceleration, jerk = self._acceleration, self._jerk
        if hand_jacobian is not None:
            reach = np.linalg.norm(hand_jacobian, axis=0)
            jerk = jerk * _within(float(reach @ jerk), robot_limits.CARTESIAN_JERK)
        inp.max_jerk = jerk.tolist()
        inp.current_position = self.position
        inp.current_velocity = self.velocity
        inp.current_acceleration = self.acceleration
        inp.target_position = [float(v) for v in target]
        # Start from the scale the last plan needed, raised a little: the arm's pose and motion
        # change slowly, so one plan is usually enough.
        self._scale = min(1.0, self._scale * _RELAX)
        acceleration = acceleration * self._scale
        allowed = MARGIN * robot_limits.CARTESIAN_ACCELERATION
        if hand_jacobian is not None:
            # The profile starts from the acceleration it has: that part no plan can lower.
            allowed = max(allowed, float(np.linalg.norm(hand_jacobian @ self.acceleration)))
        for _ in range(_REPLANS):
            inp.max_acceleration = acceleration.tolist()
            result = self._otg.calculate(inp, self._trajectory)
            if result not in (Result.Working, Result.Finished):
                raise ValueError(f"no arm trajectory to {list(target)}: ruckig says {result.name}")
            if hand_jacobian is None or not len(horizon):
                break
            samples = np.array([self._trajectory.at_time(t)[2] for t in horizon])
            peak = float(np.linalg.norm(samples @ hand_jacobian.T, axis=1).max())
            if peak <= allowed:
                break
            scale = allowed / peak
            acceleration = acceleration * scale
            self._scale *= scale
        self._time = 0.0
        self._moving = True

    def advance(self, dt: float) -> bool:
        """Move the commanded state ``dt`` seconds along the profile (then at rest on it);
        says whether it changed.
        """
        if not self._moving:
            return False
        self._time += dt
        trajectory = self._trajectory
        if self._time >= trajectory.duration:
            self.position = trajectory.at_time(trajectory.duration)[0]
            self.velocity = [0.0] * self.dof
            self.acceleration = [0.0] * self.dof
            self._moving = False
            return True
        # Lists, as pybullet takes them: this runs before every physics substep.
        self.position, self.velocity, self.acceleration = trajectory.at_time(self._time)
        return True


def _within(bound: float, limit: float) -> float:
    """The factor that brings a Cartesian ``bound`` to :data:`MARGIN` of ``limit`` (at most 1)."""
    return min(1.0, MARGIN * limit / bound) if bound > 0.0 else 1.0
