"""The Push benchmark's settings: each one a change to a preset that later presets leave alone."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from grasp_learner.config import DDPGHERConfig, make_config

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture
def bench_push(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import bench_push

    return bench_push


def _overrides(params: list[str]) -> dict:
    return {name: yaml.safe_load(value) for name, value in (p.split(":=", 1) for p in params)}


def test_every_setting_names_learner_fields_and_pins_the_first_contact_preset(bench_push) -> None:
    fields = {field.name for field in dataclasses.fields(DDPGHERConfig)}
    for name, (params, _launcher) in bench_push.SETTINGS.items():
        overrides = _overrides(params)
        assert set(overrides) <= fields, name
        assert set(bench_push.CONTACT_PRESET) <= set(overrides), name
        make_config("push", overrides)  # valid values
    assert _overrides(bench_push.SETTINGS["contact_starts"][0]) == {
        "contact_start_fraction": 0.5,
        "n_batches": 40,
        "movement_priority": 0,
    }


def test_the_shipped_push_preset_is_the_setting_that_says_so(bench_push) -> None:
    shipped = _overrides(bench_push.SETTINGS["contact_x2_movement"][0])
    assert make_config("push", shipped) == make_config("push", {})
