"""Robot agents: the robots of one process, driven over one Zenoh session.

A :class:`RobotAgent` (runtime.robot) is what one robot does in the paper's LDRT loop.

An :class:`AgentNode` is one process's Zenoh client session carrying one or more robots: it
joins the broker (handshake in docs/protocol.md), hands each robot its share of every batch
the broker sends, and batches what its robots send back (one message per step, whatever the
number of robots; a robot that heard no request sends no Response). It says on its log when
the broker failed one of its robots (a Failed message), and stops when the broker says End,
when all its robots are failed for good, when the broker is gone or the link to it stays
down (runtime.link), or when cancelled; every session and subscriber is closed on the way
out.

Decision point: with the virtual clock the broker delivers exactly the responses heard at the
decision point (on time, and with memory the late ones of earlier ticks), so a robot decides as
soon as they are in (the node answers each batch in one pass over its robots); with the wall
clock each robot is an asyncio task and decides on its own timer,
``decision_time / time_scale`` wall seconds after its sensing arrived, with whatever responses
came by then (later ones of the same tick become memory for the next).
"""

from __future__ import annotations

import asyncio
import os
import secrets
import sys
from collections.abc import Callable
from typing import Any

import msgspec
import zenoh

from runtime import wire
from runtime.broker.records import id_ranges
from runtime.link import PROBE, BrokerLink, LinkError
from runtime.robot import RobotAgent
from runtime.transport import ALIVE, DATA, GONE, LINK_DOWN, LINK_UP, Inbox, Subscriptions, declare_reliable_publisher
from runtime.warmup import steady_heap
from swarm.policy import Policy
from world.config import Scenario

LOST_CONTACT_S = 1.0  # a silence this long before a Failed(disconnected) was an outage


_ANSWER = {wire.Sensing: wire.Requests, wire.RequestDelivery: wire.Responses,
           wire.ResponseDelivery: wire.Commands}  # what robots send back to each step


class AgentError(RuntimeError):
    """The agent cannot go on (rejected, broker gone, no answer to Join, robots failed).

    With ``robots``, ``template`` is a format string whose ``{robots}`` becomes their id ranges
    (other braces doubled); errors of several processes with the same ``group`` can be told
    as one line, their robots merged (cli.agent does, for the processes of one command)."""

    def __init__(self, template: str, robots: list[int] | None = None, group: str | None = None):
        self.template = template
        self.robots = robots
        self.group = group if group is not None else template
        super().__init__(template if robots is None else template.format(robots=id_ranges(robots)))


__all__ = ["AgentError", "AgentNode", "RobotAgent", "warm_up"]


class AgentNode:
    """One Zenoh session driving ``robots``: join, then one task per robot until End."""

    def __init__(self, session: zenoh.Session, run: str, robots: list[int], *,
                 node: str | None = None, join_timeout: float = 30.0, link_grace: float = 3.0,
                 log: Callable[[str], None] | None = None,
                 probe: Callable[[], bool | None] | None = None, policy: Policy | None = None) -> None:
        """``probe``: does the broker's endpoint still refuse connections? (False: nothing
        listens; runtime.transport.endpoint_listens). Without it a vanished broker token
        is taken to mean the broker is gone."""
        if not robots:
            raise ValueError("an agent node needs at least one robot id")
        self.session = session
        self.run_id = run
        self.robots = sorted(set(robots))
        self._robot_set = frozenset(self.robots)
        self.node = node or f"n{os.getpid()}x{secrets.token_hex(3)}"
        self.join_timeout = float(join_timeout)
        self.link_grace = float(link_grace)  # seconds without a link to the broker before giving up
        self._probe = probe
        self.policy = policy  # a learned policy (swarm.policy) instead of the scenario's strategy
        self._link: BrokerLink | None = None
        self.failed: dict[int, wire.Failed] = {}  # our robots the broker failed, while failed
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.welcome: wire.Welcome | None = None
        self.joined = asyncio.Event()  # set once the broker welcomed us
        self.invalid = 0
        self.end_reason: str | None = None
        self._pending: dict[tuple[type, int, int], list[Any]] = {}
        self._flush_scheduled = False
        # Virtual clock: how many robots answer each step, so its batch leaves the moment it
        # is complete (one loop turn earlier than the call_soon flush).
        self._expected: dict[tuple[type, int, int], int] = {}
        self._virtual = True
        self.commands_sent = 0  # command entries published, over every trial
        self.ticks_run = 0  # ticks (of every trial) for which this node sent commands
        self._last_command = (-1, -1)

    async def run(self) -> str:
        """Join and drive the robots until the mission ends; return End's reason ("done")."""
        loop = asyncio.get_running_loop()
        inbox = Inbox(loop)
        self._inbox = inbox
        self._link = BrokerLink(self.link_grace, self._probe, loop.time)
        subs = Subscriptions(self.session, inbox)
        self._up = declare_reliable_publisher(self.session, wire.up_key(self.run_id, self.node))
        try:
            subs.subscribe(wire.down_key(self.run_id, self.node))
            subs.watch_liveliness(wire.broker_token_key(self.run_id))
            subs.watch_transports()
            subs.declare_token(wire.node_token_key(self.run_id, self.node))
            # Join on our own up key: the key Zenoh's access control binds to our identity
            # (docs/security.md); the shared join key is still accepted by the broker.
            await self._join(inbox, self._up)
            scenario = self.welcome.scenario
            wall = self.welcome.clock == "wall"
            self._virtual = not wall
            decision_delay = scenario.network.decision_time / self.welcome.time_scale
            queues = {r: asyncio.Queue() for r in self.robots}
            agents = {r: RobotAgent(r, scenario, self.policy) for r in self.robots}
            self._agents = agents
            try:
                with steady_heap():
                    await self._drive_all(agents, queues, wall, decision_delay)
            except* (AgentError, LinkError) as errors:  # one clear error, not a group
                raise _agent_error(errors.exceptions[0]) from None
            self._flush()
            return self.end_reason or "done"
        finally:
            try:
                self._up.put(wire.encode(wire.Leave(node=self.node)))
            except zenoh.ZError:
                pass
            subs.close()
            try:
                self._up.undeclare()
            except zenoh.ZError:
                pass

    async def _drive_all(self, agents: dict[int, RobotAgent], queues: dict[int, asyncio.Queue], wall: bool,
                         decision_delay: float) -> None:
        """Dispatch every batch to the robots until End (wall clock: a task per robot)."""
        async with asyncio.TaskGroup() as group:
            # Virtual clock: each batch is answered in one pass over its robots (they react at
            # once, in the order the broker listed them); the wall clock needs a task per
            # robot, for each robot's own decision timer.
            robot_tasks = [group.create_task(self._drive(agents[r], queues[r], wall, decision_delay),
                                             name=f"robot-{r}") for r in self.robots] if wall else []
            try:
                await self._dispatch(self._inbox, queues)
            finally:
                for task in robot_tasks:
                    task.cancel()

    async def _join(self, inbox: Inbox, join_publisher: Any) -> None:
        """Send Join until Welcome (or Reject) comes; the first copy may race the broker."""
        join = wire.encode(wire.Join(schema=wire.SCHEMA_VERSION, node=self.node, robots=self.robots))
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.join_timeout
        while self.welcome is None:
            if loop.time() >= deadline:
                raise AgentError(f"no answer from a broker on run {self.run_id!r} within "
                                 f"{self.join_timeout:g} s (robots {self.robots})")
            give_up = self._link.give_up_at
            if give_up is not None and loop.time() > give_up:
                raise _agent_error(self._link.lost(joining=True))
            join_publisher.put(join)
            try:
                async with asyncio.timeout(min(0.25, max(0.0, deadline - loop.time()))):
                    while self.welcome is None:
                        try:
                            msg = self._decode(await inbox.get())
                        except LinkError as exc:
                            raise _agent_error(exc) from None
                        if type(msg) is wire.Reject:
                            raise AgentError(f"broker rejected node {self.node}: {msg.reason}")
                        if type(msg) is wire.Welcome and msg.node == self.node:
                            if sorted(msg.robots) != self.robots:
                                raise AgentError(f"broker welcomed robots {msg.robots}, "
                                                 f"asked for {self.robots}")
                            self.welcome = msg
                            self.joined.set()
            except TimeoutError:
                continue

    def _decode(self, item: tuple[str, str, bytes]) -> Any:
        kind, key, payload = item
        link = self._link
        if kind in (LINK_DOWN, LINK_UP):
            if key == "router":
                outage = link.trouble_since
                link.link(kind == LINK_UP)
                self._say_back(outage)
            return None
        if kind in (ALIVE, GONE):
            outage = link.trouble_since
            link.token(kind == ALIVE, self._inbox)  # LinkError if the broker is surely gone
            self._say_back(outage)
            return None
        if kind == PROBE:
            link.probed(key)
            return None
        if kind != DATA:
            return None
        link.heard()
        try:
            return wire.decode_down(payload)
        except wire.DecodeErrors as exc:
            self.invalid += 1
            self.log(f"agent {self.node}: dropped an invalid message ({exc})")
            return None

    async def _dispatch(self, inbox: Inbox, queues: dict[int, asyncio.Queue]) -> None:
        """Split each batch from the broker among the robots it concerns, until End."""
        while True:
            item = inbox.get_nowait()
            if item is None:
                give_up = self._link.give_up_at
                if give_up is None:
                    item = await inbox.get()
                else:
                    try:
                        async with asyncio.timeout_at(give_up):
                            item = await inbox.get()
                    except TimeoutError:
                        raise self._link.lost() from None
            msg = self._decode(item)
            t = type(msg)
            if (t is wire.Sensing or t is wire.RequestDelivery or t is wire.ResponseDelivery) and self._virtual:
                self._answer_batch(t, msg)
            elif t is wire.Sensing or t is wire.RequestDelivery or t is wire.ResponseDelivery:
                entries = msg.robots
                if t is wire.RequestDelivery:  # nothing heard, nothing to answer
                    entries = [e for e in entries if e.senders]
                if self._virtual:
                    self._expected[(_ANSWER[t], msg.trial, msg.tick)] = len(entries)
                for entry in entries:
                    self._route(queues, entry.robot, (t, msg.trial, msg.tick, entry))
            elif t is wire.Failed:
                self._on_failed(msg)
            elif t is wire.End:
                self.end_reason = msg.reason
                return
            # Welcome repeated (we sent Join more than once), Reject for an impostor: ignore.

    def _answer_batch(self, kind: type, msg: Any) -> None:
        """Virtual clock: every addressed robot reacts to its entry of ``msg`` now; their
        answers leave as one message (what _drive and send do robot by robot, in one pass)."""
        trial, tick = msg.trial, msg.tick
        agents = self._agents
        answers = []
        for entry in msg.robots:
            agent = agents.get(entry.robot)
            if agent is None:
                self.invalid += 1
                self.log(f"agent {self.node}: broker sent data for robot {entry.robot}, not ours")
            elif kind is wire.Sensing:
                answers.append(agent.on_sensing(trial, tick, entry))
            elif (agent._trial, agent._tick) != (trial, tick):
                continue  # a delivery for a tick this robot was not told of
            elif kind is wire.RequestDelivery:
                if entry.senders:  # nothing heard, nothing to answer
                    answers.append(agent.on_requests(entry))
            else:
                agent.on_responses(entry)
                answers.append(agent.decide())
        if answers:
            self._publish((_ANSWER[kind], trial, tick), answers)

    def _say_back(self, outage_since: float | None) -> None:
        if outage_since is not None and self._link.trouble_since is None:
            self.log(f"agent {self.node}: the link to the broker is back after "
                     f"{self._link.last_outage:.1f} s")

    def _on_failed(self, msg: wire.Failed) -> None:
        """The broker failed some of our robots: say so; stop when none is left for good."""
        ours = [r for r in msg.robots if r in self._robot_set]
        if ours and all(r in self.failed and self.failed[r].reason == msg.reason for r in ours):
            return  # told again (the broker repeats a notice to a node that came back)
        for r in ours:
            self.failed[r] = msg
        final = self._virtual or msg.reason == "disconnected"
        where = f"at trial {msg.trial} tick {msg.tick}"
        lost = self._link.outage()
        after = (f"after the link to the broker was down for {lost:.1f} s, "
                 if msg.reason == "disconnected" and lost > LOST_CONTACT_S else "")
        if all(r in self.failed and (self._virtual or self.failed[r].reason == "disconnected")
               for r in self.robots):
            robots = sorted(self.failed)
            detail = f"{msg.reason} {where} ({msg.detail})".replace("{", "{{").replace("}", "}}")
            raise AgentError(after + "the broker failed robot(s) {robots}: " + detail, robots,
                             group=f"failed {msg.reason} {where}")
        self.log(f"agent {self.node}: the broker failed robot(s) {id_ranges(ours)} {where}: "
                 f"{msg.reason} ({msg.detail})" + ("" if final else "; it resumes them when a "
                                                   "valid entry of theirs arrives"))

    def _route(self, queues: dict[int, asyncio.Queue], robot: int, item: tuple) -> None:
        queue = queues.get(robot)
        if queue is None:
            self.invalid += 1
            self.log(f"agent {self.node}: broker sent data for robot {robot}, not ours")
            return
        queue.put_nowait(item)

    async def _drive(self, agent: RobotAgent, queue: asyncio.Queue, wall: bool,
                     decision_delay: float) -> None:
        """One robot's loop: react to each delivery; decide at its decision point."""
        loop = asyncio.get_running_loop()
        decide_at: float | None = None
        trial = tick = -1
        while True:
            if decide_at is None:
                item = await queue.get()
            else:
                try:
                    async with asyncio.timeout_at(decide_at):
                        item = await queue.get()
                except TimeoutError:
                    decide_at = None
                    self.send(wire.Commands, trial, tick, agent.decide())
                    continue
            kind, msg_trial, msg_tick, entry = item
            if kind is wire.Sensing:
                if wall and not agent.decided:  # the previous tick ended before our timer
                    agent.decided = True
                trial, tick = msg_trial, msg_tick
                self.send(wire.Requests, trial, tick, agent.on_sensing(trial, tick, entry))
                if wall:
                    decide_at = loop.time() + decision_delay
            elif (msg_trial, msg_tick) != (trial, tick):
                continue  # wall clock: a delivery from a tick already over
            elif kind is wire.RequestDelivery:
                self.send(wire.Responses, trial, tick, agent.on_requests(entry))
            else:
                agent.on_responses(entry)
                if not wall:  # virtual clock: this is everything that arrived in time
                    self.send(wire.Commands, trial, tick, agent.decide())

    def send(self, kind: type, trial: int, tick: int, entry: Any) -> None:
        """Queue one robot's entry; entries queued in the same loop turn leave as one message
        (at once when every robot the broker addressed has answered)."""
        key = (kind, trial, tick)
        entries = self._pending.setdefault(key, [])
        entries.append(entry)
        if len(entries) == self._expected.get(key, -1):
            del self._expected[key]
            self._publish(key, self._pending.pop(key))
            return
        if not self._flush_scheduled:
            self._flush_scheduled = True
            asyncio.get_running_loop().call_soon(self._flush)

    def _flush(self) -> None:
        self._flush_scheduled = False
        pending, self._pending = self._pending, {}
        for key, entries in pending.items():
            self._expected.pop(key, None)
            self._publish(key, entries)

    def _publish(self, key: tuple[type, int, int], entries: list[Any]) -> None:
        kind, trial, tick = key
        if kind is wire.Requests:
            msg = wire.Requests(trial=trial, tick=tick, requests=entries)
        elif kind is wire.Responses:
            merged: dict[int, wire.Response] = {}
            for e in entries:  # wall clock: one robot may answer several deliveries at once
                if e.robot in merged:
                    e = msgspec.structs.replace(e, to=merged[e.robot].to + e.to)
                merged[e.robot] = e
            msg = wire.Responses(trial=trial, tick=tick, responses=list(merged.values()))
        else:
            msg = wire.Commands(trial=trial, tick=tick, commands=entries)
            self.commands_sent += len(entries)
            if (trial, tick) != self._last_command:
                self._last_command = (trial, tick)
                self.ticks_run += 1
        self._up.put(wire.encode(msg))


def _agent_error(exc: Exception) -> AgentError:
    return exc if isinstance(exc, AgentError) else AgentError(str(exc))


def warm_up() -> None:
    """Load the compiled control law and search table once (numba's first call costs ~0.4 s)."""
    s = Scenario()
    agent = RobotAgent(0, s)
    agent.on_sensing(0, 0, wire.RobotSensing(robot=0, x=1.0, y=1.0, vx=0.0, vy=0.0, heading=0.0,
                                             target_ids=[0], target_x=[2.0], target_y=[2.0]))
    agent.on_responses(wire.HeardResponses(robot=0, senders=[1], x=[3.0], y=[3.0], vx=[0.0], vy=[0.0],
                                           sent=[0], arrival=[0.0], targets=[[0]]))
    agent.decide()
