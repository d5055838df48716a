"""The delay model's shape (issue 19): uniform as before, bit for bit; exponential against its law."""

import math

import numpy as np
import pytest
from numba import njit

from world.config import ConfigError, NetworkModel, Scenario
from world.network import REQUEST, REQUEST_DELAY, message_fate, network_params
from world.seeding import draw

BINOMIAL_99 = 2.5758  # two-sided 99 % normal quantile


@njit(cache=True)
def _request_delays(key, ticks, n, p):
    """The delay of every request of ``ticks`` ticks among ``n`` robots, and its delay draw."""
    out = np.empty((ticks * n * (n - 1), 2))
    k = 0
    for t in range(ticks):
        for i in range(n):
            for j in range(n):
                if i != j:
                    _, delay = message_fate(False, key, t, i, j, REQUEST, p)
                    out[k, 0] = delay
                    out[k, 1] = draw(key, t, i, j, REQUEST_DELAY)
                    k += 1
    return out


def _delays(**network):
    p = network_params(Scenario(robots=2, network=NetworkModel(loss=0.1, **network)))
    return _request_delays(np.uint64(2009), 2_000, 6, p)  # 60,000 messages


def test_uniform_is_latency_plus_jitter_times_the_same_draw_as_before():
    got = _delays(latency=0.2, jitter=0.3)
    np.testing.assert_array_equal(got[:, 0], 0.2 + 0.3 * got[:, 1])  # the expression of before, bit for bit
    assert got[:, 0].min() >= 0.2 and got[:, 0].max() < 0.5


def test_exponential_is_a_shifted_exponential_with_the_stated_minimum_and_mean():
    latency, jitter = 0.1, 0.25
    got = _delays(latency=latency, jitter=jitter, delay_model="exponential")
    delay, u = got[:, 0], got[:, 1]
    np.testing.assert_allclose(delay, latency + jitter * -np.log1p(-u), rtol=1e-14)  # from the same draw
    extra = (delay - latency) / jitter  # Exp(1): mean 1, sd 1
    assert extra.min() >= 0.0
    n = extra.size
    assert abs(extra.mean() - 1.0) <= 4.0 / math.sqrt(n), extra.mean()
    # P(Exp(1) <= q) = 1 - exp(-q): the share below each quantile is binomial
    for level in (0.1, 0.5, 0.9, 0.99):
        q = -math.log(1.0 - level)
        share = float(np.mean(extra <= q))
        half = BINOMIAL_99 * math.sqrt(level * (1 - level) / n)
        assert abs(share - level) <= half, (level, share, half)
    assert extra.max() > 6.0  # the tail reaches far beyond the mean (P(> 6) = 0.25 %)


@pytest.mark.parametrize("network, perfect", [
    (NetworkModel(latency=0.1, jitter=0.1), True),  # at most 0.4 s round trip
    (NetworkModel(latency=0.1, jitter=0.1, delay_model="exponential"), False),  # unbounded tail
    (NetworkModel(latency=0.2, jitter=0.0, delay_model="exponential"), True),  # a fixed delay
    (NetworkModel(latency=0.3, jitter=0.0, delay_model="exponential"), False),
])
def test_is_perfect_knows_the_exponential_tail_is_unbounded(network, perfect):
    assert network.is_perfect is perfect


def test_an_unknown_delay_model_is_one_line():
    with pytest.raises(ConfigError, match=r"^network.delay_model must be one of uniform, exponential, "
                                          r"got 'lognormal'$"):
        Scenario().replace(network=NetworkModel(delay_model="lognormal"))


# sha256 (first 16 hex digits) of observation, coverage and the six message counters of
# before issue 19, as main at 8eb003a computed them for these runs (uniform delays, loss,
# memory 0-2): the delay model and everything added since leave earlier results untouched.
BEFORE = {("ldrt", 0): "07cb323c00414b97", ("apf", 2): "7fc55953794217cd", ("acmommt", 1): "a7b5b075a274709e"}
OLD_COUNTERS = ("requests_in_range", "requests_lost", "requests_late", "responses_sent", "responses_lost",
                "responses_late")


@pytest.mark.parametrize("strategy, memory", list(BEFORE))
def test_uniform_runs_are_bit_identical_to_before(strategy, memory):
    import hashlib

    from world.engine import run_ideal

    s = Scenario(robots=6, targets=6, strategy=strategy, duration=150.0, trials=3, seed=5, memory=memory,
                 network=NetworkModel(loss=0.1, latency=0.2, jitter=0.3))
    r = run_ideal(s)
    h = hashlib.sha256()
    h.update(r.observation.tobytes())
    h.update(r.coverage.tobytes())
    for name in OLD_COUNTERS:
        h.update(np.asarray(r.messages[name], dtype=np.int64).tobytes())
    assert h.hexdigest()[:16] == BEFORE[strategy, memory]
