"""The scripted expert: its success on seeded in-process episodes, and what it accepts.

The success rates over more episodes (the numbers the documentation quotes)::

    python -m tests.unit.test_expert --episodes 100
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import grasp_sim.gym_env  # noqa: E402, F401
from grasp_interface.spec import ObservationField  # noqa: E402
from grasp_learner import expert as expert_module  # noqa: E402
from grasp_learner.expert import ScriptedExpert  # noqa: E402
from grasp_sim.gym_env import TASK_IDS  # noqa: E402
from grasp_sim.tasks import Push, Slide  # noqa: E402

# Seeds of the episodes below: none of them was used to tune the expert's constants.
FIRST_SEED = 500


def _make(task: str, control: str = "", **kwargs):
    env = gymnasium.make(f"Grasp{TASK_IDS[task]}{control}-v0", **kwargs)
    return env, env.unwrapped.task_spec, env.unwrapped.backend.observation_layout()


def outcomes(
    task: str, seeds: range, noise: float = 0.0, grip: float = expert_module.SOFT_GRIP, **kwargs
) -> tuple[float, float]:
    """The expert's success (at the last step; undamaged, for soft objects) and damage rate
    (0 for rigid objects) over one seeded episode per seed."""
    env, spec, layout = _make(task, **kwargs)
    expert = ScriptedExpert(spec, layout, noise=noise, rng=np.random.default_rng(0), grip=grip)
    successes, damaged = [], []
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            for _ in range(spec.max_episode_steps):
                obs, _, _, truncated, info = env.step(expert.act(obs))
            assert truncated  # the episode ran its full length
            successes.append(info["is_success"])
            damaged.append(bool(info.get("damaged", False)))
    finally:
        env.close()
    return float(np.mean(successes)), float(np.mean(damaged))


def success_rate(
    task: str, seeds: range, noise: float = 0.0, grip: float = expert_module.SOFT_GRIP, **kwargs
) -> float:
    """The expert's success over one seeded episode per seed (see :func:`outcomes`)."""
    return outcomes(task, seeds, noise, grip, **kwargs)[0]


@pytest.mark.parametrize(
    ("task", "episodes", "threshold"),
    [
        ("pick_and_place", 20, 0.9),
        ("push", 20, 0.85),
        ("slide", 20, 0.6),
        ("reach", 10, 1.0),
    ],
)
def test_the_expert_succeeds_on_seeded_episodes(task, episodes, threshold) -> None:
    rate = success_rate(task, range(FIRST_SEED, FIRST_SEED + episodes))
    print(f"{task}: expert success {rate:.2f} over {episodes} episodes")
    assert rate >= threshold


@pytest.mark.parametrize(
    ("fruit", "threshold"),
    [
        ("firm", 0.95),
        ("peach", 0.95),
        ("tomato", 0.95),
        ("tomato_harsh", 0.95),
        ("strawberry", 0.95),
        ("produce", 0.95),  # one of tomato, peach, strawberry per episode, in the band they share
    ],
)
def test_the_expert_picks_and_places_soft_fruit_unharmed(fruit: str, threshold: float) -> None:
    # Measured over 100 episodes (seeds 500-599) on the arm within the Panda's limits, in the
    # soft task's 100-step episodes, the force-band hand held at each band's low end, damage
    # judged on the pads' elastic force, the fingers wide open before the descent: 1.00 and no
    # damage on every preset, tomato_harsh (the 4.5 N puncture cap) too. Descending as soon as
    # it was above the fruit: tomato_harsh 0.90, peach 0.97; judged on the reported force, with
    # the probe's cap on the tomato: tomato 0.88; in 2 s episodes with the force channel before
    # the band: firm 0.86, tomato 0.79, peach 0.93, strawberry 0.82.
    rate = success_rate(
        "soft_pick_and_place",
        range(FIRST_SEED, FIRST_SEED + 20),
        soft_object=fruit,
    )
    print(f"soft_pick_and_place ({fruit}): expert success {rate:.2f} over 20 episodes")
    assert rate >= threshold


@pytest.mark.parametrize("fruit", ["tomato", "firm"])
def test_with_the_band_off_the_expert_closes_slowly_and_holds_by_width(fruit: str) -> None:
    # The width channel (the sim's force_band:=false): measured on seeds 500-519, tomato,
    # peach, strawberry and firm 1.00 without noise; the tomato with Gaussian action noise 0.05
    # 0.15 success and 0.45 damaged (1.00 and 0.00 with the band), with 0.2 none delivered.
    rate = success_rate(
        "soft_pick_and_place",
        range(FIRST_SEED, FIRST_SEED + 10),
        soft_object=fruit,
        force_band=False,
    )
    assert rate >= 0.9


def test_the_fingers_open_wide_before_they_descend_onto_a_fruit() -> None:
    # The peach episodes in which descending with the fingers half open (52 mm on its 60 mm)
    # pressed it to 33-37 N, past its pressure rule.
    for seed in (542, 549):
        success, damaged = outcomes(
            "soft_pick_and_place", range(seed, seed + 1), soft_object="peach"
        )
        assert (success, damaged) == (1.0, 0.0), seed


def test_exploration_noise_perturbs_but_does_not_break_pick_and_place() -> None:
    rate = success_rate("pick_and_place", range(FIRST_SEED, FIRST_SEED + 10), noise=0.1)
    print(f"pick_and_place, noise 0.1: expert success {rate:.2f} over 10 episodes")
    assert rate >= 0.7


def test_its_sizes_are_the_simulators() -> None:
    assert expert_module.CUBE_SIZE == Push.OBJECT_SIZE
    assert expert_module.PUCK_RADIUS == Slide.PUCK_RADIUS


def test_it_scales_its_actions_by_the_specs_action_scale() -> None:
    # A target 1 cm away along x: a step of the spec's scale, whatever the scale is.
    env, spec, layout = _make("reach")
    obs, _ = env.reset(seed=FIRST_SEED)
    env.close()
    goal = obs["observation"][:3] + np.array([0.01, 0.0, 0.0])
    obs = {**obs, "desired_goal": goal}
    for scale in (spec.arm_action_scale, 2.0 * spec.arm_action_scale):
        scaled = dataclasses.replace(spec, arm_action_scale=scale)
        action = ScriptedExpert(scaled, layout).act(obs)
        np.testing.assert_allclose(action, [0.01 / scale, 0.0, 0.0], atol=1e-9)


def test_actions_depend_on_the_observation_alone_and_batch_row_by_row() -> None:
    env, spec, layout = _make("pick_and_place")
    expert = ScriptedExpert(spec, layout)
    observations = []
    obs, _ = env.reset(seed=FIRST_SEED)
    for _ in range(20):  # long enough to reach the cube on the speed-limited arm
        observations.append(obs)
        obs, *_ = env.step(expert.act(obs))
    env.close()
    batch = {key: np.stack([o[key] for o in observations]) for key in observations[0]}
    actions = expert.act(batch)
    assert actions.shape == (20, 4) and np.all(np.abs(actions) <= 1.0)
    # A second expert, asked in reverse order, answers the same: nothing is carried over.
    again = ScriptedExpert(spec, layout)
    reversed_actions = [again.act(o) for o in reversed(observations)]
    np.testing.assert_array_equal(np.stack(reversed_actions[::-1]), actions)
    # The first steps open the fingers above the cube, later ones close them on it.
    assert actions[0, 3] == 1.0 and actions[-1, 3] == -1.0


def test_noise_is_seeded_and_keeps_actions_in_range() -> None:
    env, spec, layout = _make("push")
    obs, _ = env.reset(seed=FIRST_SEED)
    env.close()
    quiet = ScriptedExpert(spec, layout).act(obs)
    noisy = [
        ScriptedExpert(spec, layout, noise=0.5, rng=np.random.default_rng(7)).act(obs)
        for _ in range(2)
    ]
    np.testing.assert_array_equal(noisy[0], noisy[1])
    assert not np.array_equal(noisy[0], quiet)
    assert np.all(np.abs(noisy[0]) <= 1.0)


def test_disturbed_actions_come_with_the_experts_own_as_their_label() -> None:
    env, spec, layout = _make("pick_and_place")
    obs, _ = env.reset(seed=FIRST_SEED)
    env.close()
    quiet = ScriptedExpert(spec, layout).act(obs)
    label_only = ScriptedExpert(spec, layout).act_labelled(obs)
    np.testing.assert_array_equal(label_only[0], quiet)  # no noise: executed is the label
    np.testing.assert_array_equal(label_only[1], quiet)
    batch = {key: np.stack([value] * 400) for key, value in obs.items()}
    dart = ScriptedExpert(spec, layout, noise=0.2, random_eps=0.3, rng=np.random.default_rng(3))
    executed, labels = dart.act_labelled(batch)
    np.testing.assert_array_equal(labels, np.tile(quiet, (400, 1)))
    assert executed.shape == labels.shape and np.all(np.abs(executed) <= 1.0)
    # About 30 % of the rows are uniformly random; the rest lie near the label (sigma 0.2).
    far = np.any(np.abs(executed - labels) > 0.9, axis=1)
    assert 0.15 < far.mean() < 0.35
    near = np.abs(executed - labels)[~far]
    assert 0.1 < float(np.std(near)) < 0.2
    with pytest.raises(ValueError, match="random_eps"):
        ScriptedExpert(spec, layout, random_eps=1.5)


def test_it_refuses_what_it_cannot_drive() -> None:
    env, spec, layout = _make("push", "Joints")
    env.close()
    with pytest.raises(ValueError, match="'ee' control mode"):
        ScriptedExpert(spec, layout)
    env, spec, layout = _make("push")
    env.close()
    without_object = [field for field in layout if field.name != "object_position"]
    with pytest.raises(ValueError, match="lacks \\['object_position'\\]"):
        ScriptedExpert(spec, without_object)
    world = [
        ObservationField(f.name, f.start, f.stop, f.unit, "world" if f.frame else "")
        for f in layout
    ]
    with pytest.raises(ValueError, match="frame 'world'"):
        ScriptedExpert(spec, world)
    with pytest.raises(ValueError, match="noise"):
        ScriptedExpert(spec, layout, noise=-0.1)


def main() -> None:
    parser = argparse.ArgumentParser(description="The scripted expert's success per task.")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--noise", type=float, default=0.0)
    options = parser.parse_args()
    runs = [(task, {}) for task in ("pick_and_place", "push", "slide", "reach")] + [
        ("soft_pick_and_place", {"soft_object": fruit})
        for fruit in ("firm", "tomato", "tomato_harsh", "peach", "strawberry")
    ]
    for task, options_of_task in runs:
        started = time.perf_counter()
        seeds = range(FIRST_SEED, FIRST_SEED + options.episodes)
        rate, damage = outcomes(task, seeds, options.noise, **options_of_task)
        name = task + (f" ({options_of_task['soft_object']})" if options_of_task else "")
        print(
            f"{name:<32} success {rate:.2f}, damage {damage:.2f} over {options.episodes} episodes "
            f"(seeds {FIRST_SEED}..{FIRST_SEED + options.episodes - 1}, noise {options.noise}; "
            f"{time.perf_counter() - started:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
