"""Gymnasium goal-conditioned environments around the simulated robot.

They run the same :class:`~grasp_sim.pybullet_backend.PyBulletBackend` as the sim node, so their
observations are those of the ROS contract: positions in the robot base frame ``panda_link0``.

Importing this module registers the environments (see :func:`register_envs`), so that::

    import gymnasium
    import grasp_sim.gym_env  # noqa: F401

    env = gymnasium.make("GraspPushDense-v0")

Every task comes in four variants: ``Grasp<Task>-v0`` (sparse reward, end-effector control),
``Grasp<Task>Dense-v0`` (dense reward), ``Grasp<Task>Joints-v0`` (joint control) and
``Grasp<Task>JointsDense-v0``; ``<Task>`` is ``Reach``, ``Push``, ``Slide``, ``PickAndPlace`` or
``SoftPickAndPlace`` (its fruit chosen with ``gymnasium.make(..., soft_object="peach")``; its
``compute_reward`` reads the steps' damage flags from ``info``; ``grip_goal=True`` puts the
allowed grip in its goal, see :class:`grasp_sim.tasks.SoftPickAndPlace`).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from grasp_interface import rewards
from grasp_interface.backend import NEUTRAL_START, Observation
from grasp_sim.appearance import AppearanceRanges
from grasp_sim.env import TASKS
from grasp_sim.pybullet_backend import PyBulletBackend

ENV_VERSION = "v0"
TASK_IDS = {
    "reach": "Reach",
    "push": "Push",
    "slide": "Slide",
    "pick_and_place": "PickAndPlace",
    "soft_pick_and_place": "SoftPickAndPlace",
}
"""Task names and the CamelCase names used in environment ids."""
VARIANTS = {
    "": {"reward_type": "sparse", "control_mode": "ee"},
    "Dense": {"reward_type": "dense", "control_mode": "ee"},
    "Joints": {"reward_type": "sparse", "control_mode": "joints"},
    "JointsDense": {"reward_type": "dense", "control_mode": "joints"},
}
"""Environment id suffixes and the keyword arguments they stand for."""
RESET_OPTIONS = ("goal", "object_position", "start")
"""The keys :meth:`GraspGoalEnv.reset` takes in ``options``."""


class GraspGoalEnv(gymnasium.Env):
    """A goal-conditioned gymnasium environment (the ``GoalEnv`` dictionary convention).

    Observations are dictionaries of float64 vectors: ``"observation"`` (laid out as
    ``backend.observation_layout()`` says), ``"achieved_goal"`` and ``"desired_goal"``, positions
    in the robot base frame as on the ROS contract. Actions are float32 vectors in [-1, 1].
    :meth:`compute_reward` recomputes rewards for any batch of goals, for hindsight relabelling.
    Episodes are truncated after ``spec.max_episode_steps`` steps (also on a physics failure,
    with ``info["physics_error"]``) and never terminate.

    Args:
        task: Task name, a key of :data:`grasp_sim.env.TASKS`.
        reward_type: ``"sparse"`` or ``"dense"``.
        control_mode: ``"ee"`` or ``"joints"``.
        render_mode: Only ``None``: the environment does not render.
        soft_object: The soft task's fruit, a preset of ``config/soft_objects.yaml``; only for
            soft tasks (``None``: the task's default).
        grip_goal: Soft tasks only: the goal's fourth component is the allowed grip, and the
            reward type its ``*_grip_limit`` variant (:class:`grasp_sim.env.GoalEnvCore`).
        force_band: Soft tasks: ``False`` gives the gripper the rigid tasks' width channel.
        depth_noise: The camera's depth with a D435-class camera's errors
            (:mod:`grasp_sim.depth_noise`).
        appearance: What of the camera's picture varies from episode to episode (light,
            colours, pose error: :class:`grasp_sim.appearance.AppearanceRanges`);
            ``None``: nothing.

    Attributes:
        backend: The simulated robot, for the driver-style commands, poses and sensors.
        task_spec: The backend's interface description (gymnasium's ``spec`` is the
            registration).

    Raises:
        ValueError: If an argument is unknown.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: str = "reach",
        reward_type: str = "sparse",
        control_mode: str = "ee",
        render_mode: str | None = None,
        soft_object: str | None = None,
        grip_goal: bool = False,
        force_band: bool = True,
        depth_noise: bool = False,
        appearance: AppearanceRanges | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode must be None, got {render_mode!r}")
        self.render_mode = render_mode
        self.backend = PyBulletBackend(
            task=task,
            reward_type=reward_type,
            control_mode=control_mode,
            soft_object=soft_object,
            grip_goal=grip_goal,
            force_band=force_band,
            depth_noise=depth_noise,
            appearance=appearance,
        )
        self.task_spec = self.backend.spec
        vector = {
            "observation": self.task_spec.observation_dim,
            "achieved_goal": self.task_spec.goal_dim,
            "desired_goal": self.task_spec.goal_dim,
        }
        self.observation_space = spaces.Dict(
            {
                key: spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float64)
                for key, dim in vector.items()
            }
        )
        self.action_space = spaces.Box(
            self.task_spec.action_low,
            self.task_spec.action_high,
            shape=(self.task_spec.action_dim,),
            dtype=np.float32,
        )
        self._reward_fn = rewards.make_reward_fn(
            self.task_spec.reward_type,
            self.task_spec.distance_threshold,
            self.task_spec.damage_penalty,
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Starts an episode.

        Args:
            seed: Seeds the episode sampling; the same seed and actions reproduce an episode.
            options: Optional ``"goal"`` and ``"object_position"`` overrides in the base frame
                and ``"start"`` (:data:`grasp_interface.backend.STARTS`: ``"grasp"`` starts with
                the object held in the closed gripper, for tasks with an object and a gripper
                that opens; ``"contact"`` with the closed gripper beside the object, for tasks
                whose gripper stays closed), as for the ROS ``reset`` service.

        Returns:
            The first observation and an info dictionary with ``"is_success"``.

        Raises:
            ValueError: If an option is unknown or cannot be served (see
                :meth:`grasp_sim.env.GoalEnvCore.reset`).
        """
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; expected {list(RESET_OPTIONS)}")
        obs = self.backend.reset(
            seed=seed,
            goal=options.get("goal"),
            object_position=options.get("object_position"),
            start=options.get("start", NEUTRAL_START),
        )
        spec = self.task_spec
        success = bool(
            rewards.is_success(
                obs["achieved_goal"],
                obs["desired_goal"],
                spec.distance_threshold,
                reward_type=spec.reward_type,
            )
        )
        return obs, {"is_success": success}

    def step(self, action: ArrayLike) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """Applies an action for one control step; see :meth:`grasp_sim.env.GoalEnvCore.step`."""
        return self.backend.step(action)

    def compute_reward(
        self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any = None
    ) -> np.ndarray:
        """Rewards for batches of goals, shape ``achieved_goal.shape[:-1]`` (float64)."""
        return self._reward_fn(achieved_goal, desired_goal, info)

    def close(self) -> None:
        """Releases the physics server."""
        self.backend.close()


def env_ids() -> dict[str, dict[str, str]]:
    """Every environment id with the keyword arguments of :class:`GraspGoalEnv` it stands for."""
    return {
        f"Grasp{camel}{suffix}-{ENV_VERSION}": {"task": task, **kwargs}
        for task, camel in TASK_IDS.items()
        for suffix, kwargs in VARIANTS.items()
    }


def register_envs() -> list[str]:
    """Registers every environment id with gymnasium; already registered ids are kept.

    Returns:
        The environment ids.
    """
    missing = sorted(set(TASKS) - set(TASK_IDS))
    if missing:
        raise RuntimeError(f"tasks without an environment id: {missing}")
    ids = env_ids()
    for env_id, kwargs in ids.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"{__name__}:GraspGoalEnv",
                kwargs=kwargs,
                max_episode_steps=TASKS[kwargs["task"]].max_episode_steps,
            )
    return list(ids)


register_envs()
