"""The simulated camera's depth errors: a D435-class stereo camera's noise and edge holes."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_sim.depth_noise import StereoDepthNoise

FAR = 3.0


def test_the_noise_grows_with_the_square_of_the_distance() -> None:
    noise = StereoDepthNoise()
    assert noise.sigma(np.array(1.0)) == pytest.approx(0.0036, abs=0.0001)  # 3.6 mm at 1 m
    rng = np.random.default_rng(0)
    spread = [
        float(np.std(noise.apply(np.full((200, 200), z, np.float32), FAR, rng) - z))
        for z in (0.5, 1.0)
    ]
    assert spread[1] / spread[0] == pytest.approx(4.0, rel=0.05)
    assert spread[1] == pytest.approx(float(noise.sigma(np.array(1.0))), rel=0.05)


def test_holes_open_beyond_an_edge_and_nothing_seen_stays_unseen() -> None:
    depth = np.full((4, 8), 1.0, np.float32)
    depth[:, 4:] = 1.2  # the table behind an object's right edge
    depth[:, 7] = FAR  # and nothing beyond that
    noisy = StereoDepthNoise().apply(depth, FAR, np.random.default_rng(1))
    assert np.all(np.isnan(noisy[:, 4]))  # the far side of the edge
    assert np.all(np.isfinite(noisy[:, :4])) and np.all(np.isfinite(noisy[:, 5:7]))
    assert np.all(noisy[:, 7] == FAR)
    flat = StereoDepthNoise().apply(np.full((4, 8), 1.0, np.float32), FAR, np.random.default_rng(1))
    assert np.all(np.isfinite(flat)) and flat.dtype == np.float32


def test_a_seed_repeats_the_frames_noise() -> None:
    depth = np.linspace(0.5, 1.5, 64, dtype=np.float32).reshape(8, 8)
    noise = StereoDepthNoise()
    a = noise.apply(depth, FAR, np.random.default_rng(7))
    b = noise.apply(depth, FAR, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, depth)
