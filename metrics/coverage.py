"""Coverage (eq. 2): area of the union of the robots' sensing discs inside the arena.

Method (exact): Green's theorem, area(R) = closed integral of x dy over the boundary of
R = (union of discs) ∩ [0, size]^2, traversed counter-clockwise.  The boundary consists of

* the arcs of each circle inside the square and outside every other disc.  For each circle
  the *covered* arcs (inside another disc, or beyond one of the four edge lines) are built in
  closed form, merged, and the uncovered remainder contributes pi r^2 minus the integral over
  the covered arcs; along an arc [a, b] x dy integrates to
  r cx (sin b - sin a) + r^2/2 ((b - a) + sin b cos b - sin a cos a);
* the pieces of the square's edges inside the union.  With the origin at the arena's corner,
  x dy vanishes on the bottom and top edges (dy = 0) and on the left edge (x = 0), so only the
  right edge x = size contributes: size * (length of the union of the discs' chords on it).

Arc end points are intersection points, so their sines and cosines come from algebra (one
square root per overlapping pair or edge crossing), never from trigonometry.  Arcs are
ordered by a monotone "pseudo-angle" (a division, no atan2).  The only transcendental call is
one atan2 per configuration: the covered arc lengths enter only through their sum L, so the
factors e^(i (b - a)) are multiplied up and L = atan2 of the product + 2 pi k, with k fixed
by a cheap approximation of L whose error is proven below pi (see `metrics.coverage_kernel.RUN_ERR`).  Isolated discs
inside the arena cost pi r^2 directly; isolated discs crossing the edges have a closed form.
Duplicate centres count once.

The result is exact up to floating point rounding (~1e-13 of the arena area at arena-scale
inputs).  tests/metrics/test_coverage.py checks it against closed forms, the square's
symmetries, and an independent row-by-row chord-union quadrature with a proven error bound
(worst difference 9e-6 of the arena, 5% of that bound).

API: `covered_area` (numba, one configuration; callable from njit code and Python),
`covered_areas` (numba, a batch into `out`), and `covered_fraction` (numpy-facing, any
leading batch shape).  In hot loops pass `work` to `covered_area` (an allocation costs
~80 ns) or give all trials of a step to `covered_areas` (~50 ns less again per
configuration).  Scratch memory is O(n^2) below CELL_MIN_N discs (work_rows(n) = 2 n^2 + 8 n
+ 1 rows of 6 floats); from there on each circle's overlapping discs are found with cell lists
(metrics.coverage_cells): O(n) memory whatever the discs overlap, O(n) time at a fixed
density, the same area bit for bit.
`python -m bench.coverage` prints a throughput benchmark; the kernel is in
metrics/coverage_kernel.py.
"""

import math

import numpy as np
from numba import njit

from metrics.coverage_cells import covered_area_cells
from metrics.coverage_kernel import CELL_MIN_N, COLS, NJIT, areas_kernel, work_rows

__all__ = ["CELL_MIN_N", "covered_area", "covered_area_all_pairs", "covered_area_cells", "covered_areas",
           "covered_fraction", "work_rows"]

_areas = njit(**NJIT)(areas_kernel)
# the same kernel inlined into covered_area: a call would cost ~90 ns of views and reference
# counting per configuration (inline="always" compiles only inside its callers: no cache)
_areas_inlined = njit(inline="always", error_model="numpy")(areas_kernel)


@njit(**NJIT)
def covered_area(centres, radius, size, work=None):
    """Exact area of (union of discs of `radius` at `centres` float64[n, 2]) ∩ [0, size]^2.

    The numerator of eq. 2 for one time step.  `work`: optional float64 scratch of shape
    (>= work_rows(n), 6), reused across calls to avoid an allocation each time.  Returns 0
    for n = 0, radius <= 0 or size <= 0; clamped to [0, size^2] against rounding.
    """
    n = centres.shape[0]
    r = float(radius)
    s = float(size)
    if n == 0 or not (r > 0.0) or not (s > 0.0):
        return 0.0
    if n >= CELL_MIN_N:
        return covered_area_cells(centres, r, s)
    rows = work_rows(n)
    if work is None:
        buf = np.empty((rows, COLS))
    else:
        if work.shape[0] < rows or work.shape[1] < COLS:
            raise ValueError("covered_area: work must have shape (>= work_rows(n), 6)")
        buf = work
    out = buf[rows - 1, 0:1]  # the last row is not used as scratch
    _areas_inlined(centres[np.newaxis, :, :], r, s, out, buf)
    return out[0]


@njit(**NJIT)
def covered_areas(centres, radius, size, out):
    """`covered_area` of each configuration centres[b] (float64[B, n, 2]) into out[B].

    One call per batch is cheaper per configuration than calls of `covered_area` (~40 ns).
    """
    if out.shape[0] < centres.shape[0]:
        raise ValueError("covered_areas: out must have one entry per configuration")
    n = centres.shape[1]
    r = float(radius)
    s = float(size)
    if n == 0 or not (r > 0.0) or not (s > 0.0):
        out[: centres.shape[0]] = 0.0
        return
    if n >= CELL_MIN_N:
        for b in range(centres.shape[0]):
            out[b] = covered_area_cells(centres[b], r, s)
        return
    _areas(centres, r, s, out, np.empty((work_rows(n), COLS)))


@njit(**NJIT)
def covered_area_all_pairs(centres, radius, size):
    """`covered_area` testing every pair of discs whatever n (O(n^2) scratch): the reference the
    cell-list path (covered_area_cells, used from CELL_MIN_N discs on) is checked against."""
    n = centres.shape[0]
    r = float(radius)
    s = float(size)
    if n == 0 or not (r > 0.0) or not (s > 0.0):
        return 0.0
    out = np.empty(1)
    _areas(centres.reshape((1, n, 2)), r, s, out, np.empty((n * (2 * n + 6) + 2 * n + 1, COLS)))
    return out[0]


def covered_fraction(centres, radius, size):
    """Fraction of the arena [0, size]^2 covered by discs of `radius` at `centres`.

    `centres` has shape (..., n, 2); the result has the leading shape (...) (a 0-d array for
    a single configuration), values in [0, 1].  Multiply by 100 for the paper's percentages.
    """
    c = np.asarray(centres, dtype=np.float64)
    if c.ndim < 2 or c.shape[-1] != 2:
        raise ValueError(f"centres must have shape (..., n, 2), got shape {c.shape}")
    radius = float(radius)
    size = float(size)
    if not (math.isfinite(radius) and radius >= 0.0):
        raise ValueError(f"radius must be finite and >= 0, got {radius}")
    if not (math.isfinite(size) and size > 0.0):
        raise ValueError(f"size must be finite and > 0, got {size}")
    if not np.all(np.isfinite(c)):
        raise ValueError("centres must be finite (no NaN or inf)")
    lead = c.shape[:-2]
    flat = np.ascontiguousarray(c.reshape((math.prod(lead),) + c.shape[-2:]))
    out = np.empty(flat.shape[0])
    covered_areas(flat, radius, size, out)
    out /= size * size
    np.clip(out, 0.0, 1.0, out=out)
    return out.reshape(lead)
