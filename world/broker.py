"""The world broker: ground truth, simulated time and every delivery decision, over Zenoh.

The broker opens a Zenoh router session, admits the robot agents (swarm.agent) that join,
and runs the mission as the paper's LDRT loop (DESIGN.md, docs/protocol.md). Per tick:

1. it sends each robot its pose and the targets within its sensing radius;
2. it collects every robot's request (its coordinates) and delivers each one to the robots
   within ``cr`` of the sender, deciding per link with the network model's counter-based
   draws (world.network.message_fate, the same function the ideal engine calls);
3. it collects the responses and delivers each one back to its requester if it is neither
   lost nor late (arriving after the requester's decision point);
4. it collects each robot's command (a force), applies the dynamics itself
   (swarm.dynamics.apply_dynamics, caps included), moves the targets and takes the metrics.

Two clocks, one logic (like SimPy's real-time environment, only the waiting differs):

* ``virtual`` (default): each step is a barrier. The broker waits for every robot's message
  before it delivers anything, and latency is simulated seconds, so a run depends only on
  its seed and configuration, never on OS scheduling: with the same network model it is
  bit-for-bit the ideal engine's run.
* ``wall``: ticks follow a real timer (``dt / time_scale`` wall seconds); messages are
  relayed as they arrive, held for their simulated delay (scaled); a robot decides on its
  own timer with whatever arrived, and a command that misses the end of the tick is not
  applied. Real network and scheduling effects enter: not deterministic.

Every incoming message is decoded with the typed schema (swarm.wire) and checked (size, known
node, its own robots, the current trial/tick/step, its true position, requests it really
received, finite forces); anything else is dropped and counted under ``invalid`` by reason.

Faults (docs/hosts.md): a robot whose node disconnects (its liveliness token goes: a killed
process, ~2 ms) or leaves, or that misses the ``deadline`` (wall seconds; default 2) of a step,
is marked *failed*: it stops (force and velocity zero), gets nothing more, its messages are
dropped, it no longer counts for observation and coverage, and the run goes on. Every failure
is recorded (robot, trial, tick, simulated and wall time, reason) in ``Broker.failures``. With
the virtual clock a failure is final; with the wall clock a robot that fell silent
("unresponsive": frozen, or its link down) keeps receiving its sensing and is resumed, also
recorded, as soon as a message from it arrives again.
"""

from __future__ import annotations

import asyncio
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import zenoh
from numba import njit

from metrics.coverage import covered_area
from metrics.observation import observed_fraction, sensed_targets
from swarm import wire
from swarm.dynamics import apply_dynamics, dynamics_params
from world.config import Scenario
from world.engine import initial_world
from world.targets import move_targets
from world.network import (COUNTER_NAMES, LATE_REQUESTS, LATE_RESPONSES, LOST_REQUESTS,
                           LOST_RESPONSES, REQUEST, RESPONSE, SENT_REQUESTS, SENT_RESPONSES,
                           advance_links, message_fate, network_params, within_range)
from world.transport import ALIVE, DATA, GONE, Inbox, Subscriptions, declare_reliable_publisher

# Message statistics: the ideal engine's six counters first (same meaning, same order), then
# what only real messaging has.
OUT_OF_RANGE, REQUESTS_DELIVERED, RESPONSES_DELIVERED = 6, 7, 8
STAT_NAMES = COUNTER_NAMES + (
    "requests_out_of_range",  # (sender, robot) pairs beyond cr: no delivery attempted
    "requests_delivered",  # reached the receiver (on time or late)
    "responses_delivered",  # reached the requester by its decision point
    "requests_sent",  # broadcasts accepted from robots
    "commands_applied",
    "commands_late",  # wall clock: arrived after the tick ended
    "commands_missing",  # wall clock: robot sent none in time (zero force applied)
    "invalid",  # wire messages dropped by validation (reasons in invalid_reasons)
    "wire_received",  # Zenoh samples taken in (all keys)
    "wire_sent",  # Zenoh samples published
)
_STAT_INDEX = {name: k for k, name in enumerate(STAT_NAMES)}

CLOCKS = ("virtual", "wall")
DEFAULT_DEADLINE_S = 2.0  # wall seconds a step waits for a live robot before it is failed


class BrokerError(RuntimeError):
    """The mission cannot go on (a robot never joined, an agent vanished, a deadline passed)."""


# --- compiled delivery decisions (the per-message fates come from world.network) ----------


@njit(cache=True)
def request_fates(pos, senders, bad, key, tick, p, delivered, delay, counters, alive):
    """Decide every request of ``senders`` (int[k]) this tick; fill rows of delivered/delay.

    delivered: bool[n, n], delay: float[n, n] ([sender, receiver]); counters: int64 stats;
    alive: bool[n], False for failed robots (they receive nothing, as if absent).
    The range test is world.network.within_range, as in known_neighbours.
    """
    n = pos.shape[0]
    r2 = p.comm_radius * p.comm_radius
    for s in range(senders.shape[0]):
        i = senders[s]
        for j in range(n):
            delivered[i, j] = False
            if j == i or not alive[j]:
                continue
            if not within_range(pos, i, j, r2):
                counters[OUT_OF_RANGE] += 1
                continue
            counters[SENT_REQUESTS] += 1
            ok, d = message_fate(bad[i, j], key, tick, i, j, REQUEST, p)
            if not ok:
                counters[LOST_REQUESTS] += 1
                continue
            if d > p.decision_time:
                counters[LATE_REQUESTS] += 1
            counters[REQUESTS_DELIVERED] += 1
            delivered[i, j] = True
            delay[i, j] = d


@njit(cache=True)
def response_fates(responders, requesters, bad, key, tick, p, request_delay, on_time, arrival,
                   counters):
    """Decide the responses responders[k] -> requesters[k] (int[K]); fill on_time/arrival[K].

    A response arrives one message delay after its request did; it counts only if that is
    by the requester's decision point (the rule of world.network.known_neighbours).
    """
    for k in range(responders.shape[0]):
        j = responders[k]
        i = requesters[k]
        on_time[k] = False
        counters[SENT_RESPONSES] += 1
        ok, d = message_fate(bad[j, i], key, tick, j, i, RESPONSE, p)
        if not ok:
            counters[LOST_RESPONSES] += 1
            continue
        t = request_delay[i, j] + d
        if t <= p.decision_time:
            on_time[k] = True
            arrival[k] = t
            counters[RESPONSES_DELIVERED] += 1
        else:
            counters[LATE_RESPONSES] += 1


# --- results --------------------------------------------------------------------------------


@dataclass
class TrialRecord:
    """What one trial produced (series per state after each tick, like the ideal engine)."""

    trial: int
    observation_series: np.ndarray  # float[steps], fraction
    coverage_series: np.ndarray  # float[steps], fraction
    counters: np.ndarray  # int64[len(STAT_NAMES)]
    robot_positions: np.ndarray | None  # float[steps+1, n, 2] when recorded
    target_positions: np.ndarray | None  # float[steps+1, m, 2] when recorded
    wall_seconds: float

    @property
    def observation(self) -> float:
        """Percent, mean over the states (eq. 1 / m)."""
        return 100.0 * float(self.observation_series.mean())

    @property
    def coverage(self) -> float:
        """Percent, mean over the states (eq. 2)."""
        return 100.0 * float(self.coverage_series.mean())

    def row(self) -> dict[str, Any]:
        """One results row: trial, observation, coverage and every message statistic."""
        return {"trial": self.trial, "observation": self.observation, "coverage": self.coverage,
                **{name: int(self.counters[k]) for k, name in enumerate(STAT_NAMES)}}


@dataclass
class _Node:
    name: str
    robots: tuple[int, ...]
    robot_set: frozenset[int]
    publisher: Any
    left: bool = False


@dataclass
class _Step:
    """One barrier step of a tick: which message type, and which robots still owe one."""

    kind: type
    trial: int
    tick: int
    pending: set[int]
    entries: dict[int, Any] = field(default_factory=dict)


class Broker:
    """Runs one mission (all trials) for the agents that join over ``session``.

    ``on_event(name, data)`` is called with "started" (all robots joined), "tick"
    (every tick), and "trial" (a TrialRecord) so a caller can show progress and write rows.
    """

    def __init__(self, session: zenoh.Session, scenario: Scenario, run: str, *,
                 clock: str = "virtual", time_scale: float = 1.0, join_timeout: float = 30.0,
                 step_timeout: float = DEFAULT_DEADLINE_S, record_trials: int = 1,
                 on_event: Callable[[str, Any], None] | None = None,
                 log: Callable[[str], None] | None = None,
                 roster: dict[str, tuple[int, ...] | None] | None = None) -> None:
        if clock not in CLOCKS:
            raise ValueError(f"clock must be one of {', '.join(CLOCKS)}, got {clock!r}")
        if not (time_scale > 0 and math.isfinite(time_scale)):
            raise ValueError(f"time_scale must be a finite number > 0, got {time_scale}")
        self.session = session
        self.s = scenario
        self.run_id = run
        self.clock = clock
        self.time_scale = float(time_scale)
        self.join_timeout = float(join_timeout)
        self.step_timeout = float(step_timeout)  # the deadline: a robot later than this fails
        self.record_trials = int(record_trials)
        self.on_event = on_event or (lambda name, data: None)
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.invalid_reasons: Counter[str] = Counter()
        self.invalid_total = 0
        self.nodes: dict[str, _Node] = {}
        self.owner: dict[int, str] = {}  # robot id -> node name
        self.running = False
        self._ending = False
        self.trials: list[TrialRecord] = []
        self._step: _Step | None = None
        self._stats = np.zeros(len(STAT_NAMES), dtype=np.int64)  # of the current trial
        self._wire_received = 0
        self._wire_sent = 0
        self._last_log = 0.0
        self._suppressed_logs = 0
        self._inbox: Inbox | None = None
        self._tick_commands: dict[int, tuple[float, float]] = {}
        self.failures: list[dict[str, Any]] = []  # failed and resumed, in order
        self.failed: dict[int, str] = {}  # robot id -> reason, while failed
        self._alive = np.ones(scenario.robots, dtype=np.bool_)
        self._last_heard = np.zeros(scenario.robots)  # wall clock: loop time of last message
        self._trial = self._tick = 0
        # Generous for any honest message (a node's batch for all robots), cheap to refuse.
        self.max_payload = 4096 + 256 * scenario.robots
        # --grant: node name -> the robots it may join as (None: any); None: no restriction.
        # Zenoh's ACL makes the node name an authenticated identity (docs/security.md).
        self.roster = roster

    # ---- entry point ---------------------------------------------------------------------

    async def run(self) -> list[TrialRecord]:
        """Admit the agents, run every trial, say End, wait briefly for Leave; return records."""
        loop = asyncio.get_running_loop()
        self._inbox = Inbox(loop)
        subs = Subscriptions(self.session, self._inbox)
        reason = "done"
        refused = False  # the mission ended on a BrokerError (e.g. the join timeout)
        try:
            subs.subscribe(wire.join_key(self.run_id))
            subs.subscribe(wire.all_up_keys(self.run_id))
            subs.watch_liveliness(wire.all_node_tokens(self.run_id))
            subs.declare_token(wire.broker_token_key(self.run_id))
            await self._admit()
            self.running = True
            self.on_event("started", None)
            for trial in range(self.s.trials):
                record = await self._run_trial(trial)
                self.trials.append(record)
                self.on_event("trial", record)
        except BaseException as exc:
            refused = isinstance(exc, BrokerError)
            reason = str(exc) if refused else f"broker stopped ({type(exc).__name__})"
            raise
        finally:
            self.running = False
            self._ending = True
            try:
                self._broadcast(wire.End(reason=reason))
                if reason == "done" or refused:
                    # Give End time to arrive before our token goes: an agent that sees the
                    # token vanish first would report "broker gone" instead of the reason.
                    await self._await_leaves(2.0 if reason == "done" else 0.5)
            finally:
                subs.close()
                for node in self.nodes.values():
                    try:
                        node.publisher.undeclare()
                    except zenoh.ZError:
                        pass
        return self.trials

    # ---- admission -----------------------------------------------------------------------

    async def _admit(self) -> None:
        wanted = set(range(self.s.robots))
        try:
            async with asyncio.timeout(self.join_timeout):
                while not wanted <= self.owner.keys():
                    self._handle(await self._inbox.get())
        except TimeoutError:
            missing = sorted(wanted - self.owner.keys())
            raise BrokerError(f"join timeout after {self.join_timeout:g} s: robot(s) "
                              f"{_ranges(missing)} never joined") from None

    def _on_join(self, msg: wire.Join) -> None:
        n = self.s.robots
        robots = tuple(sorted(msg.robots))
        if msg.schema != wire.SCHEMA_VERSION:
            return self._reject(msg.node, f"schema version {msg.schema} is not supported; "
                                          f"this broker speaks version {wire.SCHEMA_VERSION}")
        if not robots or len(set(robots)) != len(robots) or robots[-1] >= n:
            return self._reject(msg.node, f"robot ids must be distinct and in 0..{n - 1}, "
                                          f"got {list(msg.robots)}")
        if self.roster is not None:
            if msg.node in self.roster:
                granted = self.roster[msg.node]
                if granted is not None and not set(robots) <= set(granted):
                    return self._reject(msg.node, f"node {msg.node} may join as robot(s) "
                                                  f"{_ranges(granted)} only")
            elif None not in self.roster.values():  # no identity may use other node names
                return self._reject(msg.node, f"node {msg.node} is not granted any robot")
        node = self.nodes.get(msg.node)
        if node is not None:
            if node.robots == robots:
                return self._welcome(node)  # a repeated Join: answer again
            return self._reject(msg.node, f"node {msg.node} already joined as robots "
                                          f"{_ranges(node.robots)}")
        if self.running:
            return self._reject(msg.node, "the mission is already running")
        taken = sorted(r for r in robots if r in self.owner)
        if taken:
            return self._reject(msg.node, f"robot(s) {_ranges(taken)} already joined from node "
                                          f"{self.owner[taken[0]]}")
        publisher = declare_reliable_publisher(self.session, wire.down_key(self.run_id, msg.node))
        node = _Node(msg.node, robots, frozenset(robots), publisher)
        self.nodes[msg.node] = node
        for r in robots:
            self.owner[r] = msg.node
        self._welcome(node)

    def _welcome(self, node: _Node) -> None:
        self._send(node, wire.Welcome(schema=wire.SCHEMA_VERSION, run=self.run_id, node=node.name,
                                      robots=list(node.robots), scenario=self.s, clock=self.clock,
                                      time_scale=self.time_scale))

    def _reject(self, node_name: str, reason: str) -> None:
        self._stats[_STAT_INDEX["invalid"]] += 1
        self.invalid_total += 1
        self.invalid_reasons["join_rejected"] += 1
        self._note(f"rejected node {node_name}: {reason}")
        publisher = declare_reliable_publisher(self.session, wire.down_key(self.run_id, node_name))
        try:
            publisher.put(wire.encode(wire.Reject(node=node_name, reason=reason)))
            self._wire_sent += 1
        finally:
            publisher.undeclare()

    def _drop_node(self, name: str) -> None:
        node = self.nodes.pop(name, None)
        if node is None:
            return
        for r in node.robots:
            self.owner.pop(r, None)
        try:
            node.publisher.undeclare()
        except zenoh.ZError:
            pass

    async def _await_leaves(self, timeout: float) -> None:
        try:
            async with asyncio.timeout(timeout):
                while not all(node.left for node in self.nodes.values()):
                    self._handle(await self._inbox.get())
        except TimeoutError:
            late = sorted(name for name, node in self.nodes.items() if not node.left)
            self._note(f"node(s) {', '.join(late)} did not say goodbye within {timeout:g} s")

    # ---- incoming ------------------------------------------------------------------------

    def _invalid(self, reason: str, detail: str = "") -> None:
        self._stats[_STAT_INDEX["invalid"]] += 1  # this trial's
        self.invalid_total += 1  # the run's, admission and shutdown included
        self.invalid_reasons[reason] += 1
        self._note(f"dropped invalid message ({reason}){': ' + detail if detail else ''}")

    def _note(self, line: str) -> None:
        # Rate-limited log: a flood of garbage must not become a flood of log lines.
        now = time.monotonic()
        if now - self._last_log >= 1.0:
            if self._suppressed_logs:
                line += f" (+{self._suppressed_logs} similar lines suppressed)"
            self.log(f"broker: {line}")
            self._last_log = now
            self._suppressed_logs = 0
        else:
            self._suppressed_logs += 1

    def _handle(self, item: tuple[str, str, bytes]) -> None:
        kind, key, payload = item
        if kind != DATA:
            name = key.rsplit("/", 1)[-1]
            if kind == GONE and name in self.nodes:
                node = self.nodes[name]
                if node.left:
                    return
                if self._ending:  # after End: the token may overtake the node's Leave
                    node.left = True
                    return
                if self.running:
                    node.left = True  # gone: no goodbye will come
                    self._fail(node.robots, "disconnected")
                    return
                self._note(f"node {name} disconnected before the start; its robots are free again")
                self._drop_node(name)
            return
        self._wire_received += 1
        if len(payload) > self.max_payload:
            return self._invalid("oversized", f"{len(payload)} bytes on {key}")
        try:
            msg = wire.decode_up(payload)
        except wire.DecodeErrors as exc:
            return self._invalid("undecodable", str(exc))
        if key == wire.join_key(self.run_id):
            if type(msg) is not wire.Join:
                return self._invalid("not_a_join", type(msg).__name__)
            return self._on_join(msg)
        name = wire.node_of_up_key(self.run_id, key)
        if type(msg) is wire.Join:
            return self._join_on_up_key(name, msg)
        node = self.nodes.get(name) if name is not None else None
        if node is None:
            return self._invalid("unknown_node", key)
        if type(msg) is wire.Leave:
            if msg.node != node.name:
                return self._invalid("wrong_node", f"{msg.node} on {key}")
            node.left = True
            if self.running:
                self._fail(node.robots, "left")
            return
        if type(msg) is wire.Join:
            return self._invalid("join_on_up_key", key)
        self._on_tick_message(node, msg)

    def _join_on_up_key(self, name: str | None, msg: Any) -> None:
        """A Join on a node's own up key (the key access control binds to its identity)."""
        if name is None or msg.node != name:
            return self._invalid("wrong_node", f"Join for node {msg.node} on node {name}'s key")
        self._on_join(msg)

    def _on_tick_message(self, node: _Node, msg: Any) -> None:
        step = self._step
        if step is None:
            return self._invalid("no_step_open", type(msg).__name__)
        if msg.trial != step.trial or msg.tick != step.tick:
            if self.clock == "wall" and msg.trial == step.trial and msg.tick < step.tick:
                if type(msg) is wire.Commands:
                    self._stats[_STAT_INDEX["commands_late"]] += len(msg.commands)
                return  # wall clock: a straggler from an earlier tick, not an attack
            return self._invalid("wrong_tick", f"trial {msg.trial} tick {msg.tick}, "
                                               f"expected trial {step.trial} tick {step.tick}")
        if type(msg) is wire.Requests:
            entries = msg.requests
        elif type(msg) is wire.Responses:
            entries = msg.responses
        else:
            entries = msg.commands
        if self.clock == "virtual" and type(msg) is not step.kind:
            return self._invalid("wrong_step", f"{type(msg).__name__} while expecting "
                                               f"{step.kind.__name__}")
        robots = [e.robot for e in entries]
        if not node.robot_set.issuperset(robots):
            return self._invalid("not_your_robot", f"node {node.name} sent for robot(s) "
                                                   f"{sorted(set(robots) - node.robot_set)}")
        if len(set(robots)) != len(robots):
            return self._invalid("duplicate", "one robot twice in a message")
        if self.failed:
            down = [r for r in robots if r in self.failed]
            if down and self.clock == "wall" and not node.left and all(
                    self.failed[r] == "unresponsive" for r in down):
                self._resume(down)  # wall clock: it speaks again (unfrozen, link back)
            elif down:
                return self._invalid("failed_robot", f"robot(s) {_ranges(down)} failed")
        if self.clock == "wall":
            self._last_heard[robots] = asyncio.get_running_loop().time()
        if type(msg) is wire.Commands:
            self._on_commands(step, entries)
            return
        pos = self._pos
        for e in entries:
            if e.x != pos[e.robot, 0] or e.y != pos[e.robot, 1]:
                return self._invalid("wrong_position", f"robot {e.robot} claims ({e.x}, {e.y})")
        if type(msg) is wire.Requests:
            self._on_requests(step, entries)
        else:
            self._on_responses(step, entries)

    # ---- the three steps (virtual clock: barriers; wall clock: as messages come) --------

    def _collect(self, step: _Step, entries: list, what: str) -> None:
        """Virtual clock: hold this step's entries until the barrier; a second copy is invalid."""
        if not step.pending.issuperset(e.robot for e in entries):
            return self._invalid("duplicate", f"{what} already received this tick")
        for e in entries:
            step.entries[e.robot] = e
            step.pending.discard(e.robot)

    def _on_requests(self, step: _Step, entries: list[wire.Request]) -> None:
        if self.clock == "virtual":
            return self._collect(step, entries, "request")
        fresh = [e for e in entries if e.robot not in self._requested]
        if len(fresh) != len(entries):
            return self._invalid("duplicate", "request already received this tick")
        self._relay_requests(fresh)

    def _on_responses(self, step: _Step, entries: list[wire.Response]) -> None:
        delivered = self._delivered
        for e in entries:
            to = e.to
            if len(set(to)) != len(to) or any(not (0 <= i < self.s.robots) or not delivered[i, e.robot]
                                              for i in to):
                return self._invalid("not_requested", f"robot {e.robot} answers {to}")
            if (e.robot in self._answered) and self._answered[e.robot].intersection(to):
                return self._invalid("duplicate", f"robot {e.robot} answered twice")
        if self.clock == "virtual":
            return self._collect(step, entries, "responses")
        for e in entries:
            self._answered.setdefault(e.robot, set()).update(e.to)
        self._relay_responses(entries)

    def _on_commands(self, step: _Step, entries: list[wire.Command]) -> None:
        for e in entries:
            if not (math.isfinite(e.fx) and math.isfinite(e.fy)):
                return self._invalid("non_finite_force", f"robot {e.robot}")
        if self.clock == "virtual":
            return self._collect(step, entries, "command")
        if any(e.robot in self._tick_commands for e in entries):
            return self._invalid("duplicate", "command already received this tick")
        for e in entries:
            self._tick_commands[e.robot] = (e.fx, e.fy)

    async def _barrier(self, kind: type, trial: int, tick: int) -> dict[int, Any]:
        """Virtual clock: wait until every robot sent its ``kind`` message for this tick."""
        step = _Step(kind, trial, tick, set(np.flatnonzero(self._alive).tolist()))
        self._step = step
        inbox = self._inbox
        if not step.pending:  # every robot failed: still let the loop breathe each step
            await asyncio.sleep(0)
        try:
            async with asyncio.timeout(self.step_timeout):
                while step.pending:
                    item = inbox.get_nowait()
                    if item is None:
                        item = await inbox.get()
                    self._handle(item)
        except TimeoutError:
            self._fail(sorted(step.pending), "unresponsive",
                       f"no {kind.__name__} within {self.step_timeout:g} s")
        return step.entries

    # ---- failures ------------------------------------------------------------------------

    def _fail(self, robots, reason: str, detail: str = "") -> None:
        """Mark ``robots`` failed (see the module docstring) and record it."""
        robots = [r for r in robots if r not in self.failed]
        if not robots:
            return
        for r in robots:
            self.failed[r] = reason
            self._alive[r] = False
            self._record(r, reason)
        if self._step is not None:
            self._step.pending.difference_update(robots)
        self.log(f"broker: robot(s) {_ranges(robots)} failed ({reason}"
                 f"{': ' + detail if detail else ''}) at trial {self._trial} tick {self._tick}")

    def _resume(self, robots) -> None:
        """Wall clock: robots that were unresponsive speak again."""
        for r in robots:
            del self.failed[r]
            self._alive[r] = True
            self._record(r, "resumed")
        self.log(f"broker: robot(s) {_ranges(robots)} resumed at trial {self._trial} "
                 f"tick {self._tick}")

    def _record(self, robot: int, reason: str) -> None:
        event = {"robot": int(robot), "reason": reason, "trial": self._trial, "tick": self._tick,
                 "time": self._tick * self.s.dt, "wall_time": time.time()}
        self.failures.append(event)
        self.on_event("failure", event)

    def _check_silence(self) -> None:
        """Wall clock: robots silent for longer than the deadline are unresponsive."""
        now = asyncio.get_running_loop().time()
        silent = np.flatnonzero(self._alive & (now - self._last_heard > self.step_timeout))
        if silent.size:
            self._fail(silent.tolist(), "unresponsive",
                       f"silent for more than {self.step_timeout:g} s")

    # ---- outgoing ------------------------------------------------------------------------

    def _send(self, node: _Node, msg: Any) -> None:
        node.publisher.put(wire.encode(msg))
        self._wire_sent += 1

    def _send_all(self, batch: list[tuple[_Node, Any]]) -> None:
        """Encode a whole step's messages first, then put them back to back: Zenoh batches
        consecutive puts (~12 us each) but wakes its transmit thread per put when Python work
        separates them (~60 us each on two busy cores)."""
        payloads = [(node.publisher, wire.encode(msg)) for node, msg in batch]
        for publisher, payload in payloads:
            publisher.put(payload)
        self._wire_sent += len(payloads)

    def _broadcast(self, msg: Any) -> None:
        payload = wire.encode(msg)
        for node in self.nodes.values():
            try:
                node.publisher.put(payload)
                self._wire_sent += 1
            except zenoh.ZError:
                pass

    def _send_sensing(self, trial: int, tick: int) -> None:
        pos, vel, heading = self._pos, self._vel, self._heading
        tpos = self._tpos
        sensed = self._sensed
        sensed_targets(pos, tpos, self.s.sensing_radius, sensed)
        now = tick * self.s.dt
        batch = []
        failed = self.failed
        for node in self.nodes.values():
            items = []
            for i in node.robots:
                if failed and i in failed and (self.clock == "virtual" or failed[i] != "unresponsive"):
                    continue
                ids = np.flatnonzero(sensed[i])
                items.append(wire.RobotSensing(
                    robot=i, x=float(pos[i, 0]), y=float(pos[i, 1]), vx=float(vel[i, 0]),
                    vy=float(vel[i, 1]), heading=float(heading[i]), target_ids=ids.tolist(),
                    target_x=tpos[ids, 0].tolist(), target_y=tpos[ids, 1].tolist()))
            if items:
                batch.append((node, wire.Sensing(trial=trial, tick=tick, time=now, robots=items)))
        self._send_all(batch)

    def _heard(self, robot: int, senders: np.ndarray, arrival: np.ndarray) -> wire.Heard:
        return wire.Heard(robot=robot, senders=senders.tolist(), x=self._pos[senders, 0].tolist(),
                          y=self._pos[senders, 1].tolist(), arrival=arrival.tolist())

    # ---- one trial -----------------------------------------------------------------------

    def _start_trial(self, trial: int) -> None:
        s = self.s
        w = initial_world(s, trial)
        self._pos = w.robot_pos.copy()
        self._vel = w.robot_vel.copy()
        self._heading = w.robot_heading.copy()
        self._turn = w.robot_turn_rate.copy()
        self._tpos = w.target_pos.copy()
        self._tvel = w.target_vel.copy()
        self._key = np.uint64(w.network_key)
        n = s.robots
        self._bad = np.zeros((n, n), dtype=np.bool_)
        self._delivered = np.zeros((n, n), dtype=np.bool_)
        self._delay = np.zeros((n, n))
        self._sensed = np.zeros((n, s.targets), dtype=np.bool_)
        self._force = np.zeros((n, 2))
        self._stats = np.zeros(len(STAT_NAMES), dtype=np.int64)
        self._npar = network_params(s)
        self._dpar = dynamics_params(s)

    async def _run_trial(self, trial: int) -> TrialRecord:
        s = self.s
        steps = s.steps
        self._start_trial(trial)
        record = trial < self.record_trials
        robot_track = np.zeros((steps + 1, s.robots, 2)) if record else None
        target_track = np.zeros((steps + 1, s.targets, 2)) if record else None
        if record:
            robot_track[0] = self._pos
            target_track[0] = self._tpos
        obs = np.zeros(steps)
        cov = np.zeros(steps)
        wire_in0, wire_out0 = self._wire_received, self._wire_sent
        started = time.perf_counter()
        run_tick = self._virtual_tick if self.clock == "virtual" else self._wall_tick
        next_start = asyncio.get_running_loop().time()
        self._trial = trial
        for t in range(steps):
            self._tick = t
            next_start = await run_tick(trial, t, next_start)
            if self.failed:  # failed robots stop where they are
                down = np.flatnonzero(~self._alive)
                self._force[down] = 0.0
                self._vel[down] = 0.0
                self._turn[down] = 0.0
            apply_dynamics(self._pos, self._vel, self._heading, self._turn, self._force, self._dpar)
            move_targets(self._tpos, self._tvel, s.dt, s.arena_size)
            # Failed robots no longer observe or cover anything.
            live = self._pos if not self.failed else self._pos[self._alive]
            obs[t] = observed_fraction(live, self._tpos, s.sensing_radius)
            cov[t] = covered_area(live, s.sensing_radius, s.arena_size) / (s.arena_size * s.arena_size)
            if record:
                robot_track[t + 1] = self._pos
                target_track[t + 1] = self._tpos
            self.on_event("tick", (trial, t + 1, steps))
        self._step = None
        self._stats[_STAT_INDEX["wire_received"]] = self._wire_received - wire_in0
        self._stats[_STAT_INDEX["wire_sent"]] = self._wire_sent - wire_out0
        return TrialRecord(trial, obs, cov, self._stats.copy(), robot_track, target_track,
                           time.perf_counter() - started)

    async def _virtual_tick(self, trial: int, t: int, _start: float) -> float:
        """One lock-step tick: three barriers; deliveries decided in simulated time."""
        s = self.s
        n = s.robots
        advance_links(self._bad, self._key, t, self._npar)
        self._send_sensing(trial, t)
        requests = await self._barrier(wire.Requests, trial, t)
        self._stats[_STAT_INDEX["requests_sent"]] += len(requests)
        senders = np.fromiter(sorted(requests), dtype=np.int64, count=len(requests))
        request_fates(self._pos, senders, self._bad, self._key, t, self._npar, self._delivered,
                      self._delay, self._stats, self._alive)
        delivered, delay = self._delivered, self._delay
        batch = []
        alive = self._alive
        for node in self.nodes.values():
            items = [self._heard(j, np.flatnonzero(delivered[:, j]), delay[delivered[:, j], j])
                     for j in node.robots if alive[j]]
            if items:
                batch.append((node, wire.RequestDelivery(trial=trial, tick=t, robots=items)))
        self._send_all(batch)
        self._answered = {}
        responses = await self._barrier(wire.Responses, trial, t)
        responders, requesters = [], []
        for j in sorted(responses):
            for i in responses[j].to:
                responders.append(j)
                requesters.append(i)
        responders = np.asarray(responders, dtype=np.int64)
        requesters = np.asarray(requesters, dtype=np.int64)
        on_time = np.zeros(len(responders), dtype=np.bool_)
        arrival = np.zeros(len(responders))
        response_fates(responders, requesters, self._bad, self._key, t, self._npar, delay,
                       on_time, arrival, self._stats)
        known = np.zeros((n, n), dtype=np.bool_)
        known_at = np.zeros((n, n))
        known[requesters[on_time], responders[on_time]] = True
        known_at[requesters[on_time], responders[on_time]] = arrival[on_time]
        batch = []
        for node in self.nodes.values():
            items = []
            for i in node.robots:
                if alive[i]:
                    js = np.flatnonzero(known[i])
                    items.append(self._heard(i, js, known_at[i, js]))
            if items:
                batch.append((node, wire.ResponseDelivery(trial=trial, tick=t, robots=items)))
        self._send_all(batch)
        commands = await self._barrier(wire.Commands, trial, t)
        force = self._force
        for i, c in commands.items():
            force[i, 0] = c.fx
            force[i, 1] = c.fy
        self._stats[_STAT_INDEX["commands_applied"]] += len(commands)
        return 0.0

    # ---- wall clock ----------------------------------------------------------------------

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
        self._decision_at = self._tick_start + s.network.decision_time / self.time_scale
        advance_links(self._bad, self._key, t, self._npar)
        if t == 0 and trial == 0:
            self._last_heard[:] = self._tick_start  # the deadline counts from the start
        self._check_silence()
        self._delivered[:] = False
        self._requested: set[int] = set()
        self._answered = {}
        self._tick_commands = {}
        self._step = _Step(wire.Requests, trial, t, set())
        self._send_sensing(trial, t)
        end = self._tick_start + period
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
        force = self._force
        force[:] = 0.0
        for i, (fx, fy) in self._tick_commands.items():
            force[i, 0] = fx
            force[i, 1] = fy
        self._stats[_STAT_INDEX["commands_applied"]] += len(self._tick_commands)
        self._stats[_STAT_INDEX["commands_missing"]] += s.robots - len(self._tick_commands)
        return end

    def _relay_requests(self, entries: list[wire.Request]) -> None:
        """Wall clock: decide each request now, deliver it after its (scaled) delay."""
        self._stats[_STAT_INDEX["requests_sent"]] += len(entries)
        senders = np.asarray([e.robot for e in entries], dtype=np.int64)
        self._requested.update(senders.tolist())
        request_fates(self._pos, senders, self._bad, self._key, self._step.tick, self._npar,
                      self._delivered, self._delay, self._stats, self._alive)
        step = self._step
        for i in senders:
            for j in np.flatnonzero(self._delivered[i]):
                self._later(self._delay[i, j], step, wire.RequestDelivery, int(j), int(i))

    def _relay_responses(self, entries: list[wire.Response]) -> None:
        """Wall clock: decide each response now; deliver it if it beats the decision point."""
        step = self._step
        responders = np.asarray([e.robot for e in entries for _ in e.to], dtype=np.int64)
        requesters = np.asarray([i for e in entries for i in e.to], dtype=np.int64)
        on_time = np.zeros(len(responders), dtype=np.bool_)
        arrival = np.zeros(len(responders))
        response_fates(responders, requesters, self._bad, self._key, step.tick, self._npar,
                       self._delay, on_time, arrival, self._stats)
        for k in np.flatnonzero(on_time):
            j, i = int(responders[k]), int(requesters[k])
            hold = arrival[k] - self._delay[i, j]  # the response's own delay
            self._later(hold, step, wire.ResponseDelivery, i, j)

    def _later(self, sim_delay: float, step: _Step, kind: type, receiver: int, sender: int) -> None:
        loop = asyncio.get_running_loop()
        loop.call_at(loop.time() + sim_delay / self.time_scale, self._deliver_one, step, kind,
                     receiver, sender)

    def _deliver_one(self, step: _Step, kind: type, receiver: int, sender: int) -> None:
        if self._step is not step or not self.running or not self._alive[receiver]:
            return  # the tick is over, or the receiver failed meanwhile
        now = asyncio.get_running_loop().time()
        arrival = (now - self._tick_start) * self.time_scale  # simulated s after tick start
        if kind is wire.ResponseDelivery and now > self._decision_at:
            # Wall clock: the requester has decided already.
            self._stats[RESPONSES_DELIVERED] -= 1
            self._stats[LATE_RESPONSES] += 1
            return
        node = self.nodes[self.owner[receiver]]
        heard = wire.Heard(robot=receiver, senders=[sender], x=[float(self._pos[sender, 0])],
                           y=[float(self._pos[sender, 1])], arrival=[arrival])
        self._send(node, kind(trial=step.trial, tick=step.tick, robots=[heard]))


def warm_up(s: Scenario) -> None:
    """Call every compiled function the broker uses once, on a tiny world of ``s``'s kind.

    Loading numba's cached machine code costs ~0.5 s on the first call; doing it while the
    agents start up keeps it out of the first tick.
    """
    tiny = s.replace(robots=2, targets=1, trials=1, duration=s.dt)
    w = initial_world(tiny, 0)
    npar = network_params(tiny)
    bad = np.zeros((2, 2), dtype=np.bool_)
    delivered = np.zeros((2, 2), dtype=np.bool_)
    delay = np.zeros((2, 2))
    counters = np.zeros(len(STAT_NAMES), dtype=np.int64)
    key = np.uint64(w.network_key)
    advance_links(bad, key, 0, npar)
    request_fates(w.robot_pos, np.arange(2, dtype=np.int64), bad, key, 0, npar, delivered, delay, counters,
                  np.ones(2, dtype=np.bool_))
    response_fates(np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64), bad, key, 0, npar, delay,
                   np.zeros(1, dtype=np.bool_), np.zeros(1), counters)
    sensed_targets(w.robot_pos, w.target_pos, tiny.sensing_radius, np.zeros((2, 1), dtype=np.bool_))
    apply_dynamics(w.robot_pos, w.robot_vel, w.robot_heading, w.robot_turn_rate, np.zeros((2, 2)),
                   dynamics_params(tiny))
    move_targets(w.target_pos, w.target_vel, tiny.dt, tiny.arena_size)
    observed_fraction(w.robot_pos, w.target_pos, tiny.sensing_radius)
    covered_area(w.robot_pos, tiny.sensing_radius, tiny.arena_size)


def _ranges(ids) -> str:
    """Compact robot-id list: [0, 1, 2, 5] -> '0-2, 5'."""
    ids = sorted(ids)
    if not ids:
        return "none"
    parts, first, last = [], ids[0], ids[0]
    for r in ids[1:]:
        if r == last + 1:
            last = r
            continue
        parts.append(f"{first}-{last}" if last > first else f"{first}")
        first = last = r
    parts.append(f"{first}-{last}" if last > first else f"{first}")
    return ", ".join(parts)


# --- the broker process: python launch.py broker --listen tcp/HOST:PORT [mission flags] ----


class _Events:
    """JSON lines on stdout for a supervising process (``--events``), progress at <= 10/s."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self._last = 0.0

    def emit(self, event: str, **data: Any) -> None:
        if self.enabled:
            import json
            print(json.dumps({"event": event, **data}), flush=True)

    def progress(self, trial: int, tick: int, steps: int) -> None:
        now = time.monotonic()
        if self.enabled and (now - self._last >= 0.1 or tick == steps):
            self._last = now
            self.emit("progress", trial=trial, tick=tick, steps=steps)


async def serve_mission(scenario: Scenario, listen: list[str], run: str, out_dir, *,
                        clock: str = "virtual", time_scale: float = 1.0, join_timeout: float = 30.0,
                        step_timeout: float = DEFAULT_DEADLINE_S, events: bool = False,
                        progress: bool = True, picture: bool = True, record_path=None,
                        record_trials: int = 1, zenoh_config: str | None = None,
                        security: dict[str, Any] | None = None,
                        roster: dict[str, tuple[int, ...] | None] | None = None) -> dict[str, Any]:
    """Open the router, run the mission for the agents that join, write the run folder.

    The folder gets what the ideal engine's gets (config.json, trials.csv row by row,
    summary.json, snapshot.png of trial 0, drawn from the networked trajectories) with the
    message statistics as extra columns. Returns the summary.
    """
    from pathlib import Path

    from tqdm import tqdm

    from metrics.results import ResultWriter
    from world.transport import open_session, router_config

    out_dir = Path(out_dir)
    emitter = _Events(events)
    deterministic = clock == "virtual"
    writer = ResultWriter(out_dir, scenario, "networked", STAT_NAMES, extra_config={
        "clock": clock, "time_scale": time_scale, "deterministic": deterministic,
        "listen": listen, "run_id": run, "wire_schema": wire.SCHEMA_VERSION})
    opened = time.perf_counter()
    timing: dict[str, float] = {}
    bar = None

    def on_event(name: str, data: Any) -> None:
        if name == "tick":
            trial, tick, steps = data
            bar.update(1)
            emitter.progress(trial, tick, steps)
        elif name == "started":
            timing["join_s"] = time.perf_counter() - opened
            timing["first_tick_wall"] = time.time()
            emitter.emit("started")
        elif name == "trial":
            row = data.row()
            writer.add_trial(row)
            emitter.emit("trial", row=row)
        elif name == "failure":
            emitter.emit("failure", **data)

    try:
        session = open_session(router_config(listen, extra=security, config_file=zenoh_config))
    except Exception:
        writer.close()
        raise
    bar = tqdm(total=scenario.trials * scenario.steps, desc=f"{scenario.strategy} networked",
               unit="tick", file=sys.stderr, disable=not progress or events, leave=False)
    try:
        emitter.emit("listening", endpoints=listen, run=run)
        warm_up(scenario)  # agents connect meanwhile; their Joins wait in the inbox
        broker = Broker(session, scenario, run, clock=clock, time_scale=time_scale,
                        join_timeout=join_timeout, step_timeout=step_timeout,
                        record_trials=max(record_trials, 1 if picture else 0), on_event=on_event,
                        roster=roster)
        started = time.perf_counter()
        try:
            records = await broker.run()
        finally:
            bar.close()
            writer.close()
        run_s = sum(r.wall_seconds for r in records)
    finally:
        session.close()
    ticks = scenario.trials * scenario.steps
    totals = {name: int(sum(int(r.counters[k]) for r in records)) for k, name in enumerate(STAT_NAMES)}
    totals["invalid"] = broker.invalid_total  # = sum of invalid_reasons (rows count per trial)
    timing.update({
        "mission_s": run_s,
        "ticks_per_s": ticks / run_s if run_s > 0 else math.nan,
        "wire_messages_per_s": (totals["wire_received"] + totals["wire_sent"]) / run_s if run_s > 0 else math.nan,
        "broker_total_s": time.perf_counter() - started,
    })
    summary = writer.finish({
        "messages": totals,
        "invalid_reasons": dict(broker.invalid_reasons),
        "failures": broker.failures,  # robot, reason, trial, tick, time, wall_time
        "deadline_s": broker.step_timeout,
        "clock": clock,
        "time_scale": time_scale,
        "deterministic": deterministic,
        "nodes": len(broker.nodes),
        "timing": timing,
        "out": str(out_dir),
    })
    if record_path is not None:
        save_records(record_path, records)
    if picture and records and records[0].robot_positions is not None:
        from metrics.plots import plot_snapshot
        s = scenario
        upto = min(s.steps, int(round(50 / s.dt)))
        plot_snapshot(out_dir / "snapshot.png", records[0].robot_positions, records[0].target_positions,
                      s.sensing_radius, s.arena_size, upto=upto,
                      title=(f"{s.strategy.upper()} (networked, {clock} clock): {s.robots} robots, "
                             f"{s.targets} targets, sr={s.sensing_radius:g} m, seed {s.seed}, trial 0"))
    emitter.emit("summary", summary=summary)
    return summary


def save_records(path, records: list[TrialRecord]) -> None:
    """Every recorded trial's series, counters and trajectories in one .npz (for comparisons)."""
    arrays: dict[str, np.ndarray] = {"stat_names": np.array(STAT_NAMES)}
    for r in records:
        arrays[f"t{r.trial}_observation_series"] = r.observation_series
        arrays[f"t{r.trial}_coverage_series"] = r.coverage_series
        arrays[f"t{r.trial}_counters"] = r.counters
        if r.robot_positions is not None:
            arrays[f"t{r.trial}_robot_positions"] = r.robot_positions
            arrays[f"t{r.trial}_target_positions"] = r.target_positions
    np.savez(path, **arrays)


def broker_parser():
    """The mission flags of launch.py plus the broker's own."""
    import argparse

    import launch

    p = launch.mission_parser()
    p.prog = "launch.py broker"
    p.description = ("Run the world broker: listen for robot agents (launch.py agent), run the "
                     "mission for them, write the results like a mission does.")
    p.epilog = None
    add = p.add_argument
    add("--listen", action="append", metavar="ENDPOINT",
        help="Zenoh endpoint to listen on (repeatable; default tcp/127.0.0.1:7447)")
    add("--run-id", default="default", help="run id namespacing the key expressions (default 'default')")
    add("--join-timeout", type=float, default=30.0, help="seconds to wait for every robot to join (default 30)")
    add("--deadline", "--step-timeout", dest="step_timeout", type=float, default=DEFAULT_DEADLINE_S,
        metavar="SECONDS",
        help=f"wall seconds a robot may stay silent (virtual clock: per step) before it is marked "
             f"failed and the run goes on without it (default {DEFAULT_DEADLINE_S:g})")
    add("--zenoh-config", help="Zenoh JSON5 config file to start from (TLS, auth, ...)")
    add("--record", metavar="FILE.npz", help="save series, counters and trajectories of recorded trials")
    add("--record-trials", type=int, default=1, help="how many trials (from 0) to record (default 1)")
    from world.security import add_broker_flags
    add_broker_flags(p)
    add("--events", action="store_true", help=argparse.SUPPRESS)  # JSON lines for launch.py
    add("--exit-with-parent", action="store_true", help=argparse.SUPPRESS)
    return p


def main(argv: list[str]) -> int:
    """``launch.py broker``: exit 0 when the mission completed, 1 on a run error, 2 on bad flags."""
    import re
    from pathlib import Path

    import launch
    from metrics.results import new_run_dir

    args = broker_parser().parse_args(argv)
    scenario = launch.scenario_from_args(args)
    clock, time_scale = launch.networked_options(args)
    if re.fullmatch(wire.NAME_PATTERN[1:-1], args.run_id) is None:
        launch.fail(f"--run-id must match {wire.NAME_PATTERN}, got {args.run_id!r}")
    for name in ("join_timeout", "step_timeout"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            launch.fail(f"--{name.replace('_', '-')} must be a number of seconds > 0, got {value}")
    if args.record_trials < 0:
        launch.fail(f"--record-trials must be >= 0, got {args.record_trials}")
    if args.exit_with_parent:
        from world.networked import die_with_parent
        die_with_parent()
    listen = args.listen or ["tcp/127.0.0.1:7447"]
    from world.security import SecurityError, broker_settings
    try:
        security, roster = broker_settings(args, listen, args.run_id, scenario.robots)
    except SecurityError as exc:
        launch.fail(str(exc))
    from world.transport import TransportError, router_config
    try:  # the Zenoh config file and the security keys, checked before anything starts
        router_config(listen, extra=security, config_file=args.zenoh_config)
    except TransportError as exc:
        launch.fail(str(exc))
    if roster is None:
        print("launch.py broker: warning: no --grant: any session that reaches "
              f"{', '.join(listen)} may act for any robot (docs/security.md)",
              file=sys.stderr, flush=True)
    out = args.out if args.out is not None else new_run_dir("runs", f"{scenario.strategy}-networked")

    async def _main() -> dict[str, Any]:
        import signal
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, asyncio.current_task().cancel)
        return await serve_mission(
            scenario, listen, args.run_id, Path(out), clock=clock, time_scale=time_scale,
            join_timeout=args.join_timeout, step_timeout=args.step_timeout, events=args.events,
            progress=not args.no_progress, picture=not args.no_snapshot, record_path=args.record,
            record_trials=args.record_trials, zenoh_config=args.zenoh_config,
            security=security, roster=roster)

    from world.transport import TransportError
    try:
        summary = asyncio.run(_main())
    except (BrokerError, TransportError) as exc:
        print(f"launch.py broker: error: {exc}", file=sys.stderr, flush=True)
        return 1
    except (KeyboardInterrupt, asyncio.CancelledError):
        print("launch.py broker: stopped", file=sys.stderr, flush=True)
        return 130
    if not args.events:
        launch.print_summary(summary, as_json=args.json)
    return 0
