"""``--scheduler tcp://HOST:PORT`` of every sweep command: run the sweep on a Dask cluster.

Any command that runs sweeps through experiments.runner (``launch.py reproduce``, and any later
one) adds the flag with :func:`add_scheduler_flag` and, before anything runs, asks
:func:`probe_cluster` what the cluster's workers are (exit 2 with one line if the scheduler
cannot be reached or a worker runs other code), then passes ``scheduler=`` to the runner.
docs/cluster.md: running a sweep on a cluster.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass

from cli.parsing import fail


def _scheduler(text: str) -> str:
    from experiments.pools import PoolError, scheduler_address

    try:
        return scheduler_address(text)
    except PoolError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_scheduler_flag(parser: argparse.ArgumentParser) -> None:
    """Give a sweep command ``--scheduler ADDRESS`` (checked as it is parsed: one line, exit 2)."""
    parser.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:PORT",
                        help="send the configurations to the workers of this Dask scheduler (started "
                             "with `dask scheduler` and `dask worker`, from this checkout: "
                             "docs/cluster.md) instead of --jobs local processes; same results, "
                             "files, resume and progress bar")


@dataclass(frozen=True)
class Cluster:
    """The workers a Dask scheduler has now."""

    address: str
    workers: int
    smallest_memory: int  # bytes: the lowest memory limit of a worker (0: none known)
    numba_threads: int  # the most numba threads a worker runs a configuration's trials on


def local_jobs(args: argparse.Namespace, prog: str) -> int | None:
    """The local worker processes of ``--jobs`` (default: the cores); None, with one error line
    on stderr, when ``--jobs`` is given with ``--scheduler`` (the cluster's workers compute)."""
    if args.scheduler is not None and args.jobs is not None:
        sys.stderr.write(f"{prog}: error: --jobs and --scheduler cannot be combined: with --scheduler "
                         "the cluster's workers compute (start more with `dask worker`)\n")
        return None
    return args.jobs or os.cpu_count() or 1


def probe_cluster(address: str, prog: str) -> Cluster:
    """Connect to the scheduler at ``address`` and check its workers; exit 2 with one line if it
    cannot be reached or a worker runs other engine code or libraries."""
    from experiments.pools import DaskCluster, PoolError

    try:
        with DaskCluster(address) as cluster:
            workers = cluster.workers()
    except PoolError as exc:
        fail(f"--scheduler {address}: {exc}", prog)
    limits = [w["memory_limit"] for w in workers.values() if w["memory_limit"]]
    return Cluster(address, len(workers), min(limits, default=0),
                   max((w["numba_threads"] for w in workers.values()), default=1))
