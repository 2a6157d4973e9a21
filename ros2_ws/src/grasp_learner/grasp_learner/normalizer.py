"""Running mean / standard-deviation normaliser for observations and goals."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np
import torch

ArrayOrTensor = TypeVar("ArrayOrTensor", np.ndarray, torch.Tensor)


class RunningNormalizer:
    """Normalises vectors by the mean and standard deviation of everything seen so far.

    Statistics are accumulated as float64 sums, so they are exact over all updates:
    ``mean = sum / count`` and ``std = sqrt(max(eps^2, sumsq / count - mean^2))``. Before the
    first update the mean is 0 and the standard deviation is 1. Normalised values are clipped
    to ``[-clip_range, clip_range]``.

    Args:
        size: Length of the vectors.
        eps: Floor on the standard deviation.
        clip_range: Bound on the normalised values.

    Attributes:
        mean: Current mean, float64 array of shape (size,).
        std: Current (floored) standard deviation, float64 array of shape (size,).
    """

    mean: np.ndarray
    std: np.ndarray

    def __init__(self, size: int, eps: float = 1e-2, clip_range: float = 5.0) -> None:
        self.size = size
        self.eps = eps
        self.clip_range = clip_range
        self._sum = np.zeros(size, dtype=np.float64)
        self._sumsq = np.zeros(size, dtype=np.float64)
        self._count = 0
        self._recompute()

    @property
    def count(self) -> int:
        """Number of vectors seen."""
        return self._count

    def update(
        self, x: np.ndarray, all_sum: Callable[[np.ndarray], np.ndarray] | None = None
    ) -> None:
        """Adds a batch of vectors to the statistics.

        Args:
            x: Array of shape (N, size).
            all_sum: For data-parallel learners: sums a float64 array over all of them (see
                :meth:`grasp_learner.distributed.DataParallel.sum_arrays`), so that every
                learner adds every learner's batch and all keep identical statistics.
        """
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.size)
        increment = np.concatenate([x.sum(axis=0), np.square(x).sum(axis=0), [x.shape[0]]])
        if all_sum is not None:
            increment = all_sum(increment)
        self._sum += increment[: self.size]
        self._sumsq += increment[self.size : 2 * self.size]
        self._count += int(round(increment[-1]))
        self._recompute()

    def normalize(self, x: ArrayOrTensor) -> ArrayOrTensor:
        """Normalises and clips vectors.

        Args:
            x: Array or tensor whose last axis has length ``size``.

        Returns:
            ``clip((x - mean) / std, -clip_range, clip_range)``, of the same kind as ``x``
            (a float32 tensor for tensor input, float64 array for array input).
        """
        if isinstance(x, torch.Tensor):
            return torch.clamp((x - self._mean_t) / self._std_t, -self.clip_range, self.clip_range)
        return np.clip((np.asarray(x) - self.mean) / self.std, -self.clip_range, self.clip_range)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Returns the accumulated statistics as tensors (loadable with ``weights_only=True``)."""
        return {
            "sum": torch.from_numpy(self._sum.copy()),
            "sumsq": torch.from_numpy(self._sumsq.copy()),
            "count": torch.tensor(self._count, dtype=torch.int64),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restores statistics saved by :meth:`state_dict`.

        Args:
            state: The saved statistics.

        Raises:
            ValueError: If the saved vectors have another size.
        """
        total = np.asarray(state["sum"], dtype=np.float64)
        if total.shape != (self.size,):
            raise ValueError(f"normaliser of size {self.size} got statistics of {total.shape}")
        self._sum = total.copy()
        self._sumsq = np.asarray(state["sumsq"], dtype=np.float64).copy()
        self._count = int(state["count"])
        self._recompute()

    def _recompute(self) -> None:
        """Derives mean and std from the sums (0 and 1 while nothing has been seen)."""
        if self._count == 0:
            self.mean = np.zeros(self.size, dtype=np.float64)
            self.std = np.ones(self.size, dtype=np.float64)
        else:
            self.mean = self._sum / self._count
            variance = self._sumsq / self._count - np.square(self.mean)
            self.std = np.sqrt(np.maximum(self.eps**2, variance))
        self._mean_t = torch.from_numpy(self.mean.astype(np.float32))
        self._std_t = torch.from_numpy(self.std.astype(np.float32))
