"""Where a sweep's configurations run: this process, local worker processes, or a Dask cluster.

The runner (experiments.runner) hands every configuration to a *pool* and writes each result
as the pool yields it; the pool decides only where the work runs, never what it computes. One
small interface, three pools:

- :class:`InProcess` (``--jobs 1``): one configuration after the other in this process;
- :class:`LocalProcesses` (``--jobs N``): N spawned worker processes on this machine;
- :class:`DaskCluster` (``--scheduler tcp://HOST:PORT``): the workers of a Dask distributed
  cluster that the user started with Dask's own commands (``dask scheduler``,
  ``dask worker``; docs/cluster.md). Each task checks, on its worker, that the worker runs
  this checkout's engine code and the same Python, numpy and numba, so numbers of other code
  are never mixed in; a worker that dies mid-task has its task rerun elsewhere by the
  scheduler, and the runner records each configuration once.

A pool is a context manager: ``submit(key, fn, *args)`` queues a call, ``completed()``
yields ``(key, result)`` as each call finishes, and leaving the ``with`` block by an exception
(Ctrl-C, a failed task) stops what is in flight.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import platform
import re
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Protocol

from experiments.provenance import engine_fingerprint, library_versions

CONNECT_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(\d{1,5})$")


class PoolError(RuntimeError):
    """Work could not be run where it was sent; the message is one line for the user."""


class Pool(Protocol):
    """Runs calls somewhere and yields their results as they finish."""

    def submit(self, key: str, fn: Callable[..., Any], *args: Any) -> None: ...

    def completed(self) -> Iterator[tuple[str, Any]]: ...


# ---------------------------------------------------------------- this machine

class InProcess:
    """Each call in this process, in submission order, when its result is asked for."""

    def __init__(self) -> None:
        self._queue: list[tuple[str, Callable[..., Any], tuple]] = []

    def __enter__(self) -> InProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self._queue.clear()

    def submit(self, key: str, fn: Callable[..., Any], *args: Any) -> None:
        self._queue.append((key, fn, args))

    def completed(self) -> Iterator[tuple[str, Any]]:
        while self._queue:
            key, fn, args = self._queue.pop(0)
            yield key, fn(*args)


class LocalProcesses:
    """``jobs`` worker processes started with ``spawn`` (numba's threads and Zenoh do not
    survive a fork), each set up by ``initializer(*initargs)``; ``stop`` kills them when the
    run is interrupted, instead of waiting for their configurations to finish."""

    def __init__(self, jobs: int, initializer: Callable[..., None], initargs: tuple,
                 stop: Callable[[], None]) -> None:
        self._executor = ProcessPoolExecutor(max_workers=jobs,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=initializer, initargs=initargs)
        self._stop = stop
        self._futures: dict[Any, str] = {}

    def __enter__(self) -> LocalProcesses:
        return self

    def __exit__(self, kind: type | None, *exc: object) -> None:
        if kind is not None:
            for future in self._futures:
                future.cancel()
            # Let the executor drop the cancelled work before its workers are killed: Python
            # 3.11's executor sets BrokenProcessPool on every pending item, and one already
            # cancelled raises InvalidStateError on its thread (a traceback before our line).
            self._executor.shutdown(wait=False, cancel_futures=True)
            time.sleep(0.05)
            self._stop()
        self._executor.shutdown(wait=True, cancel_futures=True)

    def submit(self, key: str, fn: Callable[..., Any], *args: Any) -> None:
        self._futures[self._executor.submit(fn, *args)] = key

    def completed(self) -> Iterator[tuple[str, Any]]:
        remaining = set(self._futures)
        while remaining:
            finished, remaining = wait(remaining, return_when=FIRST_COMPLETED)
            for future in finished:
                yield self._futures[future], future.result()


# ---------------------------------------------------------------- a Dask cluster

def scheduler_address(text: str) -> str:
    """The address of a Dask scheduler as ``dask scheduler`` prints it; PoolError otherwise."""
    match = _ADDRESS.match(text.strip())
    if not match or not 1 <= int(match.group(3)) <= 65535:
        raise PoolError(f"must be tcp://HOST:PORT (or tls://HOST:PORT), the address `dask scheduler` "
                        f"prints (port 8786 by default), got {text!r}")
    return text.strip()


def worker_identity() -> dict[str, Any]:
    """What decides a worker's numbers: the engine code, Python, numpy and numba (and, for the
    record, its CPU and numba's thread count)."""
    import numba

    versions = library_versions()
    return {"engine": engine_fingerprint(),
            "versions": {k: versions.get(k) for k in ("python", "numpy", "numba")},
            "cpu": platform.machine(), "numba_threads": numba.get_num_threads()}


class WrongWorker(RuntimeError):
    """A worker runs other engine code or other libraries than the client."""


_COMPUTE = threading.Lock()


@functools.cache
def _this_worker() -> dict[str, Any]:
    identity = worker_identity()
    return {"engine": identity["engine"], "versions": identity["versions"]}


def run_checked(expected: dict[str, Any], fn: Callable[..., Any], *args: Any) -> Any:
    """On a Dask worker: ``fn(*args)`` if this worker's engine and libraries are ``expected``.

    One call at a time per worker process, whatever its ``--nthreads``: the compiled engine
    spreads the trials of a configuration over numba's own threads, and numba's default
    threading layer must not be entered by two threads at once.
    """
    mine = _this_worker()
    if mine != expected:
        raise WrongWorker(f"a worker on {platform.node()} runs engine {mine['engine']} with "
                          f"{_versions(mine['versions'])}, the client engine {expected['engine']} "
                          f"with {_versions(expected['versions'])}: start every worker from the same "
                          f"checkout and environment as launch.py")
    with _COMPUTE:
        return fn(*args)


def _versions(v: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v.get(k)}" for k in ("python", "numpy", "numba"))


def _distributed():
    try:
        import distributed
    except ImportError:
        raise PoolError("--scheduler needs Dask's distributed package: pip install -e '.[cluster]'") from None
    return distributed


class DaskCluster:
    """The workers of a running Dask scheduler at ``address``."""

    def __init__(self, address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
        distributed = _distributed()
        self.address = address
        # The client's own log would print tracebacks when the scheduler goes away; what
        # happened is said in one line by completed() instead.
        self._quiet = _Quiet("distributed")
        try:
            self._client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            self._quiet.restore()
            raise PoolError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s "
                            f"({_one_line(exc)}); start it with `dask scheduler` and give the "
                            f"address it prints") from None
        self._expected = _this_worker()
        self._futures: dict[Any, str] = {}
        self._tag = uuid.uuid4().hex[:12]  # task keys unique to this run (the dashboard shows them)

    def __enter__(self) -> DaskCluster:
        return self

    def __exit__(self, kind: type | None, *exc: object) -> None:
        try:
            if kind is not None and self._futures:
                self._client.cancel(list(self._futures), force=True)
        finally:
            try:
                self._client.close(timeout=CONNECT_TIMEOUT_S)
            finally:
                self._quiet.restore()

    def workers(self) -> dict[str, dict[str, Any]]:
        """Address -> identity (worker_identity) and memory limit of each worker there now.

        PoolError (one line) if one of them runs other engine code or libraries.
        """
        try:
            identities = self._client.run(worker_identity)
        except Exception as exc:  # e.g. a worker without this project installed
            raise PoolError(f"a Dask worker at {self.address} cannot run this project's code "
                            f"({type(exc).__name__}: {_one_line(exc)}): start every worker from "
                            f"this checkout's environment") from None
        info = self._client.scheduler_info(n_workers=-1)["workers"]
        for address, identity in identities.items():
            mine = {"engine": identity["engine"], "versions": identity["versions"]}
            if mine != self._expected:
                raise PoolError(f"the Dask worker {address} runs engine {mine['engine']} with "
                                f"{_versions(mine['versions'])}, this checkout engine "
                                f"{self._expected['engine']} with {_versions(self._expected['versions'])}: "
                                f"start every worker from the same checkout and environment")
            identity["memory_limit"] = info.get(address, {}).get("memory_limit") or 0
        return identities

    def submit(self, key: str, fn: Callable[..., Any], *args: Any) -> None:
        # pure=False: a configuration is computed once per submission, never taken from a
        # result the scheduler still holds for another client.
        future = self._client.submit(run_checked, self._expected, fn, *args, pure=False,
                                     key=f"ldrt-{key}-{self._tag}")
        self._futures[future] = key

    def completed(self) -> Iterator[tuple[str, Any]]:
        distributed = _distributed()
        yielded = 0
        for future in distributed.as_completed(list(self._futures), loop=self._client.loop):
            key = self._futures[future]
            try:
                result = future.result()
            except WrongWorker as exc:
                raise PoolError(str(exc)) from None
            except distributed.client.FutureCancelledError as exc:
                unfinished = len(self._futures) - yielded
                if exc.reason == "scheduler-connection-lost" or self._client.status in ("closing", "closed"):
                    raise PoolError(f"lost the Dask scheduler at {self.address} (it stopped or "
                                    f"cannot be reached) with {unfinished} configurations "
                                    f"unfinished") from None
                raise PoolError(f"the Dask scheduler at {self.address} cancelled configuration "
                                f"{key} ({exc.reason})") from None
            except Exception as exc:  # a worker-side failure: say which configuration, in one line
                raise PoolError(f"configuration {key} failed on the cluster: {type(exc).__name__}: "
                                f"{_one_line(exc)}") from None
            yielded += 1
            yield key, result


class _Quiet:
    """The logger ``name`` and every logger below it, silenced until restore()."""

    def __init__(self, name: str) -> None:
        names = [n for n in logging.root.manager.loggerDict if n == name or n.startswith(name + ".")]
        self._loggers = [logging.getLogger(n) for n in {name, *names}]
        self._levels = [logger.level for logger in self._loggers]
        for logger in self._loggers:
            logger.setLevel(logging.CRITICAL + 1)

    def restore(self) -> None:
        for logger, level in zip(self._loggers, self._levels, strict=True):
            logger.setLevel(level)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def open_pool(jobs: int, scheduler: str | None, initializer: Callable[..., None], initargs: tuple,
              stop: Callable[[], None]) -> InProcess | LocalProcesses | DaskCluster:
    """The pool for ``--scheduler`` (a Dask cluster) or ``--jobs`` (local processes; 1: here)."""
    if scheduler is not None:
        return DaskCluster(scheduler)
    if jobs == 1:
        return InProcess()
    return LocalProcesses(jobs, initializer, initargs, stop)
