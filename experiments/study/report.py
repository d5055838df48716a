"""STUDY.md, assembled from the results (never typed by hand)."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from experiments.report.rules import fmt
from experiments.study import findings as F
from experiments.study.figures import RADIO_VARIANTS, radio_point
from experiments.study.figures import name as strategy_name
from experiments.study.results import Study, point
from experiments.study.sets import GAIN_LABELS, LOSSES, SIZES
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


def loss_table(study: Study, gains: str) -> list[str]:
    strategies = study.strategies("study-loss")
    head = (["p"] + [f"{strategy_name(s)} n={n}" for n in SIZES for s in strategies]
            + [f"LDRT − APF n={n}" for n in SIZES])
    rows = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for p in LOSSES:
        cells = [f"{p:g}"]
        for n in SIZES:
            at = point(n, gains, network__loss=p)
            cells += [_level(study, "study-loss", s, at) for s in strategies]
        cells += [_diff(study, ("study-loss", "ldrt", point(n, gains, network__loss=p)),
                        ("study-loss", "apf", point(n, gains, network__loss=p))) for n in SIZES]
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def radio_table(study: Study) -> list[str]:
    strategies = study.strategies("study-radio", moving=True)
    head = ["radio"] + [f"{strategy_name(s)} n={n} {g}" for g in ("default", "tuned") for n in SIZES
                        for s in strategies]
    rows = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for radio, width, memory, label in RADIO_VARIANTS:
        cells = [label]
        for gains in ("default", "tuned"):
            for n in SIZES:
                cells += [_level(study, "study-radio", s, radio_point(n, gains, radio, width, memory))
                          for s in strategies]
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
    for label, run in (("From an empty results folder", fresh[-1] if fresh else None),
                       ("The last run", runs[-1] if runs else None)):
        if run is None:
            continue
        rows += ["", f"{label} ({run['finished']}): {run['computed']} configurations computed "
                 f"({run['already_done']} already done), {run['sweep_wall_s']:.1f} s wall for the sweeps with "
                 f"--jobs {run['jobs']} ({run['worker_s']:.1f} s summed over the workers), "
                 f"{run['crosscheck_s']:.1f} s for the cross-check, {run['total_s']:.1f} s in all including "
                 f"figures and this report; load average {run['load_before']:.1f} before, "
                 f"{run['load_after']:.1f} after (the 2-core machine is shared with other work)."]
    return rows


def render(study: Study, figures: dict[str, Path], report: Path, command: str, engine: str) -> str:
    """The whole STUDY.md text."""
    loss_lines, _ = F.loss_findings(study)
    latency_lines, _ = F.latency_findings(study)
    lines = [
        "# The network study: loss, latency and stale information, LDRT against APF and the ideal",
        "",
        f"Generated by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')} from the results in "
        f"`{study.out}/`; do not edit by hand (rerun the command). Engine source fingerprint: {engine}.",
        "",
        "## In short",
        "",
        *F.in_short(study),
        "",
        "## Setup",
        "",
        "- **Missions**: the paper's arena (100 x 100 m), `sr` = 15 m, `cr` = 30 m, targets at 2 m/s, "
        "1000 s of 1 s ticks, robots deciding 0.5 s into each tick (docs/decisions.md); n = m = 6 and 12; "
        "LDRT, APF, SN and A-CMOMMT (Parker's weights need the targets other robots report observing, "
        "so its exchange carries more than coordinates: docs/decisions.md, \"A-CMOMMT\"); 100 trials "
        "per point on the ideal engine (world/engine.py), seed 2009.",
        "- **A-CMOMMT has no alpha, beta**: it runs at the default gains only, and the tables and "
        "figures show those runs under both settings; the findings count it once (default gains).",
        f"- **Gains**: {GAIN_LABELS['default']}, and {GAIN_LABELS['tuned']}: on a perfect network LDRT "
        "is ahead of APF there and behind at the defaults, so whether its advantage survives a lossy "
        "network can only be asked there.",
        "- **Pairing**: every network setting and strategy runs on the same seed and trial numbers, so "
        "on the same initial worlds (and the same random numbers wherever the settings share them): "
        "every difference below is paired, trial by trial.",
        "- **Loss**: independent with probability p per request and per response; or bursty, a "
        "Gilbert-Elliott chain per directed link (good: nothing lost; bad: all lost), one step per "
        "tick, started in its stationary state, with mean bad spells of 3 and 20 messages at the same "
        "mean loss.",
        "- **Latency**: each message takes L + U[0, L) s; a response that misses the decision point "
        "is *late* and reaches the robot at the first decision point after it arrives.",
        "- **Memory** (swarm/memory.py): a robot keeps each neighbour's last report (position, "
        "velocity, the tick it was measured) and uses it while at most K ticks old (K = 0: the paper's "
        "exchange); with extrapolation at position + velocity x age; a neighbour counts only while it "
        "is believed within `cr`.",
        "- **Radio**: the disc (all within `cr`, nothing beyond), or soft: each message received with "
        "probability 1 / (1 + exp((d - cr) / w)) for w = 1.5, 3, 6 m.",
        "- **Real network**: wall-clock runs over Zenoh on this machine (see its section).",
        "- Sweep files: `experiments/study/study-*.toml`.",
        "",
        "## Findings",
        "",
        "Rules, fixed before looking at the numbers:",
        "",
        F.RULES,
        "**Loss.**",
        "",
        *loss_lines,
        "",
        "**Bursts.**",
        "",
        *F.burst_findings(study),
        "",
        "**Latency and memory.**",
        "",
        *latency_lines,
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
        "**The real network.**",
        "",
        *wall_findings(study),
        "",
        "## Figures",
        "",
        *_figure(figures, "loss", report, "Observation against independent loss (95% CI bands)"),
        *_figure(figures, "difference", report, "LDRT - APF against loss, paired per trial (95% CI bands)"),
        *_figure(figures, "burst", report, "Bursty against independent loss at equal mean loss"),
        *_figure(figures, "latency6", report, "Latency x memory, n = m = 6"),
        *_figure(figures, "latency12", report, "Latency x memory, n = m = 12"),
        *_figure(figures, "radio", report, "Disc against soft-edged radio (95% CIs)"),
        *_figure(figures, "density", report, "LDRT's inputs against loss: neighbours, c_R, c_T"),
        "## Tables",
        "",
        f"**Observation (%) against independent loss, {GAIN_LABELS['default']}**",
        "",
        *loss_table(study, "default"),
        "",
        f"**Observation (%) against independent loss, {GAIN_LABELS['tuned']}**",
        "",
        *loss_table(study, "tuned"),
        "",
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


def write_study_report(study: Study, figures: dict[str, Path], report: Path, command: str, engine: str) -> None:
    """Write STUDY.md."""
    report = Path(report)
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(render(study, figures, report, command, engine))
