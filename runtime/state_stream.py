"""The broker's state stream: what a viewer sees of a running mission, published over Zenoh.

Key ``ldrt/<run>/state``, MessagePack like the rest of the wire, one :class:`State` per
published tick and a last one when the mission ends. It is a side channel for people, not
part of the robots' protocol: the broker publishes it best effort (congestion control DROP,
so a slow viewer can never hold the mission back), builds a state only while some viewer is
subscribed (Zenoh's matching status), and at most ``rate`` times per wall second (a
2000-tick virtual-clock mission would otherwise send 400 states a second nobody can watch).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import msgspec
import numpy as np
import zenoh

from runtime.wire import KEY_ROOT

STATE_SCHEMA_VERSION = 1
DEFAULT_RATE = 20.0  # states per wall second, at most


def state_key(run: str) -> str:
    """Where the broker publishes its state stream."""
    return f"{KEY_ROOT}/{run}/state"


class State(msgspec.Struct, frozen=True, forbid_unknown_fields=True, tag_field="type", tag="state"):
    """One tick of a running mission as a viewer draws it.

    Positions are those at the tick's start, the state every robot sensed and decided on;
    ``heard`` and ``lost`` are that tick's links as flat pairs ``[i0, j0, i1, j1, ...]``
    (robot i heard robot j's response in time; j was in range of i but a message was lost or
    late). ``observation``/``coverage`` are of the state after the tick (fractions), the
    ``*_mean`` the trial's running means (percent, eqs. 1-2).
    """

    schema: int
    run: str
    status: Literal["running", "ended"]
    reason: str  # "" while running; End's reason ("done" or why it stopped)
    clock: str
    trial: int
    trials: int
    tick: int
    steps: int
    time: float
    arena_size: float
    sensing_radius: float
    comm_radius: float
    robot_x: list[float]
    robot_y: list[float]
    target_x: list[float]
    target_y: list[float]
    heard: list[int]
    lost: list[int]
    failed: list[int]
    observation: float
    coverage: float
    observation_mean: float
    coverage_mean: float
    messages: dict[str, int]


_encoder = msgspec.msgpack.Encoder()
_decoder = msgspec.msgpack.Decoder(State)


def decode_state(payload: bytes) -> State:
    """Typed decode of a state-stream payload; msgspec.DecodeError/ValidationError if invalid."""
    return _decoder.decode(payload)


def _pairs(i: np.ndarray, j: np.ndarray, n: int) -> tuple[np.ndarray, list[int]]:
    """Pairs (i[k], j[k]) sorted by i then j: their codes ``i * n + j`` and the flat list."""
    code = np.unique(np.asarray(i, dtype=np.int64) * n + np.asarray(j, dtype=np.int64))
    return code, np.stack([code // n, code % n], axis=1).ravel().tolist()


class StateStream:
    """The broker's publisher of its state stream (see the module docstring)."""

    def __init__(self, session: zenoh.Session, run: str, scenario, clock: str,
                 rate: float = DEFAULT_RATE) -> None:
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate must be a finite number > 0, got {rate}")
        self.run = run
        self.s = scenario
        self.clock = clock
        self.min_interval = 1.0 / rate
        self._publisher = session.declare_publisher(
            state_key(run), congestion_control=zenoh.CongestionControl.DROP)
        self._last = -math.inf
        self.published = 0
        self._last_state: dict[str, Any] | None = None

    @property
    def watched(self) -> bool:
        """True while some viewer is subscribed."""
        return bool(self._publisher.matching_status.matching)

    def due(self, last_tick: bool) -> bool:
        """Whether to publish this tick: someone watches, and the rate allows (a trial's last
        tick always goes out, so a viewer sees every trial end)."""
        if not (last_tick or time.monotonic() - self._last >= self.min_interval):
            return False
        return self.watched

    def publish_tick(self, *, trial: int, tick: int, robot_pos: np.ndarray, target_pos: np.ndarray,
                     heard: tuple[np.ndarray, np.ndarray], in_range: tuple[np.ndarray, np.ndarray],
                     alive: np.ndarray, observation: float, coverage: float, observation_mean: float,
                     coverage_mean: float, messages: Mapping[str, int]) -> None:
        """Publish one tick (the caller checked :meth:`due`). ``heard``: (requester,
        responder) of the responses heard in time; ``in_range``: (i, j) of the pairs within
        ``cr``; both as two int arrays, in any order."""
        n = robot_pos.shape[0]
        live = [(i[alive[i] & alive[j]], j[alive[i] & alive[j]]) for i, j in (heard, in_range)]
        heard_code, heard_flat = _pairs(*live[0], n)
        range_code, _ = _pairs(*live[1], n)
        lost_code = range_code[~np.isin(range_code, heard_code)]
        lost_flat = np.stack([lost_code // n, lost_code % n], axis=1).ravel().tolist()
        state = dict(
            schema=STATE_SCHEMA_VERSION, run=self.run, status="running", reason="", clock=self.clock,
            trial=trial, trials=self.s.trials, tick=tick, steps=self.s.steps, time=tick * self.s.dt,
            arena_size=float(self.s.arena_size), sensing_radius=float(self.s.sensing_radius),
            comm_radius=float(self.s.comm_radius),
            robot_x=robot_pos[:, 0].tolist(), robot_y=robot_pos[:, 1].tolist(),
            target_x=target_pos[:, 0].tolist(), target_y=target_pos[:, 1].tolist(),
            heard=heard_flat, lost=lost_flat,
            failed=np.flatnonzero(~alive).tolist(), observation=float(observation),
            coverage=float(coverage), observation_mean=float(observation_mean),
            coverage_mean=float(coverage_mean), messages={k: int(v) for k, v in messages.items()})
        self._put(state)

    def publish_end(self, reason: str, failed: Sequence[int] = ()) -> None:
        """The mission is over (``reason``: End's); sent even without a viewer subscribed now."""
        state = dict(self._last_state or self._empty())
        state.update(status="ended", reason=reason, failed=sorted(int(r) for r in failed) or state["failed"])
        self._put(state)

    def _empty(self) -> dict[str, Any]:
        return dict(schema=STATE_SCHEMA_VERSION, run=self.run, status="running", reason="", clock=self.clock,
                    trial=0, trials=self.s.trials, tick=0, steps=self.s.steps, time=0.0,
                    arena_size=float(self.s.arena_size), sensing_radius=float(self.s.sensing_radius),
                    comm_radius=float(self.s.comm_radius), robot_x=[], robot_y=[], target_x=[],
                    target_y=[], heard=[], lost=[], failed=[], observation=0.0, coverage=0.0,
                    observation_mean=0.0, coverage_mean=0.0, messages={})

    def _put(self, state: dict[str, Any]) -> None:
        try:
            self._publisher.put(_encoder.encode(State(**state)))
        except zenoh.ZError:
            return  # best effort: the mission never depends on its viewers
        self._last = time.monotonic()
        self._last_state = state
        self.published += 1

    def close(self) -> None:
        """Undeclare the publisher (idempotent)."""
        try:
            self._publisher.undeclare()
        except zenoh.ZError:
            pass
