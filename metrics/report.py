"""REPRODUCTION.md and the figures, generated from a results folder (never typed by hand).

    python -m metrics.report [--out results] [--figures figures] [--report REPRODUCTION.md]

Reads every ``OUT/<set>/summary.json`` and ``trials.csv`` written by metrics.reproduce.
Each quantitative statement of the paper's Results section is a :class:`Claim` checked
against our per-trial values with a fixed, stated rule (see RULES); the figures are the
paper's Figs. 2-9 redrawn from our numbers, with the numbers the paper's text states drawn
as markers. Sensitivity sets (``sens-*``) get their own tables when their results exist.

All comparisons are paired: every strategy and every grid point of a set runs on the same
seed and trial numbers, so per-trial differences (and per-trial averages over a grid)
cancel most of the world-to-world variance.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from metrics.plots import plot_curves, plot_snapshot
from metrics.stats import mean_ci95

SLACK_STATED = 1.0  # pp: rounding of a number the paper states exactly ("11.4%")
SLACK_APPROX = 3.0  # pp: the paper's "about"/"approaches"
EQUIVALENCE = 3.0  # pp: "almost the same" / "the same basically"
STRATEGY_NAMES = {"ldrt": "LDRT", "apf": "APF", "sn": "SN"}
PAPER_SETS = ("fig2-4", "fig5-6", "fig7", "fig8", "fig9")
GROUPS = {
    "ldrt-apf": "LDRT against APF (the paper's central claim)",
    "levels": "LDRT and APF levels (stated percentages)",
    "sn": "SN levels (depend only on sr)",
    "coverage": "Coverage (Fig. 6)",
    "trends": "Trends and shapes (rising, best point, worst strategy)",
}

RULES = f"""\
- **Level** ("the observation is 11.4%"): reproduced when |ours - paper| <= sqrt(2) x our
  95% CI half-width + {SLACK_STATED:g} pp (the paper's value is itself a 100-trial mean with
  about our sampling error; {SLACK_STATED:g} pp for rounding), + {SLACK_APPROX:g} pp instead
  when the paper says "about" or "approaches".
- **Better** ("LDRT performs better than APF"): the paired per-trial difference has a 95% CI
  above 0. Reversed or not significant: not reproduced.
- **Same** ("almost the same"): |paired mean difference| <= {EQUIVALENCE:g} pp.
- **Best at x** ("the best observation is at m = 4"): our best grid point is x, or x is not
  significantly worse than our best (paired 95% CI of the difference includes 0).
- **Increases**: every step along the axis raises the mean and the first-to-last paired
  difference has a 95% CI above 0.
- **Total average** (Fig. 5's "total average"): per trial, the mean over the grid points,
  then mean and CI over trials.
- **Not comparable**: the paper gives no number or no testable statement, or the needed
  results were not run.
"""


# ---------------------------------------------------------------- results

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
    """One set's results as written by metrics.reproduce."""

    name: str
    title: str
    axes: list[list[str]]
    total: int
    configs: list[ConfigResult]
    folder: Path
    engine: str = ""  # fingerprint of the engine source that computed it

    @property
    def complete(self) -> bool:
        return len(self.configs) == self.total

    def get(self, strategy: str, **point: Any) -> ConfigResult | None:
        """The configuration of `strategy` whose point matches the given keys (None if absent)."""
        for c in self.configs:
            if c.strategy == strategy and all(_same(c.point.get(k), v) for k, v in point.items()):
                return c
        return None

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


def _same(a: Any, b: Any) -> bool:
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
                      configs=configs, folder=folder, engine=summary.get("engine", ""))


def load_results(out: Path) -> dict[str, SetResults]:
    """Every set under `out` (folders holding a summary.json)."""
    found = {}
    if out.is_dir():
        for folder in sorted(p for p in out.iterdir() if p.is_dir()):
            result = load_set(folder)
            if result is not None:
                found[result.name] = result
    return found


# ---------------------------------------------------------------- claims

@dataclass
class Verdict:
    """Our side of one claim."""

    ours: str  # our value(s) as text
    verdict: str  # "reproduced" | "not reproduced" | "not comparable"
    reason: str


@dataclass
class Claim:
    """One statement of the paper's Results section and how we test it."""

    group: str  # one of GROUPS: how the findings summarise it
    figure: str
    text: str  # the paper's statement, quoted or closely paraphrased
    paper: str  # the paper's number(s) as text
    check: Callable[[dict[str, SetResults]], Verdict]
    points: list[tuple[str, str, str, float, float]] = field(default_factory=list)
    # (set, metric, strategy, x, y): markers the figures draw for this claim


def _fmt(mean: float, half: float) -> str:
    if math.isnan(half):
        return f"{mean:.1f}"
    return f"{mean:.1f} ± {half:.1f}"


def _missing(what: str) -> Verdict:
    return Verdict("—", "not comparable", f"{what} not in the results (run `launch.py reproduce`)")


def _paired(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    n = min(len(a), len(b))
    return mean_ci95(a[:n] - b[:n])


def _total(s: SetResults, strategy: str, metric: str) -> np.ndarray | None:
    """Per-trial mean over every grid point of `strategy` (paired across points)."""
    arrays = [c.values(metric) for c in s.configs if c.strategy == strategy]
    if not arrays:
        return None
    n = min(len(a) for a in arrays)
    return np.mean([a[:n] for a in arrays], axis=0)


def level(set_name: str, strategy: str, metric: str, point: dict, paper: float,
          approx: bool = False) -> Callable:
    """Our mean at one grid point against a number the paper states."""
    def check(results):
        s = results.get(set_name)
        c = s.get(strategy, **point) if s else None
        if c is None:
            return _missing(f"{set_name} {strategy} {point}")
        mean, half = mean_ci95(c.values(metric))
        return _level_verdict(mean, half, paper, approx)
    return check


def _level_verdict(mean: float, half: float, paper: float, approx: bool) -> Verdict:
    slack = SLACK_APPROX if approx else SLACK_STATED
    h = 0.0 if math.isnan(half) else half
    tolerance = math.sqrt(2.0) * h + slack
    diff = mean - paper
    ok = abs(diff) <= tolerance
    return Verdict(_fmt(mean, half), "reproduced" if ok else "not reproduced",
                   f"ours {diff:+.1f} pp from the paper (tolerance ±{tolerance:.1f} pp)")


def total_level(set_name: str, strategy: str, metric: str, paper: float, approx: bool) -> Callable:
    """The per-trial average over a set's grid against the paper's 'total average'."""
    def check(results):
        s = results.get(set_name)
        total = _total(s, strategy, metric) if s else None
        if total is None:
            return _missing(f"{set_name} {strategy}")
        mean, half = mean_ci95(total)
        v = _level_verdict(mean, half, paper, approx)
        v.reason += f"; average over the {len(s.xs(s.axes[0][0])) if s.axes else 1} grid points"
        return v
    return check


def _paired_pair(results, set_name: str, a: str, b: str, metric: str, point: dict | None):
    """(mean, ci half-width) of a - b per paired trial, or the 'missing' Verdict."""
    s = results.get(set_name)
    if s is None:
        return _missing(set_name)
    if point is None:
        va, vb = _total(s, a, metric), _total(s, b, metric)
    else:
        ca, cb = s.get(a, **point), s.get(b, **point)
        va = ca.values(metric) if ca else None
        vb = cb.values(metric) if cb else None
    if va is None or vb is None:
        return _missing(f"{set_name} {a}/{b}")
    return _paired(va, vb)


def better(set_name: str, a: str, b: str, metric: str, point: dict | None = None,
           expect: str = "better") -> Callable:
    """`a` above `b` (paired), at one point or on the total average."""
    def check(results):
        paired = _paired_pair(results, set_name, a, b, metric, point)
        if isinstance(paired, Verdict):
            return paired
        mean, half = paired
        label = f"{STRATEGY_NAMES[a]} − {STRATEGY_NAMES[b]} = {_fmt(mean, half)} pp"
        if math.isnan(half):
            return Verdict(label, "not comparable", "one trial: no confidence interval")
        if mean - half > 0:
            return Verdict(label, "reproduced", "paired 95% CI above 0")
        if mean + half < 0:
            return Verdict(label, "not reproduced", f"reversed: {STRATEGY_NAMES[b]} is higher "
                                                    "(paired 95% CI below 0)")
        return Verdict(label, "not reproduced", "no significant difference (CI includes 0)")
    return check


def same(set_name: str, a: str, b: str, metric: str, point: dict | None = None) -> Callable:
    """`a` and `b` within the equivalence margin (paired)."""
    def check(results):
        paired = _paired_pair(results, set_name, a, b, metric, point)
        if isinstance(paired, Verdict):
            return paired
        mean, half = paired
        label = f"{STRATEGY_NAMES[a]} − {STRATEGY_NAMES[b]} = {_fmt(mean, half)} pp"
        ok = abs(mean) <= EQUIVALENCE
        return Verdict(label, "reproduced" if ok else "not reproduced",
                       f"|difference| {'<=' if ok else '>'} {EQUIVALENCE:g} pp")
    return check


def best_at(set_name: str, strategy: str, metric: str, key: str, x: float) -> Callable:
    """The paper's best grid point is ours too (or statistically tied with ours)."""
    def check(results):
        s = results.get(set_name)
        if s is None or s.get(strategy, **{key: x}) is None:
            return _missing(f"{set_name} {strategy} {key}={x}")
        candidates = [c for c in s.configs if c.strategy == strategy and key in c.point]
        best = max(candidates, key=lambda c: c.values(metric).mean())
        at_x = s.get(strategy, **{key: x})
        label = f"best at {key}={best.point[key]:g} ({best.values(metric).mean():.1f})"
        if _same(best.point[key], x):
            return Verdict(label, "reproduced", "same grid point")
        mean, half = _paired(best.values(metric), at_x.values(metric))
        if not math.isnan(half) and mean - half <= 0:
            return Verdict(label, "reproduced", f"{key}={x:g} is tied with the best "
                                                f"(paired difference {_fmt(mean, half)} pp)")
        return Verdict(label, "not reproduced", f"{key}={x:g} is {mean:.1f} pp below our best "
                                                f"(paired CI ±{half:.1f})")
    return check


def ordering(set_name: str, metric: str, top: str, others: tuple[str, ...],
             lowest: bool = False) -> Callable:
    """`top` above (or, with lowest, below) every other strategy at every grid point."""
    def check(results):
        s = results.get(set_name)
        if s is None:
            return _missing(set_name)
        key = s.axes[0][0]
        held, failed = 0, []
        for x in s.xs(key):
            ct = s.get(top, **{key: x})
            ok = ct is not None
            for o in others:
                co = s.get(o, **{key: x})
                if ct is None or co is None:
                    ok = False
                    continue
                mean, half = _paired(ct.values(metric), co.values(metric))
                if lowest:
                    mean = -mean
                if math.isnan(half) or mean - half <= 0:
                    ok = False
            held += ok
            if not ok:
                failed.append(f"{x:g}")
        total = len(s.xs(key))
        label = f"holds at {held} of {total} points"
        if not failed:
            return Verdict(label, "reproduced", "paired 95% CI separates it at every point")
        return Verdict(label, "not reproduced", f"not significantly {'lowest' if lowest else 'highest'}"
                                                f" at {key} = {', '.join(failed)}")
    return check


def increases(set_name: str, strategy: str, metric: str, key: str) -> Callable:
    """The mean rises at every step of `key`."""
    def check(results):
        s = results.get(set_name)
        if s is None:
            return _missing(set_name)
        xs, means, _ = s.curve(strategy, metric, key)
        if len(xs) < 2:
            return _missing(f"{set_name} {strategy} along {key}")
        first = s.get(strategy, **{key: xs[0]}).values(metric)
        last = s.get(strategy, **{key: xs[-1]}).values(metric)
        rise, half = _paired(last, first)
        drops = [f"{xs[k]:g}→{xs[k + 1]:g}" for k in range(len(xs) - 1) if means[k + 1] <= means[k]]
        label = f"{means[0]:.1f} → {means[-1]:.1f} (rise {_fmt(rise, half)} pp)"
        if not drops and not math.isnan(half) and rise - half > 0:
            return Verdict(label, "reproduced", "rises at every step")
        return Verdict(label, "not reproduced",
                       f"does not rise at {', '.join(drops)}" if drops else "rise not significant")
    return check


def range_level(set_name: str, metric: str, key: str, which: str, paper: float) -> Callable:
    """The lowest (at the first x) or highest (at the last x) mean over strategies."""
    def check(results):
        s = results.get(set_name)
        if s is None:
            return _missing(set_name)
        xs = s.xs(key)
        x = xs[0] if which == "low" else xs[-1]
        cands = [c for c in s.configs if _same(c.point.get(key), x)]
        pick = (min if which == "low" else max)(cands, key=lambda c: c.values(metric).mean())
        mean, half = mean_ci95(pick.values(metric))
        v = _level_verdict(mean, half, paper, approx=True)
        v.ours = f"{_fmt(mean, half)} ({STRATEGY_NAMES[pick.strategy]}, {key}={x:g})"
        return v
    return check


def equal_rise(set_name: str, a: str, b: str, metric: str, key: str) -> Callable:
    """`a` and `b` rise by about the same amount from the first to the last x."""
    def check(results):
        s = results.get(set_name)
        if s is None:
            return _missing(set_name)
        xs = s.xs(key)
        cs = [s.get(st, **{key: x}) for st in (a, b) for x in (xs[0], xs[-1])]
        if any(c is None for c in cs):
            return _missing(f"{set_name} {a}/{b}")
        ra = cs[1].values(metric) - cs[0].values(metric)
        rb = cs[3].values(metric) - cs[2].values(metric)
        mean, half = _paired(ra, rb)
        label = (f"rise {STRATEGY_NAMES[a]} {ra.mean():.1f}, {STRATEGY_NAMES[b]} {rb.mean():.1f} pp; "
                 f"difference {_fmt(mean, half)}")
        ok = abs(mean) <= EQUIVALENCE
        return Verdict(label, "reproduced" if ok else "not reproduced",
                       f"our reading of 'improved approximately at the percent': equal rises, "
                       f"|difference| {'<=' if ok else '>'} {EQUIVALENCE:g} pp")
    return check


def rise_only(set_name: str, strategy: str, metric: str, key: str) -> Callable:
    """A qualitative statement with no number: show our value, do not judge."""
    def check(results):
        s = results.get(set_name)
        if s is None:
            return _missing(set_name)
        xs, means, _ = s.curve(strategy, metric, key)
        if len(xs) < 2:
            return _missing(set_name)
        return Verdict(f"{means[0]:.1f} → {means[-1]:.1f} (+{means[-1] - means[0]:.1f} pp)",
                       "not comparable", "the paper gives no number ('very much')")
    return check


def claims() -> list[Claim]:
    """Every quantitative statement of the paper's Results section, in its order."""
    n2, n12 = {"robots": 2}, {"robots": 12}
    return [
        Claim("levels", "5", "LDRT: total average observation approaches 88% (n/m = 1)", "≈ 88",
              total_level("fig5-6", "ldrt", "observation", 88.0, approx=True)),
        Claim("levels", "5", "APF: total average observation about 79%", "≈ 79",
              total_level("fig5-6", "apf", "observation", 79.0, approx=True)),
        Claim("ldrt-apf", "5", "LDRT performs better than APF", "88 > 79",
              better("fig5-6", "ldrt", "apf", "observation")),
        Claim("trends", "5", "SN: the fewer robots, the lower the observation", "rises with n",
              increases("fig5-6", "sn", "observation", "robots")),
        Claim("sn", "5", "SN: 11.4% with 2 robots", "11.4",
              level("fig5-6", "sn", "observation", n2, 11.4),
              points=[("fig5-6", "observation", "sn", 2, 11.4)]),
        Claim("sn", "5", "SN: 56.4% with 12 robots", "56.4",
              level("fig5-6", "sn", "observation", n12, 56.4),
              points=[("fig5-6", "observation", "sn", 12, 56.4)]),
        Claim("coverage", "6", "Average coverage varies from about 12% ...", "≈ 12 (n = 2)",
              range_level("fig5-6", "coverage", "robots", "low", 12.0),
              points=[("fig5-6", "coverage", "all", 2, 12.0)]),
        Claim("coverage", "6", "... to about 60%", "≈ 60 (n = 12)",
              range_level("fig5-6", "coverage", "robots", "high", 60.0),
              points=[("fig5-6", "coverage", "all", 12, 60.0)]),
        Claim("coverage", "6", "LDRT and APF are basically the same in coverage", "LDRT ≈ APF",
              same("fig5-6", "ldrt", "apf", "coverage")),
        Claim("coverage", "6", "SN coverage is a little lower (than LDRT)", "SN < LDRT",
              better("fig5-6", "ldrt", "sn", "coverage")),
        Claim("coverage", "6", "SN coverage is a little lower (than APF)", "SN < APF",
              better("fig5-6", "apf", "sn", "coverage")),
        Claim("ldrt-apf", "7", "n = 6: LDRT is best (above APF and SN at every m)", "LDRT best",
              ordering("fig7", "observation", "ldrt", ("apf", "sn"))),
        Claim("trends", "7", "n = 6: SN is worst (below LDRT and APF at every m)", "SN worst",
              ordering("fig7", "observation", "sn", ("ldrt", "apf"), lowest=True)),
        Claim("trends", "7", "LDRT's best observation is at m = 4", "m = 4",
              best_at("fig7", "ldrt", "observation", "targets", 4)),
        Claim("levels", "7", "LDRT: 89.1% at m = 4", "89.1",
              level("fig7", "ldrt", "observation", {"targets": 4}, 89.1),
              points=[("fig7", "observation", "ldrt", 4, 89.1)]),
        Claim("trends", "7", "APF's best observation is at m = 6", "m = 6",
              best_at("fig7", "apf", "observation", "targets", 6)),
        Claim("levels", "7", "APF: 75.9% at m = 6", "75.9",
              level("fig7", "apf", "observation", {"targets": 6}, 75.9),
              points=[("fig7", "observation", "apf", 6, 75.9)]),
        Claim("ldrt-apf", "7", "LDRT and APF almost the same at m = 10", "LDRT ≈ APF",
              same("fig7", "ldrt", "apf", "observation", {"targets": 10})),
        Claim("ldrt-apf", "7", "LDRT and APF almost the same at m = 12", "LDRT ≈ APF",
              same("fig7", "ldrt", "apf", "observation", {"targets": 12})),
        Claim("sn", "7", "SN: worst observation 17% at m = 12", "17",
              level("fig7", "sn", "observation", {"targets": 12}, 17.0),
              points=[("fig7", "observation", "sn", 12, 17.0)]),
        Claim("ldrt-apf", "8", "m = 6: LDRT performs better than APF", "LDRT > APF",
              better("fig8", "ldrt", "apf", "observation")),
        Claim("trends", "8", "LDRT's best observation is at n = 12", "n = 12",
              best_at("fig8", "ldrt", "observation", "robots", 12)),
        Claim("levels", "8", "LDRT: 88.5% at n = 12", "88.5",
              level("fig8", "ldrt", "observation", n12, 88.5),
              points=[("fig8", "observation", "ldrt", 12, 88.5)]),
        Claim("trends", "8", "APF's best observation is at n = 12", "n = 12",
              best_at("fig8", "apf", "observation", "robots", 12)),
        Claim("levels", "8", "APF: 88.5% at n = 12", "88.5",
              level("fig8", "apf", "observation", n12, 88.5),
              points=[("fig8", "observation", "apf", 12, 88.5)]),
        Claim("ldrt-apf", "8", "LDRT and APF almost the same at n = 10", "LDRT ≈ APF",
              same("fig8", "ldrt", "apf", "observation", {"robots": 10})),
        Claim("sn", "8", "SN: best observation only 52.4% at n = 12", "52.4",
              level("fig8", "sn", "observation", n12, 52.4),
              points=[("fig8", "observation", "sn", 12, 52.4)]),
        Claim("trends", "9", "LDRT: observation rises with the ranges", "rises",
              increases("fig9", "ldrt", "observation", "sensing_radius")),
        Claim("trends", "9", "APF: observation rises with the ranges", "rises",
              increases("fig9", "apf", "observation", "sensing_radius")),
        Claim("trends", "9", "SN: observation rises with the ranges", "rises",
              increases("fig9", "sn", "observation", "sensing_radius")),
        Claim("levels", "9", "LDRT: 75.9% at sr/cr = 10/20 m", "75.9",
              level("fig9", "ldrt", "observation", {"sensing_radius": 10.0}, 75.9),
              points=[("fig9", "observation", "ldrt", 10.0, 75.9)]),
        Claim("levels", "9", "LDRT: 89.1% at sr/cr = 20/40 m", "89.1",
              level("fig9", "ldrt", "observation", {"sensing_radius": 20.0}, 89.1),
              points=[("fig9", "observation", "ldrt", 20.0, 89.1)]),
        Claim("trends", "9", "LDRT and APF improve by about the same amount", "equal rises",
              equal_rise("fig9", "ldrt", "apf", "observation", "sensing_radius")),
        Claim("trends", "9", "SN: observation 'also improved very much'", "—",
              rise_only("fig9", "sn", "observation", "sensing_radius")),
    ]


def paper_points(set_name: str, metric: str) -> dict[str, list[tuple[float, float]]]:
    """The markers of one figure: numbers the paper's text states."""
    points: dict[str, list[tuple[float, float]]] = {}
    for claim in claims():
        for s, m, strategy, x, y in claim.points:
            if s == set_name and m == metric:
                points.setdefault(strategy, []).append((x, y))
    return points


# ---------------------------------------------------------------- figures

def write_figures(sweeps, results: dict[str, SetResults], figures: Path) -> list[Path]:
    """Draw every [[plot]] of `sweeps` that has results; returns the files written."""

    written = []
    for sweep in sweeps:
        s = results.get(sweep.name)
        if s is None or not s.configs:
            continue
        for plot in sweep.plots:
            if plot.kind == "snapshot":
                for strategy in sweep.strategies:
                    c = s.get(strategy)
                    tracks = s.folder / "tracks" / f"{c.id}.npz" if c else None
                    if tracks is None or not tracks.exists():
                        continue
                    with np.load(tracks) as data:
                        robots = data["robot_positions"][0]
                        targets = data["target_positions"][0]
                    name = STRATEGY_NAMES.get(strategy, strategy)
                    upto = plot.upto if plot.upto is None else min(plot.upto, len(robots) - 1)
                    written.append(plot_snapshot(
                        figures / plot.file.replace("{strategy}", strategy), robots, targets,
                        c.scenario["sensing_radius"], c.scenario["arena_size"],
                        title=plot.title.replace("{strategy}", name), upto=upto))
                continue
            series, x_common = {}, None
            for strategy in sweep.strategies:
                xs, mean, half = s.curve(strategy, plot.metric, plot.x)
                if not xs:
                    continue
                if x_common is None:
                    x_common = xs
                if xs != x_common:
                    continue  # an incomplete strategy: drawn when its points are in
                series[strategy] = (mean, half)
            if not series:
                continue
            paper = paper_points(sweep.name, plot.metric) if sweep.name in PAPER_SETS else None
            written.append(plot_curves(
                figures / plot.file, x_common, series, plot.xlabel or plot.x,
                plot.ylabel or f"average {plot.metric} (%)", plot.title or sweep.title,
                paper=paper or None))
    return written


# ---------------------------------------------------------------- the report

def _defaults_table(results: dict[str, SetResults]) -> list[str]:
    s = results.get("fig5-6") or next(iter(results.values()), None)
    if s is None or not s.configs:
        return ["(no results)"]
    sc = s.configs[0].scenario
    keys = ["sensing_radius", "comm_radius", "alpha", "beta", "attraction", "dynamics",
            "target_speed", "search_leg", "robot_max_speed", "target_max_speed", "arena_size",
            "duration", "dt", "seed", "trials"]
    lines = ["| Field | Value |", "| --- | --- |"]
    lines += [f"| `{k}` | {sc[k]} |" for k in keys if k in sc]
    return lines


def _claims_table(results: dict[str, SetResults]) -> tuple[list[str], dict[str, int], list]:
    lines = ["| # | Fig. | The paper says | Paper | Ours (mean ± 95% CI) | Verdict | Why |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    counts = {"reproduced": 0, "not reproduced": 0, "not comparable": 0}
    rows = []
    for k, claim in enumerate(claims(), start=1):
        v = claim.check(results)
        counts[v.verdict] += 1
        rows.append((k, claim, v))
        mark = {"reproduced": "**reproduced**", "not reproduced": "**not reproduced**"}.get(
            v.verdict, v.verdict)
        lines.append(f"| {k} | {claim.figure} | {claim.text} | {claim.paper} | {v.ours} | {mark} "
                     f"| {v.reason} |")
    return lines, counts, rows


def _figures_section(figures: list[Path], report: Path) -> list[str]:
    lines = []
    for path in figures:
        rel = os.path.relpath(path, report.parent)
        lines.append(f"![{path.stem}]({rel})")
    return lines or ["(no figures)"]


def _sr_inference(results: dict[str, SetResults]) -> list[str]:
    s = results.get("sens-sr")
    if s is None or not s.configs:
        return ["Not run: `python launch.py reproduce experiments/sensitivity/sens-sr.toml` "
                "(or `reproduce --sensitivity`)."]
    lines = ["SN robots never move, so SN observation depends only on `sr` (and n), not on `cr`, "
             "`alpha`, `beta` or any reading of eqs. 8-14. Our SN observation against `sr`, and "
             "the `sr` at which it meets the paper's stated value (linear interpolation):", "",
             "| n | " + " | ".join(f"sr={x:g}" for x in s.xs("sensing_radius")) +
             " | paper | sr matching the paper |",
             "| --- | " + " | ".join("---" for _ in s.xs("sensing_radius")) + " | --- | --- |"]
    paper = {2: 11.4, 12: 56.4}
    for n in s.xs("robots"):
        xs, means, halves = [], [], []
        for x in s.xs("sensing_radius"):
            c = s.get("sn", robots=n, sensing_radius=x)
            if c is None:
                continue
            m, h = mean_ci95(c.observation)
            xs.append(x)
            means.append(m)
            halves.append(h)
        cells = " | ".join(_fmt(m, h) for m, h in zip(means, halves))
        target = paper.get(int(n))
        match = "—"
        if target is not None and len(xs) >= 2:
            if means[0] <= target <= means[-1]:
                match = f"{float(np.interp(target, means, xs)):.1f} m"
            else:
                match = "outside the range"
        lines.append(f"| {n:g} | {cells} | {target if target is not None else '—'} | {match} |")
    return lines


def _gains_section(results: dict[str, SetResults]) -> list[str]:
    s = results.get("sens-gains")
    if s is None or not s.configs:
        return ["Not run: `python launch.py reproduce --sensitivity`."]
    alphas, betas = s.xs("alpha"), s.xs("beta")
    sc = s.configs[0].scenario
    lines = [f"n = {sc['robots']}, m = {sc['targets']}, other fields at their defaults, "
             f"{len(s.configs[0].observation)} trials per cell. Rows `alpha`, columns `beta`; the "
             "default cell is in bold.", ""]
    defaults = (0.2, 0.1)
    for title, cell in (
            ("LDRT observation (%)", lambda a, b: _cell_level(s, "ldrt", a, b)),
            ("APF observation (%)", lambda a, b: _cell_level(s, "apf", a, b)),
            ("LDRT − APF (pp, paired)", lambda a, b: _cell_diff(s, a, b))):
        lines += [f"**{title}**", "", "| alpha \\ beta | " + " | ".join(f"{b:g}" for b in betas) + " |",
                  "| --- | " + " | ".join("---" for _ in betas) + " |"]
        for a in alphas:
            cells = []
            for b in betas:
                text = cell(a, b)
                cells.append(f"**{text}**" if _same(a, defaults[0]) and _same(b, defaults[1]) else text)
            lines.append(f"| {a:g} | " + " | ".join(cells) + " |")
        lines.append("")
    wins = sum(1 for a in alphas for b in betas if _diff(s, a, b)[0] - _diff(s, a, b)[1] > 0)
    losses = sum(1 for a in alphas for b in betas if _diff(s, a, b)[0] + _diff(s, a, b)[1] < 0)
    lines.append(f"LDRT is significantly above APF in {wins} of {len(alphas) * len(betas)} cells "
                 f"and significantly below in {losses}.")
    return lines


def _cell_level(s: SetResults, strategy: str, a: float, b: float) -> str:
    c = s.get(strategy, alpha=a, beta=b)
    return _fmt(*mean_ci95(c.observation)) if c else "—"


def _diff(s: SetResults, a: float, b: float) -> tuple[float, float]:
    cl, ca = s.get("ldrt", alpha=a, beta=b), s.get("apf", alpha=a, beta=b)
    if cl is None or ca is None:
        return math.nan, math.nan
    return _paired(cl.observation, ca.observation)


def _cell_diff(s: SetResults, a: float, b: float) -> str:
    mean, half = _diff(s, a, b)
    return "—" if math.isnan(mean) else f"{mean:+.1f} ± {half:.1f}"


READING_KEYS = ("attraction", "dynamics", "target_speed", "density_area")


def _readings_section(results: dict[str, SetResults]) -> list[str]:
    s = results.get("sens-readings")
    if s is None or not s.configs:
        return ["Not run: `python launch.py reproduce --sensitivity`."]
    count_key = "robots"
    ns = s.xs(count_key)
    trials = len(s.configs[0].observation)
    lines = [f"Fig. 5's headline (n/m = 1, total average over n = {', '.join(f'{n:g}' for n in ns)}) "
             f"under every combination of the readings decided in docs/decisions.md, {trials} trials "
             "per configuration; the first row is our default. Paper: LDRT ≈ 88, APF ≈ 79, "
             "LDRT > APF.", "",
             "| attraction (eq. 9) | dynamics | target speed | density areas (eqs. 3-4) | LDRT | APF | "
             "LDRT − APF (paired) | LDRT > APF? |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    combos = []
    for c in s.configs:
        combo = tuple(c.point.get(k, c.scenario[k]) for k in READING_KEYS)
        if combo not in combos:
            combos.append(combo)
    default = ("spring", "point_mass", "fixed", "own")
    combos.sort(key=lambda combo: (combo != default, combo))
    for combo in combos:
        point = dict(zip(READING_KEYS, combo))
        totals = {}
        for strategy in ("ldrt", "apf"):
            arrays = [s.get(strategy, **point, robots=n, targets=n) for n in ns]
            if any(a is None for a in arrays):
                totals[strategy] = None
                continue
            m = min(len(a.observation) for a in arrays)
            totals[strategy] = np.mean([a.observation[:m] for a in arrays], axis=0)
        if totals["ldrt"] is None or totals["apf"] is None:
            continue
        mean, half = _paired(totals["ldrt"], totals["apf"])
        answer = "yes" if mean - half > 0 else ("no (reversed)" if mean + half < 0 else "no (tie)")
        lines.append(f"| {combo[0]} | {combo[1]} | {combo[2]} | {combo[3]} | {_fmt(*mean_ci95(totals['ldrt']))} | "
                     f"{_fmt(*mean_ci95(totals['apf']))} | {mean:+.1f} ± {half:.1f} | {answer} |")
    return lines


def _sr_for(s: SetResults | None, strategy: str, value: float) -> str:
    """'; ours reaches <value>% at sr = X m' from a set along sensing_radius (or '')."""
    if s is None:
        return ""
    xs, means, _ = s.curve(strategy, "observation", "sensing_radius")
    if len(xs) < 2:
        return ""
    if not means[0] <= value <= means[-1]:
        return (f"; our SN at n = m = 6 stays {'above' if means[0] > value else 'below'} "
                f"{value:g}% for every sr from {xs[0]:g} to {xs[-1]:g} m (Fig. 9 set)")
    return (f"; our SN at n = m = 6 is {value:g}% only at sr = "
            f"{float(np.interp(value, means, xs)):.1f} m (Fig. 9 set, interpolated)")


def _consistency_notes(results: dict[str, SetResults]) -> list[str]:
    """Facts about the paper's own numbers that bound what any reading can reproduce."""
    notes = []
    f5, f7, f8, f9 = (results.get(k) for k in ("fig5-6", "fig7", "fig8", "fig9"))
    if f7 is not None and f7.get("sn", targets=12) is not None:
        sn = [mean_ci95(c.observation)[0] for c in f7.configs if c.strategy == "sn"]
        at6 = f5.get("sn", robots=6) if f5 is not None else None
        fig5 = (f"; in our Fig. 5, SN at n = m = 6 is {at6.observation.mean():.1f}%"
                if at6 is not None else "")
        notes.append(
            f"- **SN in Fig. 7 (17% at m = 12).** With n = 6 static robots our SN observation is "
            f"{min(sn):.1f}-{max(sn):.1f}% for every m: the share of targets inside fixed discs "
            f"does not depend on how many targets there are, each target being its own uniform "
            f"sample{fig5}. The paper's Fig. 5 SN values (11.4% at n = 2, 56.4% at n = 12) imply "
            "one sensing radius (inferred below)" + _sr_for(f9, "sn", 17.0) + ".")
    if f8 is not None and f5 is not None and f8.get("sn", robots=12) and f5.get("sn", robots=12):
        a = f5.get("sn", robots=12).observation.mean()
        b = f8.get("sn", robots=12).observation.mean()
        notes.append(
            f"- **SN at n = 12 in Figs. 5 and 8 (56.4% vs 52.4%).** Ours: {a:.1f}% (m = 12) and "
            f"{b:.1f}% (m = 6). SN does not depend on m in expectation, so the paper's two values "
            "differ by its sampling noise or by a change of setup.")
    notes.append(
        "- **Repeated numbers.** 89.1% (LDRT best in Fig. 7, and LDRT at 20/40 in Fig. 9) and "
        "75.9% (APF best in Fig. 7, and LDRT at 10/20 in Fig. 9) each appear twice in the text "
        "for different configurations; one of each pair may be a copying slip.")
    if f5 is not None and f7 is not None and f8 is not None and f9 is not None:
        ids = {s.name: {c.id for c in s.configs} for s in (f5, f7, f8, f9)}
        shared = set.intersection(*ids.values())
        if shared:
            notes.append(
                f"- **One configuration in four figures.** n = m = 6 with the default ranges is a "
                f"point of Figs. 5, 7, 8 and 9 (the middle group, 15/30 m); we run it once "
                f"({len(shared)} configurations shared) so the four figures agree there exactly. "
                "In the paper, APF at that point is 75.9% (Fig. 7).")
    return notes


def _verdict_list(rows, verdict: str) -> str:
    return ", ".join(f"#{k}" for k, _, v in rows if v.verdict == verdict) or "none"


def _ldrt_vs_apf_points(results: dict[str, SetResults]) -> tuple[int, int, int]:
    """(LDRT above, APF above, no significant difference) over every grid point of Figs. 5-9."""
    above = below = tie = 0
    for name in ("fig5-6", "fig7", "fig8", "fig9"):
        s = results.get(name)
        if s is None:
            continue
        seen = set()
        for c in s.configs:
            if c.strategy != "ldrt" or c.id in seen:
                continue
            seen.add(c.id)
            a = s.get("apf", **c.point)
            if a is None:
                continue
            mean, half = _paired(c.observation, a.observation)
            if math.isnan(half) or abs(mean) <= half:
                tie += 1
            elif mean > 0:
                above += 1
            else:
                below += 1
    return above, below, tie


def _findings(results: dict[str, SetResults], rows) -> list[str]:
    """Plain statements of where the claims hold, computed from the results."""
    lines = []
    for group, title in GROUPS.items():
        mine = [(k, c, v) for k, c, v in rows if c.group == group]
        held = [k for k, _, v in mine if v.verdict == "reproduced"]
        failed = [k for k, _, v in mine if v.verdict == "not reproduced"]
        lines.append(f"- **{title}:** {len(held)} of {len(mine)} reproduced"
                     + (f" (#{', #'.join(map(str, held))})" if held else "")
                     + (f"; not reproduced: #{', #'.join(map(str, failed))}" if failed else "")
                     + ".")
    above, below, tie = _ldrt_vs_apf_points(results)
    if above + below + tie:
        lines.append(
            f"- **LDRT against APF, point by point.** Under our defaults LDRT is "
            f"significantly above APF at {above}, below at {below} and level with it at {tie} of "
            f"the {above + below + tie} grid points of Figs. 5, 7, 8 and 9 (paired 95% CI).")
    g = results.get("sens-gains")
    if g is not None and g.configs:
        cells = [(a, b) for a in g.xs("alpha") for b in g.xs("beta")
                 if not math.isnan(_diff(g, a, b)[0]) and _diff(g, a, b)[0] - _diff(g, a, b)[1] > 0]
        where = ", ".join(f"({a:g}, {b:g})" for a, b in cells) or "none"
        lines.append(
            f"- **Gains.** At n = m = 6, LDRT is significantly above APF for (alpha, beta) in: "
            f"{where}; below or level elsewhere in the 5 x 5 grid around the default (0.2, 0.1). "
            "The LDRT weights of eqs. 6-7 rescale the gains per robot, so which strategy wins "
            "depends on the gains the paper does not give.")
    r = results.get("sens-readings")
    if r is not None and r.configs:
        wins, levels = [], []
        ns = r.xs("robots")
        combos = sorted({tuple(c.point.get(k, c.scenario[k]) for k in READING_KEYS) for c in r.configs})
        for combo in combos:
            point = dict(zip(READING_KEYS, combo))
            la = [r.get("ldrt", **point, robots=n, targets=n) for n in ns]
            aa = [r.get("apf", **point, robots=n, targets=n) for n in ns]
            if any(x is None for x in la + aa):
                continue
            m = min(len(x.observation) for x in la + aa)
            lt = np.mean([x.observation[:m] for x in la], axis=0)
            at = np.mean([x.observation[:m] for x in aa], axis=0)
            mean, half = _paired(lt, at)
            name = f"{combo[0]} + {combo[1]} + {combo[2]} target speed + {combo[3]} density areas"
            if mean - half > 0:
                wins.append(f"{name} (LDRT {lt.mean():.1f}, APF {at.mean():.1f})")
            if (_level_verdict(*mean_ci95(lt), 88.0, approx=True).verdict == "reproduced"
                    and _level_verdict(*mean_ci95(at), 79.0, approx=True).verdict == "reproduced"):
                levels.append(name)
        lines.append(
            f"- **Readings.** Of the {len(combos)} combinations of eq. 9's form, the dynamics, "
            f"the target speed and the density areas, LDRT's Fig. 5 total average is significantly above APF's only "
            f"for: {'; '.join(wins) if wins else 'none'}. Combinations that give both of the "
            f"paper's levels (LDRT ≈ 88, APF ≈ 79, level rule with 'about'): "
            f"{', '.join(levels) if levels else 'none'}.")
    lines.append(
        "- **The density areas.** With `cr = 2 sr`, eqs. 3-4 as printed normalise neighbours by "
        "an area 4 times the targets' area, so for one neighbour and one sensed target eqs. 6-7 "
        "give c_T = 4 and c_R = 1/4: LDRT pulls 4 times harder towards targets and pushes 4 "
        "times less than APF. `density_area = common` (both counts over one disc) is in the "
        "readings table above; counting the robot itself among the neighbours is not "
        "selectable, so it is not tested here.")
    return lines


def render(results: dict[str, SetResults], figures: list[Path], report: Path,
           command: str, out: Path = Path("results")) -> str:
    """The whole REPRODUCTION.md text."""
    table, counts, rows = _claims_table(results)
    incomplete = [s.name for s in results.values() if not s.complete]
    times = {s.name: sum(c.seconds for c in s.configs) for s in results.values()}
    lines = [
        "# Reproduction of the LDRT paper (Figs. 2-9)",
        "",
        f"Generated by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')} from the results in "
        f"`{out}/`; do not edit by hand (rerun the command). Engine: the synchronous ideal "
        "engine (`world.engine.run_ideal`). Every strategy and every grid point of a set share "
        "the seed and trial numbers, so comparisons are paired. Engine source fingerprint "
        f"(metrics.reproduce.ENGINE_MODULES): {', '.join(sorted({s.engine for s in results.values()})) or '—'}.",
        "",
        f"**{counts['reproduced']} reproduced, {counts['not reproduced']} not reproduced, "
        f"{counts['not comparable']} not comparable** (of {sum(counts.values())} statements)."
        + (f" Incomplete sets: {', '.join(incomplete)}." if incomplete else ""),
        "",
        "## Setup: our defaults, not fitted",
        "",
        "The paper does not state `sr`/`cr` for Figs. 5-8 nor `alpha`/`beta`; the values below "
        "are the project's documented defaults (docs/decisions.md #14, #15), chosen from the "
        "text and from physical scale, **not tuned to the paper's numbers**. The sections after "
        "the claims show what changes when they (and each reading of the paper) change.",
        "",
        *_defaults_table(results),
        "",
        "Grids: n, m = 2, 4, ..., 12 (every count the text names is even); Fig. 9's five groups "
        "(sr, cr) = (10, 20), (12.5, 25), (15, 30), (17.5, 35), (20, 40) m. Sweep files: "
        "`experiments/*.toml`.",
        "",
        "## The paper's claims against ours",
        "",
        "Verdict rules:",
        "",
        RULES,
        *table,
        "",
        "## Where the claims hold and where they do not",
        "",
        *_findings(results, rows),
        "",
        "Notes on the paper's own numbers:",
        "",
        *_consistency_notes(results),
        "",
        "## Figures",
        "",
        "Lines: our means; bands: 95% CI over trials; stars: numbers stated in the paper's text "
        "(its figures are not available as data).",
        "",
        *_figures_section(figures, report),
        "",
        "## Inferring sr from the SN numbers",
        "",
        *_sr_inference(results),
        "",
        "## Sensitivity to alpha and beta",
        "",
        *_gains_section(results),
        "",
        "## Sensitivity to the readings of the paper",
        "",
        *_readings_section(results),
        "",
        "## Compute",
        "",
        "| Set | Configurations | Worker seconds (shared configurations counted once) |",
        "| --- | --- | --- |",
        *[f"| {name} | {len(results[name].configs)} of {results[name].total} | {t:.1f} |"
          for name, t in times.items()],
        "",
    ]
    return "\n".join(lines)


def write_report(sweeps, out: Path, figures: Path, report: Path,
                 command: str | None = None) -> list[Path]:
    """Draw the figures and write the report from `out`; returns the figures written."""
    results = load_results(Path(out))
    written = write_figures(sweeps, results, Path(figures))
    if command is None:
        command = "python launch.py reproduce " + " ".join(sys.argv[2:] if sys.argv[1:2] == ["reproduce"]
                                                           else sys.argv[1:])
    report = Path(report)
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(render(results, written, report, command.strip(), Path(out)))
    return written


def main(argv: list[str] | None = None) -> int:
    """Regenerate the figures and the report from existing results."""
    from metrics.sweep import SweepError, load_sweep

    p = argparse.ArgumentParser(prog="python -m metrics.report",
                                description="Figures and REPRODUCTION.md from a results folder.")
    p.add_argument("sweeps", nargs="*", type=Path, help="sweep files whose [[plot]]s to draw")
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument("--figures", type=Path, default=Path("figures"))
    p.add_argument("--report", type=Path, default=Path("REPRODUCTION.md"))
    args = p.parse_args(argv)
    from metrics.reproduce import EXPERIMENTS

    files = args.sweeps or sorted(EXPERIMENTS.glob("*.toml")) + sorted(
        (EXPERIMENTS / "sensitivity").glob("*.toml"))
    try:
        sweeps = [load_sweep(f) for f in files]
    except SweepError as exc:
        sys.stderr.write(f"python -m metrics.report: error: {exc}\n")
        return 2
    written = write_report(sweeps, args.out, args.figures, args.report,
                           command="python -m metrics.report " + " ".join(argv or sys.argv[1:]))
    print(f"report {args.report}, {len(written)} figures in {args.figures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
