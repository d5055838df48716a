"""Sampled points of the study on the networked engine's virtual clock, against the ideal
engine bit for bit: the study's numbers come from the ideal engine, and this is the evidence
that the networked robots (agents over Zenoh, the broker deciding every delivery) would have
given the same ones, memory, extrapolation, soft radio and delay tables included."""

from __future__ import annotations

import asyncio
import hashlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments.results import json_safe
from experiments.runner import engine_fingerprint
from experiments.study.results import CROSSCHECK_FILE
from world.config import GilbertElliott, NetworkModel, Scenario, scenario_to_dict
from world.network import COUNTER_NAMES

_BASE = Scenario(robots=6, targets=6, seed=2009, duration=200.0, trials=2, alpha=0.15, beta=1.0)
POINTS: tuple[tuple[str, Scenario], ...] = (
    ("perfect network, LDRT", _BASE),
    ("loss 0.3, APF", _BASE.replace(strategy="apf", network=NetworkModel(loss=0.3))),
    ("bursty loss (mean 0.3, bursts of 20), LDRT",
     _BASE.replace(network=NetworkModel(burst=GilbertElliott(p_good_to_bad=0.02142857, p_bad_to_good=0.05)))),
    ("latency 1 s + jitter 1 s, memory 3, extrapolation, LDRT",
     _BASE.replace(memory=3, extrapolate=True, network=NetworkModel(latency=1.0, jitter=1.0))),
    ("soft radio (w = 3 m), LDRT", _BASE.replace(network=NetworkModel(radio="soft"))),
    ("soft radio, memory 3, latency 0.25 s + jitter, APF",
     _BASE.replace(strategy="apf", memory=3, network=NetworkModel(radio="soft", latency=0.25, jitter=0.25))),
    ("loss 0.3, memory 3, A-CMOMMT (observed targets on the wire)",
     _BASE.replace(strategy="acmommt", memory=3, network=NetworkModel(loss=0.3))),
    ("measured-delay model (delay table, command loss 0.05), memory 1, LDRT",
     _BASE.replace(memory=1, network=NetworkModel(delay_table=(0.01, 0.05, 0.1, 0.3, 0.9), command_loss=0.05))),
)


async def _one(label: str, s: Scenario) -> dict[str, Any]:
    from runtime.local import run_in_process  # Zenoh: only when cross-checking
    from world.engine import run_ideal

    start = time.perf_counter()
    broker = await run_in_process(s, robots_per_node=3)
    networked_s = time.perf_counter() - start
    ideal = run_ideal(s, record=True)
    checks = {"trajectories": True, "observation": True, "coverage": True, "messages": True}
    for r in broker.trials:
        k = r.trial
        checks["trajectories"] &= bool(np.array_equal(r.robot_positions, ideal.robot_positions[k])
                                       and np.array_equal(r.target_positions, ideal.target_positions[k]))
        checks["observation"] &= bool(np.array_equal(r.observation_series, ideal.observation_series[k]))
        checks["coverage"] &= bool(np.array_equal(r.coverage_series, ideal.coverage_series[k]))
        checks["messages"] &= all(int(r.counters[c]) == int(ideal.messages[name][k])
                                  for c, name in enumerate(COUNTER_NAMES))
    return {"label": label, "scenario": scenario_to_dict(s),
            "trials": s.trials, "ticks": s.trials * s.steps, "equal": all(checks.values()),
            "checks": checks, "invalid": int(broker.invalid_total),
            "observation_networked": [float(r.observation) for r in broker.trials],
            "observation_ideal": ideal.observation.tolist(), "networked_s": networked_s}


def _fingerprint() -> str:
    """The ideal engine's fingerprint and a hash of the networked engine's sources (runtime/)."""
    digest = hashlib.sha256(engine_fingerprint().encode())
    root = Path(__file__).resolve().parents[2] / "runtime"
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def run_crosscheck(out: Path, log=print) -> dict[str, Any]:
    """Run every point (unless ``out`` already holds them for these engines' sources); write
    and return ``OUT/crosscheck.json``."""
    path = Path(out) / CROSSCHECK_FILE
    engine = _fingerprint()
    labels = [label for label, _ in POINTS]
    if path.exists():
        try:
            done = json.loads(path.read_text())
            if done.get("engine") == engine and [p["label"] for p in done.get("points", [])] == labels:
                return done
        except json.JSONDecodeError:
            pass
    start = time.perf_counter()
    points = []
    for label, s in POINTS:
        result = asyncio.run(_one(label, s))
        points.append(result)
        log(f"cross-check {'equal' if result['equal'] else 'DIFFERENT'}: {label} "
            f"({result['ticks']} ticks, {result['networked_s']:.1f} s networked)")
    summary = {"engine": engine, "points": points, "seconds": time.perf_counter() - start}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_safe(summary), indent=1) + "\n")
    return summary
