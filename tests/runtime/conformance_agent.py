"""A robot agent written from docs/protocol.md alone: only ``zenoh`` and a MessagePack codec.

It imports nothing of this project, on purpose: it is what someone writing an agent in another
language would write, and the conformance tests (tests/runtime/test_conformance.py) run
missions with it, alone and beside ``launch.py agent``, and demand zero invalid messages.

    python tests/runtime/conformance_agent.py --connect tcp/127.0.0.1:7447 --ids 0-2 [--run-id R]
        [--user NAME]   (password in $LDRT_ZENOH_PASSWORD)

Its control law is a plain artificial potential field (attraction to sensed targets, repulsion
from known neighbours, a straight search leg when nothing is sensed): the protocol does not
care which forces an agent asks for, only that it follows the rules. ``--mistake`` makes it
break one rule on purpose, for the tests of what the broker does then.

Exit status: 0 after End("done"), 1 otherwise (rejected, the broker gone, its robots failed).
"""

from __future__ import annotations

import argparse
import math
import os
import queue
import struct
import sys
import time

import zenoh

try:  # any MessagePack library will do; msgspec's module is used here as a plain codec
    import msgpack

    def pack(obj) -> bytes:
        return msgpack.packb(obj)

    def unpack(data: bytes):
        return msgpack.unpackb(data, raw=False)
except ImportError:
    import msgspec.msgpack

    pack = msgspec.msgpack.encode
    unpack = msgspec.msgpack.decode

SCHEMA = 5
MISTAKES = ("none", "float32", "bad-entry", "empty-responses", "slow-first-tick", "wrong-targets")
SLOW_FIRST_TICK_S = 3.0  # longer than the tests' deadline, shorter than the first one


def say(line: str) -> None:
    print(f"conformance agent: {line}", file=sys.stderr, flush=True)


def parse_ids(text: str) -> list[int]:
    ids: list[int] = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        ids += range(int(first), int(last or first) + 1)
    return sorted(set(ids))


def session_config(args) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["{args.connect}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    # A client's open fails at once when nobody listens yet; this keeps it trying.
    config.insert_json5("connect/timeout_ms", str(int(args.join_timeout * 1000)))
    if args.user:
        config.insert_json5("transport/auth/usrpwd/user", f'"{args.user}"')
        config.insert_json5("transport/auth/usrpwd/password",
                            f'"{os.environ["LDRT_ZENOH_PASSWORD"]}"')
    return config


class Robot:
    """One robot: what it sensed this tick and which neighbours it heard."""

    def __init__(self, robot: int):
        self.robot = robot
        self.sensing: dict | None = None
        self.neighbours: dict[int, tuple[float, float]] = {}
        self.decide_at: float | None = None  # wall clock: when to send the command
        self.failed = False

    def force(self, scenario: dict, tick: int) -> tuple[float, float]:
        s = self.sensing
        x, y, vx, vy = s["x"], s["y"], s["vx"], s["vy"]
        fx = fy = 0.0
        for tx, ty in zip(s["target_x"], s["target_y"], strict=True):  # attraction (eq. 9, spring)
            fx += scenario["alpha"] * (tx - x)
            fy += scenario["alpha"] * (ty - y)
        cr = scenario["comm_radius"]
        for nx, ny in self.neighbours.values():  # repulsion (eq. 8): a push, 0 at cr
            d = math.hypot(nx - x, ny - y)
            if 0 < d < cr:
                fx += scenario["beta"] * (d - cr) * (nx - x) / d
                fy += scenario["beta"] * (d - cr) * (ny - y) / d
        if not s["target_ids"]:  # search: full speed along a heading that changes every leg
            leg = int(tick * scenario["dt"] // scenario["search_leg"])
            heading = math.radians((self.robot * 97 + leg * 61) % 360)
            v = scenario["robot_max_speed"]
            fx += (v * math.cos(heading) - vx) / scenario["dt"]
            fy += (v * math.sin(heading) - vy) / scenario["dt"]
        return fx, fy


def coordinate(value: float, mistake: str) -> float:
    """The coordinate to echo: exactly as sensed (the rule), or rounded to 32 bits (a mistake)."""
    return struct.unpack("f", struct.pack("f", value))[0] if mistake == "float32" else value


def main() -> int:
    p = argparse.ArgumentParser(prog="conformance_agent.py")
    p.add_argument("--connect", required=True)
    p.add_argument("--ids", required=True)
    p.add_argument("--run-id", default="default")
    p.add_argument("--node", default=f"conf{os.getpid()}")
    p.add_argument("--user")
    p.add_argument("--join-timeout", type=float, default=30.0)
    p.add_argument("--mistake", choices=MISTAKES, default="none")
    args = p.parse_args()
    ids = parse_ids(args.ids)
    node = args.user or args.node  # under access control the node name is the user name
    root = f"ldrt/{args.run_id}"
    inbox: queue.Queue = queue.Queue()
    session = zenoh.open(session_config(args))
    try:
        return run(session, root, node, ids, args, inbox)
    finally:
        session.close()


def run(session, root: str, node: str, ids: list[int], args, inbox: queue.Queue) -> int:
    down = session.declare_subscriber(f"{root}/node/{node}/down",
                                      lambda sample: inbox.put(("data", sample.payload.to_bytes())))
    watched = []
    if hasattr(session, "liveliness"):  # the Python binding has it from eclipse-zenoh 1.1
        watched.append(session.liveliness().declare_subscriber(
            f"{root}/alive/broker", lambda sample: inbox.put(("broker", str(sample.kind))), history=True))
        watched.append(session.liveliness().declare_token(f"{root}/alive/node/{node}"))
    else:
        say("this zenoh binding has no liveliness: a dead broker goes unnoticed, and the broker "
            "notices a dead agent only by its deadline")
    up = session.declare_publisher(f"{root}/node/{node}/up", congestion_control=zenoh.CongestionControl.BLOCK,
                                   reliability=zenoh.Reliability.RELIABLE)
    try:
        welcome = join(up, inbox, node, ids, args.join_timeout)
        if welcome is None:
            return 1
        return mission(up, inbox, welcome, ids, args.mistake)
    finally:
        try:
            up.put(pack({"type": "leave", "node": node}))
        except zenoh.ZError:
            pass
        for entity in (up, *watched, down):
            entity.undeclare()


def join(up, inbox: queue.Queue, node: str, ids: list[int], timeout: float) -> dict | None:
    """Join every 0.25 s until Welcome or Reject (the first copies may race the broker)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        up.put(pack({"type": "join", "schema": SCHEMA, "node": node, "robots": ids}))
        until = time.monotonic() + 0.25
        while (left := until - time.monotonic()) > 0:
            try:
                kind, payload = inbox.get(timeout=left)
            except queue.Empty:
                break
            if kind != "data":
                continue
            msg = unpack(payload)
            if msg["type"] == "reject":
                say(f"rejected: {msg['reason']}")
                return None
            if msg["type"] == "welcome":
                return msg
    say(f"no answer to Join within {timeout:g} s")
    return None


def mission(up, inbox: queue.Queue, welcome: dict, ids: list[int], mistake: str) -> int:
    scenario = welcome["scenario"]
    wall = welcome["clock"] == "wall"
    decision_delay = scenario["network"]["decision_time"] / welcome["time_scale"]
    robots = {r: Robot(r) for r in ids}
    trial = tick = -1
    while True:
        timers = [r.decide_at for r in robots.values() if r.decide_at is not None]
        wait = None if not timers else max(0.0, min(timers) - time.monotonic())
        try:
            kind, payload = inbox.get(timeout=wait)
        except queue.Empty:  # wall clock: some robot's decision point
            now = time.monotonic()
            due = [r for r in robots.values() if r.decide_at is not None and r.decide_at <= now]
            send_commands(up, due, scenario, trial, tick)
            continue
        if kind == "broker":
            if "DELETE" in payload.upper():
                say("the broker is gone (its liveliness token vanished)")
                return 1
            continue
        msg = unpack(payload)
        t = msg["type"]
        if t == "sensing":  # a new tick; a new trial value means the trial changed, tick from 0
            if mistake == "slow-first-tick" and trial == -1:
                time.sleep(SLOW_FIRST_TICK_S)  # a first tick as slow as a cold start on a loaded host
            trial, tick = msg["trial"], msg["tick"]
            requests = []
            for entry in msg["robots"]:
                robot = robots[entry["robot"]]
                robot.sensing, robot.neighbours = entry, {}
                robot.decide_at = time.monotonic() + decision_delay if wall else None
                bad = mistake == "float32" or (mistake == "bad-entry" and entry["robot"] == ids[0])
                requests.append({"robot": robot.robot, "x": coordinate(entry["x"], "float32" if bad else ""),
                                 "y": coordinate(entry["y"], "float32" if bad else "")})
            up.put(pack({"type": "requests", "trial": trial, "tick": tick, "requests": requests}))
        elif t == "request_delivery" and (msg["trial"], msg["tick"]) == (trial, tick):
            responses = []
            for entry in msg["robots"]:
                robot = robots[entry["robot"]]
                if entry["senders"] or mistake == "empty-responses":  # nothing heard: nothing owed
                    targets = robot.sensing["target_ids"]  # the rule: what it senses, as sent
                    if mistake == "wrong-targets" and robot.robot == ids[0]:
                        targets = targets + [len(targets) + 10_000]  # claims a target it cannot see
                    responses.append({"robot": robot.robot, "x": robot.sensing["x"],
                                      "y": robot.sensing["y"], "vx": robot.sensing["vx"],
                                      "vy": robot.sensing["vy"], "to": entry["senders"],
                                      "targets": targets})
            if responses:
                up.put(pack({"type": "responses", "trial": trial, "tick": tick,
                             "responses": responses}))
        elif t == "response_delivery" and (msg["trial"], msg["tick"]) == (trial, tick):
            heard = []
            for entry in msg["robots"]:
                robot = robots[entry["robot"]]
                for j, x, y, sent in zip(entry["senders"], entry["x"], entry["y"], entry["sent"], strict=True):
                    if sent == tick:  # this tick's report (a memory-less agent uses no older one)
                        robot.neighbours[j] = (x, y)
                heard.append(robot)
            if not wall:  # virtual clock: this is all that arrived in time; decide now
                send_commands(up, heard, scenario, trial, tick)
        elif t == "failed":
            say(f"the broker failed robot(s) {msg['robots']} at trial {msg['trial']} tick "
                f"{msg['tick']}: {msg['reason']} ({msg['detail']})")
            for r in msg["robots"]:
                robots[r].failed = not wall or msg["reason"] == "disconnected"
            if all(r.failed for r in robots.values()):
                return 1
        elif t == "end":
            if msg["reason"] != "done":
                say(f"mission aborted: {msg['reason']}")
            return 0 if msg["reason"] == "done" else 1


def send_commands(up, robots: list[Robot], scenario: dict, trial: int, tick: int) -> None:
    commands = []
    for robot in robots:
        robot.decide_at = None
        if robot.sensing is not None and not robot.failed:
            fx, fy = robot.force(scenario, tick)
            commands.append({"robot": robot.robot, "fx": fx, "fy": fy})
    if commands:
        up.put(pack({"type": "commands", "trial": trial, "tick": tick, "commands": commands}))


if __name__ == "__main__":
    sys.exit(main())
