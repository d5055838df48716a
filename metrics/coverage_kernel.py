"""The arc machinery behind metrics.coverage: covered arcs of each circle, merged, and the
area kernel over a batch of configurations (see metrics.coverage for the method).

Split from the public API only to keep each file readable; nothing outside metrics.coverage
(and its tests) should need it.
"""

import math

from numba import njit

_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
COLS = 6
# Approximating an angle by (pi/2) * pseudo-angle errs by at most 0.0711146 rad (maximum of
# |(pi/2) sin t / (sin t + cos t) - t| on [0, pi/2], checked in the tests), so an arc length
# from two such values errs by at most this much:
RUN_ERR = 0.14223
# Approximate lengths are summed while their error bound stays below this (< pi), which makes
# the rounding to the right multiple of 2 pi certain.
CHUNK_ERR = 3.0
NJIT = {"cache": True, "error_model": "numpy"}


# From this many discs on, the overlapping discs are found with cell lists
# (metrics.coverage_cells: O(n) memory, O(n) time at a fixed density) instead of testing all
# n (n - 1) / 2 pairs in the caller's O(n^2) scratch; below it all pairs are faster
# (python -m bench.coverage --cells measures both: at density 12 per 100 x 100 m they cost
# the same at n = 128, cell lists win by 1.3x at 256 and by 8.6x at 1,000).
CELL_MIN_N = 128


@njit(cache=True)
def work_rows(n):
    """Rows of the float64 scratch array (work_rows(n), 6) that `covered_area` needs
    (callable from Python and njit code): O(n^2) below CELL_MIN_N discs, 1 from there on
    (the cell-list path allocates what the overlapping pairs need, O(n))."""
    if n >= CELL_MIN_N:
        return 1
    return n * (2 * n + 6) + 2 * n + 1


@njit(**NJIT)
def pseudo_angle(s, c):
    """Diamond angle of the unit vector (c, s): in [0, 4], increasing with its angle in
    [0, 2 pi), with d(pseudo)/d(angle) in [1/2, 1]."""
    p = s / (abs(s) + abs(c))
    if c >= 0.0:
        return p + 4.0 if p < 0.0 else p
    return 2.0 - p


@njit(**NJIT)
def _push_arc(buf, row, ta, tb, sa, ca, sb, cb):
    """Store the covered arc from (sin, cos) = (sa, ca) counter-clockwise to (sb, cb), with
    pseudo-angles ta, tb, in buf[row...]; an arc crossing angle 0 (tb < ta) is split there, so
    ordering by pseudo start is enough to merge.  Returns the rows used."""
    if tb < ta:
        buf[row, 0] = ta
        buf[row, 1] = 4.0
        buf[row, 2] = sa
        buf[row, 3] = ca
        buf[row, 4] = 0.0
        buf[row, 5] = 1.0
        buf[row + 1, 0] = 0.0
        buf[row + 1, 1] = tb
        buf[row + 1, 2] = 0.0
        buf[row + 1, 3] = 1.0
        buf[row + 1, 4] = sb
        buf[row + 1, 5] = cb
        return 2
    buf[row, 0] = ta
    buf[row, 1] = tb
    buf[row, 2] = sa
    buf[row, 3] = ca
    buf[row, 4] = sb
    buf[row, 5] = cb
    return 1


@njit(**NJIT)
def _arc_terms(sa, ca, sb, cb, cx, half_r):
    """Angle-free part of the x dy integral over one arc, divided by r."""
    return cx * (sb - sa) + half_r * (sb * cb - sa * ca)


@njit(**NJIT)
def _covered_arcs(buf, base, k, cx, half_r):
    """Merge the covered arcs buf[base:base + k] of one circle.

    Returns (sum of `_arc_terms`, Re and Im of the product of e^(i length) over the merged
    runs, pseudo-length total, number of runs).
    """
    if k == 1:
        sa = buf[base, 2]
        ca = buf[base, 3]
        sb = buf[base, 4]
        cb = buf[base, 5]
        return (_arc_terms(sa, ca, sb, cb, cx, half_r), cb * ca + sb * sa, sb * ca - cb * sa,
                buf[base, 1] - buf[base, 0], 1)
    end = base + k
    for p in range(base + 1, end):  # insertion sort on pseudo start: k is small
        q = p
        while q > base and buf[q - 1, 0] > buf[q, 0]:
            for c in range(COLS):
                tmp = buf[q - 1, c]
                buf[q - 1, c] = buf[q, c]
                buf[q, c] = tmp
            q -= 1
    terms = 0.0
    pseudo = 0.0
    zr = 1.0
    zi = 0.0
    runs = 0
    ta = buf[base, 0]
    tb = buf[base, 1]
    sa = buf[base, 2]
    ca = buf[base, 3]
    sb = buf[base, 4]
    cb = buf[base, 5]
    for q in range(base + 1, end + 1):
        if q < end and buf[q, 0] <= tb:  # overlapping or touching: extend the run
            if buf[q, 1] > tb:
                tb = buf[q, 1]
                sb = buf[q, 4]
                cb = buf[q, 5]
            continue
        terms += _arc_terms(sa, ca, sb, cb, cx, half_r)
        pseudo += tb - ta
        runs += 1
        er = cb * ca + sb * sa  # e^(i b) e^(-i a)
        ei = sb * ca - cb * sa
        zr, zi = zr * er - zi * ei, zr * ei + zi * er
        if q < end:
            ta = buf[q, 0]
            tb = buf[q, 1]
            sa = buf[q, 2]
            ca = buf[q, 3]
            sb = buf[q, 4]
            cb = buf[q, 5]
    return terms, zr, zi, pseudo, runs


@njit(**NJIT)
def _wrapped(raw, approx):
    """The angle raw + 2 pi k nearest to approx (|approx - true| < pi)."""
    return raw + _TWO_PI * round((approx - raw) / _TWO_PI)


@njit(inline="always", error_model="numpy")
def pair_arc(dx, dy, d2, four_r2, inv_two_r):
    """The covered arc of circle i inside circle j, for centres (dx, dy) = c_j - c_i apart with
    0 < d2 = dx^2 + dy^2 < four_r2: (ta, tb, sa, ca, sb, cb), its pseudo-angles and the (sin,
    cos) of its ends, counter-clockwise.  Seen from j the arc is `reflected`."""
    # tan of the half-angle of the arc inside j; >= sqrt(machine epsilon) since
    # d2 < four_r2, so no arc is too narrow for the pseudo-angle order
    tan_half = math.sqrt((four_r2 - d2) / d2)
    # the arc of i inside j runs between the two intersection points
    ca = (dx + dy * tan_half) * inv_two_r
    sa = (dy - dx * tan_half) * inv_two_r
    cb = (dx - dy * tan_half) * inv_two_r
    sb = (dy + dx * tan_half) * inv_two_r
    return pseudo_angle(sa, ca), pseudo_angle(sb, cb), sa, ca, sb, cb


@njit(inline="always", error_model="numpy")
def reflected(t):
    """The pseudo-angle of the opposite direction (angle + pi: pseudo-angle + 2, mod 4)."""
    return t - 2.0 if t >= 2.0 else t + 2.0


@njit(inline="always", error_model="numpy")
def _overlap(buf, state, i, j, dx, dy, d2, four_r2, inv_two_r):
    """Record the covered arcs of the overlapping pair i < j (d2 < four_r2): the arc of i inside
    j and the arc of j inside i, each in its circle's rows (from buf[state + ., 2])."""
    if buf[state + j, 1] != 0.0:
        return
    if d2 == 0.0:
        buf[state + j, 1] = 1.0  # duplicate centre: counted once, under index i
        return
    ta, tb, sa, ca, sb, cb = pair_arc(dx, dy, d2, four_r2, inv_two_r)
    ki = int(buf[state + i, 0])
    buf[state + i, 0] = ki + _push_arc(buf, int(buf[state + i, 2]) + ki, ta, tb, sa, ca, sb, cb)
    # seen from j the arc is the point reflection: angles + pi, pseudo-angles + 2
    kj = int(buf[state + j, 0])
    buf[state + j, 0] = kj + _push_arc(buf, int(buf[state + j, 2]) + kj, reflected(ta), reflected(tb),
                                       -sa, -ca, -sb, -cb)


@njit(inline="always", error_model="numpy")
def start_circles(centres, b, n, r, s, buf, state):
    """Reset each circle's arc count (column 0) and mark the discs that miss the open square
    (column 1); column 2, each circle's first arc row, is the caller's."""
    for i in range(n):
        cx = centres[b, i, 0]
        cy = centres[b, i, 1]
        buf[state + i, 0] = 0.0
        # a disc missing the open square is skipped (corner cases are settled by the arcs)
        buf[state + i, 1] = 0.0 if meets_square(cx, cy, r, s) else 1.0


@njit(inline="always", error_model="numpy")
def meets_square(cx, cy, r, s):
    """Whether the disc of radius r at (cx, cy) may meet the open square (0, s)^2 (its centre
    within r of it along each axis): a disc that does not is skipped."""
    return cx > -r and cx < s + r and cy > -r and cy < s + r


def areas_kernel(centres, r, s, out, buf):
    """Exact area of (union of discs) ∩ [0, s]^2 of each centres[b] (float64[B, n, 2]) into
    out[b]; r > 0, s > 0, buf: scratch of shape (>= work_rows(n), 6).  One loop over the batch
    keeps numba's per-call reference counting (~40 ns) out of the hot path.  Every pair of
    circles is tested (metrics.coverage_cells finds the overlapping pairs with cell lists)."""
    n = centres.shape[1]
    cap = 2 * n + 6  # arc rows per circle: 2 per neighbour, at most 8 for the edge lines
    edge = n * cap  # rows [edge, edge + m): chords on the right edge, sorted by start
    state = edge + n  # per circle: arc rows stored, 1 if skipped, first arc row
    four_r2 = 4.0 * r * r
    inv_two_r = 1.0 / (2.0 * r)
    for b in range(centres.shape[0]):
        start_circles(centres, b, n, r, s, buf, state)
        for i in range(n):
            buf[state + i, 2] = i * cap
        # covered arcs between overlapping pairs, computed once per pair
        for i in range(n):
            if buf[state + i, 1] != 0.0:
                continue
            xi = centres[b, i, 0]
            yi = centres[b, i, 1]
            for j in range(i + 1, n):
                dx = centres[b, j, 0] - xi
                dy = centres[b, j, 1] - yi
                d2 = dx * dx + dy * dy
                if d2 >= four_r2:
                    continue
                _overlap(buf, state, i, j, dx, dy, d2, four_r2, inv_two_r)
        out[b] = union_area(centres, b, n, r, s, buf, state, edge)


@njit(inline="always", error_model="numpy")
def circle_share(buf, base, k, cx, cy, r, s):
    """One live circle's part of the area, from the k covered arcs its overlaps left in
    buf[base:base + k] (in ascending order of the other disc; the rows after them take its
    edge arcs, at most 8).

    Returns (chord, lo, hi, whole, c_terms, c_zr, c_zi, c_pseudo, c_err): its chord [lo, hi]
    on the right edge x = s (chord 0: none; 1: an isolated disc's, added as it is; 2: one to
    merge with the others'), whether nothing else is to add (the whole disc, or no covered
    arc), and what `add_circle` adds."""
    two_r = 2.0 * r
    inv_r = 1.0 / r
    half_r = 0.5 * r
    c_terms = 0.0
    c_zr = 1.0
    c_zi = 0.0
    c_pseudo = 0.0
    c_err = 0.0
    chord = 0
    lo = hi = 0.0
    if k == 0 and two_r <= s and cx >= 0.0 and cx <= s and cy >= 0.0 and cy <= s:
        # Isolated disc centred in the arena: at most one x edge and one y edge, each
        # cutting an arc of half-angle beta <= pi/2 (cos beta = c, sin beta = w).
        right = cx > s - r
        top = cy > s - r
        ex = cx < r or right
        ey = cy < r or top
        if not (ex or ey):
            return chord, lo, hi, True, c_terms, c_zr, c_zi, c_pseudo, c_err  # the whole disc
        p_x = 0.0
        q_y = 1.0
        sx0 = cx0 = sx1 = cx1 = 0.0
        sy0 = cy0 = sy1 = cy1 = 0.0
        # u < r gives w >= sqrt(2 eps): no arc is too narrow for the pseudo-angle order
        if ex:
            u = s - cx if right else cx
            c = u * inv_r
            w = math.sqrt((r - u) * (r + u)) * inv_r
            if right:  # arc centred at angle 0
                sx0 = -w
                cx0 = c
                sx1 = w
                cx1 = c
                lo = max(cy - w * r, 0.0)
                hi = min(cy + w * r, s)
                if hi > lo:
                    chord = 1
            else:  # centred at angle pi
                sx0 = w
                cx0 = -c
                sx1 = -w
                cx1 = -c
            c_terms += _arc_terms(sx0, cx0, sx1, cx1, cx, half_r)
            c_zr = c * c - w * w  # e^(2 i beta)
            c_zi = 2.0 * c * w
            p_x = w / (w + c)  # pseudo half-length
            c_pseudo += 2.0 * p_x
            c_err += RUN_ERR
        if ey:
            u = s - cy if top else cy
            c = u * inv_r
            w = math.sqrt((r - u) * (r + u)) * inv_r
            if top:  # centred at angle pi/2
                sy0 = c
                cy0 = w
                sy1 = c
                cy1 = -w
            else:  # centred at angle 3 pi/2
                sy0 = -c
                cy0 = -w
                sy1 = -c
                cy1 = w
            c_terms += _arc_terms(sy0, cy0, sy1, cy1, cx, half_r)
            fr = c * c - w * w
            fi = 2.0 * c * w
            c_zr, c_zi = c_zr * fr - c_zi * fi, c_zr * fi + c_zi * fr
            q_y = c / (c + w)  # pseudo distance of the arc start from the axis
            c_pseudo += 2.0 - 2.0 * q_y
            c_err += RUN_ERR
        if ex and ey and p_x > q_y:
            # Both arcs reach beyond the corner and overlap there: subtract the doubly
            # covered arc, from the later arc's start to the earlier arc's end (going
            # counter-clockwise the x arc comes first iff right == top).  Its
            # pseudo-length is p_x - q_y for all four corners.
            if right == top:
                sa = sy0
                ca = cy0
                sb = sx1
                cb = cx1
            else:
                sa = sx0
                ca = cx0
                sb = sy1
                cb = cy1
            c_terms -= _arc_terms(sa, ca, sb, cb, cx, half_r)
            fr = cb * ca + sb * sa  # e^(-i (b - a))
            fi = cb * sa - sb * ca
            c_zr, c_zi = c_zr * fr - c_zi * fi, c_zr * fi + c_zi * fr
            c_pseudo -= p_x - q_y
            c_err += RUN_ERR
        return chord, lo, hi, False, c_terms, c_zr, c_zi, c_pseudo, c_err
    if cx < r or cx > s - r or cy < r or cy > s - r:
        # covered arcs beyond the edge lines at signed distance u; cos beta = u / r
        u = cx  # x < 0: centred at angle pi
        if u < r:
            w = math.sqrt((r - u) * (r + u)) * inv_r
            c = -u * inv_r
            p = w / (w + abs(c))
            if c >= 0.0:
                k += _push_arc(buf, base + k, p, 4.0 - p, w, c, -w, c)
            else:
                k += _push_arc(buf, base + k, 2.0 - p, 2.0 + p, w, c, -w, c)
        u = s - cx  # x > size: centred at angle 0
        if u < r:
            w = math.sqrt((r - u) * (r + u)) * inv_r
            c = u * inv_r
            p = w / (w + abs(c))
            if c >= 0.0:
                k += _push_arc(buf, base + k, 4.0 - p, p, -w, c, w, c)
            else:
                k += _push_arc(buf, base + k, 2.0 + p, 2.0 - p, -w, c, w, c)
        u = cy  # y < 0: centred at angle 3 pi/2
        if u < r:
            w = math.sqrt((r - u) * (r + u)) * inv_r
            c = -u * inv_r
            p = c / (abs(c) + w)
            k += _push_arc(buf, base + k, 2.0 - p, p + 4.0 if p < 0.0 else p,
                           c, -w, c, w)
        u = s - cy  # y > size: centred at angle pi/2
        if u < r:
            w = math.sqrt((r - u) * (r + u)) * inv_r
            c = u * inv_r
            p = c / (abs(c) + w)
            k += _push_arc(buf, base + k, p + 4.0 if p < 0.0 else p, 2.0 - p,
                           c, w, c, -w)
        u = s - cx  # the chord on the right edge
        if u > -r and u < r:
            h = math.sqrt((r - u) * (r + u))
            lo = max(cy - h, 0.0)
            hi = min(cy + h, s)
            if hi > lo:
                chord = 2
    if k == 0:
        return chord, lo, hi, True, c_terms, c_zr, c_zi, c_pseudo, c_err  # defensive: there is an arc
    c_terms, c_zr, c_zi, c_pseudo, runs = _covered_arcs(buf, base, k, cx, half_r)
    return chord, lo, hi, False, c_terms, c_zr, c_zi, c_pseudo, RUN_ERR * runs


@njit(inline="always", error_model="numpy")
def insert_chord(rows, at, m, lo, hi):
    """Insert the chord [lo, hi] into the m chords rows[at:at + m] kept sorted by their lower
    end (after those with an equal one); returns m + 1."""
    q = m
    while q > 0 and rows[at + q - 1, 0] > lo:
        rows[at + q, 0] = rows[at + q - 1, 0]
        rows[at + q, 1] = rows[at + q - 1, 1]
        q -= 1
    rows[at + q, 0] = lo
    rows[at + q, 1] = hi
    return m + 1


@njit(inline="always", error_model="numpy")
def chords_length(rows, at, m, total):
    """``total`` plus the length of the union of the m sorted chords rows[at:at + m] (each run
    added in turn)."""
    if m == 0:
        return total
    lo = rows[at, 0]
    hi = rows[at, 1]
    for q in range(1, m):
        if rows[at + q, 0] <= hi:
            hi = max(hi, rows[at + q, 1])
        else:
            total += hi - lo
            lo = rows[at + q, 0]
            hi = rows[at + q, 1]
    return total + (hi - lo)


@njit(inline="always", error_model="numpy")
def add_circle(length, zr, zi, approx, err, c_zr, c_zi, c_pseudo, c_err):
    """Fold one circle's covered length (its e^(i length) c_zr + i c_zi, pseudo-length and error
    bound) into the running (length, zr, zi, approx, err): the chunked products of
    metrics.coverage's method, one atan2 per chunk."""
    if c_err > CHUNK_ERR:
        # Too many runs for the approximation: this circle's covered length alone, its
        # 2 pi ambiguity settled by the pseudo-length P (true length in [P, 2P], and the
        # uncovered length in [4 - P, 2 (4 - P)]).
        c_len = math.atan2(c_zi, c_zr)
        if c_len < 0.0:
            c_len += _TWO_PI
        if c_pseudo > 2.0:
            if c_len < 1.0:
                c_len += _TWO_PI
        elif c_len > _TWO_PI - 1.0:
            c_len -= _TWO_PI
        return length + c_len, zr, zi, approx, err
    if err + c_err > CHUNK_ERR:
        length += _wrapped(math.atan2(zi, zr), approx)
        zr = 1.0
        zi = 0.0
        approx = 0.0
        err = 0.0
    zr, zi = zr * c_zr - zi * c_zi, zr * c_zi + zi * c_zr
    return length, zr, zi, approx + _HALF_PI * c_pseudo, err + c_err


@njit(inline="always", error_model="numpy")
def total_area(live, terms, length, zr, zi, approx, err, edge_len, r, s):
    """Green's theorem: live pi r^2 minus the integral over the covered arcs, plus s times the
    length of the right edge x = s inside the union (traversed upwards), clamped to [0, s^2]."""
    if err > 0.0:
        length += _wrapped(math.atan2(zi, zr), approx)
    total = live * math.pi * r * r - r * terms - 0.5 * r * r * length
    total += s * edge_len
    return min(max(total, 0.0), s * s)


@njit(inline="always", error_model="numpy")
def union_area(centres, b, n, r, s, buf, state, edge):
    """The area of configuration b from its circles' covered arcs (recorded in buf by the pair
    search): Green's theorem over the uncovered arcs and the right edge's chords."""
    live = 0  # circles counted as pi r^2 before subtracting their covered arcs
    terms = 0.0  # sum of _arc_terms over all covered runs
    length = 0.0  # exact covered arc length of the flushed chunks
    zr = 1.0  # product of e^(i length) over the current chunk
    zi = 0.0
    approx = 0.0  # approximate covered length of the current chunk
    err = 0.0  # bound on |approx - true length| of the current chunk
    edge_len = 0.0  # right-edge chord length of isolated discs (disjoint from all others)
    m = 0  # rows [edge, edge + m): the other chords on the right edge, sorted by start
    for i in range(n):
        if buf[state + i, 1] != 0.0:
            continue
        live += 1
        chord, lo, hi, whole, c_terms, c_zr, c_zi, c_pseudo, c_err = circle_share(
            buf, int(buf[state + i, 2]), int(buf[state + i, 0]), centres[b, i, 0], centres[b, i, 1], r, s)
        if chord == 1:
            edge_len += hi - lo
        elif chord == 2:
            m = insert_chord(buf, edge, m, lo, hi)
        if whole:
            continue
        terms += c_terms
        length, zr, zi, approx, err = add_circle(length, zr, zi, approx, err, c_zr, c_zi, c_pseudo, c_err)
    return total_area(live, terms, length, zr, zi, approx, err, chords_length(buf, edge, m, edge_len), r, s)
