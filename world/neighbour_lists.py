"""Who hears whom this tick, found with cell lists: world.network.known_neighbours in O(n).

A message can only reach robots within the radio's reach (world.network.radio_reach: ``cr`` on
the disc radio), so instead of testing all n (n - 1) ordered pairs, each robot's candidates
come from its own and the eight surrounding cells of side the reach (metrics.cells), in
ascending id order, and each candidate within it goes through exactly the steps of
known_neighbours: the same draws of the same messages (counter-based: keyed by tick, sender,
receiver and kind, so which pairs are drawn and in what order changes no outcome), the same
counters, the same outcome (tests/world/test_neighbour_lists.py). What a robot hears on time
comes back as a list per robot (CSR) instead of a row of an n x n table, and on request the
late responses too (for the robots' memory, world.inflight).

On the soft radio every pair may hear each other; the reach is where the reception probability
falls below world.network.SOFT_EPSILON. A request to a robot beyond it is counted sent and lost
without its draws: known_neighbours would lose it too unless its reception draw fell below that
probability (tests/world/test_local_step.py checks that no such draw occurs in its runs).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from metrics.cells import cell_of, sort_segment
from world.network import LOST_REQUESTS, SENT_REQUESTS, SENT_RESPONSES, SOFT, radio_reach, request_fate, response_fate


@njit(cache=True)
def reach_lists(pos, grid, bad, key, tick, p, table, counters, late, ordered):
    """(offsets, heard, late_offsets, late_from, late_arrival), CSR over robots: robot i hears by
    its decision point the responses of heard[offsets[i]:offsets[i + 1]] (ascending ids if
    ``ordered``, else in the grid's order), as known_neighbours(...)[i] says; with ``late``, the
    responses that reach it after that point come from late_from[late_offsets[i]:late_offsets[i
    + 1]] (in the grid's order), arriving late_arrival seconds after the tick start
    (known_neighbours' arrival[i, j]; empty lists without it). Counters incremented alike.

    pos: float[n, 2]; grid: metrics.cells.build_grid(pos, reach >= radio_reach(p)); bad: link
    states after advance_links (bool[n, n], read only on a bursty model: any shape, e.g. [0, 0],
    otherwise); table: world.network.delay_table.
    """
    n = pos.shape[0]
    reach = radio_reach(p)
    r2 = reach * reach
    x0, y0, side, nx, ny, start, items, xs, ys = grid
    # Each robot's candidates: the 3 x 3 cells around its own (metrics.cells), in the grid's
    # order: the draws are keyed by pair, so the order changes no outcome, and only what is
    # heard is sorted. As many slots as candidates (a bound known before the search).
    candidates = 0
    for i in range(n):
        c = cell_of(pos[i, 0], pos[i, 1], x0, y0, side, nx, ny)
        cx, cy = c % nx, c // nx
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            candidates += start[gy * nx + min(cx + 2, nx)] - start[gy * nx + max(cx - 1, 0)]
    heard = np.empty(candidates, dtype=np.int64)
    out = np.zeros(n + 1, dtype=np.int64)
    late_out = np.zeros(n + 1, dtype=np.int64)
    late_from = np.empty(candidates if late else 0, dtype=np.int64)
    late_arrival = np.empty(candidates if late else 0)
    used = 0
    held = 0
    within = 0
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        c = cell_of(xi, yi, x0, y0, side, nx, ny)
        cx, cy = c % nx, c // nx
        lo = used
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            row = gy * nx
            for q in range(start[row + max(cx - 1, 0)], start[row + min(cx + 2, nx)]):
                j = items[q]
                dx = xs[q] - xi  # world.network.within_range's expression
                dy = ys[q] - yi
                if j == i or dx * dx + dy * dy > r2:
                    continue
                within += 1
                if p.perfect:  # nothing to draw (the paper's network)
                    counters[SENT_REQUESTS] += 1
                    counters[SENT_RESPONSES] += 1
                    heard[used] = j
                    used += 1
                    continue
                delay = request_fate(pos, p.bursty and bad[i, j], key, tick, i, j, p, table, counters)
                if delay < np.inf:
                    arrival = response_fate(pos, p.bursty and bad[j, i], key, tick, j, i, delay, p, table,
                                            counters)
                    if arrival <= p.decision_time:
                        heard[used] = j
                        used += 1
                    elif late and arrival < np.inf:
                        late_from[held] = j
                        late_arrival[held] = arrival
                        held += 1
        if ordered:
            sort_segment(heard, lo, used)  # a robot hears few
        out[i + 1] = used
        late_out[i + 1] = held
    if p.radio == SOFT:  # every other pair: sent, and lost beyond the reach
        beyond = n * (n - 1) - within
        counters[SENT_REQUESTS] += beyond
        counters[LOST_REQUESTS] += beyond
    return out, heard[:used], late_out, late_from[:held], late_arrival[:held]


@njit(cache=True)
def heard_lists(pos, grid, bad, key, tick, p, table, counters):
    """(offsets int64[n + 1], heard int64[...]): reach_lists' on-time lists alone, ascending."""
    offsets, heard, _, _, _ = reach_lists(pos, grid, bad, key, tick, p, table, counters, False, True)
    return offsets, heard
