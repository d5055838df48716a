"""The virtual clock's tick: three barriers, every delivery decided in simulated time, as lists.

Each step waits for every robot that owes a message (runtime.broker.incoming._barrier), then
decides all of that step's messages at once in compiled code (runtime.broker.delivery) and
sends each node one batch. Who can hear whom comes from cell lists on the disc radio
(``neighbour_lists``), so a tick costs O(n) in the number of robots and holds no n x n table
(except the link states of a bursty model and, with memory, the late-response queue of
world.inflight). The Python left per tick is building and reading the wire messages.
"""

from __future__ import annotations

from itertools import chain

import numpy as np

from runtime import wire
from runtime.broker.delivery import (
    commands_lost,
    hold_late_responses,
    neighbour_lists,
    request_delays,
    request_lists,
    response_fates,
)
from runtime.broker.records import REQUESTS_DELIVERED, RESPONSES_DELIVERED, STAT_INDEX
from swarm.memory import NEVER
from world.inflight import record_state, release_due
from world.network import advance_links

_REQUESTS_SENT = STAT_INDEX["requests_sent"]
_APPLIED, _MISSING = STAT_INDEX["commands_applied"], STAT_INDEX["commands_missing"]


class VirtualClock:
    """Broker mixin: the lock-step tick of the virtual clock."""

    async def _virtual_tick(self, trial: int, t: int, _start: float) -> float:
        """One lock-step tick: three barriers; deliveries decided in simulated time."""
        s = self.s
        n = s.robots
        alive = self._alive
        advance_links(self._bad, self._key, t, self._npar)
        record_state(self._hist_pos, self._hist_vel, t, self._pos, self._vel)
        self._near = neighbour_lists(self._pos, self._npar)
        self._send_sensing(trial, t)

        requests = await self._barrier(wire.Requests, trial, t)
        self._stats[_REQUESTS_SENT] += len(requests)
        is_sender = np.zeros(n, dtype=np.bool_)
        is_sender[np.fromiter(requests, dtype=np.int64, count=len(requests))] = True
        offsets, sender, delay = request_lists(self._pos, *self._near, is_sender, alive, self._bad, self._key,
                                               t, self._npar, self._table, self._stats)
        self._requests_heard = (offsets, sender)  # what Responses are checked against
        self._deliver_requests(trial, t, offsets, sender, delay)
        self._stats[REQUESTS_DELIVERED] += sender.shape[0]

        # Only a robot that heard a request owes a Response (an empty one is optional).
        owing = np.flatnonzero(alive & (offsets[1:] > offsets[:-1])).tolist()
        responses = await self._barrier(wire.Responses, trial, t, owing)
        order = sorted(responses)
        tos = [responses[j].to for j in order]
        counts = np.fromiter(map(len, tos), dtype=np.int64, count=len(tos))
        responders = np.repeat(np.asarray(order, dtype=np.int64), counts)
        requesters = np.fromiter(chain.from_iterable(tos), dtype=np.int64, count=int(counts.sum()))
        request_delay = request_delays(offsets, sender, delay, responders, requesters)
        on_time = np.zeros(len(responders), dtype=np.bool_)
        arrival = np.zeros(len(responders))
        response_fates(self._pos, responders, requesters, self._bad, self._key, t, self._npar,
                       self._table, request_delay, on_time, arrival, self._stats)
        self._stats[RESPONSES_DELIVERED] += int(np.count_nonzero(on_time & alive[requesters]))
        heard = self._heard_at_decision(t, responders, requesters, on_time, arrival)
        keep = alive[heard[0]]
        heard = tuple(column[keep] for column in heard) if not keep.all() else heard
        now = heard[2] == t
        self._heard_pairs = (heard[0][now], heard[1][now])  # what the state stream shows
        self._deliver_responses(trial, t, *heard)

        commands = await self._barrier(wire.Commands, trial, t)
        robots = np.fromiter(commands, dtype=np.int64, count=len(commands))
        entries = list(commands.values())
        force = self._force
        force[robots, 0] = [c.fx for c in entries]
        force[robots, 1] = [c.fy for c in entries]
        lost = 0
        if self._npar.command_loss > 0.0:  # the model's command loss: zero force
            missed = robots[commands_lost(self._key, t, robots, self._npar)]
            force[missed] = 0.0
            lost = missed.shape[0]
        self._stats[_APPLIED] += len(commands) - lost
        self._stats[_MISSING] += lost
        return 0.0

    def _heard_at_decision(self, t: int, responders: np.ndarray, requesters: np.ndarray,
                           on_time: np.ndarray, arrival: np.ndarray) -> tuple[np.ndarray, ...]:
        """(requester, responder, sent, arrival) of every response heard at this decision
        point, sorted by requester then responder: this tick's on-time ones, then (memory) the
        late ones of earlier ticks that arrive now; this tick's late ones wait for theirs."""
        s = self.s
        if s.memory == 0:
            i, j = requesters[on_time], responders[on_time]
            order = np.lexsort((j, i))
            return i[order], j[order], np.full(order.shape[0], t, dtype=np.int64), arrival[on_time][order]
        n = s.robots
        sent = np.full((n, n), NEVER, dtype=np.int64)
        heard_at = np.zeros((n, n))
        release_due(self._q_sent, self._q_delay, t, sent, heard_at)
        hold_late_responses(responders, requesters, on_time, arrival, t, self._q_sent, self._q_delay,
                            s.memory, self._npar)
        sent[requesters[on_time], responders[on_time]] = t
        heard_at[requesters[on_time], responders[on_time]] = arrival[on_time]
        i, j = np.nonzero(sent != NEVER)
        return i, j, sent[i, j], heard_at[i, j]
