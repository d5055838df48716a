"""``launch.py warm``: compile (or load) every engine's code once, so no later command waits.

numba compiles on first use and caches the machine code (metrics/numba_cache.py), so the
first run after an install or an edit of a compiled source pays a compile. This command pays
it up front, each part announced with its progress and its time: the ideal engine (missions,
``reproduce``, ``study``), the broker's world model and the agents' control law (the networked
engine). A second ``warm`` only loads the cache and says so.
"""

from __future__ import annotations

import sys
import time

USAGE = ("usage: launch.py warm\n\nCompile the ideal engine, the broker's world model and the agents' "
         "control law once (the first run after an install or an edit of a compiled source would "
         "otherwise compile them), or load them from numba's cache if that was done.")


def say(line: str) -> None:
    print(f"launch.py warm: {line}", file=sys.stderr, flush=True)


def main(argv: list[str]) -> int:
    """Compile or load everything; 0, or 2 on unknown arguments."""
    if argv and argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    if argv:
        print(f"launch.py warm: error: unrecognized arguments: {' '.join(argv)}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    from experiments.missions import load_ideal_engine
    from runtime.agent import warm_up as agent_warm_up
    from runtime.broker.delivery import request_lists
    from runtime.broker.delivery import warm_up as broker_warm_up
    from runtime.warmup import warm_up_telling
    from swarm.control import control_force
    from world.config import Scenario

    s = Scenario()
    load_ideal_engine(s, log=say)
    warm_up_telling(lambda: broker_warm_up(s), (request_lists,), "the broker's world model", say)
    warm_up_telling(agent_warm_up, (control_force,), "the agents' control law", say)
    say(f"every engine's compiled code is ready ({time.perf_counter() - started:.1f} s)")
    return 0
