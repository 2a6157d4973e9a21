"""Training loop of DDPG + HER over a vectorised goal-conditioned environment."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import torch

from grasp_learner.config import DDPGHERConfig
from grasp_learner.ddpg import DDPGAgent
from grasp_learner.her import EpisodeBatch, HerReplayBuffer, RewardFn

ObsDict = dict[str, np.ndarray]
"""Batched observation: ``observation``, ``achieved_goal``, ``desired_goal``, each (N, dim)."""

StepResult = tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]
"""What a single :class:`GoalEnv` step returns: obs, reward, terminated, truncated, info."""

SEED_BOUND = 2**31 - 1
"""Exclusive upper bound of the seeds drawn for environment resets."""


class GoalEnvSpec(Protocol):
    """Static description of a goal-conditioned task."""

    observation_dim: int
    goal_dim: int
    action_dim: int
    max_episode_steps: int
    reward_type: str
    distance_threshold: float


class VecGoalEnv(Protocol):
    """What the trainer needs from an environment: ``num_envs`` copies stepped in lockstep.

    The trainer resets every copy together and runs exactly ``spec.max_episode_steps`` steps
    between resets; implementations must not reset on their own.
    """

    num_envs: int
    spec: GoalEnvSpec

    def reset(self, seeds: list[int | None] | None = None) -> ObsDict:
        """Starts a new episode in every copy.

        Args:
            seeds: One seed per copy, or None for unseeded resets.

        Returns:
            The first observations, (num_envs, dim) arrays.
        """
        ...

    def step(self, actions: np.ndarray) -> tuple[ObsDict, np.ndarray, np.ndarray]:
        """Applies one action per copy.

        Args:
            actions: (num_envs, action_dim).

        Returns:
            Observations, rewards (num_envs,) and success flags (num_envs,) bool.
        """
        ...


class GoalEnv(Protocol):
    """A single goal-conditioned environment (the API of the simulated tasks)."""

    spec: GoalEnvSpec

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Starts an episode and returns the first observation dict."""
        ...

    def step(self, action: np.ndarray) -> StepResult:
        """Returns ``(obs, reward, terminated, truncated, info)``; info has ``is_success``."""
        ...


class InProcessVecEnv:
    """Runs several single goal environments in this process as one :class:`VecGoalEnv`.

    The copies are stepped one after the other. The trainer decides when episodes end, so a
    copy that ends its episode early (``terminated``, or ``truncated`` before the time limit,
    e.g. after a physics failure) is not stepped again until the next reset: it keeps
    returning its last step's result.

    Args:
        make_env: Builds one environment.
        num_envs: Number of copies.
    """

    def __init__(self, make_env: Callable[[], GoalEnv], num_envs: int) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.envs = [make_env() for _ in range(num_envs)]
        self.num_envs = num_envs
        self.spec = self.envs[0].spec
        self._ended: list[StepResult | None] = [None] * num_envs

    def reset(self, seeds: list[int | None] | None = None) -> ObsDict:
        """Resets every copy, with its own seed if given (see :meth:`VecGoalEnv.reset`)."""
        if seeds is None:
            seeds = [None] * self.num_envs
        if len(seeds) != self.num_envs:
            raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} environments")
        self._ended = [None] * self.num_envs
        return _stack([env.reset(seed=seed) for env, seed in zip(self.envs, seeds, strict=True)])

    def step(self, actions: np.ndarray) -> tuple[ObsDict, np.ndarray, np.ndarray]:
        """Steps every copy with its row of ``actions`` (see :meth:`VecGoalEnv.step`)."""
        if len(actions) != self.num_envs:
            raise ValueError(f"got {len(actions)} actions for {self.num_envs} environments")
        results: list[StepResult] = []
        for index, (env, action) in enumerate(zip(self.envs, actions, strict=True)):
            result = self._ended[index] or env.step(action)
            if result[2] or result[3]:
                self._ended[index] = result
            results.append(result)
        obs = _stack([result[0] for result in results])
        rewards = np.array([result[1] for result in results], dtype=np.float64)
        success = np.array([bool(result[4]["is_success"]) for result in results])
        return obs, rewards, success

    def close(self) -> None:
        """Closes the copies that have a ``close`` method."""
        for env in self.envs:
            close = getattr(env, "close", None)
            if close is not None:
                close()


def _stack(observations: list[dict[str, np.ndarray]]) -> ObsDict:
    """Stacks single observation dicts into one batched dict."""
    return {
        key: np.stack([np.asarray(obs[key], dtype=np.float64) for obs in observations])
        for key in ("observation", "achieved_goal", "desired_goal")
    }


class Trainer:
    """DDPG + HER training: epochs of cycles of rollouts, updates and target updates.

    One cycle runs ``n_rollouts_per_cycle`` rollouts (each an episode in every copy of the
    environment, with one batched policy call per step), stores the episodes, updates the
    normalisers from HER-relabelled samples of them, performs ``n_batches`` gradient updates
    and then one soft target update. Each epoch ends with ``n_test_rollouts`` deterministic
    episodes and one log record.

    Args:
        env: Environment with ``num_envs == config.n_workers``.
        config: Hyperparameters.
        reward_fn: The task's vectorised reward function, used to relabel rewards.
        log: Called with each epoch's record.

    Raises:
        ValueError: If the environment's number of copies differs from ``config.n_workers``.
    """

    def __init__(
        self,
        env: VecGoalEnv,
        config: DDPGHERConfig,
        reward_fn: RewardFn,
        log: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        if env.num_envs != config.n_workers:
            raise ValueError(
                f"environment has {env.num_envs} copies but config.n_workers is {config.n_workers}"
            )
        self.env = env
        self.config = config
        self.log = log
        torch.set_num_threads(config.torch_threads)
        torch.manual_seed(config.seed)
        self.env_rng, self.action_rng, self.sample_rng = np.random.default_rng(config.seed).spawn(3)
        spec = env.spec
        self.agent = DDPGAgent(spec.observation_dim, spec.goal_dim, spec.action_dim, config)
        self.buffer = HerReplayBuffer(
            obs_dim=spec.observation_dim,
            goal_dim=spec.goal_dim,
            action_dim=spec.action_dim,
            episode_length=spec.max_episode_steps,
            buffer_size=config.buffer_size,
            reward_fn=reward_fn,
            future_p=config.future_p,
        )
        self.env_steps = 0
        self.updates = 0
        self._stop_requested = False

    def stop(self) -> None:
        """Asks :meth:`run` to return at the next environment step or update."""
        self._stop_requested = True

    def run(self) -> list[dict[str, Any]]:
        """Trains until ``n_epochs`` epochs, the success target, or :meth:`stop`.

        Returns:
            One record per completed epoch: ``epoch``, ``test_success_rate``,
            ``train_success_rate``, ``mean_q``, ``critic_loss``, ``actor_loss`` (means over the
            epoch's updates), ``env_steps`` (training transitions collected so far, over all
            copies), ``wall_time`` (seconds since the start of the run), ``env_steps_per_s``
            (env_steps / wall_time) and ``updates`` (gradient updates so far). An epoch
            interrupted by :meth:`stop` has no record.
        """
        config = self.config
        start = time.perf_counter()
        history: list[dict[str, Any]] = []
        for epoch in range(config.n_epochs):
            train_success: list[np.ndarray] = []
            update_stats: list[dict[str, float]] = []
            for _ in range(config.n_cycles):
                for _ in range(config.n_rollouts_per_cycle):
                    rollout = self._rollout(deterministic=False)
                    if rollout is None:
                        return history
                    episodes, success = rollout
                    self.buffer.store_episodes(episodes)
                    self.agent.update_normalizers(
                        *self.buffer.sample_for_normalizer(episodes, self.sample_rng)
                    )
                    self.env_steps += episodes.actions.shape[0] * episodes.actions.shape[1]
                    train_success.append(success)
                for _ in range(config.n_batches):
                    if self._stop_requested:
                        return history
                    batch = self.buffer.sample(config.batch_size, self.sample_rng)
                    update_stats.append(self.agent.update(batch))
                    self.updates += 1
                self.agent.soft_update_targets()
            test_success = self._test()
            if test_success is None:
                return history
            wall_time = time.perf_counter() - start
            record: dict[str, Any] = {
                "epoch": epoch + 1,  # epochs completed, counting from 1
                "test_success_rate": test_success,
                "train_success_rate": float(np.mean(np.concatenate(train_success))),
                **{
                    key: float(np.mean([stats[key] for stats in update_stats]))
                    for key in ("mean_q", "critic_loss", "actor_loss")
                },
                "env_steps": self.env_steps,
                "wall_time": wall_time,
                "env_steps_per_s": self.env_steps / wall_time,
                "updates": self.updates,
            }
            history.append(record)
            if self.log is not None:
                self.log(record)
            if config.success_target is not None and test_success >= config.success_target:
                break
        return history

    def _test(self) -> float | None:
        """Success rate of ``n_test_rollouts`` deterministic episodes, spread over the copies.

        Returns:
            The rate, or None if a stop was requested.
        """
        n_test = self.config.n_test_rollouts
        successes: list[np.ndarray] = []
        for _ in range(-(-n_test // self.env.num_envs)):
            rollout = self._rollout(deterministic=True)
            if rollout is None:
                return None
            successes.append(rollout[1])
        return float(np.mean(np.concatenate(successes)[:n_test]))

    def _rollout(self, deterministic: bool) -> tuple[EpisodeBatch, np.ndarray] | None:
        """Runs one episode in every copy of the environment.

        Args:
            deterministic: Act without exploration noise.

        Returns:
            The episodes and each copy's success at the last step, or None if a stop was
            requested.
        """
        spec = self.env.spec
        n, horizon = self.env.num_envs, spec.max_episode_steps
        seeds = self.env_rng.integers(0, SEED_BOUND, size=n).tolist()
        obs_dict = self.env.reset(seeds=seeds)
        obs = np.zeros((n, horizon + 1, spec.observation_dim), dtype=np.float32)
        ag = np.zeros((n, horizon + 1, spec.goal_dim), dtype=np.float32)
        goals = np.zeros((n, horizon, spec.goal_dim), dtype=np.float32)
        actions = np.zeros((n, horizon, spec.action_dim), dtype=np.float32)
        obs[:, 0] = obs_dict["observation"]
        ag[:, 0] = obs_dict["achieved_goal"]
        success = np.zeros(n, dtype=bool)
        for t in range(horizon):
            if self._stop_requested:
                return None
            goals[:, t] = obs_dict["desired_goal"]
            actions[:, t] = self.agent.act(
                obs[:, t], goals[:, t], deterministic=deterministic, rng=self.action_rng
            )
            obs_dict, _, success = self.env.step(actions[:, t])
            obs[:, t + 1] = obs_dict["observation"]
            ag[:, t + 1] = obs_dict["achieved_goal"]
        return EpisodeBatch(obs=obs, ag=ag, g=goals, actions=actions), np.asarray(success, bool)
