"""The simulated Franka Panda: :class:`grasp_sim.env.GoalEnvCore` with camera and tactile."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from grasp_interface.backend import (
    CameraImages,
    CameraModel,
    FingerReading,
    JointState,
    Observation,
    Pose,
    RobotBackend,
    StepResult,
)
from grasp_interface.spec import TaskSpec
from grasp_sim.camera import Camera
from grasp_sim.camera_model import CameraConfig
from grasp_sim.env import GoalEnvCore
from grasp_sim.tactile import TactileSensor


class PyBulletBackend(RobotBackend):
    """One PyBullet world serving one task."""

    def __init__(self, task: str, reward_type: str, control_mode: str = "ee") -> None:
        self._env = GoalEnvCore(task=task, reward_type=reward_type, control_mode=control_mode)
        self._tactile = TactileSensor(self._env.sim)
        self._camera: Camera | None = None

    @property
    def spec(self) -> TaskSpec:
        return self._env.spec

    def observation_layout(self) -> list[tuple[str, int, int, str]]:
        return self._env.observation_layout()

    @property
    def step_count(self) -> int:
        return self._env.step_count

    def reset(
        self,
        seed: int | None,
        goal: Sequence[float] | None = None,
        object_position: Sequence[float] | None = None,
    ) -> Observation:
        return self._env.reset(seed=seed, goal=goal, object_position=object_position)

    def step(self, action: np.ndarray) -> StepResult:
        return self._env.step(action)

    def step_joint_targets(self, positions: np.ndarray, finger_width: float | None) -> StepResult:
        return self._env.step_joint_targets(positions, finger_width)

    def command_limits(self) -> tuple[np.ndarray, np.ndarray, float]:
        return self._env.command_limits()

    def gripper_move(self, width: float, speed: float) -> bool:
        return self._env.gripper_move(width, speed)

    def gripper_grasp(
        self, width: float, speed: float, force: float, epsilon_inner: float, epsilon_outer: float
    ) -> bool:
        return self._env.gripper_grasp(width, speed, force, epsilon_inner, epsilon_outer)

    def finger_width(self) -> float:
        return self._env.finger_width()

    def joint_state(self) -> JointState:
        return self._env.joint_state()

    def poses(self) -> dict[str, Pose]:
        return self._env.poses()

    def tactile(self) -> Sequence[FingerReading]:
        return self._tactile.read()

    def configure_camera(
        self,
        width: int,
        height: int,
        fov_deg: float,
        eye: Sequence[float],
        target: Sequence[float],
    ) -> CameraModel:
        config = CameraConfig(
            width=width, height=height, fov_deg=fov_deg, position=tuple(eye), target=tuple(target)
        )
        self._camera = Camera(self._env.sim, config)
        intrinsics = self._camera.intrinsics()
        position, orientation = self._camera.optical_pose()
        return CameraModel(
            width=width,
            height=height,
            k=tuple(float(v) for v in np.ravel(intrinsics.k)),
            p=tuple(float(v) for v in np.ravel(intrinsics.p)),
            position=tuple(float(v) for v in position),
            orientation=tuple(float(v) for v in orientation),
        )

    def capture(self) -> CameraImages:
        if self._camera is None:
            raise RuntimeError("configure_camera() first")
        return self._camera.capture()

    def close(self) -> None:
        self._env.close()
