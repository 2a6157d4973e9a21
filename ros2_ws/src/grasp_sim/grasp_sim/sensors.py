"""Simulated sensors: an RGB-D camera and tactile finger pads.

Both only read a :class:`~grasp_sim.physics.PyBullet` server, so the physics stays bit-identical
whether they are used or not. Positions are in the world frame (REP-103: x forward, y left, z up)
unless stated otherwise; quaternions are (x, y, z, w).

The camera does not render the physics server itself. PyBullet's CPU rasteriser (TinyRenderer)
spends about 0.5 us per triangle and 0.2 us per covered pixel, so the Panda's detailed visual
meshes (about 100k triangles) and a floor that fills the image cost some 25 ms per frame.
Instead the camera keeps a render-only copy of the scene in two PyBullet servers of its own,
posed from the physics state before each frame:

* Links that only a teleport moves (massless bases: the floor, the table, goal markers, the
  robot's base) are drawn with their visual shapes into a cached background, which is drawn
  again only when one of them has moved.
* The other links (the arm, task objects) are drawn every frame with shapes of the configured
  fidelity, inside the image window that holds them, and depth-composited over the background.
* A frame whose link poses equal those of the previous frame is not drawn again.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from multiprocessing.shared_memory import SharedMemory
from pathlib import Path
from types import TracebackType

import numpy as np

from grasp_sim.physics import PyBullet

FIDELITIES = ("visual", "collision", "primitive")
"""Shapes the camera draws moving bodies with: their visual meshes (slowest, as modelled), their
collision shapes (convex hulls, about 30 times fewer triangles for the Panda) or one box per
collision mesh (fastest)."""

OPTICAL_FROM_BODY = np.array([-0.5, 0.5, -0.5, 0.5])
"""Rotation from a camera body frame (x forward, y left, z up) to its optical frame (z forward,
x right, y down), as a quaternion (x, y, z, w)."""
OPTICAL_FROM_BODY.flags.writeable = False

_GREY = (0.7, 0.7, 0.7, 1.0)
_DRAWABLE = ("box", "sphere", "capsule", "cylinder", "mesh")


# --- rotations -----------------------------------------------------------------------------------


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions (x, y, z, w), batched over leading axes."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        axis=-1,
    )


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in (x, y, z, w) order."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)), -1),
            np.stack((2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)), -1),
            np.stack((2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)), -1),
        ),
        axis=-2,
    )


def matrix_to_quaternion(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) with ``w >= 0`` of a rotation matrix (3, 3)."""
    m = np.asarray(matrix, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    # Branch on the largest of w, x, y and z so that the square root is well conditioned.
    if trace > max(m[0, 0], m[1, 1], m[2, 2]):
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array(
            ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
        )
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array(
            (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
        )
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array(
            ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
        )
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array(
            ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
        )
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def look_at_quaternion(
    position: Sequence[float], target: Sequence[float], up: Sequence[float]
) -> np.ndarray:
    """Orientation of a camera body frame (REP-103: x forward, y left, z up) looking at a point.

    Args:
        position: Camera position (3,).
        target: Point the camera looks at (3,); x points from ``position`` towards it.
        up: Direction (3,) that z leans towards; it must not be parallel to the view direction.

    Returns:
        The quaternion (x, y, z, w) of the body frame in the frame of the arguments.

    Raises:
        ValueError: If ``target`` equals ``position`` or ``up`` is parallel to the view
            direction.
    """
    forward = np.asarray(target, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    norm = np.linalg.norm(forward)
    if norm < 1e-9:
        raise ValueError("the camera target must differ from its position")
    forward /= norm
    left = np.cross(np.asarray(up, dtype=np.float64), forward)
    norm = np.linalg.norm(left)
    if norm < 1e-6:
        raise ValueError("the camera up vector must not be parallel to the view direction")
    left /= norm
    return matrix_to_quaternion(np.column_stack((forward, left, np.cross(forward, left))))


def optical_frame_quaternion(body_orientation: Sequence[float]) -> np.ndarray:
    """Converts a camera body orientation to the orientation of its optical frame.

    The body frame follows REP-103 (x forward, y left, z up, as a ``camera_link``); the optical
    frame follows the REP-103 optical convention (z forward, x right, y down, as a
    ``camera_color_optical_frame``), which image pixels and ``sensor_msgs/CameraInfo`` refer to.

    Args:
        body_orientation: Quaternion (x, y, z, w) of the body frame.

    Returns:
        The quaternion (x, y, z, w) of the optical frame in the same parent frame, ``w >= 0``.
    """
    q = np.asarray(body_orientation, dtype=np.float64)
    q = quaternion_multiply(q / np.linalg.norm(q), OPTICAL_FROM_BODY)
    return -q if q[3] < 0.0 else q


# --- camera --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraConfig:
    """Resolution, lens and pose of a simulated RGB-D camera.

    The pose is given in the world frame (REP-103: x forward, y left, z up; the origin lies on
    the table top) either as a ``position`` looking at ``target`` with ``up`` as the image's up
    direction, or as a ``position`` and an ``orientation`` quaternion of the camera body frame
    (x forward along the optical axis, y left, z up), in which case ``target`` and ``up`` are
    ignored. The default looks at the workspace from in front of the robot.

    Attributes:
        width: Image width in pixels.
        height: Image height in pixels.
        fov_deg: Vertical field of view in degrees; pixels are square.
        near: Distance of the near clipping plane in metres.
        far: Distance of the far clipping plane in metres; pixels showing nothing read ``far``.
        position: Camera position (3,) in metres.
        target: Point (3,) the optical axis passes through.
        up: Direction (3,) the top of the image leans towards.
        orientation: Body-frame quaternion (x, y, z, w) replacing ``target`` and ``up``.
        fidelity: Shapes the moving links are drawn with, one of :data:`FIDELITIES`; the
            background is always drawn with the visual shapes.
        cache_background: Whether links that only a teleport can move (massless bases) are drawn
            into a cached background; ``False`` draws everything, every frame.
        worker_process: Whether frames are drawn by a worker process, so that the caller can
            step on between :meth:`Camera.request` and :meth:`Camera.collect`; it pays off with a
            spare CPU core.
        worker_cpu: CPU the worker process is pinned to; ``None`` leaves it to the scheduler.
            On machines with few cores the scheduler tends to wake the worker on the stepping
            process's core, where each request then costs about a millisecond; pinning the
            worker to a core the stepping process does not use avoids that.
        frame_id: Name of the optical frame, for image headers and the TF tree.

    Raises:
        ValueError: If a value is out of range or the pose is degenerate.
    """

    width: int = 128
    height: int = 128
    fov_deg: float = 60.0
    near: float = 0.05
    far: float = 3.0
    position: tuple[float, float, float] = (0.9, 0.0, 0.6)
    target: tuple[float, float, float] = (-0.15, 0.0, 0.05)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    orientation: tuple[float, float, float, float] | None = None
    fidelity: str = "primitive"
    cache_background: bool = True
    worker_process: bool = False
    worker_cpu: int | None = None
    frame_id: str = "camera_color_optical_frame"

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"fov_deg must be in (0, 180), got {self.fov_deg}")
        if not 0.0 < self.near < self.far:
            raise ValueError(f"need 0 < near < far, got near={self.near}, far={self.far}")
        if self.fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {self.fidelity!r}")
        if self.worker_cpu is not None and self.worker_cpu < 0:
            raise ValueError(f"worker_cpu must be a CPU number, got {self.worker_cpu}")
        if self.orientation is not None and not np.linalg.norm(self.orientation) > 1e-9:
            raise ValueError(f"orientation must be a non-zero quaternion, got {self.orientation}")
        self.body_orientation()

    def body_orientation(self) -> np.ndarray:
        """Returns the unit quaternion (x, y, z, w) of the camera body frame in the world."""
        if self.orientation is not None:
            q = np.asarray(self.orientation, dtype=np.float64)
            return q / np.linalg.norm(q)
        return look_at_quaternion(self.position, self.target, self.up)


@dataclass(frozen=True)
class CameraFrame:
    """One RGB-D image pair, pixel (0, 0) at the top left.

    Attributes:
        rgb: Colour image (height, width, 3) uint8.
        depth: Depth (height, width) float32 in metres along the optical axis (the optical
            frame's z, not the distance along the pixel's ray); ``far`` where nothing is seen.
    """

    rgb: np.ndarray
    depth: np.ndarray


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole model of the camera, laid out as ``sensor_msgs/CameraInfo`` expects.

    A point (x, y, z) in the optical frame projects to pixel ``u = fx * x / z + cx``,
    ``v = fy * y / z + cy``, where integer (u, v) is the centre of the pixel in column u and row
    v. The images are rectified and free of distortion.

    Attributes:
        width: Image width in pixels.
        height: Image height in pixels.
        fx: Focal length along x, in pixels.
        fy: Focal length along y, in pixels.
        cx: Principal point column.
        cy: Principal point row.
        distortion_model: ``"plumb_bob"``.
        d: Distortion coefficients (5,), all zero.
        k: Camera matrix (3, 3); ``CameraInfo.k`` is its row-major flattening.
        r: Rectification matrix (3, 3), the identity.
        p: Projection matrix (3, 4) ``[K | 0]``.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str
    d: np.ndarray
    k: np.ndarray
    r: np.ndarray
    p: np.ndarray


def camera_intrinsics(config: CameraConfig) -> CameraIntrinsics:
    """Computes the pinhole intrinsics of a camera configuration.

    Args:
        config: The camera configuration.

    Returns:
        The intrinsics, with ``fx = fy = (height / 2) / tan(fov / 2)`` and the principal point at
        the image centre, ``((width - 1) / 2, (height - 1) / 2)``.
    """
    f = (config.height / 2.0) / math.tan(math.radians(config.fov_deg) / 2.0)
    cx, cy = (config.width - 1) / 2.0, (config.height - 1) / 2.0
    k = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    return CameraIntrinsics(
        width=config.width,
        height=config.height,
        fx=f,
        fy=f,
        cx=cx,
        cy=cy,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=k,
        r=np.eye(3),
        p=np.hstack((k, np.zeros((3, 1)))),
    )


def view_matrix(position: Sequence[float], optical_orientation: Sequence[float]) -> np.ndarray:
    """OpenGL view matrix (4, 4) of a camera from its optical frame pose.

    Args:
        position: Camera position (3,) in the world.
        optical_orientation: Quaternion (x, y, z, w) of the optical frame in the world.

    Returns:
        The matrix taking homogeneous world points to OpenGL camera coordinates (x right, y up,
        looking along -z).
    """
    axes = quaternion_to_matrix(optical_orientation)  # columns: optical x, y, z in the world
    rotation = np.vstack((axes[:, 0], -axes[:, 1], -axes[:, 2]))
    view = np.eye(4)
    view[:3, :3] = rotation
    view[:3, 3] = -rotation @ np.asarray(position, dtype=np.float64)
    return view


def projection_matrix(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection matrix (4, 4) for a vertical field of view."""
    f = 1.0 / math.tan(math.radians(fov_deg) / 2.0)
    return np.array(
        [
            [f / aspect, 0.0, 0.0, 0.0],
            [0.0, f, 0.0, 0.0],
            [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def linearize_depth(zbuffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Converts OpenGL depth-buffer values in [0, 1] to metres along the optical axis.

    Args:
        zbuffer: Depth-buffer values.
        near: Near clipping distance in metres.
        far: Far clipping distance in metres.

    Returns:
        ``far * near / (far - (far - near) * z)`` as float32.
    """
    z = np.asarray(zbuffer, dtype=np.float64)
    return (far * near / (far - (far - near) * z)).astype(np.float32)


@dataclass
class _Shape:
    """One drawable shape of the scene copy, offset from a link's centre-of-mass frame."""

    row: int  # index of its link's frame among the frames its layer reads
    geometry: str
    dimensions: tuple[float, ...]
    rgba: tuple[float, ...]
    mesh_file: str
    position: np.ndarray
    orientation: np.ndarray
    reach: float = math.inf  # farthest point from the link frame's origin; inf: unknown


Parts = list[tuple[str, list[int]]]
"""Physics bodies and, per body, the links (-1: the base) whose frames a layer reads, in order."""


class Camera:
    """A simulated RGB-D camera rendering a physics server's scene on the CPU.

    The camera copies the bodies of ``sim`` when it is created and again whenever bodies have
    been added; see the module documentation for how a frame is drawn. Rendering only reads
    ``sim``, so trajectories are the same with and without captures.

    :meth:`capture` draws a frame of the current state. :meth:`request` and :meth:`collect`
    split that in two: ``request`` reads the link poses (a fraction of the cost) and ``collect``
    returns the frame of those poses. With ``config.worker_process`` the frame is drawn by a
    worker process in between, so that a caller stepping the physics after ``request`` overlaps
    the two; the frames are the same either way.

    Args:
        sim: The physics server to observe.
        config: Resolution, lens, pose and fidelity.
    """

    def __init__(self, sim: PyBullet, config: CameraConfig | None = None) -> None:
        self._sim = sim
        self._config = config if config is not None else CameraConfig()
        c = self._config
        self._position = np.asarray(c.position, dtype=np.float64)
        self._optical = optical_frame_quaternion(c.body_orientation())
        self._intrinsics = camera_intrinsics(c)
        self._scene: tuple[str, ...] = ()
        self._parts: tuple[Parts, Parts] = ([], [])
        self._renderer: _Renderer | None = None
        self._worker: _Worker | None = _Worker(c) if c.worker_process else None
        self._requested: tuple[np.ndarray, np.ndarray] | None = None
        self._closed = False
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    @property
    def config(self) -> CameraConfig:
        """The camera configuration."""
        return self._config

    @property
    def frame_id(self) -> str:
        """Name of the optical frame the images and the intrinsics refer to."""
        return self._config.frame_id

    def intrinsics(self) -> CameraIntrinsics:
        """Returns the pinhole intrinsics, as ``sensor_msgs/CameraInfo`` expects them."""
        return self._intrinsics

    def optical_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns the optical frame's position (3,) and quaternion (x, y, z, w) in the world.

        The optical frame (z forward, x right, y down) is the :attr:`frame_id` frame a ROS node
        publishes as a transform from the world frame.
        """
        return self._position.copy(), self._optical.copy()

    def capture(self) -> CameraFrame:
        """Renders the current state of the physics server.

        Returns:
            A new colour image and depth image in metres.
        """
        self.request()
        return self.collect()

    def request(self) -> None:
        """Reads the current link poses for a frame and, with a worker process, starts drawing it.

        A frame requested and not collected is dropped.

        Raises:
            RuntimeError: If the camera is closed or its worker process has failed.
        """
        if self._closed:
            raise RuntimeError("the camera is closed")
        if self._sim.body_names() != self._scene:
            self._build()
        frames = self._frames()
        if self._worker is not None:
            self._worker.draw(*frames)
        self._requested = frames

    def collect(self) -> CameraFrame:
        """Returns the frame of the last :meth:`request`, waiting for it if it is being drawn.

        Returns:
            A new colour image and depth image in metres.

        Raises:
            RuntimeError: If no frame is requested, the camera is closed or its worker process
                has failed.
        """
        if self._closed:
            raise RuntimeError("the camera is closed")
        if self._requested is None:
            raise RuntimeError("no frame requested: call request() first")
        frames, self._requested = self._requested, None
        if self._worker is not None:
            return self._worker.result()
        assert self._renderer is not None
        rgba, depth = self._renderer.draw(*frames)
        return CameraFrame(rgb=_rgb_from_packed(rgba), depth=depth.copy())

    def close(self) -> None:
        """Releases the render servers and the worker process; calling it again does nothing."""
        self._closed = True
        self._requested = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def __enter__(self) -> Camera:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def _frames(self) -> tuple[np.ndarray, np.ndarray]:
        """Reads the link frames (N, 7) that the background and the moving layer hang from."""
        still, moving = self._parts
        return _read_frames(self._sim, still), _read_frames(self._sim, moving)

    def _build(self) -> None:
        self._scene = self._sim.body_names()
        self._parts = _split_scene(self._sim, self._config.cache_background)
        still = _layer_shapes(self._sim, self._parts[0], "visual")
        moving = _layer_shapes(self._sim, self._parts[1], self._config.fidelity)
        self._requested = None
        if self._worker is not None:
            self._worker.build(still, moving)
            return
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = _Renderer(self._config, still, moving)


# --- scene copy ----------------------------------------------------------------------------------


def _split_scene(sim: PyBullet, cache_background: bool) -> tuple[Parts, Parts]:
    """Splits the links of every body into those drawn in the background and the moving ones."""
    still: Parts = []
    moving: Parts = []
    for name in sim.body_names():
        links = list(range(-1, sim.num_links(name)))
        if cache_background and sim.has_fixed_base(name):
            # A massless base only moves when teleported: it belongs to the background.
            still.append((name, links[:1]))
            links = links[1:]
        if links:
            moving.append((name, links))
    return still, moving


def _read_frames(sim: PyBullet, parts: Parts) -> np.ndarray:
    """Centre-of-mass frames (N, 7), position then quaternion, of the links of ``parts``."""
    if not parts:
        return np.zeros((0, 7))
    if all(links == [-1] for _, links in parts):
        return sim.get_base_frames([body for body, _ in parts])
    frames = [sim.get_com_frames(body, links) for body, links in parts]
    return np.hstack(
        (np.concatenate([f[0] for f in frames]), np.concatenate([f[1] for f in frames]))
    )


def _layer_shapes(sim: PyBullet, parts: Parts, fidelity: str) -> list[_Shape]:
    """The drawable shapes of the links of ``parts``, with the given fidelity."""
    meshes: dict[str, np.ndarray | None] = {}
    shapes: list[_Shape] = []
    offset = 0
    for body, links in parts:
        visual: dict[int, list[dict[str, object]]] = {}
        for record in sim.get_visual_shapes(body):
            visual.setdefault(int(record["link"]), []).append(record)
        for row, link in enumerate(links, start=offset):
            records = visual.get(link, [])
            if fidelity != "visual":
                collision = sim.get_collision_shapes(body, link)
                if collision and all(_drawable(record) for record in collision):
                    colour = records[0]["rgba"] if records else _GREY
                    records = [{**record, "rgba": colour} for record in collision]
            for record in records:
                shape = _shape(record, row, meshes)
                if shape is None:
                    continue
                if fidelity == "primitive" and shape.geometry == "mesh":
                    shape = _fit_box(shape, meshes)
                shapes.append(shape)
        offset += len(links)
    return shapes


def _shape(
    record: dict[str, object], row: int, meshes: dict[str, np.ndarray | None]
) -> _Shape | None:
    if not _drawable(record):
        return None
    shape = _Shape(
        row=row,
        geometry=str(record["geometry"]),
        dimensions=tuple(float(d) for d in record["dimensions"]),
        rgba=tuple(float(x) for x in record["rgba"]),
        mesh_file=str(record["mesh_file"]),
        position=np.array(record["position"], dtype=np.float64),
        orientation=np.array(record["orientation"], dtype=np.float64),
    )
    points = _link_points(shape, meshes)
    if points is not None:
        shape.reach = float(np.linalg.norm(points, axis=1).max())
    return shape


def _drawable(record: dict[str, object]) -> bool:
    """Whether a shape record can be drawn: a primitive, or a mesh loaded from a file."""
    return record["geometry"] in _DRAWABLE and (
        record["geometry"] != "mesh" or bool(record["mesh_file"])
    )


def _link_points(shape: _Shape, meshes: dict[str, np.ndarray | None]) -> np.ndarray | None:
    """Points whose convex hull holds the shape, in its link's frame; ``None``: unknown."""
    d = shape.dimensions
    if shape.geometry == "box":
        half = np.array(d[:3]) / 2.0
    elif shape.geometry == "sphere":
        half = np.full(3, d[0])
    elif shape.geometry == "capsule":
        half = np.array((d[1], d[1], d[0] / 2.0 + d[1]))
    elif shape.geometry == "cylinder":
        half = np.array((d[1], d[1], d[0] / 2.0))
    else:
        if shape.mesh_file not in meshes:
            meshes[shape.mesh_file] = _read_obj_vertices(shape.mesh_file)
        vertices = meshes[shape.mesh_file]
        if vertices is None:
            return None
        half = None
    local = _box_corners(-half, half) if half is not None else vertices * np.array(d[:3])
    return local @ quaternion_to_matrix(shape.orientation).T + shape.position


def _fit_box(shape: _Shape, meshes: dict[str, np.ndarray | None]) -> _Shape:
    """Replaces a mesh by the smaller of its boxes along the link axes or its principal axes."""
    points = _link_points(shape, meshes)
    if points is None:
        return shape
    centred = points - points.mean(axis=0)
    _, axes = np.linalg.eigh(centred.T @ centred)
    if np.linalg.det(axes) < 0.0:
        axes[:, 0] = -axes[:, 0]
    best: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
    for rotation in (np.eye(3), axes):
        projected = points @ rotation
        low, high = projected.min(axis=0), projected.max(axis=0)
        volume = float(np.prod(high - low))
        if best is None or volume < best[0]:
            best = (volume, rotation, low, high)
    assert best is not None
    _, rotation, low, high = best
    return _Shape(
        row=shape.row,
        geometry="box",
        dimensions=tuple(float(x) for x in np.maximum(high - low, 1e-4)),
        rgba=shape.rgba,
        mesh_file="",
        position=rotation @ ((low + high) / 2.0),
        orientation=matrix_to_quaternion(rotation),
        reach=float(np.linalg.norm(_box_corners(low, high), axis=1).max()),
    )


class _Layer:
    """Render-only copies of some shapes in a PyBullet server of their own."""

    def __init__(self, shapes: list[_Shape]) -> None:
        self.server = PyBullet(timestep=1.0, n_substeps=1, gravity=0.0)
        self.names = [f"shape{i}" for i in range(len(shapes))]
        for name, shape in zip(self.names, shapes, strict=True):
            self.server.create_visual_body(
                name,
                shape.geometry,
                shape.dimensions,
                shape.rgba,
                mesh_file=shape.mesh_file,
                position=shape.position,
                orientation=shape.orientation,
            )
        self.rows = np.array([shape.row for shape in shapes], dtype=np.intp)
        self.reach = np.array([shape.reach for shape in shapes], dtype=np.float64)
        self.poses: np.ndarray | None = None  # (shapes, 7) poses the copies stand at

    def pose(self, frames: np.ndarray) -> np.ndarray | None:
        """Poses the copies at their links' frames (N, 7).

        Returns:
            The poses (S, 7) the copies stood at before, or ``None`` if they stood nowhere yet.
        """
        poses = frames[self.rows]
        before = self.poses
        if before is None or not np.array_equal(poses, before):
            self.server.set_base_poses(self.names, poses[:, :3], poses[:, 3:])
            self.poses = poses
        return before


class _Renderer:
    """Draws frames of a scene copy from link frames; it needs no physics server.

    Args:
        config: The camera configuration.
        still: Shapes drawn into the cached background.
        moving: Shapes drawn every frame.
    """

    def __init__(self, config: CameraConfig, still: list[_Shape], moving: list[_Shape]) -> None:
        c = self._config = config
        self._view = view_matrix(c.position, optical_frame_quaternion(c.body_orientation()))
        # The rasteriser samples column u at u pixel widths from the left edge of the image and
        # row v at v + 1 pixel heights from its top; shifting the projection by half a pixel
        # along both axes moves the samples to the pixel centres, so that the optical axis meets
        # the image centre.
        shift = np.eye(4)
        shift[0, 3] = -1.0 / c.width
        shift[1, 3] = -1.0 / c.height
        self._projection = shift @ projection_matrix(c.fov_deg, c.width / c.height, c.near, c.far)
        self._background = _Layer(still)
        self._foreground = _Layer(moving)
        # Colours are kept as packed RGBA words, which NumPy composites several times faster
        # than separate bytes.
        self._background_rgba = np.zeros((c.height, c.width), dtype=np.uint32)
        self._background_z = np.ones((c.height, c.width), dtype=np.float32)
        self._background_depth = np.full((c.height, c.width), c.far, dtype=np.float32)
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def draw(self, still: np.ndarray, moving: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Draws a frame, reusing the background and the last frame where nothing has moved.

        Args:
            still: Link frames (N, 7) of the background shapes, position then quaternion.
            moving: Link frames (M, 7) of the moving shapes.

        Returns:
            The colour image as packed RGBA words (H, W) uint32 and the depth (H, W) float32 in
            metres; both are the renderer's own and must not be modified.
        """
        c = self._config
        layer = self._background
        before = layer.pose(still)
        changed = self._last is None
        if before is None:
            self._draw_background((0, c.width, 0, c.height))
            changed = True
        elif layer.poses is not before:
            # Only the places the moved shapes left and took need drawing again.
            moved = np.any(layer.poses != before, axis=1)
            for poses in (before, layer.poses):
                window = self._window(poses[moved, :3], layer.reach[moved])
                if window is not None:
                    self._draw_background(window)
                    changed = True
        layer = self._foreground
        if layer.pose(moving) is not layer.poses or changed:
            self._last = self._draw_foreground()
        assert self._last is not None
        return self._last

    def close(self) -> None:
        self._background.server.close()
        self._foreground.server.close()

    def _render(
        self, layer: _Layer, window: tuple[int, int, int, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draws one layer inside a pixel window: packed colours and depth-buffer values."""
        c = self._config
        u0, u1, v0, v1 = window
        w, h = u1 - u0, v1 - v0
        # Maps the window's part of the image plane onto the whole normalised device square, so
        # that the renderer draws just the window, pixel for pixel as in the full image.
        crop = np.array(
            [
                [c.width / w, 0.0, 0.0, (c.width - 2 * u0 - w) / w],
                [0.0, c.height / h, 0.0, (h - c.height + 2 * v0) / h],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        rgba, z = layer.server.render(w, h, self._view, crop @ self._projection)
        return _packed(rgba), z

    def _draw_background(self, window: tuple[int, int, int, int]) -> None:
        c = self._config
        rgba, z = self._render(self._background, window)
        region = (slice(window[2], window[3]), slice(window[0], window[1]))
        self._background_rgba[region] = rgba
        self._background_z[region] = z
        self._background_depth[region] = linearize_depth(z, c.near, c.far)

    def _draw_foreground(self) -> tuple[np.ndarray, np.ndarray]:
        c = self._config
        rgba = self._background_rgba.copy()
        depth = self._background_depth.copy()
        layer = self._foreground
        window = None if layer.poses is None else self._window(layer.poses[:, :3], layer.reach)
        if window is None:
            return rgba, depth
        layer_rgba, layer_z = self._render(layer, window)
        region = (slice(window[2], window[3]), slice(window[0], window[1]))
        closer = layer_z < self._background_z[region]
        np.copyto(rgba[region], layer_rgba, where=closer)
        np.copyto(depth[region], linearize_depth(layer_z, c.near, c.far), where=closer)
        return rgba, depth

    def _window(self, positions: np.ndarray, reach: np.ndarray) -> tuple[int, int, int, int] | None:
        """Pixel window (u0, u1, v0, v1) holding some shapes; ``None`` if none of them shows.

        Args:
            positions: Positions (S, 3) of the shapes' link frames.
            reach: Radii (S,) of spheres about those positions holding the shapes.
        """
        c = self._config
        if not len(reach):
            return None
        centres = positions @ self._view[:3, :3].T + self._view[:3, 3]
        distance = -centres[:, 2]
        near = distance - reach
        if not np.all(near > c.near):
            # A sphere reaches behind the near plane (or is unbounded): draw the whole image.
            return 0, c.width, 0, c.height
        far = (distance + reach)[:, None]
        near = near[:, None]
        low = centres[:, :2] - reach[:, None]
        high = centres[:, :2] + reach[:, None]
        scale = np.array((self._projection[0, 0], self._projection[1, 1]))
        ndc_low = scale * np.minimum(low / near, low / far).min(axis=0)
        ndc_high = scale * np.maximum(high / near, high / far).max(axis=0)
        u0 = max(0, math.floor((ndc_low[0] + 1.0) * c.width / 2.0) - 1)
        u1 = min(c.width, math.ceil((ndc_high[0] + 1.0) * c.width / 2.0) + 2)
        v0 = max(0, math.floor((1.0 - ndc_high[1]) * c.height / 2.0) - 1)
        v1 = min(c.height, math.ceil((1.0 - ndc_low[1]) * c.height / 2.0) + 2)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, u1, v0, v1


class _Worker:
    """A process drawing frames with a :class:`_Renderer` of its own, into shared memory."""

    def __init__(self, config: CameraConfig) -> None:
        self._config = config
        context = multiprocessing.get_context("spawn")
        self._memory = SharedMemory(create=True, size=8 * config.width * config.height)
        self._connection, child = context.Pipe()
        self._process = context.Process(
            target=_serve,
            args=(child, self._memory.name, config),
            name="grasp-camera",
            daemon=True,
        )
        try:
            self._process.start()
        except BaseException:
            self._memory.close()
            self._memory.unlink()
            raise
        child.close()
        self._busy = False
        self._close = weakref.finalize(
            self, _stop_worker, self._connection, self._process, self._memory
        )

    def build(self, still: list[_Shape], moving: list[_Shape]) -> None:
        """Replaces the worker's scene copy."""
        self._finish()
        self._send(("build", still, moving))
        self._busy = True
        self._finish()

    def draw(self, still: np.ndarray, moving: np.ndarray) -> None:
        """Starts drawing a frame from link frames; a frame not yet fetched is dropped."""
        self._finish()
        self._send(("draw", still, moving))
        self._busy = True

    def result(self) -> CameraFrame:
        """Waits for the frame being drawn and returns a copy of it."""
        self._finish()
        c = self._config
        pixels = c.width * c.height
        buffer = self._memory.buf
        assert buffer is not None
        rgba = np.frombuffer(buffer, dtype=np.uint32, count=pixels).reshape(c.height, c.width)
        depth = np.frombuffer(buffer, dtype=np.float32, count=pixels, offset=4 * pixels)
        rgb = _rgb_from_packed(rgba)
        depth_copy = depth.reshape(c.height, c.width).copy()
        del rgba, depth  # release the shared buffer, so that it can be closed
        return CameraFrame(rgb=rgb, depth=depth_copy)

    def close(self) -> None:
        self._close()

    def _send(self, message: tuple) -> None:
        try:
            self._connection.send(message)
        except (OSError, ValueError) as error:
            raise RuntimeError(f"the camera worker process has stopped: {error}") from error

    def _finish(self) -> None:
        if not self._busy:
            return
        self._busy = False
        try:
            reply = self._connection.recv()
        except (EOFError, OSError) as error:
            raise RuntimeError("the camera worker process has stopped") from error
        if reply is not None:
            raise RuntimeError(f"the camera worker process failed: {reply}")


def _serve(connection: Connection, memory_name: str, config: CameraConfig) -> None:
    """Worker process: draws frames on request until told to stop or the pipe closes."""
    memory = SharedMemory(name=memory_name)
    pixels = config.width * config.height
    buffer = memory.buf
    assert buffer is not None
    rgba_out = np.frombuffer(buffer, dtype=np.uint32, count=pixels)
    depth_out = np.frombuffer(buffer, dtype=np.float32, count=pixels, offset=4 * pixels)
    renderer: _Renderer | None = None
    failure = None
    if config.worker_cpu is not None:
        try:
            os.sched_setaffinity(0, {config.worker_cpu})
        except (AttributeError, OSError) as error:
            failure = f"cannot run on CPU {config.worker_cpu}: {error!r}"
    try:
        while True:
            try:
                message = connection.recv()
            except EOFError:
                break
            if message[0] == "stop":
                break
            if failure is not None:
                connection.send(failure)
                continue
            try:
                if message[0] == "build":
                    if renderer is not None:
                        renderer.close()
                    renderer = _Renderer(config, message[1], message[2])
                else:
                    assert renderer is not None
                    rgba, depth = renderer.draw(message[1], message[2])
                    rgba_out[:] = rgba.ravel()
                    depth_out[:] = depth.ravel()
                connection.send(None)
            except Exception as error:  # noqa: BLE001 - reported to the camera, which raises
                connection.send(repr(error))
    finally:
        if renderer is not None:
            renderer.close()
        del rgba_out, depth_out, buffer
        memory.close()


def _stop_worker(connection: Connection, process: BaseProcess, memory: SharedMemory) -> None:
    """Stops a worker process and frees its shared memory; safe to call at exit."""
    try:
        connection.send(("stop",))
    except (OSError, ValueError):
        pass
    process.join(timeout=5.0)
    if process.is_alive():
        process.terminate()
        process.join(timeout=5.0)
    connection.close()
    memory.close()
    memory.unlink()


def _packed(rgba: np.ndarray) -> np.ndarray:
    """Views a contiguous RGBA image (H, W, 4) uint8 as packed words (H, W) uint32."""
    return np.ascontiguousarray(rgba).view(np.uint32)[:, :, 0]


def _rgb_from_packed(packed: np.ndarray) -> np.ndarray:
    """Unpacks RGBA words (H, W) uint32 into a new RGB image (H, W, 3) uint8."""
    rgba = packed.view(np.uint8).reshape(*packed.shape, 4)
    rgb = np.empty((*packed.shape, 3), dtype=np.uint8)
    # Channel by channel: one long strided copy each beats a copy of three-byte runs.
    for channel in range(3):
        rgb[:, :, channel] = rgba[:, :, channel]
    return rgb


def _box_corners(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of an axis-aligned box."""
    return np.array([[(low, high)[(i >> axis) & 1][axis] for axis in range(3)] for i in range(8)])


def _read_obj_vertices(path: str) -> np.ndarray | None:
    """Reads the vertex positions (N, 3) of a Wavefront OBJ file; ``None`` if it has none."""
    if Path(path).suffix.lower() != ".obj":
        return None
    try:
        with open(path, encoding="utf-8", errors="replace") as file:
            rows = [line.split()[1:4] for line in file if line.startswith("v ")]
        vertices = np.array(rows, dtype=np.float64)
    except (OSError, ValueError):
        return None
    return vertices.reshape(-1, 3) if vertices.size else None


# --- tactile -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FingerContact:
    """Contact on one finger pad, summed over the contact points of the last physics step.

    Attributes:
        name: Name of the finger's joint, e.g. ``"panda_finger_joint1"``.
        contact_count: Number of contact points.
        normal_force: Sum of the normal forces in newtons.
        lateral_force: Sum of the lateral friction forces (3,) in newtons, world frame.
        centroid: Normal-force-weighted mean (3,) of the contact positions on the finger, world
            frame; the plain mean if all normal forces are zero, and zeros without contact.
    """

    name: str
    contact_count: int
    normal_force: float
    lateral_force: np.ndarray
    centroid: np.ndarray


class TactileSensor:
    """Tactile finger pads reading the physics engine's contact points.

    Args:
        sim: The physics server to observe.
        robot_body: Name of the robot body.
        finger_links: Link indices of the two finger pads.

    Raises:
        ValueError: If ``finger_links`` does not name exactly two links.
    """

    def __init__(
        self, sim: PyBullet, robot_body: str = "panda", finger_links: Sequence[int] = (9, 10)
    ) -> None:
        if len(finger_links) != 2:
            raise ValueError(f"expected two finger links, got {tuple(finger_links)}")
        self._sim = sim
        self._robot = robot_body
        self._links = (int(finger_links[0]), int(finger_links[1]))
        self._names = sim.get_joint_names(robot_body, self._links)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the finger joints, in the order :meth:`read` reports them."""
        return self._names

    def read(self) -> tuple[FingerContact, FingerContact]:
        """Reads both finger pads after the last physics step.

        Returns:
            The contacts of the first and of the second finger link.
        """
        first, second = (
            self._read(name, link) for name, link in zip(self._names, self._links, strict=True)
        )
        return first, second

    def _read(self, name: str, link: int) -> FingerContact:
        positions, _, normal_forces, friction = self._sim.get_contacts(self._robot, link)
        count = len(normal_forces)
        total = float(normal_forces.sum())
        if count == 0:
            centroid = np.zeros(3)
        elif total > 0.0:
            centroid = normal_forces @ positions / total
        else:
            centroid = positions.mean(axis=0)
        return FingerContact(
            name=name,
            contact_count=count,
            normal_force=total,
            lateral_force=friction.sum(axis=0),
            centroid=centroid,
        )
