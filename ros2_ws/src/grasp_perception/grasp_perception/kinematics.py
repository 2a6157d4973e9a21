"""Where the Franka Hand is, from the arm's joint angles: the forward kinematics a robot has.

A real Panda tells a perception node its joint angles (``joint_states``), not where its finger
pads touch, so the hand's centre point and the fingers' closing axis come from the arm's
kinematic model: Franka's modified (Craig) Denavit-Hartenberg parameters of the Panda, the
flange 0.107 m beyond joint 7, and the Franka Hand mounted on the flange turned by -45 degrees
about its axis, with its TCP (the centre point between the fingertips, libfranka's default
end effector frame) 0.1034 m beyond the flange. Source: Franka's "Robot and interface
specifications" (Denavit-Hartenberg parameters) and the Franka Hand's data; the same numbers
are in ``franka_description``, from which the simulator's URDF comes.

Plain numpy: no robot model file, no simulator.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
"""The arm's joint names in ``joint_states``, in the chain's order."""

DH = (
    # (a, d, alpha) of joints 1-7, modified DH: the transform to frame i is
    # Rx(alpha) Tx(a) Rz(theta_i) Tz(d).
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
)
"""Franka's modified Denavit-Hartenberg parameters of the Panda: (a in m, d in m, alpha in rad)
per joint."""
FLANGE = 0.107
"""Distance in m from joint 7's frame to the flange, along its z."""
HAND_YAW = -np.pi / 4
"""The Franka Hand's rotation on the flange, about the flange's z, in rad."""
TCP_OFFSET = 0.1034
"""Distance in m from the flange to the hand's TCP, the centre point between the fingertips."""


def _modified_dh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def hand_frame(joints: Sequence[float], tcp_offset: float = TCP_OFFSET) -> np.ndarray:
    """The Franka Hand's frame at ``tcp_offset`` beyond the flange, in the arm's base frame
    (``panda_link0``).

    Its z points from the flange toward the fingertips and its y is the axis the fingers close
    along (the hand's frame as ``franka_description`` has it). With ``tcp_offset`` 0 it is the
    hand's mounting frame on the flange (``panda_hand``).

    Args:
        joints: The 7 arm joint angles in rad, joint 1 first.
        tcp_offset: How far beyond the flange, in m.

    Returns:
        A 4 x 4 homogeneous transform.

    Raises:
        ValueError: If there are not 7 finite angles.
    """
    angles = np.asarray(joints, dtype=np.float64)
    if angles.shape != (7,) or not np.all(np.isfinite(angles)):
        raise ValueError(f"need the 7 arm joint angles as finite numbers, got {joints!r}")
    transform = np.eye(4)
    for (a, d, alpha), theta in zip(DH, angles, strict=True):
        transform = transform @ _modified_dh(a, d, alpha, theta)
    flange = _modified_dh(0.0, FLANGE, 0.0, 0.0)
    hand = _modified_dh(0.0, tcp_offset, 0.0, HAND_YAW)
    return transform @ flange @ hand


def tcp_and_closing_axis(joints: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The hand's TCP (3,) in m and the unit axis (3,) its fingers close along, in the base
    frame, from the 7 arm joint angles (:func:`hand_frame`).
    """
    frame = hand_frame(joints)
    return frame[:3, 3].copy(), frame[:3, 1].copy()
