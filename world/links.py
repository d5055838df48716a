"""Which messages got through, tick by tick, replayed from a recorded trajectory.

Every delivery decision is a counter-based draw of (network key, tick, sender, receiver,
kind) applied to the positions at the tick's start (world.network), so the links of a
recorded run can be recomputed afterwards with the very functions the engines used: the
ideal engine's run, and the networked engine's in virtual time, which equals it bit for bit.
Pictures use this to draw who heard whom without the engines keeping an n x n matrix per
tick.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from world.config import Scenario
from world.engine import initial_world
from world.network import COUNTER_NAMES, advance_links, delay_table, known_neighbours, network_params, within_range


@njit(cache=True)
def _replay(robot_track, key, p, table, heard, in_range):
    steps = robot_track.shape[0] - 1
    n = robot_track.shape[1]
    bad = np.zeros((n, n), dtype=np.bool_)
    known = np.zeros((n, n), dtype=np.bool_)
    arrival = np.zeros((n, n))
    counters = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
    r2 = p.comm_radius * p.comm_radius
    for t in range(steps):
        pos = robot_track[t]
        advance_links(bad, key, t, p)
        known_neighbours(pos, bad, key, t, p, table, known, arrival, counters)
        heard[t] = known
        for i in range(n):
            for j in range(n):
                in_range[t, i, j] = i != j and within_range(pos, i, j, r2)


def replay_links(s: Scenario, trial: int, robot_track: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(heard, in_range), both bool[steps, n, n]: heard[t, i, j] when robot i learned robot j's
    position at tick t (request and response delivered by i's decision point; a late response a
    robot's memory keeps for later is not counted), in_range[t, i, j] when j was within cr of i.
    ``robot_track`` is float[steps+1, n, 2] of trial ``trial``."""
    track = np.ascontiguousarray(robot_track, dtype=np.float64)
    steps, n = track.shape[0] - 1, track.shape[1]
    if n != s.robots:
        raise ValueError(f"robot_track has {n} robots, the scenario {s.robots}")
    heard = np.zeros((steps, n, n), dtype=np.bool_)
    in_range = np.zeros((steps, n, n), dtype=np.bool_)
    key = np.uint64(initial_world(s.replace(trials=1), trial).network_key)
    _replay(track, key, network_params(s), delay_table(s), heard, in_range)
    return heard, in_range
