"""The allowed grip as part of the soft task's goal (``grip_goal``) and HER's relabelling of it
(``limit_relabel_p``): the reward rule, the replay buffer, the learner's refusals and the
simulated task."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from grasp_interface import rewards
from grasp_interface.episodes import EpisodeBatch
from grasp_interface.spec import ARM_ACTION_SCALE, TaskSpec
from grasp_learner.config import FIELD_BOUNDS, FIELD_DESCRIPTIONS, DDPGHERConfig, make_config
from grasp_learner.expert import ScriptedExpert
from grasp_learner.her import LIMIT_RELABEL_RANGE, HerReplayBuffer
from grasp_learner.rollouts import Rollout
from grasp_learner.trainer import Trainer
from grasp_learner.vec_env import InProcessVecEnv
from grasp_sim.env import GoalEnvCore
from grasp_sim.robot import Panda
from grasp_sim.soft_objects import DamageModel, load_presets
from grasp_sim.tasks import GripGoalSoftPickAndPlace, SoftPickAndPlace
from tests.unit.test_learner_core import PointGoalEnv, small_config
from tests.unit.test_soft_task import move

SOFT = SoftPickAndPlace.name
LIMIT = "sparse_grip_limit"
THRESHOLD = 0.05
PENALTY = 1.0


def limit_reward(reward_type: str = LIMIT) -> rewards.RewardFn:
    return rewards.make_reward_fn(reward_type, THRESHOLD, PENALTY)


# --- the reward rule, without a simulator -------------------------------------------------------


def test_the_grip_limit_types_are_the_position_types_variants() -> None:
    assert rewards.REWARD_TYPES == ("sparse", "dense")  # what a sim node's parameter takes
    assert rewards.GRIP_LIMIT_REWARD_TYPES == ("sparse_grip_limit", "dense_grip_limit")
    assert [rewards.with_grip_limit(t) for t in rewards.REWARD_TYPES] == list(
        rewards.GRIP_LIMIT_REWARD_TYPES
    )
    assert [rewards.has_grip_limit(t) for t in rewards.ALL_REWARD_TYPES] == [0, 0, 1, 1]
    for name in rewards.ALL_REWARD_TYPES:
        assert rewards.validate_reward_type(name) == name
    with pytest.raises(ValueError, match="reward_type"):
        rewards.with_grip_limit(LIMIT)
    with pytest.raises(ValueError, match="reward_type"):
        rewards.has_grip_limit("sparse_limit")
    goal = np.arange(8.0).reshape(2, 4)
    np.testing.assert_array_equal(rewards.goal_position(goal, LIMIT), goal[:, :3])
    np.testing.assert_array_equal(rewards.goal_position(goal, "sparse"), goal)


def test_a_grip_beyond_the_goals_limit_is_damage_for_that_goal() -> None:
    # (position, achieved peak) against (position, limit): at the goal or 10 cm off it.
    achieved = np.array(
        [
            [0.0, 0.0, 0.0, 0.8],  # gentle, at the goal
            [0.0, 0.0, 0.0, 1.4],  # crushed, at the goal
            [0.0, 0.0, 0.0, 1.4],  # crushed, at the goal, a looser limit
            [0.1, 0.0, 0.0, 1.4],  # crushed, off the goal
            [0.0, 0.0, 0.0, 0.5],  # gentle, at the goal, but dropped (the flag)
            [0.0, 0.0, 0.0, 0.8],  # gentle, at the goal, a tighter limit
        ]
    )
    desired = np.zeros((6, 4))
    desired[:, 3] = [1.0, 1.0, 2.0, 1.0, 1.0, 0.5]
    flags = np.array([False, False, False, False, True, False])
    info = {rewards.DAMAGED: flags}
    sparse = limit_reward()(achieved, desired, info)
    np.testing.assert_array_equal(sparse, [0.0, -1.0, 0.0, -2.0, -1.0, -1.0])
    success = rewards.is_success(achieved, desired, THRESHOLD, damaged=flags, reward_type=LIMIT)
    np.testing.assert_array_equal(success, [True, False, True, False, False, False])
    np.testing.assert_array_equal(success, sparse == 0.0)
    # The dense variant: the same penalty on the negative position distance.
    dense = limit_reward("dense_grip_limit")(achieved, desired, info)
    np.testing.assert_allclose(dense, [0.0, -1.0, 0.0, -1.1, -1.0, -1.0])
    # compute_reward is the same function.
    for reward_type, expected in ((LIMIT, sparse), ("dense_grip_limit", dense)):
        np.testing.assert_array_equal(
            rewards.compute_reward(
                achieved,
                desired,
                info,
                reward_type=reward_type,
                distance_threshold=THRESHOLD,
                damage_penalty=PENALTY,
            ),
            expected,
        )


def test_with_the_tasks_own_limit_the_reward_is_the_plain_one_with_the_full_damage_flag() -> None:
    rng = np.random.default_rng(0)
    n = 2000
    position = rng.uniform(-0.08, 0.08, (n, 3))
    peak = rng.uniform(0.0, 3.0, n)
    impact = rng.random(n) < 0.2
    achieved = np.column_stack((position, peak))
    desired = np.column_stack((np.zeros((n, 3)), np.ones(n)))
    full_flag = impact | (peak > 1.0)  # what the plain task flags: any rule broken
    for plain_type in rewards.REWARD_TYPES:
        plain = rewards.make_reward_fn(plain_type, THRESHOLD, PENALTY)
        limit = limit_reward(rewards.with_grip_limit(plain_type))
        np.testing.assert_array_equal(
            limit(achieved, desired, {rewards.DAMAGED: impact}),
            plain(position, np.zeros(3), {rewards.DAMAGED: full_flag}),
        )
    np.testing.assert_array_equal(
        rewards.is_success(achieved, desired, THRESHOLD, damaged=impact, reward_type=LIMIT),
        rewards.is_success(position, np.zeros(3), THRESHOLD, damaged=full_flag),
    )
    assert 0 < full_flag.sum() < n and (np.linalg.norm(position, axis=1) <= THRESHOLD).any()


def test_a_non_finite_limit_is_never_within() -> None:
    achieved = np.array([0.0, 0.0, 0.0, math.nan])
    desired = np.array([0.0, 0.0, 0.0, 1.0])
    assert not rewards.is_success(achieved, desired, THRESHOLD, reward_type=LIMIT)
    assert limit_reward()(achieved, desired) == -PENALTY
    assert not rewards.is_success(desired, achieved, THRESHOLD, reward_type=LIMIT)


def test_a_grip_limit_type_needs_a_penalty_and_a_limit_in_the_goal() -> None:
    with pytest.raises(ValueError, match="damage_penalty must be > 0"):
        rewards.make_reward_fn(LIMIT, THRESHOLD)
    with pytest.raises(ValueError, match="damage_penalty must be > 0"):
        rewards.compute_reward(
            np.zeros(4), np.zeros(4), reward_type=LIMIT, distance_threshold=THRESHOLD
        )
    base = {"task": SOFT, "observation_dim": 22, "action_dim": 4, "damage_penalty": 1.0}
    TaskSpec(reward_type=LIMIT, goal_dim=4, **base)
    with pytest.raises(ValueError, match="goal_dim must be >= 2"):
        TaskSpec(reward_type=LIMIT, goal_dim=1, **base)
    with pytest.raises(ValueError, match="damage_penalty must be > 0"):
        TaskSpec(reward_type=LIMIT, goal_dim=4, **{**base, "damage_penalty": 0.0})


# --- HER with a grip limit, without a simulator ------------------------------------------------

T = 12
OBS_DIM = 2


def crushing_episodes(
    n: int, seed: int = 0, delivered: bool = True
) -> tuple[EpisodeBatch, np.ndarray]:
    """Episodes of a fruit carried in a straight line, to its goal (``delivered``) or elsewhere,
    with a peak grip that grows from 0 at random and often crosses 1.0, some dropped (the impact
    flag) half way. Each observation is ``(episode, step)``, so that a sampled transition names
    its step.

    Returns:
        The episodes and the final achieved peak of each.
    """
    rng = np.random.default_rng(seed)
    start = rng.uniform(-0.1, 0.1, (n, 1, 3))
    goal = rng.uniform(-0.1, 0.1, (n, 1, 3))
    end = goal if delivered else rng.uniform(-0.1, 0.1, (n, 1, 3))
    path = start + (end - start) * np.linspace(0.0, 1.0, T + 1)[None, :, None]
    growth = rng.exponential(0.15, (n, T)).cumsum(axis=1)
    peak = np.concatenate((np.zeros((n, 1)), growth), axis=1)
    ag = np.concatenate((path, peak[..., None]), axis=2)
    g = np.concatenate((np.repeat(goal, T, axis=1), np.ones((n, T, 1))), axis=2)
    obs = np.stack(np.meshgrid(np.arange(n), np.arange(T + 1), indexing="ij"), axis=2)
    dropped = rng.random(n) < 0.3
    damaged = dropped[:, None] & (np.arange(T)[None, :] >= T // 2)
    batch = EpisodeBatch(
        obs=obs.astype(np.float32),
        ag=ag.astype(np.float32),
        g=g.astype(np.float32),
        actions=np.zeros((n, T, 1), dtype=np.float32),
        damaged=damaged,
    )
    return batch, peak[:, -1]


def limit_buffer(batch: EpisodeBatch, **kwargs) -> HerReplayBuffer:
    options = {"future_p": 0.8, "grip_limit": True, **kwargs}
    buffer = HerReplayBuffer(OBS_DIM, 4, 1, T, 100 * T, limit_reward(), **options)
    buffer.store_episodes(batch)
    return buffer


def test_relabelled_rewards_match_compute_reward_on_the_relabelled_goals() -> None:
    batch, _ = crushing_episodes(40)
    buffer = limit_buffer(batch, limit_relabel_p=0.5)
    sample = buffer.sample(4000, np.random.default_rng(1))
    episode, t = sample.obs[:, 0].astype(int), sample.obs[:, 1].astype(int)
    expected = rewards.compute_reward(
        sample.next_ag,
        sample.g,
        {rewards.DAMAGED: batch.damaged[episode, t]},
        reward_type=LIMIT,
        distance_threshold=THRESHOLD,
        damage_penalty=PENALTY,
    )
    np.testing.assert_array_equal(sample.rewards, expected.astype(np.float32))
    np.testing.assert_array_equal(sample.next_ag, batch.ag[episode, t + 1])
    # Limits redrawn in about half of the goals, from the range; the others keep the desired 1.
    limit = sample.g[:, 3]
    redrawn = limit != 1.0
    assert 0.45 < redrawn.mean() < 0.55
    low, high = LIMIT_RELABEL_RANGE
    assert low <= limit.min() and limit.max() <= high
    # Log-uniform: as often tighter as looser than the task's own limit.
    assert 0.45 < (limit[redrawn] < 1.0).mean() < 0.55
    # The redrawn limits decide: some crushed steps are successes, some gentle ones failures.
    within = sample.next_ag[:, 3] <= limit
    crushed = sample.next_ag[:, 3] > 1.0
    assert (redrawn & crushed & within).any() and (redrawn & ~crushed & ~within).any()


def test_future_relabelling_moves_the_position_and_keeps_the_desired_limit() -> None:
    batch, _ = crushing_episodes(40, delivered=False)
    sample = limit_buffer(batch).sample(2000, np.random.default_rng(2))
    episode, t = sample.obs[:, 0].astype(int), sample.obs[:, 1].astype(int)
    np.testing.assert_array_equal(sample.g[:, 3], 1.0)
    # Each position is the original goal's or one achieved later in the episode.
    relabelled = np.any(sample.g[:, :3] != batch.g[episode, t, :3], axis=1)
    assert 0.7 < relabelled.mean() < 0.9
    for i in np.flatnonzero(relabelled)[:200]:
        later = batch.ag[episode[i], t[i] + 1 :, :3]
        assert np.any(np.all(later == sample.g[i, :3], axis=1))


def test_a_crushed_delivered_episode_succeeds_for_a_looser_limit_and_fails_for_its_own() -> None:
    batch, final_peak = crushing_episodes(200)
    crushed = np.flatnonzero((final_peak > 1.05) & (final_peak < 1.9) & ~batch.damaged[:, -1])
    assert crushed.size > 0
    episodes = batch.select(crushed)
    peak = episodes.ag[:, -1, 3]
    own = limit_buffer(episodes, future_p=0.0)
    last = np.full(len(crushed), T - 1)
    slots = np.arange(len(crushed))
    # The task's own limit: delivered, but a failure that costs the damage penalty.
    np.testing.assert_array_equal(own._step_rewards(slots, last, episodes.g[:, -1]), -PENALTY)
    # A looser limit, just above the episode's peak: a success.
    looser = episodes.g[:, -1].copy()
    looser[:, 3] = peak * 1.01
    np.testing.assert_array_equal(own._step_rewards(slots, last, looser), 0.0)
    assert rewards.is_success(episodes.ag[:, -1], looser, THRESHOLD, reward_type=LIMIT).all()
    assert not rewards.is_success(
        episodes.ag[:, -1], episodes.g[:, -1], THRESHOLD, reward_type=LIMIT
    ).any()
    # What the buffer draws: a limit from a range above every peak makes every last step a
    # success, one below the task's own every one a failure.
    for limit_range, reward in (((1.95, 2.0), 0.0), ((0.5, 0.9), -PENALTY)):
        buffer = limit_buffer(episodes, future_p=0.0, limit_relabel_p=1.0, limit_range=limit_range)
        sample = buffer.sample(500, np.random.default_rng(3))
        at_end = sample.obs[:, 1] == T - 1
        assert at_end.any()
        np.testing.assert_array_equal(sample.rewards[at_end], reward)


def test_without_limit_relabelling_nothing_more_is_drawn() -> None:
    batch, _ = crushing_episodes(30)
    plain = limit_buffer(batch, grip_limit=False)
    kept = limit_buffer(batch)
    rngs = np.random.default_rng(4), np.random.default_rng(4)
    a, b = plain.sample(500, rngs[0]), kept.sample(500, rngs[1])
    assert rngs[0].bit_generator.state == rngs[1].bit_generator.state
    # The same transitions and positions; only the limit kept apart.
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.g[:, :3], b.g[:, :3])
    np.testing.assert_array_equal(b.g[:, 3], 1.0)
    assert (a.g[:, 3] != 1.0).any()  # plain HER copies the later achieved peak


def test_the_normaliser_sees_the_relabelled_limits() -> None:
    batch, _ = crushing_episodes(20)
    buffer = limit_buffer(batch, limit_relabel_p=0.3)
    _, goals = buffer.sample_for_normalizer(batch, np.random.default_rng(5))
    assert goals.shape == (20 * T, 4)
    assert 0.2 < (goals[:, 3] != 1.0).mean() < 0.4
    low, high = LIMIT_RELABEL_RANGE
    assert low <= goals[:, 3].min() and goals[:, 3].max() <= high


def test_an_episodes_movement_counts_its_position_alone() -> None:
    batch, _ = crushing_episodes(3)
    still = batch._replace(ag=batch.ag.copy())
    still.ag[..., :3] = still.ag[:, :1, :3]  # the fruit stays put while the grip grows
    assert np.all(np.diff(still.ag[..., 3], axis=1) >= 0) and still.ag[..., 3].max() > 0
    buffer = limit_buffer(still)
    np.testing.assert_array_equal(buffer._movement[:3], 0.0)


def test_limit_relabelling_is_refused_without_a_limit_in_the_goal() -> None:
    batch, _ = crushing_episodes(2)
    with pytest.raises(ValueError, match="limit_relabel_p"):
        limit_buffer(batch, grip_limit=False, limit_relabel_p=0.5)
    for p in (-0.1, 1.5):
        with pytest.raises(ValueError, match="limit_relabel_p must be in"):
            limit_buffer(batch, limit_relabel_p=p)
    for limit_range in ((0.0, 2.0), (2.0, 1.0), (0.5, math.inf)):
        with pytest.raises(ValueError, match="limit_range"):
            limit_buffer(batch, limit_relabel_p=0.5, limit_range=limit_range)
    # The trainer, before anything is built, for an environment whose goal is a position.
    env = InProcessVecEnv(PointGoalEnv, 1)
    with pytest.raises(ValueError, match="limit_relabel_p is 0.5.*'sparse'"):
        Trainer(env, small_config(limit_relabel_p=0.5), limit_reward("sparse"))
    Trainer(env, small_config(), limit_reward("sparse"))


def test_limit_relabel_p_is_a_described_bounded_field_off_by_default() -> None:
    assert DDPGHERConfig().limit_relabel_p == 0.0
    assert make_config("her_paper").limit_relabel_p == 0.0
    assert "grip limit" in FIELD_DESCRIPTIONS["limit_relabel_p"]
    assert 0.0 in FIELD_BOUNDS["limit_relabel_p"] and 1.0 in FIELD_BOUNDS["limit_relabel_p"]
    assert make_config("her_paper", {"limit_relabel_p": "0.25"}).limit_relabel_p == 0.25
    with pytest.raises(ValueError, match="limit_relabel_p must be in"):
        make_config("her_paper", {"limit_relabel_p": 1.5})


# --- the simulated task ---------------------------------------------------------------------


def test_the_damage_models_peak_ratio_is_the_larger_rule_share() -> None:
    presets = load_presets()
    for name, cap in (("tomato", math.inf), ("tomato_harsh", 4.5)):
        model = DamageModel(presets[name])
        assert model.peak_grip_ratio == 0.0
        ratios = []
        for force in (1.0, 4.0, 2.0, 6.0, 3.0):
            model.update(np.array([force, 0.5 * force]))
            ratios.append(model.peak_grip_ratio)
        pressure = model.peak_pressure / presets[name].critical_pressure
        assert ratios[-1] == max(pressure, model.peak_force / cap)
        assert ratios == sorted(ratios)  # a running peak
        assert (model.peak_grip_ratio > 1.0) == model.damaged
        assert not model.impact_damaged
    assert DamageModel(presets["firm"]).peak_grip_ratio == 0.0  # nothing can bruise it


def test_the_grip_goal_is_refused_where_nothing_is_soft() -> None:
    for task in ("reach", "push", "slide", "pick_and_place"):
        with pytest.raises(ValueError, match="has no soft object: grip_goal"):
            GoalEnvCore(task, grip_goal=True)
    with pytest.raises(ValueError, match="grip-limit types are their variants"):
        GoalEnvCore(SOFT, reward_type=LIMIT)
    with pytest.raises(ValueError, match="grip_goal must be a bool"):
        GoalEnvCore(SOFT, grip_goal="yes")


def test_by_default_the_soft_task_keeps_its_goal_and_reward() -> None:
    with GoalEnvCore(SOFT) as env:
        assert (env.spec.reward_type, env.spec.goal_dim, env.spec.observation_dim) == (
            "sparse",
            3,
            21,
        )
        assert not env.grip_goal and env.observation_layout()[-1].name == "pad_normal_forces"


def test_the_grip_goal_extends_goal_and_observation_and_samples_the_same_episodes() -> None:
    with GoalEnvCore(SOFT) as plain, GoalEnvCore(SOFT, grip_goal=True) as env:
        spec = env.spec
        assert env.grip_goal and isinstance(env._task, GripGoalSoftPickAndPlace)  # noqa: SLF001
        assert (spec.task, spec.reward_type, spec.goal_dim, spec.observation_dim) == (
            SOFT,
            LIMIT,
            4,
            22,
        )
        assert spec.damage_penalty == SoftPickAndPlace.DAMAGE_PENALTY
        layout = env.observation_layout()
        assert layout[:-1] == plain.observation_layout()
        assert layout[-1] == ("peak_grip_ratio", 21, 22, "1", "")
        first, obs = plain.reset(seed=7), env.reset(seed=7)
        np.testing.assert_array_equal(obs["observation"][:21], first["observation"])
        np.testing.assert_array_equal(obs["achieved_goal"], [*first["achieved_goal"], 0.0])
        np.testing.assert_array_equal(obs["desired_goal"], [*first["desired_goal"], 1.0])
        assert env.poses()["goal"][0].shape == (3,)
        goal = (0.05, 0.0, 0.1, 0.7)
        obs = env.reset(seed=7, goal=goal)
        np.testing.assert_array_equal(obs["desired_goal"], goal)
        np.testing.assert_array_equal(env.poses()["goal"][0], goal[:3])
        with pytest.raises(ValueError, match="grip limit"):
            env.reset(seed=7, goal=(0.05, 0.0, 0.1, -0.1))
        with pytest.raises(ValueError, match="shape"):
            env.reset(seed=7, goal=goal[:3])


def crush_at_the_goal(env: GoalEnvCore) -> list[tuple]:
    """Puts the fruit at its goal, grasps it with the hand's full force (beyond the band: a
    crush) and lifts it a little; returns each step's result."""
    radius = load_presets()[SoftPickAndPlace.DEFAULT_OBJECT].radius
    start = (0.0, 0.0, radius)
    goal = start if env.spec.goal_dim == 3 else (*start, 1.0)
    env.reset(seed=0, goal=goal, object_position=start)
    results = [env.step(np.zeros(4))]
    for target, gripper, steps, speed in (
        ((0.0, 0.0, radius + 0.08), 1.0, 8, 1.0),
        ((0.0, 0.0, radius), 1.0, 8, 0.3),
    ):
        for _ in range(steps):
            ee = env.ee_pose()[0]
            arm = np.clip((np.asarray(target) - ee) / ARM_ACTION_SCALE, -speed, speed)
            results.append(env.step(np.append(arm, gripper)))
    env.gripper_grasp(2.0 * radius, 0.05, Panda.FINGER_FORCE)
    for _ in range(4):
        results.append(env.step(np.array([0.0, 0.0, 0.2, 0.0])))
    return results


def test_a_crush_at_the_goal_keeps_the_plain_reward_and_relabels_to_a_success() -> None:
    with GoalEnvCore(SOFT) as plain, GoalEnvCore(SOFT, grip_goal=True) as env:
        plain_steps, steps = crush_at_the_goal(plain), crush_at_the_goal(env)
        spec = env.spec
        reward_fn = rewards.make_reward_fn(
            spec.reward_type, spec.distance_threshold, spec.damage_penalty
        )
        peaks = []
        for (p_obs, p_reward, _, _, p_info), (obs, reward, _, _, info) in zip(
            plain_steps, steps, strict=True
        ):
            # The same physics, the same reward and success as the plain task.
            np.testing.assert_array_equal(obs["achieved_goal"][:3], p_obs["achieved_goal"])
            assert (reward, info["is_success"]) == (p_reward, p_info["is_success"])
            # One reward path: the step's reward is the relabelling function's.
            assert reward == reward_fn(obs["achieved_goal"], obs["desired_goal"], info)
            assert reward == rewards.compute_reward(
                obs["achieved_goal"],
                obs["desired_goal"],
                info,
                reward_type=LIMIT,
                distance_threshold=spec.distance_threshold,
                damage_penalty=spec.damage_penalty,
            )
            # The achieved limit is the damage model's running peak, and the observation's.
            damage = info["damage"]
            peak = obs["achieved_goal"][3]
            preset = env._task.preset  # noqa: SLF001
            assert peak == obs["observation"][21]
            assert peak == max(
                damage.peak_pressure / preset.critical_pressure,
                damage.peak_force / preset.force_cap,
            )
            # The flag keeps the impact rule (none here); the grip rules went into the goal.
            assert damage.flagged is False and info[rewards.DAMAGED] is False
            assert p_info[rewards.DAMAGED] == damage.damaged == (peak > 1.0)
            peaks.append(peak)
        assert peaks == sorted(peaks) and peaks[0] == 0.0
        assert peaks[-1] == env._task.damage_model.peak_grip_ratio  # noqa: SLF001
        # Crushed at the goal: a failure for the task's own limit, a success for a looser one.
        obs, reward, _, _, info = steps[-1]
        assert info["damage"].damaged and info["damage"].reason.startswith("pressure")
        assert peaks[-1] > 1.0 and not info["is_success"] and reward == -spec.damage_penalty
        looser = np.append(obs["desired_goal"][:3], 1.05 * peaks[-1])
        assert reward_fn(obs["achieved_goal"], looser, info) == 0.0
        assert rewards.is_success(
            obs["achieved_goal"], looser, spec.distance_threshold, reward_type=LIMIT
        )
        tighter = np.append(obs["desired_goal"][:3], 0.95 * peaks[-1])
        assert reward_fn(obs["achieved_goal"], tighter, info) == -spec.damage_penalty


def test_a_drop_is_still_flagged_with_the_grip_in_the_goal() -> None:
    with GoalEnvCore(SOFT, soft_object="tomato", grip_goal=True) as env:
        radius = load_presets()["tomato"].radius
        held = (0.0, 0.0, radius + SoftPickAndPlace.MAX_GOAL_HEIGHT)
        env.reset(seed=3, object_position=held, start="grasp")
        _, info = move(env, held, 1.0, 20)  # opens: the fruit falls 20 cm
        assert info[rewards.DAMAGED] and info["damage"].reason.startswith("impact")
        assert info["damage"].flag and env.damage().flagged


def test_the_gymnasium_env_serves_the_grip_goal_in_the_base_frame() -> None:
    import gymnasium

    import grasp_sim.gym_env  # noqa: F401 - registers the ids

    env = gymnasium.make("GraspSoftPickAndPlace-v0", grip_goal=True)
    try:
        spec = env.unwrapped.task_spec
        assert (spec.reward_type, spec.goal_dim) == (LIMIT, 4)
        obs, info = env.reset(seed=0)
        assert env.observation_space["desired_goal"].shape == (4,)
        fruit = env.unwrapped.backend.poses()["object"][0]  # base frame
        np.testing.assert_allclose(obs["achieved_goal"], [*fruit, 0.0])
        assert obs["desired_goal"][3] == 1.0
        goal = obs["achieved_goal"].copy()
        goal[3] = 1.0
        obs, info = env.reset(seed=0, options={"goal": goal})
        assert info["is_success"]  # at the goal, no grip yet: within any limit >= 0
        achieved = np.stack([obs["achieved_goal"]] * 2)
        desired = np.stack([goal, goal])
        desired[1, 3] = -0.5
        infos = [{rewards.DAMAGED: False}, {rewards.DAMAGED: False}]
        np.testing.assert_array_equal(
            env.unwrapped.compute_reward(achieved, desired, infos), [0.0, -1.0]
        )
    finally:
        env.close()


def test_the_scripted_expert_acts_alike_with_the_grip_in_the_goal() -> None:
    # The expert reads the goal's position: its episode, rewards and success are the plain
    # task's, and its gentle grasp stays within the task's own limit.
    with GoalEnvCore(SOFT) as plain, GoalEnvCore(SOFT, grip_goal=True) as env:
        experts = [ScriptedExpert(core.spec, core.observation_layout()) for core in (plain, env)]
        p_obs, obs = plain.reset(seed=500), env.reset(seed=500)
        for _ in range(env.spec.max_episode_steps):
            action = experts[1].act(obs)
            np.testing.assert_array_equal(action, experts[0].act(p_obs))
            p_obs, p_reward, _, _, p_info = plain.step(action)
            obs, reward, _, _, info = env.step(action)
            assert (reward, info["is_success"]) == (p_reward, p_info["is_success"])
        assert info["is_success"] and 0.0 < obs["achieved_goal"][3] <= 1.0


class LimitPointEnv(PointGoalEnv):
    """The toy point task with a spec whose goal's last component reads as a grip limit."""

    spec = dataclasses.replace(PointGoalEnv.spec, reward_type=LIMIT)


def test_the_trainer_relabels_the_limit_in_both_buffers_and_counts_a_crush_as_damage(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    env = InProcessVecEnv(LimitPointEnv, 1)
    config = small_config(limit_relabel_p=0.25, n_test_rollouts=4)
    trainer = Trainer(env, config, rewards.make_reward_fn(LIMIT, THRESHOLD, PENALTY))
    horizon = LimitPointEnv.spec.max_episode_steps
    demos = EpisodeBatch(
        obs=np.zeros((2, horizon + 1, 2), dtype=np.float32),
        ag=np.zeros((2, horizon + 1, 2), dtype=np.float32),
        g=np.ones((2, horizon, 2), dtype=np.float32),
        actions=np.zeros((2, horizon, 2), dtype=np.float32),
    )
    trainer.load_demonstrations(demos)
    for buffer in (trainer.buffer, trainer.demo_buffer):
        assert buffer.grip_limit and buffer.limit_relabel_p == 0.25
    # Test episodes: one crushed (peak 1.5 over its limit 1), one dropped, two gentle.
    ag = np.zeros((4, horizon + 1, 2), dtype=np.float32)
    ag[0, -1, 1] = 1.5
    damaged = np.zeros((4, horizon), dtype=bool)
    damaged[1, -1] = True
    episodes = demos._replace(
        obs=np.zeros((4, horizon + 1, 2), dtype=np.float32),
        ag=ag,
        g=np.ones((4, horizon, 2), dtype=np.float32),
        actions=np.zeros((4, horizon, 2), dtype=np.float32),
        damaged=damaged,
    )
    rollout = Rollout(episodes, np.zeros(4, bool), 0)
    monkeypatch.setattr(trainer, "_rollout", lambda deterministic: rollout)
    assert trainer._test() == (0.0, 0.5)  # noqa: SLF001


def test_the_sim_node_declares_grip_goal_off_and_passes_it_to_its_backend() -> None:
    from grasp_runtime.params import read_parameters
    from grasp_sim.sim_node import make_backend
    from tests.conftest import ROOT

    info = read_parameters(ROOT / "ros2_ws/src/grasp_sim/config/sim.yaml")["grip_goal"]
    assert info.default is False and "soft_pick_and_place only" in info.description
    backend = make_backend(SOFT, "sparse", "ee", "", 0.0, True)
    try:
        assert (backend.spec.reward_type, backend.spec.goal_dim) == (LIMIT, 4)
        backend.reset(seed=0)
        assert backend.damage().flag is False
    finally:
        backend.close()
