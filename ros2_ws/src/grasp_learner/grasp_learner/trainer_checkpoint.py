"""A :class:`~grasp_learner.trainer.Trainer`'s checkpoint: what it holds, writing it, and
resuming from it exactly.

The file (``checkpoint.pt``, written atomically by :mod:`grasp_learner.checkpoint`) holds the
agent (networks, targets, optimisers, normalisers), the replay buffer (unless the trainer's
``buffer_policy`` is ``"none"``), the demonstration buffer, the states of all random streams,
the counters, the config and the epoch records. :func:`restore_trainer` puts them back, and the
trainer's :meth:`~grasp_learner.trainer.Trainer.run` then continues with the next epoch exactly
as the uninterrupted run would have, provided the environment is deterministic given its reset
seeds. ``agent.pt`` beside it holds ``DDPGAgent.state_dict()`` alone, for evaluation. Both
record the frame the observations were in (:mod:`grasp_learner.agent_file`).

Size: the buffer dominates. It keeps every stored episode as float32,
``4 * ((T + 1) * (obs_dim + goal_dim) + T * (goal_dim + action_dim))`` bytes per episode of T
steps, up to ``buffer_size // T`` episodes. For reach (6 observation, 3 goal and 3 action
values, T = 50) that is about 3 kB per episode and 61 MB for a full 1e6-transition buffer; for
pick and place (19, 3, 4) about 118 MB. The rest (each network's parameters, its target and
two Adam moments, and the normaliser sums) is about 0.2 MB for the reach preset's networks.
``buffer_policy="none"`` leaves the buffer out; a run resumed from such a checkpoint starts
with an empty buffer and is then no longer an exact continuation. The demonstration buffer is
always kept: without it the run would go on without its demonstrations.

Data-parallel ranks each write their own checkpoint
(:func:`grasp_learner.run_dir.checkpoint_file`); only rank 0 writes ``agent.pt``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from grasp_learner.agent_file import OBSERVATION_FRAME, check_observation_frame, save_agent
from grasp_learner.checkpoint import (
    CheckpointError,
    arrays_to_tensors,
    load_checkpoint,
    save_checkpoint,
    tensors_to_arrays,
)
from grasp_learner.config import DDPGHERConfig
from grasp_learner.run_dir import AGENT_FILE, checkpoint_file

if TYPE_CHECKING:
    from grasp_learner.trainer import Trainer

CHECKPOINT_FORMAT = "grasp_learner.trainer_checkpoint"
"""Value of the ``format`` entry that marks a file as a trainer checkpoint."""

CHECKPOINT_VERSION = 3
"""Layout version of the trainer checkpoint (2: the replay buffer keeps its write position;
3: the demonstration buffer)."""

READABLE_CHECKPOINT_VERSIONS = (2, CHECKPOINT_VERSION)
"""Versions :func:`restore_trainer` reads: a version 2 checkpoint is one without
demonstrations."""

BUFFER_POLICIES = ("full", "none")
"""What a checkpoint keeps of the replay buffer: every stored episode, or nothing."""

RESUME_MAY_CHANGE = ("n_epochs", "success_target", "success_window", "device")
"""Config fields that may differ from the checkpoint's on resume: when to stop, and where the
networks live (a run started on a CPU may go on on a GPU, or back)."""


def trainer_state(trainer: Trainer) -> dict[str, Any]:
    """Everything needed to continue training exactly, as tensors and plain data (loadable
    with ``weights_only=True``).
    """
    buffer = None
    if trainer.buffer_policy == "full":
        buffer = arrays_to_tensors(trainer.buffer.state_dict())
    demo_buffer = trainer.demo_buffer
    return {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "observation_frame": OBSERVATION_FRAME,
        "config": config_to_dict(trainer.config),
        "agent": trainer.agent.state_dict(),
        "buffer_policy": trainer.buffer_policy,
        "buffer": buffer,
        "demo_buffer": None if demo_buffer is None else arrays_to_tensors(demo_buffer.state_dict()),
        "rng": {
            "env": trainer.env_rng.bit_generator.state,
            "action": trainer.action_rng.bit_generator.state,
            "sample": trainer.sample_rng.bit_generator.state,
            "torch": torch.get_rng_state(),
        },
        "counters": {
            "epoch": trainer.epoch,
            "env_steps": trainer.env_steps,
            "updates": trainer.updates,
            "elapsed": trainer.elapsed,
        },
        "history": [dict(record) for record in trainer.history],
    }


def save_trainer(trainer: Trainer, directory: Path | str) -> None:
    """Writes the trainer's checkpoint (:func:`trainer_state`) and, on rank 0, ``agent.pt``,
    each atomically.

    Args:
        trainer: The trainer to save.
        directory: Where to write; created if missing.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    save_checkpoint(directory / checkpoint_file(trainer.rank), trainer_state(trainer))
    if trainer.rank == 0:
        save_agent(directory / AGENT_FILE, trainer.agent.state_dict())


def restore_trainer(trainer: Trainer, path: Path | str) -> None:
    """Restores a checkpoint written by :func:`save_trainer`, so that ``trainer.run()``
    continues it.

    The trainer must have been built for the same environment and, apart from
    :data:`RESUME_MAY_CHANGE`, the same config. A checkpoint saved with
    ``buffer_policy="none"`` leaves the replay buffer empty.

    Args:
        trainer: A trainer that has not run.
        path: A ``checkpoint.pt`` file.

    Raises:
        CheckpointError: If the file is missing or damaged, is not a trainer checkpoint, was
            trained in another observation frame (see :mod:`grasp_learner.agent_file`) or with
            another config, or does not fit this trainer's environment. The trainer should then
            be discarded, as it may have been partly restored.
    """
    state = load_checkpoint(path)
    if state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(path, "not a trainer checkpoint (no format marker)")
    check_observation_frame(path, state)
    if state.get("version") not in READABLE_CHECKPOINT_VERSIONS:
        raise CheckpointError(
            path,
            f"checkpoint version {state.get('version')!r}, but this learner reads versions "
            f"{list(READABLE_CHECKPOINT_VERSIONS)}; start a new run, or resume with the "
            "version that wrote it",
        )
    _check_config(path, trainer.config, state["config"])
    try:
        trainer.agent.load_state_dict(state["agent"])
        trainer.buffer = trainer.new_buffer()
        if state["buffer"] is not None:
            trainer.buffer.load_state_dict(tensors_to_arrays(state["buffer"]))
        trainer.demo_buffer = None
        if state.get("demo_buffer") is not None:
            demos = tensors_to_arrays(state["demo_buffer"])
            trainer.demo_buffer = trainer.new_buffer(n_episodes=int(demos["n_episodes"]))
            trainer.demo_buffer.load_state_dict(demos)
        rng = state["rng"]
        trainer.env_rng.bit_generator.state = rng["env"]
        trainer.action_rng.bit_generator.state = rng["action"]
        trainer.sample_rng.bit_generator.state = rng["sample"]
        torch.set_rng_state(rng["torch"])
        counters = state["counters"]
        trainer.epoch = int(counters["epoch"])
        trainer.env_steps = int(counters["env_steps"])
        trainer.updates = int(counters["updates"])
        trainer.elapsed = float(counters["elapsed"])
        trainer.history = [dict(record) for record in state["history"]]
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        raise CheckpointError(path, f"does not fit this trainer ({error!r})") from error


def _check_config(path: Path | str, config: DDPGHERConfig, saved_config: dict[str, Any]) -> None:
    """Raises CheckpointError naming every field, bar :data:`RESUME_MAY_CHANGE`, in which the
    checkpoint's config differs from ``config``.
    """
    current = config_to_dict(config)
    # A field added since the checkpoint was written has a default that keeps the old
    # behaviour, which is what the saved run used.
    saved = {**config_to_dict(DDPGHERConfig()), **saved_config}
    differing = sorted(
        name
        for name in current
        if name not in RESUME_MAY_CHANGE and saved.get(name) != current[name]
    )
    if differing:
        details = ", ".join(
            f"{name}: saved {saved.get(name)!r}, now {current[name]!r}" for name in differing
        )
        raise CheckpointError(path, f"made with another config ({details})")


def config_to_dict(config: DDPGHERConfig) -> dict[str, Any]:
    """The config as plain data (tuples as lists), for a checkpoint."""
    return {
        name: list(value) if isinstance(value, tuple) else value
        for name, value in dataclasses.asdict(config).items()
    }
