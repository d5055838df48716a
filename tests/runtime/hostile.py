"""Hostile wire traffic for the broker: garbage that must be dropped and counted, never obeyed.

:func:`hostile_batch` draws messages from one ``numpy`` generator (reproducible from a seed)
in the categories of issue 5: random bytes, valid MessagePack with the wrong schema,
messages about another node's robots, stale and future ticks, absurd forces, oversized
payloads, and bad joins. Every message is invalid *whatever the broker's current tick*, so
a run under attack must produce exactly the clean run's trajectories: a message that could
be valid at some tick (a plausible command for the right robot on its own node's key) is
impersonation, which only authentication can stop (docs/security.md), not validation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import msgspec
import numpy as np

from runtime import wire

CATEGORIES = ("random_bytes", "wrong_schema", "other_robot", "stale_tick", "future_tick",
              "absurd_force", "oversized", "bad_join")

OVERSIZED_BYTES = 2 * 1024 * 1024
_FAR = 10**9  # a tick or trial no mission reaches


@dataclass(frozen=True)
class Target:
    """What the attacker aims at: the run, the real nodes and their robots, the mission size."""

    run: str
    nodes: Mapping[str, Sequence[int]]  # node name -> its robot ids
    robots: int
    steps: int
    trials: int


def _pick(rng: np.random.Generator, items: Sequence):
    return items[int(rng.integers(len(items)))]


def _random_bytes(rng: np.random.Generator, length: int) -> bytes:
    return rng.integers(0, 256, size=length, dtype=np.uint8).tobytes()


def _foreign_robot(rng: np.random.Generator, target: Target, node: str) -> int:
    """A robot id the node does not own: another node's, out of range, or absurd."""
    own = set(target.nodes[node])
    others = [r for robots in target.nodes.values() for r in robots if r not in own]
    choices = others + [target.robots, target.robots + int(rng.integers(1, 1000)), 99_999]
    return int(_pick(rng, choices))


def _tick_message(kind: str, trial: int, tick: int, robot: int, x: float, y: float,
                  fx: float = 0.0, fy: float = 0.0) -> bytes:
    if kind == "requests":
        msg = wire.Requests(trial=trial, tick=tick, requests=[wire.Request(robot=robot, x=x, y=y)])
    elif kind == "responses":
        msg = wire.Responses(trial=trial, tick=tick,
                             responses=[wire.Response(robot=robot, x=x, y=y, vx=0.0, vy=0.0, to=[])])
    else:
        msg = wire.Commands(trial=trial, tick=tick,
                            commands=[wire.Command(robot=robot, fx=fx, fy=fy)])
    return wire.encode(msg)


def one_message(rng: np.random.Generator, target: Target, category: str,
                current_tick: int = 0) -> tuple[str, bytes]:
    """One hostile ``(key, payload)`` of ``category``. ``current_tick`` (the attacker's guess
    of the broker's tick) only makes stale ticks plausible; correctness never depends on it."""
    run = target.run
    node = str(_pick(rng, list(target.nodes)))
    up = wire.up_key(run, node)
    any_key = _pick(rng, [up, wire.join_key(run), wire.up_key(run, "intruder")])
    kind = str(_pick(rng, ["requests", "responses", "commands"]))
    xy = [float(v) for v in rng.uniform(-1e3, 1e3, size=2)]
    if category == "random_bytes":
        return any_key, _random_bytes(rng, int(rng.integers(0, 512)))
    if category == "wrong_schema":
        variants = [
            msgspec.msgpack.encode(int(rng.integers(-2**62, 2**62))),
            msgspec.msgpack.encode(["commands", 0, 0, [[0, 1.0, 2.0]]]),
            msgspec.msgpack.encode({"type": "teleport", "robot": 0, "x": 0.0, "y": 0.0}),
            msgspec.msgpack.encode({"type": "commands", "trial": "zero", "tick": 0, "commands": []}),
            msgspec.msgpack.encode({"type": "commands", "trial": 0, "tick": 0,
                                    "commands": [{"robot": 0, "fx": 1.0}]}),
            msgspec.msgpack.encode({"type": "requests", "trial": 0, "tick": 0, "requests": [],
                                    "extra": True}),
            msgspec.msgpack.encode({"type": "commands", "trial": 0, "tick": -5, "commands": []}),
            msgspec.msgpack.encode({"type": "commands", "trial": 0, "tick": 0,
                                    "commands": [{"robot": -1, "fx": 0.0, "fy": 0.0}]}),
            msgspec.msgpack.encode({"type": "welcome"}),  # a down message sent up
            msgspec.msgpack.encode({str(k): k for k in range(int(rng.integers(1, 20)))}),
        ]
        return any_key, _pick(rng, variants)
    if category == "other_robot":
        # Aimed at the current tick, so the ownership check (not only the tick check) is hit.
        robot = _foreign_robot(rng, target, node)
        return up, _tick_message(kind, 0, current_tick, robot, *xy)
    own = int(_pick(rng, list(target.nodes[node])))
    if category == "stale_tick":
        if current_tick > 10:
            tick, trial = int(rng.integers(0, current_tick - 5)), 0
        else:  # too early to be stale: a trial that has not come
            tick, trial = int(rng.integers(0, max(1, target.steps))), target.trials + 1
        return up, _tick_message(kind, trial, tick, own, *xy)
    if category == "future_tick":
        tick = int(rng.integers(max(target.steps, 1), _FAR))
        return up, _tick_message(kind, int(rng.integers(0, target.trials)), tick, own, *xy)
    if category == "absurd_force":
        # Non-finite forces, or huge ones aimed at ticks no mission reaches.
        force = float(_pick(rng, [float("nan"), float("inf"), float("-inf"), 1e308, -1e308]))
        if np.isfinite(force):
            tick = int(rng.integers(max(target.steps, 1), _FAR))
        else:  # the current tick: the finiteness check itself must catch it
            tick = current_tick
        return up, _tick_message("commands", 0, tick, own, *xy, fx=force, fy=-force)
    if category == "oversized":
        if rng.random() < 0.5:
            return any_key, _random_bytes(rng, OVERSIZED_BYTES)
        commands = [wire.Command(robot=own, fx=1.0, fy=1.0)] * (OVERSIZED_BYTES // 16)
        return up, wire.encode(wire.Commands(trial=0, tick=_FAR, commands=commands))
    if category == "bad_join":
        robots = list(target.nodes[node])
        variants = [
            wire.Join(schema=wire.SCHEMA_VERSION + 1, node="intruder", robots=robots),
            wire.Join(schema=wire.SCHEMA_VERSION, node="intruder", robots=robots),  # taken
            wire.Join(schema=wire.SCHEMA_VERSION, node="intruder", robots=[target.robots + 3]),
            wire.Join(schema=wire.SCHEMA_VERSION, node="intruder", robots=[0, 0]),
            wire.Join(schema=wire.SCHEMA_VERSION, node=node, robots=[robots[0]]),  # re-join
        ]
        return wire.join_key(run), wire.encode(_pick(rng, variants))
    raise ValueError(f"unknown category {category!r}; known: {', '.join(CATEGORIES)}")


def hostile_batch(rng: np.random.Generator, target: Target, count: int,
                  current_tick: int = 0, oversized_share: float = 0.002) -> list[tuple[str, str, bytes]]:
    """``count`` hostile ``(category, key, payload)`` triples, categories mixed evenly except
    oversized payloads (2 MiB each), which are ``oversized_share`` of the batch."""
    small = [c for c in CATEGORIES if c != "oversized"]
    batch = []
    for _ in range(count):
        category = "oversized" if rng.random() < oversized_share else str(_pick(rng, small))
        key, payload = one_message(rng, target, category, current_tick)
        batch.append((category, key, payload))
    return batch
