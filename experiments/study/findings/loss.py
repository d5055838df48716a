"""Loss at each strategy's tuned gains (seed 2010): the loss tolerance of each strategy, and
A-CMOMMT at its tuned ranges against LDRT."""

from __future__ import annotations

from typing import Any

from experiments.plots import strategy_label
from experiments.study.findings.text import _counts, _d
from experiments.study.results import MARGIN, Study, point
from experiments.study.sets import LOSSES, SIZES
from metrics.stats import DIFFERENT, EQUIVALENT


def tolerance(study: Study, set_name: str, strategy: str, n: int) -> dict[str, Any]:
    """Tolerance (equivalence at every p' <= p), the first p where loss is different, where it
    helps, the verdicts, and what total loss costs."""
    base = (set_name, strategy, point(n, network__loss=0.0))
    verdicts, tolerated, first_different, helps = [], 0.0, None, []
    ok = True
    for p in LOSSES[1:]:
        e = study.equivalent((set_name, strategy, point(n, network__loss=p)), base)
        if e is None:
            continue
        verdicts.append(e.verdict)
        if ok and e.verdict == EQUIVALENT:
            tolerated = p
        else:
            ok = False
        if e.verdict == DIFFERENT and first_different is None:
            first_different = p
        if e.mean - e.half95 > 0:
            helps.append(f"p = {p:g} ({e.mean:+.1f} ± {e.half95:.1f})")
    total = study.difference((set_name, strategy, point(n, network__loss=1.0)), base)
    return {"tolerated": tolerated, "first_different": first_different, "helps": helps,
            "verdicts": verdicts, "total": total}


def loss_findings(study: Study) -> tuple[list[str], dict[int, dict[str, Any]]]:
    """Loss tolerance at each strategy's tuned gains (and A-CMOMMT's default ranges, labelled)."""
    lines, summary = [], {}
    for n in SIZES:
        parts, summary[n] = [], {}
        for set_name, strategy, label in (("study-loss", "ldrt", None), ("study-loss", "apf", None),
                                          ("study-loss", "acmommt", None),
                                          ("study-loss-untuned", "acmommt", "default ranges (15, 30), sensitivity")):
            at = point(n, network__loss=0.0)
            if study.config(set_name, strategy, at) is None:
                continue
            t = tolerance(study, set_name, strategy, n)
            summary[n][(strategy, label)] = t
            gains = label or f"tuned {study.gains(set_name, strategy, at)}"
            first = "never" if t["first_different"] is None else f"from p = {t['first_different']:g}"
            parts.append(
                f"{strategy_label(strategy)} at {gains}: tolerates loss up to p = {t['tolerated']:g} "
                f"(+-{MARGIN:g} pp; {_counts(t['verdicts'])} of the p > 0), different {first}"
                + (f", loss HELPS at {', '.join(t['helps'])}" if t["helps"] else "")
                + f"; total loss costs it {_d(*t['total'])}")
        if parts:
            lines.append(f"- n = m = {n}: " + "; ".join(parts) + ".")
    return lines, summary


def acmommt_lines(study: Study) -> list[str]:
    """A-CMOMMT at its tuned ranges against LDRT at its tuned gains (same seed), perfect and deaf."""
    parts = []
    for n in SIZES:
        at = {p: point(n, network__loss=p) for p in (0.0, 1.0)}
        if study.config("study-loss", "acmommt", at[0.0]) is None:
            return []
        lead = {p: study.difference(("study-loss", "acmommt", at[p]), ("study-loss", "ldrt", at[p])) for p in at}
        untuned = study.difference(("study-loss-untuned", "acmommt", at[0.0]), ("study-loss", "ldrt", at[0.0]))
        parts.append(f"n = m = {n}: A-CMOMMT {study.gains('study-loss', 'acmommt', at[0.0])} - LDRT "
                     f"{study.gains('study-loss', 'ldrt', at[0.0])} is {_d(*lead[0.0])} on a perfect network and "
                     f"{_d(*lead[1.0])} at loss 1 (at its default ranges (15, 30): {_d(*untuned)} on a perfect "
                     "network)")
    return parts
