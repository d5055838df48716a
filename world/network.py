"""The network model shared by both engines: range, loss and latency of each message.

Every random outcome is a counter-based draw (world.seeding.draw) of (network key, tick,
sender, receiver, message kind). It needs no state and no order, so the ideal
engine (which evaluates every link of a tick at once) and the broker (which decides one
delivery at a time, as messages arrive) get the same outcome for the same message.

Semantics, per tick ``t`` and ordered pair of robots (i, j) with ``|q_i - q_j| <= cr``:

1. i's request reaches j unless lost; it arrives ``latency + jitter * u`` after tick start.
2. j answers every request it receives; the response reaches i unless lost, arriving
   one more message delay after the request arrived.
3. i knows j's position at its decision (``decision_time`` after tick start) iff both
   messages were delivered and the response arrived by then.

Loss is either independent (probability ``loss`` per message) or bursty: a Gilbert-Elliott
chain per directed link, advanced once per tick, with loss probabilities per state. The
request i->j uses the state of link (i, j), the response j->i that of link (j, i).
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from world.seeding import draw

REQUEST, RESPONSE, CHAIN, REQUEST_DELAY, RESPONSE_DELAY = 0, 1, 2, 3, 4

# Per-tick message counters (ideal engine and broker report the same ones).
SENT_REQUESTS, LOST_REQUESTS, LATE_REQUESTS, SENT_RESPONSES, LOST_RESPONSES, LATE_RESPONSES = range(6)
COUNTER_NAMES = ("requests_in_range", "requests_lost", "requests_late",
                 "responses_sent", "responses_lost", "responses_late")


class NetworkParams(NamedTuple):
    """Scalars of the network model, in a form compiled code can take."""

    comm_radius: float
    loss: float
    bursty: bool
    p_good_to_bad: float
    p_bad_to_good: float
    loss_good: float
    loss_bad: float
    latency: float
    jitter: float
    decision_time: float
    perfect: bool  # nothing can be lost or late: skip the draws


def network_params(scenario) -> NetworkParams:
    """NetworkParams of a validated Scenario."""
    net = scenario.network
    burst = net.burst
    return NetworkParams(
        comm_radius=float(scenario.comm_radius),
        loss=float(net.loss),
        bursty=burst is not None,
        p_good_to_bad=float(burst.p_good_to_bad) if burst else 0.0,
        p_bad_to_good=float(burst.p_bad_to_good) if burst else 0.0,
        loss_good=float(burst.loss_good) if burst else 0.0,
        loss_bad=float(burst.loss_bad) if burst else 0.0,
        latency=float(net.latency),
        jitter=float(net.jitter),
        decision_time=float(net.decision_time),
        perfect=net.is_perfect,
    )


@njit(cache=True)
def advance_links(bad, key, tick, p) -> None:
    """Advance every directed link's Gilbert-Elliott state to tick ``tick`` (in place).

    bad: bool[n, n]. A no-op unless the model is bursty. Called once per tick, before any
    message of that tick, by both engines.
    """
    if not p.bursty:
        return
    n = bad.shape[0]
    for s in range(n):
        for r in range(n):
            if s == r:
                continue
            u = draw(key, tick, s, r, CHAIN)
            if bad[s, r]:
                if u < p.p_bad_to_good:
                    bad[s, r] = False
            elif u < p.p_good_to_bad:
                bad[s, r] = True


@njit(cache=True)
def message_fate(link_bad, key, tick, sender, receiver, kind, p):
    """(delivered, delay) of one request (kind REQUEST) or response (kind RESPONSE)."""
    if p.perfect:
        return True, 0.0
    loss = (p.loss_bad if link_bad else p.loss_good) if p.bursty else p.loss
    delivered = loss <= 0.0 or draw(key, tick, sender, receiver, kind) >= loss
    delay = p.latency
    if p.jitter > 0.0:
        delay_kind = REQUEST_DELAY if kind == REQUEST else RESPONSE_DELAY
        delay += p.jitter * draw(key, tick, sender, receiver, delay_kind)
    return delivered, delay


@njit(cache=True, inline="always")
def within_range(pos, i, j, r2) -> bool:
    """|q_j - q_i|^2 <= r2: the communication-range test of both engines (one expression)."""
    dx = pos[j, 0] - pos[i, 0]
    dy = pos[j, 1] - pos[i, 1]
    return dx * dx + dy * dy <= r2


@njit(cache=True)
def known_neighbours(pos, bad, key, tick, p, known, counters) -> None:
    """known[i, j] = robot i learns robot j's position this tick (steps 1-3 above).

    pos: float[n, 2]; bad: link states after advance_links; known: bool[n, n] output;
    counters: int64[6] incremented (see COUNTER_NAMES).
    """
    n = pos.shape[0]
    r2 = p.comm_radius * p.comm_radius
    for i in range(n):
        known[i, i] = False
        for j in range(n):
            if j == i:
                continue
            if not within_range(pos, i, j, r2):
                known[i, j] = False
                continue
            counters[SENT_REQUESTS] += 1
            delivered, delay_request = message_fate(bad[i, j], key, tick, i, j, REQUEST, p)
            if not delivered:
                counters[LOST_REQUESTS] += 1
                known[i, j] = False
                continue
            if delay_request > p.decision_time:
                counters[LATE_REQUESTS] += 1
            counters[SENT_RESPONSES] += 1
            delivered, delay_response = message_fate(bad[j, i], key, tick, j, i, RESPONSE, p)
            if not delivered:
                counters[LOST_RESPONSES] += 1
                known[i, j] = False
                continue
            on_time = delay_request + delay_response <= p.decision_time
            if not on_time:
                counters[LATE_RESPONSES] += 1
            known[i, j] = on_time
