"""The world broker: ground truth, simulated time and every delivery decision, over Zenoh.

The broker opens a Zenoh router session, admits the robot agents (runtime.agent) that join,
and runs the mission as the paper's LDRT loop (docs/protocol.md). Per tick:

1. it sends each robot its pose and the targets within its sensing radius;
2. it collects every robot's request (its coordinates) and delivers each one to the robots
   within ``cr`` of the sender, deciding per link with the network model's counter-based
   draws (world.network.link_fate, the same function the ideal engine calls);
3. it collects the responses and delivers each one back to its requester if it is not lost
   and arrives by the requester's decision point; with memory (``Scenario.memory`` >= 1) a
   late one is held (world.inflight) and delivered at the first decision point after its
   arrival, with the tick it was sent;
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

Every incoming message is decoded with the typed schema (runtime.wire) and checked (size, known
node, its own robots, the current trial/tick/step, its true position, requests it really
received, finite forces); anything else is dropped and counted under ``invalid`` by reason.

Faults (docs/hosts.md): a robot is marked *failed*, for one of three reasons
(runtime.wire.FAILURE_REASONS), when its node is gone (``disconnected``: it said Leave, or its
liveliness token went, ~2 ms after a kill), or when the ``deadline`` (wall seconds; default 2,
``first_deadline`` for the mission's first tick) of a step passes without a valid entry from it
(``unresponsive`` if nothing came, ``rejected`` if what came was invalid). A failed robot stops
(force and velocity zero), gets nothing more, its messages are dropped (counted as stale, not
invalid), it no longer counts for observation and coverage, and the run goes on. Its node is
told (a Failed message). Every failure is recorded (robot, reason, detail, trial, tick,
simulated and wall time) in ``Broker.failures``. With the virtual clock a failure is final;
with the wall clock an unresponsive or rejected robot keeps receiving its sensing and is
resumed, also recorded, as soon as a valid entry from it arrives again. When no robot is left
and none can come back, the mission ends there (``abort_reason``): nothing is tracking any
more, and the results say the run failed.

The class is assembled from one mixin per job, each in its own file, all sharing the
broker's state: runtime.broker.admission (who may join), runtime.broker.incoming (decoding
and validating what nodes send, the virtual clock's barriers), runtime.broker.wall (the wall
clock's relays), runtime.broker.failures (failing robots and telling their nodes),
runtime.broker.outgoing (what the nodes are told); this file holds the mission loop, and the
state stream for viewers (runtime.state_stream).
"""

from __future__ import annotations

import asyncio
import math
import sys
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from metrics.coverage import covered_area
from metrics.observation import observed_fraction
from runtime import wire
from runtime.broker.admission import Admission, BrokerError, Node
from runtime.broker.delivery import request_lists, warm_up
from runtime.broker.failures import Failures
from runtime.broker.incoming import Incoming, Step
from runtime.broker.outgoing import Outgoing
from runtime.broker.records import STAT_INDEX, STAT_NAMES, TrialRecord
from runtime.broker.virtual import VirtualClock
from runtime.broker.wall import WallClock
from runtime.state_stream import DEFAULT_RATE, StateStream
from runtime.transport import Inbox, Subscriptions
from runtime.warmup import steady_heap, warm_up_telling
from swarm.dynamics import apply_dynamics, dynamics_params
from world.config import Scenario
from world.engine import initial_world
from world.inflight import empty_history, empty_queue
from world.network import delay_table, network_params
from world.targets import move_targets

CLOCKS = ("virtual", "wall")
DEFAULT_DEADLINE_S = 2.0  # wall seconds a step waits for a live robot before it is failed
# The mission's first tick may wait longer: an agent's first tick can be slow (a lazy import,
# a first call into compiled code, a loaded host) and must not cost it its robots for good.
FIRST_DEADLINE_S = 10.0


class Broker(Admission, Incoming, Outgoing, VirtualClock, WallClock, Failures):
    """Runs one mission (all trials) for the agents that join over ``session``.

    ``on_event(name, data)`` is called with "started" (all robots joined), "tick"
    (every tick), and "trial" (a TrialRecord) so a caller can show progress and write rows.
    """

    def __init__(self, session: zenoh.Session, scenario: Scenario, run: str, *,
                 clock: str = "virtual", time_scale: float = 1.0, join_timeout: float = 30.0,
                 step_timeout: float = DEFAULT_DEADLINE_S, record_trials: int = 1,
                 on_event: Callable[[str, Any], None] | None = None,
                 log: Callable[[str], None] | None = None,
                 roster: dict[str, tuple[int, ...] | None] | None = None,
                 state_rate: float | None = DEFAULT_RATE, recording=None) -> None:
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
        self.first_deadline = max(self.step_timeout, FIRST_DEADLINE_S)  # trial 0, tick 0
        self.record_trials = int(record_trials)
        self.on_event = on_event or (lambda name, data: None)
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.invalid_reasons: Counter[str] = Counter()
        self.invalid_total = 0
        self.nodes: dict[str, Node] = {}
        self.owner: dict[int, str] = {}  # robot id -> node name
        self.running = False
        self._ending = False
        self.trials: list[TrialRecord] = []
        self._step: Step | None = None
        self._stats = np.zeros(len(STAT_NAMES), dtype=np.int64)  # of the current trial
        self._wire_received = 0
        self._wire_sent = 0
        self._last_log = 0.0
        self._suppressed_logs = 0
        self._inbox: Inbox | None = None
        self._tick_commands: dict[int, tuple[float, float]] = {}
        self._in_flight: dict[object, tuple[asyncio.TimerHandle, type]] = {}  # wall clock relays
        self.failures: list[dict[str, Any]] = []  # failed and resumed, in order
        self.failed: dict[int, str] = {}  # robot id -> reason, while failed
        self._last_failure: dict[int, dict[str, Any]] = {}  # robot id -> its latest failure event
        self._rejected: dict[int, tuple[str, str]] = {}  # robot -> why its last entry was refused
        # node -> (messages of this step that failed decoding, the first error): an agent whose
        # robots are then failed as unresponsive is told why nothing valid came.
        self._undecodable: dict[str, tuple[int, str]] = {}
        self.abort_reason: str | None = None  # set when no robot is left and none can come back
        self._now: tuple[int, int] | None = None  # (trial, tick) of the latest tick started
        self._alive = np.ones(scenario.robots, dtype=np.bool_)
        self._last_heard = np.zeros(scenario.robots)  # wall clock: loop time of last message
        self.reply_delays: list[tuple[int, float]] = []  # wall clock: (trial, answer time s) (wall.py)
        self._trial = self._tick = 0
        # Generous for any honest message (a node's batch for all robots), cheap to refuse.
        self.max_payload = 4096 + 256 * scenario.robots
        # --grant: node name -> the robots it may join as (None: any); None: no restriction.
        # Zenoh's ACL makes the node name an authenticated identity (docs/security.md).
        self.roster = roster
        # The state stream for viewers (runtime.state_stream): None turns it off.
        self.state_rate = state_rate
        self._state: StateStream | None = None
        # --record run.mcap: a runtime.recording.Recording of its trial, written tick by tick.
        self.recording = recording
        empty = np.zeros(0, dtype=np.int64)
        self._heard_pairs = (empty, empty)  # (requester, responder) heard in time this tick

    # ---- entry point ---------------------------------------------------------------------

    async def run(self) -> list[TrialRecord]:
        """Admit the agents, run every trial, say End, wait briefly for Leave; return records."""
        loop = asyncio.get_running_loop()
        self._inbox = Inbox(loop)
        subs = Subscriptions(self.session, self._inbox)
        reason = "done"
        orderly = True  # done, aborted for want of robots, or refused (e.g. the join timeout)
        warming = None
        try:
            subs.subscribe(wire.join_key(self.run_id))
            subs.subscribe(wire.all_up_keys(self.run_id))
            subs.watch_liveliness(wire.all_node_tokens(self.run_id))
            subs.declare_token(wire.broker_token_key(self.run_id))
            if self.state_rate is not None:
                self._state = StateStream(self.session, self.run_id, self.s, self.clock, self.state_rate)
            # Load (or compile) the world model while the agents join, not in the first tick.
            warming = asyncio.ensure_future(asyncio.to_thread(
                warm_up_telling, lambda: warm_up(self.s), (request_lists, covered_area),
                "the world model", lambda line: self.log(f"broker: {line}")))
            await self._admit()
            await warming
            self.running = True
            self.on_event("started", None)
            with steady_heap():
                for trial in range(self.s.trials):
                    record = await self._run_trial(trial)
                    self.trials.append(record)
                    self.on_event("trial", record)
                    if self.abort_reason is not None:
                        reason = self.abort_reason
                        break
        except BaseException as exc:
            orderly = isinstance(exc, BrokerError)
            reason = str(exc) if orderly else f"broker stopped ({type(exc).__name__})"
            raise
        finally:
            if warming is not None and not warming.done():
                warming.cancel()  # the thread finishes its calls; nobody waits for it
            self.running = False
            self._ending = True
            try:
                self._broadcast(wire.End(reason=reason))
                if self._state is not None:
                    self._state.publish_end(reason, sorted(self.failed))
                if orderly:
                    # Give End time to arrive before our token goes: an agent that sees the
                    # token vanish first would report "broker gone" instead of the reason.
                    await self._await_leaves(2.0 if reason == "done" else 0.5)
            finally:
                subs.close()
                if self._state is not None:
                    self._state.close()
                for node in self.nodes.values():
                    try:
                        node.publisher.undeclare()
                    except zenoh.ZError:
                        pass
        return self.trials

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
        self._npar = network_params(s)
        # Link states only where a chain has them (bursty loss); the wall clock's relays
        # keep what they delivered per pair (runtime.broker.wall).
        self._bad = np.zeros((n, n) if self._npar.bursty else (0, 0), dtype=np.bool_)
        if self.clock == "wall":
            self._delivered = np.zeros((n, n), dtype=np.bool_)
            self._delay = np.zeros((n, n))
        self._force = np.zeros((n, 2))
        self._stats = np.zeros(len(STAT_NAMES), dtype=np.int64)
        self._table = delay_table(s)
        self._dpar = dynamics_params(s)
        # Memory: late responses held until heard, and the states they carry (world.inflight).
        self._q_sent, self._q_delay = empty_queue(n if s.memory > 0 else 0, s.memory)
        self._hist_pos, self._hist_vel = empty_history(n, s.memory)
        self._hist_targets: list[list[list[int]]] = [[] for _ in range(s.memory + 1)]  # per tick slot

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
        down_at_start = set(self.failed)
        first_event = len(self.failures)
        ticks = steps
        rec = self.recording if self.recording is not None and self.recording.trial == trial else None
        recorded_events = len(self.failures)
        for t in range(steps):
            self._tick = t
            self._now = (trial, t)
            next_start = await run_tick(trial, t, next_start)
            shown = self._state is not None and self._state.due(t == steps - 1)
            if shown or rec is not None:  # the viewers see the state every robot decided on
                start_pos, start_tpos = self._pos.copy(), self._tpos.copy()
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
            if shown:
                self._show(trial, t, start_pos, start_tpos, obs[:t + 1], cov[:t + 1])
            if rec is not None:
                recorded_events = self._record_tick(rec, t, start_pos, start_tpos, obs[:t + 1],
                                                    cov[:t + 1], recorded_events)
            self.on_event("tick", (trial, t + 1, steps))
            if self._no_robot_can_return():  # nothing is tracking any more: stop here
                ticks = t + 1
                self.abort_reason = self._abort_reason(trial)
                break
        self._step = None
        self._stats[STAT_INDEX["wire_received"]] = self._wire_received - wire_in0
        self._stats[STAT_INDEX["wire_sent"]] = self._wire_sent - wire_out0
        events = self.failures[first_event:]
        failed = down_at_start | {e["robot"] for e in events if e["reason"] != "resumed"}
        if record:
            robot_track, target_track = robot_track[:ticks + 1], target_track[:ticks + 1]
        if rec is not None:
            for event in self.failures[recorded_events:]:
                rec.failure(event)
            rec.state(ticks, self._pos, self._tpos, alive=self._alive, flush=False)
            rec.end(ticks, 100.0 * float(obs[:ticks].mean()), 100.0 * float(cov[:ticks].mean()),
                    dict(zip(STAT_NAMES, self._stats.tolist(), strict=True)))
        return TrialRecord(trial, obs[:ticks], cov[:ticks], self._stats.copy(), robot_track,
                           target_track, time.perf_counter() - started, ticks=ticks,
                           failures=events, robots_failed=len(failed),
                           robots_live_at_end=int(self._alive.sum()))

    def _record_tick(self, rec, t: int, pos: np.ndarray, tpos: np.ndarray, obs: np.ndarray,
                     cov: np.ndarray, recorded_events: int) -> int:
        """Write state ``t`` (positions at the tick's start, the links heard in it), the
        failures since the last tick and the metrics of state ``t + 1`` to the recording, and
        flush it; return how many failure events are written."""
        for event in self.failures[recorded_events:]:
            rec.failure(event)
        rec.state(t, pos, tpos, heard=self._heard_pairs, alive=self._alive, flush=False)
        rec.metrics(t + 1, obs[-1], cov[-1], 100.0 * float(obs.mean()), 100.0 * float(cov.mean()),
                    dict(zip(STAT_NAMES, self._stats.tolist(), strict=True)))
        rec.flush()
        return len(self.failures)

    def _show(self, trial: int, t: int, pos: np.ndarray, tpos: np.ndarray, obs: np.ndarray,
              cov: np.ndarray) -> None:
        """Publish tick ``t`` on the state stream (positions at its start, its links)."""
        offsets, near = self._near
        receiver = np.repeat(np.arange(self.s.robots), np.diff(offsets))
        d = pos[near] - pos[receiver]
        r2 = self.s.comm_radius * self.s.comm_radius
        other = (near != receiver) & ((d * d).sum(axis=1) <= r2)  # the soft radio tries every pair
        self._state.publish_tick(
            trial=trial, tick=t, robot_pos=pos, target_pos=tpos, heard=self._heard_pairs,
            in_range=(receiver[other], near[other]), alive=self._alive, observation=obs[-1], coverage=cov[-1],
            observation_mean=100.0 * float(obs.mean()), coverage_mean=100.0 * float(cov.mean()),
            messages=dict(zip(STAT_NAMES, self._stats.tolist(), strict=True)))
