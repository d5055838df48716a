"""Failures: a robot lost (one reason per kind of loss), its node told, the mission cut short.

A robot is failed when its node is gone (``disconnected``), or when its deadline passes
without a valid entry from it (``unresponsive`` if nothing came, ``rejected`` if its entries
were refused, with the check that refused them). Each failure is recorded once, as an event
(robot, reason, detail, trial, tick, simulated and wall time), and sent to the robot's node as
a Failed message while the node can still hear it (again when a node whose session expired
comes back). When no robot is left and none can come back the broker says why, in one line.
"""

from __future__ import annotations

import asyncio
import time

import zenoh

from runtime import wire
from runtime.broker.admission import Node
from runtime.broker.records import id_ranges

RETELL_S = (0.25, 0.5, 1.0, 2.0, 4.0)  # seconds after a node's return: its Failed notices again


class Failures:
    """Broker mixin: failing, resuming and recording robots; telling their nodes."""

    def _fail(self, robots, reason: str, detail: str) -> None:
        """Mark ``robots`` failed (see the module docstring), record it and tell their nodes.

        A robot already failed is failed again only to record that its node is gone for
        good (``disconnected`` after ``unresponsive``: a cut longer than Zenoh's lease)."""
        robots = [int(r) for r in robots if r not in self.failed
                  or (reason == "disconnected" and self.failed[r] != "disconnected")]
        if not robots:
            return
        for r in robots:
            self.failed[r] = reason
            self._alive[r] = False
            self._record(r, reason, detail)
        if self._step is not None:
            self._step.pending.difference_update(robots)
        self.log(f"broker: robot(s) {id_ranges(robots)} failed ({reason}: {detail}) at trial "
                 f"{self._trial} tick {self._tick}")
        by_node: dict[str, list[int]] = {}
        for r in robots:
            by_node.setdefault(self.owner[r], []).append(r)
        for name, mine in by_node.items():
            node = self.nodes[name]
            if not node.left:
                self._notify(node, mine, reason, detail, self._trial, self._tick)

    def _notify(self, node: Node, robots: list[int], reason: str, detail: str, trial: int,
                tick: int) -> None:
        try:
            self._send(node, wire.Failed(trial=trial, tick=tick, robots=robots, reason=reason,
                                         detail=detail))
        except zenoh.ZError:
            pass

    def _resume(self, robots) -> None:
        """Wall clock: robots that were unresponsive (or rejected) speak validly again."""
        for r in robots:
            del self.failed[r]
            self._alive[r] = True
            self._record(r, "resumed", "a valid entry arrived")
        self.log(f"broker: robot(s) {id_ranges(robots)} resumed at trial {self._trial} "
                 f"tick {self._tick}")

    def _record(self, robot: int, reason: str, detail: str) -> None:
        event = {"robot": int(robot), "reason": reason, "detail": detail, "trial": self._trial,
                 "tick": self._tick, "time": self._tick * self.s.dt, "wall_time": time.time()}
        self.failures.append(event)
        if reason != "resumed":
            self._last_failure[robot] = event
        self.on_event("failure", event)

    def _no_robot_can_return(self) -> bool:
        """Every robot is failed, and for good (virtual clock, or every node gone)."""
        return not self._alive.any() and (
            self.clock == "virtual" or all(r == "disconnected" for r in self.failed.values()))

    def _abort_reason(self, trial: int) -> str:
        """One line: every robot failed, which and why (the latest failures first)."""
        groups: dict[tuple, list[int]] = {}
        for r in range(self.s.robots):
            e = self._last_failure[r]
            groups.setdefault((e["reason"], e["trial"], e["tick"], e["detail"]), []).append(r)
        parts = [f"robot(s) {id_ranges(rs)} {reason} at trial {t} tick {k} ({detail})"
                 for (reason, t, k, detail), rs in sorted(groups.items(), key=lambda g: g[1][0])]
        more = f"; and {len(parts) - 3} more group(s)" if len(parts) > 3 else ""
        return f"every robot failed in trial {trial}: " + "; ".join(parts[:3]) + more

    def _fail_late(self, robots: list[int], why: str) -> None:
        """Fail robots whose deadline passed: ``rejected`` if their entries came but were
        refused (grouped by the check that refused them), ``unresponsive`` if nothing came."""
        silent = [r for r in robots if r not in self._rejected]
        by_node: dict[str, list[int]] = {}
        for r in silent:
            by_node.setdefault(self.owner.get(r, ""), []).append(r)
        for name, group in by_node.items():
            count, error = self._undecodable.pop(name, (0, ""))
            garbled = (f"; {count} message(s) from its node {name} failed decoding, the first: "
                       f"{error}") if count else ""
            self._fail(group, "unresponsive", why + garbled)
        by_reason: dict[str, list[int]] = {}
        for r in robots:
            if r in self._rejected:
                by_reason.setdefault(self._rejected[r][0], []).append(r)
        for reason, group in by_reason.items():
            others = f"; the same for {len(group) - 1} more robot(s)" if len(group) > 1 else ""
            self._fail(group, "rejected", f"{why}; refused as {reason}: {self._rejected[group[0]][1]}{others}")

    def _tell_failed_again(self, node: Node) -> None:
        """A node whose session expired is back: tell it now, and again at RETELL_S after.

        Its token can come back before its subscription to its down key has reached the
        router again (a client re-declares both on reconnecting, in no guaranteed order), so
        a single notice may reach nobody; an agent ignores a repeated one."""
        self._tell_failed(node)
        loop = asyncio.get_running_loop()
        for delay in RETELL_S:
            loop.call_later(delay, lambda: self.running and not self._ending and self._tell_failed(node))

    def _tell_failed(self, node: Node) -> None:
        """Send a node that came back the Failed notice of each of its failed robots."""
        for r in node.robots:
            if r in self.failed:
                event = self._last_failure[r]
                self._notify(node, [r], event["reason"], event["detail"], event["trial"],
                             event["tick"])
