"""Shadows for the camera's frames: a shadow map drawn from the light, applied to a finished frame.

TinyRenderer's own shadow map (``getCameraImage(shadow=1)``) streaks a flat table with lines of
false shadow at its default light distance and casts none beyond about 5 m, so the renderer
draws its own (plain numpy on the renderer's depth images, no physics server):

1. The scene's depth seen from the light: a distant, narrow camera on the light's direction
   (20 m away, its view 2 m across at the workspace), so that its rays are nearly parallel, as a
   lamp's or the sun's are over a table.
2. Each pixel of the camera's frame back-projected to the world by its depth, and looked up in
   that map: a point farther from the light than what the map saw there, by more than the
   map's own resolution allows on that slope, lies in shadow.
3. A shadowed pixel keeps only the ambient share of its light: its colour times
   ``ambient / (ambient + diffuse * cos(incidence))``, the incidence from a surface normal
   estimated from neighbouring depths. A surface facing away from the light is already dark.
"""

from __future__ import annotations

import math

import numpy as np

from grasp_sim.camera_model import linearize_depth, projection_matrix, view_matrix
from grasp_sim.rotations import look_at_quaternion, optical_frame_quaternion, quaternion_to_matrix

LIGHT_DISTANCE = 20.0
"""Distance (m) of the shadow map's camera from the workspace centre, along the light."""
MAP_RADIUS = 1.0
"""Half the width (m) of the workspace the shadow map covers."""
MAP_SIZE = 128
"""Pixels along each side of the shadow map (about 16 mm each at the workspace: 256 gave sharper
edges at twice the cost, 11 against 5 ms more per frame)."""
DEPTH_RANGE = 2.0
"""The map's depth reaches this far (m) before and beyond the workspace centre."""
BIAS = 0.004
"""Depth (m) by which a point must lie behind the map's surface to count as shadowed."""


class LightView:
    """The shadow map's camera: where it stands, and how points project into its map.

    Args:
        direction: Unit vector (3,) towards the light.
        centre: The workspace centre (3,) the map is centred on.
    """

    def __init__(self, direction: np.ndarray, centre: np.ndarray) -> None:
        direction = np.asarray(direction, dtype=np.float64)
        self.direction = direction / np.linalg.norm(direction)
        position = np.asarray(centre, dtype=np.float64) + LIGHT_DISTANCE * self.direction
        up = (1.0, 0.0, 0.0) if abs(self.direction[0]) < 0.9 else (0.0, 1.0, 0.0)
        optical = optical_frame_quaternion(look_at_quaternion(position, centre, up))
        self.view = view_matrix(position, optical)
        fov = math.degrees(2.0 * math.atan(MAP_RADIUS / LIGHT_DISTANCE))
        self.near = LIGHT_DISTANCE - DEPTH_RANGE
        self.far = LIGHT_DISTANCE + DEPTH_RANGE
        self.unshifted = projection_matrix(fov, 1.0, self.near, self.far)
        # The same half-pixel shift as the camera's: pixel centres at integer coordinates.
        shift = np.eye(4)
        shift[0, 3] = shift[1, 3] = -1.0 / MAP_SIZE
        self.projection = shift @ self.unshifted
        self.texel = 2.0 * MAP_RADIUS / MAP_SIZE

    def map_depth(self, zbuffer: np.ndarray) -> np.ndarray:
        """A depth-buffer image of the map in metres along the light's axis."""
        return linearize_depth(zbuffer, self.near, self.far)

    def lookup(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Map pixel rows, columns (nearest; -1 outside the map) and depths of points (N, 3)."""
        local = points @ self.view[:3, :3].T + self.view[:3, 3]
        depth = -local[:, 2]
        scale = self.unshifted[0, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc_x = scale * local[:, 0] / depth
            ndc_y = scale * local[:, 1] / depth
        column = np.rint(((ndc_x + 1.0) * MAP_SIZE - 1.0) / 2.0)
        row = np.rint(((1.0 - ndc_y) * MAP_SIZE - 1.0) / 2.0)
        inside = (column >= 0) & (column < MAP_SIZE) & (row >= 0) & (row < MAP_SIZE) & (depth > 0)
        return (
            np.where(inside, row, -1).astype(np.intp),
            np.where(inside, column, -1).astype(np.intp),
            depth,
        )


def world_points(
    depth: np.ndarray,
    intrinsics: tuple[float, float, float, float],
    position: np.ndarray,
    optical: np.ndarray,
) -> np.ndarray:
    """Back-projects a depth image (H, W) in metres to world points (H, W, 3).

    Args:
        depth: Distances along the optical axis.
        intrinsics: ``fx, fy, cx, cy`` in pixels.
        position: The optical frame's position (3,) in the world.
        optical: The optical frame's quaternion (x, y, z, w) in the world.
    """
    fx, fy, cx, cy = intrinsics
    height, width = depth.shape
    u = (np.arange(width) - cx) / fx
    v = (np.arange(height) - cy) / fy
    rays = np.stack(np.broadcast_arrays(u[None, :], v[:, None], np.ones((height, width))), axis=-1)
    return (rays * depth[..., None]) @ quaternion_to_matrix(optical).T + position


def surface_normals(points: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Unit normals (H, W, 3) of a grid of surface points, turned towards the eye."""
    du = np.gradient(points, axis=1)
    dv = np.gradient(points, axis=0)
    normals = np.cross(du, dv)
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 1e-12)
    towards = np.einsum("hwk,hwk->hw", normals, eye - points) < 0.0
    normals[towards] *= -1.0
    return normals


def shade(
    rgb: np.ndarray,
    depth: np.ndarray,
    far: float,
    points: np.ndarray,
    light: LightView,
    shadow_depth: np.ndarray,
    eye: np.ndarray,
    ambient: float,
    diffuse: float,
) -> np.ndarray:
    """Darkens the shadowed pixels of a frame in place and returns their mask (H, W).

    Args:
        rgb: The frame's colours (H, W, 3 or 4) uint8; the first three channels are darkened.
        depth: Its depth (H, W) in metres; pixels at ``far`` show nothing and stay lit.
        far: The camera's far plane.
        points: The pixels' world points (H, W, 3) (:func:`world_points`).
        light: The shadow map's camera.
        shadow_depth: The map (``MAP_SIZE``, ``MAP_SIZE``) in metres (:meth:`LightView.map_depth`).
        eye: The camera's position (3,), to orient the normals.
        ambient: The light's ambient share.
        diffuse: The light's diffuse share.
    """
    height, width = depth.shape
    normals = surface_normals(points, eye)
    incidence = normals @ light.direction
    row, column, distance = light.lookup(points.reshape(-1, 3))
    seen = row >= 0
    occluder = np.full(row.shape, np.inf)
    occluder[seen] = shadow_depth[row[seen], column[seen]]
    cosine = np.clip(incidence.ravel(), 0.05, 1.0)
    # A texel spans this much depth on a surface at this slope to the light.
    slack = BIAS + light.texel * np.sqrt(1.0 - cosine**2) / cosine
    shadowed = (
        (distance > occluder + slack) & (incidence.ravel() > 0.0) & (depth.ravel() < far * 0.999)
    ).reshape(height, width)
    factor = ambient / (ambient + diffuse * np.clip(incidence, 0.0, 1.0))
    colours = rgb[..., :3]
    colours[shadowed] = np.rint(colours[shadowed] * factor[shadowed, None]).astype(np.uint8)
    return shadowed
