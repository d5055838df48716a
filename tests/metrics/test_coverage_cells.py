"""The cell-list coverage kernel (one circle at a time, its partners from the grid) against the
all-pairs kernel, bit for bit, where its bookkeeping differs most from the pair loop's:
duplicate centres in every index order, centres whose squared distance underflows to 0,
discs that miss the square, crowds where every disc overlaps every other, and the memory it
allocates."""

import numpy as np
import pytest

from metrics.cells import build_grid
from metrics.coverage import covered_area_all_pairs, covered_area_cells
from metrics.coverage_cells import cells_memory


def same_bits(points, radius, size):
    points = np.ascontiguousarray(points, dtype=np.float64)
    cells = covered_area_cells(points, radius, size)
    pairs = covered_area_all_pairs(points, radius, size)
    return np.float64(cells).view(np.int64) == np.float64(pairs).view(np.int64), cells, pairs


@pytest.mark.parametrize("seed", range(6))
def test_duplicates_in_any_index_order_are_counted_once_as_all_pairs_counts_them(seed):
    rng = np.random.default_rng(seed)
    base = rng.uniform(-20.0, 320.0, (120, 2))
    # each place taken 1-4 times, the copies shuffled among the others: a duplicate may come
    # before or after the discs it overlaps, and after another copy of itself
    copies = rng.integers(1, 5, len(base))
    points = np.repeat(base, copies, axis=0)
    points = points[rng.permutation(len(points))]
    ok, cells, pairs = same_bits(points, 15.0, 300.0)
    assert ok, (cells, pairs)
    # the same union as the places taken once (up to rounding: another summation)
    assert cells == pytest.approx(covered_area_all_pairs(np.ascontiguousarray(base), 15.0, 300.0), rel=1e-12)


def test_a_squared_distance_that_underflows_counts_as_a_duplicate_as_in_all_pairs():
    rng = np.random.default_rng(11)
    near_zero = np.array([[0.0, 0.0], [1e-170, 0.0], [0.0, 3e-171], [2e-200, 2e-200], [30.0, 0.0]])
    points = np.concatenate([near_zero, rng.uniform(0.0, 200.0, (300, 2)), near_zero[::-1]])
    points = points[rng.permutation(len(points))]
    ok, cells, pairs = same_bits(points, 15.0, 200.0)
    assert ok, (cells, pairs)


def test_crowds_edges_and_discs_outside_give_the_all_pairs_bits():
    rng = np.random.default_rng(4)
    cases = [
        (rng.uniform(40.0, 60.0, (400, 2)), 15.0, 100.0),  # every disc overlaps every other
        (rng.uniform(-40.0, 140.0, (500, 2)), 15.0, 100.0),  # many miss the square
        (np.stack([rng.uniform(0, 600, 400), np.zeros(400)], axis=1), 15.0, 600.0),  # on the wall
        (rng.uniform(0.0, 600.0, (400, 2)), 400.0, 600.0),  # discs wider than the arena's half
        (np.array([[5.0, 5.0]]), 15.0, 100.0),
        (np.empty((0, 2)), 15.0, 100.0),
    ]
    for points, radius, size in cases:
        ok, cells, pairs = same_bits(points, radius, size)
        assert ok, (len(points), radius, cells, pairs)


def test_its_memory_is_linear_in_the_discs_whatever_they_overlap():
    # the busiest circle's rows, not rows per overlapping pair: 10,000 discs in a 100 m arena
    # (millions of overlapping pairs) are charged as if spread out, and the grid it builds
    # there has no more cells than cells_memory counts
    n = 10_000
    allocated, touched = cells_memory(n)
    assert touched < allocated < 300 * n
    assert cells_memory(2 * n)[0] < 2.01 * allocated
    for size in (100.0, 1e4, 1e6):
        grid = build_grid(np.random.default_rng(0).uniform(0, size, (n, 2)), 30.0)
        assert grid[3] * grid[4] <= 4 * n + 1
    # and the area comes out exact there too
    crowd = np.random.default_rng(1).uniform(0, 100, (2000, 2))
    ok, cells, pairs = same_bits(crowd, 15.0, 100.0)
    assert ok and cells == pytest.approx(1e4)
