"""The ideal engine's step for large swarms: neighbours and sensed targets as lists, O(n) per tick.

On the disc radio nobody hears beyond ``cr`` and nobody senses beyond ``sr``, so instead of the
all-pairs tables of a tick (known[n, n], sensed[n, m]) each robot gets two short lists, found
with cell lists (metrics.cells): the robots whose responses it hears this tick
(world.neighbour_lists.heard_lists: the same draws, counters and outcome as
world.network.known_neighbours) and the targets within ``sr`` (the distance expression of
metrics.observation.sensed_targets), both in ascending id order. For its force the robot's
neighbours and targets are copied into small scratch buffers and handed to the SAME
swarm.control.control_force with every row valid. control_force skips the rows a mask leaves
out and sums the others in row order, so the gathered rows give the very sums of the
all-pairs call: the force is bit for bit the same (tests/world/test_local_step.py).

It covers memory 0 on the disc radio (the engine's ``direct`` case: a robot uses exactly this
tick's responses), perfect, lossy, late, bursty or delay-table networks and every strategy.
Elsewhere (memory >= 1, the soft radio, run_ideal(estimates=True)) the engine keeps its
all-pairs tables. The bursty link model keeps its n x n table of link states (one bit per
directed link, advanced every tick for every pair): only when that model is selected.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from metrics.cells import build_grid, partners_within
from swarm.control import ACMOMMT, LOCAL, control_force
from world.neighbour_lists import heard_lists

# control_force itself, compiled into local_force instead of called: a call costs more than the
# few neighbours and targets a robot has at the paper's density (the same source, the same
# arithmetic in the same order: tests/world/test_local_step.py compares both steps bit for bit).
_control_force_inlined = njit(inline="always")(control_force.py_func)

# From this many robots on the engine takes the local step where it applies (run_ideal(cells=None)):
# where the two steps cost the same CPU per robot-step at the paper's density, between n = 48 and
# 96 (python -m bench.scaling --crossover; BENCHMARKS.md, "Scaling").
LOCAL_MIN_N = 64


@njit(cache=True)
def local_lists(robot_pos, target_pos, bad, key, tick, npar, table, counters, sensing_radius):
    """This tick's lists: (heard_offsets, heard, sensed_offsets, sensed), CSR over robots.

    Robot i hears the responses of heard[heard_offsets[i]:heard_offsets[i + 1]] (as
    known_neighbours(...)[i], counters incremented alike) and senses the targets
    sensed[sensed_offsets[i]:sensed_offsets[i + 1]] (as sensed_targets(...)[i]), ascending.
    """
    grid = build_grid(robot_pos, npar.comm_radius)
    heard_offsets, heard = heard_lists(robot_pos, grid, bad, key, tick, npar, table, counters)
    n = robot_pos.shape[0]
    if target_pos.shape[0] == 0:
        return heard_offsets, heard, np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    targets = build_grid(target_pos, sensing_radius)
    sensed_offsets, sensed = partners_within(robot_pos, target_pos, targets,
                                             sensing_radius * sensing_radius, False, False)
    return heard_offsets, heard, sensed_offsets, sensed


@njit(cache=True)
def observed_rows_needed(heard_offsets, sensed_offsets, cp):
    """(neighbours, sensed targets): the most of each any robot has this tick, the shape
    A-CMOMMT's observed rows need ((0, 0) for the strategies that do not read them)."""
    if cp.strategy != ACMOMMT and cp.strategy != LOCAL:
        return 0, 0
    most_heard = 0
    most_sensed = 0
    for i in range(heard_offsets.shape[0] - 1):
        most_heard = max(most_heard, heard_offsets[i + 1] - heard_offsets[i])
        most_sensed = max(most_sensed, sensed_offsets[i + 1] - sensed_offsets[i])
    return most_heard, most_sensed


@njit(inline="always")
def local_force(i, robot_pos, robot_vel, target_pos, heard_offsets, heard, sensed_offsets, sensed,
                search_heading, cp, nbr, tgt, observed, valid):
    """Robot i's control_force from its lists (local_lists): neighbours and sensed targets
    gathered into the scratch rows nbr (float[>= n, 2]), tgt (float[>= m, 2]) and, for
    A-CMOMMT, observed (bool[>= observed_rows_needed], 2-d); valid: bool[>= max(n, m)], all True.
    """
    h0 = heard_offsets[i]
    k = heard_offsets[i + 1] - h0
    s0 = sensed_offsets[i]
    q = sensed_offsets[i + 1] - s0
    for a in range(k):
        j = heard[h0 + a]
        nbr[a, 0] = robot_pos[j, 0]
        nbr[a, 1] = robot_pos[j, 1]
    for b in range(q):
        l = sensed[s0 + b]
        tgt[b, 0] = target_pos[l, 0]
        tgt[b, 1] = target_pos[l, 1]
    acmommt = cp.strategy == ACMOMMT or cp.strategy == LOCAL
    rows = observed[:k, :q] if acmommt else observed[:0, :0]  # read by A-CMOMMT only
    if acmommt:
        # What each neighbour reports observing, of robot i's sensed targets (the all-pairs
        # step reads its sensed rows, the same expression: metrics.observation.sensed_targets).
        r2 = cp.sensing_radius * cp.sensing_radius
        for a in range(k):
            j = heard[h0 + a]
            for b in range(q):
                l = sensed[s0 + b]
                dx = target_pos[l, 0] - robot_pos[j, 0]
                dy = target_pos[l, 1] - robot_pos[j, 1]
                rows[a, b] = dx * dx + dy * dy <= r2
    return _control_force_inlined(robot_pos[i], robot_vel[i], nbr[:k], valid[:k], rows, tgt[:q], valid[:q],
                                  search_heading, cp)
