"""Cell lists against all pairs: the same partners in the same order, the same areas bit for bit,
on random layouts and on the layouts where a grid goes wrong first: points exactly on cell
edges, pairs exactly at the range, coincident points, a swarm on one line."""

import numpy as np
import pytest

from metrics.cells import any_within, build_grid, partners_within
from metrics.coverage import CELL_MIN_N, covered_area, covered_area_all_pairs, covered_area_cells


def brute_partners(queries, points, r2, strict, after_self):
    """All pairs, with the kernels' expression: (p - q) squared and summed, x first."""
    dx = points[None, :, 0] - queries[:, None, 0]
    dy = points[None, :, 1] - queries[:, None, 1]
    d2 = dx * dx + dy * dy
    near = d2 < r2 if strict else d2 <= r2
    if after_self:
        near &= np.arange(len(points))[None, :] > np.arange(len(queries))[:, None]
    return [list(np.flatnonzero(row)) for row in near]


def as_lists(offsets, idx):
    return [list(idx[offsets[k]:offsets[k + 1]]) for k in range(len(offsets) - 1)]


def layouts(seed=0):
    """(name, points, reach): random, on cell edges, at the range, coincident, collinear."""
    rng = np.random.default_rng(seed)
    reach = 30.0
    yield "random", rng.uniform(0, 900, (700, 2)), reach
    yield "random, outside the arena too", rng.uniform(-50, 350, (300, 2)), reach
    grid = build_grid(np.array([[0.0, 0.0], [600.0, 600.0]]), reach)
    side = grid[2]
    k = rng.integers(0, 20, (400, 2))
    yield "exactly on cell edges", k * side, reach  # x0 = y0 = 0: every point on a cell corner
    base = rng.integers(100, 500, (150, 2)).astype(np.float64)  # whole metres: base + reach is exact
    angle = rng.uniform(0, 2 * np.pi, 150)
    ring = base + reach * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    axis = base + np.array([reach, 0.0])  # exactly reach apart along x: d2 == reach^2 exactly
    yield "pairs at the range", np.concatenate([base, ring, axis]), reach
    yield "coincident", np.repeat(rng.uniform(0, 200, (40, 2)), 4, axis=0), reach
    yield "on one line", np.stack([np.linspace(0, 3000, 500), np.full(500, 7.0)], axis=1), reach


@pytest.mark.parametrize("strict", [False, True])
def test_partners_are_those_of_all_pairs_in_ascending_order(strict):
    for name, points, reach in layouts():
        points = np.ascontiguousarray(points, dtype=np.float64)
        if name == "pairs at the range":
            d = points[None, :, :] - points[:, None, :]
            assert ((d ** 2).sum(axis=2) == reach * reach).sum() >= 300  # the layout does what it says
        grid = build_grid(points, reach)
        for after_self in (False, True):
            got = as_lists(*partners_within(points, points, grid, reach * reach, strict, after_self))
            assert got == brute_partners(points, points, reach * reach, strict, after_self), name
    # exactly at the range: included when not strict (<= r^2, as sensing and cr), excluded when strict
    pair = np.array([[10.0, 10.0], [40.0, 10.0]])
    grid = build_grid(pair, 30.0)
    assert as_lists(*partners_within(pair, pair, grid, 900.0, strict, True)) == [[] if strict else [1], []]


def test_queries_of_another_set_and_any_within():
    rng = np.random.default_rng(3)
    robots = rng.uniform(0, 500, (400, 2))
    targets = np.concatenate([rng.uniform(-20, 520, (400, 2)), robots[:20] + [15.0, 0.0]])
    grid = build_grid(robots, 15.0)
    got = as_lists(*partners_within(targets, robots, grid, 225.0, False, False))
    assert got == brute_partners(targets, robots, 225.0, False, False)
    assert list(any_within(targets, robots, grid, 225.0)) == [bool(row) for row in got]


def test_cell_list_coverage_equals_all_pairs_bit_for_bit():
    rng = np.random.default_rng(5)
    for name, points, _ in layouts(seed=5):
        for radius in (15.0, 7.5):
            size = 600.0
            points = np.ascontiguousarray(points, dtype=np.float64)
            assert covered_area_cells(points, radius, size) == covered_area_all_pairs(points, radius, size), name
    for n in (CELL_MIN_N, 500, 2000):
        size = 100.0 * np.sqrt(n / 12)
        points = rng.uniform(0, size, (n, 2))
        points[:10, 0] = 0.0  # on the walls, as clamped robots are
        points[10:20, 1] = size
        area = covered_area(points, 15.0, size)  # the cell path from CELL_MIN_N on
        assert area == covered_area_all_pairs(points, 15.0, size)
        assert 0 < area <= size * size


def test_observation_with_cells_counts_what_all_pairs_count():
    from metrics.observation import CELL_MIN_PAIRS, observed_fraction

    rng = np.random.default_rng(8)
    robots = rng.uniform(0, 900, (100, 2))
    targets = np.concatenate([rng.uniform(0, 900, (80, 2)), robots[:20] + [15.0, 0.0],
                              robots[20:30] + [15.000001, 0.0]])
    assert len(robots) * len(targets) >= CELL_MIN_PAIRS
    d = targets[:, None, :] - robots[None, :, :]
    expected = ((d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) <= 225.0).any(axis=1).sum() / len(targets)
    assert observed_fraction(robots, targets, 15.0) == expected
    assert observed_fraction(robots[:2], targets[:5], 15.0) == observed_fraction.py_func(robots[:2], targets[:5], 15.0)
