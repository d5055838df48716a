"""What a viewer knows of a mission: the latest state, the curves so far, and whether it runs.

A :class:`StateFeed` owns one Zenoh session (a client of the broker's router, or any
session that reaches it): it subscribes to the state stream and watches the broker's
liveliness token, through the same bounded inbox as the broker and the agents. It only
reads: it publishes nothing and declares no token, so under access control a read-only
identity is enough (docs/security.md).
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import msgspec
import zenoh

from runtime import wire
from runtime.state_stream import State, decode_state, state_key
from runtime.transport import ALIVE, DATA, GONE, Inbox, Subscriptions

HISTORY = 20_000  # ticks of curve kept per trial (a long mission is thinned for the page)


class StateFeed:
    """The latest state of run ``run`` and the status of its broker; ``version`` grows with
    every change (the page's server waits on :meth:`changed`)."""

    def __init__(self, session: zenoh.Session, run: str) -> None:
        self.session = session
        self.run_id = run
        self.state: State | None = None
        self.status = "waiting for the broker"
        self.broker_seen = False
        self.version = 0
        self.invalid = 0
        self.received = 0
        self._curves: dict[int, dict[str, list[float]]] = {}  # trial -> tick, observation, coverage
        self._changed = asyncio.Condition()

    async def run(self) -> None:
        """Follow the stream until cancelled."""
        inbox = Inbox(asyncio.get_running_loop())
        with Subscriptions(self.session, inbox) as subs:
            subs.subscribe(state_key(self.run_id))
            subs.watch_liveliness(wire.broker_token_key(self.run_id))
            while True:
                kind, _key, payload = await inbox.get()
                if kind == ALIVE:
                    self.broker_seen = True
                    if self.state is None or self.state.status != "ended":
                        self.status = "running" if self.state is not None else "broker up, waiting for the start"
                elif kind == GONE and self.broker_seen:
                    if self.state is None or self.state.status != "ended":
                        self.status = "the broker is gone (its process ended before the mission did)"
                    self.broker_seen = False
                elif kind == DATA:
                    self._take(payload)
                else:
                    continue
                await self._bump()

    def _take(self, payload: bytes) -> None:
        try:
            state = decode_state(payload)
        except (msgspec.DecodeError, msgspec.ValidationError):
            self.invalid += 1
            return
        self.received += 1
        self.state = state
        if state.status == "ended":
            self.status = "mission ended: " + state.reason
            return
        self.status = "running"
        curve = self._curves.setdefault(state.trial, {"tick": [], "observation": [], "coverage": []})
        if not curve["tick"] or state.tick > curve["tick"][-1]:
            curve["tick"].append(state.tick)
            curve["observation"].append(100.0 * state.observation)
            curve["coverage"].append(100.0 * state.coverage)
            if len(curve["tick"]) > HISTORY:
                for values in curve.values():
                    del values[::2]

    async def _bump(self) -> None:
        async with self._changed:
            self.version += 1
            self._changed.notify_all()

    async def changed(self, seen: int, timeout: float) -> int:
        """Wait until ``version`` passes ``seen`` (or ``timeout`` s); return the version."""
        async with self._changed:
            try:
                await asyncio.wait_for(self._changed.wait_for(lambda: self.version > seen), timeout)
            except TimeoutError:
                pass
            return self.version

    def snapshot(self) -> dict[str, Any]:
        """Everything the page draws, as plain JSON-able data."""
        state = msgspec.to_builtins(self.state) if self.state is not None else None
        trial = self.state.trial if self.state is not None else 0
        return {"run": self.run_id, "status": self.status, "version": self.version,
                "state": state, "curve": self._curves.get(trial, {"tick": [], "observation": [], "coverage": []}),
                "received": self.received, "invalid": self.invalid, "time": time.time()}
