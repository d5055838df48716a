"""STUDY.md, assembled from the results (never typed by hand)."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from experiments.report.rules import fmt
from experiments.study import findings as F
from experiments.study.figures import name as strategy_name
from experiments.study.results import Study, point
from experiments.study.sets import LOSSES, MAP_LOSSES, SIZES
from experiments.study.wall_section import wall_findings, wall_section

COMPUTE_FILE = "study-compute.json"


def _level(study: Study, set_name: str, strategy: str, at: dict) -> str:
    mean, half = study.level(set_name, strategy, at)
    return "—" if math.isnan(mean) else fmt(mean, half)


def _diff(study: Study, a, b) -> str:
    mean, half = study.difference(a, b)
    return "—" if math.isnan(mean) else f"{mean:+.1f} ± {half:.1f}"


def _figure(figures: dict[str, Path], name: str, report: Path, caption: str) -> list[str]:
    if name not in figures:
        return [f"*({caption}: not drawn, its results are missing.)*", ""]
    rel = os.path.relpath(figures[name], report.parent)
    return [f"![{caption}]({rel})", "", f"*{caption}*", ""]


def loss_table(study: Study) -> list[str]:
    """Observation against loss, each strategy at its tuned gains (and the untuned runs)."""
    columns = [(name, x) for name in ("study-loss", "study-loss-untuned") for x in study.strategies(name)]
    head = (["p"] + [f"{strategy_name(x)}{' default ranges' if name.endswith('untuned') and x == 'acmommt' else ''} "
                     f"n={n}" for n in SIZES for name, x in columns] + [f"LDRT − APF n={n}" for n in SIZES])
    rows = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for p in LOSSES:
        cells = [f"{p:g}"]
        for n in SIZES:
            cells += [_level(study, name, x, point(n, network__loss=p)) for name, x in columns]
        cells += [_diff(study, ("study-loss", "ldrt", point(n, network__loss=p)),
                        ("study-loss", "apf", point(n, network__loss=p))) for n in SIZES]
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def lossmap_table(study: Study, n: int) -> list[str]:
    """LDRT - APF (paired) at every cell of the loss map and every loss."""
    head = ["(alpha, beta)"] + [f"p = {p:g}" for p in MAP_LOSSES]
    rows = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for cell in F.map_cells(study):
        rows.append("| " + " | ".join([F._cell(cell)] + [
            _diff(study, ("study-lossmap", "ldrt", F._map_at(n, cell, p)),
                  ("study-lossmap", "apf", F._map_at(n, cell, p))) for p in MAP_LOSSES]) + " |")
    return rows


def radio_table(study: Study) -> list[str]:
    strategies = study.strategies("study-radio", moving=True)
    head = ["radio"] + [f"{strategy_name(s)} n={n}" for n in SIZES for s in strategies]
    rows = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for radio, width, memory, label in F.RADIO_VARIANTS:
        cells = [label]
        for n in SIZES:
            cells += [_level(study, "study-radio", s, F.radio_point(n, radio, width, memory)) for s in strategies]
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def crosscheck_table(study: Study) -> list[str]:
    c = study.crosscheck
    if not c:
        return ["*(not run)*"]
    rows = ["| point | trials x ticks | trajectories | observation series | coverage series | message counters "
            "| invalid messages | networked run (s) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p in c["points"]:
        ch = p["checks"]
        rows.append(f"| {p['label']} | {p['trials']} x {p['ticks'] // p['trials']} | "
                    + " | ".join("equal" if ch[k] else "**DIFFERENT**"
                                 for k in ("trajectories", "observation", "coverage", "messages"))
                    + f" | {p['invalid']} | {p['networked_s']:.1f} |")
    equal = sum(p["equal"] for p in c["points"])
    rows += ["", f"{equal} of {len(c['points'])} points equal bit for bit (engine and runtime sources "
             f"{c['engine']}); "
             f"{c['seconds']:.1f} s in all."]
    return rows


def compute_section(study: Study, out: Path) -> list[str]:
    rows = ["| set | configurations | worker seconds (configurations shared between sets counted once) |",
            "| --- | --- | --- |"]
    for name, s in sorted(study.sets.items()):
        rows.append(f"| {name} | {len(s.configs)} of {s.total} | {sum(c.seconds for c in s.configs):.1f} |")
    path = Path(out) / COMPUTE_FILE
    runs = json.loads(path.read_text()).get("runs", []) if path.exists() else []
    fresh = [r for r in runs if r["already_done"] == 0 and r["computed"] > 0]
    shown = [("From an empty results folder", fresh[-1] if fresh else None)]
    if runs and (not fresh or runs[-1] is not fresh[-1]):
        shown.append(("The last run", runs[-1]))  # not the same run printed twice
    for label, run in shown:
        if run is None:
            continue
        rows += ["", f"{label} ({run['finished']}): {run['computed']} configurations computed "
                 f"({run['already_done']} already done), {run['sweep_wall_s']:.1f} s wall for the sweeps with "
                 f"--jobs {run['jobs']} ({run['worker_s']:.1f} s summed over the workers), "
                 f"{run['crosscheck_s']:.1f} s for the cross-check, {run['total_s']:.1f} s in all including "
                 f"figures and this report; load average {run['load_before']:.1f} before, "
                 f"{run['load_after']:.1f} after (the 2-core machine is shared with other work)."]
    return rows


def _choice_line(study: Study) -> str:
    """Which cells and ranges the protocol chose for the sets at tuned gains."""
    parts = []
    for n in SIZES[:1]:
        at = point(n, network__loss=0.0)
        for x in study.strategies("study-loss"):
            parts.append(f"{strategy_name(x)} {study.gains('study-loss', x, at)}")
    return ", ".join(parts) or "not chosen yet (no results)"


def render(study: Study, figures: dict[str, Path], report: Path, command: str, engine: str,
           smoke: bool = False) -> str:
    """The whole STUDY.md text (``smoke``: a 5-trial smoke run, said in the title and first line)."""
    title = "# The network study: loss, latency and stale information, LDRT against APF and the ideal"
    if smoke:
        title += " (SMOKE RUN, 5 trials: no finding)"
    lines = [
        title,
        "",
        f"Generated by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')} from the results in "
        f"`{study.out}/`; do not edit by hand (rerun the command). Engine source fingerprint: {engine}.",
        "",
        "## In short",
        "",
        *F.in_short(study, smoke=smoke),
        "",
        "## Setup",
        "",
        "- **Missions**: the paper's arena (100 x 100 m), `sr` = 15 m, `cr` = 30 m, targets at 2 m/s, "
        "1000 s of 1 s ticks, robots deciding 0.5 s into each tick (docs/decisions.md); n = m = 6 and 12; "
        "LDRT, APF, SN and A-CMOMMT as we read it (Parker's magnitude functions; our weights and actuation: "
        "its weights need the targets other robots report observing, so its exchange carries more than "
        "coordinates, docs/decisions.md, \"A-CMOMMT\"), on the ideal engine (world/engine.py).",
        "- **Gains, chosen and judged apart**: the loss map runs LDRT and APF at 20 cells of the gains map "
        "(alpha 0.05-1 x beta 0.1-2: both strategies' best cells of the gains map, the default gains, the "
        "paper-levels cell and the band across the sign boundary) under loss, 30 trials on seed 2009. The "
        "[tune] protocol (experiments/tuning.py) chooses on it: per loss level for best against best "
        "(`per`), on its perfect network for every other set (`where`); A-CMOMMT's ranges (dr1, dr2) are "
        "chosen the same way on its own map (experiments/sensitivity/acmommt-map.toml, the choice "
        "REPRODUCTION.md reports). Every set at tuned gains runs on seed 2010, 100 trials. Chosen: "
        f"{_choice_line(study)}. A-CMOMMT at its default ranges (15, 30) is only a labelled sensitivity.",
        "- **Pairing**: within a seed every network setting and strategy runs on the same trial numbers, "
        "so on the same initial worlds: every difference below is paired, trial by trial.",
        "- **Loss**: independent with probability p per request and per response; or bursty, a "
        "Gilbert-Elliott chain per directed link (good: nothing lost; bad: all lost), one step per "
        "tick, started in its stationary state, with mean bad spells of 3 and 20 messages.",
        "- **Latency**: each message takes L + 0.1 s x Exp(1) (`network.delay_model = \"exponential\"`, "
        "`network.jitter = 0.1`, so `launch.py --latency L --jitter 0.1 --delay-model exponential`): a shifted "
        "exponential whose spread is the same at every L (median extra delay 0.07 s); L = 0 is the perfect "
        "network (no jitter). The grid is dense at 0-0.25 s, where the round trip 2 L + two jitters crosses "
        "the decision point, then 0.5, 1, 2 s (the grid of before, L + U[0, L), is not run: its spread grew with "
        "L, L = 0.1 was the perfect network again and no point had partial delivery); a response that "
        "misses the decision point is *late* and reaches the robot at the first decision point after it "
        "arrives, where memory K uses it if it is at most K ticks old (older: *too old*, never used).",
        "- **Memory** (swarm/memory.py): a robot keeps each neighbour's last report (position, "
        "velocity, the tick it was measured) and uses it while at most K ticks old (K = 0: the paper's "
        "exchange); +x: extrapolated at position + velocity x age; a neighbour counts only while it "
        "is believed within `cr`.",
        "- **Radio**: the disc (all within `cr`, nothing beyond), or soft: each message received with "
        "probability 1 / (1 + exp((d - cr) / w)) for w = 1.5, 3, 6 m; compared with the disc at the same memory.",
        "- Sweep files: `experiments/study/study-*.toml` (and the A-CMOMMT map they are tuned on).",
        "",
        "## Findings",
        "",
        "Rules, fixed before looking at the numbers:",
        "",
        F.RULES,
        "**Loss over a band of the gains map** (seed 2009, the tuning source).",
        "",
        *F.lossmap_findings(study)[0],
        "",
        "**Best against best at every loss level** (held-out seed 2010).",
        "",
        *F.lossbest_findings(study)[0],
        "",
        "**Loss at each strategy's tuned gains** (held-out seed 2010).",
        "",
        *F.loss_findings(study)[0],
        *([f"- A-CMOMMT as we read it: {'; '.join(F.acmommt_lines(study))}."] if F.acmommt_lines(study) else []),
        "",
        "**Bursts.**",
        "",
        *F.burst_findings(study),
        "",
        "**Latency and memory.**",
        "",
        *F.latency_findings(study)[0],
        "",
        "**Radio.**",
        "",
        *F.radio_findings(study),
        "",
        "**LDRT's density estimates under loss** (per robot-tick; \"perfect\": the value the robot "
        "would compute knowing every robot in range, at the same state).",
        "",
        *F.density_findings(study),
        "",
        "**Checks.**",
        "",
        *F.check_findings(study),
        "",
        "**Counted once.**",
        "",
        *F.duplicate_lines(study),
        "",
        "**The real network.**",
        "",
        *wall_findings(study),
        "",
        "## Figures",
        "",
        *_figure(figures, "lossmap", report, "The loss map: LDRT - APF on the perfect network and where the lead ends"),
        *_figure(figures, "lossbest", report, "Best against best at every loss level (held-out seed, 95% CI bands)"),
        *_figure(figures, "loss", report, "Observation against independent loss at the tuned gains (95% CI bands)"),
        *_figure(figures, "burst", report, "Bursty - independent at the same loss per link and tick (95% CI bands)"),
        *_figure(figures, "latency6", report, "Latency x memory, n = m = 6, with the delivery shares"),
        *_figure(figures, "latency12", report, "Latency x memory, n = m = 12, with the delivery shares"),
        *_figure(figures, "radio", report, "Disc against soft-edged radio at the same memory (95% CIs)"),
        *_figure(figures, "density", report, "LDRT's inputs against loss: neighbours, c_R, c_T"),
        "## Tables",
        "",
        "**Observation (%) against independent loss, each strategy at its tuned gains (seed 2010)**",
        "",
        *loss_table(study),
        "",
        *[line for n in SIZES for line in (f"**LDRT − APF (pp, paired) on the loss map, n = m = {n} (seed 2009, "
                                           "30 trials)**", "", *lossmap_table(study, n), "")],
        "**Observation (%) by radio**",
        "",
        *radio_table(study),
        "",
        *wall_section(study, figures, report),
        "## Cross-check: networked virtual clock against the ideal engine",
        "",
        "Sampled points run on the networked engine (a broker and agent nodes over real Zenoh "
        "sessions, in one process, virtual clock) and on the ideal engine, compared bit for bit.",
        "",
        *crosscheck_table(study),
        "",
        "## Compute",
        "",
        *compute_section(study, study.out),
        "",
    ]
    return "\n".join(lines)


def write_study_report(study: Study, figures: dict[str, Path], report: Path, command: str, engine: str,
                       smoke: bool = False) -> None:
    """Write STUDY.md."""
    report = Path(report)
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(render(study, figures, report, command, engine, smoke=smoke))
