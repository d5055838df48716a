"""Observation, coverage, statistics, results, sweeps, plots, benchmarks."""

import world.numba_cache  # noqa: F401  (must precede every compiled function)
