"""Correlated delays (issue 19 item 8): one delay_table draw per group of robots and tick."""

import math

import numpy as np
import pytest

from world.config import ConfigError, NetworkModel, Scenario
from world.network import COUNTER_NAMES, delay_group_size, delay_table, known_neighbours, network_params

LATE = COUNTER_NAMES.index("responses_late")
SENT = COUNTER_NAMES.index("responses_sent")


@pytest.mark.parametrize("robots, groups, size", [(6, 1, 6), (6, 6, 1), (6, 3, 2), (7, 4, 2), (100, 24, 5),
                                                  (6, 0, 0)])
def test_groups_are_launch_s_agent_processes(robots, groups, size):
    # launch.py agent --agents-per-process K: contiguous chunks of K ids (cli/agent.py)
    assert delay_group_size(robots, groups) == size
    if size:
        chunks = [list(range(robots))[k:k + size] for k in range(0, robots, size)]
        assert all(i // size == c for c, chunk in enumerate(chunks) for i in chunk)


def late_per_tick(groups, ticks=3000):
    # Table U[0, 1) s, no latency: a response is late when its request's and its own delay sum > 0.5 s.
    s = Scenario(robots=4, network=NetworkModel(delay_table=(0.0, 1.0), delay_groups=groups))
    p, table = network_params(s), delay_table(s)
    pos = np.array([[10.0, 10.0], [20.0, 10.0], [10.0, 20.0], [20.0, 20.0]])
    known, arrival, bad = np.zeros((4, 4), dtype=np.bool_), np.zeros((4, 4)), np.zeros((4, 4), dtype=np.bool_)
    out = []
    for t in range(ticks):
        counters = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
        known_neighbours(pos, bad, np.uint64(5), t, p, table, known, arrival, counters)
        out.append((int(counters[LATE]), int(counters[SENT])))
    return np.array(out)


def test_one_group_delays_every_message_of_a_tick_alike():
    late = late_per_tick(1)
    assert set(late[:, 0].tolist()) == {0, 12} and (late[:, 1] == 12).all()  # all or none
    # both delays are the group's one draw u: late when 2u > 0.5, P = 3/4, one draw per tick
    share = float(np.mean(late[:, 0] == 12))
    assert abs(share - 0.75) <= 2.5758 * math.sqrt(0.75 * 0.25 / late.shape[0]), share


def test_independent_draws_and_smaller_groups_mix_within_a_tick():
    # per message: all 12 late with probability 0.875^12 = 0.20; per robot (4 groups), a pair
    # is late when u_i + u_j > 0.5, all 12 when the two smallest draws sum > 0.5 (0.56)
    mixed = {g: float(((late[:, 0] > 0) & (late[:, 0] < 12)).mean())
             for g in (0, 4) for late in [late_per_tick(g)]}
    assert mixed[0] > 0.75 and 0.3 < mixed[4] < 0.6, mixed


def test_delay_groups_beyond_the_robots_are_one_line():
    with pytest.raises(ConfigError, match=r"^network.delay_groups must be an integer in \[0, robots = 6\]"):
        Scenario().replace(network=NetworkModel(delay_groups=7))
