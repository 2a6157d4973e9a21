"""Goal-conditioned environment core: physics, robot and task composed behind reset/step."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType, TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from grasp_sim import rewards
from grasp_sim.physics import PyBullet
from grasp_sim.robot import JointState, Panda
from grasp_sim.spec import N_SUBSTEPS, TIMESTEP, TaskSpec
from grasp_sim.tasks import Reach, Task

TASKS: Mapping[str, type[Task]] = MappingProxyType({Reach.name: Reach})
"""Task classes by name."""


Observation = dict[str, np.ndarray]


class InvalidActionError(ValueError):
    """Raised when an action is not a finite numeric vector of the action dimension."""


class ResetNeededError(RuntimeError):
    """Raised when stepping before the first reset or after the episode has ended."""


class GoalEnvCore:
    """A goal-conditioned robot environment without any middleware.

    Observations are dictionaries with float64 vectors under ``"observation"``,
    ``"achieved_goal"`` and ``"desired_goal"``. Episodes are truncated after
    ``spec.max_episode_steps`` steps and never terminate early.

    Args:
        task: Task name, a key of :data:`TASKS`.
        reward_type: ``"sparse"`` or ``"dense"``.

    Raises:
        ValueError: If the task or the reward type is unknown.
    """

    def __init__(self, task: str = "reach", reward_type: str = "sparse") -> None:
        try:
            task_cls = TASKS[task]
        except KeyError:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}") from None
        rewards.validate_reward_type(reward_type)
        self._sim = PyBullet(timestep=TIMESTEP, n_substeps=N_SUBSTEPS)
        try:
            self._robot = Panda(self._sim, block_gripper=task_cls.block_gripper)
            self._task = task_cls(self._sim, self._robot)
            self._initial_state = self._sim.save_state()
        except BaseException:
            self._sim.close()
            raise
        self._spec = TaskSpec(
            task=task,
            reward_type=reward_type,
            observation_dim=self._robot.observation_dim + task_cls.observation_dim,
            goal_dim=task_cls.goal_dim,
            action_dim=self._robot.action_dim,
            distance_threshold=task_cls.distance_threshold,
            control_dt=self._sim.dt,
        )
        self._rng = np.random.default_rng()
        self._obs: Observation = {}
        self._step_count = 0
        self._episode = 0
        self._needs_reset = True

    @property
    def spec(self) -> TaskSpec:
        """The environment's interface description."""
        return self._spec

    @property
    def step_count(self) -> int:
        """Steps taken in the current episode."""
        return self._step_count

    @property
    def episode(self) -> int:
        """Episodes started so far; 0 before the first reset."""
        return self._episode

    def reset(self, seed: int | None = None) -> Observation:
        """Starts an episode from the neutral pose with a newly sampled goal.

        Args:
            seed: Reseeds the random generator when given; ``None`` continues the current one.
                The same seed and the same actions reproduce an episode bit for bit.

        Returns:
            The first observation.
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._sim.restore_state(self._initial_state)
        self._robot.update_state()
        self._task.reset(self._rng)
        self._obs = self._observe()
        self._step_count = 0
        self._episode += 1
        self._needs_reset = False
        return self._obs

    def step(self, action: ArrayLike) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """Applies an action for one control step.

        Args:
            action: Numeric vector of shape ``(action_dim,)``; finite values are clipped to
                ``[action_low, action_high]``.

        Returns:
            The observation, the reward, ``terminated`` (always False), ``truncated`` (True on
            the last step of the episode or after a physics failure) and an info dictionary with
            ``"is_success"``, plus ``"physics_error"`` describing a physics failure. After a
            failure the observation and reward are those of the last valid state.

        Raises:
            InvalidActionError: If the action has the wrong shape or type, or is not finite.
            ResetNeededError: If no episode is running.
        """
        if self._needs_reset:
            raise ResetNeededError(
                "no episode is running: call reset() first"
                if self._episode == 0
                else f"the episode ended after {self._step_count} steps: call reset()"
            )
        clipped = self._validate_action(action)
        self._robot.set_action(clipped)
        self._sim.step()
        self._robot.update_state()
        self._step_count += 1
        obs = self._observe()
        info: dict[str, Any] = {}
        if np.isfinite(obs["observation"]).all() and np.isfinite(obs["achieved_goal"]).all():
            self._obs = obs
            truncated = self._step_count >= self._spec.max_episode_steps
        else:
            obs = {key: value.copy() for key, value in self._obs.items()}
            info["physics_error"] = (
                f"non-finite simulation state after step {self._step_count}; reset required"
            )
            truncated = True
        self._needs_reset = truncated
        achieved, desired = obs["achieved_goal"], obs["desired_goal"]
        reward = float(
            rewards.compute_reward(
                achieved,
                desired,
                reward_type=self._spec.reward_type,
                distance_threshold=self._spec.distance_threshold,
            )
        )
        info["is_success"] = self._task.is_success(achieved, desired)
        return obs, reward, False, truncated, info

    def joint_state(self) -> JointState:
        """Returns names, positions, velocities and efforts of the 9 robot joints."""
        return self._robot.joint_state()

    def close(self) -> None:
        """Releases the physics server; calling it again does nothing."""
        self._sim.close()

    def __enter__(self) -> GoalEnvCore:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def _observe(self) -> Observation:
        return {
            "observation": np.concatenate((self._robot.get_obs(), self._task.get_obs())),
            "achieved_goal": self._task.get_achieved_goal(),
            "desired_goal": self._task.goal,
        }

    def _validate_action(self, action: ArrayLike) -> np.ndarray:
        try:
            array = np.asarray(action)
        except (TypeError, ValueError) as error:
            raise InvalidActionError(f"action is not a numeric vector: {error}") from error
        if array.dtype.kind not in "iuf":
            raise InvalidActionError(
                f"action must be a real numeric array, got dtype {array.dtype}"
            )
        if array.shape != (self._spec.action_dim,):
            raise InvalidActionError(
                f"action must have shape ({self._spec.action_dim},), got {array.shape}"
            )
        if not np.isfinite(array).all():
            raise InvalidActionError(f"action must be finite, got {array.tolist()}")
        clipped = np.clip(array, self._spec.action_low, self._spec.action_high)
        return clipped.astype(np.float64, copy=False)
