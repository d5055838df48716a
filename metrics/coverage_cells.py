"""Coverage (eq. 2) of a large swarm: the overlapping pairs of discs found with cell lists.

The same exact method as metrics.coverage_kernel (covered arcs of each circle, merged,
Green's theorem), with the same arithmetic in the same order: only the search for the pairs
of discs that overlap (centres closer than 2 r) differs. Instead of testing all n (n - 1) / 2
pairs, the centres are sorted into cells of side 2 r (metrics.cells) and each disc is tested
against the discs of its own and the eight surrounding cells, in ascending index order as the
all-pairs loop visits them; each circle gets arc rows for its own overlaps only, so time and
memory are O(n + overlapping pairs) instead of O(n^2). tests/metrics/test_cells.py checks that
both paths give the same area bit for bit.
"""

import numpy as np
from numba import njit

from metrics.cells import build_grid, partners_within
from metrics.coverage_kernel import COLS, NJIT, _overlap, start_circles, union_area


@njit(**NJIT)
def covered_area_cells(centres, r, s):
    """Exact area of (union of discs of radius r > 0 at centres float64[n, 2]) ∩ [0, s]^2."""
    n = centres.shape[0]
    four_r2 = 4.0 * r * r
    inv_two_r = 1.0 / (2.0 * r)
    grid = build_grid(centres, 2.0 * r)
    offsets, idx = partners_within(centres, centres, grid, four_r2, True, True)  # j > i, d2 < 4 r^2
    degree = np.zeros(n, dtype=np.int64)
    for i in range(n):
        degree[i] += offsets[i + 1] - offsets[i]
        for p in range(offsets[i], offsets[i + 1]):
            degree[idx[p]] += 1
    bases = np.empty(n, dtype=np.int64)
    rows = 0
    for i in range(n):
        bases[i] = rows
        rows += 2 * degree[i] + 8  # 2 per overlapping disc, at most 8 for the edge lines
    edge = rows
    state = edge + n
    buf = np.empty((state + n, COLS))
    c3 = centres.reshape((1, n, 2))
    start_circles(c3, 0, n, r, s, buf, state)
    for i in range(n):
        buf[state + i, 2] = bases[i]
    for i in range(n):
        if buf[state + i, 1] != 0.0:
            continue
        xi = centres[i, 0]
        yi = centres[i, 1]
        for p in range(offsets[i], offsets[i + 1]):
            j = idx[p]
            dx = centres[j, 0] - xi
            dy = centres[j, 1] - yi
            d2 = dx * dx + dy * dy
            _overlap(buf, state, i, j, dx, dy, d2, four_r2, inv_two_r)
    return union_area(c3, 0, n, r, s, buf, state, edge)
