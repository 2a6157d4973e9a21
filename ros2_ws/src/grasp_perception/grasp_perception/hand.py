"""The object in the closed hand: where the fingers hide it from the camera, the hand says where
it is.

An object held between the Franka Hand's fingers has its centre between the two pads, on the
line that joins them: the hand's centre point (its TCP, 0.1034 m beyond the flange on the
Franka Hand) to within how far the grasp sits off centre along the pads and how far the fingers
have closed past the object's size. :func:`hand_estimate` turns the hand's state (the TCP's
position, the fingers' closing axis, the finger width, whether both pads touch) into a
position with a covariance; :func:`fuse` combines it with the camera's estimate, each weighted
by its covariance (the product of the two Gaussians), so that a half-hidden object in the hand
is placed by both and a fully hidden one by the hand alone.

The uncertainties (:class:`HandModel`) are stated as assumptions about the grasp, not
measurements: a pad is 18 mm long along the fingers and 20 mm wide (the Franka Hand's finger
pads), and a grasp is taken within the pad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_perception.estimator import Estimate


@dataclass(frozen=True)
class HandModel:
    """How well the closed hand places an object it holds.

    Attributes:
        along_pad: Standard deviation (m) of the object's centre along the pad's length (the
            fingers' direction, the TCP's z) and across its width: where on the pad the grasp
            sits. Assumed: a third of the 18-20 mm pad.
        across_fingers: Standard deviation (m) along the closing axis: the fingers close
            symmetrically on the Franka Hand, so the centre sits midway to within the finger
            width's reading and the object's asymmetry. Assumed: 1 mm.
        size_margin: The finger width may lie this far (m) below the object's size (the squeeze
            of a soft object) or above it (the width's reading) for the hand to count as holding
            it.
    """

    along_pad: float = 0.006
    across_fingers: float = 0.001
    size_margin: float = 0.01


def hand_estimate(
    tcp: np.ndarray,
    closing_axis: np.ndarray,
    finger_width: float,
    pads_touching: bool,
    object_width: float,
    model: HandModel | None = None,
) -> Estimate:
    """The object's position from the hand alone, or "not seen" when the hand does not hold it.

    Args:
        tcp: The hand's centre point between the fingers in the base frame (3,), metres.
        closing_axis: The direction the fingers close along (3,), in the base frame.
        finger_width: The distance between the fingers, metres.
        pads_touching: Whether both finger pads are in contact.
        object_width: The object's width between the fingers (a cube's edge, a sphere's
            diameter), metres.
        model: The hand's uncertainties.

    Raises:
        ValueError: If the closing axis has no direction or a number is not finite.
    """
    model = model if model is not None else HandModel()
    tcp = np.asarray(tcp, dtype=np.float64)
    axis = np.asarray(closing_axis, dtype=np.float64)
    norm = float(np.linalg.norm(axis))
    if not (np.all(np.isfinite(tcp)) and np.isfinite(finger_width) and norm > 1e-9):
        raise ValueError(
            f"the hand's state must be finite with a closing axis, got tcp {tcp}, axis {axis}, "
            f"width {finger_width}"
        )
    axis = axis / norm
    holding = pads_touching and abs(finger_width - object_width) <= model.size_margin
    if not holding:
        reason = (
            "the pads do not both touch"
            if not pads_touching
            else f"the fingers are {finger_width * 1e3:.1f} mm apart, not the object's "
            f"{object_width * 1e3:.1f} mm"
        )
        nan = np.full(3, np.nan)
        return Estimate(False, nan, np.full((3, 3), np.nan), 0, f"not in the hand: {reason}")
    covariance = model.along_pad**2 * (np.eye(3) - np.outer(axis, axis))
    covariance += model.across_fingers**2 * np.outer(axis, axis)
    return Estimate(True, tcp.copy(), covariance, 0)


def fuse(camera: Estimate, hand: Estimate) -> Estimate:
    """The camera's and the hand's estimates together: each one alone where the other is not
    seen, else their covariance-weighted combination (the product of two Gaussians), never
    less certain than the better one. "Not seen" only when neither sees the object.
    """
    if not hand.seen:
        return camera
    if not camera.seen:
        return Estimate(True, hand.position, hand.covariance, camera.pixels, "", camera.points)
    information = np.linalg.inv(camera.covariance) + np.linalg.inv(hand.covariance)
    covariance = np.linalg.inv(information)
    position = covariance @ (
        np.linalg.solve(camera.covariance, camera.position)
        + np.linalg.solve(hand.covariance, hand.position)
    )
    return Estimate(True, position, covariance, camera.pixels, "", camera.points)
