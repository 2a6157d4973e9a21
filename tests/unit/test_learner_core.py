"""Behaviour of the plain-Python DDPG + HER core: config, normaliser, HER buffer, agent, trainer.

The end-to-end tests use a tiny pure-numpy point-mass goal task defined here, so they need no
simulator.
"""

from __future__ import annotations

import dataclasses
import io
import threading
import typing
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from grasp_interface import rewards
from grasp_interface.episodes import concatenate_episodes
from grasp_interface.spec import build_layout
from grasp_learner.config import (
    FIELD_BOUNDS,
    FIELD_DESCRIPTIONS,
    DDPGHERConfig,
    default_presets_path,
    load_presets,
    make_config,
    validate,
)
from grasp_learner.ddpg import DDPGAgent
from grasp_learner.her import (
    MAX_STEP_MOVEMENT,
    EpisodeBatch,
    HerReplayBuffer,
    TransitionBatch,
    episode_movement,
)
from grasp_learner.normalizer import RunningNormalizer
from grasp_learner.rollouts import collect_rollout
from grasp_learner.trainer import Trainer, observation_index
from grasp_learner.vec_env import InProcessVecEnv

THRESHOLD = 0.05


def sparse_reward(
    achieved_goal: np.ndarray, desired_goal: np.ndarray, info: dict[str, Any]
) -> np.ndarray:
    """-1 unless the achieved goal is within THRESHOLD of the desired goal, then 0."""
    distance = np.linalg.norm(achieved_goal - desired_goal, axis=-1)
    return -(distance > THRESHOLD).astype(np.float32)


@dataclasses.dataclass(frozen=True)
class PointSpec:
    observation_dim: int = 2
    goal_dim: int = 2
    action_dim: int = 2
    max_episode_steps: int = 10
    reward_type: str = "sparse"
    distance_threshold: float = THRESHOLD


class PointGoalEnv:
    """2-D point in [-1, 1]^2; the action is a velocity (0.1 per unit per step).

    Like a reaching task, the goal is drawn near the start: up to 0.3 away along each axis.
    """

    spec = PointSpec()

    def __init__(self) -> None:
        self._rng = np.random.default_rng(0)
        self._pos = np.zeros(2)
        self._goal = np.zeros(2)
        self._t = 0

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._pos = self._rng.uniform(-0.5, 0.5, 2)
        self._goal = self._pos + self._rng.uniform(-0.3, 0.3, 2)
        self._t = 0
        return self._obs()

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._pos = np.clip(self._pos + 0.1 * np.clip(action, -1.0, 1.0), -1.0, 1.0)
        self._t += 1
        reward = float(sparse_reward(self._pos, self._goal, {}))
        truncated = self._t >= self.spec.max_episode_steps
        return self._obs(), reward, False, truncated, {"is_success": reward == 0.0}

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "observation": self._pos.copy(),
            "achieved_goal": self._pos.copy(),
            "desired_goal": self._goal.copy(),
        }


def small_config(**overrides: Any) -> DDPGHERConfig:
    values = {"hidden_sizes": (32, 32), "buffer_size": 10_000, "batch_size": 32}
    return dataclasses.replace(DDPGHERConfig(), **{**values, **overrides})


# --- config -------------------------------------------------------------------------------


def test_her_paper_preset_is_exactly_the_defaults() -> None:
    assert make_config("her_paper", {}) == DDPGHERConfig()


def test_presets_present_and_reach_is_small() -> None:
    presets = load_presets()
    assert {"her_paper", "reach", "push", "slide", "pick_and_place"} <= set(presets)
    object_tasks = dataclasses.replace(DDPGHERConfig(), overlap_updates=True, success_window=5)
    assert make_config("slide", {}) == object_tasks  # the paper's values, overlapped
    assert make_config("push", {}) == dataclasses.replace(
        object_tasks,
        contact_start_fraction=0.5,
        n_cycles=25,
        n_batches=160,
        movement_priority=0.5,
        layer_norm=True,
        averaged_policy=True,
    )
    assert make_config("pick_and_place", {}) == dataclasses.replace(
        object_tasks, grasp_start_fraction=0.5
    )
    reach = make_config("reach", {})
    assert max(reach.hidden_sizes) <= 64
    assert reach.n_cycles < DDPGHERConfig().n_cycles
    assert default_presets_path().is_file()


def test_overrides_are_coerced() -> None:
    config = make_config(
        "her_paper",
        {
            "hidden_sizes": [8, "16"],
            "buffer_size": 1e5,
            "actor_lr": "3e-4",
            "n_epochs": "7",
            "clip_return": "false",
            "success_target": None,
        },
    )
    assert config.hidden_sizes == (8, 16)
    assert config.buffer_size == 100_000 and isinstance(config.buffer_size, int)
    assert config.actor_lr == pytest.approx(3e-4)
    assert config.n_epochs == 7
    assert config.clip_return is False
    assert config.success_target is None


def test_unknown_preset_names_it_and_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="nope.*her_paper"):
        make_config("nope", {})


def test_unknown_key_names_it_and_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="learning_rate.*actor_lr"):
        make_config("reach", {"learning_rate": 0.1})


@pytest.mark.parametrize(
    "overrides",
    [{"n_epochs": 2.5}, {"batch_size": True}, {"hidden_sizes": "a,b"}, {"gamma": "high"}],
)
def test_wrong_types_are_rejected(overrides: dict[str, Any]) -> None:
    with pytest.raises(ValueError, match=next(iter(overrides))):
        make_config("her_paper", overrides)


@pytest.mark.parametrize(
    "field, value",
    [
        ("actor_lr", 0.0),
        ("critic_lr", -1e-3),
        ("polyak", 1.5),
        ("gamma", 1.0),
        ("gamma", 0.0),
        ("random_eps", -0.1),
        ("random_eps", 1.1),
        ("batch_size", 0),
        ("hidden_sizes", ()),
        ("hidden_sizes", (64, 0)),
        ("replay_strategy", "final"),
        ("success_target", 0.0),
        ("success_target", 1.5),
        ("n_workers", 0),
    ],
)
def test_validation_rejects_out_of_range(field: str, value: Any) -> None:
    with pytest.raises(ValueError, match=field):
        validate(dataclasses.replace(DDPGHERConfig(), **{field: value}))


def test_every_field_is_described_and_every_number_bounded() -> None:
    hints = typing.get_type_hints(DDPGHERConfig)
    for field in dataclasses.fields(DDPGHERConfig):
        description = FIELD_DESCRIPTIONS[field.name]
        assert description and "``" not in description and ":meth:" not in description
        numeric = hints[field.name] in (int, float, float | None)
        assert (field.name in FIELD_BOUNDS) == numeric, field.name
    assert FIELD_DESCRIPTIONS["max_u"] == "Action bound; the actor outputs max_u * tanh(.)."
    assert FIELD_DESCRIPTIONS["n_rollouts_per_cycle"].endswith(
        "0 trains offline, from a buffer prefilled from bags (Trainer.prefill)."
    )


def test_bounds_state_and_check_the_range() -> None:
    gamma, batch, polyak = FIELD_BOUNDS["gamma"], FIELD_BOUNDS["batch_size"], FIELD_BOUNDS["polyak"]
    assert (str(gamma), str(batch), str(polyak)) == ("in (0, 1)", "> 0", "in [0, 1]")
    assert 0.5 in gamma and 0.0 not in gamma and 1.0 not in gamma and 1.0 in polyak
    assert float("nan") not in polyak and float("inf") not in FIELD_BOUNDS["noise_eps"]
    # As closed ranges (a ROS parameter range): exact for integers, the closure for floats.
    assert batch.closed(integer=True) == (1, None) and batch.is_closed(integer=True)
    assert gamma.closed(integer=False) == (0.0, 1.0) and not gamma.is_closed(integer=False)
    assert polyak.is_closed(integer=False)
    with pytest.raises(ValueError, match="success_target must be in \\(0, 1\\], got 1.5"):
        validate(dataclasses.replace(DDPGHERConfig(), success_target=1.5))
    validate(dataclasses.replace(DDPGHERConfig(), success_target=None))


def test_load_presets_from_explicit_path(tmp_path: Path) -> None:
    path = tmp_path / "presets.yaml"
    path.write_text("tiny:\n  n_epochs: 3\n")
    config = make_config("tiny", {"seed": 4}, presets_path=path)
    assert config == DDPGHERConfig(n_epochs=3, seed=4)


# --- normaliser ---------------------------------------------------------------------------


def test_normalizer_matches_numpy_over_several_updates() -> None:
    rng = np.random.default_rng(1)
    norm = RunningNormalizer(3, eps=1e-2, clip_range=5.0)
    seen = []
    for _ in range(4):
        x = rng.normal([1.0, -2.0, 0.5], [0.5, 3.0, 2.0], size=(50, 3))
        norm.update(x)
        seen.append(x)
        data = np.concatenate(seen)
        np.testing.assert_allclose(norm.mean, data.mean(axis=0), rtol=1e-10)
        np.testing.assert_allclose(norm.std, data.std(axis=0), rtol=1e-8)
    probe = rng.normal(size=(10, 3))
    expected = np.clip((probe - data.mean(axis=0)) / data.std(axis=0), -5.0, 5.0)
    np.testing.assert_allclose(norm.normalize(probe), expected, rtol=1e-8)
    from_torch = norm.normalize(torch.as_tensor(probe, dtype=torch.float32))
    np.testing.assert_allclose(from_torch.numpy(), expected, rtol=1e-5, atol=1e-5)


def test_normalizer_clips_and_floors_std() -> None:
    norm = RunningNormalizer(2, eps=1e-2, clip_range=5.0)
    np.testing.assert_array_equal(norm.normalize(np.array([[3.0, -4.0]])), [[3.0, -4.0]])
    norm.update(np.array([[1.0, 0.0], [1.0, 2.0]]))
    np.testing.assert_allclose(norm.std, [1e-2, 1.0])
    out = norm.normalize(np.array([[1.5, 100.0], [0.5, -100.0]]))
    np.testing.assert_allclose(out, [[5.0, 5.0], [-5.0, -5.0]])


def test_normalizer_state_round_trip() -> None:
    norm = RunningNormalizer(2)
    norm.update(np.random.default_rng(2).normal(size=(20, 2)))
    stream = io.BytesIO()
    torch.save(norm.state_dict(), stream)
    stream.seek(0)
    restored = RunningNormalizer(2)
    restored.load_state_dict(torch.load(stream, weights_only=True))
    assert restored.count == 20
    np.testing.assert_array_equal(restored.mean, norm.mean)
    np.testing.assert_array_equal(restored.std, norm.std)


# --- HER buffer ---------------------------------------------------------------------------


def line_episode(horizon: int, offset: float = 0.0) -> EpisodeBatch:
    """One episode whose achieved goal at index k is (k + offset, 0), goal (-1, -1)."""
    index = np.arange(horizon + 1, dtype=np.float32) + offset
    ag = np.stack([index, np.zeros_like(index)], axis=-1)
    return EpisodeBatch(
        obs=np.stack([index, 10.0 + index], axis=-1)[None],
        ag=ag[None],
        g=np.full((1, horizon, 2), -1.0, dtype=np.float32),
        actions=np.arange(horizon, dtype=np.float32).reshape(1, horizon, 1),
    )


def exact_reward(achieved: np.ndarray, desired: np.ndarray, info: dict[str, Any]) -> np.ndarray:
    return -(np.abs(achieved - desired).sum(axis=-1) > 1e-6).astype(np.float32)


def make_buffer(horizon: int, future_p: float, buffer_size: int = 100) -> HerReplayBuffer:
    return HerReplayBuffer(2, 2, 1, horizon, buffer_size, exact_reward, future_p)


def test_her_relabels_with_future_achieved_goals() -> None:
    horizon = 4
    buffer = make_buffer(horizon, future_p=1.0)
    buffer.store_episodes(line_episode(horizon))
    batch = buffer.sample(2000, np.random.default_rng(3))
    t = batch.obs[:, 0].astype(int)
    np.testing.assert_array_equal(batch.ag[:, 0], t)
    np.testing.assert_array_equal(batch.next_ag[:, 0], t + 1)
    np.testing.assert_array_equal(batch.next_obs[:, 0], t + 1)
    np.testing.assert_array_equal(batch.actions[:, 0], t)
    future = batch.g[:, 0].astype(int)
    assert np.all(batch.g[:, 1] == 0.0)
    assert np.all((future >= t + 1) & (future <= horizon))
    # Only the goal reached by the action itself (f = t + 1) gives reward 0.
    np.testing.assert_array_equal(batch.rewards, np.where(future == t + 1, 0.0, -1.0))
    np.testing.assert_array_equal(batch.rewards, exact_reward(batch.next_ag, batch.g, {}))


def test_her_relabels_the_goal_term_and_carries_the_damage_term() -> None:
    # Damaged from action 2 on: relabelled rewards keep the damage penalty of their own step.
    horizon = 4
    reward_fn = rewards.make_reward_fn("sparse", 0.5, damage_penalty=1.0)
    buffer = HerReplayBuffer(2, 2, 1, horizon, 100, reward_fn, future_p=1.0)
    episode = line_episode(horizon)._replace(damaged=np.array([[False, False, True, True]]))
    buffer.store_episodes(episode)
    batch = buffer.sample(2000, np.random.default_rng(5))
    t = batch.obs[:, 0].astype(int)
    goal_term = np.where(batch.g[:, 0].astype(int) == t + 1, 0.0, -1.0)
    np.testing.assert_array_equal(batch.rewards, goal_term - (t >= 2))
    # t = 3's only future goal is its own next one: reached, but damaged.
    assert set(t[batch.rewards == -2.0]) == {2} and set(batch.rewards[t == 3]) == {-1.0}
    assert 0.0 in batch.rewards
    # The flags survive a checkpoint; a buffer saved before soft objects loads as undamaged.
    restored = HerReplayBuffer(2, 2, 1, horizon, 100, reward_fn, future_p=1.0)
    restored.load_state_dict(buffer.state_dict())
    saved, loaded = (b.sample(64, np.random.default_rng(6)) for b in (buffer, restored))
    np.testing.assert_array_equal(saved.rewards, loaded.rewards)
    old = {k: v for k, v in buffer.state_dict().items() if k != "damaged"}
    restored.load_state_dict(old)
    assert restored.sample(200, np.random.default_rng(7)).rewards.min() == -1.0


def test_episode_batches_concatenate_and_select_with_their_damage_flags() -> None:
    plain = line_episode(3)
    soft = line_episode(3, offset=1.0)._replace(damaged=np.array([[False, True, True]]))
    both = concatenate_episodes([plain, soft])
    assert both.n_episodes == 2
    np.testing.assert_array_equal(both.damaged, [[False, False, False], [False, True, True]])
    assert concatenate_episodes([plain, plain]).damaged is None
    np.testing.assert_array_equal(both.select(slice(1, 2)).obs, soft.obs)
    assert both.select(np.array([1])).damaged.tolist() == [[False, True, True]]


def test_her_future_index_covers_exactly_t_plus_1_to_T() -> None:
    horizon = 5
    buffer = make_buffer(horizon, future_p=1.0)
    buffer.store_episodes(line_episode(horizon))
    batch = buffer.sample(20_000, np.random.default_rng(4))
    t = batch.obs[:, 0].astype(int)
    future = batch.g[:, 0].astype(int)
    assert set(np.unique(t)) == set(range(horizon))
    for step in range(horizon):
        chosen = future[t == step]
        assert set(np.unique(chosen)) == set(range(step + 1, horizon + 1))
        counts = np.bincount(chosen - step - 1)
        # Uniform over the horizon - step candidates.
        assert counts.min() > 0.8 * counts.mean()


def test_her_without_relabelling_keeps_goals() -> None:
    buffer = make_buffer(4, future_p=0.0)
    buffer.store_episodes(line_episode(4))
    batch = buffer.sample(500, np.random.default_rng(5))
    np.testing.assert_array_equal(batch.g, -1.0)
    np.testing.assert_array_equal(batch.rewards, -1.0)


def test_n_step_transitions_sum_discounted_rewards_to_the_relabelled_goal() -> None:
    horizon, gamma, n = 6, 0.9, 3
    one_step = HerReplayBuffer(2, 2, 1, horizon, 100, exact_reward, 1.0, gamma=gamma)
    buffer = HerReplayBuffer(2, 2, 1, horizon, 100, exact_reward, 1.0, gamma=gamma, n_step=n)
    for each in (one_step, buffer):
        each.store_episodes(line_episode(horizon))
    batch = buffer.sample(5000, np.random.default_rng(11))
    t = batch.obs[:, 0].astype(int)
    future = batch.g[:, 0].astype(int)
    steps = np.minimum(n, horizon - t)  # cut at the episode's end
    assert set(np.unique(steps)) == {1, 2, 3}
    np.testing.assert_array_equal(batch.next_obs[:, 0], t + steps)
    np.testing.assert_array_equal(batch.next_ag[:, 0], t + steps)
    np.testing.assert_allclose(batch.discounts, gamma**steps, rtol=1e-6)
    # The goal ag[f] is reached after step f - 1 only: reward 0 there, -1 at the other steps.
    expected = np.zeros(len(t))
    for i in range(n):
        reached = future == t + i + 1
        expected += np.where(i < steps, gamma**i * np.where(reached, 0.0, -1.0), 0.0)
    np.testing.assert_allclose(batch.rewards, expected, rtol=1e-6)
    # One step draws exactly what it did before n-step returns, with gamma as the discount.
    single = one_step.sample(500, np.random.default_rng(12))
    again = make_buffer(horizon, 1.0)
    again.store_episodes(line_episode(horizon))
    before = again.sample(500, np.random.default_rng(12))
    for field in ("obs", "g", "rewards", "next_obs", "next_ag"):
        np.testing.assert_array_equal(getattr(single, field), getattr(before, field))
    np.testing.assert_allclose(single.discounts, gamma)
    with pytest.raises(ValueError, match="n_step"):
        HerReplayBuffer(2, 2, 1, horizon, 100, exact_reward, 1.0, n_step=0)


def test_her_relabels_the_expected_fraction() -> None:
    buffer = make_buffer(4, future_p=0.8)
    buffer.store_episodes(line_episode(4))
    batch = buffer.sample(20_000, np.random.default_rng(6))
    assert np.mean(batch.g[:, 0] != -1.0) == pytest.approx(0.8, abs=0.02)


def test_buffer_ring_overwrites_oldest_and_round_trips() -> None:
    horizon = 3
    buffer = make_buffer(horizon, future_p=0.0, buffer_size=2 * horizon + 1)
    assert buffer.capacity == 2
    for offset in (0.0, 100.0, 200.0):
        buffer.store_episodes(line_episode(horizon, offset))
    assert buffer.n_episodes == 2 and buffer.n_transitions == 6
    starts = set(np.unique(buffer.sample(200, np.random.default_rng(7)).ag[:, 0] // 100))
    assert starts == {1.0, 2.0}
    state = buffer.state_dict()
    np.testing.assert_array_equal(state["ag"][:, 0, 0], [100.0, 200.0])
    restored = make_buffer(horizon, future_p=0.0, buffer_size=10 * horizon)
    restored.load_state_dict(state)
    assert restored.n_episodes == 2
    restored.store_episodes(line_episode(horizon, 300.0))
    np.testing.assert_array_equal(restored.state_dict()["ag"][:, 0, 0], [100.0, 200.0, 300.0])


def test_buffer_round_trip_keeps_the_slots_and_the_write_position() -> None:
    horizon = 3
    buffer = make_buffer(horizon, future_p=0.5, buffer_size=3 * horizon)
    for offset in range(5):  # 5 episodes into 3 slots: wrapped, writing to slot 2 next
        buffer.store_episodes(line_episode(horizon, 100.0 * offset))
    state = buffer.state_dict()
    assert int(state["next_slot"]) == 2 and int(state["n_episodes"]) == 3
    restored = make_buffer(horizon, future_p=0.5, buffer_size=3 * horizon)
    restored.load_state_dict(state)
    for copy in (buffer, restored):
        copy.store_episodes(line_episode(horizon, 500.0))
    for original, loaded in zip(
        buffer.sample(100, np.random.default_rng(8)),
        restored.sample(100, np.random.default_rng(8)),
        strict=True,
    ):
        np.testing.assert_array_equal(original, loaded)
    np.testing.assert_array_equal(restored.state_dict()["ag"][:, 0, 0], [300.0, 400.0, 500.0])
    # Saved by an older version, without the write position: a buffer that is not full still
    # loads (its write position follows from its size); a full one cannot be put back exactly.
    partial = make_buffer(horizon, future_p=0.5, buffer_size=10 * horizon)
    partial.load_state_dict({k: v for k, v in state.items() if k != "next_slot"})
    assert partial.n_episodes == 3
    with pytest.raises(ValueError, match="no write position"):
        restored.load_state_dict({k: v for k, v in state.items() if k != "next_slot"})


def moving_episode(horizon: int, offset: float, step: float) -> EpisodeBatch:
    """An episode whose achieved goal starts at ``(offset, 0)`` and moves ``step`` m a step
    along y.
    """
    episode = line_episode(horizon, offset)
    ag = episode.ag.copy()
    ag[0, :, 0] = offset
    ag[0, :, 1] = step * np.arange(horizon + 1)
    return episode._replace(ag=ag)


def test_episode_movement_sums_each_steps_move_clipped() -> None:
    ag = np.zeros((3, 5, 2))
    ag[1, :, 0] = 0.01 * np.arange(5)  # 4 steps of 1 cm
    ag[2, 2:, 1] = 3.0  # one jump of 3 m: a glitch counts MAX_STEP_MOVEMENT
    np.testing.assert_allclose(episode_movement(ag), [0.0, 0.04, MAX_STEP_MOVEMENT])


def test_movement_priority_draws_episodes_by_how_far_their_goal_moved() -> None:
    horizon, n = 4, 40_000
    steps = (0.0, 0.01, 0.03, 1.0)  # moves of 0, 0.04, 0.12 and (clipped) 0.2 m
    moved = np.array([0.0, 0.04, 0.12, 4 * MAX_STEP_MOVEMENT])
    shares = {}
    for priority in (0.0, 0.5, 1.0):
        buffer = HerReplayBuffer(2, 2, 1, horizon, 100, exact_reward, 0.0, priority)
        for index, step in enumerate(steps):
            buffer.store_episodes(moving_episode(horizon, 100.0 * index, step))
        drawn = (buffer.sample(n, np.random.default_rng(9)).ag[:, 0] // 100).astype(int)
        shares[priority] = np.bincount(drawn, minlength=4) / n
        # The movements come back from the saved episodes: a restored buffer draws the same.
        restored = HerReplayBuffer(2, 2, 1, horizon, 100, exact_reward, 0.0, priority)
        restored.load_state_dict(buffer.state_dict())
        np.testing.assert_array_equal(
            restored.sample(64, np.random.default_rng(10)).ag,
            buffer.sample(64, np.random.default_rng(10)).ag,
        )
    by_movement = moved / moved.sum()
    np.testing.assert_allclose(shares[0.0], 0.25, atol=0.01)
    np.testing.assert_allclose(shares[1.0], by_movement, atol=0.01)
    assert shares[1.0][0] == 0.0  # an episode whose goal never moved, never by movement
    np.testing.assert_allclose(shares[0.5], 0.5 * 0.25 + 0.5 * by_movement, atol=0.01)
    # Nothing moved yet: uniform.
    still = HerReplayBuffer(2, 2, 1, horizon, 100, exact_reward, 0.0, 1.0)
    for index in range(4):
        still.store_episodes(moving_episode(horizon, 100.0 * index, 0.0))
    drawn = (still.sample(n, np.random.default_rng(11)).ag[:, 0] // 100).astype(int)
    np.testing.assert_allclose(np.bincount(drawn, minlength=4) / n, 0.25, atol=0.01)
    with pytest.raises(ValueError, match="movement_priority must be in"):
        HerReplayBuffer(2, 2, 1, horizon, 100, exact_reward, 0.0, 1.5)


def test_sample_for_normalizer_draws_relabelled_goals_from_given_episodes() -> None:
    horizon = 4
    buffer = make_buffer(horizon, future_p=1.0)
    episodes = line_episode(horizon, 50.0)
    obs, goals = buffer.sample_for_normalizer(episodes, np.random.default_rng(8))
    assert obs.shape == (horizon, 2) and goals.shape == (horizon, 2)
    assert np.all(goals[:, 0] >= obs[:, 0] + 1) and np.all(goals[:, 0] <= 50.0 + horizon)
    assert buffer.n_episodes == 0


# --- agent --------------------------------------------------------------------------------


def random_batch(rng: np.random.Generator, size: int = 32) -> TransitionBatch:
    return TransitionBatch(
        obs=rng.normal(size=(size, 2)).astype(np.float32),
        ag=rng.normal(size=(size, 2)).astype(np.float32),
        g=rng.normal(size=(size, 2)).astype(np.float32),
        actions=rng.uniform(-1, 1, size=(size, 2)).astype(np.float32),
        rewards=-(rng.random(size) < 0.5).astype(np.float32),
        next_obs=rng.normal(size=(size, 2)).astype(np.float32),
        next_ag=rng.normal(size=(size, 2)).astype(np.float32),
        discounts=np.full(size, 0.98, dtype=np.float32),
    )


def make_agent(**overrides: Any) -> DDPGAgent:
    torch.manual_seed(0)
    return DDPGAgent(2, 2, 2, small_config(**overrides))


@pytest.mark.parametrize("bias", [1e6, -1e6])
def test_td_target_is_clipped_to_return_range(bias: float) -> None:
    agent = make_agent()
    with torch.no_grad():
        agent.critic_target.net[-1].bias.fill_(bias)
    batch = random_batch(np.random.default_rng(9))
    target = agent.td_target(agent.inputs(batch.next_obs, batch.g), torch.as_tensor(batch.rewards))
    bound = 1.0 / (1.0 - agent.config.gamma)
    assert torch.all(target >= -bound - 1e-6) and torch.all(target <= 0.0)
    assert torch.allclose(target, torch.full_like(target, 0.0 if bias > 0 else -bound))


def test_n_step_target_bootstraps_with_the_transitions_discounts() -> None:
    agent = make_agent(n_step=3)
    batch = random_batch(np.random.default_rng(10))
    next_inputs = agent.inputs(batch.next_obs, batch.g)
    rewards = torch.as_tensor(batch.rewards)
    discounts = torch.as_tensor(np.linspace(0.5, 0.98, len(batch.rewards)), dtype=torch.float32)
    with torch.no_grad():
        next_q = agent.critic_target(next_inputs, agent.actor_target(next_inputs))
    bound = 1.0 / (1.0 - agent.config.gamma)
    expected = torch.clamp(rewards + discounts * next_q, -bound, 0.0)
    torch.testing.assert_close(agent.td_target(next_inputs, rewards, discounts), expected)
    # Without discounts it is the one-step target.
    torch.testing.assert_close(
        agent.td_target(next_inputs, rewards),
        torch.clamp(rewards + agent.config.gamma * next_q, -bound, 0.0),
    )


def test_actor_output_is_bounded_by_max_u() -> None:
    agent = make_agent(max_u=0.5)
    with torch.no_grad():
        agent.actor.net[-1].weight.mul_(1000.0)
    obs = np.random.default_rng(10).normal(scale=100.0, size=(256, 2))
    actions = agent.act(obs, obs, deterministic=True, rng=np.random.default_rng(0))
    assert np.all(np.abs(actions) <= 0.5) and np.abs(actions).max() > 0.49
    noisy = agent.act(obs, obs, deterministic=False, rng=np.random.default_rng(0))
    assert np.all(np.abs(noisy) <= 0.5)


def test_random_eps_one_gives_uniform_actions() -> None:
    agent = make_agent(random_eps=1.0, max_u=2.0)
    obs = np.zeros((20_000, 2))
    actions = agent.act(obs, obs, deterministic=False, rng=np.random.default_rng(11))
    policy = agent.act(obs[:1], obs[:1], deterministic=True, rng=np.random.default_rng(0))
    assert np.all(np.abs(actions) <= 2.0)
    assert not np.any(np.all(actions == policy, axis=1))
    for dim in range(2):
        histogram, _ = np.histogram(actions[:, dim], bins=8, range=(-2.0, 2.0))
        assert histogram.min() > 0.9 * histogram.mean()
    assert actions.std(axis=0) == pytest.approx([4.0 / np.sqrt(12.0)] * 2, rel=0.03)


def test_deterministic_actions_have_no_noise() -> None:
    agent = make_agent(random_eps=1.0, noise_eps=1.0)
    obs = np.random.default_rng(12).normal(size=(16, 2))
    first = agent.act(obs, obs, deterministic=True, rng=np.random.default_rng(1))
    second = agent.act(obs, obs, deterministic=True, rng=np.random.default_rng(2))
    np.testing.assert_array_equal(first, second)
    with torch.no_grad():
        expected = agent.actor(agent.inputs(obs, obs)).numpy()
    np.testing.assert_array_equal(first, expected)


def test_gaussian_noise_scale() -> None:
    agent = make_agent(random_eps=0.0, noise_eps=0.1)
    obs = np.zeros((20_000, 2))
    mean_action = agent.act(obs[:1], obs[:1], deterministic=True, rng=np.random.default_rng(0))
    noisy = agent.act(obs, obs, deterministic=False, rng=np.random.default_rng(13))
    assert (noisy - mean_action).std(axis=0) == pytest.approx([0.1, 0.1], rel=0.05)


def test_correlated_noise_keeps_its_scale_and_follows_its_state() -> None:
    obs = np.zeros((4_000, 2))
    plain = make_agent(random_eps=0.0, noise_eps=0.1)
    mean_action = plain.act(obs[:1], obs[:1], deterministic=True, rng=np.random.default_rng(0))
    # Correlation 0 draws exactly what independent noise draws, with or without a state.
    white = plain.act(obs, obs, deterministic=False, rng=np.random.default_rng(5))
    stateful = plain.act(
        obs, obs, deterministic=False, rng=np.random.default_rng(5), noise=np.zeros((4_000, 2))
    )
    np.testing.assert_array_equal(white, stateful)
    agent = make_agent(random_eps=0.0, noise_eps=0.1, noise_correlation=0.9)
    rng, state = np.random.default_rng(6), np.zeros((4_000, 2))
    steps = [agent.act(obs, obs, False, rng, noise=state) - mean_action for _ in range(60)]
    noise = np.stack(steps)  # (steps, rows, dims)
    settled = noise[30:]  # the state starts at 0; 30 steps of 0.9 leave 4 % of that start
    assert settled.std() == pytest.approx(0.1, rel=0.05)
    lag_one = np.mean(settled[1:] * settled[:-1]) / settled.var()
    assert lag_one == pytest.approx(0.9, abs=0.02)
    np.testing.assert_allclose(state * 0.1, noise[-1], atol=1e-6)  # the state is the last draw


def snapshot(module: torch.nn.Module) -> list[torch.Tensor]:
    return [param.detach().clone() for param in module.parameters()]


def changed(before: list[torch.Tensor], module: torch.nn.Module) -> list[bool]:
    return [not torch.equal(old, new) for old, new in zip(before, snapshot(module), strict=True)]


def test_soft_update_follows_polyak() -> None:
    agent = make_agent(polyak=0.9)
    for _ in range(3):
        agent.update(random_batch(np.random.default_rng(14)))
    pairs = [(agent.critic, agent.critic_target), (agent.actor, agent.actor_target)]
    before = [(snapshot(main), snapshot(target)) for main, target in pairs]
    agent.soft_update_targets()
    for (_, target), (main_old, target_old) in zip(pairs, before, strict=True):
        for new, old, source in zip(snapshot(target), target_old, main_old, strict=True):
            torch.testing.assert_close(new, 0.9 * old + 0.1 * source)


def test_update_reports_losses_and_changes_both_nets() -> None:
    agent = make_agent()
    actor_before, critic_before = snapshot(agent.actor), snapshot(agent.critic)
    target_before = snapshot(agent.critic_target)
    stats = agent.update(random_batch(np.random.default_rng(15)))
    assert set(stats) == {"critic_loss", "actor_loss", "mean_q"}
    assert all(np.isfinite(value) for value in stats.values())
    assert any(changed(actor_before, agent.actor))
    assert any(changed(critic_before, agent.critic))
    assert not any(changed(target_before, agent.critic_target))


def test_twin_critics_bootstrap_from_the_smaller_target_and_both_learn() -> None:
    agent = make_agent(twin_critics=True)
    batch = random_batch(np.random.default_rng(16))
    next_inputs = agent.inputs(batch.next_obs, batch.g)
    rewards = torch.as_tensor(batch.rewards)
    with torch.no_grad():
        agent.critic_target.net[-1].bias.fill_(-3.0)
        agent.critic_target.twin[-1].bias.fill_(-8.0)
        next_actions = agent.actor_target(next_inputs)
        first, second = agent.critic_target.values(next_inputs, next_actions)
    assert not torch.equal(first, second)  # independently initialised
    bound = 1.0 / (1.0 - agent.config.gamma)
    expected = torch.clamp(rewards + agent.config.gamma * torch.minimum(first, second), -bound, 0)
    torch.testing.assert_close(agent.td_target(next_inputs, rewards), expected)
    # The plain critic's target ignores a twin's absence: it is the first critic's value.
    torch.testing.assert_close(agent.critic_target(next_inputs, next_actions), first)
    net_before, twin_before = snapshot(agent.critic.net), snapshot(agent.critic.twin)
    agent.update(batch)
    assert any(changed(net_before, agent.critic.net))
    assert any(changed(twin_before, agent.critic.twin))
    # Both critics and their targets travel with a checkpoint.
    restored = make_agent(twin_critics=True)
    restored.load_state_dict(agent.state_dict())
    for mine, theirs in (
        (restored.critic, agent.critic),
        (restored.critic_target, agent.critic_target),
    ):
        for a, b in zip(snapshot(mine), snapshot(theirs), strict=True):
            torch.testing.assert_close(a, b)
    assert make_agent().critic.twin is None


def test_averaged_policy_tests_with_the_target_actor_and_explores_with_the_actor() -> None:
    rng = np.random.default_rng(17)
    obs, goals = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    quiet = {"noise_eps": 0.0, "random_eps": 0.0}  # exploration then returns the bare policy
    for averaged in (False, True):
        agent = make_agent(averaged_policy=averaged, **quiet)
        agent.update(random_batch(np.random.default_rng(18)))  # the actor moves, its target not
        inputs = agent.inputs(obs, goals)
        with torch.no_grad():
            latest = agent.actor(inputs).numpy()
            target = agent.actor_target(inputs).numpy()
        assert not np.allclose(latest, target)
        tested = agent.act(obs, goals, deterministic=True, rng=rng)
        np.testing.assert_allclose(tested, target if averaged else latest)
        np.testing.assert_allclose(agent.act(obs, goals, deterministic=False, rng=rng), latest)
        assert agent.test_policy() is (agent.actor_target if averaged else agent.actor)


def test_actor_step_computes_no_critic_weight_gradients_and_the_same_update() -> None:
    # The actor step freezes the critic's weights: the update must be what it was when autograd
    # also computed (and then discarded) their gradients there, bit for bit.
    from contextlib import nullcontext
    from unittest import mock

    from grasp_learner import ddpg

    frozen, unfrozen = make_agent(), make_agent()
    seen: list[bool] = []
    original = ddpg.frozen_parameters

    def spying(module: torch.nn.Module):
        manager = original(module)

        class Spy:
            def __enter__(self):
                manager.__enter__()
                seen.append(any(param.requires_grad for param in module.parameters()))

            def __exit__(self, *exc):
                return manager.__exit__(*exc)

        return Spy()

    rng = np.random.default_rng(21)
    for _ in range(4):
        batch = random_batch(rng)
        with mock.patch.object(ddpg, "frozen_parameters", spying):
            frozen.update(batch)
        with mock.patch.object(ddpg, "frozen_parameters", lambda _: nullcontext()):
            unfrozen.update(batch)
    assert seen == [False] * 4
    assert all(param.requires_grad for param in frozen.critic.parameters())
    for name in ("actor", "critic"):
        for mine, theirs in zip(
            getattr(frozen, name).parameters(), getattr(unfrozen, name).parameters(), strict=True
        ):
            assert torch.equal(mine, theirs), name


def test_actor_update_interval_delays_the_actor_step() -> None:
    agent = make_agent(actor_update_interval=2)
    rng = np.random.default_rng(22)
    steps = []
    for _ in range(4):
        actor_before, critic_before = snapshot(agent.actor), snapshot(agent.critic)
        stats = agent.update(random_batch(rng))
        assert any(changed(critic_before, agent.critic))
        steps.append(any(changed(actor_before, agent.actor)))
        assert ("actor_loss" in stats) == steps[-1]
    assert steps == [True, False, True, False]
    # The count is part of the agent's state, so a resumed run keeps the phase.
    restored = make_agent(actor_update_interval=2)
    restored.load_state_dict(agent.state_dict())
    assert "actor_loss" in restored.update(random_batch(rng))


def test_layer_norm_normalises_every_hidden_layer_of_both_networks() -> None:
    agent = make_agent(layer_norm=True)
    for net in (agent.actor.net, agent.critic.net, agent.critic_target.net):
        norms = [layer for layer in net if isinstance(layer, torch.nn.LayerNorm)]
        assert [norm.normalized_shape for norm in norms] == [(32,), (32,)]
    plain = make_agent()
    assert not any(isinstance(layer, torch.nn.LayerNorm) for layer in plain.actor.net)
    stats = agent.update(random_batch(np.random.default_rng(23)))
    assert all(np.isfinite(value) for value in stats.values())
    restored = make_agent(layer_norm=True)
    restored.load_state_dict(agent.state_dict())
    obs = np.random.default_rng(24).normal(size=(4, 2))
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(agent.act(obs, obs, True, rng), restored.act(obs, obs, True, rng))


def test_device_is_checked_where_the_agent_is_built() -> None:
    with pytest.raises(ValueError, match="device must be cpu, cuda or cuda:N"):
        make_config("reach", {"device": "gpu"})
    assert make_agent(device="cpu").actor.net[0].weight.device.type == "cpu"
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="no CUDA GPU is available.*use device 'cpu'"):
            make_agent(device="cuda")


def test_agent_state_round_trip_reproduces_actions() -> None:
    rng = np.random.default_rng(16)
    agent = make_agent()
    agent.update_normalizers(rng.normal(3.0, 2.0, size=(100, 2)), rng.normal(size=(100, 2)))
    for _ in range(5):
        agent.update(random_batch(rng))
    agent.soft_update_targets()
    stream = io.BytesIO()
    torch.save(agent.state_dict(), stream)
    stream.seek(0)
    torch.manual_seed(123)
    restored = DDPGAgent(2, 2, 2, agent.config)
    restored.load_state_dict(torch.load(stream, weights_only=True))
    obs = rng.normal(size=(8, 2))
    for deterministic in (True, False):
        np.testing.assert_array_equal(
            agent.act(obs, obs, deterministic, np.random.default_rng(1)),
            restored.act(obs, obs, deterministic, np.random.default_rng(1)),
        )
    batch = random_batch(rng)
    assert agent.update(batch) == restored.update(batch)


# --- trainer ------------------------------------------------------------------------------


def success_rate_of_random_policy(n_episodes: int = 200) -> float:
    env = PointGoalEnv()
    rng = np.random.default_rng(17)
    successes = []
    for seed in range(n_episodes):
        env.reset(seed=seed)
        for _ in range(env.spec.max_episode_steps):
            _, _, _, _, info = env.step(rng.uniform(-1.0, 1.0, 2))
        successes.append(info["is_success"])
    return float(np.mean(successes))


@pytest.mark.parametrize("overlap_updates", [False, True])
def test_trainer_learns_point_reaching(overlap_updates: bool) -> None:
    assert success_rate_of_random_policy() < 0.1
    config = make_config(
        "reach",
        {
            "n_epochs": 20,
            "n_test_rollouts": 20,
            "success_target": 0.9,
            "buffer_size": 100_000,
            "seed": 1,
            "overlap_updates": overlap_updates,
        },
    )
    records: list[dict[str, Any]] = []
    trainer = Trainer(InProcessVecEnv(PointGoalEnv, 1), config, sparse_reward, log=records.append)
    history = trainer.run()
    assert history == records
    assert history[-1]["test_success_rate"] >= 0.9
    expected_keys = {
        "epoch",
        "test_success_rate",
        "train_success_rate",
        "mean_q",
        "critic_loss",
        "actor_loss",
        "env_steps",
        "wall_time",
        "env_steps_per_s",
        "updates",
    }
    assert set(history[-1]) == expected_keys
    epochs = len(history)
    # overlapped: the first cycle has no episodes to update on yet
    updating_cycles = epochs * config.n_cycles - overlap_updates
    assert history[-1]["updates"] == updating_cycles * config.n_batches
    steps_per_epoch = config.n_cycles * config.n_rollouts_per_cycle * PointSpec.max_episode_steps
    assert history[-1]["env_steps"] == epochs * steps_per_epoch
    assert -1.0 / (1.0 - config.gamma) <= history[-1]["mean_q"] <= 0.0


class RecordingAgentCalls:
    """Wraps ``DDPGAgent.act`` and records the batch shape of each call."""

    def __init__(self, act: Any) -> None:
        self._act = act
        self.shapes: list[tuple[tuple[int, ...], tuple[int, ...]]] = []

    def __call__(self, obs: np.ndarray, goals: np.ndarray, **kwargs: Any) -> np.ndarray:
        self.shapes.append((obs.shape, goals.shape))
        return self._act(obs, goals, **kwargs)


def test_trainer_batches_all_envs_in_one_policy_call() -> None:
    config = small_config(
        n_workers=3,
        n_epochs=1,
        n_cycles=2,
        n_rollouts_per_cycle=2,
        n_batches=1,
        n_test_rollouts=4,
    )
    trainer = Trainer(InProcessVecEnv(PointGoalEnv, 3), config, sparse_reward)
    recorder = RecordingAgentCalls(trainer.agent.act)
    trainer.agent.act = recorder  # type: ignore[method-assign]
    stored: list[int] = []
    store = trainer.buffer.store_episodes
    trainer.buffer.store_episodes = lambda batch: (  # type: ignore[method-assign]
        stored.append(batch.obs.shape[0]),
        store(batch),
    )
    history = trainer.run()
    horizon = PointSpec.max_episode_steps
    train_calls = config.n_cycles * config.n_rollouts_per_cycle * horizon
    test_calls = 2 * horizon  # 4 test episodes over 3 envs: 2 batched rollouts
    assert len(recorder.shapes) == train_calls + test_calls
    assert set(recorder.shapes) == {((3, 2), (3, 2))}
    assert stored == [3] * (config.n_cycles * config.n_rollouts_per_cycle)
    assert trainer.buffer.n_episodes == 12
    assert history[0]["env_steps"] == 12 * horizon


class FailingPointEnv(PointGoalEnv):
    """Ends its episode after 3 steps (as after a physics failure) and must not be stepped on."""

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        assert self._t < 3, "stepped after the episode ended"
        obs, reward, terminated, _, info = super().step(action)
        return obs, reward, terminated, self._t == 3, info


def test_in_process_env_holds_a_copy_that_ended_early() -> None:
    env = InProcessVecEnv(FailingPointEnv, 2)
    first = env.reset(seeds=[1, 2])
    for _ in range(3):
        obs, _, _ = env.step(np.ones((2, 2)))
    for _ in range(4):
        held, _, _ = env.step(-np.ones((2, 2)))
        for key in obs:
            np.testing.assert_array_equal(held[key], obs[key])
    again = env.reset(seeds=[1, 2])
    for key in first:
        np.testing.assert_array_equal(again[key], first[key])
    env.step(np.zeros((2, 2)))


def test_trainer_requires_matching_worker_count() -> None:
    with pytest.raises(ValueError, match="n_workers"):
        Trainer(InProcessVecEnv(PointGoalEnv, 2), small_config(), sparse_reward)


@pytest.mark.parametrize("overlap_updates", [False, True])
def test_trainer_is_reproducible_from_seed(overlap_updates: bool) -> None:
    config = small_config(
        n_epochs=2,
        n_cycles=2,
        n_batches=3,
        n_test_rollouts=3,
        seed=5,
        overlap_updates=overlap_updates,
    )

    def run() -> list[dict[str, Any]]:
        history = Trainer(InProcessVecEnv(PointGoalEnv, 1), config, sparse_reward).run()
        return [
            {k: v for k, v in r.items() if k not in ("wall_time", "env_steps_per_s")}
            for r in history
        ]

    assert run() == run()


def test_trainer_stop_after_an_epoch_ends_the_run() -> None:
    config = small_config(n_epochs=5, n_cycles=3, success_target=None)
    records: list[dict[str, Any]] = []

    def log(record: dict[str, Any]) -> None:
        records.append(record)
        trainer.stop()

    trainer = Trainer(InProcessVecEnv(PointGoalEnv, 1), config, sparse_reward, log=log)
    history = trainer.run()
    assert len(history) == 1 and records == history
    assert trainer.env_steps == history[0]["env_steps"]


@pytest.mark.parametrize(("window", "epochs"), [(1, 1), (3, 5)])
def test_success_target_pools_the_last_window_of_epochs(
    window: int, epochs: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Epoch test rates 1.0, 0.6, 1.0, 1.0, 1.0: one epoch's sample meets 0.9 at once; the mean
    # of three (0.87, 0.87, then 1.0) only at the fifth epoch.
    config = small_config(n_epochs=8, n_cycles=1, success_target=0.9, success_window=window)
    trainer = Trainer(InProcessVecEnv(PointGoalEnv, 1), config, sparse_reward)
    rates = iter([1.0, 0.6, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    monkeypatch.setattr(trainer, "_test", lambda: (next(rates), 0.0))
    history = trainer.run()
    assert len(history) == epochs and trainer.target_reached()


def test_success_window_must_be_positive() -> None:
    with pytest.raises(ValueError, match="success_window"):
        validate(dataclasses.replace(DDPGHERConfig(), success_window=0))


def test_trainer_stop_during_a_rollout_returns_without_the_partial_epoch() -> None:
    config = small_config(n_epochs=2, success_target=None)
    env = InProcessVecEnv(PointGoalEnv, 1)
    trainer = Trainer(env, config, sparse_reward)
    steps: list[int] = []
    step = env.step

    def stopping_step(actions: np.ndarray) -> Any:
        steps.append(1)
        if len(steps) == 5:
            trainer.stop()
        return step(actions)

    env.step = stopping_step  # type: ignore[method-assign]
    assert trainer.run() == []
    assert len(steps) == 5 and trainer.buffer.n_episodes == 0 and trainer.updates == 0


def test_overlapped_updates_use_the_episodes_of_earlier_cycles_only() -> None:
    config = small_config(
        n_workers=2, n_epochs=2, n_cycles=3, n_batches=4, n_test_rollouts=2, overlap_updates=True
    )
    trainer = Trainer(InProcessVecEnv(PointGoalEnv, 2), config, sparse_reward)
    events: list[tuple[str, int]] = []
    sample, store = trainer.buffer.sample, trainer.buffer.store_episodes

    def recording_sample(batch_size: int, rng: np.random.Generator) -> TransitionBatch:
        events.append(("sample", trainer.buffer.n_episodes))
        return sample(batch_size, rng)

    def recording_store(batch: EpisodeBatch) -> None:
        store(batch)
        events.append(("store", trainer.buffer.n_episodes))

    trainer.buffer.sample = recording_sample  # type: ignore[method-assign]
    trainer.buffer.store_episodes = recording_store  # type: ignore[method-assign]
    policies: list[Any] = []
    act = trainer.agent.act

    def recording_act(obs: np.ndarray, goals: np.ndarray, **kwargs: Any) -> np.ndarray:
        policies.append(kwargs["actor"])
        return act(obs, goals, **kwargs)

    trainer.agent.act = recording_act  # type: ignore[method-assign]
    history = trainer.run()
    per_cycle = config.n_rollouts_per_cycle * config.n_workers
    expected: list[tuple[str, int]] = []
    for cycle in range(config.n_epochs * config.n_cycles):
        before = cycle * per_cycle
        if cycle > 0:  # the first cycle has nothing to learn from
            expected += [("sample", before)] * config.n_batches
        expected += [("store", before + 2), ("store", before + 4)]
    assert events == expected
    assert history[-1]["updates"] == (config.n_epochs * config.n_cycles - 1) * config.n_batches
    # training rollouts act with the cycle's snapshot, test rollouts with the actor itself
    horizon = PointSpec.max_episode_steps
    train_steps = config.n_cycles * config.n_rollouts_per_cycle * horizon
    first_epoch = policies[:train_steps]
    assert all(policy is not None and policy is not trainer.agent.actor for policy in first_epoch)
    assert policies[train_steps : train_steps + horizon] == [None] * horizon


def test_snapshot_policy_is_a_frozen_copy_of_the_actor() -> None:
    agent = make_agent()
    rng = np.random.default_rng(0)
    obs, goals = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    snapshot = agent.snapshot_policy()
    before = agent.act(obs, goals, deterministic=True, rng=rng)
    agent.update(random_batch(rng))
    np.testing.assert_array_equal(
        agent.act(obs, goals, deterministic=True, rng=rng, actor=snapshot), before
    )
    assert not np.array_equal(agent.act(obs, goals, deterministic=True, rng=rng), before)
    assert agent.snapshot_policy() is snapshot  # refreshed in place
    np.testing.assert_array_equal(
        agent.act(obs, goals, deterministic=True, rng=rng, actor=snapshot),
        agent.act(obs, goals, deterministic=True, rng=rng),
    )


class BrokenStepEnv(PointGoalEnv):
    """Raises on the 25th step of all its copies together (in the second cycle's rollouts)."""

    steps = 0

    def step(self, action: np.ndarray) -> Any:
        BrokenStepEnv.steps += 1
        if BrokenStepEnv.steps == 25:
            raise RuntimeError("environment died")
        return super().step(action)


def test_overlapped_cycle_raises_a_rollout_failure_after_stopping_the_updates() -> None:
    BrokenStepEnv.steps = 0
    config = small_config(n_epochs=1, n_cycles=3, n_batches=1000, overlap_updates=True)
    trainer = Trainer(InProcessVecEnv(BrokenStepEnv, 1), config, sparse_reward)
    with pytest.raises(RuntimeError, match="environment died"):
        trainer.run()
    assert trainer.updates < config.n_batches  # the update thread was told to stop
    assert [t.name for t in threading.enumerate() if t.name == "grasp-updates"] == []


def test_overlapped_cycle_raises_an_update_failure() -> None:
    config = small_config(n_epochs=1, n_cycles=3, n_batches=2, overlap_updates=True)
    trainer = Trainer(InProcessVecEnv(PointGoalEnv, 1), config, sparse_reward)

    def failing_update(
        batch: TransitionBatch, demos: TransitionBatch | None = None
    ) -> dict[str, float]:
        raise FloatingPointError("update failed")

    trainer.agent.update = failing_update  # type: ignore[method-assign]
    with pytest.raises(FloatingPointError, match="update failed"):
        trainer.run()
    assert trainer.buffer.n_episodes == config.n_rollouts_per_cycle  # the second cycle's are lost


def test_ignored_observation_fields_are_never_seen_by_the_networks() -> None:
    layout = build_layout([("position", 3, "m", ""), ("pad_normal_forces", 2, "N", "")])
    config = small_config(ignore_observations="pad_normal_forces")
    assert config.ignored_observations == ("pad_normal_forces",)
    index = observation_index(config, layout)
    assert index == [0, 1, 2]
    torch.manual_seed(0)
    agent = DDPGAgent(5, 2, 2, config, observation_index=index)
    rng = np.random.default_rng(3)
    obs, goals = rng.normal(size=(4, 5)), rng.normal(size=(4, 2))
    agent.update_normalizers(obs, goals)
    touched = obs.copy()
    touched[:, 3:] = 1e3  # whatever the pads feel
    np.testing.assert_array_equal(
        agent.act(obs, goals, True, np.random.default_rng(0)),
        agent.act(touched, goals, True, np.random.default_rng(0)),
    )
    assert agent.obs_normalizer.mean.shape == (3,)
    restored = DDPGAgent(5, 2, 2, config, observation_index=index)
    restored.load_state_dict(agent.state_dict())
    with pytest.raises(ValueError, match="other observation entries"):
        DDPGAgent(5, 2, 2, small_config()).load_state_dict(agent.state_dict())
    assert observation_index(small_config(), layout) is None
    with pytest.raises(ValueError, match="no observation field"):
        observation_index(small_config(ignore_observations="tactile"), layout)
    with pytest.raises(ValueError, match="names its fields"):
        observation_index(config, None)


def test_movement_priority_is_the_replay_buffers_and_not_the_demonstrations() -> None:
    config = small_config(movement_priority=0.5)
    trainer = Trainer(InProcessVecEnv(PointGoalEnv, 1), config, sparse_reward)
    assert trainer.buffer.movement_priority == 0.5
    assert trainer.new_buffer(n_episodes=4).movement_priority == 0.0
    with pytest.raises(ValueError, match="movement_priority"):
        make_config("push", {"movement_priority": 1.5})


class NamedPointEnv(PointGoalEnv):
    """The point env whose observation names its field as an object task's does."""

    def observation_layout(self):
        return build_layout([("object_position", 2, "m", "")])


def test_object_position_noise_is_in_the_training_observations_alone() -> None:
    # The HER paper's retraining for a camera (Andrychowicz et al. 2017, 4.6): noise on the
    # object's observed position in training episodes; achieved goals and tests stay exact.
    config = small_config(object_position_noise=0.01, n_workers=2)
    trainer = Trainer(InProcessVecEnv(NamedPointEnv, 2), config, sparse_reward)
    noisy = collect_rollout(
        trainer.env, trainer.agent, np.random.default_rng(5), np.random.default_rng(6),
        False, object_noise=trainer.object_noise,
    ).episodes  # fmt: skip
    offsets = noisy.obs - noisy.ag
    assert 0.006 < offsets.std() < 0.014 and abs(offsets.mean()) < 0.003
    again = collect_rollout(
        trainer.env, trainer.agent, np.random.default_rng(5), np.random.default_rng(6),
        False, object_noise=trainer.object_noise,
    ).episodes  # fmt: skip
    np.testing.assert_array_equal(noisy.obs, again.obs)  # from the reset seeds: resumable
    test = collect_rollout(
        trainer.env, trainer.agent, np.random.default_rng(5), np.random.default_rng(6),
        True, object_noise=trainer.object_noise,
    ).episodes  # fmt: skip
    np.testing.assert_array_equal(test.obs, test.ag)
    assert (
        Trainer(InProcessVecEnv(NamedPointEnv, 1), small_config(), sparse_reward).object_noise
        is None
    )
    with pytest.raises(ValueError, match="object_position"):
        Trainer(InProcessVecEnv(PointGoalEnv, 2), config, sparse_reward)
    with pytest.raises(ValueError, match="object_position_noise"):
        make_config("push", {"object_position_noise": -0.01})
