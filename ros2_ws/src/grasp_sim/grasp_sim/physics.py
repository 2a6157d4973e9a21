"""Thin wrapper around a headless PyBullet physics server.

This is the only module of the simulator that imports :mod:`pybullet`. Bodies are addressed by
name; every query returns NumPy arrays in SI units (metres, radians, seconds) expressed in the
world frame (REP-103: x forward, y left, z up).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet
import pybullet_data

Vector = Sequence[float] | np.ndarray

_IDENTITY_QUATERNION = (0.0, 0.0, 0.0, 1.0)


class PyBullet:
    """A PyBullet server in DIRECT mode (no GUI, no rendering) that steps at a fixed rate.

    One control step advances the simulation by ``n_substeps`` physics steps of ``timestep``
    seconds each.

    Args:
        timestep: Physics step in seconds.
        n_substeps: Physics steps per control step.
        gravity: Gravitational acceleration along z in m/s^2.

    Raises:
        ValueError: If ``timestep`` or ``n_substeps`` is not positive.
    """

    def __init__(
        self,
        timestep: float = 0.002,
        n_substeps: int = 20,
        gravity: float = -9.81,
    ) -> None:
        if timestep <= 0.0 or n_substeps < 1:
            raise ValueError(
                f"timestep must be > 0 and n_substeps >= 1, got {timestep} and {n_substeps}"
            )
        self.timestep = timestep
        self.n_substeps = n_substeps
        self._client: int | None = pybullet.connect(pybullet.DIRECT)
        self._bodies: dict[str, int] = {}
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self._id)
        pybullet.setTimeStep(timestep, physicsClientId=self._id)
        pybullet.setGravity(0.0, 0.0, gravity, physicsClientId=self._id)

    @property
    def dt(self) -> float:
        """Duration of one control step in seconds."""
        return self.timestep * self.n_substeps

    @property
    def _id(self) -> int:
        if self._client is None:
            raise RuntimeError("the physics server is closed")
        return self._client

    def _body(self, name: str) -> int:
        try:
            return self._bodies[name]
        except KeyError:
            known = sorted(self._bodies)
            raise KeyError(f"no body named {name!r}; known bodies: {known}") from None

    def _register(self, name: str, body_id: int) -> int:
        if name in self._bodies:
            raise ValueError(f"a body named {name!r} already exists")
        self._bodies[name] = body_id
        return body_id

    def load_urdf(
        self,
        name: str,
        file_name: str,
        base_position: Vector,
        base_orientation: Vector = _IDENTITY_QUATERNION,
        use_fixed_base: bool = False,
    ) -> int:
        """Loads a URDF model, resolved against the bundled ``pybullet_data`` directory.

        Args:
            name: Name to address the body by.
            file_name: URDF path, absolute or relative to ``pybullet_data``.
            base_position: Base position (x, y, z).
            base_orientation: Base orientation as a quaternion (x, y, z, w).
            use_fixed_base: Whether the base is fixed to the world.

        Returns:
            The PyBullet body id.
        """
        body_id = pybullet.loadURDF(
            file_name,
            basePosition=base_position,
            baseOrientation=base_orientation,
            useFixedBase=use_fixed_base,
            physicsClientId=self._id,
        )
        return self._register(name, body_id)

    def create_box(
        self,
        name: str,
        half_extents: Vector,
        mass: float,
        position: Vector,
        rgba_color: Vector,
        ghost: bool = False,
        lateral_friction: float | None = None,
    ) -> int:
        """Creates a box; a mass of zero makes it static.

        Args:
            name: Name to address the body by.
            half_extents: Half of the box size along x, y and z.
            mass: Mass in kg.
            position: Centre position (x, y, z).
            rgba_color: Visual colour, components in [0, 1].
            ghost: Whether the box is visual only (no collision).
            lateral_friction: Lateral friction coefficient; ``None`` keeps the default.

        Returns:
            The PyBullet body id.
        """
        return self._create_shape(
            name,
            pybullet.GEOM_BOX,
            mass,
            position,
            rgba_color,
            ghost,
            lateral_friction,
            halfExtents=half_extents,
        )

    def create_sphere(
        self,
        name: str,
        radius: float,
        mass: float,
        position: Vector,
        rgba_color: Vector,
        ghost: bool = False,
        lateral_friction: float | None = None,
    ) -> int:
        """Creates a sphere; a mass of zero makes it static.

        Args:
            name: Name to address the body by.
            radius: Radius in metres.
            mass: Mass in kg.
            position: Centre position (x, y, z).
            rgba_color: Visual colour, components in [0, 1].
            ghost: Whether the sphere is visual only (no collision), as for goal markers.
            lateral_friction: Lateral friction coefficient; ``None`` keeps the default.

        Returns:
            The PyBullet body id.
        """
        return self._create_shape(
            name,
            pybullet.GEOM_SPHERE,
            mass,
            position,
            rgba_color,
            ghost,
            lateral_friction,
            radius=radius,
        )

    def _create_shape(
        self,
        name: str,
        shape_type: int,
        mass: float,
        position: Vector,
        rgba_color: Vector,
        ghost: bool,
        lateral_friction: float | None,
        **shape_kwargs: object,
    ) -> int:
        visual = pybullet.createVisualShape(
            shape_type, rgbaColor=rgba_color, physicsClientId=self._id, **shape_kwargs
        )
        collision = (
            -1
            if ghost
            else pybullet.createCollisionShape(shape_type, physicsClientId=self._id, **shape_kwargs)
        )
        body_id = pybullet.createMultiBody(
            baseMass=mass,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=position,
            physicsClientId=self._id,
        )
        if lateral_friction is not None:
            pybullet.changeDynamics(
                body_id, -1, lateralFriction=lateral_friction, physicsClientId=self._id
            )
        return self._register(name, body_id)

    def set_base_pose(
        self, name: str, position: Vector, orientation: Vector = _IDENTITY_QUATERNION
    ) -> None:
        """Teleports a body's base to a pose.

        Args:
            name: Body name.
            position: Base position (x, y, z).
            orientation: Base orientation as a quaternion (x, y, z, w).
        """
        pybullet.resetBasePositionAndOrientation(
            self._body(name), position, orientation, physicsClientId=self._id
        )

    def get_base_position(self, name: str) -> np.ndarray:
        """Returns a body's base position (3,) in metres."""
        position, _ = pybullet.getBasePositionAndOrientation(
            self._body(name), physicsClientId=self._id
        )
        return np.array(position)

    def get_base_velocity(self, name: str) -> np.ndarray:
        """Returns a body's base linear velocity (3,) in m/s."""
        linear, _ = pybullet.getBaseVelocity(self._body(name), physicsClientId=self._id)
        return np.array(linear)

    def get_link_state(self, name: str, link: int) -> tuple[np.ndarray, np.ndarray]:
        """Returns a link frame's position and linear velocity with a single query.

        Args:
            name: Body name.
            link: Link index.

        Returns:
            The position (3,) in metres and the linear velocity (3,) in m/s.
        """
        state = pybullet.getLinkState(
            self._body(name),
            link,
            computeLinkVelocity=1,
            computeForwardKinematics=1,
            physicsClientId=self._id,
        )
        return np.array(state[4]), np.array(state[6])

    def get_link_position(self, name: str, link: int) -> np.ndarray:
        """Returns a link frame's position (3,) in metres."""
        state = pybullet.getLinkState(
            self._body(name), link, computeForwardKinematics=1, physicsClientId=self._id
        )
        return np.array(state[4])

    def get_link_velocity(self, name: str, link: int) -> np.ndarray:
        """Returns a link's linear velocity (3,) in m/s."""
        return self.get_link_state(name, link)[1]

    def get_joint_states(
        self, name: str, joints: Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns joint positions, velocities and applied motor efforts with a single query.

        Args:
            name: Body name.
            joints: Joint indices.

        Returns:
            Positions (rad or m), velocities (rad/s or m/s) and applied motor efforts (N m or N),
            each of shape ``(len(joints),)``.
        """
        states = pybullet.getJointStates(self._body(name), joints, physicsClientId=self._id)
        positions, velocities, _, efforts = zip(*states, strict=True)
        return np.array(positions), np.array(velocities), np.array(efforts)

    def get_joint_angles(self, name: str, joints: Sequence[int]) -> np.ndarray:
        """Returns joint positions (rad or m), shape ``(len(joints),)``."""
        states = pybullet.getJointStates(self._body(name), joints, physicsClientId=self._id)
        return np.array([state[0] for state in states])

    def get_joint_velocities(self, name: str, joints: Sequence[int]) -> np.ndarray:
        """Returns joint velocities (rad/s or m/s), shape ``(len(joints),)``."""
        states = pybullet.getJointStates(self._body(name), joints, physicsClientId=self._id)
        return np.array([state[1] for state in states])

    def get_joint_names(self, name: str, joints: Sequence[int]) -> tuple[str, ...]:
        """Returns the URDF names of the given joints."""
        body = self._body(name)
        return tuple(
            pybullet.getJointInfo(body, joint, physicsClientId=self._id)[1].decode()
            for joint in joints
        )

    def set_joint_angles(self, name: str, joints: Sequence[int], angles: Vector) -> None:
        """Teleports joints to the given positions with zero velocity.

        Args:
            name: Body name.
            joints: Joint indices.
            angles: Joint positions (rad or m), one per joint.
        """
        body = self._body(name)
        for joint, angle in zip(joints, angles, strict=True):
            pybullet.resetJointState(body, joint, angle, 0.0, physicsClientId=self._id)

    def control_joints(
        self, name: str, joints: Sequence[int], target_angles: Vector, forces: Sequence[float]
    ) -> None:
        """Sets position-control targets for joint motors.

        Args:
            name: Body name.
            joints: Joint indices.
            target_angles: Target positions (rad or m), one per joint.
            forces: Maximum motor efforts (N m or N), one per joint.
        """
        pybullet.setJointMotorControlArray(
            self._body(name),
            joints,
            pybullet.POSITION_CONTROL,
            targetPositions=target_angles,
            forces=forces,
            physicsClientId=self._id,
        )

    def inverse_kinematics(
        self, name: str, link: int, position: Vector, orientation: Vector
    ) -> np.ndarray:
        """Solves inverse kinematics for a link pose, seeded with the current joint positions.

        Args:
            name: Body name.
            link: Link index.
            position: Target link position (x, y, z).
            orientation: Target link orientation as a quaternion (x, y, z, w).

        Returns:
            Target positions of all movable joints, in joint index order.
        """
        return np.array(
            pybullet.calculateInverseKinematics(
                self._body(name),
                link,
                targetPosition=position,
                targetOrientation=orientation,
                physicsClientId=self._id,
            )
        )

    def step(self) -> None:
        """Advances the simulation by one control step (``n_substeps`` physics steps)."""
        client = self._id
        for _ in range(self.n_substeps):
            pybullet.stepSimulation(physicsClientId=client)

    def save_state(self) -> int:
        """Snapshots the whole simulation in memory and returns the snapshot id."""
        return pybullet.saveState(physicsClientId=self._id)

    def restore_state(self, state_id: int) -> None:
        """Restores a snapshot taken with :meth:`save_state`."""
        pybullet.restoreState(stateId=state_id, physicsClientId=self._id)

    def close(self) -> None:
        """Disconnects from the physics server; calling it again does nothing."""
        if self._client is not None:
            pybullet.disconnect(physicsClientId=self._client)
            self._client = None
