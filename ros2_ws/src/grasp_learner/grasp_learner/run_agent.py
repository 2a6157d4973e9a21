"""A trained run's policy, rebuilt to act: what ``evaluate`` does over DDS, and what tests and
diagnostics do in-process with the same run directory.

A run directory holds ``config.json`` (preset and hyperparameters) and ``agent.pt`` (a whole
agent, or the policy alone for a shipped one, :mod:`grasp_learner.pretrained`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from grasp_interface.spec import TaskSpec
from grasp_learner.agent_file import load_agent
from grasp_learner.checkpoint import CheckpointError
from grasp_learner.config import DDPGHERConfig, make_saved_config
from grasp_learner.ddpg import DDPGAgent, is_policy_state
from grasp_learner.run_dir import AGENT_FILE, CONFIG_FILE, read_json
from grasp_learner.trainer import observation_index

# The weights a run can act with (evaluate's ``policy`` parameter), and the averaged_policy
# each of them means; "run" keeps the run's own choice.
POLICIES = {"latest": False, "averaged": True}


def policy_overrides(policy: str) -> dict[str, Any]:
    """The config overrides that make a run act with ``policy`` ("run" or a key of POLICIES).

    Raises:
        ValueError: If ``policy`` is neither.
    """
    if policy == "run":
        return {}
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {['run', *POLICIES]}, got {policy!r}")
    return {"averaged_policy": POLICIES[policy]}


def load_run(run_dir: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The run's config and its agent weights.

    Raises:
        ValueError: If either is missing or unreadable, or the agent was trained with
            observations in another frame.
    """
    try:
        run = read_json(run_dir, CONFIG_FILE)
        preset, hyperparameters = run["preset"], run["hyperparameters"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"cannot evaluate {run_dir}: {CONFIG_FILE}: {error}") from None
    try:
        state = load_agent(run_dir / AGENT_FILE)
    except CheckpointError as error:
        raise ValueError(f"cannot evaluate {run_dir}: {error}") from None
    return {**run, "preset": preset, "hyperparameters": hyperparameters}, state


def run_config(run: dict[str, Any], overrides: dict[str, Any] | None = None) -> DDPGHERConfig:
    """The run's hyperparameters (``overrides`` changed), on the CPU: one batched forward pass
    per step, where a GPU would only add transfers, whatever trained it.
    """
    return make_saved_config(
        run["preset"], run["hyperparameters"], {"device": "cpu", **(overrides or {})}
    )


def build_agent(
    run_dir: Path,
    run: dict[str, Any],
    state: dict[str, Any],
    config: DDPGHERConfig,
    spec: TaskSpec,
    layout: list,
) -> DDPGAgent:
    """The agent of a loaded run (:func:`load_run`) with ``config``
    (:func:`run_config`), for an environment of ``spec`` whose observation fields are
    ``layout`` (the backend's ``observation_layout()``, which fields a run that ignores some
    drops).

    Raises:
        ValueError: If the run was trained on another task, or its weights do not fit the
            environment.
    """
    trained = run.get("task", {}).get("task")
    if trained is not None and trained != spec.task:
        raise ValueError(f"{run_dir} was trained on task '{trained}', the env serves '{spec.task}'")
    agent = DDPGAgent(
        spec.observation_dim,
        spec.goal_dim,
        spec.action_dim,
        config,
        observation_index=observation_index(config, layout),
    )
    try:
        if is_policy_state(state):
            agent.load_policy_state_dict(state)
        else:
            agent.load_state_dict(state)
    except (KeyError, RuntimeError) as error:
        first = str(error).strip().splitlines()[0]
        raise ValueError(f"{run_dir}/{AGENT_FILE} does not fit this task: {first}") from None
    return agent


def agent_for(
    run_dir: Path, spec: TaskSpec, layout: list, overrides: dict[str, Any] | None = None
) -> DDPGAgent:
    """:func:`load_run`, :func:`run_config` and :func:`build_agent` in one: the run's agent
    for an environment of ``spec`` and ``layout``, with ``overrides`` (``averaged_policy``, to
    act with the other weights).

    Raises:
        ValueError: As those do.
    """
    run, state = load_run(run_dir)
    return build_agent(run_dir, run, state, run_config(run, overrides), spec, layout)
