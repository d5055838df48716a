"""A real Dask cluster on loopback for the tests: ``dask scheduler`` and ``dask worker`` processes,
started with Dask's own commands from this checkout's environment, as a user would start them
(docs/cluster.md), and stopped by their PIDs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DASK = str(Path(sys.executable).with_name("dask"))


class DaskLab:
    """A scheduler and named workers (``--no-nanny``: a worker's PID is the process that computes)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.scheduler: subprocess.Popen | None = None
        self.address = ""
        self.workers: dict[str, subprocess.Popen] = {}

    def start_scheduler(self) -> str:
        log = open(self.folder / "scheduler.log", "w")
        self.scheduler = subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
            stdout=log, stderr=subprocess.PIPE, text=True, cwd=self.folder)
        # The scheduler logs its address once it listens: wait for that line (or its death).
        for line in self.scheduler.stderr:
            log.write(line)
            if "Scheduler at:" in line:
                self.address = line.split("Scheduler at:", 1)[1].strip()
                break
        else:
            raise RuntimeError(f"dask scheduler exited ({self.scheduler.wait()}) without an address")
        # Keep draining its log so it never blocks on a full pipe.
        threading.Thread(target=lambda: [log.write(x) for x in self.scheduler.stderr], daemon=True).start()
        return self.address

    def start_worker(self, name: str) -> None:
        env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        log = open(self.folder / f"{name}.log", "w")
        self.workers[name] = subprocess.Popen(
            [DASK, "worker", self.address, "--name", name, "--nthreads", "1", "--no-nanny",
             "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", "60"],
            stdout=log, stderr=subprocess.STDOUT, env=env, cwd=ROOT)

    def client(self):
        """A client of the lab's scheduler (close it)."""
        from distributed import Client

        return Client(self.address, timeout=30, set_as_default=False)

    def kill_worker(self, name: str) -> None:
        """SIGKILL one worker: it dies mid-task, as a lost host would."""
        process = self.workers[name]
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=30)

    def stop(self) -> None:
        for process in [*self.workers.values(), self.scheduler]:
            if process is not None and process.poll() is None:
                process.terminate()
        for process in [*self.workers.values(), self.scheduler]:
            if process is None:
                continue
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=10)


@contextmanager
def dask_lab(folder: Path, workers: int = 2):
    """A running scheduler with ``workers`` workers w0, w1, ... registered; stopped on exit."""
    lab = DaskLab(folder)
    try:
        lab.start_scheduler()
        for k in range(workers):
            lab.start_worker(f"w{k}")
        with lab.client() as client:
            client.wait_for_workers(workers, timeout=120)
        yield lab
    finally:
        lab.stop()
