"""Goal-conditioned rewards and success, batched over leading axes.

Pure NumPy so that learners can recompute rewards for relabelled goals (hindsight experience
replay) without a physics engine. Goals are arrays whose last axis holds the goal coordinates;
any leading axes are batch axes. The success rule, :func:`success_from_distance`, is written
here only: the simulator's step, the gymnasium environment and the sparse reward of HER's
relabelling all use it.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

REWARD_TYPES = ("sparse", "dense")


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


def success_from_distance(distance: ArrayLike, distance_threshold: float) -> np.ndarray:
    """Whether goals ``distance`` apart count as reached: within ``distance_threshold``.

    A non-finite distance is never a success.

    Args:
        distance: Goal distances of any shape.
        distance_threshold: Success radius in goal units (metres for positions).

    Returns:
        Booleans of the shape of ``distance``.
    """
    return np.asarray(distance) <= distance_threshold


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
) -> np.ndarray:
    """Reward for reaching ``desired_goal`` given ``achieved_goal``.

    Args:
        achieved_goal: Goals of shape ``(..., goal_dim)``.
        desired_goal: Goals broadcastable against ``achieved_goal``.
        info: Unused; accepted for compatibility with goal-conditioned environment interfaces.
        reward_type: ``"sparse"`` gives 0 on success and -1 otherwise (including non-finite
            distances); ``"dense"`` gives the negative distance.
        distance_threshold: Success radius for the sparse reward.

    Returns:
        Float64 rewards of the batch shape.

    Raises:
        ValueError: If ``reward_type`` is unknown or ``distance_threshold`` is not positive.
    """
    del info
    validate_reward_type(reward_type)
    _validate_threshold(distance_threshold)
    return _reward(goal_distance(achieved_goal, desired_goal), reward_type, distance_threshold)


def reward_from_distance(
    distance: ArrayLike, *, reward_type: str, distance_threshold: float
) -> np.ndarray:
    """Reward for given goal distances, as :func:`compute_reward` gives for goals that far apart.

    Lets a caller that needs the distance anyway (for success) compute it only once.

    Args:
        distance: Non-negative goal distances of any shape.
        reward_type: ``"sparse"`` or ``"dense"``.
        distance_threshold: Success radius for the sparse reward.

    Returns:
        Float64 rewards of the shape of ``distance``.

    Raises:
        ValueError: If ``reward_type`` is unknown or ``distance_threshold`` is not positive.
    """
    validate_reward_type(reward_type)
    _validate_threshold(distance_threshold)
    return _reward(np.asarray(distance, dtype=np.float64), reward_type, distance_threshold)


def _reward(distance: np.ndarray, reward_type: str, distance_threshold: float) -> np.ndarray:
    if reward_type == "sparse":
        return np.where(success_from_distance(distance, distance_threshold), 0.0, -1.0)
    return -distance


def make_reward_fn(reward_type: str, distance_threshold: float) -> RewardFn:
    """Binds a reward type and threshold into a reward function.

    Args:
        reward_type: ``"sparse"`` or ``"dense"``, as in :func:`compute_reward`.
        distance_threshold: Success radius for the sparse reward.

    Returns:
        ``fn(achieved_goal, desired_goal, info=None)`` with the batched semantics of
        :func:`compute_reward`.

    Raises:
        ValueError: If ``reward_type`` is unknown or ``distance_threshold`` is not positive.
    """
    validate_reward_type(reward_type)
    _validate_threshold(distance_threshold)

    def reward_fn(
        achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any = None
    ) -> np.ndarray:
        del info
        return _reward(goal_distance(achieved_goal, desired_goal), reward_type, distance_threshold)

    return reward_fn
