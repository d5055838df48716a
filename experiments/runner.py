"""Run sweeps on the ideal engine, resumably, on every core, writing as each result comes.

Each configuration (one strategy at one grid point, all its trials at once) is one unit of
work. As each finishes, its per-trial rows are appended to ``OUT/<set>/trials.csv`` and
``OUT/<set>/summary.json`` is rewritten (atomically) with its mean and 95% CI. A rerun reads
both back and computes only what is missing, so an interrupted run loses at most the
configurations that were in flight. A configuration is identified by a hash of its full
scenario (experiments.sweep.configuration_id): change any value and it is recomputed; the same
configuration in two sets (n = m = 6 is in four of them) is computed once. The summary also
records a hash of the engine's source (engine_fingerprint): results of other code are never
reused. Each configuration's entry also holds a checksum of its rows as written in trials.csv
(and of its tracks file): on load, a configuration whose rows or tracks are missing, cut short
or altered does not match and is recomputed, never used.

Work is spread over ``--jobs`` worker processes started with ``spawn`` (never fork: numba's
thread pool and Zenoh do not survive it), each with cores/jobs numba threads, or, with
``scheduler`` (``--scheduler tcp://HOST:PORT``), over the workers of a Dask cluster
(experiments.pools; docs/cluster.md). Where it runs changes nothing else: the same results bit
for bit, the same files, the same resume and the same progress bar. The report is drawn from
the files afterwards (experiments.report).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.pools import DaskCluster, open_pool
from experiments.provenance import ENGINE_MODULES, engine_fingerprint
from experiments.store import SCHEMA, Finished, SetStore, make_entry, save_tracks, store_copy
from experiments.sweep import Configuration, Sweep
from runtime.local import die_with_parent
from world.config import Scenario

__all__ = ["ENGINE_MODULES", "SCHEMA", "RunStats", "SetStore", "compute", "engine_fingerprint",
           "run_sweeps"]


# ---------------------------------------------------------------- work (runs in workers)

def _init_worker(threads: int) -> None:
    """Give each worker its share of the cores before numba starts its thread pool."""
    # Ctrl-C reaches the whole process group: only the parent acts on it (it stops the
    # workers, keeps what is finished and says how to resume). If the parent dies without
    # that (SIGKILL), Linux ends the worker too, and with it the resource tracker.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    if "numba" not in sys.modules:
        # Only before numba reads its configuration: once it has (unpickling this initializer
        # imports the project, hence numba), a changed NUMBA_NUM_THREADS makes every later
        # compilation in this worker fail ("Cannot set NUMBA_NUM_THREADS ... once the threads
        # have been launched"), i.e. every run on a cold numba cache.
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import numba

    # numba may already be imported (this module's imports reach metrics/), its config read
    # without the variable: read it again before the pool starts, or the first compilation in
    # this worker (a cold cache) fails on the changed value.
    numba.config.reload_config()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def compute(scenario: Scenario, record: bool, estimates: bool = False,
            coverage: bool = True) -> dict[str, Any]:
    """Run every trial of one configuration on the ideal engine (picklable in and out).

    With ``estimates`` the result also holds, per trial, world.engine.ESTIMATE_NAMES and the
    message counters (world.network.COUNTER_NAMES); without ``coverage`` coverage is NaN.
    """
    from world.engine import run_ideal  # here, so importing this module stays light

    start = time.perf_counter()
    result = run_ideal(scenario, record=record, estimates=estimates, coverage=coverage)
    out = {
        "observation": result.observation.tolist(),
        "coverage": result.coverage.tolist(),
        "seconds": time.perf_counter() - start,
        "worker": os.getpid(),
    }
    if estimates:
        out["estimates"] = {**{k: v.tolist() for k, v in result.estimates.items()},
                            **{k: v.astype(float).tolist() for k, v in result.messages.items()}}
    if record:
        out["robot_positions"] = result.robot_positions
        out["target_positions"] = result.target_positions
    return out


def estimated_cost(s: Scenario) -> float:
    """Relative run time: pairwise force terms and the coverage union dominate."""
    return s.trials * s.steps * (20.0 + s.robots * (s.robots + s.targets))


# ---------------------------------------------------------------- the run

@dataclass
class RunStats:
    """What one invocation did."""

    planned: int = 0  # configurations over all sets
    already_done: int = 0  # finished by an earlier run (read back)
    reused: int = 0  # identical configuration computed for another set
    computed: int = 0  # computed now
    compute_seconds: float = 0.0  # sum of worker times
    wall_seconds: float = 0.0


def run_sweeps(sweeps: list[Sweep], out: Path, jobs: int, progress: bool = True,
               verbose: bool = False, log=None, desc: str = "reproduce",
               scheduler: str | None = None) -> RunStats:
    """Compute every configuration of `sweeps` not already in `out`, writing as each finishes.

    ``scheduler``: the address of a Dask scheduler (experiments.pools.scheduler_address) whose
    workers compute instead of ``jobs`` local processes; experiments.pools.PoolError (one line)
    if it cannot be reached or a task fails there.
    """
    from tqdm import tqdm

    log = sys.stdout if log is None else log
    start = time.perf_counter()
    run = f"{os.getpid()}-{time.time_ns()}"
    engine = engine_fingerprint()
    stores = [SetStore(s, out, engine) for s in sweeps]
    for store in stores:
        store.load()
    stats = RunStats(planned=sum(len(s.configurations) for s in sweeps))
    stats.already_done = sum(len(store.done) for store in stores)

    # Finished anywhere -> copy into every set that needs it; unfinished -> one job per id.
    pending: dict[str, list[tuple[SetStore, Configuration]]] = {}
    for store in stores:
        for c in store.sweep.configurations:
            if c.id not in store.done:
                pending.setdefault(c.id, []).append((store, c))
    for config_id in list(pending):
        source = next((s for s in stores if config_id in s.done), None)
        if source is not None:
            for store, c in pending.pop(config_id):
                store_copy(store, c, source.done[config_id], source.sweep.name)
                stats.reused += 1
    for store in stores:
        if store.damaged:
            print(f"{store.folder}: {len(store.damaged)} finished configuration(s) failed their "
                  "checksum (rows or tracks cut short or altered): recomputing them",
                  file=log, flush=True)
    if stats.already_done:
        print(f"resuming: {stats.already_done} of {stats.planned} configurations already done, "
              f"computing {len(pending)}", file=log, flush=True)

    order = sorted(pending, key=lambda i: -estimated_cost(pending[i][0][1].scenario))
    bar = tqdm(total=len(order), unit="config", desc=desc, file=sys.stderr,
               disable=not progress, dynamic_ncols=True)

    def finish(config_id: str, result: dict[str, Any]) -> None:
        targets = pending.pop(config_id)
        first_store, first = targets[0]
        tracks = None
        entry = make_entry(first, result["observation"], result["coverage"], result["seconds"], run,
                           estimates=result.get("estimates"))
        if first.record:
            tracks = first_store.tracks_path(config_id)
            entry["tracks_sha256"] = save_tracks(tracks, result["robot_positions"],
                                                 result["target_positions"])
        done = Finished(result["observation"], result["coverage"], entry, tracks)
        for k, (store, c) in enumerate(targets):
            store_copy(store, c, done, first_store.sweep.name if k else None)
            stats.reused += 1 if k else 0
        stats.computed += 1
        stats.compute_seconds += result["seconds"]
        bar.update(1)
        if verbose:
            point = " ".join(f"{k}={v}" for k, v in first.point.items())
            message = (f"done {first.set_name} {first.strategy} {point} "
                       f"observation {entry['observation']['mean']:.2f} "
                       f"coverage {entry['coverage']['mean']:.2f} ({result['seconds']:.2f} s)")
            bar.write(message, file=log)
            log.flush()

    try:
        if order and scheduler is None:
            # Compile here, announced, before the workers start: each worker would otherwise
            # compile the same code at once, silently, behind a bar at 0 %.
            from experiments.missions import load_ideal_engine

            load_ideal_engine(pending[order[0]][0][1].scenario, log=lambda line: bar.write(line, file=log))
        if order:
            threads = max(1, (os.cpu_count() or 1) // jobs)
            with open_pool(jobs, scheduler, _init_worker, (threads,), _stop_workers) as pool:
                if isinstance(pool, DaskCluster):
                    # through the bar, which is already drawn: a plain print lands on its line
                    bar.write(f"sending {len(order)} configurations to the Dask scheduler at "
                              f"{scheduler} ({len(pool.workers())} workers there now)", file=log)
                    log.flush()
                for config_id in order:
                    c = pending[config_id][0][1]
                    pool.submit(config_id, compute, c.scenario, c.record, c.estimates, c.coverage)
                for config_id, result in pool.completed():
                    finish(config_id, result)
    finally:
        bar.close()
        stats.wall_seconds = time.perf_counter() - start
    return stats


def _stop_workers() -> None:
    """Kill this process's pool workers (its own multiprocessing children, by pid) and reap them."""
    children = multiprocessing.active_children()
    for child in children:
        child.kill()
    for child in children:
        child.join(timeout=5)
