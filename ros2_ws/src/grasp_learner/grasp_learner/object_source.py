"""Where the learner's object state comes from: the simulator's ground truth, or a camera.

A real Panda has no topic that tells it where the object is. With ``object_source:=camera`` the
learner replaces every object field of the observation, and the object's position in the
achieved goal, by what a perception node (:mod:`grasp_perception`) estimated from the camera
frame of the same step:

* ``object_position``: the estimate's position; where the object was not seen (out of view,
  hidden, or no estimate arrived in time), the last position seen in the episode, and before any,
  :data:`UNSEEN_POSITION`;
* ``object_linear_velocity``: where the perception node placed the object by the closed hand
  (it is held), the hand's own velocity (the observation's ``ee_linear_velocity``, the robot's
  proprioception: a held object moves with the hand); elsewhere the difference of the last two
  positions over the control period (zero on an episode's first step, and on a step that saw
  nothing). Differencing alone lags the hand by half a control step and carries the estimate's
  jitter: the shipped PickAndPlace policy, in-process on 50 episodes, scored 0.64 with it
  against 0.74 with the hand's velocity for a held object (0.76 on ground truth);
* ``object_euler_xyz`` and ``object_angular_velocity``: zero, since a position estimate says
  nothing of them (a sphere has none; a cube's yaw is left to the grasp).

The observation keeps its size and layout, so that one policy can act on either source: a policy
trained on ground truth evaluated on the estimate is the HER paper's real-robot experiment
(Andrychowicz et al. 2017, section 4.6). The held position of an unseen object is therefore not
flagged in the observation; the perception node covers the closed hand (it places a held object
by the fingers), and :attr:`CameraObjectSource.frames_seen` counts what the camera saw.

The rewards and the success the environment reports are its own (the judge of a simulated
episode keeps ground truth, as a real robot's judge would); what HER relabels from is the
estimate, as a robot's learner would have it. An observation field that names the object and is
not one of the above is refused: it would leak ground truth past the camera.

This module is plain NumPy: :class:`grasp_learner.ros_env.RosVecEnv` feeds it each step's
estimates, and tests feed it made-up ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from grasp_interface import rewards
from grasp_interface.spec import ObservationField, TaskSpec

OBJECT_SOURCES = ("ground_truth", "camera")
"""The learner's ``object_source`` values."""
ESTIMATED = "object_position"
DIFFERENCED = "object_linear_velocity"
HAND_VELOCITY = "ee_linear_velocity"
"""The observation's hand velocity, which a held object's velocity is."""
UNOBSERVED = ("object_euler_xyz", "object_angular_velocity")
UNSEEN_POSITION = np.zeros(3)
"""The position an episode's observations hold until the object is first seen: the robot base,
where no object on the table can be."""


@dataclass(frozen=True)
class Estimates:
    """One step's estimates of a batch of environments.

    Attributes:
        seen: ``(num_envs,)`` bool: whether the frame saw the object.
        position: ``(num_envs, 3)`` float: the object's centre in the base frame, m (ignored
            where not seen; NaN there on the wire).
        held: ``(num_envs,)`` bool: whether the hand placed it (the estimate's source names
            the hand: the closed hand holds it); ``None``: nowhere.
    """

    seen: np.ndarray
    position: np.ndarray
    held: np.ndarray | None = None


def validate_object_source(value: str) -> str:
    """Checks an ``object_source`` value.

    Raises:
        ValueError: If it is not one of :data:`OBJECT_SOURCES`.
    """
    if value not in OBJECT_SOURCES:
        raise ValueError(f"object_source must be one of {OBJECT_SOURCES}, got {value!r}")
    return value


class CameraObjectSource:
    """Rewrites a batch of observations so that the object's state is the camera's estimate.

    Args:
        spec: The environment's task spec.
        layout: Its observation layout (the ``TaskSpec`` message's).
        num_envs: Environments in the batch.

    Raises:
        ValueError: If the layout has no ``object_position``, or a field naming the object that
            no estimate can stand for (ground truth the camera would not hide).
    """

    def __init__(self, spec: TaskSpec, layout: Sequence[ObservationField], num_envs: int) -> None:
        fields = {field.name: field for field in layout}
        if ESTIMATED not in fields:
            raise ValueError(
                f"object_source camera needs an '{ESTIMATED}' observation field; the task has "
                f"{sorted(fields)}"
            )
        known = {ESTIMATED, DIFFERENCED, *UNOBSERVED}
        leaking = sorted(
            name for name in fields if name.startswith("object_") and name not in known
        )
        if leaking:
            raise ValueError(
                f"object_source camera cannot stand for the ground-truth field(s) {leaking}: "
                "no estimate of them exists"
            )
        self._position = _slice(fields[ESTIMATED])
        self._velocity = _slice(fields[DIFFERENCED]) if DIFFERENCED in fields else None
        self._hand_velocity = _slice(fields[HAND_VELOCITY]) if HAND_VELOCITY in fields else None
        self._zeroed = [_slice(fields[name]) for name in UNOBSERVED if name in fields]
        self._goal_position = slice(0, 3)
        if rewards.goal_position(np.zeros(spec.goal_dim), spec.reward_type).shape != (3,):
            raise ValueError("object_source camera needs a goal whose position is the object's")
        self._dt = float(spec.control_dt)
        self._last = np.tile(UNSEEN_POSITION, (num_envs, 1))
        self._previous_seen = np.zeros(num_envs, dtype=bool)
        self.frames = 0
        """Frames answered so far, and of them the ones that saw the object."""
        self.frames_seen = 0

    def reset(self, batch: dict[str, np.ndarray], estimates: Estimates, rows=None) -> dict:
        """The first observations of new episodes (``rows``: those environments that reset;
        all of them if None), their earlier positions forgotten.
        """
        rows = np.arange(len(self._last)) if rows is None else np.asarray(rows)
        self._last[rows] = UNSEEN_POSITION
        self._previous_seen[rows] = False
        return self._apply(batch, estimates, first=np.isin(np.arange(len(self._last)), rows))

    def step(self, batch: dict[str, np.ndarray], estimates: Estimates) -> dict:
        """The observations of one step of every environment."""
        return self._apply(batch, estimates, first=np.zeros(len(self._last), dtype=bool))

    def _apply(self, batch: dict, estimates: Estimates, first: np.ndarray) -> dict:
        seen = np.asarray(estimates.seen, dtype=bool)
        position = np.asarray(estimates.position, dtype=np.float64)
        if seen.shape != first.shape or position.shape != (len(first), 3):
            raise ValueError(
                f"estimates for {len(first)} environments must be seen {first.shape} and "
                f"position {(len(first), 3)}, got {seen.shape} and {position.shape}"
            )
        seen = seen & np.all(np.isfinite(position), axis=1)
        now = np.where(seen[:, None], position, self._last)
        observation = np.array(batch["observation"], dtype=np.float64, copy=True)
        observation[:, self._position] = now
        if self._velocity is not None:
            moved = seen & self._previous_seen & ~first
            velocity = np.where(moved[:, None], (now - self._last) / self._dt, 0.0)
            if estimates.held is not None and self._hand_velocity is not None:
                held = seen & np.asarray(estimates.held, dtype=bool)
                hand = observation[:, self._hand_velocity]
                velocity = np.where(held[:, None], hand, velocity)
            observation[:, self._velocity] = velocity
        for part in self._zeroed:
            observation[:, part] = 0.0
        achieved = np.array(batch["achieved_goal"], dtype=np.float64, copy=True)
        achieved[:, self._goal_position] = now
        self._last = now
        self._previous_seen = seen
        self.frames += len(seen)
        self.frames_seen += int(seen.sum())
        return {**batch, "observation": observation, "achieved_goal": achieved}


def _slice(field: ObservationField) -> slice:
    return slice(field.start, field.stop)
