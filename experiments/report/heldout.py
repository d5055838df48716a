"""Best against best: the tuned sets (``[tune]``) judged on their held-out seeds.

Each tuned set (experiments/sensitivity/heldout-*.toml) ran with gains chosen from the gains
map (experiments.tuning). Here the choice is made again from the same map results (the same
results give the same choice, so a stale set is caught) and the held-out results are
summarised: each strategy's total over the set's grid, the paired difference, and what the
choice scored on the tuning seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from experiments.report.results import SetResults
from experiments.report.rules import STRATEGY_NAMES, TOLERANCE_APPROX, fmt, grid_total, level_verdict, paired
from experiments.sweep import SweepError, Tune, load_sweep
from experiments.tuning import Choice, TuningError, choose
from metrics.stats import mean_ci95
from world.config import Scenario

MAP = "gains-map"
DEFAULT_GAINS = (Scenario().alpha, Scenario().beta)


@dataclass
class Heldout:
    """One tuned set's results with the choice that made it."""

    set: SetResults
    tune: Tune
    choice: Choice | None  # None: the map has no (complete) results to recompute it from
    gains: dict[str, tuple]  # strategy -> the tuned keys' values it ran with (alpha, beta on the gains map)

    @property
    def stale(self) -> bool:
        """The set ran with gains the map no longer chooses."""
        if self.choice is None:
            return False
        return any(tuple(self.choice.chosen[s].get(k) for k in self.tune.keys) != g
                   for s, g in self.gains.items())

    def total(self, strategy: str) -> np.ndarray | None:
        return grid_total(self.set, strategy, "observation")


def _tune_of(s: SetResults, sweeps) -> Tune | None:
    for sweep in sweeps or ():
        if sweep.name == s.name and sweep.tune is not None:
            return sweep.tune
    if s.sweep_file and Path(s.sweep_file).exists():
        try:
            return load_sweep(s.sweep_file).tune
        except SweepError:
            return None
    return None


GAIN_KEYS = ["alpha", "beta"]


def heldout_sets(results: dict[str, SetResults], sweeps=None, source: str | None = None) -> dict[str, Heldout]:
    """Every set in `results` tuned on `source`, or (None) every set whose tuned keys are the
    gains alpha, beta, by name, with its choice recomputed from its map. ``gains`` holds the
    tuned keys' values each strategy ran with (A-CMOMMT's map tunes dr1, dr2 instead)."""
    found = {}
    for name, s in results.items():
        tune = _tune_of(s, sweeps)
        if tune is None or not s.configs:
            continue
        if (tune.source != source) if source is not None else (list(tune.keys) != GAIN_KEYS):
            continue
        strategies = tuple(dict.fromkeys(c.strategy for c in s.configs))
        try:
            choice = choose(tune, strategies, results.get(tune.source))
        except TuningError:
            choice = None
        gains = {}
        for c in s.configs:
            gains.setdefault(c.strategy, tuple(c.scenario[k] for k in tune.keys))
        found[name] = Heldout(set=s, tune=tune, choice=choice, gains=gains)
    return found


def _gains(g: tuple[float, float]) -> str:
    return f"({g[0]:g}, {g[1]:g})"


def _describe_choice(h: Heldout) -> str:
    if h.tune.objective == "best":
        return "each strategy at its best"
    targets = ", ".join(f"{strategy_name(k)} {v:g}" for k, v in h.tune.paper.items())
    return f"at the gains the paper's numbers point to ({targets})"


def set_strategies(s: SetResults) -> tuple[str, ...]:
    """A set's strategies, LDRT first (differences are LDRT − each other)."""
    found = tuple(dict.fromkeys(c.strategy for c in s.configs))
    return tuple(sorted(found, key=lambda x: x != "ldrt"))


def comparison_rows(results: dict[str, SetResults], held: dict[str, Heldout]) -> list[dict]:
    """One row per comparison: the default gains (Fig. 5's set), then each tuned set."""
    rows = []
    order = set_strategies(next(iter(held.values())).set) if held else ("ldrt", "apf")
    fig5 = results.get("fig5-6")
    if fig5 is not None and all(fig5.get(s) for s in order):
        rows.append({"name": "at our default gains (not tuned; Fig. 5's set)", "set": fig5,
                     "gains": dict.fromkeys(order, DEFAULT_GAINS), "choice": None,
                     "seed": fig5.configs[0].scenario["seed"], "order": order})
    for name in sorted(held, key=lambda n: held[n].tune.objective != "paper"):
        h = held[name]
        rows.append({"name": _describe_choice(h), "set": h.set, "gains": h.gains, "choice": h.choice,
                     "seed": h.set.configs[0].scenario["seed"], "order": set_strategies(h.set)})
    return rows


def _totals(s: SetResults, order: tuple[str, ...]):
    """Per-trial totals of each strategy, and LDRT − each other (paired); None if one is missing."""
    totals = {x: grid_total(s, x, "observation") for x in order}
    if any(v is None for v in totals.values()):
        return None
    return totals, {x: paired(totals[order[0]], totals[x]) for x in order[1:]}


def strategy_name(strategy: str) -> str:
    """LDRT, APF, SN (or the code in capitals)."""
    return STRATEGY_NAMES.get(strategy, strategy.upper())


def heldout_section(results: dict[str, SetResults], held: dict[str, Heldout]) -> list[str]:
    """The protocol and the table of best against best."""
    if not held:
        return ["Not run: `python launch.py reproduce --sensitivity` (experiments/sensitivity/"
                "heldout-*.toml)."]
    some = next(iter(held.values()))
    source = results.get(some.tune.source)
    n_points = ", ".join(f"{x:g}" for x in source.xs("robots")) if source else "?"
    map_seed = source.configs[0].scenario["seed"] if source and source.configs else "?"
    map_trials = len(source.configs[0].observation) if source and source.configs else "?"
    seed = some.set.configs[0].scenario["seed"]
    grid = ", ".join(f"{x:g}" for x in some.set.xs("robots"))
    trials = len(some.set.configs[0].observation)
    order = set_strategies(some.set)
    lines = [
        "The protocol (experiments/tuning.py; sweep files experiments/sensitivity/heldout-*.toml):",
        "",
        f"1. **Tuning seeds.** The gains map (`{some.tune.source}`, seed {map_seed}, {map_trials} "
        f"trials per cell, n = m = {n_points}). Candidates: its (alpha, beta) cells, the same grid "
        "for every strategy. Score of a candidate: per trial, the mean observation over the "
        "map's n = m points, then the mean over trials.",
        "2. **Each at its best:** every strategy gets its own highest-scoring cell. **At the "
        "gains the paper's numbers point to:** one cell for all strategies, the one whose scores "
        "are nearest the paper's Fig. 5 levels (least sum of squares; the map's points stand in "
        "for Fig. 5's six while choosing).",
        f"3. **Held-out seeds.** The chosen gains run on Fig. 5's grid (n/m = 1, n = {grid}), "
        f"seed {seed}, {trials} trials: no trial was used to choose. Every strategy runs on the "
        "same held-out seeds, so differences are paired; the total is Fig. 5's total average "
        "(per trial, the mean over the grid).",
        "",
        "| Comparison | Gains (alpha, beta) | Seed | Score on the tuning seeds | Fig. 5 total "
        "(held-out seeds for the tuned rows) | "
        + " | ".join(f"{strategy_name(order[0])} − {strategy_name(x)} (paired)" for x in order[1:])
        + " |",
        "| --- | --- | --- | --- | --- | " + " | ".join("---" for _ in order[1:]) + " |",
    ]
    for row in comparison_rows(results, held):
        got = _totals(row["set"], row["order"])
        if got is None:
            continue
        totals, diffs = got
        gains = "; ".join(f"{strategy_name(s)} {_gains(g)}" for s, g in row["gains"].items())
        choice = row["choice"]
        score = "—" if choice is None else "; ".join(f"{strategy_name(s)} {choice.score(s):.1f}"
                                                     for s in choice.chosen)
        levels = "; ".join(f"{strategy_name(x)} {fmt(*mean_ci95(v))}" for x, v in totals.items())
        lines.append(f"| {row['name']} | {gains} | {row['seed']} | {score} | {levels} | "
                     + " | ".join(f"{d:+.1f} ± {h:.1f} pp" for d, h in diffs.values()) + " |")
    lines.append("")
    for h in held.values():
        if h.choice is None:
            lines.append(f"- `{h.set.name}`: the map has no complete results, so its choice "
                         "could not be checked.")
        elif h.stale:
            lines.append(f"- **`{h.set.name}` is stale:** it ran with gains the current map does "
                         "not choose; rerun `launch.py reproduce --sensitivity`.")
    lines += per_point_table(held)
    return lines


def per_point_table(held: dict[str, Heldout]) -> list[str]:
    """Held-out observation at every grid point of every tuned set."""
    lines = []
    for h in held.values():
        s = h.set
        order = set_strategies(s)
        what = _describe_choice(h)
        lines += ["", f"**{what[0].upper() + what[1:]}** (`{s.name}`, held-out seeds), point "
                  "by point:", "",
                  "| n = m | " + " | ".join(strategy_name(x) for x in order) + " | "
                  + " | ".join(f"{strategy_name(order[0])} − {strategy_name(x)} (paired)"
                               for x in order[1:]) + " |",
                  "| --- | " + " | ".join("---" for _ in order) + " | "
                  + " | ".join("---" for _ in order[1:]) + " |"]
        for n in s.xs("robots"):
            cs = [s.get(x, robots=n) for x in order]
            if any(c is None for c in cs):
                continue
            diffs = [paired(cs[0].observation, c.observation) for c in cs[1:]]
            lines.append(f"| {n:g} | " + " | ".join(fmt(*mean_ci95(c.observation)) for c in cs) + " | "
                         + " | ".join(f"{d:+.1f} ± {hw:.1f}" for d, hw in diffs) + " |")
    return lines


def circular_verdicts(held: dict[str, Heldout]) -> list[str]:
    """The level verdicts of the sets tuned to be nearest the paper's levels (objective "paper"):
    circular, as the SN levels are (the cell was chosen by those very numbers)."""
    found = []
    for h in held.values():
        if h.tune is None or h.tune.objective != "paper":
            continue
        order = set_strategies(h.set)
        got = _totals(h.set, order)
        if got is None:
            continue
        totals, _ = got
        found += [level_verdict(*mean_ci95(totals[x]), h.tune.paper[x], approx=True).verdict
                  for x in order if x in h.tune.paper]
    return found


def heldout_headline(held: dict[str, Heldout]) -> list[str]:
    """The brief's lines on best against best and at the paper's gains."""
    lines = []
    for objective in ("paper", "best"):
        for h in held.values():
            if h.tune.objective != objective:
                continue
            order = set_strategies(h.set)
            got = _totals(h.set, order)
            if got is None or order[0] != "ldrt" or "apf" not in order:
                continue
            totals, diffs = got
            d, hw = diffs["apf"]
            side = ("LDRT ahead" if d - hw > 0 else "APF ahead" if d + hw < 0
                    else "no significant difference")
            if len(set(h.gains.values())) > 1:
                gains = "; ".join(f"{strategy_name(s)} {_gains(g)}" for s, g in h.gains.items())
            else:
                gains = f"{_gains(next(iter(h.gains.values())))} for every strategy"
            what = _describe_choice(h)
            levels = ", ".join(f"{strategy_name(x)} {fmt(*mean_ci95(v))}" for x, v in totals.items())
            text = (f"- **{what[0].upper() + what[1:]}** ({gains}, chosen on the gains map, "
                    f"judged on held-out seeds): Fig. 5's total average is {levels}; LDRT − APF = "
                    f"{d:+.1f} ± {hw:.1f} pp ({side}).")
            if objective == "paper":
                verdicts = {x: level_verdict(*mean_ci95(totals[x]), h.tune.paper[x], approx=True).verdict
                            for x in order if x in h.tune.paper}
                text += (f" Against the paper's levels (band ±{TOLERANCE_APPROX:g} pp; circular: this cell was "
                         "chosen to be nearest them, so a match is no evidence, counted with the circular SN "
                         "levels): " + ", ".join(f"{strategy_name(x)} {v}" for x, v in verdicts.items()) + ".")
            if h.stale:
                text += " (Stale: rerun.)"
            lines.append(text)
    return lines
