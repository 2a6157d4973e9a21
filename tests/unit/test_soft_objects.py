"""Soft objects: presets and their validation, randomisation, the reduced and the FEM model in a
squeeze, the damage model, and the tetrahedral meshes the FEM body is made of."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import meshio
import numpy as np
import pybullet
import pytest
import yaml

from grasp_interface.robot_limits import HAND_CONTINUOUS_FORCE
from grasp_sim import tet_mesh
from grasp_sim.physics import CONTACT_SLOP, PyBullet
from grasp_sim.soft_objects import (
    GRAVITY,
    DamageModel,
    FingerPad,
    SoftObjectPreset,
    effective_modulus,
    hertz_contact_radius,
    hertz_indentation,
    hertz_peak_pressure,
    load_catalogue,
    load_mixes,
    load_presets,
    presets_path,
    resolve_soft_object,
    shared_grip_band,
)
from grasp_sim.soft_squeeze import FemSphere, squeeze_reduced
from grasp_sim.tasks import SoftPickAndPlace

PRESETS = load_presets()
SOFT = ("tomato", "peach", "strawberry")
HARSH = "tomato_harsh"
SUBSTEP = 0.002


def fruit(name: str) -> SoftObjectPreset:
    return PRESETS[name]


# --- presets -------------------------------------------------------------------------------------


def test_every_preset_loads_and_validates() -> None:
    assert {"firm", *SOFT, HARSH} <= set(PRESETS)
    for preset in PRESETS.values():
        assert preset.contact_stiffness > 0.0 and preset.contact_damping > 0.0
        mu, lam = preset.lame_parameters
        assert mu > 0.0 and lam > 0.0
        assert preset.pad.youngs_modulus == math.inf
    # The control is the stiffest and is never damaged.
    assert all(PRESETS["firm"].contact_stiffness > fruit(n).contact_stiffness * 10 for n in SOFT)
    assert PRESETS["firm"].critical_pressure == math.inf


# Each preset's damage thresholds and grip band, as config/soft_objects.yaml cites them:
# (critical pressure Pa, force cap N, impact energy J, grip band N).
THRESHOLDS = {
    "firm": (math.inf, math.inf, math.inf, (30.0, 70.0)),
    "tomato": (1.1e5, math.inf, 0.18, (3.7, 18.6)),
    HARSH: (1.1e5, 4.5, 0.18, (3.7, 4.0)),
    "peach": (2.249e5, math.inf, 0.4178, (4.5, 25.0)),
    "strawberry": (7.346e4, math.inf, 0.022, (0.48, 5.7)),
}


@pytest.mark.parametrize("name", sorted(THRESHOLDS))
def test_each_preset_has_its_cited_thresholds_and_band(name: str) -> None:
    preset = PRESETS[name]
    pressure, cap, impact, band = THRESHOLDS[name]
    assert (preset.critical_pressure, preset.force_cap, preset.impact_energy) == (
        pressure,
        cap,
        impact,
    )
    assert preset.grip_band == band
    # A value no measurement gave is named as assumed: an uncapped fruit's missing cap too.
    if name != "firm" and math.isinf(preset.force_cap):
        assert "force_cap" in preset.assumed


def test_the_default_tomato_is_judged_as_a_flat_pad_loads_it() -> None:
    tomato, harsh = PRESETS["tomato"], PRESETS[HARSH]
    assert SoftPickAndPlace.DEFAULT_OBJECT == "tomato"
    # No probe's puncture force caps a flat pad: Hertz's 110 kPa is reached at 20.5 N on the
    # stiffest fruit of the range and 57.0 N on the softest (the 20-57 N).
    assert math.isinf(tomato.force_cap)
    assert tomato.least_safe_force == pytest.approx(20.505, abs=0.01)
    softest = dataclasses.replace(tomato, youngs_modulus=tomato.youngs_modulus_range[0])
    assert softest.safe_force == pytest.approx(56.96, abs=0.01)
    # The 11 mm flat-ended probe's 9.8 N that left ripe tomatoes uninjured is 103 kPa of mean
    # pressure, within the critical pressure.
    assert 9.8 / (math.pi * 0.0055**2) < tomato.critical_pressure
    # The probe-capped variant is the same fruit with the 4.5 N puncture force as a cap.
    assert harsh.force_cap == 4.5 and harsh.least_safe_force == 4.5
    uncapped = dataclasses.replace(
        harsh, name="tomato", force_cap=math.inf, grip_band=(3.7, 18.6), assumed=tomato.assumed
    )
    assert uncapped == tomato


def test_derived_pressures_are_hertz_at_the_published_bruising_loads() -> None:
    # Peach: 44 N held for 1 min bruised (Vergano et al.); strawberry: 9.8 N for 2 s
    # (Ferreira et al.). Each is the Hertz pressure of that load on the nominal fruit.
    for name, load in (("peach", 44.0), ("strawberry", 9.8)):
        preset = PRESETS[name]
        assert preset.peak_pressure(load) == pytest.approx(preset.critical_pressure, rel=1e-3)
        assert preset.safe_force == pytest.approx(load, rel=2e-3)


@pytest.mark.parametrize("name", sorted(THRESHOLDS))
def test_each_grip_band_follows_the_files_rule(name: str) -> None:
    preset = PRESETS[name]
    low, high = preset.grip_band
    hold = 3.0 * preset.mass_range[1] * GRAVITY / (2.0 * preset.lateral_friction)
    top = min(preset.least_safe_force / 1.1, HAND_CONTINUOUS_FORCE)
    # low: 3 x the heaviest fruit's Coulomb hold, rounded up; high: the least safe force less
    # the grip's overshoot, or the hand's 70 N, rounded down; to a tenth of a newton, the
    # firm control and the peach to a whole one.
    rounding = 1.0 if name in ("firm", "peach") else 0.1
    assert hold <= low < hold + rounding
    assert top - rounding < high <= top
    assert high <= HAND_CONTINUOUS_FORCE


def _write_with(tmp_path: Path, change) -> Path:
    document = yaml.safe_load(presets_path().read_text())
    change(document)
    path = tmp_path / "soft_objects.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda d: d["presets"]["tomato"].pop("force_cap"),
            r"'tomato'.*missing keys \['force_cap'\]",
        ),
        (lambda d: d["presets"]["peach"].update(radius=-0.03), r"'peach': radius must be"),
        (lambda d: d["presets"]["tomato"].update(poisson_ratio=0.5), r"poisson_ratio must lie"),
        (lambda d: d["presets"]["tomato"].update(mass="heavy"), r"'tomato': mass must be a number"),
        (lambda d: d["presets"]["tomato"].update(contact_stiffness=5000.0), r"contact_stiffness"),
        (
            lambda d: d["presets"]["strawberry"]["randomisation"].update(mass=[0.02, 0.03]),
            r"'strawberry': mass_range must be",
        ),
        (lambda d: d["presets"]["peach"].update(assumed=["colour"]), r"assumed names fields"),
        (lambda d: d["presets"]["peach"].update(critical_pressure=0.0), r"critical_pressure must"),
        # A band above the stiffest tomato's safe force less the overshoot (18.64 N) ...
        (lambda d: d["presets"]["tomato"].update(grip_band=[3.7, 19.0]), r"'tomato': grip_band"),
        # ... above the harsh variant's cap less the overshoot (4.09 N) ...
        (lambda d: d["presets"][HARSH].update(grip_band=[3.7, 4.2]), r"'tomato_harsh': grip_band"),
        # ... below what holds the heaviest strawberry (0.159 N) ...
        (lambda d: d["presets"]["strawberry"].update(grip_band=[0.1, 5.7]), r"grip_band"),
        # ... or above the hand's continuous 70 N.
        (lambda d: d["presets"]["firm"].update(grip_band=[30.0, 75.0]), r"'firm': grip_band"),
    ],
)
def test_a_bad_preset_is_refused_naming_the_field(tmp_path: Path, change, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        load_presets(_write_with(tmp_path, change))


def test_the_produce_mix_holds_its_fruits_within_the_band_they_share() -> None:
    presets = load_presets()
    produce = load_mixes()["produce"]
    assert [preset.name for preset in produce.presets] == ["tomato", "peach", "strawberry"]
    # The peach's low end (what holds the heaviest peach), the strawberry's top (what bruises
    # the stiffest strawberry): a squeeze in it suits every fruit of the mix.
    assert produce.grip_band == (presets["peach"].grip_band[0], presets["strawberry"].grip_band[1])
    for preset in produce.presets:
        assert preset.grip_band[0] <= produce.grip_band[0] < produce.grip_band[1]
        assert produce.grip_band[1] <= preset.grip_band[1]
    one = resolve_soft_object("produce/peach")
    assert [p.name for p in one.presets] == ["peach"] and one.grip_band == produce.grip_band
    alone = resolve_soft_object("peach")
    assert alone.presets == (presets["peach"],) and alone.grip_band == presets["peach"].grip_band
    with pytest.raises(ValueError, match="'firm' is not in the mix 'produce'"):
        resolve_soft_object("produce/firm")
    with pytest.raises(ValueError, match="a mix of \\['produce'\\]"):
        resolve_soft_object("banana")
    with pytest.raises(ValueError, match="do not overlap"):
        shared_grip_band((presets["firm"], presets["tomato"]))


@pytest.mark.parametrize(
    ("mixes", "message"),
    [
        ({"salad": ["tomato", "cucumber"]}, "two or more distinct presets"),
        ({"salad": ["tomato"]}, "two or more distinct presets"),
        ({"salad": ["tomato", "tomato"]}, "two or more distinct presets"),
        ({"tomato": ["tomato", "peach"]}, "no preset's"),
        ({"hard": ["firm", "strawberry"]}, "do not overlap"),
    ],
)
def test_a_bad_mix_is_refused_naming_it(tmp_path: Path, mixes, message: str) -> None:
    path = _write_with(tmp_path, lambda document: document.update(mixes=mixes))
    with pytest.raises(ValueError, match=message):
        load_mixes(path)
    with pytest.raises(ValueError, match=message):
        load_catalogue(path)


def test_the_catalogue_is_the_presets_and_the_mixes_of_one_reading() -> None:
    presets, mixes = load_catalogue()
    assert presets == load_presets() and mixes == load_mixes()


def test_randomisation_stays_in_range_and_is_seeded() -> None:
    tomato = fruit("tomato")
    draws = [tomato.randomised(np.random.default_rng(seed)) for seed in range(200)]
    moduli = np.array([d.youngs_modulus for d in draws])
    masses = np.array([d.mass for d in draws])
    assert moduli.min() >= tomato.youngs_modulus_range[0]
    assert moduli.max() <= tomato.youngs_modulus_range[1]
    assert masses.min() >= tomato.mass_range[0] and masses.max() <= tomato.mass_range[1]
    # The ranges are covered, not just respected.
    assert np.ptp(moduli) > 0.8 * np.diff(tomato.youngs_modulus_range)[0]
    again = tomato.randomised(np.random.default_rng(7))
    assert again == draws[7]
    assert draws[7] != draws[8]
    # The reduced model's stiffness follows the drawn material.
    stiffer = max(draws, key=lambda d: d.youngs_modulus)
    assert stiffer.contact_stiffness > tomato.contact_stiffness
    assert stiffer.radius == tomato.radius and stiffer.force_cap == tomato.force_cap


# --- Hertz ---------------------------------------------------------------------------------------


def test_hertz_numbers_match_a_hand_calculation() -> None:
    # By hand: E* = 0.4 MPa / (1 - 0.3^2) = 439 560.44 Pa; F = 2 N, R = 0.03 m:
    # a = (3 * 2 * 0.03 / (4 * 439 560.44))^(1/3) = (1.023750e-7)^(1/3) = 4.67805 mm,
    # p_max = 3 * 2 / (2 pi a^2) = 43 636 Pa, delta = a^2 / R = 0.729471 mm.
    modulus = effective_modulus(0.4e6, 0.3, math.inf, 0.0)
    assert modulus == pytest.approx(439_560.44, rel=1e-8)
    assert hertz_contact_radius(2.0, 0.03, modulus) == pytest.approx(4.67805e-3, rel=1e-5)
    assert hertz_peak_pressure(2.0, 0.03, modulus) == pytest.approx(43_636, rel=1e-4)
    assert hertz_indentation(2.0, 0.03, modulus) == pytest.approx(0.729471e-3, rel=1e-5)
    # Two equal bodies of E = 1 MPa, nu = 0.5: 1 / E* = 2 * 0.75 / 1 MPa.
    assert effective_modulus(1e6, 0.5, 1e6, 0.5) == pytest.approx(666_666.67, rel=1e-8)
    # Elementwise over forces; no pressure without force.
    pressures = hertz_peak_pressure(np.array([[0.0, 2.0], [16.0, -1.0]]), 0.03, modulus)
    np.testing.assert_allclose(pressures, [[0.0, 43_636], [87_271, 0.0]], rtol=1e-4)
    # The reduced model indents as Hertz does at its reference force.
    tomato = fruit("tomato")
    delta = tomato.reference_force / tomato.contact_stiffness
    assert delta == pytest.approx(tomato.hertz_indentation(tomato.reference_force), rel=1e-9)


# --- squeeze: reduced model and FEM body ---------------------------------------------------------


@pytest.mark.parametrize("name", ["tomato", "peach"])
def test_a_static_squeeze_indents_the_reduced_model_force_over_k(name: str) -> None:
    preset = fruit(name)
    forces = np.array([0.25, 1.0]) * preset.reference_force
    result = squeeze_reduced(preset, forces)
    np.testing.assert_allclose(result.contact_force, forces, rtol=0.01)
    # F / k, and the constant slop PyBullet's solver leaves on top of it.
    np.testing.assert_allclose(
        result.indentation, forces / preset.contact_stiffness + CONTACT_SLOP, rtol=0.01
    )


def test_the_fem_body_loads_indents_more_under_more_force_and_resets() -> None:
    preset = fruit("tomato")
    fem = FemSphere(preset, cells=2)
    try:
        assert len(fem.rest_nodes) == len(fem.mesh.nodes) == 27
        np.testing.assert_allclose(np.ptp(fem.rest_nodes, axis=0), 2 * preset.radius, rtol=1e-6)
        first = fem.squeeze(np.array([1.0, 4.0]), settle_steps=100)
        assert 0.0 < first.indentation[0] < first.indentation[1] < preset.radius / 4
        fem.reset()
        np.testing.assert_allclose(fem.nodes(), fem.rest_nodes, atol=1e-12)
        for _ in range(20):
            fem.sim.substep()
        np.testing.assert_allclose(fem.nodes(), fem.rest_nodes, atol=1e-9)
        second = fem.squeeze(np.array([4.0]), settle_steps=100)
        assert second.indentation[0] == pytest.approx(first.indentation[1], rel=0.02)
    finally:
        fem.close()


# --- damage --------------------------------------------------------------------------------------


def squeeze_damage(preset: SoftObjectPreset, force: float) -> DamageModel:
    damage = DamageModel(preset)
    damage.reset(on_table=False)
    squeeze_reduced(preset, np.array([force]), settle_steps=150, on_substep=damage.update)
    return damage


@pytest.mark.parametrize("name", ["firm", *SOFT, HARSH])
def test_a_squeeze_at_the_top_of_each_band_passes(name: str) -> None:
    # The band's promise: its highest squeeze harms no fruit of the preset's range.
    preset = PRESETS[name]
    top = preset.grip_band[1]
    damage = squeeze_damage(preset, top)
    assert not damage.damaged, damage.reason
    assert damage.peak_force == pytest.approx(top, rel=0.05)
    assert damage.peak_pressure == pytest.approx(preset.peak_pressure(damage.peak_force))


@pytest.mark.parametrize(
    ("name", "rule"),
    [("tomato", "pressure"), ("peach", "pressure"), ("strawberry", "pressure"), (HARSH, "force")],
)
def test_a_crushing_squeeze_damages_with_the_reason(name: str, rule: str) -> None:
    preset = fruit(name)
    damage = squeeze_damage(preset, 1.5 * preset.safe_force)
    assert damage.damaged
    assert damage.reason.startswith(f"{rule}:"), damage.reason


def test_pressure_alone_damages_the_uncapped_tomato() -> None:
    tomato = fruit("tomato")
    assert math.isinf(tomato.force_cap)
    damage = DamageModel(tomato)
    assert not damage.update(np.array([30.0, 30.0]))  # p_max 108 kPa < 110 kPa
    assert damage.update(np.array([40.0, 1.0]))  # 119 kPa
    assert damage.reason.startswith("pressure:") and "pad force 40.00 N" in damage.reason
    assert damage.peak_pressure == pytest.approx(tomato.peak_pressure(40.0))


def test_a_bruise_says_whether_a_pad_pressed_the_fruit_onto_the_table() -> None:
    # The grip's squeeze comes with the fruit in the air; the arm pushing a pad down pins it
    # against the table, which pushes back: the peak and the reason tell the two apart.
    tomato = fruit("tomato")
    lifted = DamageModel(tomato)
    lifted.update(np.array([5.0, 5.0]), table_force=2.0)  # resting, held gently
    lifted.update(np.array([8.0, 8.0]), table_force=0.0)  # the squeeze, lifted
    assert lifted.peak_force == 8.0 and lifted.table_force_at_peak == 0.0
    lifted.update(np.array([45.0, 1.0]), table_force=0.0)
    assert lifted.reason.startswith("pressure:") and "table" not in lifted.reason
    pinned = DamageModel(tomato)
    pinned.update(np.array([[6.0, 6.0], [45.0, 1.0], [3.0, 3.0]]), table_force=[1.0, 44.0, 2.0])
    assert pinned.peak_force == 45.0 and pinned.table_force_at_peak == 44.0
    assert pinned.reason.endswith("pressed onto the table (44.0 N))"), pinned.reason
    pinned.reset()
    assert pinned.table_force_at_peak == 0.0


def test_the_firm_control_is_never_damaged() -> None:
    damage = squeeze_damage(PRESETS["firm"], 100.0)
    assert not damage.damaged and damage.peak_force == pytest.approx(100.0, rel=0.05)


# Force and compression histories of one pad, as the simulator's contact would give them
# substep by substep: the reduced model's contact is a spring k and a damper d in parallel, so
# the force the simulator reports is k x + d x', the elastic force k x.


def grasp_history(
    preset: SoftObjectPreset, force: float, ramp: int = 50, hold: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """A grasp's closing and hold: the pad's compression rises smoothly to ``force / k`` over
    ``ramp`` substeps and stays there. Returns the reported and the elastic force (S, 2)."""
    k, d = preset.contact_stiffness, preset.contact_damping
    t = np.arange(ramp + hold) * SUBSTEP
    rise = np.clip(t / (ramp * SUBSTEP), 0.0, 1.0)
    compression = force / k * (3 * rise**2 - 2 * rise**3)
    rate = np.gradient(compression, SUBSTEP)
    elastic = preset.elastic_force(compression)
    reported = elastic + d * rate
    return np.stack([reported] * 2, axis=1), np.stack([elastic] * 2, axis=1)


def strike_history(preset: SoftObjectPreset, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """A pad striking the resting fruit at ``speed`` m/s and carrying it along: the critically
    damped contact's compression x = v t exp(-w t), w = sqrt(k / m). The reported force starts
    at d v (the damper's spike, with no compression yet); the elastic force peaks at
    k v / (w e), 1 / (2 e) of it. Returns the reported and the elastic force (S, 2)."""
    k, d, m = preset.contact_stiffness, preset.contact_damping, preset.mass
    assert preset.damping_ratio == 1.0  # the closed form is the critically damped one
    w = math.sqrt(k / m)
    t = np.arange(4000) * (SUBSTEP / 20)  # fine enough to catch the elastic peak at t = 1 / w
    compression = speed * t * np.exp(-w * t)
    rate = speed * (1.0 - w * t) * np.exp(-w * t)
    elastic = preset.elastic_force(compression)
    reported = elastic + d * rate
    pads = np.zeros((len(t), 2))
    pads[:, 0] = reported
    elastic_pads = np.zeros_like(pads)
    elastic_pads[:, 0] = elastic
    return pads, elastic_pads


def judged(preset: SoftObjectPreset, pad_forces: np.ndarray) -> DamageModel:
    damage = DamageModel(preset)
    damage.reset(on_table=False)
    damage.update(pad_forces)
    return damage


@pytest.mark.parametrize("name", [*SOFT, HARSH])
def test_a_gentle_grasp_history_passes_and_a_crushing_one_damages(name: str) -> None:
    preset = fruit(name)
    stiffest = dataclasses.replace(preset, youngs_modulus=preset.youngs_modulus_range[1])
    _, gentle = grasp_history(stiffest, preset.grip_band[1])
    assert not judged(stiffest, gentle).damaged
    _, crushing = grasp_history(preset, 1.2 * preset.safe_force)
    damage = judged(preset, crushing)
    rule = "force" if name == HARSH else "pressure"
    assert damage.damaged and damage.reason.startswith(f"{rule}:"), damage.reason
    assert damage.peak_force == pytest.approx(1.2 * preset.safe_force)


@pytest.mark.parametrize("name", [*SOFT, HARSH])
def test_a_damping_spike_at_first_touch_is_no_bruise(name: str) -> None:
    preset = fruit(name)
    # Fast enough that the damper alone reports twice the force that damages the fruit.
    speed = 2.0 * preset.safe_force / preset.contact_damping
    reported, elastic = strike_history(preset, speed)
    assert reported[0, 0] == pytest.approx(2.0 * preset.safe_force)
    assert elastic[0, 0] == 0.0
    assert elastic.max() == pytest.approx(reported.max() / (2.0 * math.e), rel=0.02)
    assert not judged(preset, elastic).damaged
    # Judged on the reported force, the same strike would count as a bruise.
    assert judged(preset, reported).damaged


def test_the_elastic_force_is_the_pair_of_springs_in_series() -> None:
    tomato = fruit("tomato")
    k = tomato.contact_stiffness
    np.testing.assert_allclose(tomato.elastic_force(np.array([-1e-3, 0.0, 1e-3])), [0, 0, k * 1e-3])
    pad = SoftPickAndPlace.FINGER_CONTACT_STIFFNESS
    assert tomato.elastic_force(1e-3, pad) == pytest.approx(1e-3 / (1 / k + 1 / pad))
    assert tomato.elastic_force(1e-3, pad) < tomato.elastic_force(1e-3)


def test_pybullet_reports_the_damping_spike_and_the_elastic_read_removes_it() -> None:
    # The probe-capped tomato falls 5 mm onto a fixed pad as compliant as the Panda's finger
    # pads in the soft task, and comes to rest on it.
    preset = fruit(HARSH)
    pad = SoftPickAndPlace.FINGER_CONTACT_STIFFNESS
    sim = PyBullet(timestep=SUBSTEP, n_substeps=1)
    try:
        sim.create_box("pad", (0.05, 0.05, 0.01), 0.0, (0.0, 0.0, -0.01), (1, 1, 1, 1))
        sim.set_contact_compliance("pad", pad, SoftPickAndPlace.FINGER_CONTACT_DAMPING)
        sim.create_sphere("object", preset.radius, preset.mass, (0, 0, 0), (1, 0, 0, 1))
        sim.set_contact_compliance("object", preset.contact_stiffness, preset.contact_damping)
        sim.set_base_pose("object", (0.0, 0.0, preset.radius + 0.005))
        links = [("pad", -1)]
        reported, elastic = np.zeros((250, 1)), np.zeros((250, 1))
        compression = np.zeros(1)
        for i in range(250):
            sim.substep()
            sim.get_contact_forces("object", links, out=reported[i], compression_out=compression)
            elastic[i] = preset.elastic_force(compression, pad)
    finally:
        sim.close()
    # At first touch the damper pushes with up to d v (v = 0.31 m/s, 12.6 N): the reported
    # force peaks beyond the 4.5 N cap while the spring has hardly begun to compress.
    spike = int(np.argmax(reported[:, 0]))
    assert reported[spike, 0] > preset.force_cap > 2.0 * elastic[spike, 0]
    assert elastic.max() < preset.force_cap / 1.5
    # At rest the two agree: the fruit's weight.
    weight = preset.mass * GRAVITY
    assert reported[-1, 0] == pytest.approx(weight, rel=0.01)
    assert elastic[-1, 0] == pytest.approx(weight, rel=0.01)
    assert not judged(preset, elastic).damaged
    assert judged(preset, reported).reason.startswith("force:")


def test_a_drop_history_is_flagged_and_a_placing_is_not() -> None:
    # Free fall from h lands with m g h; the table's force appears on landing.
    for name in SOFT:
        preset = fruit(name)
        threshold = preset.impact_energy / (preset.mass * GRAVITY)
        for height, bruised in ((1.5 * threshold, True), (0.5 * threshold, False)):
            fall = math.sqrt(2.0 * height / GRAVITY)
            t = np.arange(int(fall / SUBSTEP) + 20) * SUBSTEP
            velocity = np.where(t < fall, -GRAVITY * t, 0.0)
            table = np.where(t < fall, 0.0, preset.mass * GRAVITY)
            damage = DamageModel(preset)
            damage.reset(on_table=False)
            damage.update(np.zeros((len(t), 2)), table, velocity)
            assert damage.damaged == bruised, (name, height, damage.reason)
            assert damage.peak_impact_energy == pytest.approx(
                preset.mass * GRAVITY * height, rel=0.02
            )
            if bruised:
                assert damage.reason.startswith("impact:")


def drop(preset: SoftObjectPreset, height: float) -> DamageModel:
    """Releases the reduced model ``height`` metres above a table and lets it land and settle."""
    sim = PyBullet(timestep=SUBSTEP, n_substeps=1)
    try:
        sim.create_box("table", (0.3, 0.3, 0.02), 0.0, (0.0, 0.0, -0.02), (1, 1, 1, 1))
        sim.create_sphere("object", preset.radius, preset.mass, (0, 0, 0), (1, 0, 0, 1))
        sim.set_contact_compliance("object", preset.contact_stiffness, preset.contact_damping)
        sim.set_base_pose("object", (0.0, 0.0, preset.radius + height))
        damage = DamageModel(preset)
        damage.reset(on_table=False)
        for _ in range(int(math.sqrt(2 * height / 9.81) / SUBSTEP) + 100):
            sim.substep()
            table_force, _ = sim.get_link_contacts("object", "table", (-1,))
            velocity = sim.get_base_state("object")[2][2]
            damage.update(np.zeros(2), table_force[0], velocity)
        # The one-query read agrees with the per-link one.
        np.testing.assert_allclose(sim.get_contact_forces("object", [("table", -1)]), table_force)
        assert sim.get_base_velocity("object")[2] == velocity
        return damage
    finally:
        sim.close()


@pytest.mark.parametrize("name", SOFT)
def test_a_dropped_object_is_flagged_and_a_placed_one_is_not(name: str) -> None:
    preset = fruit(name)
    threshold = preset.impact_energy / (preset.mass * 9.81)
    dropped = drop(preset, 1.5 * threshold)
    assert dropped.damaged and dropped.reason.startswith("impact:"), dropped.reason
    # The energy on landing is the fall's m g h, up to the step's resolution.
    assert dropped.peak_impact_energy == pytest.approx(1.5 * preset.impact_energy, rel=0.05)
    placed = drop(preset, 0.002)
    assert not placed.damaged, placed.reason


def test_batched_updates_equal_substep_updates() -> None:
    preset = fruit(HARSH)
    rng = np.random.default_rng(3)
    forces = rng.uniform(0.0, 5.0, (50, 2))
    touching = np.r_[np.zeros(20), np.ones(30)]
    velocity = np.r_[np.linspace(0.0, -2.0, 20), np.zeros(30)]
    one, many = DamageModel(preset), DamageModel(preset)
    one.reset(on_table=False)
    many.reset(on_table=False)
    for row, table, speed in zip(forces, touching, velocity, strict=True):
        one.update(row, table, speed)
    many.update(forces, touching, velocity)
    assert (
        one.reason,
        one.peak_force,
        one.peak_pressure,
        one.peak_impact_energy,
        one.table_force_at_peak,
    ) == (
        many.reason,
        many.peak_force,
        many.peak_pressure,
        many.peak_impact_energy,
        many.table_force_at_peak,
    )
    assert one.peak_impact_energy == pytest.approx(0.5 * preset.mass * 2.0**2)
    assert one.reason is not None and one.reason.startswith("force:")


def test_a_finite_pad_lowers_the_pressure() -> None:
    tomato = fruit("tomato")
    soft_pad = dataclasses.replace(tomato, pad=FingerPad(1.0e6, 0.45))
    assert soft_pad.effective_modulus < tomato.effective_modulus
    assert soft_pad.peak_pressure(4.0) < tomato.peak_pressure(4.0)


# --- tetrahedral meshes --------------------------------------------------------------------------


@pytest.mark.parametrize("mesh", [tet_mesh.cube(0.05, 3), tet_mesh.sphere(0.03, 4)])
def test_tet_meshes_are_valid(mesh: tet_mesh.TetMesh) -> None:
    volumes = mesh.volumes()
    assert volumes.min() > 0.0
    assert len(np.unique(np.sort(mesh.tets, axis=1), axis=0)) == len(mesh.tets)
    # The surface is closed: every edge of a boundary triangle is shared by exactly two of them.
    faces = mesh.boundary_faces()
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)
    # Euler: a closed surface of genus 0 has V - E + F = 2.
    assert len(mesh.surface_nodes()) - len(counts) + len(faces) == 2


def test_tet_mesh_volumes_and_vtk_round_trip(tmp_path: Path) -> None:
    cube = tet_mesh.cube(0.05, 3)
    assert len(cube.nodes) == 64 and len(cube.tets) == 6 * 27
    assert cube.volumes().sum() == pytest.approx(0.05**3, rel=1e-12)
    ball = tet_mesh.sphere(0.03, 4)
    assert len(ball.nodes) == 125
    np.testing.assert_allclose(np.linalg.norm(ball.nodes[ball.surface_nodes()], axis=1), 0.03)
    # Inscribed in the ball: a little less than its volume.
    assert 0.85 < ball.volumes().sum() / (4 / 3 * math.pi * 0.03**3) < 1.0
    assert ball.to_vtk() == tet_mesh.sphere(0.03, 4).to_vtk()  # deterministic
    path = ball.write_vtk(tmp_path / "ball.vtk")
    text = path.read_text().splitlines()
    assert text[0] == "# vtk DataFile Version 2.0" and text[3] == "DATASET UNSTRUCTURED_GRID"
    read = meshio.read(path)  # an independent reader
    np.testing.assert_allclose(read.points, ball.nodes, atol=1e-12)
    assert list(read.cells_dict) == ["tetra"]
    np.testing.assert_array_equal(read.cells_dict["tetra"], ball.tets)


def test_pybullet_loads_our_vtk_and_refuses_meshio_s_so_the_writer_stays_our_own(
    tmp_path: Path,
) -> None:
    # The reason tet_mesh writes its own VTK: if meshio's ever loads, use meshio instead.
    ball = tet_mesh.sphere(0.03, 4)
    ours = ball.write_vtk(tmp_path / "ours.vtk")
    theirs = tmp_path / "meshio.vtk"
    meshio.vtk.write(
        theirs, meshio.Mesh(ball.nodes, [("tetra", ball.tets)]), binary=False, fmt_version="4.2"
    )
    sim = PyBullet(timestep=0.002, n_substeps=1, gravity=0.0, deformable=True)
    sim.load_soft_body("ours", ours, (0.0, 0.0, 0.0), 0.1, 60.0, 200.0, 0.01, 0.001, 0.5)
    assert len(sim.get_soft_body_nodes("ours")) == len(ball.nodes)
    with pytest.raises(pybullet.error, match="Cannot load soft body"):
        sim.load_soft_body("meshio", theirs, (0.2, 0.0, 0.0), 0.1, 60.0, 200.0, 0.01, 0.001, 0.5)
