"""The perception core: the object's position from RGB-D frames, on synthetic frames with known
poses (ray-cast here, exact) and on the simulator's own renders; "not seen", occlusion and the
covariance's honesty.
"""

from __future__ import annotations

import numpy as np
import pytest
from grasp_perception.estimator import (
    CameraView,
    ObjectEstimator,
    ObjectModel,
    PerceptionConfig,
    back_project,
)
from grasp_perception.hand import HandModel, fuse, hand_estimate
from grasp_perception.kinematics import ARM_JOINTS, hand_frame, tcp_and_closing_axis
from grasp_perception.pipeline import HandState, Pipeline
from scipy.spatial.transform import Rotation

TABLE = (0.95, 0.95, 0.95)
RED = (0.85, 0.15, 0.1)
BLUE = (0.1, 0.1, 0.9)
GREY = (0.5, 0.5, 0.5)
EYE = (1.5, 0.0, 0.6)
TARGET = (0.6, 0.0, 0.1)


def look_at(eye, target, size: int = 128, fov_deg: float = 60.0) -> CameraView:
    """The optical frame (z forward, x right, y down) at ``eye`` looking at ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    f = (size / 2) / np.tan(np.radians(fov_deg) / 2)
    c = (size - 1) / 2
    k = (f, 0.0, c, 0.0, f, c, 0.0, 0.0, 1.0)
    quaternion = Rotation.from_matrix(np.column_stack((x, y, z))).as_quat()
    return CameraView(k, tuple(eye), tuple(quaternion), far=3.0)


def ray_cast(view: CameraView, shapes, size: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """An exact RGB-D frame of the table (z = 0) and ``shapes``: ("sphere", centre, radius,
    colour) or ("box", centre, half extents, colour[, yaw]), a box level and turned by ``yaw``
    about the vertical.
    """
    k = np.reshape(view.k, (3, 3))
    rows, cols = np.indices((size, size), dtype=float)
    rays = np.stack(
        ((cols - k[0, 2]) / k[0, 0], (rows - k[1, 2]) / k[1, 1], np.ones_like(rows)), axis=-1
    )
    rotation = Rotation.from_quat(view.orientation).as_matrix()
    directions = rays @ rotation.T  # scaled so that t is the optical depth
    origin = np.asarray(view.position)
    depth = np.full((size, size), view.far)
    rgb = np.zeros((size, size, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[2] / directions[..., 2]
        hit = (t > 0) & (t < depth)
        depth[hit], rgb[hit] = t[hit], TABLE
        for kind, centre, extent, colour, *turn in shapes:
            offset = origin - np.asarray(centre)
            if kind == "sphere":
                a = (directions**2).sum(-1)
                b = 2 * (directions @ offset)
                disc = b**2 - 4 * a * ((offset**2).sum() - extent**2)
                t = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
                hit = (disc >= 0) & (t > 0) & (t < depth)
            else:
                # In the box's own frame it is axis-aligned.
                into = Rotation.from_euler("z", turn[0] if turn else 0.0).as_matrix()
                local_offset, local = offset @ into, directions @ into
                low = (-np.asarray(extent) - local_offset) / local
                high = (np.asarray(extent) - local_offset) / local
                near = np.minimum(low, high).max(-1)
                far = np.maximum(low, high).min(-1)
                t = near
                hit = (near <= far) & (near > 0) & (t < depth)
            depth[hit], rgb[hit] = t[hit], colour
    return (rgb * 255).round().astype(np.uint8), depth.astype(np.float32)


SPHERE = ObjectModel("sphere", 0.03, RED)
CUBE = ObjectModel("box", 0.04, BLUE)


@pytest.mark.parametrize("centre", [(0.6, 0.0, 0.03), (0.5, 0.12, 0.03), (0.7, -0.1, 0.15)])
def test_a_sphere_is_found_where_it_is(centre):
    view = look_at(EYE, TARGET)
    rgb, depth = ray_cast(view, [("sphere", centre, 0.03, RED)])
    estimate = ObjectEstimator(SPHERE).estimate(rgb, depth, view)
    assert estimate.seen and estimate.pixels >= 20
    error = np.linalg.norm(estimate.position - centre)
    assert error < 0.0015, (estimate.position, centre)
    # The covariance speaks of millimetres, not of metres or of nothing.
    sigma = np.sqrt(np.diag(estimate.covariance))
    assert np.all(sigma > 1e-5) and np.all(sigma < 0.01)


def test_a_cube_on_the_table_is_found_where_it_is_whatever_its_yaw():
    view = look_at(EYE, TARGET)
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(30):  # where episodes start it (x 0.45-0.75, y -0.15-0.15 m), any yaw
        centre = np.array([rng.uniform(0.45, 0.75), rng.uniform(-0.15, 0.15), 0.02])
        cube = ("box", centre, (0.02, 0.02, 0.02), BLUE, rng.uniform(0.0, np.pi))
        estimate = ObjectEstimator(CUBE).estimate(*ray_cast(view, [cube]), view)
        assert estimate.seen
        errors.append(np.linalg.norm(estimate.position - centre))
    assert np.median(errors) <= 0.004 and max(errors) <= 0.012, np.round(errors, 4)


def test_back_projection_inverts_the_pinhole():
    view = look_at(EYE, TARGET)
    rgb, depth = ray_cast(view, [])
    points, valid = back_project(depth, view)
    # Every pixel that sees the table sees a point on its plane.
    assert valid.sum() > 0.3 * valid.size
    np.testing.assert_allclose(points[valid][:, 2], 0.0, atol=1e-5)


def test_no_object_is_not_seen_and_says_why():
    view = look_at(EYE, TARGET)
    rgb, depth = ray_cast(view, [])
    estimate = ObjectEstimator(SPHERE).estimate(rgb, depth, view)
    assert not estimate.seen and estimate.pixels == 0
    assert np.isnan(estimate.position).all() and np.isnan(estimate.covariance).all()
    assert "no pixel" in estimate.reason


def test_an_occluded_object_is_not_seen_and_a_half_hidden_one_is_less_certain():
    view = look_at(EYE, TARGET)
    centre = (0.6, 0.0, 0.03)
    sphere = ("sphere", centre, 0.03, RED)
    # A grey box between the camera and the fruit: the hand, or the arm.
    wall = ("box", (0.9, 0.0, 0.15), (0.02, 0.1, 0.15), GREY)
    rgb, depth = ray_cast(view, [sphere, wall])
    hidden = ObjectEstimator(SPHERE).estimate(rgb, depth, view)
    assert not hidden.seen
    whole = ObjectEstimator(SPHERE).estimate(*ray_cast(view, [sphere]), view)
    half = ("box", (0.9, 0.05, 0.15), (0.02, 0.05, 0.15), GREY)
    partly = ObjectEstimator(SPHERE).estimate(*ray_cast(view, [sphere, half]), view)
    assert partly.seen and partly.pixels < whole.pixels
    assert np.linalg.norm(partly.position - centre) < 0.003
    assert np.trace(partly.covariance) > np.trace(whole.covariance)


def test_other_colours_and_the_table_are_not_the_object():
    view = look_at(EYE, TARGET)
    # A green goal marker and a grey part of the arm, no red fruit.
    rgb, depth = ray_cast(
        view,
        [
            ("sphere", (0.6, 0.1, 0.1), 0.03, (0.1, 0.9, 0.1)),
            ("box", (0.5, -0.1, 0.1), (0.03, 0.03, 0.1), GREY),
        ],
    )
    assert not ObjectEstimator(SPHERE).estimate(rgb, depth, view).seen


def test_a_dimmer_light_changes_little():
    view = look_at(EYE, TARGET)
    centre = (0.6, 0.05, 0.03)
    rgb, depth = ray_cast(view, [("sphere", centre, 0.03, RED)])
    dim = (rgb * 0.55).astype(np.uint8)
    estimate = ObjectEstimator(SPHERE).estimate(dim, depth, view)
    assert estimate.seen and np.linalg.norm(estimate.position - centre) < 0.002


def test_a_farther_camera_is_less_certain():
    centre = (0.6, 0.0, 0.03)
    near_view = look_at(EYE, TARGET)
    far_view = look_at((2.4, 0.0, 0.9), TARGET)
    shapes = [("sphere", centre, 0.03, RED)]
    near = ObjectEstimator(SPHERE).estimate(*ray_cast(near_view, shapes), near_view)
    far = ObjectEstimator(SPHERE).estimate(*ray_cast(far_view, shapes), far_view)
    assert far.pixels < near.pixels
    assert np.trace(far.covariance) > np.trace(near.covariance)


def test_bad_input_is_refused_with_a_clear_error():
    view = look_at(EYE, TARGET)
    estimator = ObjectEstimator(SPHERE)
    with pytest.raises(ValueError, match="registered to depth"):
        estimator.estimate(np.zeros((4, 4, 3), np.uint8), np.zeros((5, 4), np.float32), view)
    with pytest.raises(ValueError, match="shape must be"):
        ObjectModel("cone", 0.03, RED)
    with pytest.raises(ValueError, match="positive length"):
        ObjectModel("sphere", float("nan"), RED)
    with pytest.raises(ValueError, match="colour"):
        ObjectModel("sphere", 0.03, (0.0, 0.0, 0.0))
    # NaN depth is a pixel that saw nothing, not a point.
    rgb, depth = ray_cast(view, [("sphere", (0.6, 0.0, 0.03), 0.03, RED)])
    depth[:, :] = np.nan
    assert not estimator.estimate(rgb, depth, view).seen


def _sim_object(soft_object: str | None) -> tuple[ObjectModel, float]:
    """The simulator's object as the estimator is told of it, and its width between the
    fingers: the 4 cm cube, or the preset's sphere."""
    from grasp_sim.soft_objects import load_presets
    from grasp_sim.tasks import FRUIT_COLOUR, OBJECT_COLOUR

    if soft_object is None:
        return ObjectModel("box", 0.04, OBJECT_COLOUR[:3]), 0.04
    radius = load_presets()[soft_object].radius
    return ObjectModel("sphere", radius, FRUIT_COLOUR[:3]), 2 * radius


@pytest.mark.parametrize("depth_noise", [False, True])
@pytest.mark.parametrize(
    ("task", "soft_object"), [("pick_and_place", None), ("soft_pick_and_place", "tomato")]
)
def test_the_simulator_s_renders_give_the_object_within_millimetres(task, soft_object, depth_noise):
    # The simulator's own camera (the contract's default view), object at rest where episodes
    # start it: the estimate against the simulator's ground truth; with the depth of a
    # D435-class camera (noise, holes at edges) too.
    from grasp_sim.pybullet_backend import PyBulletBackend

    model, _ = _sim_object(soft_object)
    backend = PyBulletBackend(
        task, "sparse", "ee", soft_object=soft_object, depth_noise=depth_noise
    )
    try:
        camera = backend.configure_camera(128, 128, 60.0, EYE, TARGET)
        view = CameraView(camera.k, camera.position, camera.orientation, far=3.0)
        estimator = ObjectEstimator(model)
        errors, within = [], []
        for seed in range(20):
            backend.reset(seed=seed)
            images = backend.capture()
            estimate = estimator.estimate(images.rgb, images.depth, view)
            truth = backend.poses()["object"][0]
            assert estimate.seen, (seed, estimate.reason)
            errors.append(np.linalg.norm(estimate.position - truth))
            # The covariance is one: positive definite, no axis looser than a few pixels'
            # footprint (about 9 mm at the object), and it owns the error (the 99.7 % bound of
            # a chi-square of 3 degrees of freedom).
            variances = np.linalg.eigvalsh(estimate.covariance)
            assert variances.min() > 0.0 and variances.max() < 0.015**2, (seed, variances)
            error = estimate.position - truth
            within.append(error @ np.linalg.solve(estimate.covariance, error) <= 14.16)
            if depth_noise:
                assert np.isnan(images.depth).any()  # holes beside the object's edges
    finally:
        backend.close()
    print(f"{task} depth noise {depth_noise}: median {np.median(errors) * 1e3:.1f} mm")
    # Measured on these seeds, median: the cube 1.0 mm, 3.0 with noise (7.1 when the box was
    # placed by its points' extremes alone, which the noise pushes outwards); the tomato 1.8.
    assert np.median(errors) <= 0.005 and np.percentile(errors, 95) <= 0.015, errors
    assert np.mean(within) >= 0.9, within


@pytest.mark.parametrize(
    ("task", "soft_object"), [("pick_and_place", None), ("soft_pick_and_place", "tomato")]
)
def test_the_object_is_seen_under_varied_light_and_colours(task, soft_object):
    # The simulator's per-episode light and colours (grasp_sim.appearance's documented ranges)
    # move the object's chromaticity: the node's tolerance must keep the object's pixels. Those
    # are what a far wider tolerance finds (nothing else above the table comes within 0.5 of
    # the object's colour); the old 0.12 lost the cube on 4 of these 40 starts.
    from grasp_sim.appearance import AppearanceRanges
    from grasp_sim.pybullet_backend import PyBulletBackend

    model, _ = _sim_object(soft_object)
    varied = AppearanceRanges(light=True, colours=True)
    backend = PyBulletBackend(task, "sparse", "ee", soft_object=soft_object, appearance=varied)
    try:
        camera = backend.configure_camera(128, 128, 60.0, EYE, TARGET)
        view = CameraView(camera.k, camera.position, camera.orientation, far=3.0)
        estimator = ObjectEstimator(model)
        wide = ObjectEstimator(model, PerceptionConfig(colour_tolerance=0.45))
        errors = []
        for seed in range(30000, 30040):
            backend.reset(seed=seed)
            images = backend.capture()
            points, valid = back_project(images.depth, view)
            kept = estimator.mask(images.rgb, points, valid).sum()
            assert kept >= 0.95 * wide.mask(images.rgb, points, valid).sum(), seed
            if kept < 20:
                continue  # the arm hides it
            estimate = estimator.estimate(images.rgb, images.depth, view)
            assert estimate.seen, (seed, estimate.reason)
            errors.append(np.linalg.norm(estimate.position - backend.poses()["object"][0]))
    finally:
        backend.close()
    assert len(errors) >= 35
    assert np.median(errors) <= 0.005 and np.percentile(errors, 95) <= 0.015, errors


# -- the object in the closed hand ------------------------------------------------------------


def test_the_hand_places_what_it_holds_and_says_when_it_holds_nothing():
    tcp, axis = np.array([0.6, 0.0, 0.1]), np.array([0.0, 1.0, 0.0])
    held = hand_estimate(tcp, axis, 0.039, True, 0.04)
    assert held.seen and np.allclose(held.position, tcp)
    sigma = np.sqrt(np.diag(held.covariance))
    assert sigma[1] < sigma[0] and sigma[1] < sigma[2]  # best known along the closing axis
    empty = hand_estimate(tcp, axis, 0.039, False, 0.04)
    assert not empty.seen and "pads do not both touch" in empty.reason
    closed = hand_estimate(tcp, axis, 0.002, True, 0.04)  # touching each other, not an object
    assert not closed.seen and "2.0 mm apart" in closed.reason
    with pytest.raises(ValueError, match="closing axis"):
        hand_estimate(tcp, np.zeros(3), 0.039, True, 0.04)


def test_fusion_takes_what_is_seen_and_is_surer_than_either():
    view = look_at(EYE, TARGET)
    centre = np.array([0.6, 0.0, 0.03])
    camera = ObjectEstimator(SPHERE).estimate(
        *ray_cast(view, [("sphere", centre, 0.03, RED)]), view
    )
    hand = hand_estimate(centre + [0.0, 0.0, 0.004], [0.0, 1.0, 0.0], 0.06, True, 0.06)
    nothing = ObjectEstimator(SPHERE).estimate(*ray_cast(view, []), view)
    assert fuse(camera, hand_estimate(centre, [0, 1, 0], 0.06, False, 0.06)) is camera
    alone = fuse(nothing, hand)
    assert alone.seen and np.allclose(alone.position, hand.position)
    both = fuse(camera, hand)
    assert np.trace(both.covariance) < min(np.trace(camera.covariance), np.trace(hand.covariance))
    assert np.linalg.norm(both.position - centre) <= np.linalg.norm(hand.position - centre)
    assert not fuse(nothing, hand_estimate(centre, [0, 1, 0], 0.06, False, 0.06)).seen


@pytest.mark.parametrize(
    ("task", "soft_object"), [("pick_and_place", None), ("soft_pick_and_place", "tomato")]
)
def test_an_object_held_in_the_simulated_hand_is_placed_by_hand_and_camera(task, soft_object):
    from grasp_sim.pybullet_backend import PyBulletBackend

    model, width = _sim_object(soft_object)
    backend = PyBulletBackend(task, "sparse", "ee", soft_object=soft_object)
    layout = {field.name: field for field in backend.observation_layout()}
    try:
        camera = backend.configure_camera(128, 128, 60.0, EYE, TARGET)
        view = CameraView(camera.k, camera.position, camera.orientation, far=3.0)
        estimator = ObjectEstimator(model)
        errors = []
        for seed in range(10):
            obs = backend.reset(seed=seed, start="grasp")["observation"]
            ee, fingers = layout["ee_position"], layout["finger_width"]
            # Where the hand is comes from the joint angles, as a robot has it; the simulator's
            # hand point lies 1.6 mm further out than the Franka Hand's TCP.
            state = backend.joint_state()
            angles = dict(zip(state.names, state.positions, strict=True))
            tcp, axis = tcp_and_closing_axis([angles[name] for name in ARM_JOINTS])
            assert np.linalg.norm(tcp - obs[ee.start : ee.stop]) < 0.002
            hand = hand_estimate(
                tcp,
                axis,
                float(obs[fingers.start]),
                all(pad.contact_count > 0 for pad in backend.tactile()),
                width,
            )
            assert hand.seen, (seed, hand.reason)
            images = backend.capture()
            both = fuse(estimator.estimate(images.rgb, images.depth, view), hand)
            truth = backend.poses()["object"][0]
            errors.append(np.linalg.norm(both.position - truth))
            # Its covariance covers its error (3 sigma along the worst direction).
            assert errors[-1] <= 3 * np.sqrt(np.linalg.eigvalsh(both.covariance).max()) + 0.002
    finally:
        backend.close()
    assert np.median(errors) <= 0.005 and max(errors) <= 0.012, np.round(errors, 4)


def test_the_hand_s_forward_kinematics_match_the_simulator_s_urdf():
    import pybullet
    import pybullet_data

    client = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
        body = pybullet.loadURDF(
            "franka_panda/panda.urdf", useFixedBase=True, physicsClientId=client
        )
        limits = [pybullet.getJointInfo(body, j, physicsClientId=client)[8:10] for j in range(7)]
        rng = np.random.default_rng(0)
        for _ in range(50):
            joints = rng.uniform(*np.transpose(limits))
            for j, angle in enumerate(joints):
                pybullet.resetJointState(body, j, angle, physicsClientId=client)
            # Link 8 is the hand's mount (panda_hand), link 11 a point 0.105 m beyond it.
            for link, offset in ((8, 0.0), (11, 0.105)):
                position, orientation = pybullet.getLinkState(
                    body, link, computeForwardKinematics=1, physicsClientId=client
                )[4:6]
                frame = hand_frame(joints, offset)
                assert np.allclose(frame[:3, 3], position, atol=1e-6)
                rotation = np.reshape(pybullet.getMatrixFromQuaternion(orientation), (3, 3))
                assert np.allclose(frame[:3, :3], rotation, atol=1e-6)
    finally:
        pybullet.disconnect(client)
    with pytest.raises(ValueError, match="7 arm joint angles"):
        hand_frame([0.0] * 6)
    with pytest.raises(ValueError, match="7 arm joint angles"):
        hand_frame([0.0] * 6 + [np.nan])


# -- the pipeline a node runs -------------------------------------------------------------------


def test_the_pipeline_says_what_placed_the_object():
    view = look_at(EYE, TARGET)
    # A hand reaching down in front of the camera, and a sphere between its fingers.
    joints = np.array([0.0, 0.6, 0.0, -2.0, 0.0, 2.6, 0.785])
    centre, _ = tcp_and_closing_axis(joints)
    pipeline = Pipeline(ObjectEstimator(SPHERE), HandModel())
    visible = ray_cast(view, [("sphere", centre, 0.03, RED)])
    hidden = ray_cast(view, [])
    holding = HandState(joints, (True, True), 0.059)
    free = HandState(joints, (False, False), 0.08)
    assert pipeline.place(*visible, view, None).source == "camera"
    assert pipeline.place(*visible, view, free).source == "camera"
    both = pipeline.place(*visible, view, holding)
    assert both.source == "camera+hand" and np.linalg.norm(both.estimate.position - centre) < 2e-3
    alone = pipeline.place(*hidden, view, holding)
    assert alone.source == "hand" and np.allclose(alone.estimate.position, centre)
    nothing = pipeline.place(*hidden, view, free)
    assert nothing.source == "" and not nothing.estimate.seen
    # A hand state that cannot place anything (NaN width) leaves the camera alone.
    broken = HandState(joints, (True, True), float("nan"))
    assert pipeline.place(*visible, view, broken).source == "camera"
    broken = HandState(np.full(7, np.nan), (True, True), 0.059)
    assert pipeline.place(*visible, view, broken).source == "camera"
    assert Pipeline(ObjectEstimator(SPHERE), None).place(*hidden, view, holding).source == ""
