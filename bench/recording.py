"""What ``--record run.mcap`` costs a mission: whole processes timed with and without it.

``python -m bench.recording [--repeats N] [--engine ideal|networked|both] [-- MISSION FLAGS]``
runs ``launch.py MISSION FLAGS --no-progress --no-snapshot --out TMP`` and the same with
``--record TMP/run.mcap``, alternating, ``N`` times each (default 5, after one warm-up run
of each so that compiled code is in the cache), and prints the median wall seconds of each,
their ratio and the load average. The default mission is the README's: 6 robots, 6 targets,
1000 s (1000 ticks recorded). The issue's budget is a ratio of at most 1.3.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LAUNCH = Path(__file__).resolve().parents[1] / "launch.py"
DEFAULT_FLAGS = ["--robots", "6", "--targets", "6"]


def once(engine: str, flags: list[str], record: bool) -> float:
    """Wall seconds of one whole launch.py process."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, str(LAUNCH), "--engine", engine, *flags, "--no-progress",
                "--no-snapshot", "--out", f"{tmp}/out"]
        if record:
            argv += ["--record", f"{tmp}/run.mcap"]
        started = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        took = time.perf_counter() - started
        if record and not Path(f"{tmp}/run.mcap").stat().st_size:
            raise RuntimeError("no recording written")
        return took


def main(argv: list[str] | None = None) -> int:
    """Print the medians and the ratio for each engine asked for."""
    argv = list(sys.argv[1:] if argv is None else argv)
    flags = DEFAULT_FLAGS
    if "--" in argv:
        flags = argv[argv.index("--") + 1:]
        argv = argv[:argv.index("--")]
    p = argparse.ArgumentParser(prog="python -m bench.recording", description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--engine", choices=["ideal", "networked", "both"], default="both")
    args = p.parse_args(argv)
    engines = ["ideal", "networked"] if args.engine == "both" else [args.engine]
    for engine in engines:
        once(engine, flags, False), once(engine, flags, True)  # warm-up: compiled code cached
        plain, recorded = [], []
        for _ in range(args.repeats):
            plain.append(once(engine, flags, False))
            recorded.append(once(engine, flags, True))
        a, b = statistics.median(plain), statistics.median(recorded)
        print(f"{engine:9s} launch.py --engine {engine} {' '.join(flags)}: {a:.2f} s, with --record "
              f"{b:.2f} s, ratio {b / a:.2f} (medians of {args.repeats}; load average "
              f"{os.getloadavg()[0]:.1f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
