"""Training loop of DDPG + HER over a vectorised goal-conditioned environment."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grasp_interface.rewards import GRIP_LIMIT_REWARD_TYPES
from grasp_interface.spec import ObservationField, kept_indices
from grasp_learner import trainer_checkpoint
from grasp_learner.callbacks import Checkpoints, EpochLog, TrainerCallback
from grasp_learner.config import DDPGHERConfig
from grasp_learner.ddpg import Actor, DDPGAgent
from grasp_learner.distributed import DataParallel
from grasp_learner.her import EpisodeBatch, HerReplayBuffer, RewardFn
from grasp_learner.rollouts import ObjectNoise, Rollout, collect_rollout, score_episodes
from grasp_learner.trainer_checkpoint import BUFFER_POLICIES
from grasp_learner.vec_env import EpisodeListener, VecGoalEnv


class Trainer:
    """DDPG + HER training: epochs of cycles of rollouts, updates and target updates.

    One cycle runs ``n_rollouts_per_cycle`` rollouts (each an episode in every copy of the
    environment, with one batched policy call per step), stores the episodes, updates the
    normalisers from HER-relabelled samples of them, performs ``n_batches`` gradient updates
    and then one soft target update. Each epoch ends with ``n_test_rollouts`` deterministic
    episodes and one log record. With ``overlap_updates`` the updates run in a second thread
    during the rollouts instead, on the episodes of the earlier cycles (see
    :meth:`_overlapped_cycle`).

    The loop is the algorithm alone: rollouts (:func:`grasp_learner.rollouts.collect_rollout`),
    updates, tests and the stop rule. Everything else hooks in as callbacks
    (:mod:`grasp_learner.callbacks`), called after every cycle and every epoch's record:
    writing the checkpoint (:class:`~grasp_learner.callbacks.Checkpoints`, with
    ``checkpoint_dir``; :mod:`grasp_learner.trainer_checkpoint` says what it holds and how
    :meth:`resume` continues it exactly), logging, progress.

    Data-parallel learners (``parallel``): each rank runs this loop on its own environment
    copies and buffer, with its own random streams; the agent averages gradients and normaliser
    statistics over the ranks, so the networks stay identical. Records are the same on every
    rank: success rates are means over the ranks and ``env_steps`` counts all ranks' steps.
    Each rank checkpoints to its own file (:func:`grasp_learner.run_dir.checkpoint_file`); only
    rank 0 writes ``agent.pt``. A stop request is honoured by all ranks together at the next
    cycle boundary.

    Args:
        env: Environment with ``num_envs == config.n_workers``.
        config: Hyperparameters.
        reward_fn: The task's vectorised reward function, used to relabel rewards.
        log: Called with each epoch's record, after its checkpoint is written (an
            :class:`~grasp_learner.callbacks.EpochLog`).
        checkpoint_dir: Directory for ``checkpoint.pt`` and ``agent.pt`` (created if missing),
            written after every epoch (a :class:`~grasp_learner.callbacks.Checkpoints`, the
            first callback); None writes no checkpoints.
        callbacks: Called after these two, in order.
        buffer_policy: ``"full"`` to checkpoint the replay buffer, ``"none"`` to leave it out.
        parallel: The process group of data-parallel learners, if this is one of them.
        episodes: Told about each rollout's start and end (e.g. to publish episode events).

    Attributes:
        callbacks: The loop's hooks, in the order they are called; a caller may add more
            before :meth:`run`.
        epoch: Epochs completed (the number of the last record).
        env_steps: Training transitions collected, over all copies.
        updates: Gradient updates performed.
        elapsed: Training wall time in seconds up to the end of the last completed epoch,
            including the time before a resume.
        history: The records of all completed epochs, including those before a resume.

    Raises:
        ValueError: If the environment's number of copies differs from ``config.n_workers``,
            buffer_policy is unknown, or ``config.limit_relabel_p`` is above 0 while the
            environment's goal has no grip limit (its reward type is not a ``*_grip_limit``
            one).
    """

    def __init__(
        self,
        env: VecGoalEnv,
        config: DDPGHERConfig,
        reward_fn: RewardFn,
        log: Callable[[dict[str, Any]], None] | None = None,
        checkpoint_dir: Path | None = None,
        buffer_policy: str = "full",
        parallel: DataParallel | None = None,
        episodes: EpisodeListener | None = None,
        callbacks: Sequence[TrainerCallback] = (),
    ) -> None:
        if env.num_envs != config.n_workers:
            raise ValueError(
                f"environment has {env.num_envs} copies but config.n_workers is {config.n_workers}"
            )
        if buffer_policy not in BUFFER_POLICIES:
            raise ValueError(
                f"buffer_policy must be one of {list(BUFFER_POLICIES)}, got {buffer_policy!r}"
            )
        self._grip_limit = env.spec.reward_type in GRIP_LIMIT_REWARD_TYPES
        if config.limit_relabel_p > 0.0 and not self._grip_limit:
            raise ValueError(
                f"limit_relabel_p is {config.limit_relabel_p}, but the environment's goal has no "
                f"grip limit to redraw (reward type {env.spec.reward_type!r}): serve the soft "
                "task with grip_goal (reward type sparse_grip_limit or dense_grip_limit), or "
                "leave limit_relabel_p at 0"
            )
        self.callbacks: list[TrainerCallback] = [
            *([Checkpoints(checkpoint_dir)] if checkpoint_dir is not None else []),
            *([EpochLog(log)] if log is not None else []),
            *callbacks,
        ]
        self.buffer_policy = buffer_policy
        self.reward_fn = reward_fn
        self.env = env
        self.config = config
        self.parallel = parallel
        self.episodes = episodes
        self.rank = parallel.rank if parallel is not None else 0
        torch.set_num_threads(config.torch_threads)
        torch.manual_seed(config.seed)
        # Rank 0 draws exactly what a single learner would; the others draw streams of their own
        # (a spawn key far from the three children below), so their episodes differ.
        seeds = np.random.SeedSequence(config.seed)
        if self.rank:
            seeds = np.random.SeedSequence(config.seed, spawn_key=(2**32 + self.rank,))
        self.env_rng, self.action_rng, self.sample_rng = np.random.default_rng(seeds).spawn(3)
        spec = env.spec
        self.agent = DDPGAgent(
            spec.observation_dim,
            spec.goal_dim,
            spec.action_dim,
            config,
            parallel,
            observation_index(config, getattr(env, "layout", None)),
        )
        self.object_noise = (
            ObjectNoise(getattr(env, "layout", None), config.object_position_noise)
            if config.object_position_noise > 0.0
            else None
        )
        self.buffer = self.new_buffer()
        self.demo_buffer: HerReplayBuffer | None = None
        self.epoch = 0
        self.env_steps = 0
        self.dropped_episodes = 0
        """Episodes lost to environment failures (not stored, not counted in env_steps)."""
        self.updates = 0
        self.elapsed = 0.0
        self.history: list[dict[str, Any]] = []
        self._stop_requested = False

    def new_buffer(self, n_episodes: int | None = None) -> HerReplayBuffer:
        """An empty replay buffer for this environment and config.

        Args:
            n_episodes: Capacity in episodes (the demonstration buffer, sampled uniformly);
                by default ``config.buffer_size`` transitions, sampled with the config's
                ``movement_priority``.
        """
        spec = self.env.spec
        return HerReplayBuffer(
            obs_dim=spec.observation_dim,
            goal_dim=spec.goal_dim,
            action_dim=spec.action_dim,
            episode_length=spec.max_episode_steps,
            buffer_size=(
                self.config.buffer_size
                if n_episodes is None
                else n_episodes * spec.max_episode_steps
            ),
            reward_fn=self.reward_fn,
            future_p=self.config.future_p,
            movement_priority=self.config.movement_priority if n_episodes is None else 0.0,
            gamma=self.config.gamma,
            n_step=self.config.n_step,
            # The same relabelling for the demonstrations: their rewards follow the same goals.
            grip_limit=self._grip_limit,
            limit_relabel_p=self.config.limit_relabel_p,
        )

    def prefill(self, episodes: EpisodeBatch, updates: int = 0) -> None:
        """Adds recorded episodes to the replay buffer before training (a warm start).

        The episodes also enter the normaliser statistics, as live ones do. With ``updates``,
        that many gradient updates on the buffer follow (with a target update after every
        ``n_batches``), so that even the first rollouts use a policy trained on the data;
        with only recorded episodes and a rollout-free config this is offline training.

        Args:
            episodes: Complete episodes of this environment's task.
            updates: Gradient updates to run on the prefilled buffer (and the demonstrations,
                if :meth:`load_demonstrations` came first).
        """
        self._check_fits(episodes)
        for start in range(0, len(episodes.obs), 100):  # in slices, as rollouts would come
            part = episodes.select(slice(start, start + 100))
            self.buffer.store_episodes(part)
            self.agent.update_normalizers(*self.buffer.sample_for_normalizer(part, self.sample_rng))
        for update in range(updates):
            self._update()
            if (update + 1) % self.config.n_batches == 0:
                self.agent.soft_update_targets()

    def load_demonstrations(self, episodes: EpisodeBatch) -> None:
        """Keeps demonstration episodes in a buffer of their own, for every update to sample.

        As in Nair et al. (2018): each update draws ``demo_batch_size`` transitions from it,
        with the same HER relabelling and reward function as the replay buffer, besides the
        ``batch_size`` from the replay buffer, and the actor loss gets a behaviour-cloning
        term on them (:meth:`DDPGAgent.update`). The buffer holds exactly these episodes;
        rollouts never enter or overwrite it. The normaliser statistics take the episodes in,
        as they do live ones. Data-parallel learners must all load demonstrations, or none:
        the statistics are summed over them.

        Args:
            episodes: Complete episodes of this environment's task, at least one.

        Raises:
            ValueError: If the episodes do not fit the task, there are none, or demonstrations
                were loaded before.
        """
        self._check_fits(episodes)
        if len(episodes.obs) == 0:
            raise ValueError("no demonstration episodes to load")
        if self.demo_buffer is not None:
            raise ValueError("demonstrations are already loaded")
        self.demo_buffer = self.new_buffer(n_episodes=len(episodes.obs))
        self.demo_buffer.store_episodes(episodes)
        self.agent.update_normalizers(
            *self.demo_buffer.sample_for_normalizer(episodes, self.sample_rng)
        )

    def _check_fits(self, episodes: EpisodeBatch) -> None:
        """Raises ValueError if recorded episodes are not of this task's shape."""
        spec = self.env.spec
        expected = (spec.max_episode_steps + 1, spec.observation_dim)
        if episodes.obs.shape[1:] != expected:
            raise ValueError(
                f"episodes of shape {episodes.obs.shape[1:]} do not fit this task {expected}"
            )

    def _update(self) -> dict[str, float]:
        """One gradient update on a replay batch, and a demonstration batch if there are any."""
        batch = self.buffer.sample(self.config.batch_size, self.sample_rng)
        demos = None
        if self.demo_buffer is not None:
            demos = self.demo_buffer.sample(self.config.demo_batch_size, self.sample_rng)
        stats = self.agent.update(batch, demos)
        self.updates += 1
        return stats

    def stop(self) -> None:
        """Asks :meth:`run` to return at the next environment step or update.

        Data-parallel learners return at the next cycle boundary instead.
        """
        self._stop_requested = True

    def _stopping(self, boundary: bool) -> bool:
        """Whether to return now.

        Data-parallel ranks only stop together, at cycle boundaries, so that none is left
        waiting in a collective.
        """
        if self.parallel is None:
            return self._stop_requested
        return boundary and self.parallel.any(self._stop_requested)

    def run(self) -> list[dict[str, Any]]:
        """Trains until ``n_epochs`` epochs, the success target (see ``success_window``), or
        :meth:`stop`.

        After :meth:`resume` it continues with the epoch after the checkpoint's; a run whose
        last record already met the success target returns at once.

        Returns:
            One record per completed epoch of the whole run (those restored by :meth:`resume`
            first): ``epoch`` (counting from 1), ``test_success_rate``,
            ``train_success_rate``, ``mean_q``, ``critic_loss``, ``actor_loss`` (means over the
            epoch's updates), ``env_steps`` (training transitions collected so far, over all
            copies), ``wall_time`` (training seconds so far, including those before a resume),
            ``env_steps_per_s`` (env_steps / wall_time) and ``updates`` (gradient updates so
            far); with demonstrations also ``bc_loss`` and ``q_filter_kept`` (epoch means of
            :meth:`DDPGAgent.update`'s); where the object can be damaged also
            ``test_damage_rate``. An epoch interrupted by :meth:`stop` has no record.
        """
        config = self.config
        start = time.perf_counter()
        elapsed_before = self.elapsed
        history = self.history
        if self.target_reached():
            return history
        if config.n_rollouts_per_cycle == 0 and self.buffer.n_episodes == 0:
            raise ValueError(
                "n_rollouts_per_cycle is 0 (offline training) but the replay buffer is empty: "
                "prefill it from bags first"
            )
        update_keys = ("mean_q", "critic_loss", "actor_loss")
        if self.demo_buffer is not None:
            update_keys += ("bc_loss", "q_filter_kept")
        while self.epoch < config.n_epochs:
            train_success: list[np.ndarray] = []
            update_stats: list[dict[str, float]] = []
            cycle_fn = self._overlapped_cycle if config.overlap_updates else self._cycle
            for cycle in range(config.n_cycles):
                if self._stopping(boundary=True):
                    return history
                if not cycle_fn(train_success, update_stats):
                    return history
                self.agent.soft_update_targets()
                for callback in self.callbacks:
                    callback.on_cycle_end(self, self.epoch + 1, cycle + 1, config.n_cycles)
            test = self._test()
            if test is None:
                return history
            test_success, test_damage = test
            wall_time = elapsed_before + time.perf_counter() - start
            means = {
                "test_success_rate": test_success,
                # only where the object can be damaged (soft objects)
                **({"test_damage_rate": test_damage} if self._can_damage else {}),
                # no training rollouts when training offline
                "train_success_rate": (
                    float(np.mean(np.concatenate(train_success))) if train_success else math.nan
                ),
                **{
                    # no updates in an overlapped run's first epoch of a single cycle
                    key: (
                        float(np.mean(values))
                        if (values := [stats[key] for stats in update_stats if key in stats])
                        else math.nan
                    )
                    for key in update_keys
                },
            }
            world_size = 1
            if self.parallel is not None:
                # Every rank logs the same record: means over the ranks (wall time included).
                world_size = self.parallel.world_size
                values = self.parallel.sum_arrays(np.array([*means.values(), wall_time]))
                values /= world_size
                means = dict(zip(means, values[:-1].tolist(), strict=True))
                wall_time = float(values[-1])
            record: dict[str, Any] = {
                "epoch": self.epoch + 1,  # epochs completed, counting from 1
                **means,
                "env_steps": self.env_steps * world_size,
                "wall_time": wall_time,
                "env_steps_per_s": self.env_steps * world_size / wall_time,
                "updates": self.updates,
            }
            history.append(record)
            self.epoch += 1
            self.elapsed = wall_time
            for callback in self.callbacks:
                callback.on_epoch_end(self, record)
            if self.target_reached():
                break
        return history

    def _cycle(self, train_success: list[np.ndarray], update_stats: list[dict[str, float]]) -> bool:
        """The paper's cycle: the rollouts, then the updates, which already use them.

        Returns:
            False if a stop was requested.
        """
        for _ in range(self.config.n_rollouts_per_cycle):
            rollout = self._rollout(deterministic=False)
            if rollout is None:
                return False
            self._store(rollout, train_success)
        return self._update_batches(update_stats)

    def _overlapped_cycle(
        self, train_success: list[np.ndarray], update_stats: list[dict[str, float]]
    ) -> bool:
        """A cycle whose updates run in a second thread while the rollouts are collected.

        The rollouts act with a snapshot of the policy taken now, as the actor changes under the
        updates. The updates sample the buffer as it is now (the first cycle of a run, with an
        empty buffer, has none); the new episodes, and the normaliser statistics they bring,
        enter once both threads are done. Nothing is shared while they run, so a run is still
        deterministic given its seed, and resumes exactly.

        Returns:
            False if a stop was requested.
        """
        policy = self.agent.snapshot_policy()
        abort = threading.Event()
        outcome: list[bool | BaseException] = []

        def update() -> None:
            try:
                outcome.append(self._update_batches(update_stats, abort))
            except BaseException as error:  # re-raised in the training thread
                outcome.append(error)

        updater = None
        if self.buffer.n_episodes > 0:
            updater = threading.Thread(target=update, name="grasp-updates", daemon=True)
            updater.start()
        rollouts: list[Rollout] = []
        try:
            for _ in range(self.config.n_rollouts_per_cycle):
                rollout = self._rollout(deterministic=False, policy=policy)
                if rollout is None:
                    break
                rollouts.append(rollout)
        finally:
            if updater is not None:
                if len(rollouts) < self.config.n_rollouts_per_cycle:
                    abort.set()  # stopped, or a rollout failed: no use finishing the updates
                updater.join()
        if outcome and isinstance(outcome[0], BaseException):
            raise outcome[0]
        if len(rollouts) < self.config.n_rollouts_per_cycle or outcome == [False]:
            return False
        for rollout in rollouts:
            self._store(rollout, train_success)
        return True

    def _store(self, rollout: Rollout, train_success: list[np.ndarray]) -> None:
        """Adds a training rollout to the buffer, the normaliser statistics and the counts."""
        episodes = rollout.episodes
        if episodes.n_episodes == 0:  # every environment failed during it
            return
        self.buffer.store_episodes(episodes)
        self.agent.update_normalizers(*self.buffer.sample_for_normalizer(episodes, self.sample_rng))
        self.env_steps += episodes.actions.shape[0] * episodes.actions.shape[1]
        train_success.append(rollout.success)

    def _update_batches(
        self, update_stats: list[dict[str, float]], abort: threading.Event | None = None
    ) -> bool:
        """Runs a cycle's ``n_batches`` gradient updates.

        Returns:
            False if a stop was requested (or ``abort`` set) before they were all done.
        """
        for _ in range(self.config.n_batches):
            if self._stopping(boundary=False) or (abort is not None and abort.is_set()):
                return False
            update_stats.append(self._update())
        return True

    def target_reached(self) -> bool:
        """Whether the test success of the last ``success_window`` epochs met the target.

        Every epoch tests the same number of episodes, so their pooled rate is the mean of the
        epochs' rates. Fewer epochs than the window never meet it.
        """
        target, window = self.config.success_target, self.config.success_window
        if target is None or len(self.history) < window:
            return False
        recent = [record["test_success_rate"] for record in self.history[-window:]]
        return float(np.mean(recent)) >= target

    def state_dict(self) -> dict[str, Any]:
        """The checkpoint state (:func:`grasp_learner.trainer_checkpoint.trainer_state`)."""
        return trainer_checkpoint.trainer_state(self)

    def save(self, directory: Path) -> None:
        """Writes the checkpoint into ``directory``
        (:func:`grasp_learner.trainer_checkpoint.save_trainer`).
        """
        trainer_checkpoint.save_trainer(self, directory)

    def resume(self, path: Path | str) -> None:
        """Restores a checkpoint, so that :meth:`run` continues it exactly
        (:func:`grasp_learner.trainer_checkpoint.restore_trainer`, which says what it checks).

        Raises:
            grasp_learner.checkpoint.CheckpointError: If the file cannot be resumed here.
        """
        trainer_checkpoint.restore_trainer(self, path)

    @property
    def _can_damage(self) -> bool:
        return getattr(self.env.spec, "damage_penalty", 0.0) > 0.0

    def _test(self) -> tuple[float, float] | None:
        """Success and damage rates of ``n_test_rollouts`` deterministic episodes
        (:func:`grasp_learner.rollouts.score_episodes`), or None if a stop was requested.
        """
        return score_episodes(
            lambda: self._rollout(deterministic=True), self.config.n_test_rollouts, self._grip_limit
        )

    def _rollout(self, deterministic: bool, policy: Actor | None = None) -> Rollout | None:
        """One episode in every copy of the environment (:func:`collect_rollout`).

        Args:
            deterministic: Act without exploration noise.
            policy: The actor to act with; the agent's own by default.

        Returns:
            The rollout, or None if a stop was requested.
        """
        rollout = collect_rollout(
            self.env,
            self.agent,
            self.env_rng,
            self.action_rng,
            deterministic,
            (self.config.grasp_start_fraction, self.config.contact_start_fraction),
            policy=policy,
            episodes=self.episodes,
            stop=lambda: self._stopping(boundary=False),
            object_noise=self.object_noise,
        )
        if rollout is not None:
            self.dropped_episodes += rollout.dropped
        return rollout


def observation_index(
    config: DDPGHERConfig, layout: Sequence[ObservationField] | None
) -> list[int] | None:
    """The observation entries the networks see: ``None`` for all, else those of the fields
    ``config.ignore_observations`` leaves.

    Raises:
        ValueError: If fields are to be ignored but the environment has no layout, or a name
            is not one of its fields.
    """
    ignored = config.ignored_observations
    if not ignored:
        return None
    if layout is None:
        raise ValueError("ignore_observations needs an environment that names its fields")
    return kept_indices(layout, ignored)
