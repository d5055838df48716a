"""Who hears whom this tick, found with cell lists: world.network.known_neighbours in O(n).

On the disc radio a message can only reach robots within ``cr``, so instead of testing all
n (n - 1) ordered pairs, each robot's candidates come from its own and the eight surrounding
cells of side ``cr`` (metrics.cells), in ascending id order, and each candidate within ``cr``
goes through exactly the steps of known_neighbours: the same draws of the same messages, the
same counters, the same outcome (tests/world/test_neighbour_lists.py). What a robot hears on
time comes back as a list per robot (CSR) instead of a row of an n x n table. The soft radio
lets every pair try, so it has no local form: callers keep known_neighbours for it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from metrics.cells import partners_within
from world.network import SENT_REQUESTS, SENT_RESPONSES, request_fate, response_fate


@njit(cache=True)
def heard_lists(pos, grid, bad, key, tick, p, table, counters):
    """(offsets int64[n + 1], heard int64[...]): robot i hears, by its decision point this
    tick, the responses of heard[offsets[i]:offsets[i + 1]] (ascending ids), as
    known_neighbours(...)[i] says on the disc radio; counters incremented alike.

    pos: float[n, 2]; grid: metrics.cells.build_grid(pos, reach >= cr); bad: link states after
    advance_links (bool[n, n], read only on a bursty model: any shape, e.g. [0, 0], otherwise);
    table: world.network.delay_table.
    """
    n = pos.shape[0]
    offsets, near = partners_within(pos, pos, grid, p.comm_radius * p.comm_radius, False, False)
    heard = np.empty(near.shape[0], dtype=np.int64)
    out = np.zeros(n + 1, dtype=np.int64)
    used = 0
    for i in range(n):
        for q in range(offsets[i], offsets[i + 1]):
            j = near[q]
            if j == i:
                continue
            if p.perfect:  # nothing to draw (the paper's network)
                counters[SENT_REQUESTS] += 1
                counters[SENT_RESPONSES] += 1
                heard[used] = j
                used += 1
                continue
            delay = request_fate(pos, p.bursty and bad[i, j], key, tick, i, j, p, table, counters)
            if delay < np.inf and response_fate(pos, p.bursty and bad[j, i], key, tick, j, i, delay, p,
                                                table, counters) <= p.decision_time:
                heard[used] = j
                used += 1
        out[i + 1] = used
    return out, heard[:used]
