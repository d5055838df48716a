"""The network model shared by both engines: range, radio, loss and latency of each message.

Every random outcome is a counter-based draw (world.seeding.draw) of (network key, tick,
sender, receiver, message kind). It needs no state and no order, so the ideal
engine (which evaluates every link of a tick at once) and the broker (which decides one
delivery at a time, as messages arrive) get the same outcome for the same message.

Semantics, per tick ``t`` and ordered pair of robots (i, j) with ``|q_i - q_j| <= cr``:

1. i's request reaches j unless lost; it arrives one message delay (:func:`message_fate`)
   after tick start.
2. j answers every request it receives; the response reaches i unless lost, arriving
   one more message delay after the request arrived.
3. i hears j's response at its decision (``decision_time`` after tick start) iff both
   messages were delivered and the response arrived by then; a response that arrives later
   is *late*: it reaches i at the first decision point after its arrival
   (:func:`late_ticks` ticks later), where i may keep it as memory (swarm/memory.py).

Loss is either independent (probability ``loss`` per message) or bursty: a Gilbert-Elliott
chain per directed link, advanced once per tick, with loss probabilities per state. The
request i->j uses the state of link (i, j), the response j->i that of link (j, i).

The radio decides who can hear whom. ``disc``: every pair within ``cr`` (the paper's
communication range), nobody beyond. ``soft``: every pair may, each message received with
probability :func:`reception_probability` (a logistic in distance, 1/2 at ``cr``), on its own
draw, before loss applies. A message's delay is ``latency + jitter * x`` with x from the
message's delay draw u ~ U[0, 1): ``delay_model`` "uniform" x = u (so at most latency +
jitter), "exponential" x = -log(1 - u) ~ Exp(1) (a shifted exponential: minimum latency, mean
latency + jitter, unbounded), plus, when the model has a ``delay_table`` (an empirical
distribution, e.g. measured on a real network), that table's quantile at another draw: the
message's own (``delay_groups`` 0), or with ``delay_groups`` g >= 1 one draw per group of
robots and tick, shared by every message the group's robots send that tick (requests and
responses): the robots split into agent processes as ``launch.py`` does with
``--agents-per-process ceil(n / g)`` (:func:`delay_group_size`), so one slow process delays
all its robots at once.

A command (the force a robot asks for) misses its tick with probability ``command_loss``:
the robot then gets zero force that tick, as in the wall clock when a command comes late.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from world.seeding import draw

REQUEST, RESPONSE, CHAIN, REQUEST_DELAY, RESPONSE_DELAY = 0, 1, 2, 3, 4
# Draw kinds added with the soft radio, the delay table and command loss (the ones above keep
# their numbers, so the disc model draws exactly what it drew before).
REQUEST_RADIO, RESPONSE_RADIO, REQUEST_TABLE, RESPONSE_TABLE, COMMAND, CHAIN_START = 5, 6, 7, 8, 9, 10
GROUP_TABLE = 11  # the delay table's draw of one group of robots (delay_groups) per tick
DISC, SOFT = 0, 1
DELAY_QUANTILES = 101  # an empirical delay distribution as its 0, 1, ..., 100 % quantiles
RADIO_CODES = {"disc": DISC, "soft": SOFT}

# Per-tick message counters (ideal engine and broker report the same ones). responses_too_old:
# of the late responses, those heard more than the memory horizon K ticks after they were sent
# (late_ticks > K), which no robot can use (world.inflight drops them; with K = 0 every late one).
SENT_REQUESTS, LOST_REQUESTS, LATE_REQUESTS, SENT_RESPONSES, LOST_RESPONSES, LATE_RESPONSES = range(6)
TOO_OLD_RESPONSES = 6
COUNTER_NAMES = ("requests_in_range", "requests_lost", "requests_late",
                 "responses_sent", "responses_lost", "responses_late", "responses_too_old")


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
    exponential: bool  # delay_model "exponential" (else "uniform")
    decision_time: float
    perfect: bool  # nothing can be lost or late: skip the draws
    radio: int  # DISC or SOFT
    radio_width: float
    has_delay_table: bool  # the table itself is an array argument (delay_table()): an array
    # inside this tuple would cost a reference count at every use in the compiled loops
    group_size: int  # robots per delay group (delay_group_size); 0: a table draw per message
    command_loss: float
    dt: float  # the tick, for late arrivals
    horizon: int  # the memory K (Scenario.memory): a late response heard later is too old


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
        exponential=net.delay_model == "exponential",
        decision_time=float(net.decision_time),
        perfect=net.is_perfect,
        radio=RADIO_CODES[net.radio],
        radio_width=float(net.radio_width),
        has_delay_table=bool(net.delay_table),
        group_size=delay_group_size(scenario.robots, net.delay_groups),
        command_loss=float(net.command_loss),
        dt=float(scenario.dt),
        horizon=int(scenario.memory),
    )


@njit(cache=True)
def advance_links(bad, key, tick, p) -> None:
    """Advance every directed link's Gilbert-Elliott state to tick ``tick`` (in place).

    bad: bool[n, n]. A no-op unless the model is bursty. Called once per tick, before any
    message of that tick, by both engines. At tick 0 each link first takes its state from
    the chain's stationary distribution (bad with p_gb / (p_gb + p_bg)), so the loss is at
    its stated mean from the first tick on, not only after the chain has mixed.
    """
    if not p.bursty:
        return
    n = bad.shape[0]
    rate = p.p_good_to_bad + p.p_bad_to_good
    stationary_bad = p.p_good_to_bad / rate if rate > 0.0 else 0.0
    for s in range(n):
        for r in range(n):
            if s == r:
                continue
            if tick == 0:
                bad[s, r] = draw(key, 0, s, r, CHAIN_START) < stationary_bad
            u = draw(key, tick, s, r, CHAIN)
            if bad[s, r]:
                if u < p.p_bad_to_good:
                    bad[s, r] = False
            elif u < p.p_good_to_bad:
                bad[s, r] = True


@njit(cache=True, inline="always")
def message_fate(link_bad, key, tick, sender, receiver, kind, p):
    """(delivered, delay) of one request (kind REQUEST) or response (kind RESPONSE)."""
    if p.perfect:
        return True, 0.0
    loss = (p.loss_bad if link_bad else p.loss_good) if p.bursty else p.loss
    delivered = loss <= 0.0 or draw(key, tick, sender, receiver, kind) >= loss
    delay = p.latency
    if p.jitter > 0.0:
        delay_kind = REQUEST_DELAY if kind == REQUEST else RESPONSE_DELAY
        delay += p.jitter * jitter_shape(draw(key, tick, sender, receiver, delay_kind), p)
    return delivered, delay


@njit(cache=True, inline="always")
def jitter_shape(u, p) -> float:
    """The delay beyond ``latency``, in units of ``jitter``, from the message's draw u ~ U[0, 1):
    u itself ("uniform") or the Exp(1) quantile -log(1 - u) ("exponential", by inversion)."""
    if p.exponential:
        return -math.log1p(-u)
    return u


def delay_group_size(robots: int, groups: int) -> int:
    """Robots per delay group when ``robots`` are split into ``groups`` agent processes as
    ``launch.py agent --agents-per-process K`` splits its ids (contiguous chunks of K =
    ceil(robots / groups), robot i in group i // K: 1 group is the one-process layout,
    ``robots`` groups one robot per process); 0 for groups = 0 (no grouping). The number of
    distinct groups is ceil(robots / K), which can be fewer than ``groups`` (7 robots in 4
    groups: K = 2, groups {0, 1}, {2, 3}, {4, 5}, {6})."""
    return 0 if groups == 0 else -(-robots // groups)


def delay_table(scenario) -> np.ndarray:
    """The scenario's delay table as float[DELAY_QUANTILES]: quantiles at 0, 1/100, ..., 1 of
    the one given (k quantiles at equally spaced probabilities), linear in between, so exact
    when 100 is a multiple of k - 1; zeros when there is none (p.has_delay_table False)."""
    given = np.asarray(scenario.network.delay_table, dtype=np.float64)
    if given.size == 0:
        return np.zeros(DELAY_QUANTILES)
    levels = np.linspace(0.0, 1.0, DELAY_QUANTILES)
    return np.interp(levels, np.linspace(0.0, 1.0, given.size), given)


@njit(cache=True)
def table_delay(table, key, tick, sender, receiver, kind, p) -> float:
    """The delay table's share of one message's delay: its quantile at the message's own draw,
    or (p.group_size > 0) at the one draw of the sender's delay group for this tick.

    request_fate and response_fate add it (when p.has_delay_table), not link_fate: an array
    passed through an inlined function costs reference counts on every message, table or not
    (the two fates' arrays cost the lossy path 4-7 % against three inlined copies of their code,
    the price of one copy).
    """
    if p.group_size > 0:
        group = sender // p.group_size
        return table_quantile(table, draw(key, tick, group, group, GROUP_TABLE))
    table_kind = REQUEST_TABLE if kind == REQUEST else RESPONSE_TABLE
    return table_quantile(table, draw(key, tick, sender, receiver, table_kind))


@njit(cache=True, inline="always")
def table_quantile(table, u) -> float:
    """The empirical distribution's quantile at u in [0, 1): linear between the table's
    DELAY_QUANTILES entries (quantiles at probabilities 0, 1/100, ..., 1)."""
    x = u * (DELAY_QUANTILES - 1)
    k = min(int(x), DELAY_QUANTILES - 2)
    return table[k] + (x - k) * (table[k + 1] - table[k])


@njit(cache=True, inline="always")
def reception_probability(distance, p) -> float:
    """Soft radio: P(a message over ``distance`` is received) = 1 / (1 + exp((d - cr) / w)).

    1/2 at cr, 0.88 at cr - 2w, 0.12 at cr + 2w; the 10-90 % band is 2 ln 9 w = 4.39 w wide.
    """
    return 1.0 / (1.0 + math.exp((distance - p.comm_radius) / p.radio_width))


# The soft radio's reach for the engine's local step: beyond radio_reach a message is received
# with probability below SOFT_EPSILON, so the local step treats it as lost without drawing.
SOFT_EPSILON = 1e-9


@njit(cache=True, inline="always")
def radio_reach(p) -> float:
    """The distance beyond which a message is not received: ``cr`` on the disc radio (exactly);
    on the soft radio where reception_probability falls to SOFT_EPSILON, cr + w ln(1/eps - 1)
    = cr + 20.72 w (92.2 m at cr = 30, w = 3): every pair farther apart has a smaller chance."""
    if p.radio == SOFT:
        return p.comm_radius + p.radio_width * math.log(1.0 / SOFT_EPSILON - 1.0)
    return p.comm_radius


@njit(cache=True, inline="always")
def in_reach(pos, i, j, p) -> bool:
    """Whether a message from i can reach j at all: within cr (disc) or always (soft)."""
    if p.radio == SOFT:
        return True
    return within_range(pos, i, j, p.comm_radius * p.comm_radius)


@njit(cache=True, inline="always")
def link_fate(pos, link_bad, key, tick, sender, receiver, kind, p):
    """(delivered, delay) of one message between robots in reach: radio reception, then
    message_fate (loss and delay). The disc radio receives everything in reach."""
    if p.perfect:
        return True, 0.0
    delivered, delay = message_fate(link_bad, key, tick, sender, receiver, kind, p)
    if p.radio == SOFT and delivered:
        dx = pos[receiver, 0] - pos[sender, 0]
        dy = pos[receiver, 1] - pos[sender, 1]
        radio_kind = REQUEST_RADIO if kind == REQUEST else RESPONSE_RADIO
        delivered = received(draw(key, tick, sender, receiver, radio_kind), math.sqrt(dx * dx + dy * dy), p)
    return delivered, delay


# reception_probability's bounds 2, 5 and 10 widths beyond cr, 1 / (1 + e^k), each raised by a
# relative 1e-9, far above the rounding of the exponential and the division: a draw at or above
# the bound of its distance is not received, whatever the last bits of the probability.
_TAIL_2 = 1.0 / (1.0 + math.exp(2.0)) * (1.0 + 1e-9)
_TAIL_5 = 1.0 / (1.0 + math.exp(5.0)) * (1.0 + 1e-9)
_TAIL_10 = 1.0 / (1.0 + math.exp(10.0)) * (1.0 + 1e-9)


@njit(cache=True, inline="always")
def received(u, distance, p) -> bool:
    """u < reception_probability(distance), without the exponential where the answer is sure:
    the probability is >= 1/2 within cr and <= 1/2 beyond (exactly, in floating point too), and
    below the bounds above 2, 5 and 10 widths beyond cr."""
    if distance <= p.comm_radius:
        if u < 0.5:
            return True
    elif u >= 0.5:
        return False
    else:
        beyond = distance - p.comm_radius
        if beyond >= 10.0 * p.radio_width:
            if u >= _TAIL_10:
                return False
        elif beyond >= 5.0 * p.radio_width:
            if u >= _TAIL_5:
                return False
        elif beyond >= 2.0 * p.radio_width and u >= _TAIL_2:
            return False
    return u < reception_probability(distance, p)


@njit(cache=True)
def late_ticks(total_delay, p) -> int:
    """Ticks after its own tick at which a late response (arriving ``total_delay`` s after the
    tick start, later than the decision time) is heard: the first decision point after it."""
    return max(1, int(math.ceil((total_delay - p.decision_time) / p.dt)))


@njit(cache=True, inline="always")
def command_lost(key, tick, robot, p) -> bool:
    """Whether robot's command of this tick misses it (probability command_loss)."""
    return p.command_loss > 0.0 and draw(key, tick, robot, robot, COMMAND) < p.command_loss


@njit(cache=True, inline="always")
def within_range(pos, i, j, r2) -> bool:
    """|q_j - q_i|^2 <= r2: the communication-range test of both engines (one expression)."""
    dx = pos[j, 0] - pos[i, 0]
    dy = pos[j, 1] - pos[i, 1]
    return dx * dx + dy * dy <= r2


@njit(cache=True, inline="always")
def request_fate(pos, link_bad, key, tick, i, j, p, table, counters) -> float:
    """Robot i's request to robot j (step 1 above), counted (sent; lost, or late if it reaches
    j after the decision point): its delay in seconds after the tick start, inf if lost."""
    counters[SENT_REQUESTS] += 1
    delivered, delay = link_fate(pos, link_bad, key, tick, i, j, REQUEST, p)
    if not delivered:
        counters[LOST_REQUESTS] += 1
        return np.inf
    if p.has_delay_table:
        delay += table_delay(table, key, tick, i, j, REQUEST, p)
    if delay > p.decision_time:
        counters[LATE_REQUESTS] += 1
    return delay


@njit(cache=True, inline="always")
def response_fate(pos, link_bad, key, tick, j, i, request_delay, p, table, counters) -> float:
    """Robot j's response to robot i's request that arrived ``request_delay`` s after the tick
    start (steps 2-3 above), counted (sent; lost, or late if after i's decision point, and too
    old too if heard more than K ticks after it was sent): its arrival at i in seconds after the
    tick start, inf if lost."""
    counters[SENT_RESPONSES] += 1
    delivered, delay = link_fate(pos, link_bad, key, tick, j, i, RESPONSE, p)
    if not delivered:
        counters[LOST_RESPONSES] += 1
        return np.inf
    if p.has_delay_table:
        delay += table_delay(table, key, tick, j, i, RESPONSE, p)
    arrival = request_delay + delay
    if arrival > p.decision_time:
        counters[LATE_RESPONSES] += 1
        if late_ticks(arrival, p) > p.horizon:  # world.inflight.hold_late's test
            counters[TOO_OLD_RESPONSES] += 1
    return arrival


@njit(cache=True)
def known_neighbours(pos, bad, key, tick, p, table, known, arrival, counters) -> None:
    """known[i, j] = robot i learns robot j's position this tick (steps 1-3 above).

    pos: float[n, 2]; bad: link states after advance_links; table: delay_table(); known: bool[n, n] output;
    arrival: float[n, n] output, seconds after tick start at which j's response reached i
    (on time or late; inf if none did); counters: int64[len(COUNTER_NAMES)] incremented.
    """
    n = pos.shape[0]
    for i in range(n):
        known[i, i] = False
        arrival[i, i] = np.inf
        for j in range(n):
            if j == i:
                continue
            known[i, j] = False
            arrival[i, j] = np.inf
            if not in_reach(pos, i, j, p):
                continue
            if p.perfect:  # nothing to draw (the paper's network): skip the calls
                counters[SENT_REQUESTS] += 1
                counters[SENT_RESPONSES] += 1
                arrival[i, j] = 0.0
                known[i, j] = True
                continue
            delay = request_fate(pos, bad[i, j], key, tick, i, j, p, table, counters)
            if delay < np.inf:
                arrival[i, j] = response_fate(pos, bad[j, i], key, tick, j, i, delay, p, table, counters)
                known[i, j] = arrival[i, j] <= p.decision_time
