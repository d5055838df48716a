"""Benchmark of the networked engine: ticks and messages per second, start-up, where time goes.

    python -m bench.networked                       # n = 6, 12, 24 (1 robot/process), 100 (25/process)
    python -m bench.networked --robots 6 --ticks 1000 --profile
    python -m bench.networked --robots 1000 --per-process 125 --density 12 --ticks 200 --profile

For each swarm size it measures, with m = n targets and the default scenario otherwise:

1. **mission**: ``launch.py``'s own path (runtime.local.run_networked_mission: a broker
   process and agent processes over Zenoh on loopback, virtual clock): time to first tick
   from the call (start-up: interpreters, imports, compiled-code loading, join), ticks per
   second after it, Zenoh samples per second through the broker, and link messages per second
   (requests and responses between pairs of robots in range, as the network model counts them);
2. **split**: the same mission with the broker in this process, timing how long it waits for
   the agents versus how long it works per tick, and the CPU used during the mission by the
   broker process and (on average) by each agent process (/proc, all threads);
3. **floor**: Zenoh alone with the same process layout: a router and one echo client per agent
   process, three lock-step round trips per tick with payloads of the same size, no
   simulation at all: the best a three-round-trip tick can do here.

``--profile`` adds a cProfile of the broker (split run) and prints its top functions.
Figures go to stdout as a Markdown table (BENCHMARKS.md, section "Networked engine").
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import io
import os
import platform
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from world.config import Scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]


def _layout(n: int, per_process: int | None) -> int:
    return per_process if per_process else (1 if n <= 24 else 25)


def bench_mission(s: Scenario, per: int) -> dict:
    from runtime.local import run_networked_mission

    with tempfile.TemporaryDirectory(prefix="ldrt-bench-") as out:
        summary = asyncio.run(run_networked_mission(s, Path(out), agents_per_process=per,
                                                    progress=False, picture=False))
    t = summary["timing"]
    m = summary["messages"]
    link = m["requests_in_range"] + m["responses_sent"]
    return {"startup_s": t["startup_s"], "ticks_per_s": t["ticks_per_s"], "mission_s": t["mission_s"],
            "wire_per_s": t["wire_messages_per_s"], "link_per_s": link / t["mission_s"]}


async def _split(s: Scenario, per: int, profile: bool) -> dict:
    from runtime import broker as B
    from runtime.local import free_port
    from runtime.transport import Inbox, open_session, router_config

    B.warm_up(s)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    agents = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "agent", "--connect", endpoint,
                               "--ids", f"0-{s.robots - 1}", "--agents-per-process", str(per),
                               "--run-id", "bench"], env=env)
    waited = [0.0]
    original = Inbox.get

    async def timed_get(self):
        t0 = time.perf_counter()
        try:
            return await original(self)
        finally:
            waited[0] += time.perf_counter() - t0

    profiler = cProfile.Profile() if profile else None
    cpu: dict[str, float] = {}
    try:
        Inbox.get = timed_get
        broker = B.Broker(router, s, "bench", record_trials=0)

        def on_event(name, data):
            if name == "started":
                waited[0] = 0.0
                cpu["broker0"], cpu["agents0"], cpu["wall0"] = (time.process_time(),
                                                                _tree_cpu(agents.pid), time.perf_counter())
                if profiler:
                    profiler.enable()
            elif name == "tick" and data[1] == data[2]:  # last tick: agents still alive
                cpu["broker1"], cpu["agents1"], cpu["wall1"] = (time.process_time(),
                                                                _tree_cpu(agents.pid), time.perf_counter())

        broker.on_event = on_event
        records = await broker.run()
        if profiler:
            profiler.disable()
    finally:
        Inbox.get = original
        router.close()
        agents.wait(timeout=30)
    total = records[0].wall_seconds
    wall = cpu["wall1"] - cpu["wall0"]
    processes = -(-s.robots // per)
    result = {"busy_ms": (total - waited[0]) / s.steps * 1e3, "wait_ms": waited[0] / s.steps * 1e3,
              "broker_cpu": 100 * (cpu["broker1"] - cpu["broker0"]) / wall,
              "agent_cpu": 100 * (cpu["agents1"] - cpu["agents0"]) / wall / processes}
    if profiler:
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(14)
        result["profile"] = text.getvalue()
    return result


def _tree_cpu(pid: int) -> float:
    """CPU seconds (user + system, all threads) of ``pid`` and its live descendants (/proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    stats: dict[int, tuple[int, float]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = open(f"/proc/{entry}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            stats[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    total, todo = 0.0, [pid]
    while todo:
        current = todo.pop()
        total += stats.get(current, (0, 0.0))[1]
        todo.extend(child for child, (parent, _) in stats.items() if parent == current)
    return total


def bench_split(s: Scenario, per: int, profile: bool = False) -> dict:
    return asyncio.run(_split(s, per, profile))


# --- the floor: Zenoh lock-step with nothing else -------------------------------------------


async def _echo(endpoint: str, node: str) -> None:
    from runtime.transport import DATA, Inbox, Subscriptions, client_config, declare_reliable_publisher, open_session

    session = open_session(client_config([endpoint]))
    inbox = Inbox(asyncio.get_running_loop())
    subs = Subscriptions(session, inbox)
    publisher = declare_reliable_publisher(session, f"floor/{node}/up")
    try:
        subs.subscribe(f"floor/{node}/down")
        while True:
            publisher.put(b"hello")  # until the first message: the router may not know us yet
            try:
                async with asyncio.timeout(0.1):
                    kind, _, payload = await inbox.get()
                    break
            except TimeoutError:
                continue
        while payload != b"quit":
            publisher.put(payload)
            kind, _, payload = await inbox.get()
            while kind != DATA:
                kind, _, payload = await inbox.get()
    finally:
        subs.close()
        publisher.undeclare()
        session.close()


async def _floor(nodes: int, robots_per_node: int, ticks: int) -> float:
    import msgspec

    from runtime.local import free_port
    from runtime.transport import Inbox, Subscriptions, declare_reliable_publisher, open_session, router_config

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    inbox = Inbox(asyncio.get_running_loop())
    subs = Subscriptions(router, inbox)
    procs = []
    try:
        subs.subscribe("floor/*/up")
        publishers = [declare_reliable_publisher(router, f"floor/n{k}/down") for k in range(nodes)]
        procs = [subprocess.Popen([sys.executable, "-m", "bench.networked", "--echo", endpoint, f"n{k}"],
                                  cwd=ROOT) for k in range(nodes)]
        seen: set[str] = set()
        async with asyncio.timeout(60):
            while len(seen) < nodes:
                _, key, _ = await inbox.get()
                seen.add(key)
        payload = msgspec.msgpack.encode([[k, 1.0, 2.0, 3.0, [1, 2], [4.0, 5.0], [6.0, 7.0]]
                                          for k in range(robots_per_node)])  # a sensing-sized batch
        start = time.perf_counter()
        for _ in range(ticks * 3):
            for publisher in publishers:
                publisher.put(payload)
            for _ in range(nodes):
                await inbox.get()
        elapsed = time.perf_counter() - start
        for publisher in publishers:
            publisher.put(b"quit")
        return ticks / elapsed
    finally:
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        subs.close()
        router.close()


def bench_floor(n: int, per: int, ticks: int) -> float:
    nodes = -(-n // per)
    return asyncio.run(_floor(nodes, per, ticks))


_COLD_START = """
import time
t0 = time.perf_counter()
import runtime.agent
t1 = time.perf_counter()
runtime.agent.warm_up()
t2 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f}")
"""


def agent_cold_start() -> tuple[float, float]:
    """(import seconds, first compiled calls seconds) of an agent in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", _COLD_START], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "1"}, check=True)
    first, second = out.stdout.split()
    return float(first), float(second)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a Markdown table."""
    p = argparse.ArgumentParser(prog="python -m bench.networked", description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=int, nargs="+", default=[6, 12, 24, 100])
    p.add_argument("--ticks", type=int, default=1000, help="ticks per mission (default 1000; 300 for n > 24)")
    p.add_argument("--per-process", type=int, help="robots per agent process (default 1, 25 for n > 24)")
    p.add_argument("--density", type=float,
                   help="robots per 100 x 100 m, the arena growing with n (default: the 100 m arena)")
    p.add_argument("--profile", action="store_true", help="print the broker's profile (split run)")
    p.add_argument("--skip", choices=["split", "floor"], action="append", default=[])
    p.add_argument("--echo", nargs=2, metavar=("ENDPOINT", "NODE"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.echo:
        asyncio.run(_echo(*args.echo))
        return 0
    load = os.getloadavg()
    imports, first_calls = agent_cold_start()
    print(f"python {platform.python_version()}, {os.cpu_count()} cores, load average "
          f"{load[0]:.2f} at start; virtual clock, m = n targets, loopback")
    print(f"agent cold start in a fresh interpreter: imports {imports:.2f} s, first calls of the "
          f"compiled control law (numba cache load) {first_calls:.2f} s")
    print()
    print("| n | robots/process | processes | ticks | start-up (s) | ticks/s | Zenoh samples/s | "
          "link messages/s | broker busy / waiting (ms per tick) | CPU % broker / per agent process "
          "| Zenoh floor (ticks/s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    profiles = []
    for n in args.robots:
        per = _layout(n, args.per_process)
        ticks = args.ticks if n <= 24 or args.ticks != 1000 else 300
        s = (Scenario(robots=n, targets=n, duration=float(ticks)) if args.density is None else
             scenario_from_dict({"robots": n, "targets": n, "density": args.density, "duration": float(ticks)}))
        mission = bench_mission(s, per)
        split = bench_split(s, per, args.profile) if "split" not in args.skip else None
        floor = bench_floor(n, per, ticks) if "floor" not in args.skip else None
        processes = 1 + -(-n // per) + (1 if -(-n // per) > 1 else 0)
        print(f"| {n} | {per} | {processes} | {ticks} | {mission['startup_s']:.2f} | "
              f"{mission['ticks_per_s']:.0f} | {mission['wire_per_s']:,.0f} | {mission['link_per_s']:,.0f} | "
              + (f"{split['busy_ms']:.2f} / {split['wait_ms']:.2f} | "
                 f"{split['broker_cpu']:.0f} / {split['agent_cpu']:.0f}" if split else "- | -") + " | "
              + (f"{floor:.0f}" if floor else "-") + " |", flush=True)
        if split and "profile" in split:
            profiles.append((n, split["profile"]))
    load = os.getloadavg()
    print(f"\nload average {load[0]:.2f} at the end")
    for n, text in profiles:
        print(f"\n### broker profile, n = {n} (cProfile, top functions by own time)\n\n```\n{text.strip()}\n```")
    return 0


if __name__ == "__main__":
    sys.exit(main())
