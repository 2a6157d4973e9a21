"""Crash-safe checkpoint files: atomic writes and code-free loading.

A checkpoint is a dict of tensors, ints, floats, strings, ``None`` and lists, tuples and dicts
of these, written with :func:`torch.save`. :func:`save_checkpoint` never leaves a partly
written file under the final name: the data goes to a temporary file in the same directory,
is flushed to disk and then renamed over the final name in one step, so a process killed at
any moment leaves either the previous complete checkpoint or the new one. A writer killed
before the rename may leave its temporary file (``<stem>.tmp-<pid>``) behind; it is never
read. :func:`load_checkpoint` loads with ``weights_only=True``, so a checkpoint can only
produce data, never run code.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import torch


class CheckpointError(Exception):
    """A checkpoint file is missing, incomplete, not a checkpoint, or does not fit.

    Args:
        path: The checkpoint file.
        reason: What is wrong with it.

    Attributes:
        path: The checkpoint file.
        reason: What is wrong with it.
    """

    def __init__(self, path: Path | str, reason: str) -> None:
        super().__init__(f"checkpoint {path}: {reason}")
        self.path = Path(path)
        self.reason = reason


def save_checkpoint(path: Path | str, state: dict[str, Any]) -> None:
    """Writes a checkpoint atomically, replacing any previous file of that name.

    The state is written to ``path.with_suffix(".tmp-<pid>")``, flushed and fsynced, renamed
    onto ``path`` with :func:`os.replace` and the directory is fsynced, so that the rename
    itself survives a power loss.

    Args:
        path: Final file name; its directory must exist.
        state: What to save; only tensors and plain Python data (see the module docstring),
            so that :func:`load_checkpoint` can read it without unpickling code.
    """
    path = Path(path)
    temporary = path.with_suffix(f".tmp-{os.getpid()}")
    try:
        with temporary.open("wb") as stream:
            torch.save(state, stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    _fsync_directory(path.parent)


def load_checkpoint(path: Path | str) -> dict[str, Any]:
    """Reads a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: The checkpoint file.

    Returns:
        The saved state.

    Raises:
        CheckpointError: If the file does not exist, is truncated or otherwise not a torch
            file, holds anything but plain data, or does not hold a dict.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        raise CheckpointError(
            path, f"unreadable: not plain data, refused by the weights-only loader ({_why(error)})"
        ) from error
    except Exception as error:  # torch reports damaged files with many exception types
        raise CheckpointError(
            path,
            f"unreadable: truncated or not a torch file ({type(error).__name__}: {_why(error)})",
        ) from error
    if not isinstance(state, dict):
        raise CheckpointError(path, f"expected a dict, found {type(state).__name__}")
    return state


def arrays_to_tensors(arrays: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """Converts a dict of numpy arrays (e.g. a replay buffer's state) to tensors for saving.

    Args:
        arrays: Name to array.

    Returns:
        Name to a tensor with the same data and dtype (copied, so later changes to the arrays
        do not reach the checkpoint).
    """
    return {name: torch.from_numpy(np.array(array, copy=True)) for name, array in arrays.items()}


def tensors_to_arrays(tensors: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """Inverse of :func:`arrays_to_tensors`.

    Args:
        tensors: Name to tensor.

    Returns:
        Name to numpy array.
    """
    return {name: tensor.numpy() for name, tensor in tensors.items()}


def _why(error: Exception) -> str:
    """The informative part of a load error's message, on one line."""
    text = str(error)
    marker = "WeightsUnpickler error:"
    if marker in text:
        text = text.split(marker, 1)[1]
        text = text.split(" Please use", 1)[0].split("\n\nCheck the documentation", 1)[0]
    text = " ".join(text.split())
    return text or repr(error)


def _fsync_directory(directory: Path) -> None:
    """Flushes a directory entry change (a rename) to disk, where the platform allows it."""
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass  # some file systems cannot fsync a directory; the rename is still atomic
    finally:
        os.close(descriptor)
