"""Cell lists (a grid hash): who is near whom in O(n) instead of all pairs.

The ranges of the model are local (sr, cr, and 2 sr for overlapping sensing discs): a point
only ever interacts with points within a fixed distance ``reach``. Points are sorted into
square cells of side at least ``reach`` (a counting sort, stable: inside a cell the points keep
ascending index order), so every partner of a point lies in its own cell or one of the eight
around it. The kernels that use the grid (metrics.coverage, metrics.observation, and the
engines' neighbour and sensing searches) test exactly the same distance expression as their
all-pairs loops, and visit partners in ascending index order, so both paths give the same
numbers bit for bit (tests/metrics/test_cells.py proves it on random layouts, points exactly
on cell edges and pairs exactly at the range).

The side carries a relative margin (``SIDE_MARGIN``) above ``reach``: a pair closer than
``reach`` then differs by less than one cell in each coordinate even after the rounding of the
cell index, which could otherwise push a pair at just under ``reach`` two cells apart.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SIDE_MARGIN = 1e-9
MAX_CELLS_PER_POINT = 4  # at most about 4 n cells: O(n) memory whatever the extent


@njit(cache=True)
def build_grid(points, reach):
    """The grid of ``points`` (float[n, 2]) for partners within ``reach`` (> 0).

    Returns (x0, y0, side, nx, ny, start, items, xs, ys): cell (cx, cy) is ``cy * nx + cx``
    and holds the points ``items[start[c]:start[c + 1]]``, in ascending order, whose
    coordinates are ``xs``, ``ys`` at the same places (copied in cell order, so a search reads
    memory in sequence). The three cells of a row of a neighbourhood are one range of items.
    """
    n = points.shape[0]
    x0 = y0 = 0.0
    x1 = y1 = 0.0
    if n > 0:
        x0 = x1 = points[0, 0]
        y0 = y1 = points[0, 1]
    for i in range(1, n):
        x0 = min(x0, points[i, 0])
        x1 = max(x1, points[i, 0])
        y0 = min(y0, points[i, 1])
        y1 = max(y1, points[i, 1])
    side = reach * (1.0 + SIDE_MARGIN)
    extent = max(x1 - x0, y1 - y0)
    # Never more than ~MAX_CELLS_PER_POINT * n cells: a wider side only adds candidates.
    limit = max(1.0, math.sqrt(MAX_CELLS_PER_POINT * max(n, 1)))
    if extent / side > limit:
        side = extent / limit * (1.0 + SIDE_MARGIN)
    nx = int((x1 - x0) / side) + 1
    ny = int((y1 - y0) / side) + 1
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of(points[i, 0], points[i, 1], x0, y0, side, nx, ny)
        cell[i] = c
        counts[c + 1] += 1
    for c in range(nx * ny):
        counts[c + 1] += counts[c]
    items = np.empty(n, dtype=np.int64)
    xs = np.empty(n)
    ys = np.empty(n)
    fill = counts[:-1].copy()
    for i in range(n):  # ascending i: each cell's items come out in ascending order
        c = cell[i]
        items[fill[c]] = i
        xs[fill[c]] = points[i, 0]
        ys[fill[c]] = points[i, 1]
        fill[c] += 1
    return x0, y0, side, nx, ny, counts, items, xs, ys


@njit(cache=True, inline="always")
def _index(v, v0, inv_side, count):
    """floor((v - v0) / side) clamped to [0, count - 1] (a multiplication: the margin of the
    side absorbs its rounding)."""
    u = (v - v0) * inv_side
    if not u >= 0.0:
        return 0
    return min(int(u), count - 1)


@njit(cache=True, inline="always")
def cell_of(x, y, x0, y0, side, nx, ny):
    """The cell holding (x, y) (clamped to the grid, for query points outside it)."""
    inv = 1.0 / side
    return _index(y, y0, inv, ny) * nx + _index(x, x0, inv, nx)


@njit(cache=True, inline="always")
def _neighbourhood(x, y, x0, y0, inv_side, nx, ny):
    """(first column, end column, first row, end row) of the 3 x 3 cells around (x, y)."""
    cx = _index(x, x0, inv_side, nx)
    cy = _index(y, y0, inv_side, ny)
    return max(cx - 1, 0), min(cx + 2, nx), max(cy - 1, 0), min(cy + 2, ny)


@njit(cache=True, inline="always")
def sort_segment(idx, lo, hi):
    """Insertion sort of idx[lo:hi], in place: short, mostly sorted runs (the partners of one
    point, the neighbours a robot hears); the one copy the cell searches and the local step use."""
    for p in range(lo + 1, hi):
        v = idx[p]
        q = p
        while q > lo and idx[q - 1] > v:
            idx[q] = idx[q - 1]
            q -= 1
        idx[q] = v


@njit(cache=True)
def partners_within(queries, points, grid, r2, strict, after_self):
    """For each query point k, the points j with squared distance ``d2 <= r2`` (``< r2`` when
    ``strict``), in ascending order, as CSR (offsets int64[q + 1], idx int64[...]).

    ``d2`` is ``(points[j] - queries[k])`` squared and summed, x first: the expression of the
    all-pairs loops. ``after_self`` (queries are the points themselves): only j > k, for
    symmetric pairs computed once.
    """
    x0, y0, side, nx, ny, start, items, xs, ys = grid
    inv = 1.0 / side
    q = queries.shape[0]
    offsets = np.zeros(q + 1, dtype=np.int64)
    # As many slots as candidates: a bound known before the search, so the result never grows
    # (an array reassigned inside the loop would slow every iteration of it).
    candidates = 0
    for k in range(q):
        gx0, gx1, gy0, gy1 = _neighbourhood(queries[k, 0], queries[k, 1], x0, y0, inv, nx, ny)
        for gy in range(gy0, gy1):
            candidates += start[gy * nx + gx1] - start[gy * nx + gx0]
    idx = np.empty(candidates, dtype=np.int64)
    loose = not strict
    everyone = not after_self
    used = 0
    for k in range(q):
        xk = queries[k, 0]
        yk = queries[k, 1]
        gx0, gx1, gy0, gy1 = _neighbourhood(xk, yk, x0, y0, inv, nx, ny)
        lo = used
        for gy in range(gy0, gy1):
            row = gy * nx
            for p in range(start[row + gx0], start[row + gx1]):
                j = items[p]
                dx = xs[p] - xk
                dy = ys[p] - yk
                d2 = dx * dx + dy * dy
                # written always, kept only if a partner (there is a slot per candidate): no
                # branch to mispredict on a test that goes either way about half the time
                idx[used] = j
                used += ((d2 < r2) | (loose & (d2 == r2))) & (everyone | (j > k))
        sort_segment(idx, lo, used)
        offsets[k + 1] = used
    return offsets, idx[:used]


@njit(cache=True)
def any_within(queries, points, grid, r2):
    """For each query point, whether some point lies within squared distance ``r2`` (``<=``);
    the distance is ``(queries[k] - points[j])`` squared and summed, x first."""
    x0, y0, side, nx, ny, start, items, xs, ys = grid
    inv = 1.0 / side
    found = np.zeros(queries.shape[0], dtype=np.bool_)
    for k in range(queries.shape[0]):
        xk = queries[k, 0]
        yk = queries[k, 1]
        gx0, gx1, gy0, gy1 = _neighbourhood(xk, yk, x0, y0, inv, nx, ny)
        for gy in range(gy0, gy1):
            row = gy * nx
            for p in range(start[row + gx0], start[row + gx1]):
                dx = xk - xs[p]
                dy = yk - ys[p]
                if dx * dx + dy * dy <= r2:
                    found[k] = True
                    break
            if found[k]:
                break
    return found
