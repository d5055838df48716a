"""A-CMOMMT checked against its source: our runs of Parker's comparison, beside what she says.

:func:`parker_section` returns the report section (Markdown lines) from the results of
``experiments/parker/parker-baselines.toml``; it is self-contained so the report can place it
where it likes. From the command line, after the set has run::

    python launch.py reproduce experiments/parker/parker-baselines.toml --no-report
    python -m experiments.report.parker results

prints the section. Parker's own numbers could not be read here (docs/decisions.md,
"A-CMOMMT"), so the verdicts test the one statement of hers we could read, A-CMOMMT's
superiority over the alternatives, with paired per-trial differences.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from experiments.report.results import SetResults, load_results
from experiments.report.rules import EQUIVALENCE, fmt, paired
from metrics.stats import VERDICTS, equivalence, mean_ci95

PARKER_SET = "parker-baselines"
SWEEP_FILE = "experiments/parker/parker-baselines.toml"  # as the commands name it
PREDICTIVE_SET = "parker-predictive"  # A-CMOMMT with predictive tracking, same grid and seeds
PREDICTIVE_FILE = "experiments/parker/parker-predictive.toml"
SWEEP_PATH = Path(__file__).resolve().parents[2] / SWEEP_FILE
# Ours -> Parker's name for it.
BASELINES = {"local": "Local", "random": "Random", "sn": "Fixed"}
COLUMNS = {"acmommt": "A-CMOMMT", **BASELINES}

SOURCE = [
    "Parker compares A-CMOMMT with three baselines: **Local** (the same local force vectors "
    "without the weights), **Random** (robots that move randomly) and **Fixed** (robots that do "
    "not move), over the ratio of targets to robots (Autonomous Robots 12(3), 2002). Of her "
    "paper only the opening of the abstract could be read here, and of her 1997 paper on the "
    "approach's precursor (\"Cooperative Motion Control for Multi-Target Observation\") the "
    "abstract, which says the approach is compared with three other feasible cooperative "
    "algorithms and is superior for a large class of problems. Her figures, and so her "
    "numbers, could not be read: **no number of hers is compared below**; the verdicts test "
    "that statement of superiority.",
    "",
    "Differences from her setup that we know of, and what we could not check:",
    "",
    "- Our world is the LDRT paper's: a 100 m square, `sr` = 15 m, `cr` = 30 m, robots at "
    "3 m/s (point mass, force and speed caps), targets at 2 m/s in straight lines reflected by "
    "the walls, 1000 s, n = 6 robots; her work area, ranges, speeds, target motion and mission "
    "length are not known to us.",
    "- Her force magnitude functions are implemented as described (repulsive below `do1`, "
    "attractive from `do2` to `do3`, falling to 0 at the predictive tracking range; robots "
    "repelled fully below `dr1`, not at all beyond `dr2`), with ranges scaled to `sr` "
    "(0.2, 0.4, 1, 1, 1, 2 x `sr`): her values were not read. In the first table our robots "
    "know only targets within `sr` (predictive tracking off, the default), so the fall-off band "
    "is empty; the second turns predictive tracking on (docs/decisions.md, A5: targets that "
    "neighbours report observing attract the robot towards the reporters' mean position, out to "
    "2 `sr`; the position is our proxy, her prediction was not read).",
    "- Her weights are read as an equal share, 1 / (1 + c) for a target that c known "
    "neighbours report observing (`--acmommt-weights share`; `any` is the other reading): her "
    "formula was not read. Neighbours are the robots within `cr` whose responses arrived.",
    "- Fixed is our SN: robots at their uniform random initial positions, never moving (hers "
    "may be placed otherwise). Random is our random search (full speed, a new uniform heading "
    "every 10 s), without repulsion.",
    "- A robot of A-CMOMMT or Local that sees no target follows that same search heading, still "
    "repelled by its neighbours: our reading, not read in her paper.",
    "",
]


def _ratio(m: float, n: int) -> str:
    frac = m / n
    return f"{frac:g}" if frac >= 1 or frac == 0 else f"1/{n / m:g}"


def _difference_cell(s: SetResults, m: float, baseline: str, ours: SetResults | None = None) -> tuple[str, str]:
    """(text, verdict) of A-CMOMMT (of set ``ours``, default ``s``) minus ``baseline`` at m targets."""
    a, b = (ours or s).get("acmommt", targets=m), s.get(baseline, targets=m)
    if a is None or b is None:
        return "—", "not comparable"
    mean, half = paired(a.observation, b.observation)
    if math.isnan(half):
        return fmt(mean, half), "not comparable"
    if mean - half > 0:
        verdict = "above"
    elif mean + half < 0:
        verdict = "below"
    else:
        verdict = "same"
    return fmt(mean, half), verdict


def parker_section(results: dict[str, SetResults]) -> list[str]:
    """The report's section on A-CMOMMT against Parker's baselines (Markdown lines)."""
    lines = ["## A-CMOMMT against its source (Parker 2002)", "",
             "A-CMOMMT as we read it (Parker's magnitude functions; our weights and actuation): her formulas "
             "could not be read here, so what is tested is our reading of them.", "", *SOURCE]
    s = results.get(PARKER_SET)
    if s is None or not s.configs:
        return lines + [f"Not run: `python launch.py reproduce {SWEEP_FILE} --no-report`."]
    n = int(s.configs[0].scenario["robots"])
    ms = s.xs("targets")
    trials = min(len(c.observation) for c in s.configs)
    lines += [
        f"Our average observation (%, mean ± 95% CI over {trials} trials, n = {n}; sweep file "
        f"`{SWEEP_FILE}`), and A-CMOMMT minus each baseline, paired per trial (pp):",
        "",
        "| m | m/n | " + " | ".join(COLUMNS.values()) + " | "
        + " | ".join(f"A-CMOMMT − {name}" for name in BASELINES.values()) + " |",
        "| --- " * (2 + len(COLUMNS) + len(BASELINES)) + "|",
    ]
    tally = {b: {"above": 0, "same": 0, "below": 0, "not comparable": 0} for b in BASELINES}
    best_everywhere = 0
    for m in ms:
        cells = []
        for strategy in COLUMNS:
            c = s.get(strategy, targets=m)
            cells.append(fmt(*mean_ci95(c.observation)) if c is not None else "—")
        diffs = []
        above_all = True
        for baseline in BASELINES:
            text, verdict = _difference_cell(s, m, baseline)
            tally[baseline][verdict] += 1
            above_all &= verdict == "above"
            diffs.append(f"**{text}**" if verdict == "above" else text)
        best_everywhere += above_all
        lines.append(f"| {m:g} | {_ratio(m, n)} | " + " | ".join(cells) + " | " + " | ".join(diffs) + " |")
    lines += ["", "Bold: A-CMOMMT significantly above that baseline (paired 95% CI above 0).", ""]
    for baseline, name in BASELINES.items():
        t = tally[baseline]
        where_above = [f"{m:g}" for m in ms if _difference_cell(s, m, baseline)[1] == "above"]
        lines.append(f"- Against **{name}**: A-CMOMMT above at {t['above']} of {len(ms)} points"
                     + (f" (m = {', '.join(where_above)})" if where_above and t["above"] < len(ms) else "")
                     + f", no significant difference at {t['same']}, below at {t['below']}.")
    verdict = ("reproduced" if best_everywhere == len(ms)
               else "not reproduced" if best_everywhere == 0 else "partly reproduced")
    lines += [
        "",
        f"**Verdict on \"superior to the alternatives\": {verdict}** — A-CMOMMT is significantly "
        f"above all three baselines at {best_everywhere} of {len(ms)} ratios m/n. Against her "
        "numbers: not comparable (not read).",
    ]
    return lines + _predictive_lines(s, results.get(PREDICTIVE_SET), ms, trials)


def _predictive_lines(s: SetResults, p: SetResults | None, ms: list[float], trials: int) -> list[str]:
    """A-CMOMMT with predictive tracking against itself without it and against Local, paired."""
    lines = ["", "### With predictive tracking", ""]
    if p is None or not p.configs:
        return lines + [f"Not run: `python launch.py reproduce {PREDICTIVE_FILE} --no-report`."]
    lines += [
        f"A-CMOMMT with predictive tracking (sweep file `{PREDICTIVE_FILE}`: the grid, seed and "
        f"{trials} trials of the table above, so every trial pairs with the same trial there), "
        "its gain over A-CMOMMT without it and its difference from Local (pp, paired per trial):",
        "",
        "| m | m/n | A-CMOMMT predictive | predictive − without | predictive − Local |",
        "| --- | --- | --- | --- | --- |",
    ]
    n = int(s.configs[0].scenario["robots"])
    against_local = {"above": [], "same": [], "below": [], "not comparable": []}
    gain = {"above": [], "same": [], "below": [], "not comparable": []}
    classes = {"acmommt": dict.fromkeys(VERDICTS, 0), "local": dict.fromkeys(VERDICTS, 0)}
    for m in ms:
        c = p.get("acmommt", targets=m)
        level = fmt(*mean_ci95(c.observation)) if c is not None else "—"
        cells = []
        for baseline, tally in (("acmommt", gain), ("local", against_local)):
            text, verdict = _difference_cell(s, m, baseline, ours=p)
            tally[verdict].append(f"{m:g}")
            cells.append(f"**{text}**" if verdict == "above" else text)
            b = s.get(baseline, targets=m)
            if c is not None and b is not None:
                k = min(len(c.observation), len(b.observation))
                classes[baseline][equivalence(c.observation[:k] - b.observation[:k], EQUIVALENCE).verdict] += 1
        lines.append(f"| {m:g} | {_ratio(m, n)} | {level} | " + " | ".join(cells) + " |")

    def where(tally: dict[str, list[str]], baseline: str) -> str:
        signs = "; ".join(f"{word} at m = {', '.join(at)}" for word, at in
                          (("above", tally["above"]), ("no significant difference", tally["same"]),
                           ("below", tally["below"])) if at)
        counts = ", ".join(f"{verdict} at {classes[baseline][verdict]}" for verdict in VERDICTS)
        return f"{signs}; at +-{EQUIVALENCE:g} pp (two one-sided tests) {counts} of {len(ms)}"

    lines += [
        "",
        "Bold: significantly above 0 (paired 95% CI).",
        "",
        f"- Predictive tracking against none: {where(gain, 'acmommt')}.",
        f"- With it, A-CMOMMT against **Local**: {where(against_local, 'local')} "
        f"(without it: above at {len([m for m in ms if _difference_cell(s, m, 'local')[1] == 'above'])} "
        f"of {len(ms)}).",
        "- Why, as we read it: her weights lose to Local (or tie) where targets are few (m <= n) "
        "and win where they are many: a weight of 1 / (1 + c) halves the pull of a target that a neighbour also "
        "observes while that neighbour's repulsion stays whole, so two robots on one target push "
        "each other off it; that pays when the robot pushed off finds a target nobody observes "
        "(m > n), and costs when every target is already watched. Predictive tracking adds a pull "
        "towards the reporters' mean position, weighted 1/2 or less and falling from `sr` to "
        "2 `sr`, which is weaker than the reporter's repulsion over the same band (`dr1` = `sr`, "
        "`dr2` = 2 `sr`, at full weight): it mostly softens that push and keeps a robot that "
        "sees nothing near its teammates instead of searching away.",
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    """Print the section from a results folder."""
    p = argparse.ArgumentParser(prog="python -m experiments.report.parker",
                                description="Print the A-CMOMMT-against-Parker report section.")
    p.add_argument("results", type=Path, help=f"results folder holding {PARKER_SET}/")
    args = p.parse_args(argv)
    sys.stdout.write("\n".join(parker_section(load_results(args.results))) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
