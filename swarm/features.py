"""A robot's observation for a learned policy: one fixed-shape row from what the robot knows.

The learning environment (learn.batch) and a networked robot agent (runtime.robot) both build
the row with :func:`robot_features`, from the same numbers (its own state, the targets it
senses, the neighbours its memory lets it use, as swarm.memory.estimate gives them), so a
policy sees the same row in both engines bit for bit. Layout (``observation_size``):

====================  =====================================================================
columns               meaning
====================  =====================================================================
0, 1                  own position / arena_size (in [0, 1])
2, 3                  own velocity / robot_max_speed (in [-1, 1])
4 .. 4 + 3 K_t        K_t target slots, nearest first: (dx, dy) / sensing_radius, mask
.. + 6 K_r            K_r neighbour slots, nearest first: (dx, dy) / comm_radius of the
                      estimated position, the report's (vx, vy) / robot_max_speed,
                      age / (memory + 1) (0: this tick's response), mask
last                  tick / steps (the mission's time, in [0, 1))
====================  =====================================================================

Empty slots are all zero (mask 0). "Nearest" is by squared distance, ties to the lower row
(ascending id), so the choice does not depend on how the rows were gathered.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

TARGET_COLUMNS = 3
NEIGHBOUR_COLUMNS = 6


class FeatureParams(NamedTuple):
    """Scalars of the observation row, in a form compiled code can take."""

    max_targets: int  # K_t
    max_neighbours: int  # K_r
    arena_size: float
    max_speed: float
    sensing_radius: float
    comm_radius: float
    age_scale: float  # memory + 1
    steps: int


def feature_params(scenario, max_targets: int, max_neighbours: int) -> FeatureParams:
    """FeatureParams of a validated Scenario with K_t, K_r slots."""
    return FeatureParams(int(max_targets), int(max_neighbours), float(scenario.arena_size),
                         float(scenario.robot_max_speed), float(scenario.sensing_radius),
                         float(scenario.comm_radius), float(scenario.memory + 1), int(scenario.steps))


def observation_size(max_targets: int, max_neighbours: int) -> int:
    """Length of the row for K_t target and K_r neighbour slots."""
    return 4 + TARGET_COLUMNS * max_targets + NEIGHBOUR_COLUMNS * max_neighbours + 1


@njit(cache=True, inline="always")
def _nearest(x, y, pos, mask, k, rows, d2s) -> int:
    """The (at most) k masked rows of pos nearest (x, y) into rows[:count], in (d2, row) order,
    their squared distances in d2s; returns count. One pass with an insertion into the k slots:
    rows come in ascending order, so a tie keeps the row already there (the lower one)."""
    count = 0
    for j in range(pos.shape[0]):
        if not mask[j]:
            continue
        dx = pos[j, 0] - x
        dy = pos[j, 1] - y
        d2 = dx * dx + dy * dy
        if not d2 < np.inf:
            continue  # never nearest (nor NaN)
        if count < k:
            p = count
            count += 1
        elif k > 0 and d2 < d2s[k - 1]:
            p = k - 1
        else:
            continue
        while p > 0 and d2s[p - 1] > d2:
            rows[p] = rows[p - 1]
            d2s[p] = d2s[p - 1]
            p -= 1
        rows[p] = j
        d2s[p] = d2
    return count


@njit(cache=True)
def robot_features(x, y, vx, vy, tgt_pos, tgt_mask, nbr_pos, nbr_vel, nbr_age, nbr_mask, tick, fp, out) -> None:
    """Fill ``out`` (float[observation_size]) with one robot's row (layout in the module doc).

    (x, y), (vx, vy): own state; tgt_pos: float[l, 2] with tgt_mask: bool[l] (sensed);
    nbr_pos, nbr_vel: float[k, 2], nbr_age: int[k], nbr_mask: bool[k] (usable neighbours).
    """
    slots = max(fp.max_targets, fp.max_neighbours, 1)
    robot_features_into(x, y, vx, vy, tgt_pos, tgt_mask, nbr_pos, nbr_vel, nbr_age, nbr_mask, tick, fp,
                        np.empty(slots, dtype=np.int64), np.empty(slots), out)


@njit(cache=True, inline="always")
def robot_features_into(x, y, vx, vy, tgt_pos, tgt_mask, nbr_pos, nbr_vel, nbr_age, nbr_mask, tick, fp, rows, d2s,
                        out) -> None:
    """:func:`robot_features` with its scratch given (rows: int64[>= max(K_t, K_r)], d2s: float[same]),
    for a caller that fills many rows without allocating."""
    out[:] = 0.0
    out[0] = x / fp.arena_size
    out[1] = y / fp.arena_size
    out[2] = vx / fp.max_speed
    out[3] = vy / fp.max_speed
    c = 4
    count = _nearest(x, y, tgt_pos, tgt_mask, fp.max_targets, rows, d2s)
    for k in range(count):
        row = rows[k]
        out[c] = (tgt_pos[row, 0] - x) / fp.sensing_radius
        out[c + 1] = (tgt_pos[row, 1] - y) / fp.sensing_radius
        out[c + 2] = 1.0
        c += TARGET_COLUMNS
    c = 4 + TARGET_COLUMNS * fp.max_targets
    count = _nearest(x, y, nbr_pos, nbr_mask, fp.max_neighbours, rows, d2s)
    for k in range(count):
        row = rows[k]
        out[c] = (nbr_pos[row, 0] - x) / fp.comm_radius
        out[c + 1] = (nbr_pos[row, 1] - y) / fp.comm_radius
        out[c + 2] = nbr_vel[row, 0] / fp.max_speed
        out[c + 3] = nbr_vel[row, 1] / fp.max_speed
        out[c + 4] = nbr_age[row] / fp.age_scale
        out[c + 5] = 1.0
        c += NEIGHBOUR_COLUMNS
    out[4 + TARGET_COLUMNS * fp.max_targets + NEIGHBOUR_COLUMNS * fp.max_neighbours] = tick / fp.steps
