"""Mean and 95% CI."""

import math

import pytest

from metrics.stats import mean_ci95, t_quantile_975


def test_mean_ci95_by_hand():
    mean, half = mean_ci95([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5
    assert half == pytest.approx(3.182 * math.sqrt(5 / 3) / 2)  # t(3) * s / sqrt(n)


def test_single_value_has_no_interval():
    mean, half = mean_ci95([7.0])
    assert mean == 7.0 and math.isnan(half)


def test_t_quantile_is_conservative_between_entries():
    assert t_quantile_975(99) == 2.000  # table entry 60; the true value 1.984 is smaller
    assert t_quantile_975(5000) == 1.96
