"""Goal-conditioned tasks: the scene, the goal and what counts as achieving it."""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from grasp_sim import rewards
from grasp_sim.physics import PyBullet
from grasp_sim.robot import Panda


@dataclass(frozen=True)
class SamplingBox:
    """Axis-aligned box that positions are sampled from uniformly.

    Attributes:
        low: Lower corner.
        high: Upper corner.
    """

    low: tuple[float, ...]
    high: tuple[float, ...]

    @classmethod
    def around(cls, centre: Sequence[float], side: float) -> SamplingBox:
        """Builds a cube of edge length ``side`` centred at ``centre``."""
        half = side / 2.0
        return cls(tuple(c - half for c in centre), tuple(c + half for c in centre))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """Draws one point uniformly from the box."""
        return rng.uniform(self.low, self.high)

    def contains(self, point: Sequence[float] | np.ndarray) -> bool:
        """Whether ``point`` lies inside the box, boundary included."""
        p = np.asarray(point)
        return bool(np.all(p >= self.low) and np.all(p <= self.high))


class Task(abc.ABC):
    """A goal-conditioned task built on a table in front of the robot.

    The scene is a floor plane, a table whose top surface lies at z = 0, and whatever a
    subclass adds. Subclasses set the class attributes, sample the goal in :meth:`reset` and
    report observations from state that is already cached where possible, so that a control step
    costs as few physics queries as it can.

    Args:
        sim: Physics server to build the scene in.
        robot: The robot acting in the scene.
    """

    name: ClassVar[str]
    goal_range: ClassVar[SamplingBox]
    observation_dim: ClassVar[int]
    goal_dim: ClassVar[int] = 3
    block_gripper: ClassVar[bool] = True
    distance_threshold: ClassVar[float] = 0.05
    table_length: ClassVar[float] = 1.1
    table_width: ClassVar[float] = 0.7
    table_height: ClassVar[float] = 0.4
    table_x_offset: ClassVar[float] = -0.3

    def __init__(self, sim: PyBullet, robot: Panda) -> None:
        self._sim = sim
        self._robot = robot
        self._goal = np.zeros(self.goal_dim)
        sim.create_box(
            "plane",
            half_extents=(3.0, 3.0, 0.01),
            mass=0.0,
            position=(0.0, 0.0, -self.table_height - 0.01),
            rgba_color=(0.15, 0.15, 0.15, 1.0),
        )
        sim.create_box(
            "table",
            half_extents=(self.table_length / 2, self.table_width / 2, self.table_height / 2),
            mass=0.0,
            position=(self.table_x_offset, 0.0, -self.table_height / 2),
            rgba_color=(0.95, 0.95, 0.95, 1.0),
        )

    @property
    def goal(self) -> np.ndarray:
        """The desired goal of the current episode, shape ``(goal_dim,)``."""
        return self._goal.copy()

    @abc.abstractmethod
    def reset(self, rng: np.random.Generator) -> None:
        """Samples a new goal (and task objects) for an episode.

        Called after the simulation has been restored to its initial state.

        Args:
            rng: The environment's random generator; the only source of randomness.
        """

    @abc.abstractmethod
    def get_obs(self) -> np.ndarray:
        """Returns the task observation, shape ``(observation_dim,)``."""

    @abc.abstractmethod
    def get_achieved_goal(self) -> np.ndarray:
        """Returns the achieved goal, shape ``(goal_dim,)``."""

    def is_success(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> bool:
        """Whether ``achieved_goal`` is within :attr:`distance_threshold` of ``desired_goal``."""
        return bool(rewards.is_success(achieved_goal, desired_goal, self.distance_threshold))


class Reach(Task):
    """Move the end effector to a goal position shown by a green ghost sphere.

    Args:
        sim: Physics server to build the scene in.
        robot: The robot acting in the scene.
    """

    name = "reach"
    goal_range = SamplingBox.around((0.0, 0.0, 0.15), 0.3)
    observation_dim = 0
    GOAL_RADIUS = 0.02

    def __init__(self, sim: PyBullet, robot: Panda) -> None:
        super().__init__(sim, robot)
        self._empty_obs = np.zeros(0)
        sim.create_sphere(
            "goal",
            radius=self.GOAL_RADIUS,
            mass=0.0,
            position=self._goal,
            rgba_color=(0.1, 0.9, 0.1, 0.3),
            ghost=True,
        )

    def reset(self, rng: np.random.Generator) -> None:
        self._goal = self.goal_range.sample(rng)
        self._sim.set_base_pose("goal", self._goal)

    def get_obs(self) -> np.ndarray:
        return self._empty_obs

    def get_achieved_goal(self) -> np.ndarray:
        return self._robot.ee_position.copy()
