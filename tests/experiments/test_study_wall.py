"""The real-network section: out-of-sample calibration on stored runs (synthetic ones, replayed
on the ideal engine), saturated runs apart, the section rendered from partial data, and one
real wall-clock plan (two runs: a calibration and its prediction)."""

import json
from pathlib import Path

import numpy as np
import pytest

import experiments.study.wall_predict as P
from experiments.study import wall_analysis as A
from experiments.study.results import WALL_FOLDER, load_study
from experiments.study.wall import CALIBRATION, PREDICTION, processes, run_name, run_wall
from experiments.study.wall_predict import INDEPENDENT, measured_model, prediction_scenarios, predictions
from experiments.study.wall_section import wall_findings, wall_in_short, wall_section
from world.config import Scenario, scenario_to_dict


def _run(n, layout, scale, repeat, *, real, missing=0.0, quantiles=None, finished="t0"):
    """A stored wall-clock run as wall.py writes it (measurements only)."""
    trials = len(real)
    s = Scenario(robots=n, targets=n, seed=2009 + repeat, duration=20.0, trials=trials)
    q = list(np.linspace(0.0002, 0.004, 101)) if quantiles is None else quantiles
    return {"name": run_name(n, layout, scale, repeat), "robots": n, "layout": layout,
            "processes": processes(n, layout), "scale": scale, "repeat": repeat,
            "role": CALIBRATION if repeat == 0 else PREDICTION, "seed": s.seed, "duration": s.duration,
            "trials": trials, "first_trial": 1, "scenario": scenario_to_dict(s), "wall_s": 3.0, "startup_s": 1.0,
            "load_before": 1.5, "load_after": 2.5, "delay_samples": 500, "delay_p50_ms": 1e3 * q[50],
            "delay_p99_ms": 1e3 * q[99], "delay_quantiles_s": q, "late_responses": 0.2,
            "missing_commands": missing, "late_commands": 0.0, "failures": 0, "messages": {},
            "warm_up_missing_commands": 0, "observation_real": list(real), "finished": finished}


def _store(out: Path, runs) -> None:
    folder = out / WALL_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    for r in runs:
        (folder / f"{r['name']}.json").write_text(json.dumps(r))


def test_the_measured_model_is_the_measured_delays_in_simulated_seconds():
    s = Scenario(robots=6, targets=6)
    model = measured_model(s, [0.001, 0.002, 0.004], 50.0, 0.03)
    assert model.network.delay_table == (0.05, 0.1, 0.2)
    assert model.network.command_loss == 0.03 and model.network.loss == 0.0
    assert measured_model(s, [], 50.0, 0.0).network.delay_table == ()


def test_a_prediction_uses_its_calibration_run_and_never_its_own_measurements(tmp_path):
    cal = _run(4, "one-process", 100, 0, real=[50.0, 52.0], missing=0.3, quantiles=list(np.linspace(0, 0.012, 101)))
    pred = _run(4, "one-process", 100, 1, real=[40.0, 41.0, 39.0])
    other = _run(4, "per-robot", 100, 0, real=[60.0, 61.0], missing=0.0)  # another cell's calibration
    runs = [cal, pred, other]
    assert P.calibration_for(pred, runs) is cal and P.calibration_for(cal, runs) is None
    with pytest.raises(ValueError, match="own measurements"):
        prediction_scenarios(pred, pred)
    first = predictions(tmp_path, runs)
    assert first[pred["name"]]["calibration"] == cal["name"] and "calibration" not in first[cal["name"]]
    # the model of the prediction run is the calibration's: 30 % of commands lost, slow answers
    scenario = prediction_scenarios(pred, cal)[INDEPENDENT]
    assert scenario.seed == 2010 and scenario.network.command_loss == 0.3
    assert scenario.network.delay_table[-1] == pytest.approx(1.2)
    # the prediction run's own measurements change nothing; its calibration's change its prediction
    wild = {**pred, "missing_commands": 1.0, "delay_quantiles_s": [5.0] * 101, "finished": "t1"}
    again = predictions(tmp_path, [cal, wild, other])
    assert again[pred["name"]][INDEPENDENT] == first[pred["name"]][INDEPENDENT]
    calm = {**cal, "missing_commands": 0.0, "delay_quantiles_s": [0.0] * 101, "finished": "t1"}
    moved = predictions(tmp_path, [calm, pred, other])
    assert moved[pred["name"]][INDEPENDENT] != first[pred["name"]][INDEPENDENT]
    assert moved[pred["name"]][INDEPENDENT] == moved[pred["name"]]["virtual"]  # no delay, no loss: perfect


def test_a_stored_scenario_outlives_a_field_the_engine_dropped():
    run = _run(3, "one-process", 50, 1, real=[40.0, 41.0])
    old = {**run, "scenario": {**run["scenario"], "retired": 1,
                               "network": {**run["scenario"]["network"], "retired_too": 0.5}}}
    assert P.stored_scenario(old) == P.stored_scenario(run) == Scenario(robots=3, targets=3, seed=2010,
                                                                        duration=20.0, trials=2)


def test_predictions_are_cached_per_engine_and_recomputed_when_it_changes(tmp_path, monkeypatch):
    runs = [_run(3, "one-process", 50, 0, real=[50.0, 52.0], missing=0.1),
            _run(3, "one-process", 50, 1, real=[40.0, 41.0])]
    computed = []
    real_compute = P._compute
    monkeypatch.setattr(P, "_compute", lambda run, runs: computed.append(run["name"]) or real_compute(run, runs))
    monkeypatch.setattr(P, "_memo", {})
    first = predictions(tmp_path, runs)
    assert len(computed) == 2 and (tmp_path / P.PREDICTIONS_FILE).exists()
    monkeypatch.setattr(P, "_memo", {})
    assert predictions(tmp_path, runs) == first and len(computed) == 2  # read back, not recomputed
    monkeypatch.setattr(P, "engine_fingerprint", lambda: "another engine")
    assert predictions(tmp_path, runs) == first and len(computed) == 4  # same engine numbers, recomputed
    assert json.loads((tmp_path / P.PREDICTIONS_FILE).read_text())["engine"] == "another engine"


def test_saturated_prediction_runs_are_left_out_of_the_counts(tmp_path):
    cal = _run(4, "one-process", 200, 0, real=[30.0, 31.0, 29.0], missing=0.5)
    kept = _run(4, "one-process", 200, 1, real=[5.0, 6.0, 4.0, 5.5], missing=0.4)
    saturated = _run(4, "one-process", 200, 2, real=[1.0, 2.0, 1.5], missing=0.95)
    _store(tmp_path, [cal, kept, saturated])
    study = load_study(tmp_path)
    (cell,) = A.cells(study)
    assert [r["name"] for r in cell.counted] == [kept["name"]]
    assert [r["name"] for r in cell.left_out] == [saturated["name"]]
    assert cell.trials == 4 and cell.real.tolist() == kept["observation_real"]
    summary = A.summaries([cell])
    assert all(s.cells == (1 if cell.discriminating else 0) for s in summary.values())
    text = "\n".join(wall_findings(study))
    assert f"{saturated['name']} (95.0 %)" in text and "**Saturated**: 1 prediction runs" in text


def _no_repeats(lines):
    body = [line for line in lines if line.strip() and not line.startswith("|")]
    assert len(body) == len(set(body)), [line for line in body if body.count(line) > 1]


@pytest.mark.parametrize("which", ["nothing", "calibration only", "one cell", "two cells"])
def test_the_section_renders_from_partial_data(tmp_path, which):
    runs = {"nothing": [],
            "calibration only": [_run(4, "one-process", 20, 0, real=[50.0])],
            "one cell": [_run(4, "per-robot", 50, 0, real=[50.0, 51.0], missing=0.2),
                         _run(4, "per-robot", 50, 1, real=[10.0, 12.0, 11.0], missing=0.2)],
            "two cells": [_run(4, "per-robot", 5, 0, real=[50.0]), _run(4, "per-robot", 50, 0, real=[50.0, 51.0]),
                          _run(4, "per-robot", 5, 1, real=[50.0]),
                          _run(4, "per-robot", 50, 1, real=[10.0, 12.0, 11.0], missing=0.2)]}[which]
    _store(tmp_path, runs)
    study = load_study(tmp_path)
    lines = wall_in_short(study) + wall_findings(study) + wall_section(study, {}, tmp_path / "STUDY.md")
    text = "\n".join(lines)
    assert "none s" not in text and "nan" not in text.lower() and "None" not in text
    _no_repeats(lines)
    assert text.count("## The real network beside the model") == 1
    if not runs:
        assert wall_in_short(study) == [] and "not run yet" in text
    else:
        assert "first breaks the protocol" in text and "| run | role | seed |" in text
    if which == "two cells":
        assert "n4-per-robot-x50-r1" in text and "x5" in text and "x50" in text


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_real_wall_clock_calibration_predicts_its_other_run(tmp_path):
    schedule = {CALIBRATION: {100: (10.0, 2)}, PREDICTION: {100: (10.0, 2)}}
    lines = []
    runs = run_wall(tmp_path, robots=(4,), layouts=("one-process",), scales=(100,), repeats=2,
                    schedule=schedule, log=lines.append)
    cal, pred = runs
    assert (cal["role"], cal["seed"], pred["role"], pred["seed"]) == (CALIBRATION, 2009, PREDICTION, 2010)
    assert cal["delay_samples"] > 0 and len(cal["delay_quantiles_s"]) == 101
    assert 0 < cal["delay_p50_ms"] <= cal["delay_p99_ms"]
    assert all(r["load_before"] > 0 and r["load_after"] > 0 and len(r["observation_real"]) == 2 for r in runs)
    assert len(lines) == 2 and "n4-one-process-x100-r1 (prediction, seed 2010)" in lines[1]
    out = predictions(tmp_path, load_study(tmp_path).wall)
    assert out[pred["name"]]["calibration"] == cal["name"] and len(out[pred["name"]][INDEPENDENT]) == 2
    model = prediction_scenarios(pred, cal)[INDEPENDENT].network
    assert model.delay_table == pytest.approx(tuple(q * 100 for q in cal["delay_quantiles_s"]))
    # a rerun reads the runs back instead of running them again
    again = run_wall(tmp_path, robots=(4,), layouts=("one-process",), scales=(100,), repeats=2,
                     schedule=schedule, log=lines.append)
    assert [r["observation_real"] for r in again] == [r["observation_real"] for r in runs] and len(lines) == 2


def test_the_correlated_model_shares_one_draw_per_agent_process_as_the_layout_runs_them(tmp_path):
    runs = []
    for layout in ("one-process", "per-robot"):
        runs += [_run(4, layout, 100, 0, real=[50.0, 52.0], missing=0.05, quantiles=list(np.linspace(0, 0.009, 101))),
                 _run(4, layout, 100, 1, real=[40.0, 41.0, 39.0])]
    _store(tmp_path, runs)
    study = load_study(tmp_path)
    text = "\n".join(wall_findings(study) + wall_section(study, {}, tmp_path / "STUDY.md"))
    if not P.has_correlated_model():  # the engine before NetworkModel.delay_groups: said, not hidden
        assert set(prediction_scenarios(runs[1], runs[0])) == {INDEPENDENT}
        assert "real − correlated model" not in text
        return
    for cal, pred in (runs[0:2], runs[2:4]):
        scenarios = prediction_scenarios(pred, cal)
        assert scenarios[INDEPENDENT].network.delay_groups == 0
        assert scenarios[P.CORRELATED].network.delay_groups == (1 if pred["layout"] == "one-process" else 4)
        assert scenarios[P.CORRELATED].network.delay_table == scenarios[INDEPENDENT].network.delay_table
    out = predictions(tmp_path, runs)
    assert all(len(out[r["name"]][P.CORRELATED]) == 3 for r in runs if r["role"] == PREDICTION)
    assert "real − correlated model" in text


def test_study_md_carries_the_section_once_with_its_findings_and_headline(tmp_path):
    from experiments.study.report import render

    _store(tmp_path, [_run(4, "per-robot", 50, 0, real=[50.0, 51.0], missing=0.2),
                      _run(4, "per-robot", 50, 1, real=[10.0, 12.0, 11.0], missing=0.2)])
    text = render(load_study(tmp_path), {}, tmp_path / "STUDY.md", "test", "engine")
    assert text.count("## The real network beside the model") == 1
    assert text.count("**Out-of-sample prediction.**") == 1 and text.count("- **Real network.** The wall clock") == 1
    assert "| n4-per-robot-x50-r1 | prediction | 2010 |" in text and "none s" not in text
