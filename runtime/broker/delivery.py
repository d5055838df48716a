"""The broker's delivery decisions, compiled: which request and response reaches whom, when.

The per-message fate (received by the radio, lost or not, its delay) is world.network.link_fate
(and table_delay), the functions the ideal engine's known_neighbours calls; these kernels only
apply them to the messages the agents actually sent, so both engines draw the same numbers.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from metrics.coverage import covered_area
from metrics.observation import observed_fraction, sensed_targets
from runtime.broker.records import OUT_OF_RANGE, STAT_NAMES
from swarm.dynamics import apply_dynamics, dynamics_params
from world.config import Scenario
from world.engine import initial_world
from world.inflight import empty_history, empty_queue, hold_late, record_state, release_due
from world.network import (
    LATE_REQUESTS,
    LATE_RESPONSES,
    LOST_REQUESTS,
    LOST_RESPONSES,
    REQUEST,
    RESPONSE,
    SENT_REQUESTS,
    SENT_RESPONSES,
    advance_links,
    command_lost,
    delay_table,
    in_reach,
    link_fate,
    network_params,
    table_delay,
)
from world.targets import move_targets


@njit(cache=True)
def request_fates(pos, senders, bad, key, tick, p, table, delivered, delay, counters, alive):
    """Decide every request of ``senders`` (int[k]) this tick; fill rows of delivered/delay.

    table: world.network.delay_table; delivered: bool[n, n], delay: float[n, n] ([sender,
    receiver]); counters: int64 stats; alive: bool[n], False for failed robots (they receive
    nothing, as if absent). The reach test is world.network.in_reach, as in known_neighbours. The caller counts
    ``requests_delivered`` when it really hands a request over (the wall clock may not).
    """
    n = pos.shape[0]
    for s in range(senders.shape[0]):
        i = senders[s]
        for j in range(n):
            delivered[i, j] = False
            if j == i or not alive[j]:
                continue
            if not in_reach(pos, i, j, p):
                counters[OUT_OF_RANGE] += 1
                continue
            counters[SENT_REQUESTS] += 1
            ok, d = link_fate(pos, bad[i, j], key, tick, i, j, REQUEST, p)
            if not ok:
                counters[LOST_REQUESTS] += 1
                continue
            if p.has_delay_table:
                d += table_delay(table, key, tick, i, j, REQUEST)
            if d > p.decision_time:
                counters[LATE_REQUESTS] += 1
            delivered[i, j] = True
            delay[i, j] = d


@njit(cache=True)
def response_fates(pos, responders, requesters, bad, key, tick, p, table, request_delay, on_time,
                   arrival, counters):
    """Decide the responses responders[k] -> requesters[k] (int[K]); fill on_time/arrival[K].

    A response arrives one message delay after its request did (arrival[k], seconds after
    the tick start; inf if lost); it counts as on time only if that is by the requester's
    decision point (the rule of world.network.known_neighbours), else it is late. The caller counts
    ``responses_delivered`` when it really hands an on-time one over.
    """
    for k in range(responders.shape[0]):
        j = responders[k]
        i = requesters[k]
        on_time[k] = False
        arrival[k] = np.inf
        counters[SENT_RESPONSES] += 1
        ok, d = link_fate(pos, bad[j, i], key, tick, j, i, RESPONSE, p)
        if not ok:
            counters[LOST_RESPONSES] += 1
            continue
        if p.has_delay_table:
            d += table_delay(table, key, tick, j, i, RESPONSE)
        t = request_delay[i, j] + d
        arrival[k] = t
        if t <= p.decision_time:
            on_time[k] = True
        else:
            counters[LATE_RESPONSES] += 1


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
    tiny = s.replace(robots=2, targets=1, trials=1, duration=s.dt)
    w = initial_world(tiny, 0)
    npar = network_params(tiny)
    table = delay_table(tiny)
    bad = np.zeros((2, 2), dtype=np.bool_)
    delivered = np.zeros((2, 2), dtype=np.bool_)
    delay = np.zeros((2, 2))
    counters = np.zeros(len(STAT_NAMES), dtype=np.int64)
    key = np.uint64(w.network_key)
    advance_links(bad, key, 0, npar)
    request_fates(w.robot_pos, np.arange(2, dtype=np.int64), bad, key, 0, npar, table, delivered, delay,
                  counters, np.ones(2, dtype=np.bool_))
    on_time, arrival = np.zeros(1, dtype=np.bool_), np.zeros(1)
    response_fates(w.robot_pos, np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64), bad, key, 0, npar,
                   table, delay, on_time, arrival, counters)
    horizon = max(1, s.memory)
    q_sent, q_delay = empty_queue(2, horizon)
    hist_pos, hist_vel = empty_history(2, horizon)
    record_state(hist_pos, hist_vel, 0, w.robot_pos, w.robot_vel)
    hold_late_responses(np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64), on_time, arrival, 0,
                        q_sent, q_delay, horizon, npar)
    release_due(q_sent, q_delay, 1, np.full((2, 2), -1, dtype=np.int64), np.zeros((2, 2)))
    command_lost(key, 0, 0, npar)
    sensed_targets(w.robot_pos, w.target_pos, tiny.sensing_radius, np.zeros((2, 1), dtype=np.bool_))
    apply_dynamics(w.robot_pos, w.robot_vel, w.robot_heading, w.robot_turn_rate, np.zeros((2, 2)),
                   dynamics_params(tiny))
    move_targets(w.target_pos, w.target_vel, tiny.dt, tiny.arena_size)
    observed_fraction(w.robot_pos, w.target_pos, tiny.sensing_radius)
    covered_area(w.robot_pos, tiny.sensing_radius, tiny.arena_size)

