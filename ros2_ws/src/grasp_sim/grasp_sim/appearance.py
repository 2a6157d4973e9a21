"""How the camera's scene looks: lighting, surface colours and the camera's pose error.

Plain math, no physics server. A :class:`Appearance` is what the renderer draws with; the
backend draws one per episode from :class:`AppearanceRanges` (seeded by the reset) when any
randomisation is on, so that a learner or a perception node never sees the same picture twice,
as the seed report asks of a simulator meant to carry over to a camera (section 7: lighting,
shadows, fruit differing in colour). The physics never reads any of it.

The ranges are assumed, not measured, and chosen to cover what a lab camera sees:

* **Light** from a direction above the table (elevation 30-90 degrees, any azimuth; a ceiling
  lamp or a window), with diffuse and ambient shares of 0.3-0.6 each (0.95 in all by default: the
  sum from 0.6, a dim room, to 1.2, a bright one, beyond which the table washes out) and a colour
  between warm (1.0, 0.9, 0.8) and cool (0.85, 0.9, 1.0) white.
* **The object's colour** with its hue turned by up to 10 degrees and its brightness scaled by
  0.8-1.2 (ripe fruit differ that much; a dyed cube barely does).
* **The table top** a light grey of 0.65-0.95 with a tint of up to 0.05 per channel, the floor
  0.05-0.3.
* **Shadows** (on or off, not drawn): the renderer's own shadow map (:mod:`grasp_sim.shadows`),
  under the drawn light or, without it, a steady one above and behind the table.
* **The camera's pose** off its published (calibrated) pose by up to
  ``camera_position_error`` metres along each axis and ``camera_angle_error`` degrees about
  each axis: a calibration error, which the images show and the published pose does not.
"""

from __future__ import annotations

import colorsys
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_sim.rotations import quaternion_multiply

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Lighting:
    """TinyRenderer's light: a directional light with ambient, diffuse and specular shares.

    Attributes:
        direction: Unit vector (3,) from the scene towards the light, in the world frame.
        colour: The light's RGB in [0, 1].
        ambient: Share of a surface's colour lit regardless of direction.
        diffuse: Share lit in proportion to the cosine of the light's incidence.
        specular: Share of highlights.
        shadows: Whether bodies cast shadows (the renderer's own shadow map,
            :mod:`grasp_sim.shadows`).
    """

    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    colour: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.35
    specular: float = 0.05
    shadows: bool = False

    def __post_init__(self) -> None:
        if not np.linalg.norm(self.direction) > 1e-9:
            raise ValueError(f"the light's direction must be non-zero, got {self.direction}")
        for name in ("ambient", "diffuse", "specular"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not all(0.0 <= c <= 1.0 for c in self.colour) or len(self.colour) != 3:
            raise ValueError(f"colour must be three numbers in [0, 1], got {self.colour}")

    def render_arguments(self) -> dict[str, object]:
        """``pybullet.getCameraImage``'s keyword arguments for this light."""
        direction = np.asarray(self.direction, dtype=np.float64)
        return {
            "lightDirection": (direction / np.linalg.norm(direction)).tolist(),
            "lightColor": list(self.colour),
            "lightAmbientCoeff": self.ambient,
            "lightDiffuseCoeff": self.diffuse,
            "lightSpecularCoeff": self.specular,
        }


@dataclass(frozen=True)
class Appearance:
    """Everything the renderer draws with beyond the bodies' shapes and poses.

    Attributes:
        lighting: The light; ``None`` keeps TinyRenderer's own (the frames of a camera without
            any of this).
        colours: RGBA per body name, replacing the colour the body was created with; bodies not
            named keep theirs.
        camera_offset: The camera's true pose relative to its configured one: a translation
            (3,) in metres in the world frame, then a rotation vector (3,) in radians in the
            camera's body frame.
    """

    lighting: Lighting | None = None
    colours: Mapping[str, RGBA] = field(default_factory=dict)
    camera_offset: tuple[float, float, float, float, float, float] = (0.0,) * 6

    def camera_pose(
        self, position: np.ndarray, body_orientation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The camera's true position (3,) and body quaternion (x, y, z, w), given its configured
        ones.
        """
        offset = np.asarray(self.camera_offset, dtype=np.float64)
        turn = Rotation.from_rotvec(offset[3:]).as_quat()  # scipy's order: x, y, z, w
        return position + offset[:3], quaternion_multiply(body_orientation, turn)


STEADY_LIGHTING = Lighting(direction=(-0.3, 0.3, 1.0))
"""The light of shadows without randomised light: above the table, a little behind and to the
robot's left, with TinyRenderer's default shares, so that the shadows fall beside what casts
them."""
NOMINAL = Appearance()


@dataclass(frozen=True)
class AppearanceRanges:
    """What varies from episode to episode, and by how much (see the module documentation).

    Attributes:
        light: Whether the light's direction, shares and colour vary.
        colours: Whether the object's, the table's and the floor's colours vary.
        shadows: Whether bodies cast shadows (on or off for every episode, not drawn).
        camera_position_error: Largest error in metres of the camera's position along each axis.
        camera_angle_error: Largest error in degrees of the camera's orientation about each
            axis.
    """

    light: bool = False
    colours: bool = False
    shadows: bool = False
    camera_position_error: float = 0.0
    camera_angle_error: float = 0.0

    LIGHT_ELEVATION_DEG = (30.0, 90.0)
    DIFFUSE = (0.3, 0.6)
    AMBIENT = (0.3, 0.6)
    WARM_WHITE = (1.0, 0.9, 0.8)
    COOL_WHITE = (0.85, 0.9, 1.0)
    HUE_TURN_DEG = 10.0
    BRIGHTNESS = (0.8, 1.2)
    TABLE_GREY = (0.65, 0.95)
    TABLE_TINT = 0.05
    FLOOR_GREY = (0.05, 0.3)

    def __post_init__(self) -> None:
        if not 0.0 <= self.camera_position_error <= 0.05:
            raise ValueError(
                f"camera_position_error must be in [0, 0.05] m, got {self.camera_position_error}"
            )
        if not 0.0 <= self.camera_angle_error <= 5.0:
            raise ValueError(
                f"camera_angle_error must be in [0, 5] degrees, got {self.camera_angle_error}"
            )

    @property
    def varies(self) -> bool:
        """Whether any part changes from episode to episode."""
        return (
            self.light
            or self.colours
            or self.camera_position_error > 0.0
            or self.camera_angle_error > 0.0
        )

    @property
    def nominal(self) -> bool:
        """Whether every episode looks as it does to a camera without any of this."""
        return not (self.varies or self.shadows)

    def sample(self, rng: np.random.Generator, base_colours: Mapping[str, RGBA]) -> Appearance:
        """Draws one episode's appearance.

        Args:
            rng: The episode's generator.
            base_colours: The colours the bodies were created with, by name: ``object``,
                ``table`` and ``plane`` (the floor) are varied where present.

        Returns:
            The appearance; the nominal light, colours and pose where a part does not vary.
        """
        lighting = dataclasses.replace(STEADY_LIGHTING, shadows=True) if self.shadows else None
        if self.light:
            elevation = math.radians(rng.uniform(*self.LIGHT_ELEVATION_DEG))
            azimuth = rng.uniform(-math.pi, math.pi)
            warmth = rng.uniform()
            colour = tuple(
                float(w + (c - w) * warmth)
                for w, c in zip(self.WARM_WHITE, self.COOL_WHITE, strict=True)
            )
            lighting = Lighting(
                direction=(
                    math.cos(elevation) * math.cos(azimuth),
                    math.cos(elevation) * math.sin(azimuth),
                    math.sin(elevation),
                ),
                colour=colour,  # type: ignore[arg-type]
                ambient=float(rng.uniform(*self.AMBIENT)),
                diffuse=float(rng.uniform(*self.DIFFUSE)),
                shadows=self.shadows,
            )
        colours: dict[str, RGBA] = {}
        if self.colours:
            if "object" in base_colours:
                colours["object"] = turned_colour(
                    base_colours["object"],
                    math.radians(rng.uniform(-self.HUE_TURN_DEG, self.HUE_TURN_DEG)),
                    float(rng.uniform(*self.BRIGHTNESS)),
                )
            grey = rng.uniform(*self.TABLE_GREY)
            tint = rng.uniform(-self.TABLE_TINT, self.TABLE_TINT, size=3)
            table = np.clip(grey + tint, 0.0, 1.0)
            colours["table"] = (*(float(c) for c in table), 1.0)  # type: ignore[assignment]
            floor = float(rng.uniform(*self.FLOOR_GREY))
            colours["plane"] = (floor, floor, floor, 1.0)
        position = rng.uniform(-1.0, 1.0, size=3) * self.camera_position_error
        angles = rng.uniform(-1.0, 1.0, size=3) * math.radians(self.camera_angle_error)
        return Appearance(
            lighting=lighting,
            colours=colours,
            camera_offset=tuple(float(v) for v in (*position, *angles)),  # type: ignore[arg-type]
        )


def turned_colour(rgba: RGBA, hue_turn: float, brightness: float) -> RGBA:
    """A colour with its hue turned by ``hue_turn`` radians and its value scaled (clipped to 1)."""
    h, s, v = colorsys.rgb_to_hsv(*rgba[:3])
    hue = (h + hue_turn / (2.0 * math.pi)) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, s, min(1.0, v * brightness))
    return (r, g, b, rgba[3])
