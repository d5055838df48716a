"""What the ideal engine says about the stored wall-clock runs: the perfect network and the
measured model, calibrated out of sample, recomputed from the measurements alone.

A prediction run (wall.py, repeat >= 1) is replayed on the ideal engine at its own seed and
trials three ways: on the perfect network (the virtual clock, bit for bit), and on the
*measured model* of its (n, layout, scale)'s calibration run (repeat 0, another seed, run
earlier): each message delayed by a draw from the calibration's answer-time distribution
(wall seconds x time scale = simulated seconds, NetworkModel.delay_table) and each command lost
with the calibration's share of missing commands (NetworkModel.command_loss). The model comes
in two kinds: *independent* (one table draw per message) and, where the engine has
``NetworkModel.delay_groups``, *correlated* (one draw per agent process and tick, shared by
the robots that process runs, as launch.py assigns them). A run's own measurements never
enter its prediction.

The results are cached in ``OUT/study-wall-predictions.json`` under the engine's source
fingerprint and each run's finishing time: a changed engine, or a rerun wall-clock run,
recomputes them on the next report; nothing else does.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from experiments.provenance import engine_fingerprint
from world.config import ConfigError, NetworkModel, Scenario, scenario_from_dict

PREDICTIONS_FILE = "study-wall-predictions.json"
INDEPENDENT, CORRELATED = "independent", "correlated"
MODELS = (INDEPENDENT, CORRELATED)
_memo: dict[tuple, dict[str, dict[str, Any]]] = {}


def has_correlated_model() -> bool:
    """Whether this engine can share one delay draw per agent process and tick."""
    return "delay_groups" in NetworkModel.__struct_fields__


def measured_model(s: Scenario, quantiles_s: list[float], scale: float, command_loss: float,
                   groups: int = 0) -> Scenario:
    """``s`` with measured delays (wall seconds x time scale: simulated seconds) and command
    loss as its network model; ``groups`` >= 1: one delay draw per (group, tick) (the
    correlated model), 0: one per message."""
    table = tuple(float(q) * scale for q in quantiles_s) if len(quantiles_s) >= 2 else ()
    extra = {"delay_groups": groups} if groups else {}
    return s.replace(network=NetworkModel(delay_table=table, command_loss=min(1.0, command_loss), **extra))


def is_wall_run(run: dict[str, Any]) -> bool:
    """A run stored by this version of wall.py (older files have no role and are left out)."""
    return "role" in run and "scenario" in run


def cell_key(run: dict[str, Any]) -> tuple[int, str, int]:
    return run["robots"], run["layout"], run["scale"]


def calibration_for(run: dict[str, Any], runs: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The calibration run of ``run``'s (n, layout, scale), never ``run`` itself (None for a
    calibration run, or if its calibration is missing)."""
    if run["role"] != "prediction":
        return None
    found = [r for r in runs if is_wall_run(r) and r["role"] == "calibration" and cell_key(r) == cell_key(run)
             and r["name"] != run["name"] and r["seed"] != run["seed"]]
    return min(found, key=lambda r: r["repeat"]) if found else None


def stored_scenario(run: dict[str, Any]) -> Scenario:
    """The measured trials' scenario as the run stored it; keys this engine no longer knows
    are dropped (the stored runs outlive engine versions; new keys take their defaults)."""
    try:
        return scenario_from_dict(run["scenario"])
    except ConfigError:
        data = {k: v for k, v in run["scenario"].items() if k in Scenario.__struct_fields__}
        if isinstance(data.get("network"), dict):
            data["network"] = {k: v for k, v in data["network"].items() if k in NetworkModel.__struct_fields__}
        return scenario_from_dict(data)


def prediction_scenarios(run: dict[str, Any], calibration: dict[str, Any]) -> dict[str, Scenario]:
    """``run``'s trials under each model kind this engine has, from ``calibration``'s
    measurements (a different run: ValueError otherwise)."""
    if calibration["name"] == run["name"] or calibration["seed"] == run["seed"]:
        raise ValueError(f"{run['name']}: a run cannot be predicted from its own measurements")
    s = stored_scenario(run)
    args = (calibration["delay_quantiles_s"], float(calibration["scale"]), calibration["missing_commands"])
    out = {INDEPENDENT: measured_model(s, *args)}
    if has_correlated_model():
        out[CORRELATED] = measured_model(s, *args, groups=int(run["processes"]))
    return out


def _compute(run: dict[str, Any], runs: list[dict[str, Any]]) -> dict[str, Any]:
    from world.engine import run_ideal

    first = int(run.get("first_trial", 1))
    s = stored_scenario(run)
    entry: dict[str, Any] = {"virtual": run_ideal(s, first_trial=first).observation.tolist()}
    calibration = calibration_for(run, runs)
    if calibration is not None:
        entry["calibration"] = calibration["name"]
        entry["calibration_finished"] = calibration["finished"]
        for kind, scenario in prediction_scenarios(run, calibration).items():
            entry[kind] = run_ideal(scenario, first_trial=first).observation.tolist()
    return entry


def _fresh(entry: dict[str, Any] | None, run: dict[str, Any], runs: list[dict[str, Any]]) -> bool:
    if entry is None or entry.get("finished") != run["finished"]:
        return False
    calibration = calibration_for(run, runs)
    if calibration is None:
        return "calibration" not in entry
    return (entry.get("calibration") == calibration["name"]
            and entry.get("calibration_finished") == calibration["finished"]
            and (CORRELATED in entry) == has_correlated_model())


def predictions(out: Path, runs: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Run name -> {"virtual": per-trial observation, and for a prediction run with its
    calibration: "calibration" (its name), "independent" and (if the engine has it)
    "correlated"}, for every stored run of this version; cached (module docstring)."""
    runs = [r for r in runs if is_wall_run(r)]
    engine = engine_fingerprint()
    memo_key = (str(out), engine, tuple(sorted((r["name"], r["finished"]) for r in runs)))
    if memo_key in _memo:
        return _memo[memo_key]
    path = Path(out) / PREDICTIONS_FILE
    cached: dict[str, Any] = {}
    if path.exists():
        try:
            data = json.loads(path.read_text())
            cached = data.get("runs", {}) if data.get("engine") == engine else {}
        except json.JSONDecodeError:
            cached = {}
    result, changed = {}, False
    for run in runs:
        entry = cached.get(run["name"])
        if not _fresh(entry, run, runs):
            entry = {"finished": run["finished"], **_compute(run, runs)}
            changed = True
        result[run["name"]] = entry
    if changed or set(cached) != set(result):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"engine": engine, "runs": result}) + "\n")
        os.replace(tmp, path)
    _memo[memo_key] = result
    return result
