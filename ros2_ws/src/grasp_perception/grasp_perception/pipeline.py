"""One frame in, one estimate out: the camera's estimate, fused with the hand's where the hand
holds the object. Plain Python: the node feeds it decoded messages, tests feed it arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_perception.estimator import CameraView, Estimate, ObjectEstimator
from grasp_perception.hand import HandModel, fuse, hand_estimate
from grasp_perception.kinematics import tcp_and_closing_axis


@dataclass(frozen=True)
class HandState:
    """What the robot says of its hand at a frame's time.

    Attributes:
        joints: The 7 arm joint angles (rad, ``joint_states``): where the hand is, by the arm's
            forward kinematics (:mod:`grasp_perception.kinematics`).
        touching: Whether each finger pad is in contact (2,).
        finger_width: The distance between the fingers, metres (``joint_states``).
    """

    joints: np.ndarray
    touching: tuple[bool, bool]
    finger_width: float


@dataclass(frozen=True)
class Placed:
    """An estimate and what placed it: ``"camera"``, ``"hand"``, ``"camera+hand"`` or ``""``
    (not seen).
    """

    estimate: Estimate
    source: str


class Pipeline:
    """The camera's estimate of every frame, and the hand's where it holds the object.

    Args:
        estimator: The camera's estimator (its model gives the object's width between the
            fingers: a box's edge, a sphere's diameter).
        hand_model: The hand's uncertainties; ``None`` uses the camera alone.
    """

    def __init__(self, estimator: ObjectEstimator, hand_model: HandModel | None) -> None:
        self.estimator = estimator
        self.hand_model = hand_model
        model = estimator.model
        self.object_width = model.size if model.shape == "box" else 2.0 * model.size

    def place(
        self, rgb: np.ndarray, depth: np.ndarray, view: CameraView, hand: HandState | None
    ) -> Placed:
        camera = self.estimator.estimate(rgb, depth, view)
        alone = Placed(camera, "camera" if camera.seen else "")
        if self.hand_model is None or hand is None or not all(hand.touching):
            return alone
        joints = np.asarray(hand.joints, dtype=np.float64)
        finite = np.all(np.isfinite(joints)) and np.isfinite(hand.finger_width)
        if joints.shape != (7,) or not finite:
            return alone  # no hand state to place it by
        tcp, axis = tcp_and_closing_axis(joints)
        held = hand_estimate(
            tcp,
            axis,
            hand.finger_width,
            True,
            self.object_width,
            self.hand_model,
        )
        if not held.seen:
            return alone
        source = "camera+hand" if camera.seen else "hand"
        return Placed(fuse(camera, held), source)
