"""Conversions between the contract's messages and numpy arrays.

Both sides of the contract (:mod:`grasp_interface.contract`) pack and unpack messages here, so a
message layout is spelled out once.
"""

from __future__ import annotations

import array
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import Image

from grasp_interface.backend import Pose
from grasp_interface.frames import BASE_FRAME
from grasp_interface.spec import ObservationField, TaskSpec
from grasp_msgs.msg import GoalObservation
from grasp_msgs.msg import TaskSpec as TaskSpecMsg


def to_float_array(values: np.ndarray) -> array.array:
    """Pack a numpy vector for a ``float64[]`` field (rclpy takes ``array('d')`` without copying
    element by element).
    """
    packed = array.array("d")
    packed.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return packed


def from_float_array(values: array.array) -> np.ndarray:
    """View a ``float64[]`` field as a numpy vector (a copy, so the message can be reused)."""
    return np.frombuffer(values, dtype=np.float64).copy()


@dataclass(frozen=True)
class ObservationArrays:
    """The goal-env part of a ``GoalObservation`` as numpy arrays."""

    observation: np.ndarray
    achieved_goal: np.ndarray
    desired_goal: np.ndarray

    @classmethod
    def from_msg(cls, msg: GoalObservation) -> ObservationArrays:
        return cls(
            observation=from_float_array(msg.observation),
            achieved_goal=from_float_array(msg.achieved_goal),
            desired_goal=from_float_array(msg.desired_goal),
        )


def fill_observation(msg: GoalObservation, obs: dict[str, np.ndarray]) -> GoalObservation:
    """Write a goal-env observation dict into ``msg`` and return it."""
    msg.observation = to_float_array(obs["observation"])
    msg.achieved_goal = to_float_array(obs["achieved_goal"])
    msg.desired_goal = to_float_array(obs["desired_goal"])
    return msg


def spec_to_msg(spec: TaskSpec, layout: Sequence[ObservationField] = ()) -> TaskSpecMsg:
    """Convert a :class:`~grasp_interface.spec.TaskSpec` and its observation layout to a message."""
    return TaskSpecMsg(
        control_mode=spec.control_mode,
        goal_frame_id=spec.goal_frame_id,
        observation_names=[field.name for field in layout],
        observation_starts=[field.start for field in layout],
        observation_stops=[field.stop for field in layout],
        observation_units=[field.unit for field in layout],
        observation_frames=[field.frame for field in layout],
        task=spec.task,
        reward_type=spec.reward_type,
        observation_dim=spec.observation_dim,
        goal_dim=spec.goal_dim,
        action_dim=spec.action_dim,
        action_low=float(spec.action_low),
        action_high=float(spec.action_high),
        distance_threshold=float(spec.distance_threshold),
        max_episode_steps=spec.max_episode_steps,
        control_dt=float(spec.control_dt),
        damage_penalty=float(spec.damage_penalty),
        arm_action_scale=float(spec.arm_action_scale),
        finger_action_scale=float(spec.finger_action_scale),
        gripper=spec.gripper,
        grip_band=[] if spec.grip_band is None else [float(force) for force in spec.grip_band],
    )


def spec_from_msg(msg: TaskSpecMsg) -> TaskSpec:
    """Convert a ``TaskSpec`` message back into a :class:`grasp_interface.spec.TaskSpec`."""
    return TaskSpec(
        control_mode=msg.control_mode,
        goal_frame_id=msg.goal_frame_id,
        task=msg.task,
        reward_type=msg.reward_type,
        observation_dim=msg.observation_dim,
        goal_dim=msg.goal_dim,
        action_dim=msg.action_dim,
        action_low=msg.action_low,
        action_high=msg.action_high,
        distance_threshold=msg.distance_threshold,
        max_episode_steps=msg.max_episode_steps,
        control_dt=msg.control_dt,
        damage_penalty=msg.damage_penalty,
        arm_action_scale=msg.arm_action_scale,
        finger_action_scale=msg.finger_action_scale,
        gripper=msg.gripper,
        grip_band=tuple(msg.grip_band) if len(msg.grip_band) else None,
    )


def layout_from_msg(msg: TaskSpecMsg) -> list[ObservationField]:
    """The observation layout a ``TaskSpec`` message announces.

    Raises:
        ValueError: If the layout arrays differ in length (``zip``'s strict check).
    """
    columns = (
        msg.observation_names,
        msg.observation_starts,
        msg.observation_stops,
        msg.observation_units,
        msg.observation_frames,
    )
    return [
        ObservationField(name, int(start), int(stop), unit, frame)
        for name, start, stop, unit, frame in zip(*columns, strict=True)
    ]


def static_transforms(
    stamp: Time, poses: Mapping[str, Pose], parent: str = BASE_FRAME
) -> list[TransformStamped]:
    """Transforms from ``parent`` to named frames, for ``/tf_static``.

    Args:
        stamp: Time of the transforms.
        poses: By child frame name, the child's origin (3,) in metres and orientation quaternion
            (x, y, z, w) in ``parent``: a point ``p`` in the child frame lies at ``R p + t`` in
            ``parent``.
        parent: The frame the poses are given in.

    Returns:
        One ``TransformStamped`` per child, in the order of ``poses``.
    """
    transforms = []
    for child, (position, orientation) in poses.items():
        msg = TransformStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = parent
        msg.child_frame_id = child
        t, q = msg.transform.translation, msg.transform.rotation
        t.x, t.y, t.z = (float(v) for v in position)
        q.x, q.y, q.z, q.w = (float(v) for v in orientation)
        transforms.append(msg)
    return transforms


def _pixel_rows(msg: Image, pixel_bytes: int, what: str) -> np.ndarray:
    """An image message's pixel bytes, (H, W * pixel_bytes) uint8, row padding dropped.

    Raises:
        ValueError: Data that does not fill the image.
    """
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    data = bytes(msg.data)
    if height < 1 or width < 1 or step < pixel_bytes * width or len(data) < height * step:
        raise ValueError(
            f"{width}x{height} {what} with step {step} and {len(data)} bytes of data: malformed"
        )
    rows = np.frombuffer(data, dtype=np.uint8, count=height * step).reshape(height, step)
    return rows[:, : pixel_bytes * width]


def rgb_from_image(msg: Image) -> np.ndarray:
    """An ``rgb8`` or ``bgr8`` ``sensor_msgs/Image`` as an (H, W, 3) uint8 RGB array.

    Raises:
        ValueError: Another encoding, or data that does not fill the image.
    """
    if msg.encoding not in ("rgb8", "bgr8"):
        raise ValueError(f"'{msg.encoding}' image; expected rgb8 or bgr8")
    pixels = _pixel_rows(msg, 3, "image").reshape(int(msg.height), int(msg.width), 3)
    return pixels[..., ::-1].copy() if msg.encoding == "bgr8" else pixels.copy()


def depth_from_image(msg: Image) -> np.ndarray:
    """A ``32FC1`` ``sensor_msgs/Image`` (metres along the optical axis) as an (H, W) float32
    array, in this machine's byte order.

    Raises:
        ValueError: Another encoding, or data that does not fill the image.
    """
    if msg.encoding != "32FC1":
        raise ValueError(f"'{msg.encoding}' depth image; expected 32FC1")
    dtype = np.dtype(">f4" if msg.is_bigendian else "<f4")
    rows = _pixel_rows(msg, 4, "depth image").copy()
    return rows.view(dtype).reshape(int(msg.height), int(msg.width)).astype(np.float32)
