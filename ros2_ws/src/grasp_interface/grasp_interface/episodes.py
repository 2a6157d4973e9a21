"""Complete episodes as arrays: what the replay buffer stores and what a bag of episodes holds.

One layout for both, so recorded episodes (a simulator's or a robot's) fill a replay buffer
exactly as live ones do.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class EpisodeBatch(NamedTuple):
    """Complete episodes, stacked along a leading episode axis of length n."""

    obs: np.ndarray
    """(n, T + 1, obs_dim) observations."""
    ag: np.ndarray
    """(n, T + 1, goal_dim) achieved goals."""
    g: np.ndarray
    """(n, T, goal_dim) desired goals."""
    actions: np.ndarray
    """(n, T, action_dim) actions."""
