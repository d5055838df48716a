"""Throughput of metrics.coverage: ``python -m bench.coverage``.

Configurations per second of ``covered_areas`` (one batch call) and ``covered_area`` (one
call per configuration from compiled code), on uniform random and "spread" layouts.

``python -m bench.coverage --cells`` times, instead, both ways of finding the overlapping
discs at the paper's density (12 per 100 x 100 m: the arena grows with n): every pair
(``covered_area_all_pairs``) and cell lists (``covered_area_cells``); the crossover sets
metrics.coverage_kernel.CELL_MIN_N.
"""

import argparse
import math
import sys
import time

import numpy as np
from numba import njit

from metrics.coverage import covered_area, covered_area_all_pairs, covered_area_cells, covered_areas, work_rows


def spread_positions(rng, count, n, min_distance, size):
    """`count` configurations of n centres in [0, size]^2 at pairwise distances >= min_distance
    (random sequential addition): a stand-in for robots that keep apart."""
    out = np.empty((count, n, 2))
    for k in range(n):
        todo = np.arange(count)
        while todo.size:
            p = rng.uniform(0.0, size, size=(todo.size, 2))
            d2 = ((out[todo, :k] - p[:, None, :]) ** 2).sum(axis=-1)
            ok = (d2 >= min_distance**2).all(axis=1)
            out[todo[ok], k] = p[ok]
            todo = todo[~ok]
    return out


def bench(n_configs=200_000, radius=15.0, size=100.0, seed=0, file=sys.stdout):
    """Print configurations per second of `covered_areas` (one batch call) and `covered_area`
    (one call per configuration from njit code): n = 6 and 12 at uniform random positions, and
    n = 6 "spread" (pairwise distances >= 25, i.e. robots keeping apart: ~1.2 overlapping pairs
    and ~4 edge crossings per configuration at radius 15)."""
    rng = np.random.default_rng(seed)
    out = np.empty(n_configs)
    workloads = (("random", 6, rng.uniform(0.0, size, size=(n_configs, 6, 2))),
                 ("random", 12, rng.uniform(0.0, size, size=(n_configs, 12, 2))),
                 ("spread", 6, spread_positions(rng, n_configs, 6, 25.0, size)))
    for label, n, centres in workloads:
        covered_areas(centres[:4], radius, size, out[:4])  # compile / load the cache
        _one_by_one(centres[:4], radius, size, out[:4])
        for name, fn in (("covered_areas (batch)", covered_areas),
                         ("covered_area (per call)", _one_by_one)):
            best = math.inf
            for _ in range(5):
                t0 = time.thread_time()
                fn(centres, radius, size, out)
                best = min(best, time.thread_time() - t0)
            print(f"{label} n={n:2d} radius={radius:g} size={size:g} {name:24s}: "
                  f"{n_configs / best:10,.0f} configurations/s ({best / n_configs * 1e9:5.0f} ns"
                  f" each; best of 5, thread CPU time, over {n_configs:,})", file=file)


@njit(cache=True)
def _one_by_one(centres, radius, size, out):
    work = np.empty((work_rows(centres.shape[1]), 6))
    for b in range(centres.shape[0]):
        out[b] = covered_area(centres[b], radius, size, work)


def bench_cells(sizes=(6, 12, 32, 64, 128, 256, 1000, 4000), radius=15.0, density=12.0, seed=0,
                file=sys.stdout):
    """Microseconds per call of all pairs and cell lists at ``density`` discs per 100 x 100 m
    (uniform random centres; best of 5 runs of at least 20,000 discs, thread CPU time)."""
    rng = np.random.default_rng(seed)
    for n in sizes:
        size = 100.0 * math.sqrt(n / density)
        centres = rng.uniform(0.0, size, size=(max(1, 20_000 // n), n, 2))
        times = []
        for fn in (covered_area_all_pairs, covered_area_cells):
            fn(centres[0], radius, size)  # compile / load the cache
            best = math.inf
            for _ in range(5):
                t0 = time.thread_time()
                for c in centres:
                    fn(c, radius, size)
                best = min(best, time.thread_time() - t0)
            times.append(best / len(centres) * 1e6)
        print(f"n={n:5d} arena {size:7.1f} m: all pairs {times[0]:9.1f} us, cell lists {times[1]:9.1f} us "
              f"per configuration ({times[0] / times[1]:.2f}x)", file=file)


def main(argv: list[str] | None = None) -> int:
    """Parse the flags (``--help`` prints them and runs nothing) and run the chosen benchmark."""
    p = argparse.ArgumentParser(prog="python -m bench.coverage", description=__doc__.splitlines()[0])
    p.add_argument("--cells", action="store_true",
                   help="time all pairs against cell lists at the paper's density instead")
    args = p.parse_args(argv)
    bench_cells() if args.cells else bench()
    return 0


if __name__ == "__main__":
    sys.exit(main())
