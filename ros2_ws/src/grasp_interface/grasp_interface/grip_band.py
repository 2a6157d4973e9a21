"""The force-band gripper channel of the soft tasks: what the action's last component means.

A rigid cube can be gripped as hard as the hand can; a fruit only within a band of forces,
between what holds it and what bruises it. In the soft tasks the gripper component ``g`` in
[-1, 1] therefore does not set a width or a raw force. It drives a hand that is open or closed,
as franka_gripper's move and grasp actions are, and whose squeeze always lies inside the
object's band:

* **Open**, the hand closes on the step ``g`` falls below :data:`CLOSE_BELOW`. Otherwise
  ``g > 0`` widens the fingers (a move) and ``g <= 0`` keeps their width: an open hand never
  presses on anything.
* **Closed**, it opens only once ``g`` has stayed above :data:`OPEN_ABOVE` for
  :data:`RELEASE_STEPS` steps in a row. One step of exploration noise, however large, cannot
  drop a held fruit; a policy that means to let go says so twice.
* **Closed, the squeeze** is :func:`band_force`: the band's high end at ``g = -1``, its low end
  from :data:`OPEN_ABOVE` up, linearly between, so that every force of the band can be held
  without voting to open.

Both sides use this module: the simulator applies it, the scripted expert commands through it,
and a real driver implements the same rule with the hand's grasp action. The band itself
belongs to the object (``grasp_sim/config/soft_objects.yaml`` names one per preset); a hand that
may hold any of several fruits, and cannot tell which, squeezes within the band they share (the
file's mixes).
"""

from __future__ import annotations

CLOSE_BELOW = -0.5
"""An open hand closes on the step its gripper component falls below this."""
OPEN_ABOVE = 0.5
"""A closed hand opens once its gripper component has stayed above this for
:data:`RELEASE_STEPS` steps in a row."""
RELEASE_STEPS = 2
"""Steps in a row above :data:`OPEN_ABOVE` that open a closed hand."""


def band_force(gripper: float, low: float, high: float) -> float:
    """The squeeze in N per finger that a closed hand's gripper component commands.

    Args:
        gripper: The component, in [-1, 1] (clipped).
        low: The band's low end in N, commanded from :data:`OPEN_ABOVE` up.
        high: The band's high end in N, commanded at -1.
    """
    g = min(max(float(gripper), -1.0), OPEN_ABOVE)
    return low + (high - low) * (OPEN_ABOVE - g) / (OPEN_ABOVE + 1.0)


def command_for(fraction: float) -> float:
    """The gripper component that holds a closed hand at ``fraction`` of the way up its band
    (0: the low end, 1: the high end); the inverse of :func:`band_force`.

    Raises:
        ValueError: If ``fraction`` lies outside [0, 1].
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"a place in the band lies in [0, 1], got {fraction!r}")
    return OPEN_ABOVE - fraction * (OPEN_ABOVE + 1.0)


class BandState:
    """The open/closed decision of one hand, stepped once per control step.

    Attributes:
        closed: Whether the hand is closed (squeezing).
    """

    def __init__(self) -> None:
        self.closed = False
        self._votes = 0

    def close(self) -> None:
        """Closes the hand whatever the last command (a grasp start, a driver's grasp)."""
        self.closed, self._votes = True, 0

    def open(self) -> None:
        """Opens the hand whatever the last command (a reset, a driver's move)."""
        self.closed, self._votes = False, 0

    def step(self, gripper: float) -> bool:
        """Applies one step's gripper component; returns whether the hand is now closed."""
        if self.closed:
            self._votes = self._votes + 1 if gripper > OPEN_ABOVE else 0
            if self._votes >= RELEASE_STEPS:
                self.open()
        elif gripper < CLOSE_BELOW:
            self.close()
        return self.closed
