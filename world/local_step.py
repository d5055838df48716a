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

That covers memory 0 on the disc radio (the engine's ``direct`` case: a robot uses exactly
this tick's responses). Everywhere else (memory K >= 1, extrapolation, forget_unanswered, the
soft radio, predictive tracking) each robot's memory is a list too (:func:`remember_tick`): the
(responder, sent tick) of every report it holds that is at most K ticks old, ascending by
responder, rebuilt each tick from the last tick's list, the late responses due now (the queue of
world.inflight as lists) and this tick's on-time ones (world.neighbour_lists.reach_lists, over
the pairs within world.network.radio_reach). A list holds at most the robots heard in the last
K + 1 ticks, and each is sized for what it receives, so nothing is dropped. The all-pairs step's
mem_sent[i, j] keeps older reports too, but swarm.memory.estimate never uses one more than K
ticks old and any fresher report replaces it, so dropping them changes nothing.
:func:`memory_force` then runs swarm.memory.estimate (and forgets) on each report in that
order, as the all-pairs loop does over j, and gathers the neighbours it counts. What A-CMOMMT
reads of a report (the targets its sender sensed at the tick it was sent) comes from a ring of
the last K + 1 ticks' sensed lists; with predictive tracking the target columns are the robot's
own sensed targets and every one its neighbours report, ascending: the columns the all-pairs
call would skip contribute nothing, so the sums are the same.

Only run_ideal(estimates=True) keeps the all-pairs tables. The bursty link model keeps its
n x n table of link states (one bit per directed link, advanced every tick for every pair):
only when that model is selected.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from metrics.cells import build_grid, partners_within, sort_segment
from swarm.control import ACMOMMT, LOCAL, control_force
from swarm.memory import NEVER, estimate, forgets
from world.inflight import hold_late_lists, release_due_lists
from world.neighbour_lists import heard_lists, reach_lists
from world.network import radio_reach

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


@njit(cache=True)
def _sensed_lists(robot_pos, target_pos, sensing_radius):
    n = robot_pos.shape[0]
    if target_pos.shape[0] == 0:
        return np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    targets = build_grid(target_pos, sensing_radius)
    return partners_within(robot_pos, target_pos, targets, sensing_radius * sensing_radius, False, False)


@njit(cache=True)
def empty_memory(n, horizon, observes):
    """(memory, ring, scratch) of n robots that remember nothing yet (:func:`remember_tick`):
    memory (offsets int64[n + 1], responder, sent, answered); ring, the sensed lists of the
    last K + 1 ticks (offsets int64[slots, n + 1], targets int64[slots, capacity]; no slots
    unless ``observes``: A-CMOMMT reads them); scratch (int64[n] of NEVER, bool[n] False)."""
    memory = (np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
              np.zeros(0, dtype=np.bool_))
    slots = horizon + 1 if observes else 0
    ring = (np.zeros((slots, n + 1), dtype=np.int64), np.zeros((slots, 0), dtype=np.int64))
    return memory, ring, (np.full(n, NEVER, dtype=np.int64), np.zeros(n, dtype=np.bool_))


@njit(cache=True)
def _remember(memory, due_offsets, due_from, due_sent, heard_offsets, heard, tick, horizon, best, now):
    """Each robot's new list: its reports at most ``horizon`` ticks old, the late ones due now
    (world.inflight.release_due's rule: the fresher report wins) and this tick's (always the
    freshest), ascending by responder; answered: a response from it reached the robot now
    (this tick's, or a late one due now, fresher or not: world.inflight.mark_due). best
    (int64[n], NEVER) and now (bool[n], False): scratch, left as found."""
    offsets, responder, sent, _ = memory
    n = offsets.shape[0] - 1
    size = offsets[n] + due_offsets[n] + heard_offsets[n]
    out_offsets = np.zeros(n + 1, dtype=np.int64)
    out_from = np.empty(size, dtype=np.int64)
    out_sent = np.empty(size, dtype=np.int64)
    out_answered = np.empty(size, dtype=np.bool_)
    used = 0
    most = 0
    for i in range(n):
        lo = used
        for e in range(offsets[i], offsets[i + 1]):
            s = sent[e]
            if s == NEVER or tick - s > horizon:  # forgotten, or too old to be used again
                continue
            best[responder[e]] = s
            out_from[used] = responder[e]
            used += 1
        for e in range(due_offsets[i], due_offsets[i + 1]):
            j = due_from[e]
            if best[j] == NEVER:
                out_from[used] = j
                used += 1
            best[j] = max(best[j], due_sent[e])
            now[j] = True
        for e in range(heard_offsets[i], heard_offsets[i + 1]):
            j = heard[e]
            if best[j] == NEVER:
                out_from[used] = j
                used += 1
            best[j] = tick
            now[j] = True
        sort_segment(out_from, lo, used)
        for e in range(lo, used):
            j = out_from[e]
            out_sent[e] = best[j]
            out_answered[e] = now[j]
            best[j] = NEVER
            now[j] = False
        out_offsets[i + 1] = used
        most = max(most, used - lo)
    return (out_offsets, out_from[:used], out_sent[:used], out_answered[:used]), most


@njit(cache=True)
def _keep_sensed(ring, slot, sensed_offsets, sensed):
    ring_offsets, ring_targets = ring
    if sensed.shape[0] > ring_targets.shape[1]:  # grow, never drop
        grown = np.zeros((ring_targets.shape[0], max(sensed.shape[0], 2 * ring_targets.shape[1])), dtype=np.int64)
        grown[:, :ring_targets.shape[1]] = ring_targets
        ring_targets = grown
    ring_offsets[slot] = sensed_offsets
    ring_targets[slot, :sensed.shape[0]] = sensed
    return ring_offsets, ring_targets


@njit(cache=True)
def remember_tick(robot_pos, target_pos, bad, key, tick, npar, table, counters, sensing_radius, mp,
                  memory, queue, ring, scratch):
    """Tick ``tick`` of the robots' memories as lists, the all-pairs step's release_due, _hear
    and hold_late of world.engine: this tick's responses within the radio's reach (on time into
    the memory, late ones into the queue, world.inflight), the late ones due now into the
    memory, this tick's sensed lists (into the ring of K + 1 ticks if it has slots).
    Returns (memory, queue, ring, sensed_offsets, sensed, most): most, the longest list."""
    n = robot_pos.shape[0]
    horizon = mp.horizon
    grid = build_grid(robot_pos, radio_reach(npar))
    heard_offsets, heard, late_offsets, late_from, late_arrival = reach_lists(
        robot_pos, grid, bad, key, tick, npar, table, counters, horizon > 0, False)
    if horizon > 0:
        due_offsets, due_from, due_sent = release_due_lists(queue, tick, n)
    else:
        due_offsets, due_from, due_sent = np.zeros(n + 1, dtype=np.int64), heard[:0], heard[:0]
    memory, most = _remember(memory, due_offsets, due_from, due_sent, heard_offsets, heard, tick, horizon,
                             scratch[0], scratch[1])
    if horizon > 0:
        queue = hold_late_lists(queue, late_offsets, late_from, late_arrival, tick, horizon, npar)
    sensed_offsets, sensed = _sensed_lists(robot_pos, target_pos, sensing_radius)
    if ring[0].shape[0] > 0:
        ring = _keep_sensed(ring, tick % ring[0].shape[0], sensed_offsets, sensed)
    return memory, queue, ring, sensed_offsets, sensed, most


@njit(cache=True)
def memory_scratch(n, m, most, cp):
    """(nbr float[n, 2], tgt float[m, 2], valid bool[max(n, m)] all True, columns int64[m],
    marks int64[m] of -1, sensed bool[m], observed bool[most, m] (A-CMOMMT's and Local's only,
    else [0, 0]), reporter int64[n], reported int64[n]): memory_force's scratch for lists of at
    most ``most`` reports."""
    acmommt = cp.strategy == ACMOMMT or cp.strategy == LOCAL
    return (np.zeros((n, 2)), np.zeros((m, 2)), np.ones(max(n, m), dtype=np.bool_), np.zeros(m, dtype=np.int64),
            np.full(m, -1, dtype=np.int64), np.zeros(m, dtype=np.bool_),
            np.zeros((most, m) if acmommt else (0, 0), dtype=np.bool_), np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64))


@njit(inline="always")
def memory_force(i, tick, robot_pos, robot_vel, target_pos, offsets, responder, sent, answered, hist_pos, hist_vel,
                 ring_offsets, ring_targets, sensed_offsets, sensed, search_heading, cp, mp,
                 nbr, tgt, valid, columns, marks, own, observed, reporter, reported):
    """Robot i's control_force from its memory list (remember_tick's memory: offsets, responder,
    sent, answered): swarm.memory.estimate and forgets on each report in ascending responder
    order (a forgotten one gets sent NEVER), the counted ones gathered as neighbour rows; the
    target columns its sensed targets and, with predictive tracking, every target a counted
    report says its sender observed (ascending); the observed rows from the ring (A-CMOMMT).
    nbr ... reported: memory_scratch(n, m, most, cp), passed one by one (a tuple unpacked per
    robot would cost reference counts)."""
    slots = hist_pos.shape[0]
    reads = ring_offsets.shape[0] > 0  # what each report said its sender observed (A-CMOMMT)
    ox = robot_pos[i, 0]
    oy = robot_pos[i, 1]
    now = tick % slots  # a report's slot from its age (at most K < slots): no division per report
    k = 0
    for e in range(offsets[i], offsets[i + 1]):
        j = responder[e]
        s = sent[e]
        h = now - (tick - s)
        if h < 0:
            h += slots
        ok, x, y = estimate(ox, oy, s, hist_pos[h, j, 0], hist_pos[h, j, 1], hist_vel[h, j, 0], hist_vel[h, j, 1],
                            tick, mp)
        if forgets(ok, answered[e], mp):
            sent[e] = NEVER
            ok = False
        if ok:
            nbr[k, 0] = x
            nbr[k, 1] = y
            if reads:
                reporter[k] = j
                reported[k] = s
            k += 1
    s0 = sensed_offsets[i]
    q = sensed_offsets[i + 1] - s0
    if not reads:  # the robot's sensed targets alone (Local's rows stay False: it weighs nothing by them)
        for b in range(q):
            l = sensed[s0 + b]
            tgt[b, 0] = target_pos[l, 0]
            tgt[b, 1] = target_pos[l, 1]
        return _control_force_inlined(robot_pos[i], robot_vel[i], nbr[:k], valid[:k], observed[:k, :q], tgt[:q],
                                      valid[:q], search_heading, cp)
    u = q
    for b in range(q):  # marks: -2 sensed, -3 reported only, then the column's place
        columns[b] = sensed[s0 + b]
        marks[columns[b]] = -2
    if cp.predictive_tracking:  # the others' targets too (placed at their reporters' mean)
        for a in range(k):
            slot = reported[a] % ring_offsets.shape[0]
            for e in range(ring_offsets[slot, reporter[a]], ring_offsets[slot, reporter[a] + 1]):
                l = ring_targets[slot, e]
                if marks[l] == -1:
                    marks[l] = -3
                    columns[u] = l
                    u += 1
        sort_segment(columns, 0, u)  # ascending columns, as the all-pairs call reads them
    for b in range(u):
        l = columns[b]
        own[b] = marks[l] == -2
        marks[l] = b
        tgt[b, 0] = target_pos[l, 0]
        tgt[b, 1] = target_pos[l, 1]
    rows = observed[:k, :u]
    rows[:, :] = False
    for a in range(k):
        slot = reported[a] % ring_offsets.shape[0]
        for e in range(ring_offsets[slot, reporter[a]], ring_offsets[slot, reporter[a] + 1]):
            b = marks[ring_targets[slot, e]]
            if b >= 0:
                rows[a, b] = True
    for b in range(u):
        marks[columns[b]] = -1
    return _control_force_inlined(robot_pos[i], robot_vel[i], nbr[:k], valid[:k], rows, tgt[:u], own[:u],
                                  search_heading, cp)
