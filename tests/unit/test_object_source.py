"""The learner's camera object source: the object's fields from estimates, never ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_interface.spec import TaskSpec, build_layout
from grasp_learner.object_source import (
    UNSEEN_POSITION,
    CameraObjectSource,
    Estimates,
    validate_object_source,
)

LAYOUT = build_layout(
    [
        ("ee_position", 3, "m", "panda_link0"),
        ("finger_width", 1, "m", ""),
        ("object_position", 3, "m", "panda_link0"),
        ("object_euler_xyz", 3, "rad", ""),
        ("object_linear_velocity", 3, "m/s", ""),
        ("object_angular_velocity", 3, "rad/s", ""),
        ("pad_normal_forces", 2, "N", ""),
    ]
)
SPEC = TaskSpec(
    task="soft_pick_and_place", reward_type="sparse", observation_dim=18, goal_dim=3,
    action_dim=4, control_dt=0.04,
)  # fmt: skip
TRUTH = np.array([0.5, 0.1, 0.03])


def _batch(n: int) -> dict[str, np.ndarray]:
    observation = np.arange(n * 18, dtype=np.float64).reshape(n, 18)
    observation[:, 4:7] = TRUTH
    return {
        "observation": observation,
        "achieved_goal": np.tile(TRUTH, (n, 1)),
        "desired_goal": np.ones((n, 3)),
        "damaged": np.zeros(n, dtype=bool),
    }


def _estimates(*rows) -> Estimates:
    seen = np.array([row is not None for row in rows])
    position = np.array([row if row is not None else [np.nan] * 3 for row in rows], dtype=float)
    return Estimates(seen, position)


def test_every_object_field_comes_from_the_estimates_and_the_truth_never_leaks() -> None:
    source = CameraObjectSource(SPEC, LAYOUT, 2)
    first = source.reset(_batch(2), _estimates([0.49, 0.11, 0.031], None))
    obs = first["observation"]
    np.testing.assert_allclose(obs[0, 4:7], [0.49, 0.11, 0.031])
    np.testing.assert_allclose(obs[1, 4:7], UNSEEN_POSITION)  # not seen yet: nothing known
    assert np.all(obs[:, 7:16] == 0.0)  # no orientation, no velocity on the first step
    assert obs.shape == (2, 18)  # the same layout: one policy acts on either source
    np.testing.assert_allclose(first["achieved_goal"][0], [0.49, 0.11, 0.031])
    # What the camera does not see is not ground truth either.
    np.testing.assert_array_equal(obs[:, 0:4], _batch(2)["observation"][:, 0:4])
    np.testing.assert_array_equal(obs[:, 16:18], _batch(2)["observation"][:, 16:18])
    assert not np.any(np.all(np.isclose(obs[:, 4:7], TRUTH), axis=1))

    second = source.step(_batch(2), _estimates([0.50, 0.11, 0.031], [0.3, 0.0, 0.03]))
    obs = second["observation"]
    np.testing.assert_allclose(obs[0, 10:13], [0.25, 0.0, 0.0])  # 1 cm in 0.04 s
    np.testing.assert_allclose(obs[1, 10:13], 0.0)  # first seen now: no earlier position
    held = source.step(_batch(2), _estimates(None, [0.31, 0.0, 0.03]))["observation"]
    np.testing.assert_allclose(held[0, 4:7], [0.50, 0.11, 0.031])  # held, not moving
    assert np.all(held[0, 10:13] == 0.0)
    np.testing.assert_allclose(held[1, 10:13], [0.25, 0.0, 0.0])
    assert (source.frames, source.frames_seen) == (6, 4)


def test_a_reset_forgets_the_earlier_episode_of_the_environments_that_reset() -> None:
    source = CameraObjectSource(SPEC, LAYOUT, 2)
    source.reset(_batch(2), _estimates([0.4, 0.0, 0.03], [0.6, 0.0, 0.03]))
    obs = source.reset(_batch(2), _estimates(None, None), rows=[0])["observation"]
    np.testing.assert_allclose(obs[0, 4:7], UNSEEN_POSITION)
    np.testing.assert_allclose(obs[1, 4:7], [0.6, 0.0, 0.03])  # still its episode


def test_a_field_no_estimate_stands_for_is_refused() -> None:
    leaky = [*LAYOUT, *build_layout([("object_mass", 1, "kg", "")], start=18)]
    spec = TaskSpec(
        task="soft_pick_and_place", reward_type="sparse", observation_dim=19, goal_dim=3,
        action_dim=4,
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"ground-truth field\(s\) \['object_mass'\]"):
        CameraObjectSource(spec, leaky, 1)
    reach = build_layout([("ee_position", 3, "m", "panda_link0")])
    reach_spec = TaskSpec(
        task="reach", reward_type="sparse", observation_dim=3, goal_dim=3, action_dim=3
    )
    with pytest.raises(ValueError, match="needs an 'object_position'"):
        CameraObjectSource(reach_spec, reach, 1)
    with pytest.raises(ValueError, match="object_source must be one of"):
        validate_object_source("lidar")
    source = CameraObjectSource(SPEC, LAYOUT, 2)
    with pytest.raises(ValueError, match="estimates for 2 environments"):
        source.step(_batch(2), _estimates([0.4, 0.0, 0.03]))


def test_the_launcher_gives_each_perception_node_the_task_s_object(monkeypatch) -> None:
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "scripts"))
    import run_local

    from grasp_sim.soft_objects import load_presets

    assert run_local.perception_params("pick_and_place", []) == []  # the node's default cube
    params = run_local.perception_params("soft_pick_and_place", ["soft_object:=peach"])
    radius = load_presets()["peach"].radius
    assert params[1::2] == [
        "object_shape:=sphere",
        f"object_size:={radius:g}",
        "object_colour:=[0.85,0.15,0.1]",
    ]
    refused = [("reach", []), ("slide", []), ("soft_pick_and_place", ["soft_object:=produce"])]
    for task, sim in refused:
        with pytest.raises(ValueError, match="--object-source camera"):
            run_local.perception_params(task, sim)


def test_a_held_object_moves_with_the_hand() -> None:
    # Where the perception node placed the object by the closed hand, its velocity is the
    # hand's own (the robot's proprioception), not the jitter of differenced estimates.
    layout = build_layout(
        [
            ("ee_position", 3, "m", "panda_link0"),
            ("ee_linear_velocity", 3, "m/s", ""),
            ("object_position", 3, "m", "panda_link0"),
            ("object_linear_velocity", 3, "m/s", ""),
        ]
    )
    spec = TaskSpec(
        task="pick_and_place", reward_type="sparse", observation_dim=12, goal_dim=3,
        action_dim=4, control_dt=0.04,
    )  # fmt: skip
    batch = {
        "observation": np.tile(np.r_[0.5, 0.0, 0.1, 0.2, -0.1, 0.3, np.zeros(6)], (2, 1)),
        "achieved_goal": np.zeros((2, 3)),
        "desired_goal": np.ones((2, 3)),
    }
    source = CameraObjectSource(spec, layout, 2)
    seen = np.array([True, True])
    source.reset(batch, Estimates(seen, np.array([[0.5, 0.0, 0.1]] * 2), np.array([True, False])))
    moved = np.array([[0.51, 0.0, 0.1], [0.51, 0.0, 0.1]])
    obs = source.step(batch, Estimates(seen, moved, np.array([True, False])))["observation"]
    np.testing.assert_allclose(obs[0, 9:12], [0.2, -0.1, 0.3])  # held: the hand's velocity
    np.testing.assert_allclose(obs[1, 9:12], [0.25, 0.0, 0.0])  # free: 1 cm in 0.04 s
    # Without a hand velocity in the layout, or without the held flags, it differences.
    plain = CameraObjectSource(SPEC, LAYOUT, 1)
    plain.reset(_batch(1), Estimates(np.array([True]), TRUTH[None], np.array([True])))
    step = plain.step(_batch(1), Estimates(np.array([True]), TRUTH[None] + [0.01, 0, 0]))
    np.testing.assert_allclose(step["observation"][0, 10:13], [0.25, 0.0, 0.0])
