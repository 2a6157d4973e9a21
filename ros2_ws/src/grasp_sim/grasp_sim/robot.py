"""Franka Emika Panda arm with Cartesian end-effector control."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from grasp_sim.physics import PyBullet


class JointState(NamedTuple):
    """Joint names with positions (rad or m), velocities and applied motor efforts (N m or N)."""

    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray


class Panda:
    """Panda arm driven by end-effector displacements solved with inverse kinematics.

    An action is ``[dx, dy, dz]`` (plus a finger-width command when the gripper is not blocked),
    each component in [-1, 1]. The displacement is scaled by :attr:`EE_STEP` and added to the
    current end-effector position; the resulting target is clipped to the workspace box and
    converted to arm joint targets by inverse kinematics with the gripper pointing down.

    The robot state is read once per control step by :meth:`update_state` and cached, so the
    observation, the achieved goal and the next action all share one physics query.

    All positions and velocities are in the world frame (REP-103: x forward, y left, z up), whose
    origin lies on the table top surface.

    Args:
        sim: Physics server to load the robot into.
        block_gripper: Whether the fingers stay closed and the action has no gripper component.
        base_position: Position of the fixed base.
        workspace_low: Lower corner of the box end-effector targets are clipped to.
        workspace_high: Upper corner of the box end-effector targets are clipped to.
    """

    BODY_NAME = "panda"
    URDF = "franka_panda/panda.urdf"
    ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6)
    FINGER_JOINTS = (9, 10)
    JOINTS = ARM_JOINTS + FINGER_JOINTS
    EE_LINK = 11
    NEUTRAL_ANGLES = (0.00, 0.41, 0.00, -1.85, 0.00, 2.26, 0.79, 0.0, 0.0)
    JOINT_FORCES = (87.0, 87.0, 87.0, 87.0, 12.0, 120.0, 120.0, 170.0, 170.0)
    EE_ORIENTATION = (1.0, 0.0, 0.0, 0.0)
    EE_STEP = 0.05
    FINGER_STEP = 0.2
    MAX_FINGER_WIDTH = 0.08
    WORKSPACE_LOW = (-0.3, -0.3, 0.0)
    WORKSPACE_HIGH = (0.3, 0.3, 0.4)

    def __init__(
        self,
        sim: PyBullet,
        block_gripper: bool = True,
        base_position: Sequence[float] = (-0.6, 0.0, 0.0),
        workspace_low: Sequence[float] = WORKSPACE_LOW,
        workspace_high: Sequence[float] = WORKSPACE_HIGH,
    ) -> None:
        self._sim = sim
        self.block_gripper = block_gripper
        self.workspace_low = np.array(workspace_low, dtype=np.float64)
        self.workspace_high = np.array(workspace_high, dtype=np.float64)
        if self.workspace_low.shape != (3,) or not np.all(self.workspace_low < self.workspace_high):
            raise ValueError(
                f"workspace bounds must be 3-vectors with low < high, got {workspace_low} and "
                f"{workspace_high}"
            )
        sim.load_urdf(self.BODY_NAME, self.URDF, base_position, use_fixed_base=True)
        sim.set_joint_angles(self.BODY_NAME, self.JOINTS, self.NEUTRAL_ANGLES)
        self.joint_names = sim.get_joint_names(self.BODY_NAME, self.JOINTS)
        self._ee_position = np.zeros(3)
        self._ee_velocity = np.zeros(3)
        self._finger_width = 0.0
        self.update_state()

    @property
    def action_dim(self) -> int:
        """Number of action components."""
        return 3 if self.block_gripper else 4

    @property
    def observation_dim(self) -> int:
        """Number of proprioceptive observation components."""
        return 6 if self.block_gripper else 7

    @property
    def ee_position(self) -> np.ndarray:
        """End-effector position (3,) in metres at the last state update (read-only)."""
        return self._ee_position

    @property
    def ee_velocity(self) -> np.ndarray:
        """End-effector linear velocity (3,) in m/s at the last state update (read-only)."""
        return self._ee_velocity

    @property
    def finger_width(self) -> float:
        """Distance between the fingers in metres at the last state update."""
        return self._finger_width

    def update_state(self) -> None:
        """Reads the end-effector state (and finger width) from the simulation into the cache."""
        position, velocity = self._sim.get_link_state(self.BODY_NAME, self.EE_LINK)
        position.flags.writeable = False
        velocity.flags.writeable = False
        self._ee_position = position
        self._ee_velocity = velocity
        if not self.block_gripper:
            self._finger_width = float(
                self._sim.get_joint_angles(self.BODY_NAME, self.FINGER_JOINTS).sum()
            )

    def set_action(self, action: np.ndarray) -> None:
        """Sets joint motor targets for one control step.

        Args:
            action: Float array of shape ``(action_dim,)`` with components in [-1, 1].
        """
        target = np.clip(
            self._ee_position + action[:3] * self.EE_STEP, self.workspace_low, self.workspace_high
        )
        arm_angles = self._sim.inverse_kinematics(
            self.BODY_NAME, self.EE_LINK, target, self.EE_ORIENTATION
        )[: len(self.ARM_JOINTS)]
        if self.block_gripper:
            finger_angle = 0.0
        else:
            width = self._finger_width + float(action[3]) * self.FINGER_STEP
            finger_angle = min(max(width, 0.0), self.MAX_FINGER_WIDTH) / 2.0
        self._sim.control_joints(
            self.BODY_NAME,
            self.JOINTS,
            np.append(arm_angles, (finger_angle, finger_angle)),
            self.JOINT_FORCES,
        )

    def get_obs(self) -> np.ndarray:
        """Returns the proprioceptive observation from the cached state.

        Returns:
            End-effector position (m) and linear velocity (m/s), followed by the finger width (m)
            when the gripper is not blocked; shape ``(observation_dim,)``.
        """
        if self.block_gripper:
            return np.concatenate((self._ee_position, self._ee_velocity))
        return np.concatenate((self._ee_position, self._ee_velocity, (self._finger_width,)))

    def joint_state(self) -> JointState:
        """Queries the 7 arm joints and the 2 finger joints.

        Returns:
            Names, positions, velocities and applied motor efforts, in :attr:`JOINTS` order.
        """
        positions, velocities, efforts = self._sim.get_joint_states(self.BODY_NAME, self.JOINTS)
        return JointState(self.joint_names, positions, velocities, efforts)
