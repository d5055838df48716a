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
