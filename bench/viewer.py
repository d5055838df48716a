"""What a watching viewer costs the mission: ``python -m bench.viewer``.

Runs the same local networked mission (virtual clock, n = m = 6, 1000 ticks by default) with
and without ``--view`` (a ``launch.py view`` process subscribed to the state stream), in turns
A B A B ..., and prints each run's ticks per second and the medians. The broker builds and
sends at most 20 states a second and only while someone watches, so the difference should be
within the run-to-run noise.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import tempfile
from pathlib import Path

from runtime.local import run_networked_mission
from world.config import Scenario


def ticks_per_s(s: Scenario, view: bool) -> float:
    """Ticks per second of one local networked mission, with a viewer watching or not."""
    with tempfile.TemporaryDirectory(prefix="ldrt-bench-view-") as out:
        summary = asyncio.run(run_networked_mission(s, Path(out), progress=False, picture=False,
                                                    view_port=0 if view else None))
    return summary["timing"]["ticks_per_s"]


def main(argv: list[str] | None = None) -> int:
    """Print the comparison."""
    p = argparse.ArgumentParser(prog="python -m bench.viewer", description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int, default=6)
    p.add_argument("--ticks", type=int, default=1000)
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    s = Scenario(robots=args.robots, targets=args.robots, duration=float(args.ticks))
    rates: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(args.repeat):
        for view in (False, True):
            rates[view].append(ticks_per_s(s, view))
    for view in (False, True):
        print(f"{'with a viewer   ' if view else 'without a viewer'}: "
              + ", ".join(f"{r:.0f}" for r in rates[view])
              + f" ticks/s (median {statistics.median(rates[view]):.0f})")
    ratio = statistics.median(rates[True]) / statistics.median(rates[False])
    print(f"n = {args.robots}, {args.ticks} ticks, virtual clock: with / without = {ratio:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
