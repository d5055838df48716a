"""Summary statistics over trials."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

# Two-sided 97.5% quantiles of Student's t for small samples; 1.96 beyond.
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
         9: 2.262, 10: 2.228, 12: 2.179, 15: 2.131, 20: 2.086, 25: 2.060, 30: 2.042,
         40: 2.021, 60: 2.000, 120: 1.980}


# One-sided 95% quantiles (the two one-sided tests of an equivalence at 5 %); 1.645 beyond.
_T95 = {1: 6.314, 2: 2.920, 3: 2.353, 4: 2.132, 5: 2.015, 6: 1.943, 7: 1.895, 8: 1.860,
        9: 1.833, 10: 1.812, 12: 1.782, 15: 1.753, 20: 1.725, 25: 1.708, 30: 1.697,
        40: 1.684, 60: 1.671, 120: 1.658}

EQUIVALENT, DIFFERENT, INCONCLUSIVE = "equivalent", "different", "inconclusive"
VERDICTS = (EQUIVALENT, DIFFERENT, INCONCLUSIVE)


def _from_table(table: dict[int, float], dof: int, beyond: float) -> float:
    if dof <= 0:
        return math.nan
    if dof >= 1000:
        return beyond
    return table[max(k for k in table if k <= dof)]


def t_quantile_975(dof: int) -> float:
    """Student-t 0.975 quantile; between table entries the next smaller dof's (wider) value."""
    return _from_table(_T975, dof, 1.96)


def t_quantile_95(dof: int) -> float:
    """Student-t 0.95 quantile; between table entries the next smaller dof's (wider) value."""
    return _from_table(_T95, dof, 1.645)


def mean_ci95(values) -> tuple[float, float]:
    """Mean and half-width of the 95% confidence interval of the mean (Student t).

    One value gives a half-width of NaN: an interval needs at least two trials.
    """
    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        return math.nan, math.nan
    mean = float(x.mean())
    if x.size < 2:
        return mean, math.nan
    sem = float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, t_quantile_975(x.size - 1) * sem


class Equivalence(NamedTuple):
    """A paired difference judged against an equivalence margin (:func:`equivalence`)."""

    verdict: str  # one of VERDICTS
    mean: float
    half95: float  # half-width of the 95 % CI (the difference test)
    half90: float  # half-width of the 90 % CI (the two one-sided tests)
    margin: float


def equivalence(differences, margin: float) -> Equivalence:
    """Judge paired differences (one per trial) against +-`margin` (same unit).

    *equivalent*: both one-sided t tests at 5 % reject a difference of -margin or less and of
    +margin or more (TOST: the 90 % CI lies inside (-margin, +margin)); a difference that is
    significant but smaller than the margin is equivalent too: it is too small to matter.
    *different*: not equivalent, and the 95 % CI excludes 0.
    *inconclusive*: neither; the data cannot tell (too few trials for the margin, or an effect
    near the margin). "Not significant" is never read as "the same".
    """
    if not margin > 0:
        raise ValueError(f"an equivalence margin must be > 0, got {margin}")
    x = np.asarray(differences, dtype=np.float64).ravel()
    if x.size < 2:
        mean = float(x.mean()) if x.size else math.nan
        return Equivalence(INCONCLUSIVE, mean, math.nan, math.nan, margin)
    mean = float(x.mean())
    sem = float(x.std(ddof=1)) / math.sqrt(x.size)
    half95 = t_quantile_975(x.size - 1) * sem
    half90 = t_quantile_95(x.size - 1) * sem
    if -margin < mean - half90 and mean + half90 < margin:
        verdict = EQUIVALENT
    elif abs(mean) > half95:
        verdict = DIFFERENT
    else:
        verdict = INCONCLUSIVE
    return Equivalence(verdict, mean, half95, half90, margin)
