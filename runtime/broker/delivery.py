"""The broker's delivery decisions, compiled: which request and response reaches whom, when.

The fate of each request and response (received by the radio, lost or not, its delay, and how it
is counted) is world.network.request_fate and response_fate, the functions the ideal engine's
known_neighbours calls; these kernels only apply them to the messages the agents actually sent,
so both engines draw the same numbers.

Who can reach whom comes as lists (CSR: offsets per robot into one array of ids, ascending):
on the disc radio from cell lists (metrics.cells), so a tick costs O(n) and no n x n table is
held; the soft radio lets every pair try, so its lists hold all pairs. The requests and sensed
targets of a tick come back as lists per receiver in the same form.
"""

from __future__ import annotations

import msgspec
import numpy as np
from numba import njit

from metrics.cells import build_grid, partners_within
from metrics.coverage import covered_area
from metrics.observation import observed_fraction
from runtime.broker.records import OUT_OF_RANGE, STAT_NAMES
from swarm.dynamics import apply_dynamics, dynamics_params
from world.config import Scenario
from world.engine import initial_world
from world.inflight import empty_history, empty_queue, hold_late, record_state, release_due
from world.network import (
    SOFT,
    advance_links,
    command_lost,
    delay_table,
    network_params,
    request_fate,
    response_fate,
)
from world.targets import move_targets


@njit(cache=True)
def neighbour_lists(pos, p):
    """(offsets int64[n + 1], near int64[...]): the robots each robot's request can reach,
    ascending, itself included: within ``cr`` on the disc radio (cell lists, metrics.cells,
    the same squared distance as world.network.within_range: exact in either direction),
    everyone on the soft radio (world.network.in_reach). O(n) on the disc radio."""
    n = pos.shape[0]
    if p.radio == SOFT or n == 0:
        offsets = np.arange(n + 1, dtype=np.int64) * n
        near = np.empty(n * n, dtype=np.int64)
        for i in range(n):
            near[i * n:(i + 1) * n] = np.arange(n)
        return offsets, near
    r2 = p.comm_radius * p.comm_radius
    return partners_within(pos, pos, build_grid(pos, p.comm_radius), r2, False, False)


@njit(cache=True)
def request_lists(pos, near_offsets, near, is_sender, alive, bad, key, tick, p, table, counters):
    """Decide every request of the robots with ``is_sender`` (bool[n]) this tick, as lists
    per receiver: (offsets int64[n + 1], sender int64[...], delay float[...]); receiver j got
    the requests of sender[offsets[j]:offsets[j + 1]] (ascending), each ``delay`` s after the
    tick start (late ones included: the caller counts ``requests_late`` from the counters).

    near_offsets/near: neighbour_lists; alive: bool[n], False for failed robots (they
    receive nothing, as if absent); bad: link states (read only on a bursty model);
    counters: int64 stats. Every request to an alive robot out of reach counts as
    ``requests_out_of_range``. The caller counts ``requests_delivered`` when it really hands
    a request over (the wall clock may not).
    """
    n = pos.shape[0]
    offsets = np.zeros(n + 1, dtype=np.int64)
    sender = np.empty(near.shape[0], dtype=np.int64)
    delay = np.empty(near.shape[0])
    live = 0
    for j in range(n):
        live += alive[j]
    pairs = 0  # (sender, alive receiver other than itself) pairs: in reach or not
    for i in range(n):
        if is_sender[i]:
            pairs += live - alive[i]
    used = 0
    reached = 0
    for j in range(n):
        if alive[j]:
            for q in range(near_offsets[j], near_offsets[j + 1]):
                i = near[q]
                if i == j or not is_sender[i]:
                    continue
                reached += 1
                d = request_fate(pos, bad[i, j] if p.bursty else False, key, tick, i, j, p, table, counters)
                if d == np.inf:
                    continue
                sender[used] = i
                delay[used] = d
                used += 1
        offsets[j + 1] = used
    counters[OUT_OF_RANGE] += pairs - reached
    return offsets, sender[:used], delay[:used]


@njit(cache=True)
def request_delays(offsets, sender, delay, responders, requesters):
    """The delay of the request requesters[k] -> responders[k] in request_lists' lists (NaN
    if it was not delivered: the broker's validation refuses such an answer first)."""
    out = np.empty(responders.shape[0])
    for k in range(responders.shape[0]):
        j = responders[k]
        lo, hi = offsets[j], offsets[j + 1]
        q = lo + np.searchsorted(sender[lo:hi], requesters[k])
        out[k] = delay[q] if q < hi and sender[q] == requesters[k] else np.nan
    return out


@njit(cache=True)
def sensed_lists(robot_pos, target_pos, sensing_radius):
    """(offsets int64[n + 1], targets int64[...]): the targets within each robot's sensing
    radius, ascending, as metrics.observation.sensed_targets finds them (the same squared
    distance, target minus robot), by cell lists: O(n + m)."""
    if target_pos.shape[0] == 0 or not sensing_radius > 0.0:
        return np.zeros(robot_pos.shape[0] + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    r2 = sensing_radius * sensing_radius
    return partners_within(robot_pos, target_pos, build_grid(target_pos, sensing_radius), r2, False, False)


@njit(cache=True)
def commands_lost(key, tick, robots, p):
    """world.network.command_lost of each of ``robots`` (int[k]) this tick."""
    lost = np.zeros(robots.shape[0], dtype=np.bool_)
    for k in range(robots.shape[0]):
        lost[k] = command_lost(key, tick, robots[k], p)
    return lost


@njit(cache=True)
def response_fates(pos, responders, requesters, bad, key, tick, p, table, request_delay, on_time,
                   arrival, counters):
    """Decide the responses responders[k] -> requesters[k] (int[K]); fill on_time/arrival[K].

    request_delay[k]: the delay of the request requesters[k] -> responders[k] (its
    arrival after the tick start). A response arrives one message delay after its request
    did (arrival[k], seconds after the tick start; inf if lost); it counts as on time only if
    that is by the requester's decision point (the rule of world.network.known_neighbours),
    else it is late. The caller counts ``responses_delivered`` when it really hands an
    on-time one over.
    """
    for k in range(responders.shape[0]):
        j = responders[k]
        i = requesters[k]
        arrival[k] = response_fate(pos, bad[j, i] if p.bursty else False, key, tick, j, i, request_delay[k],
                                   p, table, counters)
        on_time[k] = arrival[k] <= p.decision_time


@njit(cache=True)
def hold_late_responses(responders, requesters, on_time, arrival, tick, q_sent, q_delay, horizon, p):
    """Memory: queue every response of response_fates that arrived, but late (world.inflight)."""
    for k in range(responders.shape[0]):
        if not on_time[k] and arrival[k] < np.inf:
            hold_late(q_sent, q_delay, requesters[k], responders[k], tick, arrival[k], horizon, p)


def warm_up(s: Scenario) -> None:
    """Call every compiled function the broker uses once, on a tiny world of ``s``'s kind.

    Loading numba's cached machine code costs ~0.5 s on the first call; doing it while the
    agents start up keeps it out of the first tick.
    """
    network = msgspec.structs.replace(s.network, delay_groups=min(s.network.delay_groups, 2))  # <= robots
    tiny = s.replace(robots=2, targets=1, trials=1, duration=s.dt, network=network)
    w = initial_world(tiny, 0)
    npar = network_params(tiny)
    table = delay_table(tiny)
    bad = np.zeros((2, 2), dtype=np.bool_)
    counters = np.zeros(len(STAT_NAMES), dtype=np.int64)
    key = np.uint64(w.network_key)
    advance_links(bad, key, 0, npar)
    alive = np.ones(2, dtype=np.bool_)
    near_offsets, near = neighbour_lists(w.robot_pos, npar)
    offsets, sender, delay = request_lists(w.robot_pos, near_offsets, near, alive, alive, bad, key, 0, npar,
                                           table, counters)
    responders, requesters = np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64)
    request_delay = request_delays(offsets, sender, delay, responders, requesters)
    on_time, arrival = np.zeros(1, dtype=np.bool_), np.zeros(1)
    response_fates(w.robot_pos, responders, requesters, bad, key, 0, npar, table, request_delay, on_time,
                   arrival, counters)
    horizon = max(1, s.memory)
    q_sent, q_delay = empty_queue(2, horizon)
    hist_pos, hist_vel = empty_history(2, horizon)
    record_state(hist_pos, hist_vel, 0, w.robot_pos, w.robot_vel)
    hold_late_responses(np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64), on_time, arrival, 0,
                        q_sent, q_delay, horizon, npar)
    release_due(q_sent, q_delay, 1, np.full((2, 2), -1, dtype=np.int64), np.zeros((2, 2)))
    commands_lost(key, 0, responders, npar)
    sensed_lists(w.robot_pos, w.target_pos, tiny.sensing_radius)
    apply_dynamics(w.robot_pos, w.robot_vel, w.robot_heading, w.robot_turn_rate, np.zeros((2, 2)),
                   dynamics_params(tiny))
    move_targets(w.target_pos, w.target_vel, tiny.dt, tiny.arena_size)
    observed_fraction(w.robot_pos, w.target_pos, tiny.sensing_radius)
    covered_area(w.robot_pos, tiny.sensing_radius, tiny.arena_size)

