"""Loading the compiled functions before a process joins a mission, and saying so when slow.

numba compiles a function on its first call, or loads its machine code from the cache
(metrics/numba_cache.py) if an earlier run with the same sources left it there. Loading
takes ~0.5 s; compiling, the first time after an install or an edit of a compiled source,
takes seconds (the agent's control law) to tens of seconds (the broker's world model on two
busy cores). Both the broker and the agents do it before the first tick, never in it.

They also settle the heap before the first tick (:func:`steady_heap`): a tick allocates
thousands of short-lived messages and lists, and Python's cyclic garbage collector, run every
700 allocations by default, would walk every long-lived object (imports, compiled code) again
and again: at n = 1,000 that was a third of the broker's tick.
"""

from __future__ import annotations

import gc
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any


def cached(functions: Iterable[Any]) -> bool | None:
    """True if numba's cache holds machine code for every one of ``functions`` (compiled
    dispatchers), False if one is missing, None if that cannot be told."""
    try:
        return all(os.path.exists(f._cache._cache_file._index_path) for f in functions)
    except AttributeError:  # not a caching dispatcher, or numba's internals moved
        return None


PROGRESS_EVERY_S = 10.0  # while compiling, a line this often: the count of functions so far


class _Compiles:
    """Counts numba's finished compilations (of any thread) while registered."""

    def __init__(self) -> None:
        from numba.core import event

        self.count = 0
        outer = self

        class Listener(event.Listener):
            def on_start(self, ev) -> None:
                pass

            def on_end(self, ev) -> None:
                outer.count += 1

        self._event, self._listener = event, Listener()

    def __enter__(self) -> _Compiles:
        self._event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc) -> None:
        self._event.unregister("numba:compile", self._listener)


def _functions(count: int) -> str:
    return f"{count} function{'' if count == 1 else 's'}"


def warm_up_telling(warm_up: Callable[[], None], functions: Iterable[Any], what: str,
                    log: Callable[[str], None], every: float = PROGRESS_EVERY_S) -> float:
    """Run ``warm_up``; when the cache lacks ``functions`` say first that ``what`` is being
    compiled once, then every ``every`` seconds how far it got, and afterwards how long it
    took. Returns the wall seconds it took."""
    cold = cached(functions) is False
    started = time.perf_counter()
    if not cold:
        warm_up()
        return time.perf_counter() - started
    log(f"compiling {what} once (the first run after an install or an edit of its "
        "sources; later runs load it from the cache)")
    done = threading.Event()
    with _Compiles() as compiles:
        def progress() -> None:
            while not done.wait(every):
                log(f"still compiling {what}: {_functions(compiles.count)} in "
                    f"{time.perf_counter() - started:.0f} s")

        ticker = threading.Thread(target=progress, name="compile-progress", daemon=True)
        ticker.start()
        try:
            warm_up()
        finally:
            done.set()
            ticker.join()
    took = time.perf_counter() - started
    log(f"compiled {what} in {took:.1f} s ({_functions(compiles.count)})")
    return took


YOUNG_THRESHOLD = 20_000  # allocations between collections of the youngest generation
_steady = {"depth": 0, "before": (700, 10, 10)}  # nested missions in one process (tests, one
# process carrying the broker and its agents) settle the heap once and restore it last


@contextmanager
def steady_heap(young: int = YOUNG_THRESHOLD) -> Iterator[None]:
    """While a mission runs: what exists now is frozen (never scanned by the cyclic collector)
    and the youngest generation is collected every ``young`` allocations, not 700. The
    messages of a tick hold no reference cycles: reference counting frees them as before.
    Restored when the last mission of the process ends."""
    if _steady["depth"] == 0:
        gc.freeze()  # no collection first: that would cost the first tick ~0.3 s for little
        _steady["before"] = gc.get_threshold()
        gc.set_threshold(young, *_steady["before"][1:])
    _steady["depth"] += 1
    try:
        yield
    finally:
        _steady["depth"] -= 1
        if _steady["depth"] == 0:
            gc.set_threshold(*_steady["before"])
            gc.unfreeze()
