"""The soft pick-and-place task: scripted grasps of each fruit through the environment core,
the force-band gripper action, damage in ``info`` and in the reward, and HER's rule for it."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_interface import grip_band, rewards
from grasp_interface.backend import DamageState
from grasp_interface.spec import ARM_ACTION_SCALE
from grasp_learner.expert import SOFT_GRIP
from grasp_sim.env import GoalEnvCore
from grasp_sim.physics import PyBullet
from grasp_sim.robot import Panda
from grasp_sim.soft_objects import GRAVITY, load_presets
from grasp_sim.tasks import SoftPickAndPlace

PRESETS = load_presets()
SOFT = ("tomato", "peach", "strawberry")
TASK = SoftPickAndPlace.name


def move(
    env: GoalEnvCore, target, gripper: float, steps: int, speed: float = 1.0, until=None
) -> tuple[dict, dict]:
    """Drives the end effector toward ``target`` (world frame) with a fixed gripper command, at
    most ``speed`` of the full step, for ``steps`` steps or until ``until(obs)`` holds."""
    obs, info = None, None
    for _ in range(steps):
        ee = env.ee_pose()[0]
        arm = np.clip((np.asarray(target) - ee) / ARM_ACTION_SCALE, -speed, speed)
        obs, _, _, _, info = env.step(np.append(arm, gripper))
        if until is not None and until(obs):
            break
    return obs, info


def pads_touch(obs: dict) -> bool:
    return bool(np.all(obs["observation"][19:21] > 0.05))


def task_of(env: GoalEnvCore) -> SoftPickAndPlace:
    return env._task  # noqa: SLF001 - the test reads the task's own numbers


def least_holding_force(env: GoalEnvCore) -> float:
    fruit = task_of(env).episode_object
    return fruit.mass * GRAVITY / (2.0 * fruit.lateral_friction * SoftPickAndPlace.PAD_FRICTION)


def scripted_grasp(env: GoalEnvCore, hold: float, seed: int = 0) -> tuple[float, dict]:
    """Opens, descends slowly over the fruit, closes the hand (-1), holds with gripper command
    ``hold`` once both pads touch it (and two steps more), and lifts it 10 cm.

    Returns:
        How far the fruit rose in metres, and the last step's info.
    """
    radius = task_of(env).preset.radius
    env.reset(seed=seed, object_position=(0.0, 0.0, radius))
    move(env, (0.0, 0.0, radius + 0.08), 1.0, 10)
    move(env, (0.0, 0.0, radius), 1.0, 10, speed=0.3)
    move(env, (0.0, 0.0, radius), -1.0, 1)
    move(env, (0.0, 0.0, radius), hold, 14, until=pads_touch)
    move(env, (0.0, 0.0, radius), hold, 2)
    _, info = move(env, (0.0, 0.0, radius + 0.1), hold, 12, speed=0.4)
    rise = env.poses()["object"][0][2] - radius
    return float(rise), info


def gentle_squeeze(env: GoalEnvCore) -> float:
    """The gripper command the scripted expert holds a fruit with: the middle of its band."""
    return grip_band.command_for(SOFT_GRIP)


@pytest.mark.parametrize("name", [*SOFT, "firm"])
def test_a_gentle_scripted_grasp_lifts_each_fruit_undamaged(name: str) -> None:
    with GoalEnvCore(TASK, soft_object=name) as env:
        env.reset(seed=0)
        rise, info = scripted_grasp(env, gentle_squeeze(env))
        damage = info["damage"]
        assert rise > 0.08, f"{name} slipped: rose {rise:.3f} m"
        assert not info[rewards.DAMAGED], damage.reason
        assert isinstance(damage, DamageState) and damage.reason == ""
        assert 0.0 < damage.peak_force <= task_of(env).episode_object.safe_force


@pytest.mark.parametrize("name", SOFT)
def test_the_top_of_the_band_lifts_each_fruit_undamaged(name: str) -> None:
    with GoalEnvCore(TASK, soft_object=name) as env:
        rise, info = scripted_grasp(env, -1.0)
        assert rise > 0.08 and not info[rewards.DAMAGED], info["damage"].reason
        assert info["damage"].peak_force <= task_of(env).episode_object.safe_force


@pytest.mark.parametrize("name", SOFT)
def test_a_grasp_beyond_the_band_damages_each_fruit(name: str) -> None:
    # A driver's grasp request is not bound by the band: twice the safe force bruises.
    with GoalEnvCore(TASK, soft_object=name) as env:
        radius = task_of(env).preset.radius
        env.reset(seed=0, object_position=(0.0, 0.0, radius))
        move(env, (0.0, 0.0, radius + 0.08), 1.0, 10)
        move(env, (0.0, 0.0, radius), 1.0, 10, speed=0.3)
        fruit = task_of(env).episode_object
        env.gripper_grasp(2.0 * radius, 0.05, min(2.0 * fruit.safe_force, Panda.FINGER_FORCE))
        damage = env.damage()
        assert damage.damaged and damage.reason.split(":")[0] in ("force", "pressure")
        assert damage.peak_force > fruit.safe_force


def test_the_firm_control_is_never_damaged_by_the_full_grip() -> None:
    with GoalEnvCore(TASK, soft_object="firm") as env:
        _, info = scripted_grasp(env, -1.0)
        assert not info[rewards.DAMAGED]
        assert task_of(env).grip_band[1] == Panda.FINGER_FORCE


def test_the_pads_indent_the_fruit_force_over_stiffness() -> None:
    # The reduced model's promise through the Panda's own fingers: F / k within 10 %.
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        scripted_grasp(env, gentle_squeeze(env))
        fruit = task_of(env).episode_object
        forces, depths = env.sim.get_link_contacts("object", Panda.BODY_NAME, Panda.FINGER_JOINTS)
        assert forces.min() > 1.0
        np.testing.assert_allclose(depths, forces / fruit.contact_stiffness, rtol=0.10)


@pytest.mark.parametrize("name", SOFT)
def test_a_dropped_fruit_is_flagged_and_a_held_one_is_not(name: str) -> None:
    with GoalEnvCore(TASK, soft_object=name) as env:
        radius = PRESETS[name].radius
        held = (0.0, 0.0, radius + SoftPickAndPlace.MAX_GOAL_HEIGHT)
        env.reset(seed=3, object_position=held, start="grasp")
        _, info = move(env, held, -gentle_squeeze(env), 5)
        assert not info[rewards.DAMAGED], info["damage"].reason
        assert env.poses()["object"][0][2] > radius + 0.15
        _, info = move(env, held, 1.0, 20)
        assert env.poses()["object"][0][2] == pytest.approx(radius, abs=0.005)
        # It lands with m g h; a fall of 20 cm bruises the tomato and the strawberry, not the
        # peach (its threshold is a 31 cm drop).
        fruit = task_of(env).episode_object
        energy = fruit.mass * GRAVITY * SoftPickAndPlace.MAX_GOAL_HEIGHT
        assert info["damage"].peak_impact_energy == pytest.approx(energy, rel=0.1)
        assert info[rewards.DAMAGED] == (energy >= fruit.impact_energy) == (name != "peach")
        if name != "peach":
            assert info["damage"].reason.startswith("impact")


def test_damage_costs_reward_and_success_and_stays_for_the_episode() -> None:
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        assert env.spec.damage_penalty == SoftPickAndPlace.DAMAGE_PENALTY
        radius = PRESETS["tomato"].radius
        env.reset(seed=0, goal=(0.0, 0.0, radius), object_position=(0.0, 0.0, radius))
        _, reward, _, _, info = env.step(np.zeros(4))
        assert info["is_success"] and reward == 0.0 and not info[rewards.DAMAGED]
        move(env, (0.0, 0.0, radius + 0.08), 1.0, 10)
        move(env, (0.0, 0.0, radius), 1.0, 10, speed=0.3)
        # Crush it where it lies, at the goal (a grasp request beyond the band): the hand's
        # 70 N lies beyond even the softest tomato's 57 N.
        env.gripper_grasp(2.0 * radius, 0.05, Panda.FINGER_FORCE)
        assert env.damage().damaged
        _, reward, _, _, info = env.step(np.array([0.0, 0.0, 0.0, 1.0]))
        assert not info["is_success"] and reward == -SoftPickAndPlace.DAMAGE_PENALTY
        recomputed = rewards.compute_reward(
            env.poses()["object"][0],
            env.poses()["goal"][0],
            info,
            reward_type="sparse",
            distance_threshold=env.spec.distance_threshold,
            damage_penalty=env.spec.damage_penalty,
        )
        assert recomputed == reward
        env.reset(seed=1)
        _, _, _, _, info = env.step(np.zeros(4))
        assert not info[rewards.DAMAGED] and info["damage"].peak_force == 0.0


def test_damage_is_judged_on_the_pads_elastic_force_and_the_observation_reports_the_contact() -> (
    None
):
    # A closing grip touches the fruit at the hand's speed: the damper's d v shows in the
    # reported pad force, which the observation carries as a tactile sensor would, while the
    # damage model is fed the springs' force alone.
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        task = task_of(env)
        radius = task.preset.radius
        env.reset(seed=0, object_position=(0.0, 0.0, radius))
        move(env, (0.0, 0.0, radius + 0.08), 1.0, 10)
        move(env, (0.0, 0.0, radius), 1.0, 10, speed=0.3)
        judged: list[np.ndarray] = []
        update = task.damage_model.update

        def spy(pad_forces, table_force=0.0, vertical_velocity=0.0):
            judged.append(np.array(pad_forces, copy=True))
            return update(pad_forces, table_force, vertical_velocity)

        task.damage_model.update = spy
        fruit = task.episode_object
        links = [(Panda.BODY_NAME, link) for link in Panda.FINGER_JOINTS]
        reported: list[np.ndarray] = []
        elastic: list[np.ndarray] = []
        compression = np.zeros(2)

        def record() -> None:
            forces = env.sim.get_contact_forces("object", links, compression_out=compression)
            reported.append(forces)
            elastic.append(
                fruit.elastic_force(compression, SoftPickAndPlace.FINGER_CONTACT_STIFFNESS)
            )

        env.sim.add_substep_hook(record, after=True)
        move(env, (0.0, 0.0, radius), -1.0, 1)
        obs, _ = move(env, (0.0, 0.0, radius), gentle_squeeze(env), 14, until=pads_touch)
        obs, _ = move(env, (0.0, 0.0, radius), gentle_squeeze(env), 5)
        reported_forces, elastic_forces = np.array(reported), np.array(elastic)
        np.testing.assert_allclose(np.concatenate(judged), elastic_forces, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(obs["observation"][19:21], reported_forces[-1], rtol=1e-9)
        # The touch's damping: reported well above the spring's force, for a substep or two.
        assert np.max(reported_forces - elastic_forces) > 0.5
        # Held still, the two agree.
        np.testing.assert_allclose(reported_forces[-1], elastic_forces[-1], rtol=0.01)


def test_the_soft_observation_ends_with_the_pad_forces() -> None:
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        layout = env.observation_layout()
        assert layout[-1].name == "pad_normal_forces" and layout[-1].unit == "N"
        assert env.spec.observation_dim == layout[-1].stop == 21
        radius = PRESETS["tomato"].radius
        env.reset(seed=2, object_position=(0.0, 0.0, radius + 0.1), start="grasp")
        obs, _, _, _, _ = env.step(np.array([0.0, 0.0, 0.0, -gentle_squeeze(env)]))
        forces, _ = env.sim.get_link_contacts("object", Panda.BODY_NAME, Panda.FINGER_JOINTS)
        np.testing.assert_allclose(obs["observation"][19:21], forces, rtol=1e-6, atol=1e-9)
        assert forces.min() > least_holding_force(env) * 0.5


def test_the_fruit_is_drawn_anew_each_episode_from_its_ranges() -> None:
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        preset = PRESETS["tomato"]
        drawn = set()
        for seed in range(4):
            env.reset(seed=seed)
            fruit = task_of(env).episode_object
            assert preset.mass_range[0] <= fruit.mass <= preset.mass_range[1]
            low, high = preset.youngs_modulus_range
            assert low <= fruit.youngs_modulus <= high
            drawn.add(fruit.mass)
        assert len(drawn) == 4
        env.reset(seed=0)
        first = task_of(env).episode_object
        env.reset(seed=0)
        assert task_of(env).episode_object == first


def test_a_mix_serves_one_of_its_fruits_per_episode_the_others_parked() -> None:
    with GoalEnvCore(TASK, soft_object="produce") as env:
        assert env.soft_object == "produce"
        task = task_of(env)
        served, parked_names = {}, set()
        for seed in range(12):
            obs = env.reset(seed=seed)
            for _ in range(10):  # a closed hand that stays: the fruit settles where it lies
                obs = env.step(np.zeros(4))[0]
            fruit = task.episode_object
            preset = PRESETS[fruit.name]
            assert task.grip_band == (4.5, 5.7)  # the band the produce mix shares
            assert preset.mass_range[0] <= fruit.mass <= preset.mass_range[1]
            # The observed object is the fruit in play, resting on the table.
            assert obs["observation"][9] == pytest.approx(preset.radius, abs=1e-3)
            served.setdefault(fruit.name, []).append(seed)
            sim = task._sim  # noqa: SLF001 - the test reads where the bodies are
            parked = [name for name in sim.body_names() if "/parked/" in name]
            assert len(parked) == 4 and fruit.name not in " ".join(parked)
            for name in parked:  # at rest on the floor, far from the table and the camera
                position = sim.get_base_pose(name)[0]
                assert position[0] >= 1.5 and position[2] < -0.3
            parked_names.update(parked)
        assert set(served) == {"tomato", "peach", "strawberry"}
        # Seeded: the same seed serves the same fruit of the same draw.
        seed = served["peach"][0]
        env.reset(seed=seed)
        first = task.episode_object
        env.reset(seed=served["tomato"][0])
        env.reset(seed=seed)
        assert task.episode_object == first


def test_a_mix_s_fruit_alone_keeps_the_mix_s_band_and_a_start_must_suit_every_fruit() -> None:
    with GoalEnvCore(TASK, soft_object="produce/strawberry") as env:
        for seed in range(3):
            env.reset(seed=seed)
            assert task_of(env).episode_object.name == "strawberry"
        assert task_of(env).grip_band == (4.5, 5.7)
    # 22 cm holds a tomato (30 mm radius) below the highest goal, not a strawberry (15 mm).
    high = [0.0, 0.0, 0.22]  # world frame
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        env.reset(seed=0, object_position=high, start="grasp")
    with GoalEnvCore(TASK, soft_object="produce") as env:
        with pytest.raises(ValueError, match="cannot be held"):
            env.reset(seed=0, object_position=high, start="grasp")


def test_soft_object_options_are_checked() -> None:
    with pytest.raises(ValueError, match="unknown soft_object 'banana'"):
        GoalEnvCore(TASK, soft_object="banana")
    with pytest.raises(ValueError, match="has no soft object"):
        GoalEnvCore("pick_and_place", soft_object="tomato")
    with GoalEnvCore(TASK) as env:
        assert env.soft_object == SoftPickAndPlace.DEFAULT_OBJECT
    with GoalEnvCore("push") as env:
        assert env.soft_object is None and env.damage() is None


def test_a_grip_band_needs_a_gripper_that_opens_and_a_band_the_hand_has() -> None:
    sim = PyBullet()
    try:
        with pytest.raises(ValueError, match="grip_band"):
            Panda(sim, block_gripper=True, grip_band=(1.0, 5.0))
        for band in ((5.0, 1.0), (0.0, 5.0), (1.0, 80.0)):
            with pytest.raises(ValueError, match="grip_band"):
                Panda(sim, block_gripper=False, grip_band=band)
    finally:
        sim.close()


@pytest.mark.parametrize("name", [*SOFT, "firm"])
@pytest.mark.parametrize("place", [0.0, 0.5, 1.0])
def test_a_closing_grip_overshoots_its_force_by_at_most_a_tenth(name: str, place: float) -> None:
    # The closing ramp: the fingers approach at the hand's speed, are stopped by their motor
    # when they touch and then raise the force, so the pads' peak over every substep stays
    # within 10 % of the command (at once, the fingers' momentum overshot a strawberry by 40 %).
    with GoalEnvCore(TASK, soft_object=name) as env:
        radius = task_of(env).preset.radius
        env.reset(seed=0, object_position=(0.0, 0.0, radius))
        move(env, (0.0, 0.0, radius + 0.08), 1.0, 10)
        move(env, (0.0, 0.0, radius), 1.0, 10, speed=0.3)
        peaks: list[float] = []
        pads = (Panda.BODY_NAME, Panda.FINGER_JOINTS)

        def record() -> None:
            peaks.append(float(env.sim.get_link_contacts("object", *pads)[0].max(initial=0.0)))

        env.sim.add_substep_hook(record, after=True)
        hold = grip_band.command_for(place)
        move(env, (0.0, 0.0, radius), -1.0, 1)
        move(env, (0.0, 0.0, radius), hold, 24)
        low, high = task_of(env).grip_band
        command = low + place * (high - low)
        assert env._robot.grip_force == pytest.approx(command)  # noqa: SLF001
        assert max(peaks) <= 1.1 * command
        assert peaks[-1] == pytest.approx(command, rel=0.05)  # and it holds the force


def test_one_step_of_noise_does_not_drop_a_held_fruit_and_two_do() -> None:
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        rise, _ = scripted_grasp(env, gentle_squeeze(env))
        assert rise > 0.08
        radius = task_of(env).preset.radius
        up = (0.0, 0.0, radius + 0.1)
        for noise in (1.0, 0.0, 1.0, -1.0, 0.8):
            move(env, up, noise, 1)
        move(env, up, gentle_squeeze(env), 10)
        assert env._robot.gripping  # noqa: SLF001
        assert env.poses()["object"][0][2] - radius > 0.08
        move(env, up, 1.0, 2)  # a release said twice
        assert not env._robot.gripping  # noqa: SLF001
        move(env, up, 0.0, 15)
        assert env.poses()["object"][0][2] < radius + 0.01


def test_a_width_command_ends_a_band_grip() -> None:
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        rise, _ = scripted_grasp(env, gentle_squeeze(env))
        assert rise > 0.08 and env._robot.gripping  # noqa: SLF001
        arm = env.joint_state().positions[:7]
        for _ in range(10):  # a driver's joint command with a finger width: a move to open
            env.step_joint_targets(arm, Panda.MAX_FINGER_WIDTH)
        assert not env._robot.gripping  # noqa: SLF001
        assert env.finger_width() > 0.07


def test_an_open_hand_never_presses_on_the_fruit() -> None:
    with GoalEnvCore(TASK, soft_object="strawberry") as env:
        radius = task_of(env).preset.radius
        env.reset(seed=0, object_position=(0.0, 0.0, radius))
        move(env, (0.0, 0.0, radius + 0.08), 1.0, 10)
        obs, _ = move(env, (0.0, 0.0, radius), 1.0, 10, speed=0.3)
        width = obs["observation"][6]
        for g in (0.0, -0.2, -0.49, -0.3):
            obs, _ = move(env, (0.0, 0.0, radius), g, 3)
            assert obs["observation"][6] == pytest.approx(width, abs=1e-3)
            assert np.all(obs["observation"][19:21] == 0.0)


# --- the reward rule, without a simulator ------------------------------------------------------


def test_the_damage_term_is_carried_through_info_when_goals_are_relabelled() -> None:
    achieved = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    desired = np.zeros(3)
    damaged = np.array([False, False, True])
    reward_fn = rewards.make_reward_fn("sparse", 0.05, damage_penalty=1.0)
    np.testing.assert_array_equal(reward_fn(achieved, desired, {"damaged": damaged}), [0, -1, -1])
    # HER replaces the desired goal: the goal term changes, the damage term does not.
    relabelled = achieved[1]
    np.testing.assert_array_equal(
        reward_fn(achieved, relabelled, {"damaged": damaged}), [-1, 0, -2]
    )
    # Gymnasium's form: one info dict per step.
    per_step = [{"damaged": bool(flag)} for flag in damaged]
    np.testing.assert_array_equal(
        reward_fn(achieved, desired, per_step), reward_fn(achieved, desired, {"damaged": damaged})
    )
    # No damage information: the rigid reward.
    np.testing.assert_array_equal(reward_fn(achieved, desired, None), [0, -1, 0])
    np.testing.assert_array_equal(
        rewards.success_from_distance(rewards.goal_distance(achieved, desired), 0.05, damaged),
        [True, False, False],
    )


def test_bad_damage_information_is_refused() -> None:
    with pytest.raises(ValueError, match="damage_penalty"):
        rewards.make_reward_fn("sparse", 0.05, damage_penalty=-1.0)
    with pytest.raises(ValueError, match="do not fit"):
        rewards.compute_reward(
            np.zeros((3, 3)),
            np.zeros(3),
            {"damaged": np.zeros(2, dtype=bool)},
            reward_type="sparse",
            distance_threshold=0.05,
            damage_penalty=1.0,
        )


def test_the_gymnasium_env_serves_each_fruit_and_relabels_with_damage() -> None:
    import gymnasium

    import grasp_sim.gym_env  # noqa: F401 - registers the ids

    env = gymnasium.make("GraspSoftPickAndPlace-v0", soft_object="peach")
    try:
        spec = env.unwrapped.task_spec
        assert spec.task == TASK and spec.damage_penalty == SoftPickAndPlace.DAMAGE_PENALTY
        obs, _ = env.reset(seed=0)
        obs, reward, _, _, info = env.step(env.action_space.sample() * 0)
        assert env.unwrapped.backend.damage() == info["damage"]
        achieved = np.stack([obs["achieved_goal"]] * 2)
        infos = [{"damaged": False}, {"damaged": True}]
        relabelled = env.unwrapped.compute_reward(achieved, achieved, infos)
        np.testing.assert_array_equal(relabelled, [0.0, -1.0])
    finally:
        env.close()


def test_the_spec_says_which_gripper_channel_the_task_has() -> None:
    low, high = PRESETS["tomato"].grip_band
    with GoalEnvCore(TASK, soft_object="tomato") as env:
        assert (env.spec.gripper, env.spec.grip_band) == ("force_band", (low, high))
    # The band off: the rigid tasks' width channel, the fruit's band still named for its user.
    with GoalEnvCore(TASK, soft_object="tomato", force_band=False) as env:
        assert (env.spec.gripper, env.spec.grip_band) == ("width", (low, high))
    with GoalEnvCore("pick_and_place") as env:
        assert (env.spec.gripper, env.spec.grip_band) == ("width", None)
    with GoalEnvCore("push") as env:
        assert (env.spec.gripper, env.spec.grip_band) == ("none", None)
    with pytest.raises(ValueError, match="has no force band"):
        GoalEnvCore("pick_and_place", force_band=False)
    with pytest.raises(ValueError, match="force_band must be a bool"):
        GoalEnvCore(TASK, force_band="no")


def test_with_the_band_off_the_gripper_component_sets_a_width_and_can_crush() -> None:
    # What the band prevents: a width target inside the fruit is pressed with all the hand's
    # force, so a full closing command on a held tomato bruises it at once.
    with GoalEnvCore(TASK, soft_object="tomato", force_band=False) as env:
        radius = task_of(env).preset.radius
        env.reset(seed=0, object_position=(0.0, 0.0, radius))
        move(env, (0.0, 0.0, radius + 0.08), 1.0, 10)
        move(env, (0.0, 0.0, radius), 1.0, 10, speed=0.3)
        obs, info = move(env, (0.0, 0.0, radius), -0.01, 20, until=pads_touch)
        assert pads_touch(obs) and not info["damaged"]
        width = env.finger_width()
        _, info = move(env, (0.0, 0.0, radius), 0.0, 3)  # held where it is: the width stays
        assert abs(env.finger_width() - width) < 1e-3 and not info["damaged"]
        _, info = move(env, (0.0, 0.0, radius), -1.0, 5)
        assert info["damaged"]
