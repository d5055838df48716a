"""How a finding writes its numbers: paired differences, verdicts, cells, lists and counts."""

from __future__ import annotations

import math

from experiments.study.findings.rules import WORDS
from metrics.stats import DIFFERENT, EQUIVALENT, INCONCLUSIVE, Equivalence


def _d(mean: float, half: float) -> str:
    return "—" if math.isnan(mean) else f"{mean:+.1f} ± {half:.1f} pp"


def _e(e: Equivalence | None) -> str:
    """'+1.2 ± 0.8 pp, equivalent' (the 95% CI and the verdict class)."""
    return "—" if e is None else f"{e.mean:+.1f} ± {e.half95:.1f} pp, {WORDS[e.verdict]}"


def _cell(cell: tuple[float, float]) -> str:
    return f"({cell[0]:g}, {cell[1]:g})"


def _list(values: list[float]) -> str:
    return ", ".join(f"{v:g}" for v in values) if values else "none"


def _seconds(values: list[float]) -> str:
    """'0.2, 0.25 s' or 'none'."""
    return f"{_list(values)} s" if values else "none"


def _counts(verdicts: list[str]) -> str:
    """'3 equivalent, 1 different, 2 inconclusive'."""
    return ", ".join(f"{verdicts.count(v)} {WORDS[v]}" for v in (EQUIVALENT, DIFFERENT, INCONCLUSIVE))
