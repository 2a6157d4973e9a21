"""The soft-object benchmark's arms: what each changes is a learner field or a sim parameter,
and a run measured before both weights were scored gets the missing scores once."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import yaml

from grasp_learner.config import DDPGHERConfig, make_config

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
SIM_PARAMETERS = Path(__file__).resolve().parents[2] / "ros2_ws/src/grasp_sim/config/sim.yaml"


@pytest.fixture
def bench(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import bench_soft_her

    return bench_soft_her


def _overrides(params: list[str]) -> dict:
    return {name: yaml.safe_load(value) for name, value in (p.split(":=", 1) for p in params)}


def test_every_arm_names_learner_fields_and_sim_parameters(bench) -> None:
    fields = {field.name for field in dataclasses.fields(DDPGHERConfig)}
    sim = set(yaml.safe_load(SIM_PARAMETERS.read_text())["/**"]["ros__parameters"])
    for name, arm in bench.ARMS.items():
        assert set(_overrides(arm.learner)) <= fields, name
        make_config(bench.PRESET, _overrides(arm.learner))  # valid values
        assert set(_overrides(arm.sim_params)) <= sim, name
    # Arms that change the sim nodes learn from demonstrations recorded on such nodes.
    assert len({arm.demos_name for arm in bench.ARMS.values() if arm.sim}) == len(
        {tuple(arm.sim_params) for arm in bench.ARMS.values() if arm.sim}
    )


def test_an_old_result_gets_the_other_weights_scores_on_every_object_once(
    bench, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    evaluated = []

    def held_out(run_dir, task, sim_params=(), eval_params=(), record="held_out.txt", **episodes):
        evaluated.append((list(sim_params), list(eval_params), record))
        return {"success": 0.9, "damage_rate": 0.01, "mean_peak_force": 7.0}

    monkeypatch.setattr(bench, "held_out", held_out)
    run_dir = tmp_path / "randomised-seed0" / "run"
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"hyperparameters": {}}))
    epochs = bench.epochs_for(bench.ARMS["randomised"], bench.ENV_STEPS)
    result = {
        "arm": "randomised", "seed": 0, "run_dir": "run", "epochs": epochs,
        "held_out_success": 0.5, "held_out_damage_rate": 0.2,
        "held_out_produce/tomato_success": 0.4,
    }  # fmt: skip
    (run_dir.parent / "result.json").write_text(json.dumps(result))

    scored = bench.run_arm("randomised", 0, bench.ENV_STEPS, tmp_path)  # trains nothing
    assert scored["held_out_by_policy"]["latest"] == {
        "success": 0.5, "damage_rate": 0.2, "produce/tomato_success": 0.4
    }  # fmt: skip
    averaged = scored["held_out_by_policy"]["averaged"]
    assert averaged["success"] == averaged["produce/peach_success"] == 0.9
    records = [record for _, _, record in evaluated]
    assert records == [
        "held_out_averaged.txt",
        "held_out_produce_tomato_averaged.txt",
        "held_out_produce_peach_averaged.txt",
        "held_out_produce_strawberry_averaged.txt",
    ]
    assert all(params == ["policy:=averaged"] for _, params, _ in evaluated)
    assert ["soft_object:=produce/peach"] in [sim for sim, _, _ in evaluated]
    assert json.loads((run_dir.parent / "result.json").read_text()) == scored
    evaluated.clear()
    assert bench.run_arm("randomised", 0, bench.ENV_STEPS, tmp_path) == scored  # scored once
    assert not evaluated
