"""Mean and 95% CI; the equivalence verdict (TOST) on synthetic data with a known truth."""

import math

import numpy as np
import pytest

from metrics.stats import DIFFERENT, EQUIVALENT, INCONCLUSIVE, equivalence, mean_ci95, t_quantile_975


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


def _with_known_truth(mean, sd, n, seed):
    """n draws of N(mean, sd), recentred so that their sample mean is exactly `mean`."""
    x = np.random.default_rng(seed).normal(0.0, sd, n)
    return x - x.mean() + mean


def test_equivalence_classes_on_synthetic_truths():
    # A true difference of 0 with a tight spread: inside +-2 pp.
    assert equivalence(_with_known_truth(0.0, 1.0, 100, 1), 2.0).verdict == EQUIVALENT
    # A true difference of 5 pp, far outside the margin and far from 0.
    assert equivalence(_with_known_truth(5.0, 1.0, 100, 2), 2.0).verdict == DIFFERENT
    # A true difference of 0 but so noisy that the 90 % CI crosses the margin: cannot tell.
    assert equivalence(_with_known_truth(0.0, 20.0, 100, 3), 2.0).verdict == INCONCLUSIVE
    # Significant (the 95 % CI excludes 0) but smaller than the margin: equivalent, not different.
    small = equivalence(_with_known_truth(0.5, 1.0, 100, 4), 2.0)
    assert small.verdict == EQUIVALENT and abs(small.mean) > small.half95
    # Bit-identical runs: every difference exactly 0.
    assert equivalence(np.zeros(50), 2.0).verdict == EQUIVALENT


def test_equivalence_is_tost_at_the_margin():
    # mean 1.5, sd 1, n 100: the 90 % CI is 1.5 +- 0.1671 < 2, so equivalent at 2 pp, not at 1.6.
    x = _with_known_truth(1.5, 1.0, 100, 5)
    assert equivalence(x, 2.0).verdict == EQUIVALENT
    assert equivalence(x, 1.6).verdict == DIFFERENT
    assert equivalence(x, 2.0).half90 == pytest.approx(1.671 * x.std(ddof=1) / 10)


def test_equivalence_needs_two_trials_and_a_margin():
    assert equivalence([1.0], 2.0).verdict == INCONCLUSIVE
    with pytest.raises(ValueError, match="margin"):
        equivalence([1.0, 2.0], 0.0)
