"""Soft objects: physical presets, their validation and randomisation, and a damage model.

Plain Python and NumPy (no simulator), so that a learner can judge damage from recorded forces.

**The reduced soft model.** Training simulates a soft object as a rigid sphere whose contacts are
spring-dampers (:meth:`grasp_sim.physics.PyBullet.set_contact_compliance`) of stiffness ``k``
and damping ``d`` per contact point. A sphere pressed by a flat pad makes one contact point, so
in a static squeeze each side sinks ``F / k`` into the pad, whatever the direction of the grasp,
at the cost of a rigid body (a plate squeeze measures ``F / k`` plus a constant 0.01 mm that
PyBullet's contact adds). The alternative, a rigid core with spring pads on prismatic
joints, deflects ``F / k`` too, but only along the pads' fixed axes: a sphere grasped from any
other side would be rigid. Indentation is therefore the contact's penetration depth.

**Elastic and measured force.** The force PyBullet reports for such a contact is the spring's
and the damper's together, ``k x + d v``: a pad arriving at 0.11 m/s on the tomato (``d`` about
40 N s/m) pushes with up to ``d v`` = 4.4 N before its spring is compressed at all (measured in
a plate squeeze: 3.6 N reported in the first substep of contact, at no compression). A bruise
is made by the squeeze the flesh bears, the spring's part, so damage is judged on the elastic
force ``k x`` (:meth:`SoftObjectPreset.elastic_force`), ``x`` the spring's compression: the
penetration less the constant slop PyBullet's solver leaves
(:data:`grasp_sim.physics.CONTACT_SLOP`, the 0.01 mm above). A damper spike at first touch is
the simulator's way of stopping two rigid bodies, not a load on the fruit.

**Stiffness from the material.** A sphere of radius ``R`` on a flat pad follows Hertz: contact
radius ``a = (3 F R / (4 E*))^(1/3)``, indentation ``delta = a^2 / R`` and peak pressure
``p_max = 3 F / (2 pi a^2)``, with the effective modulus ``1 / E* = (1 - nu^2) / E +
(1 - nu_pad^2) / E_pad`` (:func:`effective_modulus`). Hertz is stiffening (``F ~ delta^1.5``);
the linear spring is its secant at the preset's ``reference_force`` ``F_ref``, a design force
each preset names (where it should give as Hertz says; the damage rules do not depend on it)::

    k = F_ref / delta(F_ref) = (16 E*^2 R F_ref / 9)^(1/3)

so the reduced model indents as much as Hertz at ``F_ref``, less below it and more above
(Hertz stiffens with the load, the spring does not). The
damping is the critical damping of the object's mass on that spring, scaled by
``damping_ratio``: ``d = 2 zeta sqrt(k m)``.

**Damage** (:class:`DamageModel`, updated every physics substep): the Hertz peak pressure of
each pad's elastic force against the preset's critical pressure, the elastic force against a
force cap where a flat-pad value is published, and the energy of each impact on the table
(kinetic energy of the vertical speed just before contact) against an impact-energy threshold.
Pressure is the main rule: a flat pad spreads its load over the Hertz contact, so a force
measured with a narrow probe (a puncture force) says nothing about a flat finger. Which numbers
each preset uses, and where they come from, is in ``config/soft_objects.yaml``.

All quantities are SI: metres, kilograms, newtons, pascals, joules, seconds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from grasp_interface.robot_limits import HAND_CONTINUOUS_FORCE as HAND_FORCE

PRESETS_FILE = "soft_objects.yaml"
PACKAGE = "grasp_sim"
GRAVITY = 9.81
"""Gravitational acceleration in m/s^2, for energies derived from drop heights."""
GRIP_OVERSHOOT = 0.1
"""The most a closing force-band grip may overshoot its commanded force (as a fraction): a
preset's grip band tops out this far below the force that damages it."""
STIFFNESS_TOLERANCE = 0.01
"""Largest relative difference between a file's stated ``contact_stiffness`` and the formula."""

ArrayLike = float | np.ndarray


def effective_modulus(
    youngs_modulus: float, poisson_ratio: float, pad_modulus: float, pad_poisson: float
) -> float:
    """Hertz's effective modulus ``E*`` in Pa of two elastic bodies in contact.

    ``1 / E* = (1 - nu^2) / E + (1 - nu_pad^2) / E_pad``; an infinite ``pad_modulus`` is a rigid
    pad, leaving ``E / (1 - nu^2)``.
    """
    compliance = (1.0 - poisson_ratio**2) / youngs_modulus
    if math.isfinite(pad_modulus):
        compliance += (1.0 - pad_poisson**2) / pad_modulus
    return 1.0 / compliance


def hertz_contact_radius(force: ArrayLike, radius: float, modulus: float) -> ArrayLike:
    """Contact radius ``a = (3 F R / (4 E*))^(1/3)`` in metres; elementwise over ``force`` (N)."""
    return np.cbrt(3.0 * np.maximum(force, 0.0) * radius / (4.0 * modulus))


def hertz_peak_pressure(force: ArrayLike, radius: float, modulus: float) -> ArrayLike:
    """Peak contact pressure ``p_max = 3 F / (2 pi a^2)`` in Pa; elementwise, 0 where ``F <= 0``.

    Args:
        force: Normal force in N, any shape.
        radius: Radius of the sphere in metres.
        modulus: Effective modulus ``E*`` in Pa.
    """
    force = np.maximum(force, 0.0)
    # (6 F E*^2 / (pi^3 R^2))^(1/3) is 3F/(2 pi a^2) with a substituted; it is 0, not 0/0, at F=0.
    return np.cbrt(6.0 * force * modulus**2 / (math.pi**3 * radius**2))


def hertz_indentation(force: ArrayLike, radius: float, modulus: float) -> ArrayLike:
    """Indentation ``delta = a^2 / R`` in metres of a sphere on a flat pad; elementwise."""
    return hertz_contact_radius(force, radius, modulus) ** 2 / radius


def secant_stiffness(radius: float, modulus: float, reference_force: float) -> float:
    """The linear spring in N/m that indents as Hertz does at ``reference_force`` (N)."""
    return float(np.cbrt(16.0 * modulus**2 * radius * reference_force / 9.0))


@dataclass(frozen=True)
class FingerPad:
    """The finger pad's material, Hertz's second body.

    Attributes:
        youngs_modulus: Young's modulus in Pa; ``math.inf`` for a rigid pad.
        poisson_ratio: Poisson's ratio, in [0, 0.5]; irrelevant for a rigid pad.
    """

    youngs_modulus: float
    poisson_ratio: float


@dataclass(frozen=True)
class SoftObjectPreset:
    """A soft sphere: geometry, material, friction, damage thresholds and randomisation ranges.

    Attributes:
        name: Preset name.
        radius: Radius in metres.
        mass: Mass in kg.
        youngs_modulus: Young's modulus ``E`` of the object in Pa.
        poisson_ratio: Poisson's ratio ``nu`` of the object, in [0, 0.5).
        reference_force: Force ``F_ref`` in N at which the reduced model's linear contact spring
            matches Hertz (see the module docstring).
        damping_ratio: Contact damping as a fraction of critical damping.
        lateral_friction: Friction coefficient of the object's surface (PyBullet multiplies it
            with the other body's).
        critical_pressure: Hertz peak contact pressure in Pa above which the object is damaged;
            ``math.inf`` for none.
        force_cap: Elastic normal force of one pad in N above which the object is damaged;
            ``math.inf`` for none (the usual case: a cap needs a damage force measured with a
            flat pad or plate).
        impact_energy: Kinetic energy in J of an impact on the table at or above which the object
            is damaged; ``math.inf`` for none.
        youngs_modulus_range: ``(low, high)`` in Pa that :meth:`randomised` draws ``E`` from.
        mass_range: ``(low, high)`` in kg that :meth:`randomised` draws the mass from.
        grip_band: ``(low, high)`` pad forces in N that a closed force-band gripper squeezes
            within: the low end holds the heaviest fruit of :attr:`mass_range` by Coulomb
            friction with a margin, the high end lies :data:`GRIP_OVERSHOOT` below the
            :attr:`least_safe_force`, so that no squeeze within the band damages the fruit, and
            no higher than the Franka Hand's continuous force
            (:data:`grasp_interface.robot_limits.HAND_CONTINUOUS_FORCE`).
        pad: The finger pad the object is pressed by.
        assumed: Names of the fields whose values are assumptions or design choices rather than
            published measurements (the file says why).
    """

    name: str
    radius: float
    mass: float
    youngs_modulus: float
    poisson_ratio: float
    reference_force: float
    damping_ratio: float
    lateral_friction: float
    critical_pressure: float
    force_cap: float
    impact_energy: float
    youngs_modulus_range: tuple[float, float]
    mass_range: tuple[float, float]
    grip_band: tuple[float, float]
    pad: FingerPad
    assumed: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def effective_modulus(self) -> float:
        """Hertz's ``E*`` in Pa of the object against :attr:`pad`."""
        return effective_modulus(
            self.youngs_modulus, self.poisson_ratio, self.pad.youngs_modulus, self.pad.poisson_ratio
        )

    @property
    def contact_stiffness(self) -> float:
        """The reduced model's contact stiffness ``k`` in N/m per contact point."""
        return secant_stiffness(self.radius, self.effective_modulus, self.reference_force)

    @property
    def contact_damping(self) -> float:
        """The reduced model's contact damping ``d = 2 zeta sqrt(k m)`` in N s/m per point."""
        return 2.0 * self.damping_ratio * math.sqrt(self.contact_stiffness * self.mass)

    def elastic_force(self, compression: ArrayLike, pad_stiffness: float = math.inf) -> ArrayLike:
        """The elastic part in N of a pad's contact force: its spring's, without the damping.

        Args:
            compression: The contact spring's compression in metres (the penetration less the
                simulator's slop), elementwise; negative values count as none.
            pad_stiffness: The pad's own contact stiffness in N/m per contact point, in series
                with the object's (``math.inf``: a rigid pad).

        Returns:
            ``k x`` with ``k = 1 / (1 / k_object + 1 / k_pad)``, the pair's stiffness.
        """
        stiffness = self.contact_stiffness
        if math.isfinite(pad_stiffness):
            stiffness = 1.0 / (1.0 / stiffness + 1.0 / pad_stiffness)
        return stiffness * np.maximum(compression, 0.0)

    @property
    def lame_parameters(self) -> tuple[float, float]:
        """Lamé parameters ``(mu, lambda)`` in Pa for an FEM (Neo-Hookean) body of this material.

        ``mu = E / (2 (1 + nu))`` and ``lambda = E nu / ((1 + nu)(1 - 2 nu))``.
        """
        e, nu = self.youngs_modulus, self.poisson_ratio
        return e / (2.0 * (1.0 + nu)), e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def safe_force(self) -> float:
        """The largest elastic pad force in N that breaks neither the pressure rule nor the cap.

        Hertz's peak pressure grows as ``F^(1/3)``: ``p_max = (6 F E*^2 / (pi^3 R^2))^(1/3)``,
        so the critical pressure is reached at ``F = p_c^3 pi^3 R^2 / (6 E*^2)``.
        ``math.inf`` when nothing limits it.
        """
        return self._safe_force(self.effective_modulus)

    @property
    def least_safe_force(self) -> float:
        """The :attr:`safe_force` of the stiffest fruit :meth:`randomised` draws.

        The pressure under a force grows with ``E``: this is the most any episode's fruit takes
        unharmed.
        """
        stiffest = effective_modulus(
            self.youngs_modulus_range[1],
            self.poisson_ratio,
            self.pad.youngs_modulus,
            self.pad.poisson_ratio,
        )
        return self._safe_force(stiffest)

    def _safe_force(self, modulus: float) -> float:
        pressure_limited = (
            self.critical_pressure**3 * math.pi**3 * self.radius**2 / (6.0 * modulus**2)
        )
        return min(self.force_cap, pressure_limited)

    def peak_pressure(self, force: ArrayLike) -> ArrayLike:
        """Hertz peak pressure in Pa under a pad force (N), elementwise."""
        return hertz_peak_pressure(force, self.radius, self.effective_modulus)

    def hertz_indentation(self, force: ArrayLike) -> ArrayLike:
        """Hertz indentation in metres of one side under a pad force (N), elementwise."""
        return hertz_indentation(force, self.radius, self.effective_modulus)

    def randomised(self, rng: np.random.Generator) -> SoftObjectPreset:
        """Draws this episode's object: ``E``, then the mass, uniformly from their ranges.

        The contact stiffness and damping follow from the drawn values.

        Args:
            rng: The episode's random generator; exactly two draws are taken from it.
        """
        youngs_modulus = float(rng.uniform(*self.youngs_modulus_range))
        mass = float(rng.uniform(*self.mass_range))
        return dataclasses.replace(self, youngs_modulus=youngs_modulus, mass=mass)


_POSITIVE = ("radius", "mass", "youngs_modulus", "reference_force")
_NON_NEGATIVE = ("damping_ratio", "lateral_friction")
_THRESHOLDS = ("critical_pressure", "force_cap", "impact_energy")


def _validate(preset: SoftObjectPreset) -> None:
    def fail(field: str, why: str) -> None:
        raise ValueError(f"soft object preset {preset.name!r}: {field} {why}")

    for field in _POSITIVE:
        value = getattr(preset, field)
        if not (math.isfinite(value) and value > 0.0):
            fail(field, f"must be a finite number > 0, got {value!r}")
    for field in _NON_NEGATIVE:
        value = getattr(preset, field)
        if not (math.isfinite(value) and value >= 0.0):
            fail(field, f"must be a finite number >= 0, got {value!r}")
    for field in _THRESHOLDS:
        value = getattr(preset, field)
        if math.isnan(value) or value <= 0.0:
            fail(field, f"must be > 0 (inf for no limit), got {value!r}")
    if not 0.0 <= preset.poisson_ratio < 0.5:
        fail("poisson_ratio", f"must lie in [0, 0.5), got {preset.poisson_ratio!r}")
    if not preset.pad.youngs_modulus > 0.0:
        fail("pad.youngs_modulus", f"must be > 0 (inf: rigid), got {preset.pad.youngs_modulus!r}")
    if not 0.0 <= preset.pad.poisson_ratio <= 0.5:
        fail("pad.poisson_ratio", f"must lie in [0, 0.5], got {preset.pad.poisson_ratio!r}")
    for field in ("youngs_modulus", "mass"):
        low, high = getattr(preset, f"{field}_range")
        nominal = getattr(preset, field)
        if not (0.0 < low <= nominal <= high and math.isfinite(high)):
            fail(
                f"{field}_range",
                f"must be finite (low, high) with 0 < low <= {field} ({nominal!r}) <= high, "
                f"got {(low, high)!r}",
            )
    low, high = preset.grip_band
    hold = preset.mass_range[1] * GRAVITY / (2.0 * preset.lateral_friction)
    top = min(preset.least_safe_force / (1.0 + GRIP_OVERSHOOT), HAND_FORCE)
    if not (hold <= low < high <= top):
        fail(
            "grip_band",
            f"must be (low, high) with the least hold of the heaviest fruit ({hold:.4g} N) <= "
            f"low < high <= the safe force of the stiffest fruit less the grip's overshoot, and "
            f"the hand's {HAND_FORCE:g} N ({top:.4g} N), got {(low, high)!r}",
        )
    unknown = sorted(set(preset.assumed) - {f.name for f in dataclasses.fields(preset)})
    if unknown:
        fail("assumed", f"names fields that do not exist: {unknown}")


_FIELDS = (
    "radius",
    "mass",
    "youngs_modulus",
    "poisson_ratio",
    "contact_stiffness",
    "reference_force",
    "damping_ratio",
    "lateral_friction",
    "critical_pressure",
    "force_cap",
    "impact_energy",
)


def preset_from_mapping(name: str, entry: Mapping[str, Any], pad: FingerPad) -> SoftObjectPreset:
    """Builds and validates one preset from its mapping in the presets file.

    Args:
        name: Preset name.
        entry: The preset's keys: those of :data:`_FIELDS`, ``randomisation`` (with
            ``youngs_modulus`` and ``mass`` ranges), ``grip_band`` and optionally ``assumed``.
        pad: The finger pad.

    Raises:
        ValueError: Naming the preset and the field, if a key is missing or unknown, a value is
            not a number, a value is out of range, or the stated ``contact_stiffness`` is not
            the one its material gives.
    """
    where = f"soft object preset {name!r}"
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {type(entry).__name__}")
    expected = {*_FIELDS, "randomisation", "grip_band", "assumed"}
    missing = sorted({*_FIELDS, "randomisation", "grip_band"} - set(entry))
    unknown = sorted(set(entry) - expected)
    if missing or unknown:
        raise ValueError(f"{where}: missing keys {missing}, unknown keys {unknown}")
    values = {field: _number(where, field, entry[field]) for field in _FIELDS}
    stated_k = values.pop("contact_stiffness")
    ranges = entry["randomisation"]
    if not isinstance(ranges, Mapping) or set(ranges) != {"youngs_modulus", "mass"}:
        raise ValueError(f"{where}: randomisation must map exactly youngs_modulus and mass")
    assumed = entry.get("assumed", [])
    if not isinstance(assumed, list) or not all(isinstance(a, str) for a in assumed):
        raise ValueError(f"{where}: assumed must be a list of field names")
    preset = SoftObjectPreset(
        name=name,
        youngs_modulus_range=_range(where, "randomisation.youngs_modulus", ranges),
        mass_range=_range(where, "randomisation.mass", ranges),
        grip_band=_range(where, "grip_band", entry),
        pad=pad,
        assumed=tuple(assumed),
        **values,
    )
    derived = preset.contact_stiffness
    if abs(stated_k - derived) > STIFFNESS_TOLERANCE * derived:
        raise ValueError(
            f"{where}: contact_stiffness {stated_k!r} N/m is not (16 E*^2 R F_ref / 9)^(1/3) = "
            f"{derived:.6g} N/m of its material"
        )
    return preset


def _number(where: str, field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: {field} must be a number, got {value!r}")
    return float(value)


def _range(where: str, field: str, ranges: Mapping[str, Any]) -> tuple[float, float]:
    value = ranges[field.rpartition(".")[2]]
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(f"{where}: {field} must be [low, high], got {value!r}")
    low, high = (_number(where, field, v) for v in value)
    return low, high


def presets_path() -> Path:
    """Locates ``config/soft_objects.yaml``: the source tree's, else the installed share's."""
    source = Path(__file__).resolve().parents[1] / "config" / PRESETS_FILE
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        installed = Path(get_package_share_directory(PACKAGE)) / "config" / PRESETS_FILE
        if installed.is_file():
            return installed
    except (ImportError, PackageNotFoundError):
        pass
    raise FileNotFoundError(f"no config/{PRESETS_FILE} in package {PACKAGE}")


def _document(path: Path) -> Mapping[str, Any]:
    document = yaml.safe_load(path.read_text())
    if not isinstance(document, Mapping) or not (
        {"finger_pad", "presets"} <= set(document) <= {"finger_pad", "presets", "mixes"}
    ):
        raise ValueError(f"{path}: must map finger_pad and presets (and mixes, if any), only")
    return document


def load_presets(path: str | Path | None = None) -> dict[str, SoftObjectPreset]:
    """Loads and validates every preset of a presets file.

    Args:
        path: The YAML file; ``None`` for the package's ``config/soft_objects.yaml``.

    Returns:
        The presets by name, in file order.

    Raises:
        ValueError: If the file's layout or any preset is invalid; the message names the
            preset and the field.
    """
    path = presets_path() if path is None else Path(path)
    return _presets_of(_document(path), path)


def _presets_of(document: Mapping[str, Any], path: Path) -> dict[str, SoftObjectPreset]:
    pad_entry = document["finger_pad"]
    if not isinstance(pad_entry, Mapping) or set(pad_entry) != {"youngs_modulus", "poisson_ratio"}:
        raise ValueError(f"{path}: finger_pad must map exactly youngs_modulus and poisson_ratio")
    pad = FingerPad(
        _number("finger_pad", "youngs_modulus", pad_entry["youngs_modulus"]),
        _number("finger_pad", "poisson_ratio", pad_entry["poisson_ratio"]),
    )
    presets = document["presets"]
    if not isinstance(presets, Mapping) or not presets:
        raise ValueError(f"{path}: presets must be a non-empty mapping")
    return {str(name): preset_from_mapping(str(name), e, pad) for name, e in presets.items()}


@dataclass(frozen=True)
class SoftObjectMix:
    """The objects a soft task serves: one preset, or a named mix of presets, and the grip band
    of the hand that holds them.

    Each episode of a mix draws one of its presets uniformly, then that preset's randomisation:
    one policy for the produce range. The hand's band is the one every preset of the mix shares
    (:func:`shared_grip_band`): a driver cannot know which fruit it holds, so the squeeze a
    command gives must suit them all.

    Attributes:
        name: What the task was asked for: a preset (``"tomato"``), a mix (``"produce"``), or
            one preset held with a mix's band (``"produce/tomato"``, to score a mix's policy on
            one fruit).
        presets: The presets an episode draws from, at least one.
        grip_band: ``(low, high)`` in N.
    """

    name: str
    presets: tuple[SoftObjectPreset, ...]
    grip_band: tuple[float, float]


def shared_grip_band(presets: tuple[SoftObjectPreset, ...]) -> tuple[float, float]:
    """The grip band every preset allows: the largest low end and the smallest high end.

    Raises:
        ValueError: If the bands do not overlap (no squeeze suits every preset).
    """
    low = max(preset.grip_band[0] for preset in presets)
    high = min(preset.grip_band[1] for preset in presets)
    if low >= high:
        bands = ", ".join(f"{p.name} {p.grip_band[0]:g}-{p.grip_band[1]:g} N" for p in presets)
        raise ValueError(f"the grip bands do not overlap, no squeeze suits all of: {bands}")
    return low, high


def load_mixes(
    path: str | Path | None = None, presets: Mapping[str, SoftObjectPreset] | None = None
) -> dict[str, SoftObjectMix]:
    """Loads the named mixes of a presets file (its ``mixes``; none is no error).

    Args:
        path: The YAML file; ``None`` for the package's ``config/soft_objects.yaml``.
        presets: The file's presets, if loaded already.

    Raises:
        ValueError: If a mix is not a list of two or more distinct presets of the file, shares
            its name with a preset, or its presets' grip bands do not overlap.
    """
    path = presets_path() if path is None else Path(path)
    document = _document(path)
    return _mixes_of(document, path, _presets_of(document, path) if presets is None else presets)


def load_catalogue(
    path: str | Path | None = None,
) -> tuple[dict[str, SoftObjectPreset], dict[str, SoftObjectMix]]:
    """The presets and the mixes of a presets file, read once (see :func:`load_presets` and
    :func:`load_mixes`).
    """
    path = presets_path() if path is None else Path(path)
    document = _document(path)
    presets = _presets_of(document, path)
    return presets, _mixes_of(document, path, presets)


def _mixes_of(
    document: Mapping[str, Any], path: Path, presets: Mapping[str, SoftObjectPreset]
) -> dict[str, SoftObjectMix]:
    entries = document.get("mixes") or {}
    if not isinstance(entries, Mapping):
        raise ValueError(f"{path}: mixes must map names to lists of presets")
    mixes = {}
    for name, members in entries.items():
        name = str(name)
        where = f"{path}: mix {name!r}"
        if name in presets or "/" in name:
            raise ValueError(f"{where}: a mix's name must be no preset's and hold no '/'")
        if (
            not isinstance(members, list)
            or len(members) < 2
            or len(set(members)) != len(members)
            or not all(member in presets for member in members)
        ):
            raise ValueError(
                f"{where}: must list two or more distinct presets of {sorted(presets)}, "
                f"got {members!r}"
            )
        chosen = tuple(presets[member] for member in members)
        try:
            band = shared_grip_band(chosen)
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None
        mixes[name] = SoftObjectMix(name, chosen, band)
    return mixes


def resolve_soft_object(
    name: str,
    presets: Mapping[str, SoftObjectPreset] | None = None,
    mixes: Mapping[str, SoftObjectMix] | None = None,
) -> SoftObjectMix:
    """What a soft task's ``soft_object`` names: a preset, a mix, or ``MIX/PRESET`` (one of the
    mix's presets, always, held with the mix's band).

    Args:
        name: The name.
        presets: The presets; ``None`` loads the installed file's (and its mixes).
        mixes: The mixes; ``None`` loads the installed file's, or none where ``presets`` are
            given.

    Raises:
        ValueError: If the name is none of these; the message lists what there is.
    """
    if presets is None:
        presets, installed_mixes = load_catalogue()
        mixes = installed_mixes if mixes is None else mixes
    mixes = {} if mixes is None else mixes
    mix_name, _, member = name.partition("/")
    if not member and name in presets:
        preset = presets[name]
        return SoftObjectMix(name, (preset,), preset.grip_band)
    if mix_name in mixes:
        mix = mixes[mix_name]
        if not member:
            return mix
        for preset in mix.presets:
            if preset.name == member:
                return SoftObjectMix(name, (preset,), mix.grip_band)
        raise ValueError(
            f"soft_object {name!r}: {member!r} is not in the mix {mix_name!r} "
            f"({[preset.name for preset in mix.presets]})"
        )
    raise ValueError(
        f"unknown soft_object {name!r}; expected a preset of {sorted(presets)}, a mix of "
        f"{sorted(mixes)}, or MIX/PRESET"
    )


class DamageModel:
    """Judges whether a soft object was damaged, from what happens at every physics substep.

    Three rules, each against one threshold of the preset; the first one broken damages the
    object for the rest of the episode, and its reason is kept:

    * pressure: the Hertz peak pressure of a pad's elastic force (:func:`hertz_peak_pressure`)
      above :attr:`SoftObjectPreset.critical_pressure`;
    * force: a pad's elastic force above :attr:`SoftObjectPreset.force_cap`;
    * impact: landing on the table (its contact appears) with a kinetic energy
      ``m v_z^2 / 2``, ``v_z`` the vertical speed of the substep before, at or above
      :attr:`SoftObjectPreset.impact_energy`. A drop from height ``h`` lands with ``m g h``.

    The pad forces it takes are the contacts' elastic forces
    (:meth:`SoftObjectPreset.elastic_force` of the springs' compression), not the forces a
    simulator reports: those carry the contact damping's ``d v``, a spike at first touch that
    no fruit feels as a squeeze. The peaks are kept whether or not the object is damaged.

    Args:
        preset: The episode's object (after :meth:`SoftObjectPreset.randomised`).
    """

    def __init__(self, preset: SoftObjectPreset) -> None:
        self.preset = preset
        self._modulus = preset.effective_modulus
        self.reset()

    def reset(self, on_table: bool = True) -> None:
        """Starts an episode: no damage, no peaks.

        Args:
            on_table: Whether the object starts resting on the table (so that its contact is
                not an impact).
        """
        self._peak_pressure = 0.0
        self._peak_force = 0.0
        self._peak_impact = 0.0
        self._table_at_peak = 0.0
        self._reason: str | None = None
        self._touching = bool(on_table)
        self._velocity = 0.0

    @property
    def peak_pressure(self) -> float:
        """Highest Hertz peak pressure in Pa of any pad since :meth:`reset`."""
        return self._peak_pressure

    @property
    def peak_force(self) -> float:
        """Highest elastic normal force in N of any pad since :meth:`reset`."""
        return self._peak_force

    @property
    def table_force_at_peak(self) -> float:
        """The table's normal force in N on the object at the substep of :attr:`peak_force`: 0
        where the peak came with the object off the table (the grip's squeeze), more where a pad
        pressed it onto the table (the arm's push).
        """
        return self._table_at_peak

    @property
    def peak_impact_energy(self) -> float:
        """Highest impact energy in J on the table since :meth:`reset`."""
        return self._peak_impact

    @property
    def peak_grip_ratio(self) -> float:
        """The episode's peak grip as a share of what damages the object, since :meth:`reset`.

        The larger of :attr:`peak_pressure` over the critical pressure and :attr:`peak_force`
        over the force cap (a rule without a threshold, ``math.inf``, adds 0): 1.0 is the
        damage threshold, and above it the pressure or the force rule is broken. Dimensionless;
        it never decreases within an episode. The soft task's grip goal carries it
        (:mod:`grasp_interface.rewards`).
        """
        preset = self.preset
        return max(
            self._peak_pressure / preset.critical_pressure, self._peak_force / preset.force_cap
        )

    @property
    def impact_damaged(self) -> bool:
        """Whether the impact rule was broken since :meth:`reset`, whichever rule came first."""
        return self._peak_impact >= self.preset.impact_energy

    @property
    def damaged(self) -> bool:
        """Whether a rule was broken since :meth:`reset`."""
        return self._reason is not None

    @property
    def reason(self) -> str | None:
        """What damaged the object first, or ``None``."""
        return self._reason

    def update(
        self,
        pad_forces: np.ndarray,
        table_force: ArrayLike = 0.0,
        vertical_velocity: ArrayLike = 0.0,
    ) -> bool:
        """Takes in one substep, or several in order.

        Args:
            pad_forces: Elastic normal force of each pad in N (its contact spring's, without
                the damping): shape (P,) for one substep, (S, P) for S substeps.
            table_force: Normal force in N between the object and the table, () or (S,); a
                positive force is contact.
            vertical_velocity: The object's velocity along z in m/s, () or (S,).

        Returns:
            Whether the object is damaged.
        """
        forces = np.asarray(pad_forces, dtype=np.float64)
        forces = forces.reshape(1, -1) if forces.ndim <= 1 else forces
        steps = len(forces)
        table = np.broadcast_to(np.asarray(table_force, dtype=np.float64), (steps,))
        touching = table > 0.0
        velocity = np.broadcast_to(np.asarray(vertical_velocity, dtype=np.float64), (steps,))

        pad_force = forces.max(axis=1, initial=0.0)
        pressure = hertz_peak_pressure(pad_force, self.preset.radius, self._modulus)
        before = np.concatenate(([self._velocity], velocity[:-1]))
        landed = touching & ~np.concatenate(([self._touching], touching[:-1]))
        impact = np.where(landed, 0.5 * self.preset.mass * before**2, 0.0)

        if steps and pad_force.max() > self._peak_force:
            self._table_at_peak = float(max(table[int(np.argmax(pad_force))], 0.0))
        self._peak_force = max(self._peak_force, float(pad_force.max(initial=0.0)))
        self._peak_pressure = max(self._peak_pressure, float(pressure.max(initial=0.0)))
        self._peak_impact = max(self._peak_impact, float(impact.max(initial=0.0)))
        self._touching = bool(touching[-1]) if steps else self._touching
        self._velocity = float(velocity[-1]) if steps else self._velocity
        if self._reason is None:
            self._reason = self._first_violation(pad_force, pressure, impact, table)
        return self.damaged

    def _first_violation(
        self, pad_force: np.ndarray, pressure: np.ndarray, impact: np.ndarray, table: np.ndarray
    ) -> str | None:
        preset = self.preset
        broken = np.stack(
            (
                pressure > preset.critical_pressure,
                pad_force > preset.force_cap,
                impact >= preset.impact_energy,
            )
        )
        hits = np.flatnonzero(broken.any(axis=0))
        if hits.size == 0:
            return None
        step = hits[0]
        rule = int(np.argmax(broken[:, step]))
        # A pad pressing the fruit onto the table (the arm's force, not the grip's) says so.
        pinned = f", pressed onto the table ({table[step]:.1f} N)" if table[step] > 0.0 else ""
        if rule == 0:
            return (
                f"pressure: Hertz peak pressure {pressure[step] / 1e3:.1f} kPa above the critical "
                f"{preset.critical_pressure / 1e3:.1f} kPa (pad force {pad_force[step]:.2f} N"
                f"{pinned})"
            )
        if rule == 1:
            return (
                f"force: pad force {pad_force[step]:.2f} N above the cap {preset.force_cap} N"
                f"{pinned}"
            )
        return (
            f"impact: hit the table with {impact[step]:.3f} J, at or above "
            f"{preset.impact_energy:.3f} J (a drop of "
            f"{preset.impact_energy / (preset.mass * GRAVITY) * 100:.0f} cm)"
        )
