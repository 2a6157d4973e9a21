"""Goal-conditioned rewards and success, batched over leading axes.

Pure NumPy so that learners can recompute rewards for relabelled goals (hindsight experience
replay) without a physics engine. Goals are arrays whose last axis holds the goal coordinates;
any leading axes are batch axes. The success rule, :func:`success_from_distance`, is written
here only: the simulator's step, the gymnasium environment and the sparse reward of HER's
relabelling all use it.

**Damage** (soft objects). A soft object can be damaged on the way to its goal, and damage is a
property of the trajectory, not of the goal: once damaged, every later step of the episode says
so under ``info["damaged"]`` (:data:`DAMAGED`). It enters the reward as a penalty added to the
goal term, ``r = goal_term(achieved, desired) - damage_penalty * damaged``, and success requires
the goal reached *and* no damage. Hindsight relabelling replaces the desired goal only: the goal
term is recomputed for the new goal, the damage term is carried through ``info`` unchanged. A
penalty of one sparse step per damaged step keeps crushing worse than failing (-2 against -1 per
step) without making "never touch the object" a better policy than trying: an untouched object
still costs -1 per step, while a gentle grasp that reaches the goal earns 0.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

REWARD_TYPES = ("sparse", "dense")
DAMAGED = "damaged"
"""The ``info`` key of a step's damage flag: whether the object was damaged by then."""


class RewardFn(Protocol):
    """A reward function with the batched semantics of :func:`compute_reward`."""

    def __call__(
        self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any = None
    ) -> np.ndarray: ...


def validate_reward_type(reward_type: str) -> str:
    """Checks a reward type name.

    Args:
        reward_type: ``"sparse"`` or ``"dense"``.

    Returns:
        The validated reward type.

    Raises:
        ValueError: If the reward type is unknown.
    """
    if reward_type not in REWARD_TYPES:
        raise ValueError(f"unknown reward_type {reward_type!r}; expected one of {REWARD_TYPES}")
    return reward_type


def _validate_threshold(distance_threshold: float) -> None:
    if not (np.isfinite(distance_threshold) and distance_threshold > 0.0):
        raise ValueError(f"distance_threshold must be finite and > 0, got {distance_threshold}")


def goal_distance(goal_a: ArrayLike, goal_b: ArrayLike) -> np.ndarray:
    """Euclidean distance between goals along the last axis.

    Args:
        goal_a: Goals of shape ``(..., goal_dim)``.
        goal_b: Goals broadcastable against ``goal_a``, with the same last dimension.

    Returns:
        Distances of the broadcast batch shape, float64.

    Raises:
        ValueError: If the goal dimensions differ.
    """
    a = np.asarray(goal_a, dtype=np.float64)
    b = np.asarray(goal_b, dtype=np.float64)
    if a.shape[-1:] != b.shape[-1:]:
        raise ValueError(f"goal dimensions differ: {a.shape} vs {b.shape}")
    return np.asarray(np.linalg.norm(a - b, axis=-1))


def success_from_distance(
    distance: ArrayLike, distance_threshold: float, damaged: ArrayLike = False
) -> np.ndarray:
    """Whether goals ``distance`` apart count as reached: within ``distance_threshold``, and
    the object not damaged.

    A non-finite distance is never a success.

    Args:
        distance: Goal distances of any shape.
        distance_threshold: Success radius in goal units (metres for positions).
        damaged: Whether the object was damaged, broadcastable against ``distance``.

    Returns:
        Booleans of the shape of ``distance``.
    """
    reached = np.asarray(distance) <= distance_threshold
    return reached & ~np.broadcast_to(np.asarray(damaged, dtype=bool), reached.shape)


def damage_from_info(info: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The damage flags of a batch of steps, from the ``info`` a reward function is given.

    Args:
        info: ``None`` or a mapping without :data:`DAMAGED` (no damage anywhere); a mapping
            whose :data:`DAMAGED` entry is a flag or an array broadcastable to ``shape`` (the
            batched form a replay buffer passes); or a sequence or object array of per-step
            mappings of ``shape`` (the form gymnasium's vectorised ``compute_reward`` gets).
        shape: The batch shape of the rewards.

    Returns:
        Booleans of ``shape``.

    Raises:
        ValueError: If the flags do not fit ``shape``.
    """
    if info is None:
        return np.zeros(shape, dtype=bool)
    if isinstance(info, Mapping):
        flags = np.asarray(info.get(DAMAGED, False), dtype=bool)
    else:
        infos = np.asarray(info, dtype=object)
        if infos.size == 0 and shape == ():
            return np.zeros(shape, dtype=bool)
        flags = np.vectorize(lambda step: bool(step.get(DAMAGED, False)), otypes=[bool])(infos)
    try:
        return np.broadcast_to(flags, shape)
    except ValueError:
        raise ValueError(
            f"damage flags of shape {flags.shape} do not fit rewards of shape {shape}"
        ) from None


def _validate_penalty(damage_penalty: float) -> None:
    if not (np.isfinite(damage_penalty) and damage_penalty >= 0.0):
        raise ValueError(f"damage_penalty must be finite and >= 0, got {damage_penalty}")


def is_success(
    achieved_goal: ArrayLike, desired_goal: ArrayLike, distance_threshold: float
) -> np.ndarray:
    """Whether each achieved goal lies within ``distance_threshold`` of its desired goal.

    A non-finite distance is never a success.

    Args:
        achieved_goal: Goals of shape ``(..., goal_dim)``.
        desired_goal: Goals broadcastable against ``achieved_goal``.
        distance_threshold: Success radius in goal units (metres for positions).

    Returns:
        Booleans of the batch shape.
    """
    return success_from_distance(goal_distance(achieved_goal, desired_goal), distance_threshold)


def compute_reward(
    achieved_goal: ArrayLike,
    desired_goal: ArrayLike,
    info: Any = None,
    *,
    reward_type: str,
    distance_threshold: float,
    damage_penalty: float = 0.0,
) -> np.ndarray:
    """Reward for reaching ``desired_goal`` given ``achieved_goal``, less any damage penalty.

    Args:
        achieved_goal: Goals of shape ``(..., goal_dim)``.
        desired_goal: Goals broadcastable against ``achieved_goal``.
        info: The steps' damage flags in any form :func:`damage_from_info` takes; ``None`` or
            ``{}`` for none. Only read when ``damage_penalty`` is positive.
        reward_type: ``"sparse"`` gives 0 on success and -1 otherwise (including non-finite
            distances); ``"dense"`` gives the negative distance.
        distance_threshold: Success radius for the sparse reward.
        damage_penalty: Subtracted from the goal term of every damaged step (the module
            docstring says why it is shaped so).

    Returns:
        Float64 rewards of the batch shape.

    Raises:
        ValueError: If ``reward_type`` is unknown, ``distance_threshold`` is not positive,
            ``damage_penalty`` is negative or not finite, or the damage flags do not fit.
    """
    validate_reward_type(reward_type)
    _validate_threshold(distance_threshold)
    _validate_penalty(damage_penalty)
    reward = _reward(goal_distance(achieved_goal, desired_goal), reward_type, distance_threshold)
    return _penalise(reward, info, damage_penalty)


def _penalise(reward: np.ndarray, info: Any, damage_penalty: float) -> np.ndarray:
    if damage_penalty == 0.0:
        return reward
    return reward - damage_penalty * damage_from_info(info, reward.shape)


def _reward(distance: np.ndarray, reward_type: str, distance_threshold: float) -> np.ndarray:
    if reward_type == "sparse":
        return np.where(success_from_distance(distance, distance_threshold), 0.0, -1.0)
    return -distance


def make_reward_fn(
    reward_type: str, distance_threshold: float, damage_penalty: float = 0.0
) -> RewardFn:
    """Binds a reward type, threshold and damage penalty into a reward function.

    Args:
        reward_type: ``"sparse"`` or ``"dense"``, as in :func:`compute_reward`.
        distance_threshold: Success radius for the sparse reward.
        damage_penalty: As in :func:`compute_reward`.

    Returns:
        ``fn(achieved_goal, desired_goal, info=None)`` with the batched semantics of
        :func:`compute_reward`.

    Raises:
        ValueError: If ``reward_type`` is unknown, ``distance_threshold`` is not positive or
            ``damage_penalty`` is negative or not finite.
    """
    validate_reward_type(reward_type)
    _validate_threshold(distance_threshold)
    _validate_penalty(damage_penalty)

    def reward_fn(
        achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any = None
    ) -> np.ndarray:
        distance = goal_distance(achieved_goal, desired_goal)
        return _penalise(_reward(distance, reward_type, distance_threshold), info, damage_penalty)

    return reward_fn
