"""The errors of a stereo depth camera of the Intel RealSense D435 class, for the simulated one.

The simulator renders exact depth; a real RGB-D camera does not measure it so. Two of its
errors decide what a perception node has to cope with:

* **Noise growing with the square of the distance.** A stereo camera measures disparity, and
  depth is inversely proportional to it, so a constant disparity error becomes a depth error of
  ``z**2 * subpixel / (focal_px * baseline)``: the RMS error formula of Intel's D400-series
  datasheet (Intel RealSense D400 Series Product Family Datasheet, "Depth RMS error"), with the
  D435's 50 mm baseline, a subpixel (disparity) error of 0.08 pixel (the datasheet's typical
  value) and its focal length at 848 x 480 with the 87 degree horizontal depth field of view
  (848 / (2 tan 43.5 degrees) = 447 pixels). At the simulated camera's 1 m from the workspace
  that is 3.6 mm per pixel, whatever the rendered resolution: the noise is the sensor's.
* **Holes at edges.** Where the depth jumps (an object's silhouette against the table) one
  camera of the pair sees what the other cannot, and the camera reports no depth there. Each
  pixel whose depth lies more than ``edge_step`` (assumed: 2 cm) beyond a horizontal
  neighbour's, on the far side of the edge, becomes a hole, NaN as REP 118 has it for a depth
  image's missing values.

Pixels that saw nothing (at the far plane) stay as they are. The noise is drawn from a
generator the backend seeds with each episode's reset seed, so a seeded episode's frames repeat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

D435_BASELINE = 0.050
"""The D435's stereo baseline, m (datasheet)."""
D435_SUBPIXEL = 0.08
"""Disparity error, pixels: the datasheet's typical subpixel value."""
D435_FOCAL_PX = 447.0
"""Focal length of the D435's depth imagers at 848 x 480, pixels: 848 / (2 tan(87 deg / 2))."""


@dataclass(frozen=True)
class StereoDepthNoise:
    """The D435-class error model above.

    Attributes:
        baseline: Stereo baseline, m.
        subpixel: Disparity error (standard deviation), pixels.
        focal_px: The depth imagers' focal length, pixels.
        edge_step: Depth jump (m) between horizontal neighbours beyond which the far pixel is a
            hole (assumed).
    """

    baseline: float = D435_BASELINE
    subpixel: float = D435_SUBPIXEL
    focal_px: float = D435_FOCAL_PX
    edge_step: float = 0.02

    def sigma(self, depth: np.ndarray) -> np.ndarray:
        """The depth error's standard deviation (m) at each depth (m)."""
        return np.square(depth) * (self.subpixel / (self.focal_px * self.baseline))

    def apply(self, depth: np.ndarray, far: float, rng: np.random.Generator) -> np.ndarray:
        """A noisy copy of an exact depth image (m): noise, then holes (NaN) at its edges.

        Args:
            depth: (H, W) exact depth in metres; ``far`` (or beyond) where nothing was seen.
            far: The camera's far plane, m.
            rng: The noise's generator.
        """
        exact = np.asarray(depth, dtype=np.float32)
        seen = exact < far
        noisy = exact + (rng.standard_normal(exact.shape) * self.sigma(exact)).astype(np.float32)
        noisy = np.where(seen, noisy, exact)
        step = np.diff(exact, axis=1)  # right neighbour minus left
        hole = np.zeros(exact.shape, dtype=bool)
        hole[:, 1:] |= step > self.edge_step  # the right pixel lies beyond the edge
        hole[:, :-1] |= -step > self.edge_step  # the left one does
        return np.where(hole & seen, np.float32(np.nan), noisy).astype(np.float32)
