"""Cell-list neighbours against all pairs: on every disc-radio network model, each robot hears
the same neighbours, in the same order, with the same message counters, on random layouts, on
cell edges and with pairs exactly at cr."""

import numpy as np
import pytest

from metrics.cells import build_grid
from world.config import Scenario, scenario_from_dict
from world.neighbour_lists import heard_lists
from world.network import COUNTER_NAMES, advance_links, delay_table, known_neighbours, network_params

NETWORKS = [
    {},
    {"loss": 0.3},
    {"latency": 0.1, "jitter": 0.4},
    {"burst": {"p_good_to_bad": 0.2, "p_bad_to_good": 0.3}, "latency": 0.2, "jitter": 0.2},
    {"delay_table": [0.0, 0.1, 0.3, 0.6], "loss": 0.1},
]


def layouts(cr, seed=0):
    rng = np.random.default_rng(seed)
    yield "random", rng.uniform(0, 500, (300, 2))
    side = build_grid(np.array([[0.0, 0.0], [400.0, 400.0]]), cr)[2]
    yield "on cell edges", rng.integers(0, 12, (250, 2)) * side
    base = rng.integers(50, 450, (120, 2)).astype(np.float64)  # whole metres: base + cr is exact
    yield "pairs exactly at cr", np.concatenate([base, base + [cr, 0.0], base + [0.0, cr]])


@pytest.mark.parametrize("network", NETWORKS)
def test_heard_lists_are_known_neighbours(network):
    s = scenario_from_dict({"robots": 2, "network": network})
    p, table = network_params(s), delay_table(s)
    cr = s.comm_radius
    for name, pos in layouts(cr):
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        n = len(pos)
        bad = np.zeros((n, n), dtype=np.bool_)
        known = np.zeros((n, n), dtype=np.bool_)
        arrival = np.zeros((n, n))
        all_pairs = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
        cells = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
        grid = build_grid(pos, cr)
        for t in range(3):
            advance_links(bad, np.uint64(99), t, p)
            known_neighbours(pos, bad, np.uint64(99), t, p, table, known, arrival, all_pairs)
            offsets, heard = heard_lists(pos, grid, bad, np.uint64(99), t, p, table, cells)
            for i in range(n):
                assert list(heard[offsets[i]:offsets[i + 1]]) == list(np.flatnonzero(known[i])), (name, t, i)
            assert list(cells) == list(all_pairs), name
        assert all_pairs[COUNTER_NAMES.index("requests_in_range")] > 0
    if name == "pairs exactly at cr" and not network:  # every exact-cr pair is heard both ways
        assert known[:120, 120:240].diagonal().all() and known[:120, 240:].diagonal().all()


def test_a_perfect_network_hears_everyone_within_cr():
    s = Scenario()
    pos = np.array([[0.0, 0.0], [30.0, 0.0], [60.0, 0.0], [60.0, 30.000001]])
    offsets, heard = heard_lists(pos, build_grid(pos, 30.0), np.zeros((4, 4), dtype=np.bool_), np.uint64(1), 0,
                                 network_params(s), delay_table(s), np.zeros(len(COUNTER_NAMES), dtype=np.int64))
    assert [list(heard[offsets[i]:offsets[i + 1]]) for i in range(4)] == [[1], [0, 2], [1], []]
