"""responses_too_old and the delivery shares (issue 19 item 3): late responses split by whether
a robot with memory K can use them, against the arrival times themselves."""

import math

import numpy as np
import pytest

from world.config import NetworkModel, Scenario
from world.delivery import SHARE_NAMES, delivery_shares
from world.engine import run_ideal
from world.network import COUNTER_NAMES, delay_table, known_neighbours, network_params

TOO_OLD = COUNTER_NAMES.index("responses_too_old")
LATE = COUNTER_NAMES.index("responses_late")


@pytest.mark.parametrize("memory", [0, 1, 2, 3])
def test_too_old_are_the_late_responses_heard_more_than_k_ticks_after_their_tick(memory):
    # Round trips of 0.6 to 3.8 s: heard 1 to 4 ticks late (decision at 0.5 s of 1 s ticks).
    s = Scenario(robots=4, memory=memory, network=NetworkModel(loss=0.1, latency=0.3, jitter=1.6))
    p, table = network_params(s), delay_table(s)
    pos = np.array([[10.0, 10.0], [20.0, 10.0], [10.0, 25.0], [30.0, 30.0]])
    n = pos.shape[0]
    known, arrival = np.zeros((n, n), dtype=np.bool_), np.zeros((n, n))
    bad = np.zeros((n, n), dtype=np.bool_)
    counters = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
    too_old = 0
    for t in range(3000):
        known_neighbours(pos, bad, np.uint64(99), t, p, table, known, arrival, counters)
        # heard at the first decision point after arrival: tick t + a with 0.5 + (a - 1) < arrival <= 0.5 + a
        heard_after = np.ceil(arrival[np.isfinite(arrival)] - 0.5)
        too_old += int(np.count_nonzero(heard_after > memory))
    assert counters[TOO_OLD] == too_old
    assert 0 < counters[TOO_OLD] <= counters[LATE]
    if memory == 0:
        assert counters[TOO_OLD] == counters[LATE]
    else:
        assert counters[TOO_OLD] < counters[LATE]


def test_shares_of_a_hand_count():
    counters = {"requests_in_range": 100, "requests_lost": 10, "requests_late": 0, "responses_sent": 90,
                "responses_lost": 9, "responses_late": 30, "responses_too_old": 12}
    shares = delivery_shares(counters)
    assert tuple(shares) == SHARE_NAMES
    assert shares == {"on_time": 0.51, "late_within_memory": 0.18, "too_old": 0.12, "lost": 0.19,
                      "unanswered": 0.0}
    assert all(math.isnan(v) for v in delivery_shares(dict.fromkeys(counters, 0)).values())


@pytest.mark.parametrize("memory", [0, 1])
def test_shares_of_a_run_sum_to_one_and_k1_at_half_a_second_keeps_half(memory):
    # The old study's L = 0.5 (0.5 + U[0, 0.5) per message): round trips of 1 to 2 s, all late;
    # with K = 1 those heard two ticks late (after 1.5 s: half of them) are too old.
    s = Scenario(robots=6, targets=6, duration=300.0, trials=4, seed=2009, memory=memory,
                 network=NetworkModel(latency=0.5, jitter=0.5))
    m = run_ideal(s).messages
    shares = delivery_shares({name: int(m[name].sum()) for name in COUNTER_NAMES})
    assert math.isclose(sum(shares.values()), 1.0) and shares["on_time"] == 0.0 and shares["lost"] == 0.0
    if memory == 0:
        assert shares["too_old"] == 1.0
    else:  # P(u1 + u2 > 1) = 1/2 for two uniform draws
        asked = int(m["requests_in_range"].sum())
        half = 2.5758 * math.sqrt(0.25 / asked) * 3  # pairs repeat over ticks: a generous band
        assert abs(shares["too_old"] - 0.5) <= half, shares
