"""The wall clock: ticks on a real timer, messages relayed as they arrive (not deterministic).

Each tick lasts ``dt / time_scale`` wall seconds. A request or response is decided the
moment it arrives (runtime.broker.delivery, the same draws as the virtual clock) and
delivered after its simulated delay, scaled, in a message of its own; a robot decides on its
own timer with whatever came, and a command that misses the end of the tick is not applied.
With memory (``Scenario.memory`` >= 1) a response that misses the decision point is still
delivered if it arrives before the tick ends (the robot keeps it for the next tick); one later
than the tick is dropped (the wall clock does not carry messages across ticks).

What is counted is what really happened: a request is ``requests_delivered`` when it is handed
over, ``requests_expired`` when its tick ended first; a response that reaches its requester
after the decision point, or after the tick, is ``responses_late`` (once), and also
``responses_too_old`` when nobody can use it: it came after the tick's end, or memory is 0
(the wall clock decides this by when a response really arrives, not by the model's
``late_ticks``, because it carries nothing across ticks). A robot without a
valid entry for longer than the deadline is failed ("unresponsive", or "rejected" if its
entries were refused) and resumed when a valid entry of it arrives again.

The broker also measures how long robots take to answer (``reply_delays``: (trial, wall
seconds) pairs): from the Sensing of a tick to each robot's Requests, and from each
RequestDelivery to the Responses that answer it. These are the real network's message
delays, as the broker sees them (docs/protocol.md, "Message delays").
"""

from __future__ import annotations

import asyncio

import numpy as np

from runtime import wire
from runtime.broker.delivery import neighbour_lists, request_lists, response_fates
from runtime.broker.incoming import Step
from runtime.broker.records import REQUESTS_DELIVERED, RESPONSES_DELIVERED, STAT_INDEX
from world.inflight import record_state
from world.network import LATE_RESPONSES, TOO_OLD_RESPONSES, advance_links


class WallClock:
    """Broker mixin: the wall clock's tick and relays."""

    async def _wall_tick(self, trial: int, t: int, start: float) -> float:
        """One real-time tick of ``dt / time_scale`` wall seconds; returns the next start."""
        loop = asyncio.get_running_loop()
        s = self.s
        period = s.dt / self.time_scale
        now = loop.time()
        if start < now - period:  # far behind (e.g. a pause): do not try to catch up
            start = now
        await asyncio.sleep(max(0.0, start - now))
        self._tick_start = loop.time()
        self._tick_end = self._tick_start + period
        self._decision_at = self._tick_start + s.network.decision_time / self.time_scale
        advance_links(self._bad, self._key, t, self._npar)
        record_state(self._hist_pos, self._hist_vel, t, self._pos, self._vel)
        self._asked_at: dict[int, float] = {}  # robot -> when its last RequestDelivery left
        if t == 0 and trial == 0:  # the deadline counts from the start, the first one longer
            self._last_heard[:] = self._tick_start + self.first_deadline - self.step_timeout
        self._check_silence()
        self._near = neighbour_lists(self._pos, self._npar)
        self._delivered[:] = False
        self._heard_list: list[tuple[int, int]] = []  # (requester, responder) heard in time
        self._requested: set[int] = set()
        self._answered = {}
        self._tick_commands = {}
        self._step = Step(wire.Requests, trial, t, set())
        self._send_sensing(trial, t)
        end = self._tick_end
        inbox = self._inbox
        while True:
            remaining = end - loop.time()
            if remaining <= 0:
                break
            try:
                async with asyncio.timeout(remaining):
                    item = await inbox.get()
            except TimeoutError:
                break
            self._handle(item)
        self._step = None
        self._expire_in_flight()
        force = self._force
        force[:] = 0.0
        applied = 0
        for i, (fx, fy) in self._tick_commands.items():
            if self._alive[i]:
                force[i, 0] = fx
                force[i, 1] = fy
                applied += 1
        self._stats[STAT_INDEX["commands_applied"]] += applied
        # A failed robot misses nothing: it is not expected to command.
        self._stats[STAT_INDEX["commands_missing"]] += int(self._alive.sum()) - applied
        self._heard_pairs = self._pairs_heard
        return end

    def _relay_requests(self, entries: list[wire.Request]) -> None:
        """Wall clock: decide each request now, deliver it after its (scaled) delay."""
        self._stats[STAT_INDEX["requests_sent"]] += len(entries)
        senders = np.asarray([e.robot for e in entries], dtype=np.int64)
        self._requested.update(senders.tolist())
        now = asyncio.get_running_loop().time()
        # Sensing -> Requests, once per robot
        self.reply_delays.extend([(self._trial, now - self._tick_start)] * len(entries))
        is_sender = np.zeros(self.s.robots, dtype=np.bool_)
        is_sender[senders] = True
        offsets, sender, delay = request_lists(self._pos, *self._near, is_sender, self._alive, self._bad,
                                               self._key, self._step.tick, self._npar, self._table, self._stats)
        receiver = np.repeat(np.arange(self.s.robots), np.diff(offsets))
        self._delivered[sender, receiver] = True
        self._delay[sender, receiver] = delay
        step = self._step
        for k in np.lexsort((receiver, sender)):  # per sender, as they were asked
            self._later(float(delay[k]), step, wire.RequestDelivery, int(receiver[k]), int(sender[k]))

    def _relay_responses(self, entries: list[wire.Response]) -> None:
        """Wall clock: decide each response now; deliver it if it beats the decision point (or,
        with memory, the end of the tick: the robot keeps it for the next one)."""
        step = self._step
        now = asyncio.get_running_loop().time()
        for e in entries:  # RequestDelivery -> Responses, per robot
            asked = self._asked_at.get(e.robot)
            if asked is not None:
                self.reply_delays.append((self._trial, now - asked))
        responders = np.asarray([e.robot for e in entries for _ in e.to], dtype=np.int64)
        requesters = np.asarray([i for e in entries for i in e.to], dtype=np.int64)
        on_time = np.zeros(len(responders), dtype=np.bool_)
        arrival = np.zeros(len(responders))
        too_old = self._stats[TOO_OLD_RESPONSES]
        response_fates(self._pos, responders, requesters, self._bad, self._key, step.tick, self._npar,
                       self._table, self._delay[requesters, responders], on_time, arrival, self._stats)
        self._stats[TOO_OLD_RESPONSES] = too_old  # decided below and on arrival, by the real clock
        remember = self.s.memory > 0
        kept = on_time | (remember & (arrival <= self.s.dt))
        # Late by the model and not relayed (memory 0, or after the tick): nobody will use it.
        self._stats[TOO_OLD_RESPONSES] += int(np.count_nonzero(~kept & (arrival < np.inf)))
        for k in np.flatnonzero(kept):
            j, i = int(responders[k]), int(requesters[k])
            hold = arrival[k] - self._delay[i, j]  # the response's own delay
            self._later(hold, step, wire.ResponseDelivery, i, j, late=not on_time[k])

    def _later(self, sim_delay: float, step: Step, kind: type, receiver: int, sender: int,
               late: bool = False) -> None:
        """Deliver after ``sim_delay`` simulated seconds, scaled; ``late``: a response already
        counted late (the model put it after the decision point)."""
        loop = asyncio.get_running_loop()
        key = object()
        handle = loop.call_at(loop.time() + sim_delay / self.time_scale, self._deliver_one, step,
                              kind, receiver, sender, key, late)
        self._in_flight[key] = (handle, kind, late)

    def _expire_in_flight(self) -> None:
        """At a tick's end: what is still in flight will never count (a request expires, a
        response is late); count it now, in this tick's trial."""
        for handle, kind, late in self._in_flight.values():
            handle.cancel()
            if kind is wire.RequestDelivery:
                self._stats[STAT_INDEX["requests_expired"]] += 1
                continue
            if not late:
                self._stats[LATE_RESPONSES] += 1
            self._stats[TOO_OLD_RESPONSES] += 1  # the tick ended first: never used
        self._in_flight.clear()

    def _deliver_one(self, step: Step, kind: type, receiver: int, sender: int, key: object,
                     late: bool) -> None:
        self._in_flight.pop(key, None)
        now = asyncio.get_running_loop().time()
        # Past the tick's end is over even before the tick loop has noticed: on a loaded machine
        # this callback and the loop's timeout can fall due in the same turn of the event loop.
        over = (self._step is not step or not self.running or not self._alive[receiver]
                or now > self._tick_end)
        arrival = (now - self._tick_start) * self.time_scale  # simulated s after tick start
        if kind is wire.RequestDelivery:
            if over:  # the tick is over, or the receiver failed meanwhile: never delivered
                self._stats[STAT_INDEX["requests_expired"]] += 1
                return
            self._stats[REQUESTS_DELIVERED] += 1
            self._asked_at[receiver] = now
            node = self.nodes[self.owner[receiver]]
            heard = wire.Heard(robot=receiver, senders=[sender], x=[float(self._pos[sender, 0])],
                               y=[float(self._pos[sender, 1])], arrival=[arrival])
            self._send(node, kind(trial=step.trial, tick=step.tick, robots=[heard]))
            return
        if not late and (over or now > self._decision_at):  # the requester has decided already
            self._stats[LATE_RESPONSES] += 1
            late = True
        if over or (late and self.s.memory == 0):
            if late:
                self._stats[TOO_OLD_RESPONSES] += 1
            return  # nobody keeps it
        if not late:
            self._stats[RESPONSES_DELIVERED] += 1
            self._heard_list.append((receiver, sender))  # what the state stream shows
        node = self.nodes[self.owner[receiver]]
        heard = self._heard_responses(receiver, np.array([sender]), np.array([step.tick]),
                                      np.array([arrival]))
        self._send(node, kind(trial=step.trial, tick=step.tick, robots=[heard]))

    def _check_silence(self) -> None:
        """Wall clock: robots without a valid entry for longer than the deadline fail."""
        now = asyncio.get_running_loop().time()
        silent = np.flatnonzero(self._alive & (now - self._last_heard > self.step_timeout))
        if silent.size:
            self._fail_late(silent.tolist(), f"no valid entry for more than {self.step_timeout:g} s")

    @property
    def _pairs_heard(self) -> tuple[np.ndarray, np.ndarray]:
        pairs = np.asarray(self._heard_list, dtype=np.int64).reshape(-1, 2)
        return pairs[:, 0], pairs[:, 1]
