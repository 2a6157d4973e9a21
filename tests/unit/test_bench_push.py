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
        "n_cycles": 50,
        "n_batches": 40,
        "movement_priority": 0,
    }
    # Each run collects the budget's env steps, whatever its epoch holds (100-step episodes).
    assert bench_push.epochs_for(150_000, "contact_starts") == 8
    assert bench_push.epochs_for(150_000, "episodes_4s") == 15


def test_the_shipped_push_preset_is_the_setting_that_says_so(bench_push) -> None:
    shipped = _overrides(bench_push.SETTINGS["episodes_4s"][0])
    assert make_config("push", shipped) == make_config("push", {})


def test_each_run_is_scored_with_both_policies_and_old_results_get_the_missing_one(
    bench_push, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import json

    evaluated = []

    def held_out(run_dir, task, sim_params=(), eval_params=(), record="held_out.txt", **episodes):
        evaluated.append((run_dir.name, task, list(eval_params), record))
        return {"success": 0.9}

    import short_training  # on the path with bench_push: the evaluations it runs

    monkeypatch.setattr(short_training, "held_out", held_out)
    for averaged, other in ((None, "averaged"), (True, "latest")):
        run_dir = tmp_path / f"{other}-seed0" / "run"
        run_dir.mkdir(parents=True)
        hyperparameters = {} if averaged is None else {"averaged_policy": averaged}
        (run_dir / "config.json").write_text(json.dumps({"hyperparameters": hyperparameters}))
        result = {"setting": other, "seed": 0, "run_dir": "run", "held_out_success": 0.8}
        (run_dir.parent / "result.json").write_text(json.dumps(result))
        scored = bench_push.run_setting(other, 0, 1, tmp_path)  # reads it, trains nothing
        assert scored["held_out_by_policy"] == {
            "latest": 0.9 if other == "latest" else 0.8,
            "averaged": 0.9 if other == "averaged" else 0.8,
        }
        assert evaluated.pop() == ("run", "push", [f"policy:={other}"], f"held_out_{other}.txt")
        assert json.loads((run_dir.parent / "result.json").read_text()) == scored
        assert bench_push.run_setting(other, 0, 1, tmp_path) == scored  # scored once
        assert not evaluated


def test_validation_scores_both_policies_once_and_picks_by_the_median(
    bench_push, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import json

    from short_training import HELD_OUT_SEED

    evaluated = []
    validation = {"latest": 0.8, "averaged": 0.85}

    def held_out(run_dir, task, sim_params, episodes, seed, eval_params, record):
        evaluated.append((episodes, seed, list(eval_params), record))
        return {"success": validation[eval_params[0].removeprefix("policy:=")]}

    import short_training  # on the path with bench_push: the evaluations it runs

    monkeypatch.setattr(short_training, "held_out", held_out)
    run_dir = tmp_path / "contact_x2_movement-seed0" / "run"
    run_dir.mkdir(parents=True)
    scored = {"run_dir": "run", "held_out_by_policy": {"latest": 0.7, "averaged": 0.75}}
    (run_dir.parent / "result.json").write_text(json.dumps(scored))
    assert bench_push.run_setting("contact_x2_movement", 0, 1, tmp_path) == scored
    assert not evaluated  # only when asked

    validated = bench_push.run_setting("contact_x2_movement", 0, 1, tmp_path, validate=True)
    assert validated == {**scored, "validation_by_policy": validation}
    assert evaluated == [
        (300, 777, [f"policy:={policy}"], f"validation_{policy}.txt")
        for policy in ("latest", "averaged")
    ]
    assert 777 != HELD_OUT_SEED
    assert json.loads((run_dir.parent / "result.json").read_text()) == validated
    assert bench_push.run_setting("contact_x2_movement", 0, 1, tmp_path, validate=True) == validated
    assert len(evaluated) == 2  # validated once

    def run(latest: float, averaged: float) -> dict:
        return {"validation_by_policy": {"latest": latest, "averaged": averaged}}

    assert bench_push.validation_pick([validated]) == "averaged"
    assert bench_push.validation_pick([run(0.8, 0.85), run(0.9, 0.7), run(0.9, 0.7)]) == "latest"
    assert bench_push.validation_pick([run(0.8, 0.8)]) == "latest"  # a tie keeps the latest
    assert bench_push.validation_pick([validated, scored]) is None  # one run not validated
