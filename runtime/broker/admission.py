"""Admission: nodes join (Join -> Welcome or Reject), say goodbye, or vanish before the start.

A node is one agent process's Zenoh session carrying some robots. The broker admits it when
its Join names free robot ids of this mission (and, under ``--grant``, only the ids its
authenticated identity may drive: docs/security.md), answers every repeated Join the same
way, and refuses anything else with a Reject saying why.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from typing import Any

import zenoh

from runtime import wire
from runtime.broker.records import STAT_INDEX, id_ranges
from runtime.transport import declare_reliable_publisher


class BrokerError(RuntimeError):
    """The mission cannot go on (a robot never joined, an agent vanished, a deadline passed)."""


@dataclass
class Node:
    """One admitted agent node: its robots and the publisher on its down key."""

    name: str
    robots: tuple[int, ...]
    robot_set: frozenset[int]
    publisher: Any
    left: bool = False
    schema: int = wire.SCHEMA_VERSION  # the version it joined with (wire.ACCEPTED_SCHEMAS)


class Admission:
    """Broker mixin: the join handshake and the roster of nodes (``nodes``, ``owner``)."""

    async def _admit(self) -> None:
        wanted = set(range(self.s.robots))
        try:
            async with asyncio.timeout(self.join_timeout):
                while not wanted <= self.owner.keys():
                    self._handle(await self._inbox.get())
        except TimeoutError:
            missing = sorted(wanted - self.owner.keys())
            raise BrokerError(f"join timeout after {self.join_timeout:g} s: robot(s) "
                              f"{id_ranges(missing)} never joined") from None

    def _on_join(self, msg: wire.Join) -> None:
        n = self.s.robots
        robots = tuple(sorted(msg.robots))
        if msg.schema not in wire.ACCEPTED_SCHEMAS:
            return self._reject(msg.node, f"schema version {msg.schema} is not supported; "
                                          f"this broker speaks version {wire.SCHEMA_VERSION} "
                                          f"(and {', '.join(map(str, wire.ACCEPTED_SCHEMAS[:-1]))})")
        try:  # a version-4 node can run this mission only if it needs nothing of version 5
            wire.welcome_payload(self._welcome_message("check", ()), msg.schema)
        except ValueError as exc:
            return self._reject(msg.node, str(exc))
        if not robots or len(set(robots)) != len(robots) or robots[-1] >= n:
            return self._reject(msg.node, f"robot ids must be distinct and in 0..{n - 1}, "
                                          f"got {list(msg.robots)}")
        if self.roster is not None:
            if msg.node in self.roster:
                granted = self.roster[msg.node]
                if granted is not None and not set(robots) <= set(granted):
                    return self._reject(msg.node, f"node {msg.node} may join as robot(s) "
                                                  f"{id_ranges(granted)} only")
            elif None not in self.roster.values():  # no identity may use other node names
                return self._reject(msg.node, f"node {msg.node} is not granted any robot")
        node = self.nodes.get(msg.node)
        if node is not None:
            if node.robots == robots:
                return self._welcome(node)  # a repeated Join: answer again
            return self._reject(msg.node, f"node {msg.node} already joined as robots "
                                          f"{id_ranges(node.robots)}")
        if self.running:
            return self._reject(msg.node, "the mission is already running")
        taken = sorted(r for r in robots if r in self.owner)
        if taken:
            return self._reject(msg.node, f"robot(s) {id_ranges(taken)} already joined from node "
                                          f"{self.owner[taken[0]]}")
        publisher = declare_reliable_publisher(self.session, wire.down_key(self.run_id, msg.node))
        node = Node(msg.node, robots, frozenset(robots), publisher, schema=msg.schema)
        self.nodes[msg.node] = node
        for r in robots:
            self.owner[r] = msg.node
        self._welcome(node)

    def _welcome_message(self, name: str, robots) -> wire.Welcome:
        return wire.Welcome(schema=wire.SCHEMA_VERSION, run=self.run_id, node=name, robots=list(robots),
                            scenario=self.s, clock=self.clock, time_scale=self.time_scale,
                            deadline=self.step_timeout, first_deadline=self.first_deadline)

    def _welcome(self, node: Node) -> None:
        node.publisher.put(wire.welcome_payload(self._welcome_message(node.name, node.robots), node.schema))
        self._wire_sent += 1

    def _reject(self, node_name: str, reason: str) -> None:
        self._stats[STAT_INDEX["invalid"]] += 1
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

    def _join_on_up_key(self, name: str | None, msg: Any) -> None:
        """A Join on a node's own up key (the key access control binds to its identity)."""
        if name is None or msg.node != name:
            return self._invalid("wrong_node", f"Join for node {msg.node} on node {name}'s key")
        self._on_join(msg)
