"""The frame a saved agent's observations were in, recorded with it and checked when it loads.

An agent learns from positions in one frame: its normaliser statistics (means of positions, in
metres) and its policy only fit observations in that frame. The contract's positions are in the
robot base frame :data:`~grasp_interface.contract.BASE_FRAME` (``panda_link0``); before, they
were in a table-centred world frame whose origin lay 0.6 m in front of the robot base. So
``agent.pt`` and ``checkpoint.pt`` record :data:`OBSERVATION_FRAME`, and loading one that
records no frame (saved before the change) or another fails with a message that says why and
what to do, instead of evaluating or training a policy that is 0.6 m off.

``agent.pt`` holds ``{"format": AGENT_FORMAT, "observation_frame": ..., "agent": state}`` with
``state`` the agent's ``DDPGAgent.state_dict()``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from grasp_interface.contract import BASE_FRAME
from grasp_learner.checkpoint import CheckpointError, load_checkpoint, save_checkpoint

OBSERVATION_FRAME = BASE_FRAME
"""The frame of the positions in the observations agents are trained on now."""

AGENT_FORMAT = "grasp_learner.agent"
"""Value of the ``format`` entry that marks a file as an agent file."""

OLD_FRAME = (
    "was trained with observations in the old table-centred world frame (0.6 m in front of "
    f"{BASE_FRAME}), but the environments now send positions in {BASE_FRAME}: its normaliser "
    "statistics and policy do not fit them; retrain it"
)
"""Why an agent or checkpoint that records no observation frame cannot be used."""


def check_observation_frame(path: Path | str, state: dict[str, Any]) -> None:
    """Checks that a loaded agent file or checkpoint was trained in :data:`OBSERVATION_FRAME`.

    Raises:
        CheckpointError: If it records no frame (saved before frames were recorded, so in the
            old table-centred frame) or another one.
    """
    frame = state.get("observation_frame")
    if frame is None:
        raise CheckpointError(path, OLD_FRAME)
    if frame != OBSERVATION_FRAME:
        raise CheckpointError(
            path,
            f"was trained with observations in frame {frame!r}, not {OBSERVATION_FRAME!r}; "
            "retrain it",
        )


def save_agent(path: Path | str, agent_state: dict[str, Any]) -> None:
    """Writes an agent file atomically: the agent's state and its observation frame."""
    save_checkpoint(
        path,
        {"format": AGENT_FORMAT, "observation_frame": OBSERVATION_FRAME, "agent": agent_state},
    )


def load_agent(path: Path | str) -> dict[str, Any]:
    """Reads an agent file written by :func:`save_agent`.

    Returns:
        The agent's state, for ``DDPGAgent.load_state_dict``.

    Raises:
        CheckpointError: If the file is missing, damaged, not an agent file, or from another
            observation frame (see :func:`check_observation_frame`).
    """
    state = load_checkpoint(path)
    if state.get("format") != AGENT_FORMAT:
        if "actor" in state and "obs_normalizer" in state:  # the bare agent state saved before
            raise CheckpointError(path, OLD_FRAME)
        raise CheckpointError(path, "not an agent file (no format marker)")
    check_observation_frame(path, state)
    if not isinstance(state.get("agent"), dict):
        raise CheckpointError(path, "an agent file without its agent")
    return state["agent"]
