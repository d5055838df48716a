"""The study's results read back: the sweeps' sets, their estimates, the cross-check and the
real-network runs, with the lookups the figures and findings need."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.report import ConfigResult, SetResults, load_set
from experiments.report.rules import paired
from experiments.study.sets import GAINLESS_STRATEGIES, STATIC_STRATEGIES, size_point
from metrics.stats import Equivalence, equivalence, mean_ci95
from world.delivery import SHARE_NAMES, delivery_shares
from world.network import COUNTER_NAMES

CROSSCHECK_FILE = "crosscheck.json"
WALL_FOLDER = "study-wall"
BURSTS = (3, 20)  # mean bad spells (messages per directed link) of study-burst.toml
MARGIN = 2.0  # pp: the equivalence margin of every "recovers / tolerates / same" claim
TWIN = "-acmommt"  # a study set's A-CMOMMT runs (at its tuned ranges) are in SET-acmommt
SOURCES = ("acmommt-map",)  # tuning sources of other pipelines the study reads


def burst_point(mean_loss: float, burst: int) -> dict[str, float]:
    """The Gilbert-Elliott point of study-burst.toml with this stationary loss and mean burst."""
    p_bg = 1.0 / burst
    return {"network.burst.p_good_to_bad": round(mean_loss * p_bg / (1.0 - mean_loss), 8),
            "network.burst.p_bad_to_good": round(p_bg, 8)}


@dataclass
class Study:
    """Everything under one results folder that the report draws on."""

    out: Path
    sets: dict[str, SetResults]
    estimates: dict[str, dict[str, dict[str, Any]]]  # config id -> name -> {mean, ci95, trials}
    crosscheck: dict[str, Any] | None = None
    wall: list[dict[str, Any]] = field(default_factory=list)

    def config(self, set_name: str, strategy: str, point: dict[str, Any]) -> ConfigResult | None:
        """The configuration of ``strategy`` at the point (None if not run). Keys the set
        does not vary (its [base], e.g. robots in study-latency-n6, or tuned gains) are not
        compared; A-CMOMMT is looked up in the set's twin SET-acmommt (its tuned ranges)."""
        if strategy in GAINLESS_STRATEGIES and set_name + TWIN in self.sets:
            set_name = set_name + TWIN
        s = self.sets.get(set_name)
        if s is None:
            return None
        varied = {k for axis in s.axes for k in axis}
        return s.get(strategy, **{k: v for k, v in point.items() if k in varied})

    def strategies(self, set_name: str, moving: bool = False) -> list[str]:
        """The strategies of a set and its A-CMOMMT twin, in the sweep files' order;
        ``moving``: without those whose robots never move (the network cannot change them)."""
        found: list[str] = []
        for name in (set_name, set_name + TWIN):
            s = self.sets.get(name)
            found += [c.strategy for c in s.configs] if s is not None else []
        return [x for x in dict.fromkeys(found) if not (moving and x in STATIC_STRATEGIES)]

    def gains(self, set_name: str, strategy: str, point: dict[str, Any]) -> str:
        """'(alpha, beta)' of a configuration, or '(dr1, dr2) = (5, 15)' for A-CMOMMT."""
        c = self.config(set_name, strategy, point)
        if c is None:
            return "—"
        if strategy in GAINLESS_STRATEGIES:
            return f"(dr1, dr2) = ({c.scenario.get('dr1')}, {c.scenario.get('dr2')})".replace("None", "default")
        return f"({c.scenario['alpha']:g}, {c.scenario['beta']:g})"

    def equivalent(self, a: tuple[str, str, dict], b: tuple[str, str, dict],
                   margin: float = MARGIN) -> Equivalence | None:
        """TOST verdict of the paired difference a - b against +-margin (None if either is missing)."""
        va, vb = self.observation(*a), self.observation(*b)
        if va is None or vb is None:
            return None
        return equivalence(va - vb, margin)

    def identical(self, a: tuple[str, str, dict], b: tuple[str, str, dict]) -> bool:
        """The two configurations gave the same observation in every trial (the same run twice)."""
        va, vb = self.observation(*a), self.observation(*b)
        return va is not None and vb is not None and np.array_equal(va, vb)

    def shares(self, set_name: str, strategy: str, point: dict[str, Any]) -> dict[str, float]:
        """Delivery shares of the responses robots asked for over the configuration's trials
        (world.delivery: on time, late within memory, too old, lost, unanswered); NaN if not
        measured (an engine without the too-old counter, or no results)."""
        c = self.config(set_name, strategy, point)
        means = {k: self.estimate(set_name, strategy, point, k)[0] for k in COUNTER_NAMES}
        if c is None or any(math.isnan(v) for v in means.values()):
            return dict.fromkeys(SHARE_NAMES, math.nan)
        trials = len(c.observation)  # counter totals from their means: the shares of all trials
        return delivery_shares({k: round(v * trials) for k, v in means.items()})

    def observation(self, set_name: str, strategy: str, point: dict[str, Any]) -> np.ndarray | None:
        """Per-trial observation (percent) of one configuration."""
        c = self.config(set_name, strategy, point)
        return None if c is None or c.observation.size == 0 else c.observation

    def level(self, set_name: str, strategy: str, point: dict[str, Any]) -> tuple[float, float]:
        """Mean and 95% CI half-width of the observation (NaN, NaN if not run)."""
        values = self.observation(set_name, strategy, point)
        return (math.nan, math.nan) if values is None else mean_ci95(values)

    def difference(self, a: tuple[str, str, dict], b: tuple[str, str, dict]) -> tuple[float, float]:
        """Paired mean difference (a - b) of two configurations' observations and its 95% CI
        half-width; each side is (set, strategy, point). NaN if either is missing."""
        va, vb = self.observation(*a), self.observation(*b)
        if va is None or vb is None:
            return math.nan, math.nan
        return paired(va, vb)

    def estimate(self, set_name: str, strategy: str, point: dict[str, Any],
                 name: str) -> tuple[float, float]:
        """Mean and CI half-width of an engine estimate (world.engine.ESTIMATE_NAMES or a
        message counter) over the configuration's trials."""
        c = self.config(set_name, strategy, point)
        e = self.estimates.get(c.id, {}).get(name) if c is not None else None
        if e is None or e.get("mean") is None:
            return math.nan, math.nan
        return float(e["mean"]), float(e["ci95"]) if e.get("ci95") is not None else math.nan

    def measured_loss(self, set_name: str, strategy: str, point: dict[str, Any]) -> float:
        """Share of requests and responses lost (means of the per-trial counters)."""
        lost = sum(self.estimate(set_name, strategy, point, k)[0] for k in ("requests_lost", "responses_lost"))
        sent = sum(self.estimate(set_name, strategy, point, k)[0]
                   for k in ("requests_in_range", "responses_sent"))
        return lost / sent if sent > 0 else math.nan


def point(n: int, **keys: Any) -> dict[str, Any]:
    """A grid point: n = m and the given keys (dots as in the sweep files, passed with '__' for
    '.': network__loss=0.3)."""
    return {**size_point(n), **{k.replace("__", "."): v for k, v in keys.items()}}


def identical_groups(study: Study) -> list[list[tuple[str, ConfigResult]]]:
    """Configurations (across every set) whose per-trial observations are the same bit for bit,
    found by their values, not by their names: groups of two or more, largest first."""
    groups: dict[bytes, list[tuple[str, ConfigResult]]] = {}
    for name, s in study.sets.items():
        for c in s.configs:
            if c.observation.size:
                key = np.ascontiguousarray(c.observation, dtype=np.float64).tobytes()
                groups.setdefault(key, []).append((name, c))
    return sorted((g for g in groups.values() if len(g) > 1), key=len, reverse=True)


def load_study(out: Path) -> Study:
    """Read every study set under ``out`` (folders named study-*), the cross-check and the
    real-network runs."""
    out = Path(out)
    sets: dict[str, SetResults] = {}
    estimates: dict[str, dict[str, dict[str, Any]]] = {}
    if out.is_dir():
        for folder in sorted(p for p in out.iterdir() if p.is_dir() and (p.name.startswith("study-")
                                                                          or p.name in SOURCES)):
            result = load_set(folder)
            if result is None:
                continue
            sets[result.name] = result
            summary = json.loads((folder / "summary.json").read_text())
            for entry in summary.get("configurations", []):
                if entry.get("estimates"):
                    estimates[entry["id"]] = entry["estimates"]
    crosscheck = None
    if (out / CROSSCHECK_FILE).exists():
        crosscheck = json.loads((out / CROSSCHECK_FILE).read_text())
    wall = []
    if (out / WALL_FOLDER).is_dir():
        for path in sorted((out / WALL_FOLDER).glob("*.json")):
            try:
                wall.append(json.loads(path.read_text()))
            except json.JSONDecodeError:
                continue  # a run cut off while writing: it is rerun
    return Study(out=out, sets=sets, estimates=estimates, crosscheck=crosscheck, wall=wall)
