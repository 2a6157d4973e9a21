"""The object's position from one registered RGB-D frame: segmentation by colour and by height
above the known table plane, then a fit of the object's known shape to the points it shows.

Plain Python (numpy only): the perception node wires it to the camera topics, and tests drive
it with synthetic frames and the simulator's renders alike.

The steps, for a frame of the contract's camera (``rgb8`` colour, ``32FC1`` depth in metres
along the optical axis, registered, pinhole ``K``) and the optical frame's pose in
``panda_link0``:

1. **Back-projection.** Every pixel with a finite depth short of the far plane becomes a point
   in the base frame: ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy`` in the optical frame,
   then rotated and moved by the camera's pose.
2. **Segmentation.** A pixel is the object's if its colour's chromaticity (``rgb / sum(rgb)``:
   brightness drops out, so a shadow or a dimmer light changes little) lies within
   :attr:`PerceptionConfig.colour_tolerance` of the object's, it is not too dark to judge, and
   its point lies more than :attr:`PerceptionConfig.min_height` above the table top and within
   the table's extent. The table, the arm and the floor are neutral in colour; a goal marker
   is another hue.
3. **Fit.** The object's known size puts the centre behind the visible surface where it belongs
   (a centroid of the visible points would sit up to a radius too close to the camera). A
   sphere (the soft fruit) is fitted by least squares on the points' distances to its surface,
   its radius known. A box (the cube) is taken as level: its yaw from the smallest rectangle
   around its points seen from above, its centre started half an edge behind the faces the
   camera sees and below its top face, then fitted by least squares on the points' signed
   distances from its surface (a depth camera's noise pushes the extremes that start it
   outwards; the fit of every point is not biased by it). A box tilted out of the horizontal
   (held askew in the hand) biases that by up to a fraction of its edge.
4. **Covariance.** From the fit's residuals, never below what the pixels' size allows (a pixel
   spans ``z / f`` metres; a centroid of ``n`` of them is known to about that over
   ``sqrt(12 n)``), so an estimate from few pixels says it is uncertain, plus the shape model's
   own error (:attr:`PerceptionConfig.shape_error`), which no number of pixels removes.

Fewer than :attr:`PerceptionConfig.min_pixels` object pixels is "not seen": the estimate says
so, with no position, rather than repeating an old one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

SHAPES = ("box", "sphere")


@dataclass(frozen=True)
class ObjectModel:
    """What the object looks like to the estimator.

    Attributes:
        shape: ``"box"`` (a cube) or ``"sphere"``.
        size: The box's edge or the sphere's radius, metres.
        colour: Its colour as the camera sees it under neutral light, RGB in [0, 1].
    """

    shape: str
    size: float
    colour: tuple[float, float, float]

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"shape must be one of {SHAPES}, got {self.shape!r}")
        if not (math.isfinite(self.size) and self.size > 0.0):
            raise ValueError(f"size must be a positive length in metres, got {self.size!r}")
        colour = np.asarray(self.colour, dtype=np.float64)
        in_range = np.all((colour >= 0.0) & (colour <= 1.0))
        if colour.shape != (3,) or not in_range or not colour.any():
            raise ValueError(
                f"colour must be three numbers in [0, 1], not all 0, got {self.colour!r}"
            )

    @property
    def chromaticity(self) -> np.ndarray:
        colour = np.asarray(self.colour, dtype=np.float64)
        return colour / colour.sum()


@dataclass(frozen=True)
class PerceptionConfig:
    """The scene the estimator knows, and its thresholds.

    The defaults are the simulated scene's: a 1.1 x 0.7 m table whose top is level with the
    robot's base plane, from 0.25 m behind the base to 0.85 m in front of it.

    Attributes:
        table_height: Height of the table top in the base frame, metres.
        table_x: The table's extent along the base frame's x, metres.
        table_y: Its extent along y.
        min_height: Points less than this above the table top are the table's, metres.
        colour_tolerance: Largest distance in chromaticity from the object's colour. 0.25:
            under the simulator's varied light and colours (``grasp_sim.appearance``: hue
            within 10 degrees, warm to cool white light) the cube's pixels lie up to 0.15 from
            its nominal colour (per-frame median, 100 starts; the tomato's up to 0.11), and
            nothing else above the table comes within 0.5 of either, so 0.25 leaves a margin of
            about 1.7 on one side and 2 on the other.
        min_brightness: Smallest mean of a pixel's R, G and B (in [0, 1]) whose colour is judged:
            darker pixels have no reliable hue.
        min_pixels: Fewest object pixels that make an estimate; fewer is "not seen".
        shape_error: Standard deviation (m) of how far the object's true surface lies from its
            model (a tessellated or squeezed sphere, a rounded cube): every estimate's
            covariance includes it, since no number of pixels removes it. Assumed: 2 mm (the
            simulator's tomato reads 1.7-1.8 mm off its centre however many pixels it shows,
            which a sphere tessellated in about 9 segments explains).
    """

    table_height: float = 0.0
    table_x: tuple[float, float] = (-0.25, 0.85)
    table_y: tuple[float, float] = (-0.35, 0.35)
    min_height: float = 0.003
    colour_tolerance: float = 0.25
    min_brightness: float = 0.08
    min_pixels: int = 5
    shape_error: float = 0.002


@dataclass(frozen=True)
class CameraView:
    """One camera's pinhole model and pose: what a ``sensor_msgs/CameraInfo`` and the optical
    frame's transform to ``panda_link0`` give.

    Attributes:
        k: The 3x3 intrinsic matrix, row-major (``CameraInfo.k``).
        position: The optical frame's origin in the base frame, metres.
        orientation: Its orientation, quaternion (x, y, z, w); optical z forward, x right,
            y down.
        far: Depth at and beyond which a pixel saw nothing, metres.
    """

    k: Sequence[float]
    position: Sequence[float]
    orientation: Sequence[float]
    far: float = math.inf


@dataclass(frozen=True)
class Estimate:
    """The estimator's answer for one frame.

    Attributes:
        seen: Whether the object was found; without it :attr:`position` and
            :attr:`covariance` are NaN.
        position: The object's centre in the base frame (3,), metres.
        covariance: Its 3x3 covariance, square metres.
        pixels: How many pixels were the object's.
        reason: Why it was not seen; empty when it was.
    """

    seen: bool
    position: np.ndarray
    covariance: np.ndarray
    pixels: int
    reason: str = ""
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    """The object's points in the base frame (n, 3), for inspection."""


def quaternion_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w), normalised first."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def back_project(depth: np.ndarray, view: CameraView) -> tuple[np.ndarray, np.ndarray]:
    """Points in the base frame (H, W, 3) of every pixel, and which pixels saw something (H, W).

    Raises:
        ValueError: If the depth is not a 2-D array.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (height, width), got shape {depth.shape}")
    k = np.asarray(view.k, dtype=np.float64).reshape(3, 3)
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    rows, cols = np.indices(depth.shape, dtype=np.float64)
    valid = np.isfinite(depth) & (depth > 0.0) & (depth < view.far)
    z = np.where(valid, depth, 0.0)
    optical = np.stack(((cols - cx) * z / fx, (rows - cy) * z / fy, z), axis=-1)
    rotation = quaternion_matrix(view.orientation)
    return optical @ rotation.T + np.asarray(view.position, dtype=np.float64), valid


class ObjectEstimator:
    """Finds one object of a known shape and colour in registered RGB-D frames.

    Args:
        model: The object's shape, size and colour.
        config: The table and the thresholds.
    """

    def __init__(self, model: ObjectModel, config: PerceptionConfig | None = None) -> None:
        self.model = model
        self.config = config if config is not None else PerceptionConfig()

    def mask(self, rgb: np.ndarray, points: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """The object's pixels (H, W): its colour, above the table, on the table's extent."""
        c = self.config
        colour = np.asarray(rgb, dtype=np.float64) / 255.0
        total = colour.sum(axis=-1)
        bright = total >= 3.0 * c.min_brightness
        chroma = colour / np.where(bright, total, 1.0)[..., None]
        near = np.linalg.norm(chroma - self.model.chromaticity, axis=-1) <= c.colour_tolerance
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        over_table = (
            (z > c.table_height + c.min_height)
            & (x >= c.table_x[0])
            & (x <= c.table_x[1])
            & (y >= c.table_y[0])
            & (y <= c.table_y[1])
        )
        return valid & bright & near & over_table

    def estimate(self, rgb: np.ndarray, depth: np.ndarray, view: CameraView) -> Estimate:
        """The object's position in one frame, or "not seen".

        Args:
            rgb: Colour image (H, W, 3) uint8, registered to ``depth``.
            depth: Depth (H, W) in metres along the optical axis.
            view: The camera's model and pose.

        Raises:
            ValueError: If the images' shapes disagree.
        """
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != np.shape(depth):
            raise ValueError(
                f"rgb must be (H, W, 3) registered to depth (H, W), got {rgb.shape} and "
                f"{np.shape(depth)}"
            )
        points, valid = back_project(depth, view)
        selected = self.mask(rgb, points, valid)
        n = int(selected.sum())
        if n < self.config.min_pixels:
            reason = (
                "no pixel of the object's colour above the table"
                if n == 0
                else f"{n} pixels of the object's colour, fewer than {self.config.min_pixels}"
            )
            return _not_seen(n, reason)
        object_points = points[selected]
        k = np.asarray(view.k, dtype=np.float64).reshape(3, 3)
        # A pixel's footprint at the object's depth; a centroid of n of them is known to about
        # footprint / sqrt(12 n) (a uniform error over one pixel, averaged).
        footprint = float(np.median(np.asarray(depth)[selected])) / k[0, 0]
        pixel = footprint**2 / 12.0
        model_error = self.config.shape_error**2
        floor = pixel / n + model_error
        camera = np.asarray(view.position, dtype=np.float64)
        if self.model.shape == "sphere":
            position, covariance = _fit_sphere(object_points, self.model.size, camera, floor)
        else:
            position, covariance = self._locate_box(object_points, camera, pixel, model_error)
        return Estimate(True, position, covariance, n, points=object_points)

    def _locate_box(
        self, points: np.ndarray, camera: np.ndarray, pixel: float, model_error: float
    ) -> tuple[np.ndarray, np.ndarray]:
        half = self.model.size / 2
        yaw = _box_yaw(points[:, :2])
        axes = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
        along = points[:, :2] @ axes.T  # coordinates along the box's two horizontal edges
        toward = (camera[:2] - points[:, :2].mean(axis=0)) @ axes.T
        # Along each edge, the points' extreme on the camera's side lies on the face it sees
        # (densely sampled, near its normal), and the centre lies half an edge behind it; the
        # far extreme is where the top face's grazing rows stop, which a pixel's footprint
        # blurs.
        centre_along = np.where(toward > 0.0, along.max(axis=0) - half, along.min(axis=0) + half)
        # Along an edge whose faces the camera sees edge-on (its line of sight nearly along
        # the other edge), neither extreme lies on a face it sees densely: both are the top
        # face's silhouette, each within a pixel, so their midpoint is the better centre.
        sideways = np.abs(toward) < self.EDGE_ON * np.linalg.norm(toward)
        centre_along = np.where(sideways, (along.max(axis=0) + along.min(axis=0)) / 2, centre_along)
        top = points[:, 2].max()
        on_top = points[points[:, 2] >= top - self.TOP_FACE_TOLERANCE]
        start = np.r_[centre_along @ axes, np.median(on_top[:, 2]) - half]
        # The extremes are single pixels, which a depth camera's noise pushes outwards: they only
        # start the fit of the box's surface to every point (least squares, unbiased by noise).
        # Along an edge whose side faces the camera sees edge-on, no surface point constrains
        # the fit, and the centre stays where the silhouette's extreme put it: known to about a
        # pixel's footprint (pixel is its square over 12).
        silhouette = np.zeros((3, 3))
        for axis in axes:
            edge = np.r_[axis, 0.0]
            silhouette += np.outer(edge, edge) / (12.0 * pixel)
        return _fit_box(points, start, yaw, half, pixel / len(points) + model_error, silhouette)

    TOP_FACE_TOLERANCE = 0.002
    """A box's points this close (m) below its highest make its top face."""
    EDGE_ON = 0.3
    """Below this share of the camera's horizontal offset along an edge, that edge's faces
    count as seen edge-on (within about 17 degrees of grazing)."""


def _box_distances(
    points: np.ndarray, centre: np.ndarray, rotation: np.ndarray, half: float
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of points from the surface of a cube (``half`` its half edge) at
    ``centre``, turned by ``rotation``, and their gradients with respect to the centre.
    """
    local = (points - centre) @ rotation  # coordinates along the box's axes
    excess = np.abs(local) - half
    outside = np.maximum(excess, 0.0) * np.sign(local)
    norm = np.linalg.norm(outside, axis=1)
    inside = norm <= 0.0
    distances = np.where(inside, excess.max(axis=1), norm)
    gradient = outside / np.maximum(norm, 1e-12)[:, None]  # along the local axes, at the point
    nearest = excess.argmax(axis=1)
    rows = np.flatnonzero(inside)
    gradient[rows] = 0.0
    gradient[rows, nearest[rows]] = np.sign(local[rows, nearest[rows]])
    return distances, -(gradient @ rotation.T)  # moving the centre moves the surface the other way


def _fit_box(
    points: np.ndarray,
    start: np.ndarray,
    yaw: float,
    half: float,
    floor: float,
    silhouette: np.ndarray | None = None,
    iterations: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares centre of a level cube of known size and yaw through ``points``
    (Gauss-Newton on their signed distances from its surface), from ``start``.

    ``silhouette`` is the information (inverse covariance, 1/m^2) that the start's extremes
    give along directions the surface leaves free: the covariance combines it with the fit's.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    centre = np.asarray(start, dtype=np.float64)
    start = centre
    damping = np.eye(3) * len(points) * 1e-3  # Levenberg: a face seen edge-on constrains little
    for _ in range(iterations):
        residuals, jacobian = _box_distances(points, centre, rotation, half)
        step = np.linalg.solve(jacobian.T @ jacobian + damping, -(jacobian.T @ residuals))
        centre = centre + step
        if np.linalg.norm(step) < 1e-7:
            break
    if np.linalg.norm(centre - start) > half:  # lost: the start is nearer than that
        centre = start
    residuals, jacobian = _box_distances(points, centre, rotation, half)
    variance = float(residuals @ residuals) / max(len(points) - 3, 1)
    information = jacobian.T @ jacobian / max(variance, 1e-12)
    if silhouette is not None:
        information = information + silhouette
    try:
        covariance = np.linalg.inv(information)
    except np.linalg.LinAlgError:
        covariance = np.full((3, 3), np.inf)
    return centre, covariance + np.eye(3) * floor


def _box_yaw(xy: np.ndarray) -> float:
    """Yaw in [0, pi/2) of the smallest rectangle around a box's points seen from above (its top
    face fills the square; its sides' points lie on the square's edges).
    """
    angles = np.radians(np.arange(0.0, 90.0, 1.0))
    cos, sin = np.cos(angles), np.sin(angles)
    u = xy[:, :1] * cos + xy[:, 1:] * sin
    v = -xy[:, :1] * sin + xy[:, 1:] * cos
    area = np.ptp(u, axis=0) * np.ptp(v, axis=0)
    return float(angles[int(np.argmin(area))])


def _not_seen(pixels: int, reason: str) -> Estimate:
    return Estimate(False, np.full(3, np.nan), np.full((3, 3), np.nan), pixels, reason)


def _fit_sphere(
    points: np.ndarray, radius: float, camera: np.ndarray, floor: float, iterations: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares centre of a sphere of known ``radius`` through ``points`` (Gauss-Newton on
    the radial residuals), started behind the points' centroid as seen from ``camera``.
    """
    centroid = points.mean(axis=0)
    ray = centroid - camera
    centre = centroid + ray / np.linalg.norm(ray) * radius * 0.5
    for _ in range(iterations):
        offsets = points - centre
        distances = np.linalg.norm(offsets, axis=1)
        distances = np.maximum(distances, 1e-9)
        residuals = distances - radius
        jacobian = -offsets / distances[:, None]
        step, *_ = np.linalg.lstsq(jacobian, -residuals, rcond=None)
        centre = centre + step
        if np.linalg.norm(step) < 1e-7:
            break
    offsets = points - centre
    residuals = np.linalg.norm(offsets, axis=1) - radius
    jacobian = -offsets / np.maximum(np.linalg.norm(offsets, axis=1), 1e-9)[:, None]
    dof = max(len(points) - 3, 1)
    variance = float(residuals @ residuals) / dof
    information = jacobian.T @ jacobian
    try:
        covariance = np.linalg.inv(information) * variance
    except np.linalg.LinAlgError:
        covariance = np.full((3, 3), np.inf)
    covariance = covariance + np.eye(3) * floor
    return centre, covariance
