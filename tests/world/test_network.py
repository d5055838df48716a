"""The network model's new parts: the soft radio against its formula, delay tables, late
arrivals and command loss, each against the probability it should have."""

import math

import numpy as np
import pytest
from numba import njit

from world.config import NetworkModel, Scenario
from world.network import (
    COUNTER_NAMES,
    command_lost,
    delay_table,
    known_neighbours,
    late_ticks,
    network_params,
    received,
    reception_probability,
)

BINOMIAL_99 = 2.5758  # two-sided 99 % normal quantile
LOST_REQUESTS = COUNTER_NAMES.index("requests_lost")
IN_RANGE = COUNTER_NAMES.index("requests_in_range")
LATE_RESPONSES = COUNTER_NAMES.index("responses_late")
SENT_RESPONSES = COUNTER_NAMES.index("responses_sent")


def within_99(successes, trials, p):
    half = BINOMIAL_99 * math.sqrt(p * (1 - p) / trials)
    return abs(successes / trials - p) <= half, (successes / trials, p - half, p + half)


def exchange(s, pos, ticks):
    """Run known_neighbours over ``ticks`` ticks of a fixed layout; return the counters."""
    p = network_params(s)
    table = delay_table(s)
    n = pos.shape[0]
    known = np.zeros((n, n), dtype=np.bool_)
    arrival = np.zeros((n, n))
    bad = np.zeros((n, n), dtype=np.bool_)
    counters = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
    for t in range(ticks):
        known_neighbours(pos, bad, np.uint64(12345), t, p, table, known, arrival, counters)
    return counters


@pytest.mark.parametrize("offset", [-6.0, -3.0, 0.0, 2.0, 5.0])
def test_soft_radio_reception_rate_matches_its_formula(offset):
    s = Scenario(robots=2, network=NetworkModel(radio="soft", radio_width=3.0))
    d = s.comm_radius + offset
    pos = np.array([[10.0, 50.0], [10.0 + d, 50.0]])
    counters = exchange(s, pos, 20_000)
    attempts = int(counters[IN_RANGE])  # both directions, every tick (the soft radio reaches all)
    received_requests = attempts - int(counters[LOST_REQUESTS])
    expected = 1.0 / (1.0 + math.exp(offset / 3.0))
    ok, detail = within_99(received_requests, attempts, expected)
    assert attempts == 40_000 and ok, detail
    print(f"d = cr {offset:+.0f} m: received {detail[0]:.4f}, formula {expected:.4f} "
          f"(99% [{detail[1]:.4f}, {detail[2]:.4f}])")


def test_the_disc_radio_is_the_hard_edge():
    s = Scenario(robots=2)
    inside = exchange(s, np.array([[10.0, 50.0], [40.0, 50.0]]), 100)
    beyond = exchange(s, np.array([[10.0, 50.0], [40.0001, 50.0]]), 100)
    assert inside[IN_RANGE] == 200 and inside[LOST_REQUESTS] == 0
    assert beyond[IN_RANGE] == 0


@njit(cache=True)
def _disagreements(us, ds, p):
    bad = 0
    for k in range(us.shape[0]):
        if received(us[k], ds[k], p) != (us[k] < reception_probability(ds[k], p)):
            bad += 1
    return bad


def test_the_shortcut_decides_exactly_as_the_formula():
    p = network_params(Scenario(network=NetworkModel(radio="soft", radio_width=3.0)))
    rng = np.random.default_rng(3)
    us = rng.random(400_000)
    ds = np.concatenate([rng.uniform(0, 80, 200_000), 30.0 + rng.normal(0, 1e-6, 200_000)])
    assert _disagreements(us, ds, p) == 0


def test_delay_table_late_share_matches_the_distribution():
    # Each message takes uniform [0.2, 0.4) s: a response is on time (<= 0.5 s after the tick
    # start) when the two delays sum to <= 0.5, probability 0.5 * (0.1 / 0.2)^2 = 0.125.
    s = Scenario(robots=2, network=NetworkModel(delay_table=(0.2, 0.4)))
    counters = exchange(s, np.array([[10.0, 50.0], [20.0, 50.0]]), 20_000)
    ok, detail = within_99(int(counters[LATE_RESPONSES]), int(counters[SENT_RESPONSES]), 0.875)
    assert ok, detail


def test_delay_tables_are_resampled_exactly_when_the_grid_allows():
    s = Scenario(network=NetworkModel(delay_table=(0.0, 0.1, 0.5)))
    table = delay_table(s)
    assert table.shape == (101,) and table[0] == 0.0 and table[50] == pytest.approx(0.1)
    assert table[75] == pytest.approx(0.3) and table[100] == 0.5


@pytest.mark.parametrize("total, ticks", [(0.6, 1), (1.5, 1), (1.5001, 2), (10.0, 10), (0.5000001, 1)])
def test_a_late_response_is_heard_at_the_first_decision_point_after_it_arrives(total, ticks):
    p = network_params(Scenario())  # decision at 0.5 s of 1 s ticks
    assert late_ticks(total, p) == ticks


def test_command_loss_rate():
    p = network_params(Scenario(network=NetworkModel(command_loss=0.3)))
    lost = sum(command_lost(np.uint64(7), t, r, p) for t in range(5000) for r in range(4))
    ok, detail = within_99(lost, 20_000, 0.3)
    assert ok, detail
    assert not any(command_lost(np.uint64(7), t, 0, network_params(Scenario())) for t in range(100))
