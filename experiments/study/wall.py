"""The real network's measurements: wall-clock missions over real Zenoh, one JSON file each.

Each run is ``launch.py``'s networked engine with the wall clock (a broker process and agent
processes on loopback, real timers, real message delays; not deterministic) at one time
scale, for n = m = 6 and 24, one robot per process or all robots in one process. The broker
measures every robot's answer time (Broker.reply_delays: Sensing to Requests and
RequestDelivery to Responses, wall seconds) and counts late responses and missing commands.

Every (n, layout, scale) runs REPEATS times, each repeat on its own seed: repeat 0 is the
*calibration* run (its measurements make the delay model), repeats 1, 2, ... are *prediction*
runs (their real observations are what the model, calibrated on repeat 0 only, has to
predict: wall_predict.py). The repeats run one pass after the other (all calibration runs
first), so they also sample the machine's load at different times: each run records the 1-min
load average before and after it. Every run starts with one warm-up trial (trial 0: its first
tick also pays the agent processes' start-up) that no statistic includes.

Only measurements are stored (``OUT/study-wall/<name>.json``, written when the run ends; a
rerun skips the runs already there): whatever the ideal engine says about them is recomputed
from these files (wall_predict.py), so a change of the engine never needs a wall-clock rerun.
"""

from __future__ import annotations

import asyncio
import csv
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments.results import json_safe
from experiments.study.results import WALL_FOLDER
from world.config import Scenario, scenario_to_dict

# x5 to x200 (x100 for n = 24): x1 kept the protocol, and x500 (x200 for n = 24) lost >= 90 %
# of the commands in every earlier run, and every wall-clock run costs 4-10 s of process
# start-up under load: the budget goes to the scales where the protocol breaks.
SCALES = (5, 20, 50, 100, 200)
LARGEST_SCALE = {24: 100}  # per n; others up to the last of SCALES
ROBOTS = (6, 24)
LAYOUTS = ("per-robot", "one-process")  # agents_per_process 1, or n
REPEATS = 3  # repeat 0 calibrates, 1.. are predicted; three say whether the break scale is stable
SEED = 2009  # repeat k runs seed SEED + k
CALIBRATION, PREDICTION = "calibration", "prediction"
# (mission s, measured trials) per time scale and role, after the warm-up trial. The slowest
# scale only says whether the protocol is kept (a short mission: the wall second is what
# costs); the prediction runs get the trials the prediction's CI needs where the network
# changes the observation (x50-x200), the calibration runs enough answers for the delay table.
SCHEDULE = {
    CALIBRATION: {1: (3.0, 1), 5: (5.0, 1), 20: (50.0, 1), 50: (100.0, 3), 100: (100.0, 4),
                  200: (100.0, 4), 500: (100.0, 10)},
    PREDICTION: {1: (3.0, 1), 5: (5.0, 1), 20: (50.0, 2), 50: (100.0, 5), 100: (100.0, 8),
                 200: (100.0, 10), 500: (100.0, 10)},
}


def role(repeat: int) -> str:
    """Repeat 0 calibrates the model; every other repeat is predicted by it."""
    return CALIBRATION if repeat == 0 else PREDICTION


def wall_scenario(n: int, scale: int, repeat: int = 0, schedule=None) -> Scenario:
    """The mission of one wall-clock run (LDRT at the defaults, n = m, seed SEED + repeat):
    the warm-up trial and the measured ones."""
    duration, trials = (schedule or SCHEDULE)[role(repeat)][scale]
    return Scenario(robots=n, targets=n, seed=SEED + repeat, duration=duration, trials=trials + 1)


def processes(n: int, layout: str) -> int:
    """Agent processes of a layout (launch.py gives each ``agents_per_process`` robots in turn)."""
    return n if layout == "per-robot" else 1


def run_name(n: int, layout: str, scale: int, repeat: int) -> str:
    return f"n{n}-{layout}-x{scale}-r{repeat}"


def _measured_rows(folder: Path) -> list[dict[str, float]]:
    """The broker's per-trial rows after the warm-up trial (its numbers; the failures column,
    text, is left out)."""
    with open(folder / "trials.csv", newline="") as f:
        return [{k: float(v) for k, v in row.items() if k != "failures"} for row in csv.DictReader(f)
                if int(row["trial"]) > 0]


def _run(n: int, layout: str, scale: int, repeat: int, folder: Path, schedule) -> dict[str, Any]:
    from runtime.local import run_networked_mission

    s = wall_scenario(n, scale, repeat, schedule)
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    summary = asyncio.run(run_networked_mission(
        s, folder, clock="wall", time_scale=float(scale), agents_per_process=n // processes(n, layout),
        progress=False, picture=False))
    wall_s = time.perf_counter() - start
    load_after = os.getloadavg()[0]
    rows = _measured_rows(folder)
    m = {k: int(sum(r[k] for r in rows)) for k in summary["messages"]}
    measured = s.replace(trials=s.trials - 1)  # trials 1.. of s
    commands = n * measured.trials * measured.steps
    delays = summary.get("reply_delays", {}).get("after_first_trial", {"samples": 0, "quantiles_s": []})
    q = delays["quantiles_s"]
    return {
        "name": run_name(n, layout, scale, repeat), "robots": n, "layout": layout, "processes": processes(n, layout),
        "scale": scale, "repeat": repeat, "role": role(repeat), "seed": s.seed,
        "duration": s.duration, "trials": measured.trials, "first_trial": 1,
        "scenario": scenario_to_dict(measured),  # what the predictions replay (trials 1.. of it)
        "wall_s": wall_s, "startup_s": summary.get("timing", {}).get("startup_s"),
        "load_before": load_before, "load_after": load_after,
        "delay_samples": delays["samples"],
        "delay_p50_ms": 1e3 * q[50] if q else None, "delay_p99_ms": 1e3 * q[99] if q else None,
        "delay_quantiles_s": q,
        "late_responses": m["responses_late"] / m["responses_sent"] if m["responses_sent"] else 0.0,
        "missing_commands": m["commands_missing"] / commands, "late_commands": m["commands_late"] / commands,
        "failures": len(summary.get("failures", [])), "messages": m,
        "warm_up_missing_commands": int(summary["messages"].get("commands_missing", 0)) - m["commands_missing"],
        "observation_real": [r["observation"] for r in rows],
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def plan(robots=ROBOTS, layouts=LAYOUTS, scales=None, repeats=REPEATS) -> list[tuple[int, str, int, int]]:
    """(n, layout, scale, repeat) in running order: one whole pass per repeat, calibration first.
    ``scales``: these for every n (default: SCALES up to LARGEST_SCALE of n)."""
    def of(n):
        return scales if scales is not None else tuple(k for k in SCALES if k <= LARGEST_SCALE.get(n, SCALES[-1]))
    return [(n, layout, scale, r) for r in range(repeats) for n in robots for layout in layouts for scale in of(n)]


def run_wall(out: Path, robots=ROBOTS, layouts=LAYOUTS, scales=None, repeats=REPEATS, schedule=None,
             log=print) -> list[dict[str, Any]]:
    """Every wall-clock run of the plan not yet in ``OUT/study-wall/``, one line each; returns
    the plan's runs (measurements only). ``schedule``: SCHEDULE's shape, for smaller plans."""
    folder = Path(out) / WALL_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    runs = []
    todo = plan(robots, layouts, scales, repeats)
    for k, (n, layout, scale, repeat) in enumerate(todo, start=1):
        name = run_name(n, layout, scale, repeat)
        path = folder / f"{name}.json"
        if path.exists():
            try:
                runs.append(json.loads(path.read_text()))
                continue
            except json.JSONDecodeError:
                pass  # cut off while writing: run it again
        result = _run(n, layout, scale, repeat, folder / name, schedule)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(json_safe(result), indent=1) + "\n")
        os.replace(tmp, path)
        runs.append(result)
        log(f"[{k}/{len(todo)}] wall clock {name} ({result['role']}, seed {result['seed']}): "
            f"{result['wall_s']:.1f} s, load {result['load_before']:.1f} -> {result['load_after']:.1f}, answer "
            f"p50/p99 {_ms(result['delay_p50_ms'])}/{_ms(result['delay_p99_ms'])} ms, late responses "
            f"{100 * result['late_responses']:.2f} %, missing commands {100 * result['missing_commands']:.2f} %, "
            f"observation real {np.mean(result['observation_real']):.1f}")
    return runs


def _ms(value) -> str:
    return "-" if value is None else f"{value:.2f}"
