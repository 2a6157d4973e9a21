"""Hooks into the training loop, in the manner of stable-baselines3's callbacks.

:meth:`grasp_learner.trainer.Trainer.run` calls each of its callbacks, in order, after every
cycle (:meth:`TrainerCallback.on_cycle_end`) and after every epoch's record
(:meth:`TrainerCallback.on_epoch_end`). What is not the algorithm lives here: writing the
checkpoint (:class:`Checkpoints`) and telling someone about the record (:class:`EpochLog`); the
learner node adds its own for the log file, the progress line and TensorBoard. A callback that
wants the run to end calls ``trainer.stop()``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from grasp_learner import trainer_checkpoint

if TYPE_CHECKING:
    from grasp_learner.trainer import Trainer


class TrainerCallback:
    """A hook of the training loop; both calls do nothing unless a subclass says otherwise."""

    def on_cycle_end(self, trainer: Trainer, epoch: int, cycle: int, n_cycles: int) -> None:
        """After the ``cycle``-th of ``n_cycles`` cycles (from 1) of epoch ``epoch`` (from 1)."""

    def on_epoch_end(self, trainer: Trainer, record: dict[str, Any]) -> None:
        """After an epoch, with its record (already in ``trainer.history``)."""


class Checkpoints(TrainerCallback):
    """Writes the trainer's checkpoint (and ``agent.pt``) into ``directory`` after every epoch
    (:func:`grasp_learner.trainer_checkpoint.save_trainer`), so that a run killed at any moment
    resumes from its last complete epoch.

    Args:
        directory: Created if missing.
    """

    def __init__(self, directory: Path | str) -> None:
        self.directory = Path(directory)

    def on_epoch_end(self, trainer: Trainer, record: dict[str, Any]) -> None:
        trainer_checkpoint.save_trainer(trainer, self.directory)


class EpochLog(TrainerCallback):
    """Calls ``log`` with every epoch's record."""

    def __init__(self, log: Callable[[dict[str, Any]], None]) -> None:
        self.log = log

    def on_epoch_end(self, trainer: Trainer, record: dict[str, Any]) -> None:
        self.log(record)
