"""STUDY.md's real-network parts: the bullets for "In short", the findings and the whole
section (tables, figure), from the stored wall-clock runs (wall.py) and the predictions the
ideal engine makes of them (wall_predict.py, recomputed when the engine changes)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from experiments.study import wall_analysis as A
from experiments.study.wall import REPEATS, SEED
from experiments.study.wall_predict import CORRELATED, INDEPENDENT, MODELS, has_correlated_model
from metrics.stats import DIFFERENT, EQUIVALENT, INCONCLUSIVE, mean_ci95

COMPUTE_FILE = "study-wall-compute.json"  # one record per `launch.py study --wall` (pipeline.py)
STUDY_MARGIN = 2.0  # pp, the margin of the study's other equivalence claims
# The real network's rules, for the study's list of rules (findings.RULES).
WALL_RULE = f"""\
- **Real network**: it *keeps the protocol* at a time scale while fewer than 1 % of responses
  are late and fewer than 1 % of commands missing (per repeat). The measured model is
  calibrated on one run of each (n, layout, time scale) and *predicts* the others (other seeds,
  later): its error real - model over their trials is judged at +-{A.MARGIN:g} pp (equivalent,
  different, inconclusive). Counted only where real - perfect network is significant and the
  predicted run lost < {100 * A.SATURATED:.0f} % of its commands (saturated runs apart).
"""
NOT_RUN = "not run yet: `launch.py study --wall`"
MODEL_LABELS = {INDEPENDENT: "independent model (one delay draw per message)",
                CORRELATED: "correlated model (one delay draw per agent process and tick)"}


def _d(mean: float, half: float) -> str:
    if math.isnan(mean):
        return "—"
    return f"{mean:+.1f} pp" if math.isnan(half) else f"{mean:+.1f} ± {half:.1f} pp"


def _scales(values) -> str:
    return ", ".join(f"x{v}" for v in values)


def _join(parts: list[str]) -> str:
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _combo(n: int, layout: str) -> str:
    return f"n = m = {n}, {layout}"


def _break_lines(study) -> tuple[list[str], int, int]:
    """Per (n, layout): the break scale of each repeat, and whether it is the same in all;
    with the count of stable combinations and of combinations."""
    found = A.breaks(study)
    lines, stable = [], 0
    combos = sorted({(b.robots, b.layout) for b in found})
    for n, layout in combos:
        mine = [b for b in found if (b.robots, b.layout) == (n, layout)]
        labels = [A.break_label(b) for b in mine]
        same = len(mine) > 1 and len(set(labels)) == 1
        stable += same
        again = [f"repeat {b.repeat} keeps it again at {_scales(b.kept_above)}" for b in mine if b.kept_above]
        per = "; ".join(f"repeat {b.repeat} (seed {b.seed}): {label}" for b, label in zip(mine, labels, strict=True))
        verdict = ("one repeat only: stability not tested" if len(mine) == 1
                   else "stable" if same else "NOT stable")
        lines.append(f"- {_combo(n, layout)}: first breaks the protocol at {per}: {verdict}"
                     + (f" ({'; '.join(again)})" if again else "") + ".")
    return lines, stable, len(combos)


def _model_sentence(kind: str, s: A.Summary) -> str:
    v = s.verdicts
    return (f"the {MODEL_LABELS[kind]} is equivalent to the real runs within ±{A.MARGIN:g} pp in "
            f"{v[EQUIVALENT]}, different in {v[DIFFERENT]} and inconclusive in {v[INCONCLUSIVE]}; its error "
            f"averages {s.mean_abs_error:.1f} pp in size, and real - model over their trials is "
            f"{_d(s.pooled.mean, s.pooled.half95)} ({s.pooled.verdict} at ±{A.MARGIN:g} pp)")


def _better(cells: list[A.Cell], summaries: dict[str, A.Summary]) -> str:
    """Which model predicts better over the discriminating cells (smaller mean |error|)."""
    if len(summaries) < 2:
        return ("The correlated model is not in this engine (NetworkModel.delay_groups): only the independent "
                "one is tested.")
    judged = [c for c in cells if c.discriminating and all(k in c.model for k in MODELS)]
    closer = sum(abs(c.error(CORRELATED).mean) < abs(c.error(INDEPENDENT).mean) for c in judged)
    ind, cor = summaries[INDEPENDENT].mean_abs_error, summaries[CORRELATED].mean_abs_error
    best = CORRELATED if cor < ind else INDEPENDENT
    return (f"The {best} model predicts better: mean error size {min(ind, cor):.1f} against "
            f"{max(ind, cor):.1f} pp; the correlated one is closer in {closer} of {len(judged)} cells.")


def _trials_sentence(cells: list[A.Cell]) -> str | None:
    judged = [c for c in cells if c.discriminating and INDEPENDENT in c.model]
    if not judged:
        return None
    narrower = sum(bool(c.narrower(INDEPENDENT)) for c in judged)
    needed = [c.needed(INDEPENDENT) for c in judged]
    known = sorted(n for n in needed if n is not None)
    spread = (f"; at the spread measured that takes {known[0]} to {known[-1]} trials per cell (median "
              f"{int(np.median(known))}; the cells have {_join(sorted({str(c.trials) for c in judged}, key=int))})"
              if known else "")
    at_margin = []
    for margin in sorted({A.MARGIN, STUDY_MARGIN}):
        need = sorted(n for n in (A.trials_for_margin(c.real - c.model[INDEPENDENT], margin) for c in judged)
                      if n is not None)
        if need:
            at_margin.append(f"at ±{margin:g} pp after {need[0]} to {need[-1]} (median {int(np.median(need))})")
    judged_at = (f". A zero error with this spread would be judged equivalent {' and '.join(at_margin)} trials"
                 if at_margin else "")
    return (f"- **Trials.** The independent model's 95 % CI of real - model is narrower than the effect it "
            f"explains (real - perfect network) in {narrower} of {len(judged)} cells{spread}{judged_at}.")


def wall_findings(study) -> list[str]:
    """The real network's finding bullets (STUDY.md, Findings)."""
    if not A.wall_runs(study):
        return [f"- {NOT_RUN}."]
    lines, _, _ = _break_lines(study)
    lines = [line.replace("- ", "- **Protocol**, ", 1) for line in lines]
    cells = A.cells(study)
    summaries = A.summaries(cells)
    judged = [c for c in cells if c.discriminating]
    quiet = [c for c in cells if c.counted and not c.discriminating]
    if summaries:
        parts = [_model_sentence(k, s) for k, s in summaries.items()]
        lines.append(f"- **Out-of-sample prediction.** Of the {len(judged)} (n, layout, scale) cells where the real "
                     f"network differs significantly from the perfect one (prediction runs with >= 90 % of commands "
                     f"missing left out), " + "; ".join(parts) + ". " + _better(cells, summaries))
    elif cells:
        lines.append("- **Out-of-sample prediction.** No cell where the real network differs significantly from the "
                     "perfect one outside saturation: nothing to predict.")
    if quiet:
        lines.append(f"- In {len(quiet)} cells real - perfect network is not significant ("
                     + ", ".join(f"n{c.robots} {c.layout} x{c.scale}" for c in quiet)
                     + "): there the test cannot tell a model from the perfect network, and they are not counted.")
    trials = _trials_sentence(cells)
    if trials:
        lines.append(trials)
    left_out = [r for c in cells for r in c.left_out]
    if left_out:
        lines.append(f"- **Saturated**: {len(left_out)} prediction runs with >= {100 * A.SATURATED:.0f} % of commands "
                     f"missing, left out of the counts: " + ", ".join(
                         f"{r['name']} ({100 * r['missing_commands']:.1f} %)" for r in left_out) + ".")
    runs = A.wall_runs(study)
    loads = [x for r in runs for x in (r["load_before"], r["load_after"])]
    lines.append(f"- **Load**: the 1-min load average was {min(loads):.1f} to {max(loads):.1f} over the "
                 f"{len(runs)} runs (2 cores, shared): the break scales and the real observations are those of "
                 "that load.")
    return lines


def wall_in_short(study) -> list[str]:
    """The real network's bullet for STUDY.md's "In short" ([] before any run)."""
    if not A.wall_runs(study):
        return []
    found = A.breaks(study)
    per = []
    for n, layout in sorted({(b.robots, b.layout) for b in found}):
        labels = [A.break_label(b) for b in found if (b.robots, b.layout) == (n, layout)]
        per.append(f"{'/'.join(labels)} (n = {n}, {layout})")
    _, stable, combos = _break_lines(study)
    repeated = len({b.repeat for b in found}) > 1
    line = ("- **Real network.** The wall clock first breaks the protocol (>= 1 % late responses or missing "
            f"commands) at time scale {'; '.join(per)}, "
            + (f"over repeats on seeds {_seeds(study)}: the same in every repeat for {stable} of {combos}."
               if repeated else f"one repeat (seed {_seeds(study)}): its stability is not tested."))
    summaries = A.summaries(A.cells(study))
    if summaries:
        parts = [f"the {kind} model is equivalent (±{A.MARGIN:g} pp) in {s.verdicts[EQUIVALENT]} of {s.cells}, "
                 f"different in {s.verdicts[DIFFERENT]}, real - model {_d(s.pooled.mean, s.pooled.half95)} "
                 f"over their trials, mean error size {s.mean_abs_error:.1f} pp" for kind, s in summaries.items()]
        line += (" Calibrated on one run and predicting other seeds' runs (saturated runs left out), where the "
                 "real network differs from the perfect one " + "; ".join(parts) + ".")
    return [line]


def _seeds(study) -> str:
    seeds = sorted({r["seed"] for r in A.wall_runs(study)})
    return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])


def _figure(figures: dict[str, Path], report: Path) -> list[str]:
    caption = ("The real network per time scale: late responses and missing commands per repeat (left), and "
               "real - perfect network and real - model over the prediction runs, 95 % CIs (right)")
    if "wall" not in figures:
        return [f"*({caption}: not drawn, its results are missing.)*", ""]
    rel = os.path.relpath(figures["wall"], Path(report).parent)
    return [f"![{caption}]({rel})", "", f"*{caption}*", ""]


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _head(cells: list[str]) -> list[str]:
    return [_row(cells), "|" + " --- |" * len(cells)]


def break_table(study) -> list[str]:
    """Per (n, layout, repeat): what each scale gave (late responses / missing commands)."""
    runs = A.wall_runs(study)
    scales = sorted({r["scale"] for r in runs})
    rows = _head(["n", "layout", "repeat (seed, role)", *[f"x{s}" for s in scales], "first breaks at"])
    for b in A.breaks(study):
        at = (b.robots, b.layout, b.repeat)
        mine = {r["scale"]: r for r in runs if (r["robots"], r["layout"], r["repeat"]) == at}
        role = next(iter(mine.values()))["role"]
        rows.append(_row([str(b.robots), b.layout, f"{b.repeat} ({b.seed}, {role})", *[
            "—" if s not in mine else f"{100 * mine[s]['late_responses']:.1f} / {100 * mine[s]['missing_commands']:.1f}"
            + ("" if A.keeps_protocol(mine[s]) else " ✗") for s in scales], A.break_label(b)]))
    return rows


def prediction_table(study) -> list[str]:
    """Per cell: calibration, prediction trials, effect, each model's error and verdict."""
    kinds = [k for k in MODELS if k == INDEPENDENT or has_correlated_model()]
    head = ["n", "layout", "time scale", "calibration: missing commands, answer p50 / p99 ms",
            "prediction trials (runs)", "real − perfect network"]
    for kind in kinds:
        head += [f"real − {kind} model", "verdict", "CI < effect", "trials for CI < effect"]
    rows = _head(head)
    for c in A.cells(study):
        if not c.counted:
            continue
        cal = c.calibration
        cal_text = "—" if cal is None else f"{100 * cal['missing_commands']:.1f} %, " + (
            "—" if cal.get("delay_p50_ms") is None else f"{cal['delay_p50_ms']:.2f} / {cal['delay_p99_ms']:.2f}")
        cells = [str(c.robots), c.layout, f"x{c.scale}", cal_text, f"{c.trials} ({len(c.counted)})", _d(*c.effect)]
        for kind in kinds:
            e = c.error(kind)
            if e is None:
                cells += ["—"] * 4
                continue
            needed = c.needed(kind)
            narrower = c.narrower(kind)
            cells += [_d(e.mean, e.half95), e.verdict if c.discriminating else f"({e.verdict}; not counted)",
                      "—" if narrower is None else ("yes" if narrower else "no"),
                      "—" if needed is None else str(needed)]
        rows.append(_row(cells))
    return rows


def saturated_table(study) -> list[str]:
    """The prediction runs left out as saturated, with what the models said of them."""
    left_out = [r for c in A.cells(study) for r in c.left_out]
    if not left_out:
        return ["*(none: no prediction run lost >= 90 % of its commands)*"]
    kinds = [k for k in MODELS if k == INDEPENDENT or has_correlated_model()]
    rows = _head(["run", "missing commands", "trials", "real − perfect network", *[f"real − {k} model" for k in kinds]])
    for r in left_out:
        d = A.run_differences(study, r)
        rows.append(_row([r["name"], f"{100 * r['missing_commands']:.1f} %", str(r["trials"]),
                          _d(*d.get("virtual", (math.nan, math.nan))),
                          *[_d(*d.get(k, (math.nan, math.nan))) for k in kinds]]))
    return rows


def runs_table(study) -> list[str]:
    """Every stored wall-clock run: what it measured and the load around it."""
    head = ["run", "role", "seed", "trials x s", "wall s", "load before → after", "answers measured",
            "answer p50 / p99 (ms)", "late responses", "missing commands", "warm-up trial: missing commands",
            "failures", "observation real"]
    rows = _head(head)
    for r in sorted(A.wall_runs(study), key=lambda r: (r["robots"], r["layout"], r["scale"], r["repeat"])):
        p50, p99 = r.get("delay_p50_ms"), r.get("delay_p99_ms")
        mean, half = mean_ci95(r["observation_real"])
        rows.append(_row([
            r["name"], r["role"], str(r["seed"]), f"{r['trials']} x {r['duration']:g}", f"{r['wall_s']:.1f}",
            f"{r['load_before']:.1f} → {r['load_after']:.1f}", str(r["delay_samples"]),
            "—" if p50 is None else f"{p50:.2f} / {p99:.2f}", f"{100 * r['late_responses']:.2f} %",
            f"{100 * r['missing_commands']:.2f} %", str(r.get("warm_up_missing_commands", "—")), str(r["failures"]),
            f"{mean:.1f}" if math.isnan(half) else f"{mean:.1f} ± {half:.1f}"]))
    return rows


def compute_lines(study) -> list[str]:
    """The section's own cost: the last `launch.py study --wall` and the last from nothing."""
    path = Path(study.out) / COMPUTE_FILE
    records: list[dict[str, Any]] = json.loads(path.read_text()).get("runs", []) if path.exists() else []
    runs = A.wall_runs(study)
    lines = []
    if runs:
        total = sum(r["wall_s"] for r in runs)
        lines.append(f"The {len(runs)} stored runs took {total:.0f} s of wall time ({total / 60:.1f} min) in all.")
    fresh = [r for r in records if r.get("already_done") == 0 and r.get("computed", 0) > 0]
    shown = [("From nothing", fresh[-1])] if fresh else []
    if records and (not fresh or records[-1] is not fresh[-1]):
        shown.append(("The last run", records[-1]))
    for label, rec in shown:
        lines.append(f"{label} (`{rec['command']}`, {rec['finished']}): {rec['computed']} runs computed "
                     f"({rec['already_done']} already done), {rec['missions_s']:.0f} s of wall-clock missions, "
                     f"{rec['predictions_s']:.1f} s for the predictions, {rec['total_s']:.0f} s "
                     f"({rec['total_s'] / 60:.1f} min) in all with the report; load average {rec['load_before']:.1f} "
                     f"before, {rec['load_after']:.1f} after.")
    return lines


def _intro(study) -> str:
    runs = A.wall_runs(study)
    cal = sorted({r["seed"] for r in runs if r["role"] == "calibration"}) or [SEED]
    pred = sorted({r["seed"] for r in runs if r["role"] == "prediction"}) or [SEED + k for k in range(1, REPEATS)]
    repeats = len({r["repeat"] for r in runs}) or REPEATS
    return (
        "Each run is `launch.py`'s networked engine with the wall clock (`--clock wall --time-scale X`): a broker "
        "process and agent processes (one per robot, or one for all) on loopback over real Zenoh, real timers, "
        "real message delays (not deterministic), LDRT at the default gains, every run after a warm-up trial "
        "that no number here includes (its first tick also pays the agent processes' start-up; its missing "
        f"commands have their own column). Every (n, layout, time scale) runs {repeats} "
        f"{'time' if repeats == 1 else 'times'}, one pass over all of them after the other: repeat 0 "
        f"(seed {_join([str(x) for x in cal])}) is the *calibration* run, the "
        f"others (seeds {_join([str(x) for x in pred])}, later, on other worlds) are *prediction* runs. The "
        "*measured model* of a cell is made from its calibration run alone: each message delayed by a draw from "
        "the calibration's answer times at the broker (Sensing to Requests, RequestDelivery to Responses; wall "
        "seconds x time scale = simulated seconds) and each command lost with the calibration's share of missing "
        "commands; the ideal engine then plays the prediction runs' own seeds and trials on it, and on the "
        "perfect network (= the virtual clock, bit for bit: cross-check below). The *independent* model draws "
        "each message's delay on its own; the *correlated* one draws once per agent process and tick, shared by "
        "the robots of that process (a slow process delays all of them at once). A run's own measurements never "
        "enter its prediction. A cell *counts* when real - perfect network is significant over its prediction "
        "trials (otherwise the perfect network predicts it too) and its prediction runs lost "
        f"< {100 * A.SATURATED:.0f} % of their commands (a *saturated* run, robots standing still, is predicted "
        "by any model that loses its commands: those are reported apart). A model's error real - model is "
        f"judged at ±{A.MARGIN:g} pp (metrics.stats.equivalence: *equivalent* when the 90 % CI lies inside the "
        "margin, *different* when the 95 % CI excludes 0, else *inconclusive*; the *Trials* finding says what "
        "the study's ±2 pp would take). The runs share the 2-core machine with other work: each records the "
        "1-min load average before and after it; the real numbers, unlike every other number here, change from "
        "run to run. The predictions are recomputed from the stored measurements whenever the engine changes "
        "(`OUT/study-wall-predictions.json`)."
    )


def wall_section(study, figures: dict[str, Path], report: Path) -> list[str]:
    """The whole "real network" section of STUDY.md: heading, method, tables, figure, cost."""
    lines = ["## The real network beside the model", "", _intro(study), ""]
    if not A.wall_runs(study):
        return lines + [f"*({NOT_RUN})*", ""]
    old = len(study.wall) - len(A.wall_runs(study))
    if old:
        lines += [f"*({old} runs of an older format in `study-wall/` are left out: they have no calibration "
                  "split.)*", ""]
    lines += ["**The protocol per repeat** (late responses / missing commands, %, after the warm-up trial; "
              "✗: >= 1 % of either, the protocol broken; whether the break is stable: Findings)", "",
              *break_table(study), "",
              "**Out-of-sample predictions** (per cell: its prediction runs' trials pooled, each paired with the "
              "same trial on the ideal engine; *trials for CI < effect*: how many trials with this spread the error's "
              "95 % CI needs to be narrower than real - perfect network)", "", *prediction_table(study), "",
              f"**Saturated prediction runs** (>= {100 * A.SATURATED:.0f} % of commands missing; not counted)", "",
              *saturated_table(study), "", *_figure(figures, report),
              "**Every wall-clock run**", "", *runs_table(study), "", *compute_lines(study), ""]
    return lines
