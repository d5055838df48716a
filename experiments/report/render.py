"""REPRODUCTION.md and the figures, rendered from a results folder (never typed by hand).

Reads every ``OUT/<set>/summary.json`` and ``trials.csv`` written by experiments.runner.
The report opens with the answer a reader brings (where in (alpha, beta) LDRT beats APF, by
how much, and best against best: gains.py, heldout.py), then checks each quantitative
statement of the paper's Results section at our default gains with a fixed, stated rule
(rules.py, claims.py), counted by kind; then the figures (the paper's Figs. 2-9 redrawn from
our numbers, the numbers its text states as markers) and the sensitivity sections.

All comparisons are paired: every strategy and every grid point of a set runs on the same
seed and trial numbers, so per-trial differences (and per-trial averages over a grid)
cancel most of the world-to-world variance.
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path

import numpy as np

from experiments.plots import plot_curves, plot_snapshot
from experiments.report.acmommt import acmommt_heldout_section
from experiments.report.claims import paper_points
from experiments.report.gains import MAP, gains_figures, gains_headline, gains_section, point_labels
from experiments.report.heldout import circular_verdicts, heldout_headline, heldout_section, heldout_sets
from experiments.report.readings import readings_section, wall_section
from experiments.report.results import SetResults, load_results
from experiments.report.rules import PAPER_SETS, RULES, STRATEGY_NAMES
from experiments.report.sections import (
    check_claims,
    claims_tables,
    consistency_notes,
    defaults_table,
    figures_section,
    findings,
    kind_counts,
    sr_inference,
)
from experiments.runner import engine_fingerprint
from experiments.titles import network_settings
from world.config import scenario_from_dict

SHORT = {"comparison": "comparisons of LDRT with APF", "level": "levels", "trend": "trends",
         "circular": "circular SN levels (no evidence)"}


def _animations(sweep, s: SetResults, plot, figures: Path) -> list[Path]:
    """One animation (experiments.animation) per strategy, from the set's recorded trial 0.

    Drawing takes a second or two each, so a GIF is redrawn only when what it is made of
    changed: its comment holds a hash of the tracks, the drawing code, the title and the
    ticks shown.
    """
    import experiments.animation as animation

    code = Path(animation.__file__).read_bytes()
    written = []
    for strategy in sweep.strategies:
        c = s.get(strategy)
        tracks = s.folder / "tracks" / f"{c.id}.npz" if c else None
        if tracks is None or not tracks.exists():
            continue
        scenario = scenario_from_dict(c.scenario)
        title = (plot.title.replace("{strategy}", STRATEGY_NAMES.get(strategy, strategy))
                 + "\n" + network_settings(scenario))
        path = figures / plot.file.replace("{strategy}", strategy)
        key = "ldrt-animation " + hashlib.sha256(
            tracks.read_bytes() + code + f"{title}|{plot.upto}".encode()).hexdigest()[:16]
        if animation.gif_comment(path) == key:
            written.append(path)
            continue
        with np.load(tracks) as data:
            robots = data["robot_positions"][0]
            targets = data["target_positions"][0]
        film = animation.film_of_run(scenario, 0, robots, targets, title=title)
        written.append(animation.render(film, path, ticks=plot.upto, comment=key))
    return written


def write_figures(sweeps, results: dict[str, SetResults], figures: Path) -> list[Path]:
    """Draw every [[plot]] of `sweeps` that has results; returns the files written."""

    written = []
    for sweep in sweeps:
        s = results.get(sweep.name)
        if s is None or not s.configs:
            continue
        for plot in sweep.plots:
            if plot.kind == "animation":
                written += _animations(sweep, s, plot, figures)
                continue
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
                        title=plot.title.replace("{strategy}", name) + "\n"
                        + network_settings(scenario_from_dict(c.scenario)), upto=upto))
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


def _headline_count(rows, circular: list[str] = ()) -> str:
    """The verdicts by kind; ``circular``: more circular verdicts (the paper-levels cell's)."""
    parts = []
    counts = kind_counts(rows)
    if circular:
        for verdict in circular:
            counts["circular"][verdict].append("the paper-levels cell")
    for kind, by in counts.items():
        judged = sum(len(by[v]) for v in ("reproduced", "not reproduced", "inconclusive"))
        if not judged:
            continue
        extra = f" ({len(by['inconclusive'])} inconclusive)" if by["inconclusive"] else ""
        name = ("circular SN levels and the paper-levels cell's LDRT and APF levels (no evidence)"
                if kind == "circular" and circular else SHORT[kind])
        parts.append(f"{name}: {len(by['reproduced'])} of {judged} reproduced{extra}")
    none = sum(len(by["not comparable"]) for by in kind_counts(rows).values())
    return (f"- **The paper's {len(rows)} statements, by kind** (checked at our default gains, "
            f"below): {'; '.join(parts)}; {none} not comparable.")


def _stale_note(results: dict[str, SetResults]) -> list[str]:
    current = engine_fingerprint()
    stale = [s.name for s in results.values() if s.engine and s.engine != current]
    if not stale:
        return []
    return ["", f"**Stale:** sets {', '.join(stale)} were computed by other engine code than this "
            "checkout's; rerun the command to recompute them."]


def render(results: dict[str, SetResults], figures: list[Path], report: Path,
           command: str, out: Path = Path("results"), *, sweeps=None, smoke: bool = False,
           gain_figures: list[Path] | None = None) -> str:
    """The whole REPRODUCTION.md text (``smoke``: titled as a smoke run, no verdict count)."""
    # Imported here: `python -m experiments.report.parker` runs that module as __main__, and a
    # copy imported by the package first would make runpy warn.
    from experiments.report.parker import parker_section

    rows = check_claims(results)
    held = heldout_sets(results, sweeps)
    incomplete = [s.name for s in results.values() if not s.complete]
    times = {s.name: sum(c.seconds for c in s.configs) for s in results.values()}
    trials = sorted({len(c.observation) for s in results.values() for c in s.configs})
    title = ("# Smoke run of the reproduction pipeline (not a reproduction: "
             f"{', '.join(map(str, trials)) or '?'} trials per configuration)" if smoke
             else "# Reproduction of the LDRT paper (Figs. 2-9)")
    brief = (["- This is a smoke run: it checks that every stage runs, with too few trials to "
              "judge anything, so it counts no verdicts. The reproduction is `python launch.py "
              "reproduce --sensitivity`."] if smoke else [])
    brief += gains_headline(results) + heldout_headline(held)
    if not smoke:
        brief.append(_headline_count(rows, circular_verdicts(held)))
    lines = [
        title,
        "",
        f"Generated by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')} from the results in "
        f"`{out}/`; do not edit by hand (rerun the command). Engine: the synchronous ideal "
        "engine (`world.engine.run_ideal`). Every strategy and every grid point of a set share "
        "the seed and trial numbers, so comparisons are paired. Engine source fingerprint "
        f"(experiments.runner.ENGINE_MODULES): {', '.join(sorted({s.engine for s in results.values()})) or '—'}."
        + (f" Incomplete sets: {', '.join(incomplete)}." if incomplete else ""),
        *_stale_note(results),
        "",
        "## The answer in brief",
        "",
        *brief,
        "",
        "## The gains map: where LDRT beats APF",
        "",
        "The paper gives no value for alpha or beta (eqs. 8-9: \"positive gain constants\"), and "
        "which strategy observes more depends on them more than on anything else we vary.",
        "",
        *gains_section(results, gain_figures or [], report),
        "",
        "## Best against best, on held-out seeds",
        "",
        *heldout_section(results, held),
        "",
        "### A-CMOMMT at its best (as we read it: Parker's magnitude functions; our weights and actuation; "
        "Parker 2002, not in the paper)",
        "",
        *acmommt_heldout_section(results, sweeps),
        "",
        "## Setup: our defaults, and where they come from",
        "",
        "The paper does not state `sr`/`cr` for Figs. 5-8 nor `alpha`/`beta`. `sr` = 15 m was "
        "chosen from the paper's SN numbers (docs/decisions.md #14), so the SN levels are "
        "circular and counted apart; `cr = 2 sr` as in every Fig. 9 group. The gains are a "
        "choice, not a fit and not derived from anything (#15): the map above shows where they "
        "sit, and the held-out comparison shows each strategy away from them. The search wall "
        "rule is #8 (its effect is below).",
        "",
        *defaults_table(results),
        "",
        "Grids: n, m = 2, 4, ..., 12 (every count the text names is even); Fig. 9's five groups "
        "(sr, cr) = (10, 20), (12.5, 25), (15, 30), (17.5, 35), (20, 40) m. Sweep files: "
        "`experiments/paper/*.toml`, `experiments/sensitivity/*.toml`.",
        "",
        "## The paper's claims against ours, at our default gains",
        "",
        "Verdict rules:",
        "",
        RULES,
        *claims_tables(rows, smoke),
        "## Where the claims hold and where they do not",
        "",
        *(["- Smoke run: the verdicts above test the pipeline, not the paper; no findings."]
          if smoke else findings(results, rows)),
        "",
        "Notes on the paper's own numbers:",
        "",
        *consistency_notes(results),
        "",
        "## Figures",
        "",
        "Lines: our means; bands: 95% CI over trials; stars: numbers stated in the paper's text "
        "(its figures are not available as data).",
        "",
        *figures_section(figures, report),
        "",
        "## The wall rule of the random search",
        "",
        "A robot that senses no target cruises along a heading kept for `search_leg` = 10 s. "
        "When that heading points out of the arena, `stay` keeps it until the next leg (the "
        "robot waits on the boundary, where the dynamics put it); `reflect` (our default, "
        "docs/decisions.md #8) mirrors the component pointing out, as targets are mirrored.",
        "",
        *wall_section(results),
        "",
        "## The readings of the paper, at four gain points",
        "",
        *readings_section(results, point_labels(held)),
        "",
        "## Inferring sr from the SN numbers",
        "",
        *sr_inference(results),
        "",
        *parker_section(results),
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
                 command: str | None = None, smoke: bool = False, sets: set[str] | None = None) -> list[Path]:
    """Draw the figures and write the report from `out` (only the result sets named in ``sets``,
    if given); returns the figures written."""
    results = {name: r for name, r in load_results(Path(out)).items() if sets is None or name in sets}
    written = write_figures(sweeps, results, Path(figures))
    gain_figures = gains_figures(results.get(MAP), Path(figures), heldout_sets(results, sweeps))
    if command is None:
        command = "python launch.py reproduce " + " ".join(sys.argv[2:] if sys.argv[1:2] == ["reproduce"]
                                                           else sys.argv[1:])
    report = Path(report)
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(render(results, written, report, command.strip(), Path(out), sweeps=sweeps,
                             smoke=smoke, gain_figures=gain_figures))
    return written + gain_figures
