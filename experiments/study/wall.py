"""The real network beside the model: wall-clock missions over real Zenoh, and the model fed
with what they measured.

Each run is ``launch.py``'s networked engine with the wall clock (a broker process and agent
processes on loopback, real timers, real message delays; not deterministic) at one time
scale, for n = m = 6 and 24, one robot per process or all robots in one process. The broker
measures every robot's answer time (Broker.reply_delays: Sensing to Requests and
RequestDelivery to Responses, wall seconds) and counts late responses and missing commands.
Then the ideal engine runs the same seed and trials twice: on the perfect network (what the
virtual clock gives, bit for bit: the cross-check) and on the *measured model*: each message
delayed by a draw from the measured answer-time distribution in simulated seconds (wall x time
scale, NetworkModel.delay_table) and each command lost with the measured share of missing
commands (NetworkModel.command_loss). Every run starts with one warm-up trial (trial 0: its
first tick also pays the agent processes' start-up, seen as a tick of missing commands when
all robots share one process) that no statistic includes. Each run is written to
``OUT/study-wall/`` when it ends; a rerun skips the runs already there.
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
from world.config import NetworkModel, Scenario, scenario_to_dict

SCALES = (1, 5, 20, 50, 100, 200, 500)
ROBOTS = (6, 24)
LAYOUTS = ("per-robot", "one-process")  # agents_per_process 1, or n
# Mission (seconds of simulated time, measured trials) per time scale, about 10 wall seconds of
# measured trials each, after the warm-up trial.
SCHEDULE = {1: (10.0, 1), 5: (50.0, 1), 20: (100.0, 2), 50: (100.0, 5), 100: (100.0, 10),
            200: (100.0, 10), 500: (100.0, 10)}
SEED = 2009
PROTOCOL_LIMIT = 0.01  # the protocol is kept while < 1 % of responses are late and commands missing


def wall_scenario(n: int, scale: int) -> Scenario:
    """The mission of one wall-clock run (LDRT at the defaults, n = m): the warm-up trial and
    the measured ones."""
    duration, trials = SCHEDULE[scale]
    return Scenario(robots=n, targets=n, seed=SEED, duration=duration, trials=trials + 1)


def run_name(n: int, layout: str, scale: int) -> str:
    return f"n{n}-{layout}-x{scale}"


def _measured_rows(folder: Path) -> list[dict[str, float]]:
    """The broker's per-trial rows after the warm-up trial (its numbers; the failures column,
    text, is left out)."""
    with open(folder / "trials.csv", newline="") as f:
        return [{k: float(v) for k, v in row.items() if k != "failures"} for row in csv.DictReader(f)
                if int(row["trial"]) > 0]


def measured_model(s: Scenario, quantiles_s: list[float], scale: float, command_loss: float) -> Scenario:
    """``s`` with the measured delays (wall seconds x time scale: simulated seconds) and
    command loss as its network model."""
    table = tuple(float(q) * scale for q in quantiles_s) if len(quantiles_s) >= 2 else ()
    return s.replace(network=NetworkModel(delay_table=table, command_loss=min(1.0, command_loss)))


def _run(n: int, layout: str, scale: int, folder: Path) -> dict[str, Any]:
    from runtime.local import run_networked_mission
    from world.engine import run_ideal

    s = wall_scenario(n, scale)
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    summary = asyncio.run(run_networked_mission(
        s, folder, clock="wall", time_scale=float(scale),
        agents_per_process=1 if layout == "per-robot" else n, progress=False, picture=False))
    wall_s = time.perf_counter() - start
    rows = _measured_rows(folder)
    m = {k: int(sum(r[k] for r in rows)) for k in summary["messages"]}
    measured = s.replace(trials=s.trials - 1)  # trials 1.. of s
    commands = n * measured.trials * measured.steps
    delays = summary.get("reply_delays", {}).get("after_first_trial", {"samples": 0, "quantiles_s": []})
    q = delays["quantiles_s"]
    missing = m["commands_missing"] / commands
    virtual = run_ideal(measured, first_trial=1).observation.tolist()
    model_s = measured_model(measured, q, scale, missing)
    model = run_ideal(model_s, first_trial=1).observation.tolist()
    all_trials = summary.get("messages", {})
    return {
        "name": run_name(n, layout, scale), "robots": n, "layout": layout, "scale": scale,
        "duration": s.duration, "trials": measured.trials, "seed": s.seed, "wall_s": wall_s,
        "startup_s": summary.get("timing", {}).get("startup_s"), "load_before": load_before,
        "delay_samples": delays["samples"],
        "delay_p50_ms": 1e3 * q[50] if q else None, "delay_p99_ms": 1e3 * q[99] if q else None,
        "delay_quantiles_s": q,
        "late_responses": m["responses_late"] / m["responses_sent"] if m["responses_sent"] else 0.0,
        "missing_commands": missing, "late_commands": m["commands_late"] / commands,
        "failures": len(summary.get("failures", [])), "messages": m,
        "warm_up_missing_commands": int(all_trials.get("commands_missing", 0)) - m["commands_missing"],
        "observation_real": [r["observation"] for r in rows], "observation_virtual": virtual,
        "observation_model": model, "model": scenario_to_dict(model_s)["network"],
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def run_wall(out: Path, robots=ROBOTS, layouts=LAYOUTS, scales=SCALES, log=print) -> list[dict[str, Any]]:
    """Every wall-clock run not yet in ``OUT/study-wall/``, one line each; returns all runs."""
    folder = Path(out) / WALL_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    runs = []
    plan = [(n, layout, scale) for n in robots for layout in layouts for scale in scales]
    for k, (n, layout, scale) in enumerate(plan, start=1):
        name = run_name(n, layout, scale)
        path = folder / f"{name}.json"
        if path.exists():
            try:
                runs.append(json.loads(path.read_text()))
                continue
            except json.JSONDecodeError:
                pass  # cut off while writing: run it again
        result = _run(n, layout, scale, folder / name)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(json_safe(result), indent=1) + "\n")
        os.replace(tmp, path)
        runs.append(result)
        log(f"[{k}/{len(plan)}] wall clock {name}: {result['wall_s']:.1f} s, answer p50/p99 "
            f"{_ms(result['delay_p50_ms'])}/{_ms(result['delay_p99_ms'])} ms, late responses "
            f"{100 * result['late_responses']:.2f} %, missing commands "
            f"{100 * result['missing_commands']:.2f} %, observation real {np.mean(result['observation_real']):.1f} "
            f"virtual {np.mean(result['observation_virtual']):.1f} model {np.mean(result['observation_model']):.1f}")
    return runs


def _ms(value) -> str:
    return "-" if value is None else f"{value:.2f}"
