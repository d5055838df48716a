"""Named random streams of one scenario seed, as counter-based draws.

A trial's seed is split once with ``numpy.random.SeedSequence(seed, spawn_key=(trial,))``
into three 64-bit keys: the world's (initial placement, target headings and speeds), the
robots' (each robot's random search) and the network's (loss, latency). Every random number
is then :func:`draw` of (key, a, b, c, d): a hash of its own coordinates, needing no state
and no order. The ideal engine, the broker and each robot agent therefore compute the same
numbers independently, and a stream never depends on how many robots or targets exist or
on who draws first.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

# Coordinates of world draws: draw(world_key, entity, id, component, 0).
ROBOT, TARGET = 0, 1
POS_X, POS_Y, HEADING, SPEED = 0, 1, 2, 3

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


class TrialKeys(NamedTuple):
    """The three stream keys of one trial."""

    world: int
    robots: int
    network: int


def trial_keys(seed: int, trial: int) -> TrialKeys:
    """Keys of trial ``trial`` of scenario seed ``seed``."""
    state = np.random.SeedSequence(seed, spawn_key=(trial,)).generate_state(3, np.uint64)
    return TrialKeys(int(state[0]), int(state[1]), int(state[2]))


@njit(cache=True, inline="always")
def _mix64(z):
    # splitmix64 finaliser: a bijective avalanche on 64-bit words
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


# One signature for every caller: called with literal coordinates, numba compiled a copy per
# combination of constants (18 in the ideal engine alone); the conversion to it is exact.
@njit("float64(uint64, int64, int64, int64, int64)", cache=True)
def draw(key, a, b, c, d) -> float:
    """Uniform in [0, 1) (53 bits) from a key and four non-negative integer coordinates."""
    z = np.uint64(key)
    z = _mix64(z ^ (np.uint64(a) * _GOLDEN))
    z = _mix64(z ^ (np.uint64(b) * _GOLDEN + np.uint64(1)))
    z = _mix64(z ^ (np.uint64(c) * _GOLDEN + np.uint64(2)))
    z = _mix64(z ^ (np.uint64(d) * _GOLDEN + np.uint64(3)))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)
