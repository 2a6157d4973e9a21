"""Behaviour of the simulated sensors: the RGB-D camera and the tactile finger pads."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from grasp_interface.backend import FingerReading
from grasp_runtime.params import load_defaults
from grasp_sim.camera import Camera
from grasp_sim.camera_model import FIDELITIES, CameraConfig, camera_intrinsics, linearize_depth
from grasp_sim.env import GoalEnvCore
from grasp_sim.physics import PyBullet
from grasp_sim.pybullet_backend import PyBulletBackend
from grasp_sim.robot import Panda
from grasp_sim.rotations import (
    OPTICAL_FROM_BODY,
    look_at_quaternion,
    optical_frame_quaternion,
    quaternion_multiply,
    quaternion_to_matrix,
)
from grasp_sim.tactile import TactileSensor

TABLE_TOP = 0.0
SMALL = {"width": 40, "height": 30}


@pytest.fixture
def sim() -> Iterator[PyBullet]:
    """A table top (z = 0) reaching beyond every view of the tests, and nothing else."""
    server = PyBullet()
    server.create_box("table", (4.0, 4.0, 0.2), 0.0, (0.0, 0.0, -0.2), (0.9, 0.9, 0.9, 1.0))
    yield server
    server.close()


def down_camera(altitude: float, **kwargs: object) -> CameraConfig:
    """A camera ``altitude`` metres above the table top, looking straight down."""
    return CameraConfig(
        position=(0.0, 0.0, TABLE_TOP + altitude),
        target=(0.0, 0.0, TABLE_TOP),
        up=(1.0, 0.0, 0.0),
        **kwargs,
    )


def random_quaternions(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# --- rotations and the optical frame -------------------------------------------------------------


def test_optical_frame_axes_follow_rep103() -> None:
    # Body frame = world frame: the optical z is the body x (forward), the optical x the body -y
    # (right) and the optical y the body -z (down).
    axes = quaternion_to_matrix(optical_frame_quaternion((0.0, 0.0, 0.0, 1.0)))
    np.testing.assert_allclose(axes[:, 0], [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(axes[:, 1], [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(axes[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        optical_frame_quaternion((0.0, 0.0, 0.0, 1.0)), [-0.5, 0.5, -0.5, 0.5]
    )


@pytest.mark.parametrize("body", list(random_quaternions(5)))
def test_optical_frame_is_the_body_frame_with_axes_renamed(body: np.ndarray) -> None:
    body_axes = quaternion_to_matrix(body)
    optical_axes = quaternion_to_matrix(optical_frame_quaternion(body))
    np.testing.assert_allclose(optical_axes[:, 2], body_axes[:, 0], atol=1e-12)
    np.testing.assert_allclose(optical_axes[:, 0], -body_axes[:, 1], atol=1e-12)
    np.testing.assert_allclose(optical_axes[:, 1], -body_axes[:, 2], atol=1e-12)
    assert optical_frame_quaternion(body)[3] >= 0.0


def test_optical_frame_quaternion_accepts_unnormalised_input() -> None:
    q = random_quaternions(1, seed=3)[0]
    np.testing.assert_allclose(optical_frame_quaternion(3.0 * q), optical_frame_quaternion(q))


def test_quaternion_product_composes_rotations() -> None:
    a, b = random_quaternions(2, seed=1)
    np.testing.assert_allclose(
        quaternion_to_matrix(quaternion_multiply(a, b)),
        quaternion_to_matrix(a) @ quaternion_to_matrix(b),
        atol=1e-12,
    )
    np.testing.assert_allclose(
        quaternion_to_matrix(OPTICAL_FROM_BODY) @ quaternion_to_matrix(OPTICAL_FROM_BODY).T,
        np.eye(3),
        atol=1e-12,
    )


def test_look_at_points_x_at_the_target_and_z_up() -> None:
    position, target = np.array([1.0, 0.5, 0.8]), np.array([-0.2, 0.1, 0.0])
    axes = quaternion_to_matrix(look_at_quaternion(position, target, (0.0, 0.0, 1.0)))
    forward = (target - position) / np.linalg.norm(target - position)
    np.testing.assert_allclose(axes[:, 0], forward, atol=1e-12)
    assert abs(axes[2, 1]) < 1e-12  # y stays horizontal
    assert axes[2, 2] > 0.0  # z leans up


def test_look_straight_down_makes_the_optical_axis_point_down() -> None:
    config = down_camera(0.5)
    axes = quaternion_to_matrix(optical_frame_quaternion(config.body_orientation()))
    np.testing.assert_allclose(axes[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    # The top of the image (optical -y) leans towards the world +x given as "up".
    np.testing.assert_allclose(-axes[:, 1], [1.0, 0.0, 0.0], atol=1e-12)


def test_camera_reports_the_configured_optical_pose(sim: PyBullet) -> None:
    orientation = tuple(random_quaternions(1, seed=7)[0])
    config = CameraConfig(position=(0.3, -0.2, 0.9), orientation=orientation, **SMALL)
    with Camera(sim, config) as camera:
        position, quaternion = camera.optical_pose()
        assert camera.frame_id == "camera_color_optical_frame"
    np.testing.assert_allclose(position, config.position)
    np.testing.assert_allclose(quaternion, optical_frame_quaternion(orientation))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"width": 0},
        {"fov_deg": 180.0},
        {"near": 0.0},
        {"near": 2.0, "far": 1.0},
        {"fidelity": "photoreal"},
        {"target": (0.9, 0.0, 0.6)},  # the default position
        {"up": (-1.05, 0.0, -0.55)},  # along the default view direction
        {"orientation": (0.0, 0.0, 0.0, 0.0)},
        {"worker_cpu": -1},
    ],
)
def test_invalid_configurations_are_rejected(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        CameraConfig(**kwargs)


# --- intrinsics ----------------------------------------------------------------------------------


@pytest.mark.parametrize(("width", "height", "fov"), [(128, 128, 60.0), (64, 48, 45.0)])
def test_intrinsics_follow_the_field_of_view_and_size(width: int, height: int, fov: float) -> None:
    info = camera_intrinsics(CameraConfig(width=width, height=height, fov_deg=fov))
    f = (height / 2.0) / math.tan(math.radians(fov) / 2.0)
    assert info.fx == pytest.approx(f) and info.fy == pytest.approx(f)
    assert (info.cx, info.cy) == ((width - 1) / 2.0, (height - 1) / 2.0)
    assert (info.width, info.height, info.distortion_model) == (width, height, "plumb_bob")
    np.testing.assert_array_equal(info.k, [[f, 0.0, info.cx], [0.0, f, info.cy], [0, 0, 1]])
    np.testing.assert_array_equal(info.p, np.hstack((info.k, np.zeros((3, 1)))))
    np.testing.assert_array_equal(info.r, np.eye(3))
    np.testing.assert_array_equal(info.d, np.zeros(5))


def test_every_pixel_back_projects_onto_the_table_plane(sim: PyBullet) -> None:
    # A tilted, rolled camera sees the table top at a different depth in every pixel: the depth
    # image, the optical pose and the intrinsics must agree to well under a millimetre.
    config = CameraConfig(
        width=48,
        height=36,
        fov_deg=40.0,
        position=(0.3, 0.3, 0.5),
        target=(-0.2, -0.15, 0.0),
        up=(0.3, -0.2, 1.0),
        far=10.0,
        fidelity="visual",
    )
    with Camera(sim, config) as camera:
        depth = camera.capture().depth
        info = camera.intrinsics()
        position, quaternion = camera.optical_pose()
    u, v = np.meshgrid(np.arange(info.width), np.arange(info.height))
    rays = np.stack(((u - info.cx) / info.fx, (v - info.cy) / info.fy, np.ones(u.shape)), -1)
    world_z = rays @ quaternion_to_matrix(quaternion)[2]
    expected = (TABLE_TOP - position[2]) / world_z
    np.testing.assert_allclose(depth, expected, atol=5e-4)


# --- frames --------------------------------------------------------------------------------------


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_frames_have_the_configured_shapes_and_types(fidelity: str) -> None:
    with GoalEnvCore("reach") as env:
        env.reset(seed=0)
        with Camera(env._sim, CameraConfig(fidelity=fidelity, **SMALL)) as camera:
            frame = camera.capture()
    assert frame.rgb.shape == (30, 40, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (30, 40) and frame.depth.dtype == np.float32
    assert frame.rgb.flags.c_contiguous and frame.depth.flags.c_contiguous
    assert np.all(frame.depth > 0.0) and np.all(frame.depth <= CameraConfig().far * 1.0001)


@pytest.mark.parametrize("altitude", [0.3, 0.75])
def test_depth_of_the_table_seen_from_above_is_the_camera_height(
    sim: PyBullet, altitude: float
) -> None:
    with Camera(sim, down_camera(altitude, **SMALL)) as camera:
        depth = camera.capture().depth
    np.testing.assert_allclose(depth, altitude, atol=1e-3)


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_depth_of_a_cube_on_the_table(sim: PyBullet, fidelity: str) -> None:
    side = 0.1
    sim.create_box("cube", (side / 2,) * 3, 0.5, (0.0, 0.0, side / 2), (0.8, 0.1, 0.1, 1.0))
    with Camera(sim, down_camera(0.6, fidelity=fidelity, width=41, height=41)) as camera:
        frame = camera.capture()
    assert frame.depth[20, 20] == pytest.approx(0.6 - side, abs=1e-3)
    assert frame.depth[0, 0] == pytest.approx(0.6, abs=1e-3)
    red = (frame.rgb[:, :, 0] > 100) & (frame.rgb[:, :, 1] < 60)
    assert red[20, 20] and not red[0, 0]
    # The cube spans about side / (2 * 0.5 * tan(30 deg)) of the image width at its top.
    expected_width = 41 * side / (2 * (0.6 - side) * math.tan(math.radians(30)))
    assert abs(red[20].sum() - expected_width) <= 2


def test_linearised_depth_inverts_the_perspective_depth_buffer() -> None:
    near, far = 0.05, 3.0
    distance = np.array([0.05, 0.3, 1.0, 3.0])
    z = (far + near - 2 * far * near / distance) / (far - near) / 2 + 0.5
    np.testing.assert_allclose(linearize_depth(z, near, far), distance, rtol=1e-6)


def test_cached_background_changes_no_pixel() -> None:
    with GoalEnvCore("reach") as env:
        env.reset(seed=4)
        for _ in range(5):
            env.step(np.array([0.5, -0.3, 0.2]))
        frames = []
        for cache in (True, False):
            config = CameraConfig(fidelity="visual", cache_background=cache, **SMALL)
            with Camera(env._sim, config) as camera:
                frames.append(camera.capture())
    # Drawing a window of the image instead of all of it rounds the last float bits differently.
    assert np.mean(np.any(frames[0].rgb != frames[1].rgb, axis=2)) < 0.005
    np.testing.assert_allclose(frames[0].depth, frames[1].depth, atol=1e-4)


def test_simplified_robot_looks_mostly_like_the_detailed_one() -> None:
    with GoalEnvCore("reach") as env:
        env.reset(seed=0)
        depths = {}
        for fidelity in FIDELITIES:
            with Camera(env._sim, CameraConfig(fidelity=fidelity, width=64, height=64)) as cam:
                depths[fidelity] = cam.capture().depth
    for fidelity in ("collision", "primitive"):
        assert np.mean(np.abs(depths[fidelity] - depths["visual"]) < 0.01) > 0.85


def test_frames_follow_the_robot_and_teleported_bodies() -> None:
    with GoalEnvCore("reach") as env:
        env.reset(seed=0)
        # A massless, opaque body: drawn into the cached background.
        env._sim.create_box("post", (0.02, 0.02, 0.1), 0.0, (0.0, 0.0, 0.1), (0.9, 0.6, 0.1, 1.0))
        with Camera(env._sim, CameraConfig()) as camera:
            first = camera.capture()
            again = camera.capture()
            np.testing.assert_array_equal(first.depth, again.depth)
            for _ in range(10):
                env.step(np.array([1.0, 1.0, 1.0]))
            moved = camera.capture()
            assert not np.array_equal(first.depth, moved.depth)
            # Teleporting a background body redraws the background.
            env._sim.set_base_pose("post", (0.0, 0.1, 0.1))
            post_moved = camera.capture()
            env._sim.set_base_pose("post", (5.0, 5.0, -3.0))
            post_gone = camera.capture()
            # The translucent goal marker is not drawn at all: a robot's camera sees no goal.
            env._sim.set_base_pose("goal", (0.0, 0.0, 0.2))
            marker_here = camera.capture()
            env._sim.set_base_pose("goal", (0.1, -0.1, 0.1))
            marker_there = camera.capture()
    assert not np.array_equal(post_moved.rgb, post_gone.rgb)
    assert not np.array_equal(post_moved.depth, post_gone.depth)
    np.testing.assert_array_equal(marker_here.rgb, marker_there.rgb)
    np.testing.assert_array_equal(marker_here.depth, marker_there.depth)


def test_bodies_added_after_the_camera_are_drawn(sim: PyBullet) -> None:
    with Camera(sim, down_camera(0.5, **SMALL)) as camera:
        before = camera.capture()
        sim.create_box("cube", (0.05, 0.05, 0.05), 0.1, (0.0, 0.0, 0.05), (0.1, 0.1, 0.9, 1.0))
        after = camera.capture()
    assert before.depth[15, 20] == pytest.approx(0.5, abs=1e-3)
    assert after.depth[15, 20] == pytest.approx(0.4, abs=1e-3)


def test_request_and_collect_return_the_frame_of_the_requested_state() -> None:
    with GoalEnvCore("reach") as env:
        env.reset(seed=0)
        with Camera(env._sim, CameraConfig(**SMALL)) as camera:
            with pytest.raises(RuntimeError):
                camera.collect()
            expected = camera.capture()
            camera.request()
            for _ in range(5):
                env.step(np.array([1.0, 0.0, -1.0]))
            frame = camera.collect()
    np.testing.assert_array_equal(frame.depth, expected.depth)
    np.testing.assert_array_equal(frame.rgb, expected.rgb)


def test_a_worker_process_draws_the_same_frames() -> None:
    rng = np.random.default_rng(0)
    with GoalEnvCore("reach") as env:
        env.reset(seed=1)
        local = Camera(env._sim, CameraConfig(**SMALL))
        worker = Camera(env._sim, CameraConfig(worker_process=True, **SMALL))
        try:
            for step in range(8):
                worker.request()
                expected = local.capture()
                env.step(rng.uniform(-1.0, 1.0, env.spec.action_dim))
                frame = worker.collect()
                np.testing.assert_array_equal(frame.rgb, expected.rgb, err_msg=f"step {step}")
                np.testing.assert_array_equal(frame.depth, expected.depth)
        finally:
            local.close()
            worker.close()
            worker.close()
    with pytest.raises(RuntimeError):
        worker.capture()


def test_rendering_leaves_the_physics_bit_identical() -> None:
    def rollout(sensing: bool) -> np.ndarray:
        rng = np.random.default_rng(5)
        with GoalEnvCore("pick_and_place") as env:
            cameras = (
                [Camera(env._sim, CameraConfig(fidelity=f, **SMALL)) for f in FIDELITIES]
                if sensing
                else []
            )
            tactile = TactileSensor(env._sim) if sensing else None
            states = []
            for episode in range(2):
                obs = env.reset(seed=episode)
                for _ in range(30):
                    for camera in cameras:
                        camera.capture()
                    if tactile is not None:
                        tactile.read()
                    states.append(np.concatenate([obs[k] for k in sorted(obs)]))
                    states.append(env.joint_state().positions)
                    obs, *_ = env.step(rng.uniform(-1.0, 1.0, env.spec.action_dim))
            for camera in cameras:
                camera.close()
            return np.concatenate(states)

    np.testing.assert_array_equal(rollout(sensing=True), rollout(sensing=False))


def test_backend_camera_is_placed_in_the_base_frame_and_keeps_its_view() -> None:
    defaults = load_defaults("grasp_env_server", "server.yaml")
    eye, target = defaults["camera_eye"], defaults["camera_target"]
    backend = PyBulletBackend("push", "sparse")
    try:
        backend.reset(seed=0)
        model = backend.configure_camera(40, 30, defaults["camera_fov"], eye, target)
        frame = backend.capture()
        # The view server.yaml gave in the world frame before it was given in the base frame.
        fov = defaults["camera_fov"]
        world = CameraConfig(position=(0.9, 0.0, 0.6), target=(0.0, 0.0, 0.1), fov_deg=fov, **SMALL)
        with Camera(backend._env.sim, world) as camera:
            expected = camera.capture()
            position, orientation = camera.optical_pose()
    finally:
        backend.close()
    np.testing.assert_allclose(model.position, eye)
    np.testing.assert_allclose(model.position, position + (0.6, 0.0, 0.0))
    np.testing.assert_allclose(model.orientation, orientation)  # the frames are not rotated
    np.testing.assert_array_equal(frame.rgb, expected.rgb)
    np.testing.assert_array_equal(frame.depth, expected.depth)


def test_the_default_fidelity_draws_the_pandas_silhouette() -> None:
    """Collision shapes (the default) trace the visual meshes' outline far closer than one box
    per link does, at the cost of boxes rather than of the visual meshes."""
    assert load_defaults("grasp_env_server", "server.yaml")["camera_fidelity"] == "collision"
    assert CameraConfig().fidelity == "collision"
    backend = PyBulletBackend("pick_and_place", "sparse")
    depth = {}
    try:
        backend.reset(seed=1)
        for fidelity in FIDELITIES:
            # From the robot's side, where the arm fills much of the image.
            backend.configure_camera(96, 96, 60.0, (0.9, 0.5, 0.6), (0.1, 0.0, 0.3), fidelity)
            assert backend._camera._config.fidelity == fidelity  # noqa: SLF001
            depth[fidelity] = backend.capture().depth
    finally:
        backend.close()
    # Pixels where a fidelity's surface lies more than 1 cm off the visual meshes' (the still
    # scene is drawn alike in all three, so these are the robot's outline and shading).
    off = {f: np.mean(np.abs(depth[f] - depth["visual"]) > 0.01) for f in FIDELITIES}
    assert off["primitive"] > 0.01, off  # the boxes show
    assert off["collision"] < 0.5 * off["primitive"], off


# --- tactile -------------------------------------------------------------------------------------


@pytest.fixture
def gripper() -> Iterator[tuple[PyBullet, Panda]]:
    """A Panda in free space (no table) with its fingers wide open."""
    server = PyBullet()
    robot = Panda(server, block_gripper=False)
    robot.set_finger_target(Panda.MAX_FINGER_WIDTH, Panda.FINGER_FORCE)
    for _ in range(10):
        server.step()
    yield server, robot
    server.close()


def test_tactile_reads_zero_without_contact(gripper: tuple[PyBullet, Panda]) -> None:
    sim, _ = gripper
    readings = TactileSensor(sim).read()
    assert [r.name for r in readings] == ["panda_finger_joint1", "panda_finger_joint2"]
    for reading in readings:
        assert isinstance(reading, FingerReading)
        assert reading.contact_count == 0 and reading.normal_force == 0.0
        np.testing.assert_array_equal(reading.lateral_force, np.zeros(3))
        np.testing.assert_array_equal(reading.centroid, np.zeros(3))


def test_tactile_feels_a_cube_squeezed_between_the_pads(gripper: tuple[PyBullet, Panda]) -> None:
    sim, robot = gripper
    pads = sim.get_com_frames(Panda.BODY_NAME, list(Panda.FINGER_JOINTS))[0]
    half, mass, grip = 0.02, 0.1, 20.0
    centre = pads.mean(axis=0) - (0.0, 0.0, 0.01)
    sim.create_box("cube", (half,) * 3, mass, centre, (0.8, 0.1, 0.1, 1.0), lateral_friction=1.0)
    robot.set_finger_target(0.0, grip)
    for _ in range(20):
        sim.step()
    readings = TactileSensor(sim).read()
    pads = sim.get_com_frames(Panda.BODY_NAME, list(Panda.FINGER_JOINTS))[0]
    cube = sim.get_base_pose("cube")[0]
    closing = (pads[1] - pads[0]) / np.linalg.norm(pads[1] - pads[0])
    for reading in readings:
        assert reading.contact_count > 0
        # The motors press with their force limit; the pads hold the cube against gravity.
        assert reading.normal_force == pytest.approx(grip, rel=0.2)
        # The centroid lies between the pads, on a face of the cube.
        along = (reading.centroid - pads[0]) @ closing
        assert 0.0 < along < np.linalg.norm(pads[1] - pads[0])
        assert abs((reading.centroid - cube) @ closing) == pytest.approx(half, abs=3e-3)
        assert np.all(np.isfinite(reading.centroid))
    # Friction on the pads is the cube's weight, pulling them down.
    lift = sum(reading.lateral_force for reading in readings)[2]
    assert -1.2 * mass * 9.81 < lift < -0.5 * mass * 9.81


def test_tactile_needs_two_finger_links(gripper: tuple[PyBullet, Panda]) -> None:
    with pytest.raises(ValueError):
        TactileSensor(gripper[0], finger_links=(9,))
