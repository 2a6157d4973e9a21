"""The camera's appearance: light, colours and the pose error, drawn per episode."""

from __future__ import annotations

import colorsys
import dataclasses
import math
from collections.abc import Iterator

import numpy as np
import pytest

from grasp_sim.appearance import (
    NOMINAL,
    STEADY_LIGHTING,
    Appearance,
    AppearanceRanges,
    Lighting,
    turned_colour,
)
from grasp_sim.camera import Camera
from grasp_sim.camera_model import CameraConfig
from grasp_sim.physics import PyBullet
from grasp_sim.pybullet_backend import PyBulletBackend

SMALL = {"width": 48, "height": 40}
CREATED = {
    "object": (0.1, 0.1, 0.9, 1.0),
    "table": (0.95, 0.95, 0.95, 1.0),
    "plane": (0.15,) * 3 + (1.0,),
}
EYE, TARGET = (1.5, 0.0, 0.6), (0.6, 0.0, 0.0)  # base frame: in front of the table, looking down


@pytest.fixture
def scene() -> Iterator[PyBullet]:
    """A table top at z = 0 with a blue cube on it, lit from above."""
    server = PyBullet()
    server.create_box("table", (1.0, 1.0, 0.2), 0.0, (0.0, 0.0, -0.2), CREATED["table"])
    server.create_box("object", (0.03, 0.03, 0.03), 0.5, (0.0, 0.0, 0.03), CREATED["object"])
    yield server
    server.close()


def top_camera(**kwargs: object) -> CameraConfig:
    return CameraConfig(
        position=(0.0, 0.0, 0.6), target=(0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0), **SMALL, **kwargs
    )


def test_the_nominal_appearance_draws_the_frames_of_a_camera_without_one(scene: PyBullet) -> None:
    with Camera(scene, top_camera()) as camera:
        before = camera.capture()
        camera.set_appearance(Appearance())
        after = camera.capture()
    np.testing.assert_array_equal(before.rgb, after.rgb)
    np.testing.assert_array_equal(before.depth, after.depth)


def test_light_changes_the_colours_and_never_the_depth(scene: PyBullet) -> None:
    with Camera(scene, top_camera()) as camera:
        nominal = camera.capture()
        camera.set_appearance(
            Appearance(lighting=Lighting(direction=(1.0, 0.0, 0.3), ambient=0.3, diffuse=0.6))
        )
        lit = camera.capture()
    assert np.mean(np.any(lit.rgb != nominal.rgb, axis=2)) > 0.5
    np.testing.assert_array_equal(lit.depth, nominal.depth)


def test_shadows_darken_the_table_beside_a_block_away_from_the_light() -> None:
    server = PyBullet()
    try:
        server.create_box("table", (1.0, 1.0, 0.2), 0.0, (0.0, 0.0, -0.2), CREATED["table"])
        server.create_box("object", (0.05, 0.05, 0.15), 0.5, (0.0, 0.0, 0.15), CREATED["object"])
        config = CameraConfig(
            position=(0.0, 0.0, 1.2),
            target=(0.0, 0.0, 0.0),
            up=(1.0, 0.0, 0.0),
            width=64,
            height=64,
        )
        frames = {}
        with Camera(server, config) as camera:
            for shadows in (False, True):
                # From +x, 45 degrees up: the block's shadow falls 0.3 m long towards -x.
                light = Lighting(
                    direction=(1.0, 0.0, 1.0), ambient=0.4, diffuse=0.5, shadows=shadows
                )
                camera.set_appearance(Appearance(lighting=light))
                frames[shadows] = camera.capture()
    finally:
        server.close()
    np.testing.assert_array_equal(frames[True].depth, frames[False].depth)
    points = frames[False].depth
    table = np.abs(points - 1.2) < 1e-3
    brightness = {k: frame.rgb.astype(float).mean(axis=2) for k, frame in frames.items()}
    darker = table & (brightness[True] < brightness[False] - 1.0)
    # Image up is +x, the camera 1.2 m up with a 60 degree view: 0.69 m across 64 pixels.
    metres = 2.0 * 1.2 * math.tan(math.radians(30.0)) / 64
    rows, columns = np.nonzero(darker)
    x = (31.5 - rows) * metres
    y = (31.5 - columns) * metres
    assert darker.sum() > 40  # the shadow is there: about 0.1 m by 0.25 m of table
    assert np.all((x < -0.03) & (x > -0.38) & (np.abs(y) < 0.07))  # and nowhere else
    assert x.min() < -0.3  # the whole length of it
    # A shadowed pixel keeps its ambient share of the light: 0.4 / (0.4 + 0.5 cos 45).
    ratio = np.median(brightness[True][darker] / brightness[False][darker])
    assert ratio == pytest.approx(0.4 / (0.4 + 0.5 * math.cos(math.radians(45.0))), abs=0.06)


def test_colours_replace_the_created_ones_and_go_back(scene: PyBullet) -> None:
    with Camera(scene, top_camera()) as camera:
        nominal = camera.capture()
        camera.set_appearance(Appearance(colours={"object": (0.9, 0.1, 0.1, 1.0)}))
        red = camera.capture()
        camera.set_appearance(NOMINAL)
        back = camera.capture()
    centre = (SMALL["height"] // 2, SMALL["width"] // 2)
    assert nominal.rgb[centre][2] > nominal.rgb[centre][0]
    assert red.rgb[centre][0] > red.rgb[centre][2]
    np.testing.assert_array_equal(back.rgb, nominal.rgb)


def test_a_pose_error_moves_the_picture_and_not_the_published_pose(scene: PyBullet) -> None:
    with Camera(scene, top_camera()) as camera:
        pose = camera.optical_pose()
        nominal = camera.capture()
        camera.set_appearance(Appearance(camera_offset=(0.0, 0.0, 0.02, 0.0, 0.0, 0.0)))
        raised = camera.capture()
        moved_pose = camera.optical_pose()
    centre = (SMALL["height"] // 2, SMALL["width"] // 2)
    assert raised.depth[centre] == pytest.approx(nominal.depth[centre] + 0.02, abs=1e-3)
    for a, b in zip(pose, moved_pose, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_worker_process_draws_the_same_appearance(scene: PyBullet) -> None:
    appearance = AppearanceRanges(light=True, colours=True, camera_angle_error=2.0).sample(
        np.random.default_rng(3), CREATED
    )
    frames = []
    for worker in (False, True):
        with Camera(scene, top_camera(worker_process=worker)) as camera:
            camera.set_appearance(appearance)
            frames.append(camera.capture())
    np.testing.assert_array_equal(frames[0].rgb, frames[1].rgb)
    np.testing.assert_array_equal(frames[0].depth, frames[1].depth)


def test_samples_stay_within_the_documented_ranges() -> None:
    ranges = AppearanceRanges(
        light=True, colours=True, camera_position_error=0.02, camera_angle_error=2.0
    )
    rng = np.random.default_rng(0)
    object_hue = colorsys.rgb_to_hsv(*CREATED["object"][:3])[0]
    for _ in range(200):
        sample = ranges.sample(rng, CREATED)
        light = sample.lighting
        assert light is not None
        direction = np.asarray(light.direction)
        elevation = math.degrees(math.asin(direction[2] / np.linalg.norm(direction)))
        assert 30.0 - 1e-9 <= elevation <= 90.0
        assert 0.3 <= light.diffuse <= 0.6 and 0.3 <= light.ambient <= 0.6
        assert all(0.8 <= c <= 1.0 for c in light.colour)
        hue = colorsys.rgb_to_hsv(*sample.colours["object"][:3])[0]
        turn = (hue - object_hue + 0.5) % 1.0 - 0.5
        assert abs(turn) * 360.0 <= 10.0 + 1e-6
        table = np.asarray(sample.colours["table"][:3])
        assert np.all(table >= 0.6 - 1e-9) and np.all(table <= 1.0)
        assert 0.05 <= sample.colours["plane"][0] <= 0.3
        offset = np.asarray(sample.camera_offset)
        assert np.all(np.abs(offset[:3]) <= 0.02)
        assert np.all(np.abs(offset[3:]) <= math.radians(2.0))


def test_nothing_varies_by_default_and_shadows_alone_keep_one_light() -> None:
    assert not AppearanceRanges().varies and AppearanceRanges().nominal
    assert AppearanceRanges().sample(np.random.default_rng(0), CREATED) == NOMINAL
    shadows = AppearanceRanges(shadows=True)
    assert not shadows.varies and not shadows.nominal
    sample = shadows.sample(np.random.default_rng(0), CREATED)
    assert sample.lighting == dataclasses.replace(STEADY_LIGHTING, shadows=True)
    assert sample.colours == {} and sample.camera_offset == (0.0,) * 6


@pytest.mark.parametrize(
    "kwargs",
    [
        {"camera_position_error": 0.06},
        {"camera_position_error": -0.01},
        {"camera_angle_error": 6.0},
    ],
)
def test_out_of_range_errors_are_refused(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        AppearanceRanges(**kwargs)


def test_a_turned_colour_keeps_its_saturation_and_alpha() -> None:
    turned = turned_colour((0.9, 0.2, 0.1, 0.5), math.radians(10.0), 1.0)
    assert turned[3] == 0.5
    assert colorsys.rgb_to_hsv(*turned[:3])[1] == pytest.approx(
        colorsys.rgb_to_hsv(0.9, 0.2, 0.1)[1]
    )


def test_the_backend_draws_one_appearance_per_episode_from_its_seed() -> None:
    ranges = AppearanceRanges(light=True, colours=True, camera_position_error=0.02)

    def frames(appearance: AppearanceRanges | None, seeds: list[int]) -> list:
        backend = PyBulletBackend("pick_and_place", "sparse", appearance=appearance)
        try:
            backend.configure_camera(48, 40, 60.0, EYE, TARGET)
            taken = []
            for seed in seeds:
                obs = backend.reset(seed=seed)
                taken.append((backend.capture(), np.concatenate([obs[k] for k in sorted(obs)])))
            return taken
        finally:
            backend.close()

    varied = frames(ranges, [0, 1, 0])
    plain = frames(None, [0, 1, 0])
    assert np.any(varied[0][0].rgb != varied[1][0].rgb)
    np.testing.assert_array_equal(varied[0][0].rgb, varied[2][0].rgb)  # the same seed looks alike
    np.testing.assert_array_equal(varied[0][0].depth, varied[2][0].depth)
    assert np.any(varied[0][0].rgb != plain[0][0].rgb)
    for (_, a), (_, b) in zip(varied, plain, strict=True):
        np.testing.assert_array_equal(a, b)  # the physics never reads the appearance
