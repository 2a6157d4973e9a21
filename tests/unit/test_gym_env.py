"""The gymnasium wrapper: registration, the gymnasium API contract and batched rewards."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from grasp_interface import rewards  # noqa: E402
from grasp_interface.frames import BASE_FRAME  # noqa: E402
from grasp_sim.env import TASKS  # noqa: E402
from grasp_sim.gym_env import GraspGoalEnv, env_ids, register_envs  # noqa: E402
from grasp_sim.pybullet_backend import PyBulletBackend  # noqa: E402

ENV_IDS = sorted(env_ids())


def test_every_task_and_variant_is_registered() -> None:
    assert len(ENV_IDS) == 4 * len(TASKS)
    for name in ("Reach", "Push", "Slide", "PickAndPlace"):
        for suffix in ("", "Dense", "Joints", "JointsDense"):
            env_id = f"Grasp{name}{suffix}-v0"
            assert env_id in ENV_IDS
            assert env_id in gymnasium.registry
    assert sorted(register_envs()) == ENV_IDS  # registering again is harmless


# Observations are unbounded physical quantities, which the checker merely remarks on.
@pytest.mark.filterwarnings("ignore:.*Box observation space m[a-z]* value is -?infinity")
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_registered_env_passes_the_gymnasium_checker(env_id: str) -> None:
    env = gymnasium.make(env_id)
    kwargs = env_ids()[env_id]
    core_spec = env.unwrapped.task_spec
    assert (core_spec.task, core_spec.reward_type, core_spec.control_mode) == (
        kwargs["task"],
        kwargs["reward_type"],
        kwargs["control_mode"],
    )
    assert (
        env.spec.max_episode_steps
        == core_spec.max_episode_steps
        == TASKS[kwargs["task"]].max_episode_steps
    )
    assert env.observation_space["observation"].shape == (core_spec.observation_dim,)
    assert env.observation_space["desired_goal"].dtype == np.float64
    assert env.action_space.shape == (core_spec.action_dim,)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.fixture(scope="module")
def push_env():
    env = GraspGoalEnv(task="push")
    yield env
    env.close()


def test_compute_reward_is_batched(push_env: GraspGoalEnv) -> None:
    rng = np.random.default_rng(0)
    achieved = rng.uniform(-0.1, 0.1, (4, 5, 3))
    desired = rng.uniform(-0.1, 0.1, (5, 3))
    reward = push_env.compute_reward(achieved, desired, [{}] * 5)
    assert reward.shape == (4, 5) and reward.dtype == np.float64
    expected = rewards.compute_reward(
        achieved, desired, reward_type="sparse", distance_threshold=0.05
    )
    np.testing.assert_array_equal(reward, expected)
    assert set(np.unique(reward)) <= {0.0, -1.0}
    assert push_env.compute_reward(achieved[0, 0], desired[0], {}).shape == ()


def test_dense_compute_reward_is_the_negative_distance() -> None:
    env = gymnasium.make("GraspReachDense-v0").unwrapped
    achieved = np.array([[0.0, 0.0, 0.0], [0.3, 0.4, 0.0]])
    np.testing.assert_allclose(env.compute_reward(achieved, np.zeros(3), None), [0.0, -0.5])
    env.close()


def test_step_reward_matches_compute_reward_on_relabelled_goals(push_env: GraspGoalEnv) -> None:
    obs, info = push_env.reset(seed=3)
    assert set(info) == {"is_success"}
    transitions = []
    for _ in range(10):
        action = push_env.action_space.sample()
        next_obs, reward, terminated, truncated, info = push_env.step(action)
        transitions.append((next_obs["achieved_goal"], next_obs["desired_goal"], reward))
        assert not terminated and not truncated
    achieved, desired, step_rewards = (
        np.array(column) for column in zip(*transitions, strict=True)
    )
    np.testing.assert_array_equal(push_env.compute_reward(achieved, desired, {}), step_rewards)
    relabelled = push_env.compute_reward(achieved, achieved[::-1], {})
    assert relabelled.shape == (10,)


def test_episodes_are_truncated_after_50_steps_and_seeded() -> None:
    env = gymnasium.make("GraspPickAndPlaceJoints-v0")
    first, _ = env.reset(seed=7)
    again, _ = env.reset(seed=7)
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    for step in range(1, 51):
        *_, truncated, _ = env.step(np.zeros(8, dtype=np.float32))
        assert truncated is (step == 50)
    env.close()


def test_reset_options_override_the_goal(push_env: GraspGoalEnv) -> None:
    # Base-frame numbers, converted to the simulator's world frame and back.
    obs, _ = push_env.reset(seed=0, options={"goal": [0.7, 0.0, 0.02]})
    np.testing.assert_allclose(obs["desired_goal"], [0.7, 0.0, 0.02], rtol=0.0, atol=1e-12)


def test_observations_are_those_of_the_ros_contract(push_env: GraspGoalEnv) -> None:
    backend = PyBulletBackend("push", "sparse")
    try:
        assert push_env.task_spec == backend.spec
        assert push_env.task_spec.goal_frame_id == BASE_FRAME
        results = [(push_env.reset(seed=4)[0], backend.reset(seed=4))]
        for action in np.random.default_rng(0).uniform(-1.0, 1.0, (5, 3)):
            gym_step, backend_step = push_env.step(action), backend.step(action)
            assert gym_step[1:] == backend_step[1:]
            results.append((gym_step[0], backend_step[0]))
        for gym_obs, backend_obs in results:
            for key in gym_obs:
                np.testing.assert_array_equal(gym_obs[key], backend_obs[key])
    finally:
        backend.close()
    # In the base frame the end effector hovers about 0.64 m in front of the robot, over the
    # table (the simulator's world origin lies 0.6 m in front of the base).
    ee = results[0][0]["observation"][:3]
    assert ee[0] == pytest.approx(0.64, abs=0.01) and ee[2] == pytest.approx(0.2, abs=0.01)


def test_render_modes_other_than_none_are_refused() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        GraspGoalEnv(render_mode="human")
