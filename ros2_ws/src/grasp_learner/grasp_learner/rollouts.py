"""Collecting episodes: one episode in every copy of a vector environment, with the policy.

What SB3 calls ``collect_rollouts``, apart from the training loop (:mod:`grasp_learner.trainer`)
that stores what it returns and updates on it. Everything random is drawn from the generators
passed in, in a fixed order (the reset seeds, then the starts, then each step's exploration),
so a checkpointed run that restores them goes on exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from grasp_interface.backend import CONTACT_START, GRASP_START, NEUTRAL_START
from grasp_interface.rewards import DAMAGED
from grasp_interface.spec import ObservationField
from grasp_learner.ddpg import Actor, DDPGAgent
from grasp_learner.her import EpisodeBatch
from grasp_learner.vec_env import EpisodeListener, VecGoalEnv

SEED_BOUND = 2**31 - 1
"""Exclusive upper bound of the seeds drawn for environment resets."""
NOISE_STREAM = 7
"""Second word of the seed of an episode's observation noise (its reset seed is the first)."""


class ObjectNoise:
    """Gaussian noise on the object's position in a training episode's observations.

    Each episode's draws come from a generator seeded by its reset seed (and
    :data:`NOISE_STREAM`), so the noise needs no state of its own to resume exactly.

    Args:
        layout: The observation layout.
        std: Standard deviation in m of every coordinate.

    Raises:
        ValueError: If the layout has no ``object_position`` field, or ``std`` is not positive.
    """

    FIELD = "object_position"

    def __init__(self, layout: list[ObservationField] | None, std: float) -> None:
        fields = {field.name: field for field in layout or ()}
        if self.FIELD not in fields:
            raise ValueError(
                f"object_position_noise needs an '{self.FIELD}' observation field; the task has "
                f"{sorted(fields)}"
            )
        if not std > 0.0:
            raise ValueError(f"object_position_noise must be > 0, got {std}")
        field = fields[self.FIELD]
        self._slice = slice(field.start, field.stop)
        self.std = float(std)
        self._rngs: list[np.random.Generator] = []

    def start(self, seeds: list[int]) -> None:
        """Begins the episodes of one rollout, one reset seed per environment."""
        self._rngs = [np.random.default_rng([seed, NOISE_STREAM]) for seed in seeds]

    def apply(self, observation: np.ndarray) -> None:
        """Adds one step's noise to a batch of observations (n, dim), in place."""
        width = self._slice.stop - self._slice.start
        noise = np.stack([rng.normal(0.0, self.std, width) for rng in self._rngs])
        observation[:, self._slice] += noise


def evaluation_rngs(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The generators of an evaluation from ``seed`` (``evaluate``'s ``seed`` parameter): one
    draws each batch's reset seeds (one per environment, below :data:`SEED_BOUND`), the other
    is the policy's (unused when it acts deterministically). Whatever scores a run on held-out
    episodes draws them so, and meets the same episodes.
    """
    seed_rng, action_rng = np.random.default_rng(seed).spawn(2)
    return seed_rng, action_rng


class Rollout(NamedTuple):
    """The episodes of one rollout that every environment finished."""

    episodes: EpisodeBatch
    """The kept episodes, stacked."""
    success: np.ndarray
    """(n,) bool: each kept episode's success at its last step."""
    dropped: int
    """Episodes lost to environments that stopped answering (neither kept nor counted)."""


def draw_starts(
    rng: np.random.Generator, n: int, grasp_fraction: float, contact_fraction: float
) -> list[str] | None:
    """Each episode's start (:data:`grasp_interface.backend.STARTS`), or None for all neutral.

    Drawn only when a fraction is above 0, so that runs without special starts draw exactly
    what they always did. One number per episode picks its start: ``[0, grasp)`` held, then
    ``[grasp, grasp + contact)`` beside the object, the rest neutral.
    """
    if grasp_fraction <= 0.0 and contact_fraction <= 0.0:
        return None
    draws = rng.random(n)
    starts = np.where(
        draws < grasp_fraction,
        GRASP_START,
        np.where(draws < grasp_fraction + contact_fraction, CONTACT_START, NEUTRAL_START),
    )
    return starts.tolist()


def collect_rollout(
    env: VecGoalEnv,
    agent: DDPGAgent,
    env_rng: np.random.Generator,
    action_rng: np.random.Generator,
    deterministic: bool,
    starts_fractions: tuple[float, float] = (0.0, 0.0),
    policy: Actor | None = None,
    episodes: EpisodeListener | None = None,
    stop: Callable[[], bool] = lambda: False,
    object_noise: ObjectNoise | None = None,
) -> Rollout | None:
    """Runs one episode in every copy of ``env`` and returns what it collected.

    Args:
        env: The environments; reset here with seeds drawn from ``env_rng``.
        agent: Acts (``agent.act``), with exploration unless ``deterministic``.
        env_rng: Draws the reset seeds and the starts.
        action_rng: Draws the exploration.
        deterministic: Act without exploration noise, and start every episode neutral.
        starts_fractions: ``(grasp, contact)``: the share of (exploring) episodes that start
            with the object held and with the gripper beside it (:func:`draw_starts`).
        policy: The actor to act with; the agent's own by default.
        episodes: Told when the episodes start and end (e.g. to publish episode events).
        stop: Asked before every step; true abandons the rollout.
        object_noise: Noise on the object's position in the observations the agent acts on
            and that the episodes keep (not in the achieved goals); never when
            ``deterministic``.

    Returns:
        The rollout, or None if ``stop`` said so.
    """
    spec = env.spec
    n, horizon = env.num_envs, spec.max_episode_steps
    seeds = env_rng.integers(0, SEED_BOUND, size=n).tolist()
    grasp_fraction, contact_fraction = (0.0, 0.0) if deterministic else starts_fractions
    starts = draw_starts(env_rng, n, grasp_fraction, contact_fraction)
    obs_dict = env.reset(seeds=seeds) if starts is None else env.reset(seeds=seeds, starts=starts)
    obs = np.zeros((n, horizon + 1, spec.observation_dim), dtype=np.float32)
    ag = np.zeros((n, horizon + 1, spec.goal_dim), dtype=np.float32)
    goals = np.zeros((n, horizon, spec.goal_dim), dtype=np.float32)
    actions = np.zeros((n, horizon, spec.action_dim), dtype=np.float32)
    damaged = np.zeros((n, horizon), dtype=bool)
    noisy = object_noise if not deterministic else None
    if noisy is not None:
        noisy.start(seeds)
    obs[:, 0] = obs_dict["observation"]
    if noisy is not None:
        noisy.apply(obs[:, 0])
    ag[:, 0] = obs_dict["achieved_goal"]
    success = np.zeros(n, dtype=bool)
    if episodes is not None:
        episodes.episode_started(deterministic, seeds)
    returns = np.zeros(n, dtype=np.float64)
    noise = np.zeros((n, spec.action_dim))  # each episode's exploration noise starts anew
    for t in range(horizon):
        if stop():
            return None
        goals[:, t] = obs_dict["desired_goal"]
        actions[:, t] = agent.act(
            obs[:, t],
            goals[:, t],
            deterministic=deterministic,
            rng=action_rng,
            actor=policy,
            noise=noise,
        )
        obs_dict, rewards, success = env.step(actions[:, t])
        returns += rewards
        obs[:, t + 1] = obs_dict["observation"]
        if noisy is not None:
            noisy.apply(obs[:, t + 1])
        ag[:, t + 1] = obs_dict["achieved_goal"]
        if DAMAGED in obs_dict:
            damaged[:, t] = obs_dict[DAMAGED]
    # An environment that stopped answering lost its episode: nothing of it is kept (the
    # recorder gets no end for it either, so its bag marks it incomplete).
    failed = np.asarray(getattr(env, "failed", np.zeros(n, dtype=bool)), dtype=bool)
    if episodes is not None:
        episodes.episode_ended(
            deterministic, horizon, returns, np.asarray(success, bool), aborted=failed
        )
    batch = EpisodeBatch(obs=obs, ag=ag, g=goals, actions=actions, damaged=damaged)
    success = np.asarray(success, bool)
    if not failed.any():
        return Rollout(batch, success, 0)
    kept = ~failed
    return Rollout(batch.select(kept), success[kept], int(failed.sum()))


def final_damage(episodes: EpisodeBatch, grip_limit: bool) -> np.ndarray:
    """(n,) bool: whether each episode's object ended damaged; with the grip limit in the goal
    (``grip_limit``) a last grip beyond the goal's limit counts as damage too.
    """
    flags = episodes.damage_flags()[:, -1]
    if grip_limit:
        flags = flags | (episodes.ag[:, -1, -1] > episodes.g[:, -1, -1])
    return flags


def score_episodes(
    rollout: Callable[[], Rollout | None], n_test: int, grip_limit: bool
) -> tuple[float, float] | None:
    """Success and damage rates (:func:`final_damage`) of the first ``n_test`` episodes of
    deterministic rollouts; episodes an environment failed in are dropped, and more rollouts
    run until ``n_test`` are in.

    Args:
        rollout: Runs one deterministic rollout (:func:`collect_rollout`); None stops.
        n_test: Episodes to score.
        grip_limit: Whether the goal carries a grip limit (see :func:`final_damage`).

    Returns:
        The two rates (0 damage where nothing can be damaged), or None if a rollout was stopped.
    """
    successes: list[np.ndarray] = []
    damaged: list[np.ndarray] = []
    while sum(len(batch) for batch in successes) < n_test:
        result = rollout()
        if result is None:
            return None
        successes.append(result.success)
        damaged.append(final_damage(result.episodes, grip_limit))
    return (
        float(np.mean(np.concatenate(successes)[:n_test])),
        float(np.mean(np.concatenate(damaged)[:n_test])),
    )
