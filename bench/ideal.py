"""Benchmark of the ideal engine: ``python -m bench.ideal``.

Times 100 trials x 1000 steps (coverage every step) for n = m = 6 and n = m = 12 with each
strategy, after one warm-up run that pays numba's compilation (or loads it from the cache),
and prints a Markdown table: best wall time of ``--repeat`` runs and robot-steps per second.
A second table times LDRT with the network study's features (memory with extrapolation, the
soft radio, both) against the same run without them.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba

from world.config import NetworkModel, Scenario
from world.engine import run_ideal

FEATURES = (
    ("memory 0, disc (the default)", {}),
    ("memory 3 + extrapolation, disc", {"memory": 3, "extrapolate": True}),
    ("memory 0, soft radio (w = 3 m)", {"network": NetworkModel(radio="soft")}),
    ("memory 3 + extrapolation, soft radio", {"memory": 3, "extrapolate": True,
                                              "network": NetworkModel(radio="soft")}),
)


def time_ideal(s: Scenario, repeat: int) -> float:
    """Best wall time of ``repeat`` runs of ``s`` (seconds)."""
    return cpu_and_wall(s, repeat)[1]


def cpu_and_wall(s: Scenario, repeat: int) -> tuple[float, float]:
    """Best CPU time (all of this process's threads) and best wall time of ``repeat`` runs of
    ``s`` (seconds). CPU time hardly depends on what else the machine runs; wall time does."""
    cpu = wall = float("inf")
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        run_ideal(s)
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return cpu, wall


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table."""
    p = argparse.ArgumentParser(prog="python -m bench.ideal", description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args(argv)
    start = time.perf_counter()
    run_ideal(Scenario(trials=2, duration=10))
    warm = time.perf_counter() - start
    print(f"python {platform.python_version()}, numba {numba.__version__}, "
          f"{os.cpu_count()} cores, {numba.get_num_threads()} numba threads; "
          f"first call (compile or cache load) {warm:.2f} s")
    print()
    print(f"| n = m | strategy | trials x steps | wall (best of {args.repeat}) | robot-steps/s |")
    print("| --- | --- | --- | --- | --- |")
    for size in (6, 12):
        for strategy in ("ldrt", "apf", "sn"):
            s = Scenario(robots=size, targets=size, strategy=strategy, trials=args.trials,
                         duration=float(args.steps))
            wall = time_ideal(s, args.repeat)
            rate = size * args.trials * args.steps / wall
            print(f"| {size} | {strategy} | {args.trials} x {args.steps} | {wall:.3f} s | {rate / 1e6:.2f} M |")
    print()
    print(f"| n = m | LDRT with | CPU (best of {args.repeat}) | wall (best of {args.repeat}) "
          "| CPU against memory 0 (same radio) | CPU against the default |")
    print("| --- | --- | --- | --- | --- | --- |")
    for size in (6, 12):
        base = Scenario(robots=size, targets=size, trials=args.trials, duration=float(args.steps))
        times = [cpu_and_wall(base.replace(**changes), args.repeat) for _, changes in FEATURES]
        for k, (label, _) in enumerate(FEATURES):
            cpu, wall = times[k]
            same_radio = times[2 if k >= 2 else 0][0]
            print(f"| {size} | {label} | {cpu:.3f} s | {wall:.3f} s | {cpu / same_radio:.2f}x "
                  f"| {cpu / times[0][0]:.2f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
