"""The simulated camera's configuration and pinhole model: plain math, no physics server."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from grasp_sim.rotations import look_at_quaternion, quaternion_to_matrix

FIDELITIES = ("visual", "collision", "primitive")
"""Shapes the camera draws moving bodies with: their visual meshes (slowest, as modelled), their
collision shapes (convex hulls, about 30 times fewer triangles for the Panda) or one box per
collision mesh (fastest)."""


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
    fidelity: str = "collision"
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
