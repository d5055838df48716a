"""What nodes send: decoded with the typed schema, checked, and dropped and counted if wrong.

A message is first checked as a whole: size, schema, a known node, and its trial and tick
against the mission's clock. A message for a tick that has not come is invalid
(``wrong_tick``); one for a step already over is *stale* when an honest node could have sent
it (a wall-clock straggler, a robot the broker failed meanwhile) and invalid otherwise.

Then each entry (one robot's request, response or command) is judged on its own: that node's
own robot, once per message and per step, its true position, the targets it really senses,
requests it really received, a finite force. A bad entry is dropped and counted under ``invalid`` by reason; the other
entries of the message stand. The broker remembers why a robot's entry was refused, so a
robot that never gets a valid entry in is failed as ``rejected`` (with that reason) rather
than ``unresponsive`` when its deadline passes.

With the virtual clock each step is a barrier (:meth:`Incoming._barrier`): it waits until
every robot that owes a message of that step has sent a valid one. A robot that heard no
request owes no Response; an empty Response from it is accepted and changes nothing.
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from runtime import wire
from runtime.broker.admission import Node
from runtime.broker.records import STAT_INDEX
from runtime.transport import ALIVE, DATA, GONE

_ENTRIES = {wire.Requests: "requests", wire.Responses: "responses", wire.Commands: "commands"}
_STEP_ORDER = {wire.Requests: 0, wire.Responses: 1, wire.Commands: 2}
_COMMANDS_LATE, _STALE = STAT_INDEX["commands_late"], STAT_INDEX["stale_entries"]


@dataclass
class Step:
    """One barrier step of a tick: which message type, and which robots still owe one."""

    kind: type
    trial: int
    tick: int
    pending: set[int]
    entries: dict[int, Any] = field(default_factory=dict)


class Incoming:
    """Broker mixin: the inbox handler, validation, and the three steps' collection."""

    def _invalid(self, reason: str, detail: str = "") -> None:
        self._stats[STAT_INDEX["invalid"]] += 1  # this trial's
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
            node = self.nodes.get(name)
            if node is None:
                return
            if kind == ALIVE and node.left and self.running:
                self._tell_failed_again(node)  # back after its session expired: say what became of it
            if kind != GONE or node.left:
                return
            if self._ending:  # after End: the token may overtake the node's Leave
                node.left = True
                return
            if self.running:
                node.left = True  # gone: no goodbye will come
                self._fail(node.robots, "disconnected",
                           "its Zenoh session closed or expired (liveliness token gone)")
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
            name = wire.node_of_up_key(self.run_id, key)
            if name in self.nodes:  # said in the Failed detail if its robots then miss the step
                count = self._undecodable.get(name, (0, ""))[0] + 1
                self._undecodable[name] = (count, self._undecodable.get(name, (0, str(exc)))[1])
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
            if self.running and not node.left:
                self._fail(node.robots, "disconnected", "its node said Leave")
            node.left = True
            return
        self._on_tick_message(node, msg)

    # ---- one message: its clock first, then each entry on its own ------------------------

    def _on_tick_message(self, node: Node, msg: Any) -> None:
        kind = type(msg)
        entries = getattr(msg, _ENTRIES[kind])
        if self._ending:
            return self._stale(kind, len(entries))  # stragglers after the last tick
        now = self._now
        if not self.running or now is None:
            return self._invalid("no_step_open", f"{kind.__name__} before the mission started")
        when = (msg.trial, msg.tick)
        if when > now:
            return self._invalid("wrong_tick", f"trial {msg.trial} tick {msg.tick}, expected "
                                               f"trial {now[0]} tick {now[1]}")
        step = self._step
        current = when == now and step is not None and (self.clock == "wall" or kind is step.kind)
        if current and self.clock == "virtual" and self._all_valid(kind, node, entries):
            if self._rejected:
                for e in entries:
                    self._rejected.pop(e.robot, None)
            if kind is wire.Requests:
                return self._on_requests(step, entries)
            if kind is wire.Responses:
                return self._on_responses(step, entries)
            return self._on_commands(step, entries)
        valid, seen = [], set()
        for e in entries:
            robot = e.robot
            if robot not in node.robot_set:
                self._invalid("not_your_robot", f"node {node.name} sent for robot {robot}")
                continue
            if robot in seen:
                self._invalid("duplicate", f"robot {robot} twice in one {kind.__name__}")
                continue
            seen.add(robot)
            if robot in self.failed and not self._resumable(node, robot):
                self._stale(kind, 1)
                continue
            if not current:
                self._out_of_step(kind, e, when == now)
                continue
            problem = self._check_entry(kind, e)
            if problem is not None:
                self._refuse(robot, *problem)
                continue
            valid.append(e)
        if not valid:
            return
        down = [e.robot for e in valid if e.robot in self.failed]
        if down:
            self._resume(down)  # wall clock: it speaks again (unfrozen, link back)
        for e in valid:
            self._rejected.pop(e.robot, None)
        if self.clock == "wall":
            self._last_heard[[e.robot for e in valid]] = asyncio.get_running_loop().time()
        if kind is wire.Requests:
            self._on_requests(step, valid)
        elif kind is wire.Responses:
            self._on_responses(step, valid)
        else:
            self._on_commands(step, valid)

    def _all_valid(self, kind: type, node: Node, entries: list) -> bool:
        """Virtual clock, the open step: whether every entry passes every check of the loop
        in _on_tick_message, tested a column at a time (a node's honest batch). False sends
        the message through that loop, which finds and counts what is wrong."""
        robots = [e.robot for e in entries]
        unique = set(robots)
        if len(unique) != len(robots) or not unique <= node.robot_set or not unique.isdisjoint(self.failed) \
                or not unique.isdisjoint(self._step.entries):
            return False
        if kind is wire.Commands:
            return all(map(math.isfinite, [e.fx for e in entries])) and \
                all(map(math.isfinite, [e.fy for e in entries]))
        px, py = self._px, self._py
        if [e.x for e in entries] != [px[r] for r in robots] or [e.y for e in entries] != [py[r] for r in robots]:
            return False
        if kind is wire.Requests:
            return True
        vx, vy, targets, heard = self._vx, self._vy, self._targets_now, self._senders_heard
        return ([e.vx for e in entries] == [vx[r] for r in robots]
                and [e.vy for e in entries] == [vy[r] for r in robots]
                and [e.targets for e in entries] == [targets[r] for r in robots]
                and [e.to for e in entries] == [heard[r] for r in robots])

    def _resumable(self, node: Node, robot: int) -> bool:
        """Wall clock: a robot failed for silence or bad entries comes back with a valid one."""
        return self.clock == "wall" and not node.left and self.failed[robot] != "disconnected"

    def _stale(self, kind: type, count: int) -> None:
        """Entries that came too late to count: dropped, and not invalid."""
        self._stats[_COMMANDS_LATE if kind is wire.Commands else _STALE] += count

    def _out_of_step(self, kind: type, entry: Any, same_tick: bool) -> None:
        """An entry of a live robot for a tick or step that is not open."""
        if self.clock == "wall":
            return self._stale(kind, 1)  # a straggler of an earlier tick, or between ticks
        if not same_tick:
            return self._invalid("wrong_tick", f"robot {entry.robot}: a tick already over")
        if kind is wire.Responses and not entry.to and self._step.kind is wire.Commands:
            # An empty Response of a robot that heard nothing, after the broker stopped
            # waiting for responses: optional, and it changes nothing.
            problem = self._position_problem(entry)
            return self._refuse(entry.robot, *problem) if problem else None
        self._invalid("wrong_step", f"{kind.__name__} of robot {entry.robot} while expecting "
                                    f"{self._step.kind.__name__}")

    def _position_problem(self, e: Any) -> tuple[str, str] | None:
        px, py = self._px[e.robot], self._py[e.robot]  # this tick's Sensing, as Python floats
        if e.x != px or e.y != py:
            return "wrong_position", (f"robot {e.robot} claims ({e.x!r}, {e.y!r}) but is at "
                                      f"({float(px)!r}, {float(py)!r}): echo its Sensing x, y "
                                      "exactly (64-bit floats)")
        return None

    def _check_entry(self, kind: type, e: Any) -> tuple[str, str] | None:
        """(reason, detail) if this entry of the open step is invalid, else None."""
        robot = e.robot
        if kind is wire.Commands:
            if not (math.isfinite(e.fx) and math.isfinite(e.fy)):
                return "non_finite_force", f"robot {robot}: ({e.fx}, {e.fy})"
            taken = (self._step.entries if self.clock == "virtual" else self._tick_commands)
            return ("duplicate", f"robot {robot}: a second command this tick") if robot in taken else None
        problem = self._position_problem(e)
        if problem is not None:
            return problem
        if kind is wire.Requests:
            taken = self._step.entries if self.clock == "virtual" else self._requested
            return ("duplicate", f"robot {robot}: a second request this tick") if robot in taken else None
        vx, vy = self._vx[robot], self._vy[robot]
        if e.vx != vx or e.vy != vy:
            return "wrong_velocity", (f"robot {robot} claims velocity ({e.vx!r}, {e.vy!r}) but moves at "
                                      f"({float(vx)!r}, {float(vy)!r}): echo its Sensing vx, vy exactly")
        sensed = self._targets_now[robot]
        if e.targets != sensed:
            return "wrong_targets", (f"robot {robot} reports observing targets {e.targets} but senses "
                                     f"{sensed}: echo its Sensing target_ids (ascending)")
        if not self._requested_of(robot, e.to):
            return "not_requested", f"robot {robot} answers {e.to}"
        answered = self._step.entries if self.clock == "virtual" else self._answered
        if robot in answered and (self.clock == "virtual" or answered[robot].intersection(e.to)):
            return "duplicate", f"robot {robot} answered twice"
        return None

    def _requested_of(self, robot: int, to: list[int]) -> bool:
        """Whether every robot in ``to`` (each once) sent a request that reached ``robot``."""
        if self.clock == "wall":
            delivered = self._delivered
            return len(set(to)) == len(to) and all(0 <= i < self.s.robots and delivered[i, robot] for i in to)
        offsets, sender = self._requests_heard
        heard = sender[offsets[robot]:offsets[robot + 1]]
        if len(to) == heard.shape[0] and to == heard.tolist():
            return True  # the honest answer: every request it heard, in their order
        return (len(set(to)) == len(to) and all(0 <= i < self.s.robots for i in to)
                and bool(np.isin(np.asarray(to, dtype=np.int64), heard).all()))

    def _refuse(self, robot: int, reason: str, detail: str) -> None:
        self._invalid(reason, detail)
        self._rejected[robot] = (reason, detail)

    # ---- the three steps (virtual clock: barriers; wall clock: as messages come) --------

    def _collect(self, step: Step, entries: list) -> None:
        """Virtual clock: hold this step's entries until the barrier."""
        for e in entries:
            step.entries[e.robot] = e
            step.pending.discard(e.robot)

    def _on_requests(self, step: Step, entries: list[wire.Request]) -> None:
        if self.clock == "virtual":
            return self._collect(step, entries)
        self._relay_requests(entries)

    def _on_responses(self, step: Step, entries: list[wire.Response]) -> None:
        if self.clock == "virtual":
            # A robot that heard nothing owes nothing: its empty answer is accepted, not held.
            return self._collect(step, [e for e in entries if e.to or e.robot in step.pending])
        for e in entries:
            self._answered.setdefault(e.robot, set()).update(e.to)
        self._relay_responses(entries)

    def _on_commands(self, step: Step, entries: list[wire.Command]) -> None:
        if self.clock == "virtual":
            return self._collect(step, entries)
        for e in entries:
            self._tick_commands[e.robot] = (e.fx, e.fy)

    async def _barrier(self, kind: type, trial: int, tick: int, owing=None) -> dict[int, Any]:
        """Virtual clock: wait until every robot that owes its ``kind`` message for this tick
        (``owing``: default every live robot) sent a valid one, or its deadline passed."""
        if owing is None:
            owing = np.flatnonzero(self._alive).tolist()
        step = Step(kind, trial, tick, set(owing))
        self._step = step
        self._rejected.clear()
        self._undecodable.clear()
        inbox = self._inbox
        if not step.pending:  # nobody owes anything: still let the loop breathe each step
            await asyncio.sleep(0)
        # The first tick waits longer for a silent robot, not for one whose entries were
        # refused: it has spoken, and waiting will not make its entries valid.
        phases = [self.step_timeout]
        if (trial, tick) == (0, 0) and self.first_deadline > self.step_timeout:
            phases.append(self.first_deadline - self.step_timeout)
        waited = 0.0
        for k, timeout in enumerate(phases):
            waited += timeout
            try:
                async with asyncio.timeout(timeout):
                    while step.pending:
                        item = inbox.get_nowait()
                        if item is None:
                            item = await inbox.get()
                        self._handle(item)
                break
            except TimeoutError:
                late = sorted(step.pending) if k == len(phases) - 1 else \
                    sorted(r for r in step.pending if r in self._rejected)
                self._fail_late(late, f"no valid {kind.__name__} entry within {waited:g} s")
        return step.entries
