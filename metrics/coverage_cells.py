"""Coverage (eq. 2) of a large swarm: each circle's overlapping discs found with cell lists.

The same exact method as metrics.coverage_kernel (covered arcs of each circle, merged,
Green's theorem), with the same arithmetic in the same order, so both give the same area bit
for bit (tests/metrics/test_cells.py): only the search for the discs that overlap (centres
closer than 2 r) differs. The centres are sorted into cells of side 2 r (metrics.cells), and
the circles are visited one at a time in ascending index order, as the all-pairs kernel's final
sum visits them: a circle's partners are the discs of its own and the eight surrounding cells
closer than 2 r, sorted ascending (the order in which the all-pairs loop records their arcs),
and its covered arcs are computed into a few rows that stay in the first-level cache, merged
and added at once. A pair's arc is computed once for each of its two circles, from the lower
index's side as the all-pairs loop computes it (so the same bits), instead of being stored
for the second: no row per overlapping pair is written to memory and read back.

Time O(n + overlapping pairs), memory O(n) whatever the overlaps (grid, a flag per disc, rows
for the busiest circle, the right edge's chords).
"""

import numpy as np
from numba import njit

from metrics.cells import _neighbourhood, build_grid
from metrics.coverage_kernel import (
    COLS,
    NJIT,
    _push_arc,
    add_circle,
    chords_length,
    circle_share,
    insert_chord,
    meets_square,
    pair_arc,
    reflected,
    total_area,
)


def cells_memory(n: int) -> tuple[int, int]:
    """(allocated, touched) bytes of covered_area_cells for n discs, whatever they overlap:
    the grid (a start per cell, at most about 4 n cells: metrics.cells.MAX_CELLS_PER_POINT;
    cell, item, x and y per disc) and a flag per disc are written through; the partner list,
    the arc rows (2 per partner and 8 for the edge lines) and the right edge's chords are
    allocated for the worst case but touched only as far as the busiest circle needs (counted
    here as 16 rows)."""
    grid = 8 * (4 * n + 1) + 4 * 8 * n
    allocated = grid + 8 * n + 8 * n + (2 * n + 8) * COLS * 8 + 2 * 8 * n
    return allocated, grid + 8 * n + 16 * COLS * 8


@njit(**NJIT)
def covered_area_cells(centres, r, s):
    """Exact area of (union of discs of radius r > 0 at centres float64[n, 2]) ∩ [0, s]^2."""
    n = centres.shape[0]
    four_r2 = 4.0 * r * r
    inv_two_r = 1.0 / (2.0 * r)
    x0, y0, side, nx, ny, start, items, xs, ys = build_grid(centres, 2.0 * r)
    inv = 1.0 / side
    # flag[i]: the all-pairs kernel skips disc i from its pair loop with index flag[i] + 1 on:
    # -1 if it misses the square, the first live disc at the same place (d2 == 0, a duplicate
    # counted once, under that index) if any, else n. Disc i is live iff flag[i] >= i.
    flag = np.empty(n, dtype=np.int64)
    for i in range(n):
        flag[i] = n if meets_square(centres[i, 0], centres[i, 1], r, s) else -1
    partners = np.empty(n, dtype=np.int64)
    arcs = np.empty((2 * n + 8, COLS))  # one circle's: 2 per partner, at most 8 for the edge lines
    chords = np.empty((n, 2))
    live = 0
    terms = 0.0
    length = 0.0
    zr = 1.0
    zi = 0.0
    approx = 0.0
    err = 0.0
    edge_len = 0.0
    m = 0
    for i in range(n):
        if flag[i] < i:
            continue
        live += 1
        xi = centres[i, 0]
        yi = centres[i, 1]
        gx0, gx1, gy0, gy1 = _neighbourhood(xi, yi, x0, y0, inv, nx, ny)  # the 3 x 3 cells around it
        k = 0
        twin = False
        for row in range(gy0, gy1):
            for p in range(start[row * nx + gx0], start[row * nx + gx1]):
                dx = xs[p] - xi
                dy = ys[p] - yi
                d2 = dx * dx + dy * dy  # as the all-pairs loop's (the sign of dx, dy aside)
                j = items[p]
                # written always, kept if the all-pairs loop records this pair's arcs (no branch
                # to mispredict on a test that goes either way about half the time)
                partners[k] = j
                k += (d2 < four_r2) & (d2 != 0.0) & (flag[j] >= min(i, j))
                twin |= (d2 == 0.0) & (j > i)
        if twin:  # later discs at the same place: duplicates of i, skipped from here on
            for row in range(gy0, gy1):
                for p in range(start[row * nx + gx0], start[row * nx + gx1]):
                    dx = xs[p] - xi
                    dy = ys[p] - yi
                    j = items[p]
                    if dx * dx + dy * dy == 0.0 and j > i and flag[j] == n:
                        flag[j] = i
        for q in range(1, k):  # ascending: the order the all-pairs loop records the arcs in
            v = partners[q]
            w = q
            while w > 0 and partners[w - 1] > v:
                partners[w] = partners[w - 1]
                w -= 1
            partners[w] = v
        rows = 0
        for q in range(k):
            j = partners[q]
            if j > i:  # computed from the lower index's side, as the all-pairs loop does
                dx = centres[j, 0] - xi
                dy = centres[j, 1] - yi
                ta, tb, sa, ca, sb, cb = pair_arc(dx, dy, dx * dx + dy * dy, four_r2, inv_two_r)
                rows += _push_arc(arcs, rows, ta, tb, sa, ca, sb, cb)
            else:
                dx = xi - centres[j, 0]
                dy = yi - centres[j, 1]
                ta, tb, sa, ca, sb, cb = pair_arc(dx, dy, dx * dx + dy * dy, four_r2, inv_two_r)
                rows += _push_arc(arcs, rows, reflected(ta), reflected(tb), -sa, -ca, -sb, -cb)
        chord, lo, hi, whole, c_terms, c_zr, c_zi, c_pseudo, c_err = circle_share(arcs, 0, rows, xi, yi, r, s)
        if chord == 1:
            edge_len += hi - lo
        elif chord == 2:
            m = insert_chord(chords, 0, m, lo, hi)
        if whole:
            continue
        terms += c_terms
        length, zr, zi, approx, err = add_circle(length, zr, zi, approx, err, c_zr, c_zi, c_pseudo, c_err)
    return total_area(live, terms, length, zr, zi, approx, err, chords_length(chords, 0, m, edge_len), r, s)
