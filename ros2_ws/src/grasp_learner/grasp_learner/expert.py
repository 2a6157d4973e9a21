"""A scripted expert: hand-written policies for the object tasks, for demonstrations.

:class:`ScriptedExpert` maps one observation (the ``observation`` vector with its
``achieved_goal`` and ``desired_goal``, as a sim node or a robot driver sends it) to a
normalised end-effector action, with the fields found by name in the task's observation
layout. It keeps no state between steps: the phase of the motion (approach, descend, grasp,
carry; get behind, push) is read off the observation each time, so the expert can act on any
observation stream, a recorded or a real robot's included, and resumes sensibly after being
disturbed.

Actions follow the contract of the ``ee`` control mode: components in [-1, 1], the first three
an end-effector displacement of up to the spec's ``arm_action_scale`` metres per 25 Hz step
along the base frame's axes; for PickAndPlace a fourth changes the finger width by up to its
``finger_action_scale`` metres per step (``+`` opens, ``-`` closes). SoftPickAndPlace is
PickAndPlace with a force-band gripper (:mod:`grasp_interface.grip_band`): the expert closes the
hand with -1 and, once both pads press on the fruit, holds it :data:`SOFT_GRIP` of the way up
the fruit's band. With the width channel instead (the spec's ``gripper`` "width", the sim's
``force_band:=false``) the expert closes slowly, and on until the pads' forces reach the same
place in the band (:data:`WIDTH_CLOSE`, :data:`WIDTH_PER_NEWTON`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from grasp_interface import grip_band, rewards
from grasp_interface.spec import ObservationField, TaskSpec

CUBE_SIZE = 0.04
"""Edge of the Push and PickAndPlace cube, metres."""
PUCK_RADIUS = 0.03
"""Radius of the Slide puck, metres."""

SOFT_GRIP = 0.25
"""Where in the fruit's grip band the expert holds a soft object, from 0 (the band's low end,
three times what holds the heaviest fruit still) to 1 (its high end, just short of bruising the
stiffest): a quarter of the way up. Not the low end, though it is the gentlest squeeze that
holds: the band's low end is commanded at ``grip_band.OPEN_ABOVE`` (+0.5), where two steps
above it open the hand, so any disturbance of the command drops the fruit. Measured on the
tomato, seeds 500-519, with Gaussian noise on the executed actions: held at the low end 0.25
success with noise 0.05 and 0.15 with 0.2 (no damage: dropped); a quarter of the way up
(command +0.125) 1.00 and 0.90. Demonstrations that a learner's exploration disturbs, and a
policy that imitates them, need that margin. The carry's accelerations press the
fruit on one pad beyond the squeeze: held at the tomato's low end (3.7 N of its 3.7-18.6 N
band), a pad's elastic force peaked at 9.6 N. Measured on seeds 500-599: the tomato succeeds
unharmed in 1.00 of episodes at the band's low end, middle and top alike; the probe-capped
``tomato_harsh`` (band 3.7-4.0 N below a 4.5 N cap) in 0.90 at its low end, 1.00 once the
fingers open wide before the descent (:data:`SOFT_OPEN_WIDTH`)."""
SOFT_HELD_WIDTH = (0.01, 0.079)
"""Finger widths (m) between which the closed fingers hold a soft object of any preset (the
fruits are 30 to 60 mm across); below, they missed it."""
SOFT_OPEN_WIDTH = 0.075
"""Finger width (m) the hand opens to above a soft object before it descends onto it: the hand
opens at 0.1 m/s, and a descent that starts before it has lands the fingers on a wide fruit
(seeds 542 and 549: a peach pressed to 33-37 N, past its pressure rule, with the fingers at
52 mm on its 60 mm)."""
WIDTH_CLOSE = -0.01
"""Gripper component with which the width channel closes on a soft object: 2 mm of width per
25 Hz step (0.05 m/s, half the hand's top speed). Closing faster strikes the fruit: the
tomato's pads stiffen by about 3.6 N per mm each (its preset's contact stiffness), so one step
of -0.02 already adds about 7 N."""
WIDTH_PER_NEWTON = 0.0004
"""Metres of finger width the width channel's hold closes per newton that the pads' mean force
lies below the force it holds at: a fifth of what the tomato's two pads in series would ask (1.8
N per mm of width), so that the hold settles without overshoot. It only closes: with the target
at the measured width the finger motors lock where they are and keep the squeeze, and widening
a grip on a stiff object (the firm control) lets go of it at once."""
SOFT_TOUCH = 0.05
"""Normal force (N) each finger pad must feel for the expert to count a soft object as held: the
force-limited fingers close slowly, and a fruit is held only once both pads press on it."""

TASKS = ("reach", "push", "slide", "pick_and_place", "soft_pick_and_place")
"""The tasks the expert can do."""

_NEEDED = {
    "reach": ("ee_position",),
    "push": ("ee_position", "object_position", "object_linear_velocity"),
    "slide": ("ee_position", "object_position", "object_linear_velocity"),
    "pick_and_place": ("ee_position", "finger_width", "object_position"),
    "soft_pick_and_place": ("ee_position", "finger_width", "object_position", "pad_normal_forces"),
}
_POSITIONS = ("ee_position", "object_position")


def _horizontal(vector: np.ndarray) -> np.ndarray:
    return np.array([vector[0], vector[1], 0.0])


def _unit(vector: np.ndarray) -> tuple[np.ndarray, float]:
    norm = float(np.linalg.norm(vector))
    return (vector / norm if norm > 1e-9 else np.zeros_like(vector)), norm


def _funnel(ee: np.ndarray, target: np.ndarray, height: float) -> np.ndarray:
    """A waypoint toward ``target``'s x, y at ``height`` that descends no faster than it closes
    in sideways.

    The arm lags behind large sideways moves more than behind vertical ones, so a straight
    diagonal path would drop the fingers onto the object before they are above their target.
    """
    distance = float(np.linalg.norm(target[:2] - ee[:2]))
    return np.array([target[0], target[1], max(height, min(float(ee[2]), height + distance))])


class ScriptedExpert:
    """A stateless scripted policy for one task in the ``ee`` control mode.

    Args:
        spec: The task's interface description (task name, action size, control mode, goal
            frame).
        layout: The observation layout the environment announces (``get_task_spec``).
        noise: Standard deviation of Gaussian noise added to every action component before
            clipping, in action units; 0 acts deterministically.
        random_eps: Probability of replacing a step's action by a uniformly random one, as the
            learner's exploration does (its ``random_eps``); 0 never.
        rng: Source of the noise; a fresh unseeded generator when omitted.
        grip: Soft tasks: where in the grip band to hold, in [0, 1] (see :data:`SOFT_GRIP`).

    Raises:
        ValueError: If the task or control mode is not one the expert handles, the layout lacks
            a field it needs, a position is in another frame than the goals, ``noise`` is
            negative or ``random_eps`` outside [0, 1].

    The noise makes DART-style demonstrations (Laskey et al. 2017, "DART: Noise Injection for
    Robust Imitation Learning"): the environment executes the disturbed action, and
    :meth:`act_labelled` also returns what the expert meant, so that a learner imitating the
    labels learns to recover from the states that disturbances (its own exploration among them)
    lead to, rather than imitating the disturbance.
    """

    def __init__(
        self,
        spec: TaskSpec,
        layout: Sequence[ObservationField],
        noise: float = 0.0,
        rng: np.random.Generator | None = None,
        grip: float = SOFT_GRIP,
        random_eps: float = 0.0,
    ) -> None:
        if spec.task not in TASKS:
            raise ValueError(f"the scripted expert has no policy for task {spec.task!r}")
        if spec.control_mode != "ee":
            raise ValueError(
                f"the scripted expert acts in the 'ee' control mode, not {spec.control_mode!r}"
            )
        expected_dim = 4 if spec.task in ("pick_and_place", "soft_pick_and_place") else 3
        if spec.action_dim != expected_dim:
            raise ValueError(
                f"task {spec.task!r} should take {expected_dim} action values, the spec says "
                f"{spec.action_dim}"
            )
        if not (noise >= 0.0 and np.isfinite(noise)):
            raise ValueError(f"noise must be a finite number >= 0, got {noise!r}")
        if not 0.0 <= random_eps <= 1.0:
            raise ValueError(f"random_eps must lie in [0, 1], got {random_eps!r}")
        if not 0.0 <= grip <= 1.0:
            raise ValueError(f"grip must lie in [0, 1], got {grip!r}")
        fields = {field.name: field for field in layout}
        missing = [name for name in _NEEDED[spec.task] if name not in fields]
        if missing:
            raise ValueError(f"the observation layout of {spec.task!r} lacks {missing}")
        for name in _POSITIONS:
            if name in fields and fields[name].frame != spec.goal_frame_id:
                raise ValueError(
                    f"observation field {name!r} is in frame {fields[name].frame!r}, the goals "
                    f"in {spec.goal_frame_id!r}"
                )
        self.spec = spec
        self.noise = float(noise)
        self.random_eps = float(random_eps)
        self._rng = rng if rng is not None else np.random.default_rng()
        self._slices = {name: slice(field.start, field.stop) for name, field in fields.items()}
        soft = spec.task == "soft_pick_and_place"
        self._soft = soft
        # The width channel on a fruit (the band off): closed slowly, held by a force servo.
        self._width_servo = soft and spec.gripper == "width"
        if self._width_servo and spec.grip_band is None:
            raise ValueError("a soft task's width gripper needs the spec's grip_band to hold in")
        self._close = WIDTH_CLOSE if self._width_servo else -1.0
        self._hold = grip_band.command_for(grip) if soft else -1.0
        if self._width_servo:
            low, high = spec.grip_band
            self._hold_force = low + grip * (high - low)
        self._held_width = SOFT_HELD_WIDTH if soft else self.HELD_WIDTH
        self._policy = {
            "reach": self._reach,
            "push": self._push,
            "slide": self._slide,
            "pick_and_place": self._pick_and_place,
            "soft_pick_and_place": self._pick_and_place,
        }[spec.task]

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """The expert's action for one observation, or for a batch of them, disturbed by the
        expert's noise (:meth:`act_labelled` returns the undisturbed one as well).

        Args:
            obs: ``observation`` and ``desired_goal`` vectors, each ``(dim,)`` or ``(N, dim)``.

        Returns:
            The action, float64 in [-1, 1], shape ``(action_dim,)`` or ``(N, action_dim)``.
        """
        return self.act_labelled(obs)[0]

    def act_labelled(self, obs: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The action to execute and the label: the expert's own action for the same
        observation, which the noise disturbs (the two are equal without noise).

        Returns:
            ``(executed, label)``, each float64 in [-1, 1] of the shape :meth:`act` returns.
        """
        observation = np.asarray(obs["observation"], dtype=np.float64)
        # The position to take the object to: the expert grips by the fruit's band, whatever
        # grip limit the goal sets (grip_goal).
        goal = rewards.goal_position(
            np.asarray(obs["desired_goal"], dtype=np.float64), self.spec.reward_type
        )
        if observation.ndim == 1:
            label = self._policy(observation, goal)
        else:
            label = np.stack([self._policy(o, g) for o, g in zip(observation, goal, strict=True)])
        label = np.clip(label, -1.0, 1.0)
        return self._disturbed(label), label

    def _disturbed(self, labels: np.ndarray) -> np.ndarray:
        """The executed actions: Gaussian noise on every component, and with ``random_eps`` a
        uniformly random action instead, drawn per action as the learner's exploration does.
        """
        executed = labels
        if self.noise > 0.0:
            executed = executed + self._rng.normal(0.0, self.noise, size=labels.shape)
        if self.random_eps > 0.0:
            rows = labels.reshape(-1, labels.shape[-1])
            random = self._rng.uniform(-1.0, 1.0, size=rows.shape)
            pick = self._rng.random(len(rows)) < self.random_eps
            executed = np.where(pick[:, None], random, executed.reshape(rows.shape))
            executed = executed.reshape(labels.shape)
        return np.clip(executed, -1.0, 1.0)

    def _toward(self, ee: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The arm action that moves the end effector to ``target`` (as far as one step allows)."""
        return np.clip((target - ee) / self.spec.arm_action_scale, -1.0, 1.0)

    def _field(self, observation: np.ndarray, name: str) -> np.ndarray:
        return observation[self._slices[name]]

    # -- policies -------------------------------------------------------------------------------

    def _reach(self, observation: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return self._toward(self._field(observation, "ee_position"), goal)

    # PickAndPlace: how close (m) the grasp point must be to the cube's centre, horizontally
    # and vertically, to close the fingers; a held cube stays within the looser bound.
    DESCEND_REACH = 0.012
    GRASP_REACH = 0.02
    HOLD_REACH = 0.03
    # Height (m) above the cube's centre that the open fingers clear it at.
    APPROACH_HEIGHT = 0.05
    # Finger widths (m): closed on the cube lies between these; below, the fingers missed it.
    HELD_WIDTH = (0.6 * CUBE_SIZE, 1.15 * CUBE_SIZE)
    # Soft objects. A force-limited grip on a round fruit holds it with little to spare: PyBullet's
    # compliant contacts hold what Coulomb friction promises, m g / (2 mu) per pad, and no more
    # (measured on the tomato held still between the fingers, mu 0.5: it slips at 1.02 times
    # that, 1.14 N, and holds from 1.05 times on, creeping 0.5 mm as the force settles), while
    # the arm's accelerations ask for more; so every motion near or with a fruit is gentle.
    # - Close when the grasp point is this close (m) to the fruit's centre height: at its
    #   equator, where the fingers' squeeze does not press it into the table.
    SOFT_GRASP_HEIGHT = 0.006
    # - Approach this high (m) above its centre (a fruit is up to 6 cm tall), at up to
    #   SOFT_APPROACH_SPEED. Descend onto it at SOFT_DESCEND_SPEED: faster knocks it rolling,
    #   or strikes it hard enough to bruise it (seeds 500-599, damage of any cause: at 0.6, 7
    #   of 100 tomatoes and 41 of 100 tomato_harsh; at 0.3, 0 and 10).
    SOFT_APPROACH_HEIGHT = 0.08
    SOFT_APPROACH_SPEED = 1.0
    SOFT_DESCEND_SPEED = 0.3
    # - A held fruit goes straight up at SOFT_LIFT_SPEED until SOFT_LIFT_HEIGHT (m) above where
    #   it lay, then every axis speeds up with its height, SOFT_SPEED_GAIN of full speed per
    #   metre, up to SOFT_CARRY_SPEED: the height is the ramp's clock (the expert keeps no
    #   state), and a jerk of a fresh grip shakes the fruit out. It travels at least
    #   SOFT_CARRY_HEIGHT (m) above the table until within SOFT_GOAL_REACH (m) of the goal.
    SOFT_LIFT_SPEED = 0.2
    SOFT_LIFT_HEIGHT = 0.01
    SOFT_SPEED_GAIN = 25.0
    SOFT_CARRY_SPEED = 1.0
    SOFT_CARRY_HEIGHT = 0.04
    SOFT_GOAL_REACH = 0.02

    def _gently(self, arm: np.ndarray, speed: float) -> np.ndarray:
        """The arm action, no larger than ``speed`` for a soft object."""
        return np.clip(arm, -speed, speed) if self._soft else arm

    def _soft_carry(
        self, ee: np.ndarray, fruit: np.ndarray, goal: np.ndarray, width: float
    ) -> np.ndarray:
        """The arm action that carries a held fruit to the goal, as the constants above say."""
        rise = float(fruit[2]) - 0.5 * width  # above where it lay: its radius is half the width
        target = goal.copy()
        if float(np.linalg.norm(goal[:2] - fruit[:2])) > self.SOFT_GOAL_REACH:
            target[2] = max(float(goal[2]), 0.5 * width + self.SOFT_CARRY_HEIGHT)
        carry = self._toward(ee, target + (ee - fruit))
        if rise < self.SOFT_LIFT_HEIGHT:
            return np.array([0.0, 0.0, self.SOFT_LIFT_SPEED])
        ramp = min(self.SOFT_SPEED_GAIN * (rise - self.SOFT_LIFT_HEIGHT), 1.0)
        speed = ramp * self.SOFT_CARRY_SPEED
        limit = np.array([speed, speed, max(speed, self.SOFT_LIFT_SPEED)])
        return np.clip(carry, -limit, limit)

    def _hold_for(self, observation: np.ndarray) -> float:
        """The gripper component that keeps a held fruit at the expert's place in its band."""
        if not self._width_servo:
            return self._hold
        force = float(np.mean(self._field(observation, "pad_normal_forces")))
        change = min(force - self._hold_force, 0.0) * WIDTH_PER_NEWTON
        return float(max(change / self.spec.finger_action_scale, WIDTH_CLOSE))

    def _pick_and_place(self, observation: np.ndarray, goal: np.ndarray) -> np.ndarray:
        ee = self._field(observation, "ee_position")
        cube = self._field(observation, "object_position")
        width = float(self._field(observation, "finger_width")[0])
        offset = cube - ee
        lateral = float(np.linalg.norm(offset[:2]))
        vertical = abs(float(offset[2]))
        low, high = self._held_width
        held = low <= width <= high
        if self._soft:
            held = held and bool(np.all(self._field(observation, "pad_normal_forces") > SOFT_TOUCH))
        # A fruit is round and soft: close at its equator, and move gently near it and with it.
        soft = self._soft
        grasp_height = self.SOFT_GRASP_HEIGHT if soft else self.GRASP_REACH
        if lateral < self.HOLD_REACH and vertical < self.HOLD_REACH and held:
            # Held: carry the cube so that its centre reaches the goal, fingers kept closed.
            if soft:
                carry = self._soft_carry(ee, cube, goal, width)
                return np.append(carry, self._hold_for(observation))
            return np.append(self._toward(ee, goal + (ee - cube)), self._hold)
        if lateral < self.GRASP_REACH and vertical < grasp_height and width > low:
            return np.append(self._toward(ee, cube), self._close)
        if lateral < self.DESCEND_REACH or (
            lateral < self.GRASP_REACH and ee[2] < cube[2] + 0.5 * self.APPROACH_HEIGHT
        ):
            # Above the cube: straight down onto it, fingers open (a fruit's once they are wide
            # open: until then, hold the height).
            if soft and width < SOFT_OPEN_WIDTH:
                level = self._toward(ee, np.array([cube[0], cube[1], ee[2]]))
                return np.append(self._gently(level, self.SOFT_DESCEND_SPEED), 1.0)
            return np.append(self._gently(self._toward(ee, cube), self.SOFT_DESCEND_SPEED), 1.0)
        height = self.SOFT_APPROACH_HEIGHT if soft else self.APPROACH_HEIGHT
        above = cube + np.array([0.0, 0.0, height])
        approach = self.SOFT_APPROACH_SPEED if soft else 1.0
        if ee[2] < cube[2] + 0.5 * height and lateral < 2.0 * CUBE_SIZE:
            # Low beside the cube (a missed grasp): rise first, so the fingers do not strike it.
            rise = self._toward(ee, np.array([ee[0], ee[1], above[2]]))
            return np.append(np.clip(rise, -approach, approach), 1.0)
        return np.append(np.clip(self._toward(ee, above), -approach, approach), 1.0)

    # Push and Slide: half the footprint (m) of the closed fingers along the base frame's x and
    # y axes (they close along y), and the clearance (m) kept from an object while getting
    # behind it.
    FINGER_HALF_EXTENT = (0.012, 0.03)
    CLEARANCE = 0.01
    # How far off its place behind the object (m) the end effector may be, sideways, to push,
    # and how far closer to the object than its estimated contact offset.
    LINE_TOLERANCE = 0.015
    CONTACT_SLACK = 0.02
    # Height (m) of the end effector when pushing and when passing over the object.
    PUSH_HEIGHT = 0.02
    SAFE_HEIGHT = 0.08
    # Distance (m) from the goal at which the object is left where it is.
    PUSH_DONE = 0.025
    # Push: the most the end effector advances per step, and the cube's deceleration (m/s^2)
    # when sliding freely on the table (measured), which says how far a pushed cube coasts.
    PUSH_STEP = 0.018
    CUBE_DECELERATION = 2.45

    def _push(self, observation: np.ndarray, goal: np.ndarray) -> np.ndarray:
        ee = self._field(observation, "ee_position")
        cube = self._field(observation, "object_position")
        velocity = self._field(observation, "object_linear_velocity")
        direction, distance = _unit(_horizontal(goal - cube))
        coast = _coast(velocity, direction, self.CUBE_DECELERATION)
        if distance < self.PUSH_DONE or coast >= distance:
            # Close enough, or moving fast enough to slide the rest of the way: let go.
            return np.zeros(3)
        # The cube's half diagonal (whatever its yaw, it reaches no farther) plus the fingers'
        # reach along the push: where the end effector touches the cube.
        footprint = float(np.abs(direction[:2]) @ self.FINGER_HALF_EXTENT)
        contact = -(CUBE_SIZE / np.sqrt(2.0) + footprint) * direction
        behind = self._behind(ee, cube, direction, contact)
        if behind is not None:
            return behind
        # Behind the cube on its line to the goal: push, steering back onto the line.
        relative = _horizontal(ee - cube) - contact
        across = relative - float(relative @ direction) * direction
        target = ee + self.PUSH_STEP * direction - across
        target[2] = self.PUSH_HEIGHT
        return self._toward(ee, target)

    def _behind(
        self, ee: np.ndarray, thing: np.ndarray, direction: np.ndarray, contact: np.ndarray
    ) -> np.ndarray | None:
        """The action that brings the end effector to where it pushes ``thing`` along
        ``direction``, or ``None`` when it is there: low, at most a little beyond the contact
        offset ``contact`` (from the object's centre, horizontal) and close to its line.

        The end effector passes over the object at a safe height, and rises before moving
        sideways near the table, so that it never sweeps the object away.
        """
        relative = _horizontal(ee - thing) - contact
        along = float(relative @ direction)
        across = float(np.linalg.norm(relative - along * direction))
        low = ee[2] < self.PUSH_HEIGHT + 0.015
        if low and along < self.CONTACT_SLACK and across < 2.0 * self.LINE_TOLERANCE:
            return None
        start = thing + contact - self.CLEARANCE * direction
        start[2] = self.PUSH_HEIGHT
        if float(np.linalg.norm(_horizontal(start - ee))) < self.LINE_TOLERANCE:
            return self._toward(ee, start)
        if low:
            return self._toward(ee, np.array([ee[0], ee[1], self.SAFE_HEIGHT]))
        return self._toward(ee, _funnel(ee, start, self.SAFE_HEIGHT))

    # Slide: the puck's deceleration (m/s^2) when sliding freely (measured). The fingers' flat
    # face pushes the low-friction puck along the face's normal whatever the direction of the
    # push, so the end effector pushes with the corner of its footprint at this offset (m,
    # along x and y; measured) toward the puck, whose push goes through the puck's centre.
    PUCK_DECELERATION = 0.24
    FINGER_CORNER = (0.01, 0.02)
    # Directions closer to x than this (sine of the angle) are pushed with the face.
    CORNER_MIN_SINE = 0.05
    # The end effector's approach step (m) until it touches the puck; the share of the missing
    # speed it gains each step after that; what share of a commanded step the arm makes in one
    # control period at steady speed (measured at small steps: the arm comes to rest at each
    # target within its acceleration limits, so the share falls as the step grows).
    SLIDE_TOUCH_STEP = 0.006
    SLIDE_SPEED_GAIN = 0.6
    ARM_TRACKING = 0.45
    SLIDE_TIME = 1.4

    def _slide(self, observation: np.ndarray, goal: np.ndarray) -> np.ndarray:
        ee = self._field(observation, "ee_position")
        puck = self._field(observation, "object_position")
        velocity = self._field(observation, "object_linear_velocity")
        direction, distance = _unit(_horizontal(goal - puck))
        speed = float(_horizontal(velocity) @ direction)
        # The speed at which the puck reaches the goal as it stops, or (for far goals) while
        # still sliding at the end of the time it has left.
        a, time_left = self.PUCK_DECELERATION, self.SLIDE_TIME
        needed = max(np.sqrt(2.0 * a * distance), distance / time_left + 0.5 * a * time_left)
        if distance < self.PUSH_DONE or speed >= needed:
            # Fast enough to slide to the goal: stop and rise, so that the puck leaves the
            # fingers and the arm stays out of its way.
            return self._toward(ee, np.array([ee[0], ee[1], self.SAFE_HEIGHT]))
        side = float(np.clip(direction[1] / self.CORNER_MIN_SINE, -1.0, 1.0))
        corner = np.array([self.FINGER_CORNER[0], side * self.FINGER_CORNER[1], 0.0])
        contact = -PUCK_RADIUS * direction - corner
        behind = self._behind(ee, puck, direction, contact)
        if behind is not None:
            return behind
        relative = _horizontal(ee - puck) - contact
        gap = -float(relative @ direction)
        if gap > 0.005:
            # Touch the puck gently, so that the corner does not knock it off its line.
            target = ee + self.SLIDE_TOUCH_STEP * direction - (relative + gap * direction)
        else:
            # Then speed up with it, keeping the corner against it.
            dt = self.spec.control_dt
            speed = max(speed, 0.0)
            step = (speed + self.SLIDE_SPEED_GAIN * (needed - speed)) * dt / self.ARM_TRACKING
            target = puck + contact + min(step, self.spec.arm_action_scale) * direction
        target[2] = self.PUSH_HEIGHT
        return self._toward(ee, target)


def _coast(velocity: np.ndarray, direction: np.ndarray, deceleration: float) -> float:
    """How far (m) an object sliding with ``velocity`` travels along ``direction`` until it
    stops.
    """
    speed = float(_horizontal(velocity) @ direction)
    return speed**2 / (2.0 * deceleration) if speed > 0.0 else 0.0
