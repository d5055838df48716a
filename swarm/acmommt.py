"""A-CMOMMT (Parker, Autonomous Robots 12(3), 2002): weighted local force vectors.

The only copy of Parker's equations in this project; swarm.control.control_force calls
:func:`acmommt_force` for ``strategy = "acmommt"`` in both engines. Parameters keep her
names (``do1``, ``do2``, ``do3``, the predictive tracking range, ``dr1``, ``dr2``).

* robot-target magnitude (:func:`target_magnitude`): -1 at the target rising linearly to 0 at
  ``do1`` (too close: repulsive), 0 to 1 from ``do1`` to ``do2``, 1 from ``do2`` to ``do3``
  (the tracking band), falling linearly to 0 at the predictive tracking range, 0 beyond;
* robot-robot magnitude (:func:`robot_magnitude`): -1 (repulsive) up to ``dr1``, rising
  linearly to 0 at ``dr2``, 0 beyond;
* weights (:func:`target_weight`) lower a robot's attraction to a target that known
  neighbours report observing: ``share`` 1 / (1 + c) with c such neighbours, ``any`` a fixed
  weight once c >= 1; always 1 for ``strategy = "local"`` (Parker's "Local" baseline: the
  same force vectors without weights).

The robot's local force vector is ``sum_k w_k f_o(d_k) u_k + sum_j f_r(d_j) u_j`` (unit vectors
towards target k and neighbour j). It is read as a desired velocity, one unit of Parker's
magnitude being full speed (``v_max``, capped there), and the force commanded is the one that
reaches that velocity in one tick. A robot that senses no target follows its search heading
as a unit vector instead of the target terms, still repelled by its neighbours. Which of
these readings are Parker's and which are ours: docs/decisions.md, "A-CMOMMT".
"""

from __future__ import annotations

import math

from numba import njit

from swarm.dynamics import cap_norm, velocity_force

SHARE, ANY, NONE = 0, 1, 2
WEIGHT_CODES = {"share": SHARE, "any": ANY, "none": NONE}


@njit(cache=True, inline="always")
def target_magnitude(d: float, do1: float, do2: float, do3: float, tracking_range: float) -> float:
    """Parker's robot-target force magnitude at distance d (negative: away from the target)."""
    if d < do1:
        return d / do1 - 1.0  # too close: -1 at the target, 0 at do1
    if d < do2:
        return (d - do1) / (do2 - do1)
    if d <= do3:
        return 1.0  # the tracking band
    if d < tracking_range:
        return (tracking_range - d) / (tracking_range - do3)
    return 0.0


@njit(cache=True, inline="always")
def robot_magnitude(d: float, dr1: float, dr2: float) -> float:
    """Parker's robot-robot force magnitude at distance d (negative: away from the neighbour)."""
    if d <= dr1:
        return -1.0
    if d < dr2:
        return (d - dr1) / (dr2 - dr1) - 1.0
    return 0.0


@njit(cache=True, inline="always")
def target_weight(observers: int, mode: int, observed_weight: float) -> float:
    """Weight of a target that ``observers`` known neighbours report observing."""
    if observers == 0 or mode == NONE:
        return 1.0
    if mode == SHARE:
        return 1.0 / (1.0 + observers)
    return observed_weight  # ANY


@njit(cache=True, inline="always")
def _predicted_targets(own_pos, nbr_pos, nbr_mask, nbr_observed, tgt_mask, p):
    """Predictive tracking: every target column the robot does not sense (not tgt_mask) that c
    >= 1 known neighbours report observing attracts it with target_weight(c) x
    target_magnitude(d) towards the mean of those neighbours' positions (the response carries
    no target position; each reporter is within sr of it), d its distance. Columns in order,
    neighbours in row order. Returns (targets used, their summed vector x, y)."""
    used = 0
    vx = 0.0
    vy = 0.0
    for l in range(tgt_mask.shape[0]):
        if tgt_mask[l]:
            continue
        observers = 0
        sx = 0.0
        sy = 0.0
        for j in range(nbr_pos.shape[0]):
            if nbr_mask[j] and nbr_observed[j, l]:
                observers += 1
                sx += nbr_pos[j, 0]
                sy += nbr_pos[j, 1]
        if observers == 0:
            continue
        used += 1
        dx = sx / observers - own_pos[0]
        dy = sy / observers - own_pos[1]
        d = math.sqrt(dx * dx + dy * dy)
        if d == 0.0:
            continue
        f = (target_weight(observers, p.acmommt_weights, p.acmommt_observed_weight)
             * target_magnitude(d, p.do1, p.do2, p.do3, p.predictive_tracking_range) / d)
        vx += f * dx
        vy += f * dy
    return used, vx, vy


@njit(cache=True)
def acmommt_force(own_pos, own_vel, nbr_pos, nbr_mask, nbr_observed, tgt_pos, tgt_mask,
                  search_heading, p):
    """Force (fx, fy) of A-CMOMMT on one robot (arguments as swarm.control.control_force).

    nbr_observed[j, l]: neighbour row j reported observing target row l (bool[k, l]).
    """
    vec_x = 0.0
    vec_y = 0.0
    n_targets = 0
    for l in range(tgt_pos.shape[0]):
        if not tgt_mask[l]:
            continue
        n_targets += 1
        dx = tgt_pos[l, 0] - own_pos[0]
        dy = tgt_pos[l, 1] - own_pos[1]
        d = math.sqrt(dx * dx + dy * dy)
        if d == 0.0:
            continue  # on top of the target: no direction
        observers = 0
        for j in range(nbr_pos.shape[0]):
            if nbr_mask[j] and nbr_observed[j, l]:
                observers += 1
        f = (target_weight(observers, p.acmommt_weights, p.acmommt_observed_weight)
             * target_magnitude(d, p.do1, p.do2, p.do3, p.predictive_tracking_range) / d)
        vec_x += f * dx
        vec_y += f * dy
    n_predicted = 0
    if p.predictive_tracking:
        n_predicted, px, py = _predicted_targets(own_pos, nbr_pos, nbr_mask, nbr_observed, tgt_mask, p)
        vec_x += px
        vec_y += py
    if n_targets == 0 and n_predicted == 0:  # nothing in view: the search heading, as a unit attraction
        vec_x = math.cos(search_heading)
        vec_y = math.sin(search_heading)
    for j in range(nbr_pos.shape[0]):
        if not nbr_mask[j]:
            continue
        dx = nbr_pos[j, 0] - own_pos[0]
        dy = nbr_pos[j, 1] - own_pos[1]
        d = math.sqrt(dx * dx + dy * dy)
        if d > 0.0:
            f = robot_magnitude(d, p.dr1, p.dr2) / d
            vec_x += f * dx
            vec_y += f * dy
    # One unit of magnitude is full speed: the local force vector as a desired velocity.
    want_x, want_y = cap_norm(p.max_speed * vec_x, p.max_speed * vec_y, p.max_speed)
    return velocity_force(want_x, want_y, own_vel, p.dt)
