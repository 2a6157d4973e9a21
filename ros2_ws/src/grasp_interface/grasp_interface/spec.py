"""The static description of a task's interface, shared by the simulator and the learner.

The learner builds it from the ``TaskSpec`` message a sim node (or robot driver) sends, without
a simulator of its own.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from grasp_interface import rewards
from grasp_interface.frames import BASE_FRAME

TIMESTEP = 0.002
"""Physics step in seconds."""
N_SUBSTEPS = 20
"""Physics steps per control step (25 Hz control)."""
MAX_EPISODE_STEPS = 50
"""Control steps per episode."""
CONTROL_MODES = ("ee", "joints")
"""Action spaces: end-effector displacements or arm joint displacements."""
ARM_ACTION_SCALE = 0.05
"""How far ahead an arm action component of 1 puts the arm's target: metres of end-effector
displacement along a base axis (``ee``), radians of one joint (``joints``). Within the Panda's
limits the hand covers at most about half of 0.05 m in one 25 Hz step near the table (0.4-0.6
m/s, docs/arm.md): a steady action of 1 keeps it at full speed, a smaller one slows it."""
FINGER_ACTION_SCALE = 0.2
"""Metres of finger-width target change for a gripper action component of 1 (width-controlled
grippers; a force-band gripper reads the component as :mod:`grasp_interface.grip_band` says)."""
GRIPPERS = ("none", "width", "force_band")
"""What a task's gripper action component does: there is none (the fingers are held shut:
Reach, Push, Slide), it changes the finger width target by ``finger_action_scale`` metres per
unit with the fingers pushing with all the hand's force (PickAndPlace), or it drives the
force-band gripper of :mod:`grasp_interface.grip_band` within ``grip_band`` (the soft tasks)."""


class ObservationField(NamedTuple):
    """A named slice ``[start, stop)`` of an observation vector, its unit and its frame.

    ``frame`` names the frame whose origin a position is measured from (:data:`BASE_FRAME` on
    the contract); it is empty for quantities that do not depend on an origin (velocities,
    angles, widths). Every vector is given along the base frame's axes.
    """

    name: str
    start: int
    stop: int
    unit: str
    frame: str = ""


def build_layout(
    fields: Sequence[tuple[str, int, str, str]], start: int = 0
) -> list[ObservationField]:
    """Lays named fields out one after the other.

    Args:
        fields: ``(name, size, unit, frame)`` in observation order.
        start: Index of the first field.

    Returns:
        One :class:`ObservationField` per field, contiguous from ``start``.
    """
    layout = []
    for name, size, unit, frame in fields:
        layout.append(ObservationField(name, start, start + size, unit, frame))
        start += size
    return layout


def kept_indices(layout: Sequence[ObservationField], ignored: Sequence[str]) -> list[int]:
    """The observation indices left when the named fields are dropped, in order.

    Args:
        layout: The task's observation layout.
        ignored: Names of fields of ``layout`` to drop.

    Returns:
        The indices of every other field's values.

    Raises:
        ValueError: If a name is not a field of ``layout``, or nothing would be left.
    """
    names = {field.name for field in layout}
    unknown = sorted(set(ignored) - names)
    if unknown:
        raise ValueError(f"no observation field(s) {unknown}; the task has {sorted(names)}")
    kept = [
        i for field in layout if field.name not in ignored for i in range(field.start, field.stop)
    ]
    if not kept:
        raise ValueError("ignoring every observation field leaves nothing to observe")
    return kept


def validate_control_mode(control_mode: str) -> str:
    """Checks a control mode name.

    Args:
        control_mode: ``"ee"`` or ``"joints"``.

    Returns:
        The validated control mode.

    Raises:
        ValueError: If the control mode is unknown.
    """
    if control_mode not in CONTROL_MODES:
        raise ValueError(f"unknown control_mode {control_mode!r}; expected one of {CONTROL_MODES}")
    return control_mode


@dataclass(frozen=True)
class TaskSpec:
    """Static description of an environment's interface.

    Attributes:
        task: Task name, a key of :data:`TASKS`.
        reward_type: ``"sparse"`` or ``"dense"``; ``"sparse_grip_limit"`` or
            ``"dense_grip_limit"`` where the goal's last component is a grip limit (the soft
            task's ``grip_goal``): see :mod:`grasp_interface.rewards`. Every side builds the
            same reward function from it (:func:`~grasp_interface.rewards.make_reward_fn`).
        observation_dim: Length of the ``"observation"`` vector.
        goal_dim: Length of the ``"achieved_goal"`` and ``"desired_goal"`` vectors: the
            position, and for a grip-limit reward type the limit after it.
        action_dim: Length of the action vector.
        action_low: Lower bound of every action component.
        action_high: Upper bound of every action component.
        distance_threshold: Success radius in metres.
        max_episode_steps: Steps after which an episode is truncated.
        control_dt: Simulated seconds per step.
        control_mode: ``"ee"`` when the action moves the end effector in Cartesian space,
            ``"joints"`` when it moves the 7 arm joints; see :data:`CONTROL_MODES`.
        goal_frame_id: Frame of the achieved and desired goals (positions; a grip limit,
            a ratio, has none): :data:`~grasp_interface.frames.BASE_FRAME` on the contract.
        damage_penalty: Reward subtracted for each step on which the object is damaged (soft
            objects; 0 where nothing can be damaged): see :mod:`grasp_interface.rewards`.
        arm_action_scale: Where an arm action component of 1 puts the target, metres (``ee``)
            or radians (``joints``) ahead of where the arm is: see :data:`ARM_ACTION_SCALE`.
            A driver scales the policy's actions by it.
        finger_action_scale: Metres of finger-width target change for a gripper component of 1
            (tasks whose gripper opens): see :data:`FINGER_ACTION_SCALE`.
        gripper: What the gripper component does, one of :data:`GRIPPERS`.
        grip_band: ``(low, high)`` finger forces in N between which the object is held and not
            harmed (its preset's band: the squeeze of a ``"force_band"`` gripper, and the
            forces a ``"width"`` gripper's user should keep to), or ``None`` where any grip
            will do (rigid objects).
    """

    task: str
    reward_type: str
    observation_dim: int
    goal_dim: int
    action_dim: int
    action_low: float = -1.0
    action_high: float = 1.0
    distance_threshold: float = 0.05
    max_episode_steps: int = MAX_EPISODE_STEPS
    control_dt: float = TIMESTEP * N_SUBSTEPS
    control_mode: str = "ee"
    goal_frame_id: str = BASE_FRAME
    damage_penalty: float = 0.0
    arm_action_scale: float = ARM_ACTION_SCALE
    finger_action_scale: float = FINGER_ACTION_SCALE
    gripper: str = "width"
    grip_band: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        rewards.validate_reward_type(self.reward_type)
        if self.gripper not in GRIPPERS:
            raise ValueError(f"unknown gripper {self.gripper!r}; expected one of {GRIPPERS}")
        if self.grip_band is not None:
            band = tuple(float(force) for force in self.grip_band)
            if len(band) != 2 or not (0.0 < band[0] < band[1] and math.isfinite(band[1])):
                raise ValueError(
                    f"grip_band must be (low, high) N with 0 < low < high, got {self.grip_band!r}"
                )
            object.__setattr__(self, "grip_band", band)
        if self.gripper == "force_band" and self.grip_band is None:
            raise ValueError("a force_band gripper needs the grip_band it squeezes within")
        validate_control_mode(self.control_mode)
        if not isinstance(self.goal_frame_id, str):
            raise ValueError(f"goal_frame_id must be a frame name, got {self.goal_frame_id!r}")
        for name in ("observation_dim", "goal_dim", "action_dim", "max_episode_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if not self.action_low < self.action_high:
            raise ValueError(
                f"action_low must be < action_high, got {self.action_low} and {self.action_high}"
            )
        for name in ("distance_threshold", "control_dt", "arm_action_scale", "finger_action_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.damage_penalty) and self.damage_penalty >= 0.0):
            raise ValueError(f"damage_penalty must be finite and >= 0, got {self.damage_penalty!r}")
        if rewards.has_grip_limit(self.reward_type):
            if self.goal_dim < 2:
                raise ValueError(
                    f"reward_type {self.reward_type!r} needs a position and a grip limit in the "
                    f"goal: goal_dim must be >= 2, got {self.goal_dim}"
                )
            rewards.validate_grip_limit_penalty(self.reward_type, self.damage_penalty)

    def to_dict(self) -> dict[str, Any]:
        """Returns the fields as a plain dictionary."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TaskSpec:
        """Builds a spec from a dictionary such as the one :meth:`to_dict` returns.

        Args:
            data: Field values by name; fields with defaults may be omitted.

        Returns:
            The spec.

        Raises:
            ValueError: If a key is unknown, a required key is missing or a value is invalid.
        """
        fields = {field.name: field for field in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ValueError(f"unknown TaskSpec fields: {unknown}")
        missing = sorted(
            name
            for name, field in fields.items()
            if name not in data and field.default is dataclasses.MISSING
        )
        if missing:
            raise ValueError(f"missing TaskSpec fields: {missing}")
        values: dict[str, Any] = {
            name: float(value) if fields[name].type == "float" else value
            for name, value in data.items()
        }
        if values.get("grip_band") is not None:  # a JSON list
            values["grip_band"] = tuple(values["grip_band"])
        return cls(**values)
