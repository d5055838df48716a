"""Observation (eq. 1): the share of targets inside at least one robot's sensing disc."""

from __future__ import annotations

from numba import njit

from metrics.cells import any_within, build_grid

# From this many robot-target pairs on (crossover measured at n = m of 64-128 at density 12),
# each target looks for a robot in its own and the eight
# surrounding cells of side sr (metrics.cells) instead of among all robots: the same test,
# the same count.
CELL_MIN_PAIRS = 8192


@njit(cache=True)
def sensed_targets(robot_pos, target_pos, sensing_radius: float, sensed) -> None:
    """sensed[i, l] = target l lies within robot i's sensing radius (b_il of eq. 1)."""
    r2 = sensing_radius * sensing_radius
    for i in range(robot_pos.shape[0]):
        for l in range(target_pos.shape[0]):
            dx = target_pos[l, 0] - robot_pos[i, 0]
            dy = target_pos[l, 1] - robot_pos[i, 1]
            sensed[i, l] = dx * dx + dy * dy <= r2


@njit(cache=True)
def observed_fraction(robot_pos, target_pos, sensing_radius: float) -> float:
    """(1/m) sum_l g(B, l): the fraction of targets observed by some robot at one instant."""
    r2 = sensing_radius * sensing_radius
    if robot_pos.shape[0] * target_pos.shape[0] >= CELL_MIN_PAIRS and sensing_radius > 0.0:
        found = any_within(target_pos, robot_pos, build_grid(robot_pos, sensing_radius), r2)
        return found.sum() / target_pos.shape[0]
    observed = 0
    for l in range(target_pos.shape[0]):
        for i in range(robot_pos.shape[0]):
            dx = target_pos[l, 0] - robot_pos[i, 0]
            dy = target_pos[l, 1] - robot_pos[i, 1]
            if dx * dx + dy * dy <= r2:
                observed += 1
                break
    return observed / target_pos.shape[0]
