"""The force-band gripper channel's rule, without a simulator (the soft task's tests drive it
through the Panda)."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_interface import grip_band
from grasp_interface.grip_band import BandState, band_force, command_for


def _run(commands) -> list[bool]:
    state = BandState()
    return [state.step(g) for g in commands]


def test_an_open_hand_closes_only_below_the_threshold() -> None:
    assert _run([0.0, -0.4, -grip_band.OPEN_ABOVE, grip_band.CLOSE_BELOW]) == [False] * 4
    assert _run([0.0, -0.51, 0.0]) == [False, True, True]


def test_a_closed_hand_opens_only_after_steps_in_a_row_above_the_threshold() -> None:
    closed = [-1.0]
    # One step of any size (exploration noise, a random action) cannot open it.
    assert _run([*closed, 1.0, 0.0, 1.0, 0.3, 1.0]) == [True] * 6
    assert _run([*closed, 1.0, 1.0, 0.0]) == [True, True, False, False]
    assert grip_band.RELEASE_STEPS == 2
    # Open again, it needs a new close below the threshold.
    assert _run([*closed, 1.0, 1.0, -0.4, -0.6]) == [True, True, False, False, True]


def test_the_squeeze_stays_in_the_band_and_every_force_of_it_can_be_held() -> None:
    low, high = 3.7, 4.0
    commands = np.linspace(-1.5, 1.5, 301)
    forces = np.array([band_force(g, low, high) for g in commands])
    assert forces.min() == pytest.approx(low) and forces.max() == pytest.approx(high)
    assert np.all(np.diff(forces) <= 1e-12)  # more negative squeezes harder
    assert band_force(-1.0, low, high) == pytest.approx(high)
    assert band_force(grip_band.OPEN_ABOVE, low, high) == pytest.approx(low)
    for fraction in (0.0, 0.25, 0.5, 1.0):
        g = command_for(fraction)
        # Held at any place in the band, the command casts no vote to open.
        assert -1.0 <= g <= grip_band.OPEN_ABOVE
        assert band_force(g, low, high) == pytest.approx(low + fraction * (high - low))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        command_for(1.2)
