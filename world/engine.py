"""The ideal engine: the paper's synchronous model, compiled and vectorised over trials.

Per tick, every robot hears the responses the network model lets through (world.network;
all of them within ``cr`` on a perfect network) and keeps them in its memory (swarm.memory;
late ones arrive later, world.inflight), senses the targets within ``sr``, computes its force
(swarm.control) from the neighbours its memory lets it use, and then all robots move at once
(swarm.dynamics), the targets move (world.targets) and the metrics of the new state are
taken (metrics.observation, metrics.coverage). Observation and coverage are averaged over
the states after ticks 1..steps, as in eqs. 1-2. On request (``estimates``) it also measures
what the network does to LDRT's inputs: neighbours used against neighbours in range, and the
density weights c_R, c_T (eqs. 3-7) against the ones a robot would compute knowing every
robot in range (ESTIMATE_NAMES).

For large swarms (world.local_step) who hears whom, who senses what and what each robot
remembers come as lists from cell lists instead of n x n and n x m tables, with the same
numbers bit for bit. This module
owns only the loop, the initial state and the tick's three phases over an explicit state
(TickState: sense_tick, a force per robot, move_tick), which the learning environment
(learn.batch) steps too; every equation lives in the modules above, which the networked broker
and agents call too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from metrics.coverage import covered_area, work_rows
from metrics.observation import observed_fraction, sensed_targets
from swarm.control import ACMOMMT, control_force, control_params, density_weights, search_heading_at_wall
from swarm.dynamics import apply_dynamics, dynamics_params
from swarm.memory import NEVER, estimate, forgets, memory_params
from world.config import Scenario
from world.inflight import empty_history, empty_late_lists, empty_queue, hold_late, mark_due, record_state, release_due
from world.local_step import (
    LOCAL_MIN_N,
    empty_memory,
    local_force,
    local_lists,
    memory_force,
    memory_scratch,
    observed_rows_needed,
    remember_tick,
)
from world.network import (
    COUNTER_NAMES,
    DISC,
    advance_links,
    command_lost,
    delay_table,
    known_neighbours,
    network_params,
    within_range,
)
from world.search import search_tables
from world.seeding import HEADING, POS_X, POS_Y, ROBOT, SPEED, TARGET, draw, trial_keys
from world.targets import move_targets


@dataclass(frozen=True)
class World:
    """Initial state of one trial (the broker starts from the same)."""

    robot_pos: np.ndarray  # float[n, 2]
    robot_vel: np.ndarray  # float[n, 2]  (zero: robots are switched on at rest)
    robot_heading: np.ndarray  # float[n]
    robot_turn_rate: np.ndarray  # float[n]
    target_pos: np.ndarray  # float[m, 2]
    target_vel: np.ndarray  # float[m, 2]
    search_table: np.ndarray  # float[n, legs]
    network_key: int


@njit(cache=True)
def _place(world_key, n, m, size, target_speed, uniform_speed):
    robot_pos = np.empty((n, 2))
    robot_heading = np.empty(n)
    for i in range(n):
        robot_pos[i, 0] = size * draw(world_key, ROBOT, i, POS_X, 0)
        robot_pos[i, 1] = size * draw(world_key, ROBOT, i, POS_Y, 0)
        robot_heading[i] = 2.0 * np.pi * draw(world_key, ROBOT, i, HEADING, 0) - np.pi
    target_pos = np.empty((m, 2))
    target_vel = np.empty((m, 2))
    for l in range(m):
        target_pos[l, 0] = size * draw(world_key, TARGET, l, POS_X, 0)
        target_pos[l, 1] = size * draw(world_key, TARGET, l, POS_Y, 0)
        heading = 2.0 * np.pi * draw(world_key, TARGET, l, HEADING, 0) - np.pi
        speed = target_speed
        if uniform_speed:
            speed *= 1.0 - draw(world_key, TARGET, l, SPEED, 0)  # in (0, max]
        target_vel[l, 0] = speed * np.cos(heading)
        target_vel[l, 1] = speed * np.sin(heading)
    return robot_pos, robot_heading, target_pos, target_vel


def initial_world(s: Scenario, trial: int) -> World:
    """The initial state of trial ``trial``: uniform positions and orientations, robots at rest.

    Each robot and target has its own draws, so adding robots leaves the targets (and the
    other robots) where they were: sweeps over counts share their random numbers.
    """
    keys = trial_keys(s.seed, trial)
    robot_pos, robot_heading, target_pos, target_vel = _place(
        np.uint64(keys.world), s.robots, s.targets, float(s.arena_size),
        float(s.target_max_speed), s.target_speed == "uniform")
    search_table = search_tables(np.uint64(keys.robots), s.robots, s.search_legs)
    return World(robot_pos, np.zeros((s.robots, 2)), robot_heading, np.zeros(s.robots),
                 target_pos, target_vel, search_table, keys.network)


# Per-trial means of what a robot used against the perfect-network values at the same state
# (run_ideal(estimates=True)). Neighbour counts and c_R over every robot-tick; c_T over the
# robot-ticks with at least one target sensed (the only ones where it weighs anything).
ESTIMATE_NAMES = ("known", "remembered", "in_range", "c_robot", "c_robot_perfect",
                  "c_target", "c_target_perfect")
_SUMS = len(ESTIMATE_NAMES) + 1  # the last: robot-ticks with a target sensed


@dataclass(frozen=True)
class IdealResult:
    """Per-trial results of run_ideal."""

    scenario: Scenario
    observation: np.ndarray  # float[trials], percent (eq. 1 / m)
    coverage: np.ndarray  # float[trials], percent (eq. 2)
    observation_series: np.ndarray  # float[trials, steps], fraction per state
    coverage_series: np.ndarray  # float[trials, steps], fraction per state
    messages: dict[str, np.ndarray]  # counter name -> int[trials]
    robot_positions: np.ndarray | None = None  # float[trials, steps+1, n, 2] if recorded
    target_positions: np.ndarray | None = None  # float[trials, steps+1, m, 2] if recorded
    estimates: dict[str, np.ndarray] | None = None  # ESTIMATE_NAMES and the two biases -> float[trials]


@njit(cache=True, inline="always")
def _same(a, b) -> bool:
    for i in range(a.shape[0]):
        if a[i, 0] != b[i, 0] or a[i, 1] != b[i, 1]:
            return False
    return True


@njit(cache=True, inline="always")
def _hear(known, arrival, t, mem_sent, q_sent, q_delay, horizon, npar, answered) -> None:
    """This tick's responses into every robot's memory (mem_sent[i, j]: the tick of i's
    freshest report of j); late ones into the queue. answered[i, j] (already True for the late
    ones heard now, mark_due) becomes True for the ones on time too."""
    n = known.shape[0]
    for i in range(n):
        for j in range(n):
            if known[i, j]:
                mem_sent[i, j] = t  # this tick's report is always the freshest
                answered[i, j] = True
            elif horizon > 0 and arrival[i, j] < np.inf:
                hold_late(q_sent, q_delay, i, j, t, arrival[i, j], horizon, npar)


@njit(cache=True, inline="always")
def _neighbours(robot_pos, i, t, mem_sent, hist_pos, hist_vel, mp, est, mask, answered) -> int:
    """swarm.memory.estimate for each report robot i holds (states from the history ring),
    dropping the ones swarm.memory.forgets (answered: who answered i at this decision point)."""
    count = 0
    slots = hist_pos.shape[0]
    for j in range(robot_pos.shape[0]):
        sent = mem_sent[i, j]
        if sent == NEVER:
            mask[j] = False
            continue
        h = sent % slots
        ok, x, y = estimate(robot_pos[i, 0], robot_pos[i, 1], sent, hist_pos[h, j, 0], hist_pos[h, j, 1],
                            hist_vel[h, j, 0], hist_vel[h, j, 1], t, mp)
        if forgets(ok, answered[i, j], mp):
            mem_sent[i, j] = NEVER
            ok = False
        mask[j] = ok
        est[j, 0] = x
        est[j, 1] = y
        if ok:
            count += 1
    return count


@njit(cache=True, inline="always")
def _observed_rows(i, mem_sent, hist_sensed, mask, out) -> None:
    """out[j] = the targets robot j's report held by robot i said j observed (A-CMOMMT's
    weights), read from the sensed rows of the tick that report was sent."""
    slots = hist_sensed.shape[0]
    for j in range(out.shape[0]):
        if mask[j]:
            out[j] = hist_sensed[mem_sent[i, j] % slots, j]
        else:
            out[j] = False


@njit(cache=True)
def _tally(robot_pos, i, t, known, direct, mask, mem_sent, sensed, cp, sums) -> None:
    """Add robot i's neighbour counts and density weights (used, perfect) to ``sums``: the
    neighbours it used are known[i] (direct) or mask (memory)."""
    in_range = 0
    used = 0
    remembered = 0
    r2 = cp.comm_radius * cp.comm_radius
    for j in range(robot_pos.shape[0]):
        if j != i and within_range(robot_pos, i, j, r2):
            in_range += 1
        if direct:
            if known[i, j]:
                used += 1
        elif mask[j]:
            used += 1
            if mem_sent[i, j] < t:
                remembered += 1
    n_targets = 0
    for l in range(sensed.shape[1]):
        if sensed[i, l]:
            n_targets += 1
    c_robot, c_target = density_weights(used, n_targets, cp.target_area_radius, cp.robot_area_radius)
    c_robot_all, c_target_all = density_weights(in_range, n_targets, cp.target_area_radius,
                                                cp.robot_area_radius)
    sums[0] += used
    sums[1] += remembered
    sums[2] += in_range
    sums[3] += c_robot
    sums[4] += c_robot_all
    if n_targets > 0:
        sums[5] += c_target
        sums[6] += c_target_all
        sums[7] += 1


class TickState(NamedTuple):
    """One world's state between ticks, as arrays (updated in place by the tick's phases).

    The robots and targets (what the paper's model is), the link states, what each robot
    remembers of the others (mem_sent, the history rings, the late queue) and the scratch the
    phases share. Built by :func:`tick_state`; the learning environment (learn.batch) steps it
    with three phases: :func:`sense_tick`, a force per robot (:func:`scripted_force` or a
    policy's), :func:`move_tick`. They call the same functions in the same order as
    simulate_trial's loop, which keeps its own locals: the phases over this tuple cost it 1.2-2x
    (python -m bench.ideal); tests/learn/test_scripted.py holds the two equal bit for bit for
    every strategy.
    """

    robot_pos: np.ndarray  # float[n, 2]
    robot_vel: np.ndarray  # float[n, 2]
    robot_heading: np.ndarray  # float[n]
    robot_turn: np.ndarray  # float[n]
    target_pos: np.ndarray  # float[m, 2]
    target_vel: np.ndarray  # float[m, 2]
    search_table: np.ndarray  # float[n, legs]
    known: np.ndarray  # bool[n, n]: this tick's responses heard in time (all-pairs step)
    arrival: np.ndarray  # float[n, n]
    bad: np.ndarray  # bool[n, n]: Gilbert-Elliott link states
    sensed: np.ndarray  # bool[n, m]: this tick's sensed targets (all-pairs step)
    force: np.ndarray  # float[n, 2]: this tick's commanded forces
    search_heading: np.ndarray  # float[n]: this leg's headings, after the wall rule
    leg: np.ndarray  # int64[1]: the leg search_heading belongs to
    mem_sent: np.ndarray  # int64[n, n]: tick of i's freshest report of j
    answered: np.ndarray  # bool[n, n]: who answered whom at this decision point (forget_unanswered)
    hist_pos: np.ndarray  # float[K + 1, n, 2]
    hist_vel: np.ndarray  # float[K + 1, n, 2]
    hist_sensed: np.ndarray  # bool[K + 1, n, m] (A-CMOMMT with memory) or empty
    est_observed: np.ndarray  # bool[n, m]
    q_sent: np.ndarray  # the late queue (world.inflight)
    q_delay: np.ndarray
    unused_delay: np.ndarray
    est: np.ndarray  # float[n, 2]: one robot's neighbour estimates (scratch)
    mask: np.ndarray  # bool[n]: ... and which are neighbours
    nbr: np.ndarray  # the local step's scratch rows
    tgt: np.ndarray
    valid: np.ndarray
    no_list: np.ndarray  # int64[0]: the local lists' stand-in on the all-pairs step


@njit(cache=True)
def tick_state(robot_pos, robot_vel, robot_heading, robot_turn, target_pos, target_vel, search_table,
               cp, npar, mp, local):
    """The TickState of a world at its initial state (the arrays given are used in place)."""
    n = robot_pos.shape[0]
    m = target_pos.shape[0]
    horizon = mp.horizon
    nn, mm = (0, 0) if local else (n, m)  # the all-pairs tables, empty on the local step
    nb = n if npar.bursty or not local else 0  # link states: the bursty model's own table
    hist_pos, hist_vel = empty_history(n, horizon)
    # A-CMOMMT reads what each report said it observed: the sensed rows of the tick it was sent.
    observes = cp.strategy == ACMOMMT and not _direct(mp, npar)
    q_sent, q_delay = empty_queue(n if horizon > 0 else 0, horizon)
    return TickState(
        robot_pos, robot_vel, robot_heading, robot_turn, target_pos, target_vel, search_table,
        np.zeros((nn, nn), dtype=np.bool_), np.zeros((nn, nn)), np.zeros((nb, nb), dtype=np.bool_),
        np.zeros((nn, mm), dtype=np.bool_), np.zeros((n, 2)), np.empty(n), np.full(1, -1, dtype=np.int64),
        np.full((nn, nn), NEVER, dtype=np.int64), np.zeros((nn, nn), dtype=np.bool_), hist_pos, hist_vel,
        np.zeros((horizon + 1 if observes else 0, n, m), dtype=np.bool_), np.zeros((nn, mm), dtype=np.bool_),
        q_sent, q_delay, np.zeros((nn, nn)), np.zeros((n, 2)), np.zeros(n, dtype=np.bool_),
        np.zeros((n if local else 0, 2)), np.zeros((m if local else 0, 2)),
        np.ones(max(n, m) if local else 0, dtype=np.bool_), np.zeros(0, dtype=np.int64))


@njit(cache=True, inline="always")
def _direct(mp, npar) -> bool:
    # Memory 0 on the disc radio: a robot uses exactly this tick's responses, at the positions
    # they carry (swarm.memory.estimate on them gives known[i] and robot_pos; the networked
    # agent runs estimate itself and equals this bit for bit), so skip the bookkeeping.
    return mp.horizon == 0 and npar.radio == DISC


@njit(cache=True, inline="always")
def sense_tick(st, t, key, leg_steps, cp, npar, table, mp, counters, local, observed):
    """Phase 1 of tick t: the links advance, this tick's responses (and late ones) reach the
    robots' memories, the robots sense the targets, the search headings follow the leg and
    the wall rule. Returns the local step's lists (heard_offsets, heard, sensed_offsets,
    sensed; stand-ins on the all-pairs step) and A-CMOMMT's observed scratch (regrown if needed).
    ``local``: world.local_step's lists of this tick, for memory 0 on the disc radio without
    predictive tracking only (its memory lists are simulate_trial's alone)."""
    direct = _direct(mp, npar)
    horizon = mp.horizon
    observes = st.hist_sensed.shape[0] > 0
    advance_links(st.bad, key, t, npar)
    if not direct:
        record_state(st.hist_pos, st.hist_vel, t, st.robot_pos, st.robot_vel)
    if horizon > 0:
        if mp.forget_unanswered:
            mark_due(st.q_sent, t, st.answered)  # late responses heard now (_hear adds this tick's)
        release_due(st.q_sent, st.q_delay, t, st.mem_sent, st.unused_delay)
    heard_at = heard = sensed_at = sensed_list = st.no_list
    if local:
        heard_at, heard, sensed_at, sensed_list = local_lists(st.robot_pos, st.target_pos, st.bad, key, t, npar,
                                                              table, counters, cp.sensing_radius)
        most_heard, most_sensed = observed_rows_needed(heard_at, sensed_at, cp)
        if most_heard > observed.shape[0] or most_sensed > observed.shape[1]:
            observed = np.zeros((2 * most_heard, 2 * most_sensed), dtype=np.bool_)
    else:
        known_neighbours(st.robot_pos, st.bad, key, t, npar, table, st.known, st.arrival, counters)
        sensed_targets(st.robot_pos, st.target_pos, cp.sensing_radius, st.sensed)
    if not direct:
        _hear(st.known, st.arrival, t, st.mem_sent, st.q_sent, st.q_delay, horizon, npar, st.answered)
    if observes:
        st.hist_sensed[t % st.hist_sensed.shape[0]] = st.sensed
    leg = t // leg_steps
    if leg != st.leg[0]:
        st.leg[0] = leg
        st.search_heading[:] = st.search_table[:, leg]
    for i in range(st.robot_pos.shape[0]):  # each from its own position, before anyone moves
        st.search_heading[i] = search_heading_at_wall(st.search_heading[i], st.robot_pos[i, 0],
                                                      st.robot_pos[i, 1], cp)
    return heard_at, heard, sensed_at, sensed_list, observed


@njit(cache=True, inline="always")
def scripted_force(st, i, t, cp, npar, mp, local, heard_at, heard, sensed_at, sensed_list, observed):
    """Phase 2 for robot i: the strategy's force (swarm.control) from what sense_tick left it
    (on the all-pairs step with memory, st.est and st.mask hold its neighbours afterwards)."""
    if local:  # the same call on the gathered rows
        return local_force(i, st.robot_pos, st.robot_vel, st.target_pos, heard_at, heard, sensed_at, sensed_list,
                           st.search_heading[i], cp, st.nbr, st.tgt, observed, st.valid)
    if _direct(mp, npar):  # what estimate() gives here: this tick's responses, all within cr
        # Neighbour rows are robot rows: their observed targets are their sensed rows.
        return control_force(st.robot_pos[i], st.robot_vel[i], st.robot_pos, st.known[i], st.sensed,
                             st.target_pos, st.sensed[i], st.search_heading[i], cp)
    _neighbours(st.robot_pos, i, t, st.mem_sent, st.hist_pos, st.hist_vel, mp, st.est, st.mask, st.answered)
    if st.hist_sensed.shape[0] > 0:  # what each remembered report said it observed, of its own tick
        _observed_rows(i, st.mem_sent, st.hist_sensed, st.mask, st.est_observed)
    return control_force(st.robot_pos[i], st.robot_vel[i], st.est, st.mask, st.est_observed,
                         st.target_pos, st.sensed[i], st.search_heading[i], cp)


@njit(cache=True, inline="always")
def move_tick(st, t, key, npar, dp) -> None:
    """Phase 3 of tick t: each command st.force[i] that misses its tick is zero, then all robots
    move at once (eqs. 10-14, the force capped at F_max there) and the targets move."""
    for i in range(st.robot_pos.shape[0]):
        if command_lost(key, t, i, npar):
            st.force[i, 0] = 0.0
            st.force[i, 1] = 0.0
    apply_dynamics(st.robot_pos, st.robot_vel, st.robot_heading, st.robot_turn, st.force, dp)
    move_targets(st.target_pos, st.target_vel, dp.dt, dp.arena_size)


@njit(cache=True)
def simulate_trial(robot_pos, robot_vel, robot_heading, robot_turn, target_pos, target_vel,
                   search_table, key, steps, leg_steps, cp, dp, npar, table, mp,
                   obs_out, cov_out, counters, sums, estimates, coverage, record, robot_track, target_track,
                   local):
    """Run one trial in place from its initial state; fill the per-state metric series (and,
    with ``estimates``, the sums behind ESTIMATE_NAMES; without ``coverage``, coverage NaN).
    With ``local`` (where local_step_applies) the step is world.local_step's. The tick is
    TickState's three phases (learn.batch steps those) written out over locals, for speed."""
    n = robot_pos.shape[0]
    m = target_pos.shape[0]
    size = dp.arena_size
    horizon = mp.horizon
    # Memory 0 on the disc radio: a robot uses exactly this tick's responses, at the positions
    # they carry (swarm.memory.estimate on them gives known[i] and robot_pos; the networked
    # agent runs estimate itself and equals this bit for bit), so skip the bookkeeping.
    direct = horizon == 0 and npar.radio == DISC
    # ... and for a large swarm, lists of who hears whom and who senses what instead of tables
    local = local and not estimates  # local_step_applies decided it, from the same values
    # On the local step with memory (or the soft radio, or predictive tracking) each robot's
    # reports are lists too (world.local_step.remember_tick, memory_force).
    remembers = local and not (direct and not cp.predictive_tracking)
    nn, mm = (0, 0) if local else (n, m)  # the all-pairs tables, empty on the local step
    known = np.zeros((nn, nn), dtype=np.bool_)
    arrival = np.zeros((nn, nn))
    nb = n if npar.bursty or not local else 0  # link states: the bursty model's own table
    bad = np.zeros((nb, nb), dtype=np.bool_)
    sensed = np.zeros((nn, mm), dtype=np.bool_)
    nbr = np.zeros((n if local else 0, 2))  # the local step's scratch rows
    tgt = np.zeros((m if local else 0, 2))
    valid = np.ones(max(n, m) if local else 0, dtype=np.bool_)
    observed = np.zeros((0, 0), dtype=np.bool_)
    heard_at = heard = sensed_at = sensed_list = np.zeros(0, dtype=np.int64)
    force = np.zeros((n, 2))
    last_pos = robot_pos.copy()
    coverage_work = np.empty((work_rows(n), 6))  # scratch, allocated once per trial
    search_heading = np.empty(n)  # this leg's search headings, after the wall rule
    current_leg = -1
    mem_sent = np.full((nn, nn), NEVER, dtype=np.int64)
    answered = np.zeros((nn, nn), dtype=np.bool_)  # who answered whom at this decision point
    hist_pos, hist_vel = empty_history(n, horizon)
    # A-CMOMMT reads what each report said it observed: the sensed rows of the tick it was sent.
    observes = cp.strategy == ACMOMMT and not direct and not local
    hist_sensed = np.zeros((horizon + 1 if observes else 0, n, m), dtype=np.bool_)
    est_observed = np.zeros((nn, mm), dtype=np.bool_)
    q_sent, q_delay = empty_queue(n if horizon > 0 and not local else 0, horizon)
    unused_delay = np.zeros((nn, nn))
    memory, ring, memory_work = empty_memory(n if remembers else 0, horizon, cp.strategy == ACMOMMT)
    queue = empty_late_lists(horizon, 64 if remembers and horizon > 0 else 0)  # grows as needed
    scratch = memory_scratch(n if remembers else 0, m if remembers else 0, 0, cp)
    most_rows = 0
    mem_at, mem_from, mem_tick, mem_answered = memory
    ring_at, ring_targets = ring
    nbr_m, tgt_m, valid_m, columns, marks, own, observed_m, reporter, reported = scratch
    est = np.zeros((n, 2))
    mask = np.zeros(n, dtype=np.bool_)
    if record:
        robot_track[0] = robot_pos
        target_track[0] = target_pos
    for t in range(steps):
        advance_links(bad, key, t, npar)
        if not direct or remembers:
            record_state(hist_pos, hist_vel, t, robot_pos, robot_vel)
        if horizon > 0 and not local:
            if mp.forget_unanswered:
                mark_due(q_sent, t, answered)  # late responses heard now (_hear adds this tick's)
            release_due(q_sent, q_delay, t, mem_sent, unused_delay)
        if remembers:  # release_due, _hear and hold_late below, as lists
            memory, queue, ring, sensed_at, sensed_list, most = remember_tick(
                robot_pos, target_pos, bad, key, t, npar, table, counters, cp.sensing_radius, mp, memory, queue,
                ring, memory_work)
            if most > most_rows:  # the gathered rows of the longest list
                most_rows = 2 * most
                scratch = memory_scratch(n, m, most_rows, cp)
            mem_at, mem_from, mem_tick, mem_answered = memory
            ring_at, ring_targets = ring
            nbr_m, tgt_m, valid_m, columns, marks, own, observed_m, reporter, reported = scratch
        elif local:
            heard_at, heard, sensed_at, sensed_list = local_lists(robot_pos, target_pos, bad, key, t, npar, table,
                                                                  counters, cp.sensing_radius)
            most_heard, most_sensed = observed_rows_needed(heard_at, sensed_at, cp)
            if most_heard > observed.shape[0] or most_sensed > observed.shape[1]:
                observed = np.zeros((2 * most_heard, 2 * most_sensed), dtype=np.bool_)
        else:
            known_neighbours(robot_pos, bad, key, t, npar, table, known, arrival, counters)
            sensed_targets(robot_pos, target_pos, cp.sensing_radius, sensed)
        if not direct and not local:
            _hear(known, arrival, t, mem_sent, q_sent, q_delay, horizon, npar, answered)
        if observes:
            hist_sensed[t % hist_sensed.shape[0]] = sensed
        leg = t // leg_steps
        if leg != current_leg:
            current_leg = leg
            search_heading[:] = search_table[:, leg]
        for i in range(n):
            search_heading[i] = search_heading_at_wall(search_heading[i], robot_pos[i, 0], robot_pos[i, 1], cp)
            if remembers:  # _neighbours and _observed_rows on the lists, the same call on the gathered rows
                fx, fy = memory_force(i, t, robot_pos, robot_vel, target_pos, mem_at, mem_from, mem_tick,
                                      mem_answered, hist_pos, hist_vel, ring_at, ring_targets, sensed_at, sensed_list,
                                      search_heading[i], cp, mp, nbr_m, tgt_m, valid_m, columns, marks, own,
                                      observed_m, reporter, reported)
            elif local:  # the same call on the gathered rows
                fx, fy = local_force(i, robot_pos, robot_vel, target_pos, heard_at, heard, sensed_at, sensed_list,
                                     search_heading[i], cp, nbr, tgt, observed, valid)
            elif direct:  # what estimate() gives here: this tick's responses, all within cr
                # Neighbour rows are robot rows: their observed targets are their sensed rows.
                fx, fy = control_force(robot_pos[i], robot_vel[i], robot_pos, known[i], sensed,
                                       target_pos, sensed[i], search_heading[i], cp)
            else:
                _neighbours(robot_pos, i, t, mem_sent, hist_pos, hist_vel, mp, est, mask, answered)
                if observes:  # what each remembered report said it observed, of its own tick
                    _observed_rows(i, mem_sent, hist_sensed, mask, est_observed)
                fx, fy = control_force(robot_pos[i], robot_vel[i], est, mask, est_observed,
                                       target_pos, sensed[i], search_heading[i], cp)
            if command_lost(key, t, i, npar):
                fx, fy = 0.0, 0.0
            force[i, 0] = fx
            force[i, 1] = fy
            if estimates:
                _tally(robot_pos, i, t, known, direct, mask, mem_sent, sensed, cp, sums)
        apply_dynamics(robot_pos, robot_vel, robot_heading, robot_turn, force, dp)
        move_targets(target_pos, target_vel, dp.dt, size)
        obs_out[t] = observed_fraction(robot_pos, target_pos, cp.sensing_radius)
        if not coverage:
            cov_out[t] = np.nan  # not asked for: eq. 2 is a fifth of the cost of a step
        elif t > 0 and _same(robot_pos, last_pos):
            cov_out[t] = cov_out[t - 1]  # no robot moved (always so for SN): same union
        else:
            cov_out[t] = covered_area(robot_pos, cp.sensing_radius, size, coverage_work) / (size * size)
            last_pos[:] = robot_pos
        if record:
            robot_track[t + 1] = robot_pos
            target_track[t + 1] = target_pos


@njit(cache=True, parallel=True)
def _simulate_batch(robot_pos, robot_vel, robot_heading, robot_turn, target_pos, target_vel,
                    search_table, keys, steps, leg_steps, cp, dp, npar, table, mp,
                    obs_out, cov_out, counters, sums, estimates, coverage, record, robot_track, target_track,
                    local):
    for k in prange(robot_pos.shape[0]):
        simulate_trial(robot_pos[k], robot_vel[k], robot_heading[k], robot_turn[k],
                       target_pos[k], target_vel[k], search_table[k], keys[k], steps, leg_steps,
                       cp, dp, npar, table, mp, obs_out[k], cov_out[k], counters[k], sums[k], estimates,
                       coverage, record, robot_track[k], target_track[k], local)


def run_ideal(s: Scenario, record: bool = False, first_trial: int = 0,
              estimates: bool = False, coverage: bool = True, cells: bool | None = None) -> IdealResult:
    """Run ``s.trials`` trials (numbered from ``first_trial``) of the synchronous model.

    Trial k's result depends only on (seed, k, configuration): running trials 0-99 at once
    or one by one gives the same numbers. ``record`` keeps every state for pictures and for
    comparison with the networked engine; ``estimates`` measures ESTIMATE_NAMES; without
    ``coverage`` eq. 2 is not computed (coverage NaN; nothing else changes). ``cells``: the
    local step from LOCAL_MIN_N robots on (None), whatever n (True), never (False), where
    local_step_applies; the numbers are the same bit for bit, only the time differs.
    """
    worlds = [initial_world(s, first_trial + k) for k in range(s.trials)]
    return run_worlds(s, worlds, record, estimates, coverage, cells)


def local_step_applies(s: Scenario, estimates: bool = False, cells: bool | None = None) -> bool:
    """Whether run_ideal(s, estimates=..., cells=...) takes world.local_step's step: any network,
    memory and strategy, no ``estimates``, and ``cells`` True, or None with at least LOCAL_MIN_N robots."""
    return not estimates and (cells if cells is not None else s.robots >= LOCAL_MIN_N)


def run_worlds(s: Scenario, worlds: list[World], record: bool = False, estimates: bool = False,
               coverage: bool = True, cells: bool | None = None) -> IdealResult:
    """run_ideal from the given initial states (one per trial, ``s.robots`` robots and
    ``s.targets`` targets each), e.g. a layout built by hand."""
    T, n, m, steps = len(worlds), s.robots, s.targets, s.steps
    robot_pos = np.stack([w.robot_pos for w in worlds])
    robot_vel = np.stack([w.robot_vel for w in worlds])
    robot_heading = np.stack([w.robot_heading for w in worlds])
    robot_turn = np.stack([w.robot_turn_rate for w in worlds])
    target_pos = np.stack([w.target_pos for w in worlds])
    target_vel = np.stack([w.target_vel for w in worlds])
    search_table = np.stack([w.search_table for w in worlds])
    keys = np.array([w.network_key for w in worlds], dtype=np.uint64)
    obs = np.zeros((T, steps))
    cov = np.zeros((T, steps))
    counters = np.zeros((T, len(COUNTER_NAMES)), dtype=np.int64)
    sums = np.zeros((T, _SUMS))
    track_len = steps + 1 if record else 1
    robot_track = np.zeros((T, track_len, n, 2))
    target_track = np.zeros((T, track_len, m, 2))
    _simulate_batch(robot_pos, robot_vel, robot_heading, robot_turn, target_pos, target_vel,
                    search_table, keys, steps, s.search_leg_steps, control_params(s),
                    dynamics_params(s), network_params(s), delay_table(s), memory_params(s), obs, cov, counters,
                    sums, estimates, coverage, record, robot_track, target_track,
                    local_step_applies(s, estimates, cells))
    return IdealResult(
        scenario=s,
        observation=100.0 * obs.mean(axis=1),
        coverage=100.0 * cov.mean(axis=1),
        observation_series=obs,
        coverage_series=cov,
        messages={name: counters[:, c] for c, name in enumerate(COUNTER_NAMES)},
        robot_positions=robot_track if record else None,
        target_positions=target_track if record else None,
        estimates=_estimates(sums, n * steps) if estimates else None,
    )


def _estimates(sums: np.ndarray, robot_ticks: int) -> dict[str, np.ndarray]:
    with np.errstate(invalid="ignore", divide="ignore"):
        targeted = sums[:, 7]
        out = {name: sums[:, k] / (targeted if name.startswith("c_target") else robot_ticks)
               for k, name in enumerate(ESTIMATE_NAMES)}
    # the bias of what a robot used against the perfect-network weight, per trial
    out["c_robot_bias"] = out["c_robot"] - out["c_robot_perfect"]
    out["c_target_bias"] = out["c_target"] - out["c_target_perfect"]
    return out
