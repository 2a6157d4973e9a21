"""Behaviour of the plain-Python simulator core: rewards, task spec and the Reach environment."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np
import pytest

from grasp_sim import rewards
from grasp_sim.env import (
    TASKS,
    GoalEnvCore,
    InvalidActionError,
    ResetNeededError,
    TaskSpec,
)
from grasp_sim.physics import PyBullet
from grasp_sim.robot import Panda
from grasp_sim.tasks import Reach

OBS_KEYS = ("observation", "achieved_goal", "desired_goal")
# Position control lets the end effector overshoot its clipped target by a few millimetres.
WORKSPACE_TOLERANCE = 0.015


@pytest.fixture(scope="module")
def env() -> Iterator[GoalEnvCore]:
    core = GoalEnvCore(task="reach", reward_type="sparse")
    yield core
    core.close()


def rollout(env: GoalEnvCore, seed: int, action_seed: int, steps: int = 50) -> np.ndarray:
    """Resets with ``seed`` and returns all observations of a random-action episode, stacked."""
    rng = np.random.default_rng(action_seed)
    obs = env.reset(seed=seed)
    frames = [np.concatenate([obs[key] for key in OBS_KEYS])]
    for _ in range(steps):
        obs, *_ = env.step(rng.uniform(-1.0, 1.0, env.spec.action_dim))
        frames.append(np.concatenate([obs[key] for key in OBS_KEYS]))
    return np.stack(frames)


# --- rewards -------------------------------------------------------------------------------------


ACHIEVED = np.array([[0.0, 0.0, 0.0], [0.03, 0.04, 0.0], [1.0, 1.0, 1.0]])
DESIRED = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.9]])


def test_goal_distance_is_batched_over_leading_axes() -> None:
    np.testing.assert_allclose(rewards.goal_distance(ACHIEVED, DESIRED), [0.0, 0.05, 0.1])
    stacked = rewards.goal_distance(np.stack([ACHIEVED, ACHIEVED]), DESIRED)
    assert stacked.shape == (2, 3)


def test_sparse_reward_on_hand_computed_example() -> None:
    reward = rewards.compute_reward(
        ACHIEVED, DESIRED, reward_type="sparse", distance_threshold=0.06
    )
    assert reward.dtype == np.float64
    np.testing.assert_array_equal(reward, [0.0, 0.0, -1.0])


def test_dense_reward_on_hand_computed_example() -> None:
    reward = rewards.compute_reward(
        ACHIEVED, DESIRED, None, reward_type="dense", distance_threshold=0.05
    )
    assert reward.shape == (3,)
    np.testing.assert_allclose(reward, [0.0, -0.05, -0.1])


def test_single_goal_gives_scalar_reward() -> None:
    reward = rewards.compute_reward(
        ACHIEVED[1], DESIRED[1], reward_type="sparse", distance_threshold=0.04
    )
    assert reward.shape == ()
    assert float(reward) == -1.0


def test_success_agrees_with_sparse_reward() -> None:
    rng = np.random.default_rng(0)
    achieved = rng.uniform(-0.1, 0.1, (1000, 3))
    desired = rng.uniform(-0.1, 0.1, (1000, 3))
    success = rewards.is_success(achieved, desired, 0.05)
    reward = rewards.compute_reward(
        achieved, desired, reward_type="sparse", distance_threshold=0.05
    )
    assert success.any() and not success.all()
    np.testing.assert_array_equal(success, reward == 0.0)


def test_non_finite_distance_is_never_success() -> None:
    nan_goal = np.array([np.nan, 0.0, 0.0])
    assert not rewards.is_success(nan_goal, np.zeros(3), 0.05)
    reward = rewards.compute_reward(
        nan_goal, np.zeros(3), reward_type="sparse", distance_threshold=0.05
    )
    assert float(reward) == -1.0


def test_make_reward_fn_matches_compute_reward() -> None:
    for reward_type in rewards.REWARD_TYPES:
        reward_fn = rewards.make_reward_fn(reward_type, 0.06)
        expected = rewards.compute_reward(
            ACHIEVED, DESIRED, reward_type=reward_type, distance_threshold=0.06
        )
        np.testing.assert_array_equal(reward_fn(ACHIEVED, DESIRED), expected)
        np.testing.assert_array_equal(reward_fn(ACHIEVED, DESIRED, {}), expected)


@pytest.mark.parametrize("reward_type", ["Sparse", "shaped", ""])
def test_unknown_reward_type_raises(reward_type: str) -> None:
    with pytest.raises(ValueError, match="reward_type"):
        rewards.make_reward_fn(reward_type, 0.05)
    with pytest.raises(ValueError, match="reward_type"):
        rewards.compute_reward(ACHIEVED, DESIRED, reward_type=reward_type, distance_threshold=0.05)


def test_non_positive_threshold_raises() -> None:
    with pytest.raises(ValueError, match="distance_threshold"):
        rewards.make_reward_fn("sparse", 0.0)


def test_mismatched_goal_dimensions_raise() -> None:
    with pytest.raises(ValueError, match="goal dimensions"):
        rewards.goal_distance(np.zeros(3), np.zeros(2))


# --- task spec -----------------------------------------------------------------------------------


def test_reach_spec_dimensions(env: GoalEnvCore) -> None:
    spec = env.spec
    assert (spec.task, spec.reward_type) == ("reach", "sparse")
    assert (spec.observation_dim, spec.goal_dim, spec.action_dim) == (6, 3, 3)
    assert (spec.action_low, spec.action_high) == (-1.0, 1.0)
    assert spec.distance_threshold == 0.05
    assert spec.max_episode_steps == 50
    assert spec.control_dt == pytest.approx(0.04)


def test_spec_round_trips_through_dict(env: GoalEnvCore) -> None:
    data = env.spec.to_dict()
    assert TaskSpec.from_dict(data) == env.spec
    data["action_low"] = -1  # integers are accepted for float fields
    assert TaskSpec.from_dict(data).action_low == -1.0


def test_spec_from_dict_rejects_bad_input(env: GoalEnvCore) -> None:
    data = env.spec.to_dict()
    with pytest.raises(ValueError, match="unknown"):
        TaskSpec.from_dict({**data, "colour": "red"})
    with pytest.raises(ValueError, match="missing"):
        TaskSpec.from_dict({key: value for key, value in data.items() if key != "goal_dim"})
    with pytest.raises(ValueError, match="goal_dim"):
        TaskSpec.from_dict({**data, "goal_dim": 0})
    with pytest.raises(ValueError, match="reward_type"):
        TaskSpec.from_dict({**data, "reward_type": "shaped"})


def test_unknown_task_raises_listing_valid_ones() -> None:
    with pytest.raises(ValueError, match="reach") as excinfo:
        GoalEnvCore(task="juggle")
    assert "juggle" in str(excinfo.value)


def test_unknown_reward_type_is_rejected_by_env() -> None:
    with pytest.raises(ValueError, match="reward_type"):
        GoalEnvCore(reward_type="shaped")


def test_tasks_table_maps_names_to_classes() -> None:
    assert TASKS["reach"] is Reach
    assert all(cls.name == name for name, cls in TASKS.items())


# --- reset ---------------------------------------------------------------------------------------


def test_reset_returns_float64_vectors(env: GoalEnvCore) -> None:
    obs = env.reset(seed=0)
    assert set(obs) == set(OBS_KEYS)
    shapes = {"observation": (6,), "achieved_goal": (3,), "desired_goal": (3,)}
    for key, shape in shapes.items():
        assert obs[key].dtype == np.float64
        assert obs[key].shape == shape
        assert np.isfinite(obs[key]).all()
    np.testing.assert_array_equal(obs["observation"][:3], obs["achieved_goal"])
    np.testing.assert_array_equal(obs["observation"][3:], np.zeros(3))


def test_goals_lie_in_the_sampling_box(env: GoalEnvCore) -> None:
    goals = np.array([env.reset(seed=seed)["desired_goal"] for seed in range(40)])
    low = np.array([-0.15, -0.15, 0.0])
    high = np.array([0.15, 0.15, 0.3])
    assert np.all(goals >= low) and np.all(goals <= high)
    assert all(Reach.goal_range.contains(goal) for goal in goals)
    assert np.unique(goals, axis=0).shape[0] == len(goals)


def test_reset_without_seed_continues_the_generator(env: GoalEnvCore) -> None:
    first = env.reset(seed=7)["desired_goal"]
    second = env.reset()["desired_goal"]
    assert not np.array_equal(first, second)
    assert np.array_equal(env.reset(seed=7)["desired_goal"], first)
    assert np.array_equal(env.reset()["desired_goal"], second)


def test_reset_restores_the_neutral_pose(env: GoalEnvCore) -> None:
    initial = env.reset(seed=1)["observation"]
    for _ in range(10):
        env.step(np.ones(3))
    np.testing.assert_array_equal(env.reset(seed=2)["observation"], initial)


# --- step ----------------------------------------------------------------------------------------


def test_same_seed_gives_bit_identical_trajectories(env: GoalEnvCore) -> None:
    first = rollout(env, seed=3, action_seed=11)
    rollout(env, seed=4, action_seed=12)
    assert np.array_equal(rollout(env, seed=3, action_seed=11), first)
    with GoalEnvCore() as other:
        assert np.array_equal(rollout(other, seed=3, action_seed=11), first)


def test_different_seeds_give_different_trajectories(env: GoalEnvCore) -> None:
    assert not np.array_equal(
        rollout(env, seed=5, action_seed=11), rollout(env, seed=6, action_seed=11)
    )


def test_episode_truncates_after_max_steps_and_then_refuses_to_step(env: GoalEnvCore) -> None:
    env.reset(seed=0)
    episode = env.episode
    for step in range(1, 51):
        _, reward, terminated, truncated, info = env.step(np.zeros(3))
        assert env.step_count == step
        assert terminated is False
        assert truncated is (step == 50)
        assert isinstance(reward, float) and reward in (0.0, -1.0)
        assert isinstance(info["is_success"], bool)
        assert info["is_success"] is (reward == 0.0)
        assert "physics_error" not in info
    with pytest.raises(ResetNeededError, match="reset"):
        env.step(np.zeros(3))
    env.reset()
    assert env.episode == episode + 1
    assert env.step_count == 0
    env.step(np.zeros(3))


def test_stepping_before_the_first_reset_raises() -> None:
    with GoalEnvCore() as fresh:
        assert fresh.episode == 0
        with pytest.raises(ResetNeededError, match="reset"):
            fresh.step(np.zeros(3))


@pytest.mark.parametrize(
    "action",
    [
        np.array([np.nan, 0.0, 0.0]),
        np.array([0.0, np.inf, 0.0]),
        np.array([0.0, 0.0, -np.inf]),
        np.zeros(2),
        np.zeros(4),
        np.zeros((1, 3)),
        np.array(["0", "0", "0"]),
        np.array([True, False, True]),
        [[0.0], [0.0, 1.0]],
    ],
    ids=["nan", "inf", "-inf", "short", "long", "2d", "str", "bool", "ragged"],
)
def test_invalid_actions_raise_and_leave_the_env_usable(env: GoalEnvCore, action: object) -> None:
    env.reset(seed=0)
    env.step(np.zeros(3))
    with pytest.raises(InvalidActionError):
        env.step(action)
    assert env.step_count == 1
    obs, *_ = env.step(np.zeros(3))
    assert env.step_count == 2
    assert np.isfinite(obs["observation"]).all()


def test_invalid_action_is_a_value_error() -> None:
    assert issubclass(InvalidActionError, ValueError)


def test_out_of_range_actions_are_clipped(env: GoalEnvCore) -> None:
    env.reset(seed=0)
    clipped = [env.step(np.array([1.0, -1.0, 1.0]))[0]["observation"] for _ in range(3)]
    env.reset(seed=0)
    scaled = [env.step(np.array([50.0, -7.0, 2.0]))[0]["observation"] for _ in range(3)]
    assert np.array_equal(np.stack(clipped), np.stack(scaled))


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_proportional_controller_reaches_the_goal(env: GoalEnvCore, seed: int) -> None:
    obs = env.reset(seed=seed)
    for _ in range(env.spec.max_episode_steps):
        action = np.clip((obs["desired_goal"] - obs["achieved_goal"]) / 0.05, -1.0, 1.0)
        obs, reward, _, _, info = env.step(action)
        if info["is_success"]:
            break
    assert info["is_success"], f"goal {obs['desired_goal']} not reached, at {obs['achieved_goal']}"
    assert reward == 0.0


def test_dense_reward_is_negative_goal_distance() -> None:
    with GoalEnvCore(reward_type="dense") as dense:
        dense.reset(seed=0)
        obs, reward, *_ = dense.step(np.array([0.5, 0.0, -0.5]))
        distance = np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"])
        assert reward == pytest.approx(-distance)


def test_end_effector_stays_in_workspace_under_saturating_actions(env: GoalEnvCore) -> None:
    low = np.array(Panda.WORKSPACE_LOW) - WORKSPACE_TOLERANCE
    high = np.array(Panda.WORKSPACE_HIGH) + WORKSPACE_TOLERANCE
    directions = [d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)]
    for direction in directions:
        env.reset(seed=0)
        for _ in range(env.spec.max_episode_steps):
            obs, *_ = env.step(np.array(direction))
            position = obs["achieved_goal"]
            assert np.all(position >= low) and np.all(position <= high), (direction, position)


def test_joint_state_reports_all_nine_joints(env: GoalEnvCore) -> None:
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([1.0, 0.5, -0.5]))
    names, positions, velocities, efforts = env.joint_state()
    arm = tuple(f"panda_joint{i}" for i in range(1, 8))
    assert names == (*arm, "panda_finger_joint1", "panda_finger_joint2")
    for values in (positions, velocities, efforts):
        assert values.shape == (9,)
        assert np.isfinite(values).all()
    assert np.any(efforts != 0.0)


def test_physics_blow_up_truncates_with_last_valid_observation(
    env: GoalEnvCore, monkeypatch: pytest.MonkeyPatch
) -> None:
    env.reset(seed=0)
    valid, *_ = env.step(np.zeros(3))
    nan = np.full(3, np.nan)
    monkeypatch.setattr(PyBullet, "get_link_state", lambda self, name, link: (nan, nan))
    obs, reward, terminated, truncated, info = env.step(np.zeros(3))
    assert truncated and not terminated
    assert "non-finite" in info["physics_error"]
    assert info["is_success"] is (reward == 0.0)
    for key in OBS_KEYS:
        assert np.array_equal(obs[key], valid[key])
    with pytest.raises(ResetNeededError):
        env.step(np.zeros(3))
    monkeypatch.undo()
    obs = env.reset(seed=0)
    assert np.isfinite(obs["observation"]).all()
