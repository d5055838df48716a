"""Summary statistics over trials."""

from __future__ import annotations

import math

import numpy as np

# Two-sided 97.5% quantiles of Student's t for small samples; 1.96 beyond.
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
         9: 2.262, 10: 2.228, 12: 2.179, 15: 2.131, 20: 2.086, 25: 2.060, 30: 2.042,
         40: 2.021, 60: 2.000, 120: 1.980}


def t_quantile_975(dof: int) -> float:
    """Student-t 0.975 quantile; between table entries the next smaller dof's (wider) value."""
    if dof <= 0:
        return math.nan
    if dof >= 1000:
        return 1.96
    return _T975[max(k for k in _T975 if k <= dof)]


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
