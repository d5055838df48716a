"""Bursty against independent loss at the same loss per link and tick."""

from __future__ import annotations

import math

import numpy as np

from experiments.plots import strategy_label
from experiments.study.findings.rules import WORDS
from experiments.study.findings.text import _counts
from experiments.study.results import BURSTS, MARGIN, Study, burst_point, point
from experiments.study.sets import BURST_LOSSES, LOSSES, SIZES
from metrics.stats import Equivalence, equivalence


def burst_curve(study: Study, strategy: str, n: int, burst: int) -> list[tuple[float, float, Equivalence]]:
    """(nominal mean loss, measured loss per link and tick, bursty - independent at that measured
    loss) for each burst point; the independent curve (study-loss, same seed and gains)
    interpolated trial by trial at the measured loss."""
    xs, rows = [], []
    for p in LOSSES:
        values = study.observation("study-loss", strategy, point(n, network__loss=p))
        if values is None:
            return []
        xs.append(p if p in (0.0, 1.0) else study.measured_loss("study-loss", strategy, point(n, network__loss=p)))
        rows.append(values)
    xs, rows = np.asarray(xs), np.vstack(rows)  # rows: (loss, trial)
    order = np.argsort(xs)
    xs, rows = xs[order], rows[order]
    out = []
    for p in BURST_LOSSES:
        at = {**point(n), **burst_point(p, burst)}
        bursty = study.observation("study-burst", strategy, at)
        measured = study.measured_loss("study-burst", strategy, at)
        if bursty is None or math.isnan(measured):
            continue
        independent = np.array([np.interp(measured, xs, rows[:, k]) for k in range(rows.shape[1])])
        out.append((p, measured, equivalence(bursty - independent, MARGIN)))
    return out


def burst_findings(study: Study) -> list[str]:
    """Bursty against independent loss at the same loss per link and tick."""
    lines = []
    for burst in BURSTS:
        parts, verdicts, excess = [], [], []
        for n in SIZES:
            for strategy in study.strategies("study-burst", moving=True):
                curve = burst_curve(study, strategy, n, burst)
                if not curve:
                    continue
                verdicts += [e.verdict for _, _, e in curve]
                excess += [m - p for p, m, _ in curve]
                parts.append(f"{strategy_label(strategy)} n={n}: " + ", ".join(
                    f"{p:g} (measured {m:.3f}) {e.mean:+.1f} ± {e.half95:.1f} {WORDS[e.verdict]}" for p, m, e in curve))
        if parts:
            lines.append(
                f"- Bursts of {burst} messages, bursty - independent at the same loss per link and tick "
                f"(nominal mean loss, the loss the run measured, the paired difference; {_counts(verdicts)}; "
                f"measured - nominal {min(excess):+.3f} to {max(excess):+.3f}): " + "; ".join(parts) + ".")
    return lines
