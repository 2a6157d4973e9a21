"""Rotations as unit quaternions (x, y, z, w) and 3x3 matrices; the camera frame conventions."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

OPTICAL_FROM_BODY = np.array([-0.5, 0.5, -0.5, 0.5])
"""Rotation from a camera body frame (x forward, y left, z up) to its optical frame (z forward,
x right, y down), as a quaternion (x, y, z, w)."""
OPTICAL_FROM_BODY.flags.writeable = False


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
