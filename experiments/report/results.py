"""One results folder read back: every set's configurations with their per-trial values."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from metrics.stats import mean_ci95


@dataclass
class ConfigResult:
    """One configuration's per-trial values."""

    id: str
    strategy: str
    point: dict[str, Any]
    scenario: dict[str, Any]
    observation: np.ndarray
    coverage: np.ndarray
    seconds: float

    def values(self, metric: str) -> np.ndarray:
        return self.observation if metric == "observation" else self.coverage


@dataclass
class SetResults:
    """One set's results as written by experiments.runner."""

    name: str
    title: str
    axes: list[list[str]]
    total: int
    configs: list[ConfigResult]
    folder: Path
    engine: str = ""  # fingerprint of the engine source that computed it
    sweep_file: str = ""  # the sweep file it was run from (as the runner recorded it)
    _index: dict[str, list[ConfigResult]] = field(default_factory=dict, init=False, repr=False, compare=False)
    _index_key: tuple[int, int] = field(default=(-1, 0), init=False, repr=False, compare=False)

    @property
    def complete(self) -> bool:
        return len(self.configs) == self.total

    def get(self, strategy: str, **point: Any) -> ConfigResult | None:
        """The first configuration of `strategy` whose point matches the given keys (None if absent)."""
        for c in self._of_strategy(strategy):
            if all(same_value(c.point.get(k), v) for k, v in point.items()):
                return c
        return None

    def _of_strategy(self, strategy: str) -> list[ConfigResult]:
        """The configurations of one strategy in set order: a report asks get() tens of thousands
        of times, and scanning every strategy's configurations each time was most of its cost."""
        key = (len(self.configs), id(self.configs))
        if self._index_key != key:
            self._index = {}
            for c in self.configs:
                self._index.setdefault(c.strategy, []).append(c)
            self._index_key = key
        return self._index.get(strategy, [])

    def xs(self, key: str) -> list[Any]:
        """Sorted distinct values of an axis key."""
        return sorted({c.point[key] for c in self.configs if key in c.point})

    def curve(self, strategy: str, metric: str, key: str) -> tuple[list, np.ndarray, np.ndarray]:
        """x values, means and CI half-widths along `key` (points without results skipped)."""
        xs, means, halves = [], [], []
        for x in self.xs(key):
            c = self.get(strategy, **{key: x})
            if c is None:
                continue
            m, h = mean_ci95(c.values(metric))
            xs.append(x)
            means.append(m)
            halves.append(0.0 if math.isnan(h) else h)
        return xs, np.array(means), np.array(halves)


def same_value(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    return a == b


def load_set(folder: Path) -> SetResults | None:
    """Read one set's folder; None when it has no summary."""
    summary_path = folder / "summary.json"
    if not summary_path.exists():
        return None
    summary = json.loads(summary_path.read_text())
    rows: dict[str, dict[int, tuple[float, float]]] = {}
    csv_path = folder / "trials.csv"
    if csv_path.exists():
        with open(csv_path, newline="") as f:
            for row in csv.DictReader(f):
                rows.setdefault(row["config_id"], {})[int(row["trial"])] = (
                    float(row["observation"]), float(row["coverage"]))
    configs = []
    for e in summary["configurations"]:
        trials = rows.get(e["id"], {})
        order = sorted(trials)
        configs.append(ConfigResult(
            id=e["id"], strategy=e["strategy"], point=e["point"], scenario=e["scenario"],
            observation=np.array([trials[k][0] for k in order]),
            coverage=np.array([trials[k][1] for k in order]),
            seconds=0.0 if e.get("reused_from") else e.get("seconds", 0.0)))
    return SetResults(name=summary["set"], title=summary.get("title", summary["set"]),
                      axes=summary.get("axes", []), total=summary.get("total", len(configs)),
                      configs=configs, folder=folder, engine=summary.get("engine", ""),
                      sweep_file=summary.get("sweep_file", ""))


def load_results(out: Path) -> dict[str, SetResults]:
    """Every set under `out` (folders holding a summary.json)."""
    found = {}
    if out.is_dir():
        for folder in sorted(p for p in out.iterdir() if p.is_dir()):
            result = load_set(folder)
            if result is not None:
                found[result.name] = result
    return found

