"""The control laws: APF, LDRT and SN (eqs. 3-9), A-CMOMMT and random motion, as one function.

:func:`control_force` is the one entry point of every strategy: APF, LDRT and SN are written
here, A-CMOMMT in swarm.acmommt. The ideal engine calls it inside its compiled loop for every
robot; a networked robot agent calls it with what it received. Both pass neighbours and
targets in ascending id order, so the floating-point sums are performed in the same order and
the two engines agree bit for bit.

Readings of the paper (see docs/decisions.md):

* eq. 5 swaps its index sets; here robot forces sum over neighbours, target forces over
  sensed targets;
* eq. 8: ``beta * (d - cr)`` along the unit vector towards the neighbour, a push away that
  is strongest when close and zero at ``cr`` (the printed inner sum is one pairwise force);
* eq. 9 taken literally pushes the robot *away* from a sensed target (``d < sr``). The
  default reading ``spring`` is the standard APF attraction ``alpha * d`` towards the target,
  strongest where the target is about to leave the sensor; ``literal`` and ``sign_flipped``
  (``alpha * (sr - d)`` towards the target) are selectable;
* densities (eqs. 3, 4) count neighbours without the robot itself over ``pi cr^2`` and
  sensed targets over ``pi sr^2`` (``density_area = "common"``: both over ``pi sr^2``, so the
  weights are plain count ratios);
* a robot that senses no target steers towards full speed along its search heading
  (world.search), still repelled by its neighbours (Fig. 3's text: two robots not yet
  tracking "initially move to opposite direction due to the repulsive force between them");
  with the wall rule ``reflect``
  (:func:`search_heading_at_wall`) a heading that points out of the arena from the boundary
  is mirrored back in, as targets are, and kept so for the rest of the leg;
* ``random`` (Parker's "Random" baseline): always that search, ignoring targets and robots;
  ``local`` (her "Local"): A-CMOMMT's force vectors without its weights.

The returned force is not capped: the dynamics (the broker, in the networked engine) caps it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from swarm.acmommt import NONE, WEIGHT_CODES, acmommt_force
from swarm.dynamics import velocity_force

LDRT, APF, SN, ACMOMMT, LOCAL, RANDOM = 0, 1, 2, 3, 4, 5
SPRING, LITERAL, SIGN_FLIPPED = 0, 1, 2
STAY, REFLECT = 0, 1
STRATEGY_CODES = {"ldrt": LDRT, "apf": APF, "sn": SN, "acmommt": ACMOMMT, "local": LOCAL,
                  "random": RANDOM}
ATTRACTION_CODES = {"spring": SPRING, "literal": LITERAL, "sign_flipped": SIGN_FLIPPED}
SEARCH_WALL_CODES = {"stay": STAY, "reflect": REFLECT}


class ControlParams(NamedTuple):
    """Scalars of the control law, in a form compiled code can take."""

    strategy: int
    attraction: int
    alpha: float
    beta: float
    sensing_radius: float
    comm_radius: float
    max_speed: float
    dt: float
    robot_area_radius: float  # radius whose disc normalises the robot density (eq. 3)
    target_area_radius: float  # radius whose disc normalises the target density (eq. 4)
    # A-CMOMMT (swarm.acmommt), resolved by Scenario.acmommt_ranges
    do1: float
    do2: float
    do3: float
    predictive_tracking_range: float
    dr1: float
    dr2: float
    acmommt_weights: int
    acmommt_observed_weight: float
    predictive_tracking: bool  # A-CMOMMT only (never for "local", which uses no reports)
    search_wall: int = STAY  # wall rule of the search heading (STAY or REFLECT)
    arena_size: float = 100.0  # side of the square arena (for the wall rule)


def control_params(scenario) -> ControlParams:
    """ControlParams of a validated Scenario."""
    do1, do2, do3, tracking_range, dr1, dr2 = scenario.acmommt_ranges()
    return ControlParams(
        strategy=STRATEGY_CODES[scenario.strategy],
        attraction=ATTRACTION_CODES[scenario.attraction],
        alpha=float(scenario.alpha),
        beta=float(scenario.beta),
        sensing_radius=float(scenario.sensing_radius),
        comm_radius=float(scenario.comm_radius),
        max_speed=float(scenario.robot_max_speed),
        dt=float(scenario.dt),
        # "own": each density over its own range's disc, as printed; "common": both over the
        # sensing disc, so the weights are plain count ratios.
        robot_area_radius=float(scenario.comm_radius if scenario.density_area == "own" else scenario.sensing_radius),
        target_area_radius=float(scenario.sensing_radius),
        search_wall=SEARCH_WALL_CODES[scenario.search_wall],
        arena_size=float(scenario.arena_size),
        do1=do1, do2=do2, do3=do3, predictive_tracking_range=tracking_range, dr1=dr1, dr2=dr2,
        # "local" is A-CMOMMT without its weights (Parker's baseline)
        acmommt_weights=NONE if scenario.strategy == "local" else WEIGHT_CODES[scenario.acmommt_weights],
        acmommt_observed_weight=float(scenario.acmommt_observed_weight),
        predictive_tracking=bool(scenario.predictive_tracking) and scenario.strategy == "acmommt",
    )


@njit(cache=True, inline="always")
def search_heading_at_wall(heading: float, x: float, y: float, p) -> float:
    """The search heading after the wall rule, for a robot at (x, y) (radians).

    ``stay``: unchanged, so a robot whose heading points out of the arena stays on the
    boundary (where the dynamics put it) until its next leg. ``reflect``: on the boundary,
    the heading component pointing out is mirrored, as a target's velocity is at a wall
    (world.targets). Callers keep the result for the rest of the leg and pass it back each
    tick, so the engine and an agent, each from the robot's own positions, agree bit for bit.
    """
    if p.search_wall != REFLECT:
        return heading
    hx = math.cos(heading)
    hy = math.sin(heading)
    if (x <= 0.0 and hx < 0.0) or (x >= p.arena_size and hx > 0.0):
        heading = math.pi - heading  # (-hx, hy)
    if (y <= 0.0 and hy < 0.0) or (y >= p.arena_size and hy > 0.0):
        heading = -heading  # (., -hy)
    return heading


@njit(cache=True, inline="always")
def density_weights(n_robots: int, n_targets: int, target_area_radius: float, robot_area_radius: float):
    """LDRT weights (c_R, c_T) from the local densities (eqs. 3, 4, 6, 7).

    The densities are counts over the discs of the given radii: pi cr^2 for robots and
    pi sr^2 for targets as printed (``density_area = "own"``).
    """
    robot_density = n_robots / (math.pi * robot_area_radius * robot_area_radius)  # eq. 3
    target_density = n_targets / (math.pi * target_area_radius * target_area_radius)  # eq. 4
    c_robot = robot_density / target_density if target_density != 0.0 else 1.0  # eq. 6
    c_target = target_density / robot_density if robot_density != 0.0 else 1.0  # eq. 7
    return c_robot, c_target


@njit(cache=True)
def control_force(own_pos, own_vel, nbr_pos, nbr_mask, nbr_observed, tgt_pos, tgt_mask,
                  search_heading, p):
    """Force (fx, fy) on one robot from its known neighbours and sensed targets.

    own_pos, own_vel: float[2]; nbr_pos: float[k, 2] with nbr_mask: bool[k] (which rows are
    neighbours); nbr_observed: bool[k, l], the targets each neighbour row reported observing
    (read by A-CMOMMT only); tgt_pos: float[l, 2] with tgt_mask: bool[l] (which rows are
    sensed targets); search_heading: radians, used only when no target is sensed;
    p: ControlParams.
    """
    if p.strategy == SN:
        return 0.0, 0.0
    if p.strategy == ACMOMMT or p.strategy == LOCAL:
        return acmommt_force(own_pos, own_vel, nbr_pos, nbr_mask, nbr_observed, tgt_pos,
                             tgt_mask, search_heading, p)
    if p.strategy == RANDOM:
        return velocity_force(p.max_speed * math.cos(search_heading),
                              p.max_speed * math.sin(search_heading), own_vel, p.dt)
    # Repulsion from neighbour robots (eq. 8): beta * (d - cr) * (q_j - q_i) / d.
    rep_x = 0.0
    rep_y = 0.0
    n_robots = 0
    for j in range(nbr_pos.shape[0]):
        if not nbr_mask[j]:
            continue
        n_robots += 1
        dx = nbr_pos[j, 0] - own_pos[0]
        dy = nbr_pos[j, 1] - own_pos[1]
        d = math.sqrt(dx * dx + dy * dy)
        if d > 0.0:  # coincident robots: no defined direction, no force
            f = p.beta * (d - p.comm_radius) / d
            rep_x += f * dx
            rep_y += f * dy
    # Attraction to sensed targets (eq. 9, in the selected reading).
    att_x = 0.0
    att_y = 0.0
    n_targets = 0
    for l in range(tgt_pos.shape[0]):
        if not tgt_mask[l]:
            continue
        n_targets += 1
        dx = tgt_pos[l, 0] - own_pos[0]
        dy = tgt_pos[l, 1] - own_pos[1]
        if p.attraction == SPRING:
            f = p.alpha  # alpha * d along the unit vector = alpha * (s_l - q_i)
        else:
            d = math.sqrt(dx * dx + dy * dy)
            if d == 0.0:
                continue
            if p.attraction == LITERAL:
                f = p.alpha * (d - p.sensing_radius) / d
            else:
                f = p.alpha * (p.sensing_radius - d) / d
        att_x += f * dx
        att_y += f * dy
    if p.strategy == LDRT:
        c_robot, c_target = density_weights(n_robots, n_targets, p.target_area_radius, p.robot_area_radius)
    else:  # APF: fixed weight 1
        c_robot, c_target = 1.0, 1.0
    if n_targets == 0:
        # Random search: steer towards full speed along the search heading.
        search_x, search_y = velocity_force(p.max_speed * math.cos(search_heading),
                                            p.max_speed * math.sin(search_heading), own_vel, p.dt)
        return c_robot * rep_x + search_x, c_robot * rep_y + search_y
    return c_robot * rep_x + c_target * att_x, c_robot * rep_y + c_target * att_y  # eq. 5


def control_force_py(own_pos, own_vel, nbr_pos, tgt_pos, search_heading: float, p: ControlParams,
                     nbr_observed=None):
    """Convenience wrapper for callers holding plain lists of neighbours and targets (all valid);
    ``nbr_observed[j][l]``: neighbour j reports observing target l (default: none does)."""
    nbr = np.asarray(nbr_pos, dtype=np.float64).reshape(-1, 2)
    tgt = np.asarray(tgt_pos, dtype=np.float64).reshape(-1, 2)
    observed = (np.zeros((len(nbr), len(tgt)), dtype=np.bool_) if nbr_observed is None
                else np.asarray(nbr_observed, dtype=np.bool_).reshape(len(nbr), len(tgt)))
    return control_force(
        np.asarray(own_pos, dtype=np.float64), np.asarray(own_vel, dtype=np.float64),
        nbr, np.ones(len(nbr), dtype=np.bool_), observed, tgt, np.ones(len(tgt), dtype=np.bool_),
        float(search_heading), p,
    )
