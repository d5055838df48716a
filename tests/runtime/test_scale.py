"""The networked engine at scale: n = 300 robots at the paper's density, bit for bit the ideal
engine, with the broker's delivery lists (cell lists on the disc radio) and agents that answer
each batch in one pass; and the broker's lists against an all-pairs reading of the model."""

import numpy as np
import pytest

from runtime.broker.delivery import neighbour_lists, request_lists
from runtime.broker.records import OUT_OF_RANGE, STAT_NAMES
from runtime.local import run_in_process
from tests.runtime.test_broker import STAT, assert_same_as_ideal
from world.config import NetworkModel, scenario_from_dict
from world.network import (
    LOST_REQUESTS,
    REQUEST,
    SENT_REQUESTS,
    delay_table,
    in_reach,
    link_fate,
    network_params,
)


def at_density(n: int, **fields):
    return scenario_from_dict({"robots": n, "targets": n, "density": 12.0, **fields})


@pytest.mark.timeout(300)
@pytest.mark.parametrize("strategy, memory, network", [
    ("ldrt", 0, NetworkModel()),
    ("ldrt", 2, NetworkModel(loss=0.2, latency=0.2, jitter=0.6)),
    ("acmommt", 0, NetworkModel(loss=0.1)),
], ids=["ldrt-perfect", "ldrt-memory2-loss-latency", "acmommt-loss"])
async def test_three_hundred_robots_equal_the_ideal_engine(strategy, memory, network):
    s = at_density(300, strategy=strategy, memory=memory, network=network, seed=11, duration=100.0)
    broker = await run_in_process(s, robots_per_node=75)
    assert_same_as_ideal(s, broker)
    c = broker.trials[0].counters
    assert c[STAT["requests_in_range"]] > 300  # neighbours met: the lists were not empty
    assert c[STAT["requests_out_of_range"]] > 300 * 250  # and most pairs were far apart
    if memory:
        assert c[STAT["responses_late"]] > 0


@pytest.mark.parametrize("radio", ["disc", "soft"])
def test_request_lists_decide_every_pair_as_the_model_does(radio):
    """Robots on a lattice with spacing cr / 2 (pairs exactly at cr) and random ones: each
    receiver's list is exactly the senders within reach whose request was not lost, and the
    counters add up to every (sender, live receiver) pair."""
    rng = np.random.default_rng(3)
    s = at_density(200, network=NetworkModel(loss=0.3, radio=radio, radio_width=3.0))
    lattice = np.stack(np.meshgrid(np.arange(8.0), np.arange(8.0)), axis=-1).reshape(-1, 2) * s.comm_radius / 2
    pos = np.concatenate([lattice, rng.uniform(0, s.arena_size, (136, 2))])
    n = pos.shape[0]
    p = network_params(s)
    is_sender = rng.random(n) < 0.8
    alive = rng.random(n) < 0.9
    bad = np.zeros((0, 0), dtype=np.bool_)
    counters = np.zeros(len(STAT_NAMES), dtype=np.int64)
    key = np.uint64(12345)
    offsets, sender, delay = request_lists(pos, *neighbour_lists(pos, p), is_sender, alive, bad, key, 7,
                                           p, delay_table(s), counters)
    expected = np.zeros(len(STAT_NAMES), dtype=np.int64)
    for j in range(n):
        heard = []
        for i in range(n):
            if i == j or not is_sender[i] or not alive[j]:
                continue
            if not in_reach(pos, i, j, p):
                expected[OUT_OF_RANGE] += 1
                continue
            expected[SENT_REQUESTS] += 1
            ok, _ = link_fate(pos, False, key, 7, i, j, REQUEST, p)
            if ok:
                heard.append(i)
            else:
                expected[LOST_REQUESTS] += 1
        assert sender[offsets[j]:offsets[j + 1]].tolist() == heard, j
    np.testing.assert_array_equal(counters, expected)
    assert delay.shape == sender.shape
    assert counters[SENT_REQUESTS] > n and counters[LOST_REQUESTS] > 0
