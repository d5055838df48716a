"""Observation (eq. 1): the share of targets inside at least one robot's sensing disc."""

from __future__ import annotations

from numba import njit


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
    observed = 0
    for l in range(target_pos.shape[0]):
        for i in range(robot_pos.shape[0]):
            dx = target_pos[l, 0] - robot_pos[i, 0]
            dy = target_pos[l, 1] - robot_pos[i, 1]
            if dx * dx + dy * dy <= r2:
                observed += 1
                break
    return observed / target_pos.shape[0]
