"""Late responses in flight, and the recent states they carry.

A response that misses its requester's decision point (world.network.known_neighbours) is not
lost: it reaches the requester ``late_ticks`` ticks later, carrying the responder's position
and velocity of the tick it was sent. Only robots that remember (``memory = K >= 1``) can use
it, and only while it is at most K ticks old, so a response heard more than K ticks after it
was sent is dropped here (it is still counted as late).

The queue is a ring of K + 1 slots of ``[n, n]`` arrays (requester, responder) holding the
tick each response was sent (and its delay), one slot per arrival tick: a slot holds only
responses heard at one tick, because every held response is heard 1..K ticks after its own.
The state a response carries is looked up in the history, a ring of the robots' positions and
velocities of the last K + 1 ticks, so nothing but ticks is copied per message. The ideal
engine releases a slot into every robot's memory; the broker into the tick's
ResponseDelivery. Of two reports of one pair the fresher (later sent) one wins, as in a
robot's memory (swarm.memory).

The engine's local step (world.local_step) holds the same queue as lists instead
(:func:`empty_late_lists`): per arrival slot, the (requester, responder, sent tick) of each
response held, appended as they come and handed out grouped by requester
(:func:`release_due_lists`). A slot never holds more than the late responses of K ticks, and
its lists grow (doubling) when a tick's would not fit: nothing is dropped but what is too old.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from swarm.memory import NEVER
from world.network import late_ticks


@njit(cache=True)
def empty_queue(n, horizon):
    """(sent, delay) of a queue holding nothing among n robots, for memory horizon K."""
    return np.full((horizon + 1, n, n), NEVER, dtype=np.int64), np.zeros((horizon + 1, n, n))


@njit(cache=True)
def empty_history(n, horizon):
    """(pos, vel) rings of the last K + 1 ticks of n robots."""
    return np.zeros((horizon + 1, n, 2)), np.zeros((horizon + 1, n, 2))


@njit(cache=True)
def record_state(hist_pos, hist_vel, tick, pos, vel) -> None:
    """Keep the robots' state of ``tick`` (what their reports of that tick carry)."""
    slot = tick % hist_pos.shape[0]
    hist_pos[slot] = pos
    hist_vel[slot] = vel


@njit(cache=True)
def hold_late(q_sent, q_delay, requester, responder, tick, total_delay, horizon, p) -> bool:
    """Queue responder's late response of ``tick`` to requester; False if it would be too old
    to use when heard (more than ``horizon`` ticks: world.network.response_fate counted it
    ``responses_too_old`` by the same test)."""
    after = late_ticks(total_delay, p)
    if after > horizon:
        return False
    slot = (tick + after) % q_sent.shape[0]
    if tick > q_sent[slot, requester, responder]:
        q_sent[slot, requester, responder] = tick
        q_delay[slot, requester, responder] = total_delay
    return True


@njit(cache=True)
def mark_due(q_sent, tick, out) -> None:
    """out[i, j] = a response of j is due to reach i at ``tick`` (before release_due empties
    the slot): who answers at this decision point with a late response (forget_unanswered)."""
    slot = tick % q_sent.shape[0]
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = q_sent[slot, i, j] != NEVER


@njit(cache=True)
def release_due(q_sent, q_delay, tick, sent, delay) -> int:
    """Hand every response heard at ``tick`` to sent[i, j] (the tick of requester i's freshest
    report of j, kept if fresher) and delay[i, j]; empty the slot; return how many."""
    slot = tick % q_sent.shape[0]
    count = 0
    n = q_sent.shape[1]
    for i in range(n):
        for j in range(n):
            t = q_sent[slot, i, j]
            if t == NEVER:
                continue
            if t > sent[i, j]:
                sent[i, j] = t
                delay[i, j] = q_delay[slot, i, j]
            q_sent[slot, i, j] = NEVER
            count += 1
    return count


@njit(cache=True)
def empty_late_lists(horizon, capacity):
    """(requester, responder, sent, count): a list queue holding nothing, for memory horizon K:
    int64[K + 1, capacity] each (slot = arrival tick mod K + 1) and int64[K + 1] entries per slot."""
    slots = horizon + 1
    return (np.zeros((slots, capacity), dtype=np.int64), np.zeros((slots, capacity), dtype=np.int64),
            np.zeros((slots, capacity), dtype=np.int64), np.zeros(slots, dtype=np.int64))


@njit(cache=True)
def _grown(a, capacity):
    out = np.zeros((a.shape[0], capacity), dtype=a.dtype)
    out[:, :a.shape[1]] = a
    return out


@njit(cache=True)
def hold_late_lists(queue, late_offsets, late_from, late_arrival, tick, horizon, p):
    """hold_late for each late response of ``tick`` (requester i, responder late_from[e], arrival
    late_arrival[e], e in late_offsets[i]:late_offsets[i + 1]): appended to the slot of the
    decision point it reaches, unless it would be too old; returns the queue (grown if needed)."""
    q_req, q_resp, q_sent, q_count = queue
    slots = q_req.shape[0]
    need = q_count.copy()
    for e in range(late_from.shape[0]):
        after = late_ticks(late_arrival[e], p)
        if after <= horizon:
            need[(tick + after) % slots] += 1
    most = need.max()
    if most > q_req.shape[1]:  # grow, never drop
        capacity = max(most, 2 * q_req.shape[1])
        q_req, q_resp, q_sent = _grown(q_req, capacity), _grown(q_resp, capacity), _grown(q_sent, capacity)
    for i in range(late_offsets.shape[0] - 1):
        for e in range(late_offsets[i], late_offsets[i + 1]):
            after = late_ticks(late_arrival[e], p)
            if after > horizon:
                continue
            slot = (tick + after) % slots
            c = q_count[slot]
            q_req[slot, c] = i
            q_resp[slot, c] = late_from[e]
            q_sent[slot, c] = tick
            q_count[slot] = c + 1
    return q_req, q_resp, q_sent, q_count


@njit(cache=True)
def release_due_lists(queue, tick, n):
    """The responses heard at ``tick`` as CSR over requesters (offsets int64[n + 1], responder,
    sent), each requester's in the order held; empties the slot."""
    q_req, q_resp, q_sent, q_count = queue
    slot = tick % q_req.shape[0]
    c = q_count[slot]
    offsets = np.zeros(n + 1, dtype=np.int64)
    for e in range(c):
        offsets[q_req[slot, e] + 1] += 1
    for i in range(n):
        offsets[i + 1] += offsets[i]
    fill = offsets[:-1].copy()
    responder = np.empty(c, dtype=np.int64)
    sent = np.empty(c, dtype=np.int64)
    for e in range(c):  # a counting sort by requester, stable
        i = q_req[slot, e]
        responder[fill[i]] = q_resp[slot, e]
        sent[fill[i]] = q_sent[slot, e]
        fill[i] += 1
    q_count[slot] = 0
    return offsets, responder, sent
