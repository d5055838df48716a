"""Start ``launch.py broker`` and ``launch.py agent`` as real processes, here or on lab hosts.

Split-role, fault and hostile-input tests drive the same command lines a user types. The
broker runs with ``--events`` (JSON lines on stdout: listening, started, progress, trial,
summary), so a test waits on events ("the mission reached tick 10") instead of sleeping.
Every process is started through :class:`Missions`, which kills what is still running, by
pid, when the test ends (a lab host's processes are also killed by the lab itself).
"""

from __future__ import annotations

import json
import os
import queue
import shlex
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = str(ROOT / "launch.py")
CONFORMANCE = str(Path(__file__).with_name("conformance_agent.py"))
# The agent the conformance tests run, if not the built-in one: a command line (split as a
# shell would), given --connect ENDPOINT --ids IDS [--run-id R] [--user NAME] after it.
CONFORMANCE_ENV = "LDRT_CONFORMANCE_AGENT"
QUIET = {**os.environ, "RUST_LOG": "off", "PYTHONUNBUFFERED": "1"}


class Process:
    """A started broker or agent: its Popen, and its stdout/stderr lines as they come."""

    def __init__(self, name: str, popen: subprocess.Popen):
        self.name = name
        self.popen = popen
        self.pid = popen.pid
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self._events: queue.Queue[dict | None] = queue.Queue()
        self.events: list[dict] = []
        threading.Thread(target=self._pump, args=(popen.stdout, self.stdout, True),
                         daemon=True).start()
        threading.Thread(target=self._pump, args=(popen.stderr, self.stderr, False),
                         daemon=True).start()

    def _pump(self, stream, lines: list[str], events: bool) -> None:
        for line in stream:
            lines.append(line.rstrip("\n"))
            if events:
                try:
                    event = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(event, dict):
                    self._events.put(event)
        if events:
            self._events.put(None)

    def wait_event(self, predicate, timeout: float) -> dict:
        """The first event (JSON line) satisfying ``predicate``, waiting up to ``timeout`` s."""
        for event in self.events:
            if predicate(event):
                return event
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                event = self._events.get(timeout=left)
            except queue.Empty:
                break
            if event is None:
                self.popen.wait(timeout=10)
                raise AssertionError(f"{self.name} exited ({self.popen.returncode}) before the "
                                     f"event; stderr: {self.stderr[-5:]}")
            self.events.append(event)
            if predicate(event):
                return event
        raise AssertionError(f"{self.name}: no such event within {timeout} s; "
                             f"last events {self.events[-3:]}, stderr {self.stderr[-5:]}")

    def wait_line(self, prefix: str, timeout: float) -> str:
        """The first stdout line starting with ``prefix`` (for commands that print no events)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.stdout):
                if line.startswith(prefix):
                    return line
            if self.popen.poll() is not None:
                break
            time.sleep(0.02)
        raise AssertionError(f"{self.name}: no line starting {prefix!r} within {timeout} s; "
                             f"stdout {self.stdout[-3:]}, stderr {self.stderr[-5:]}")

    def wait_tick(self, tick: int, timeout: float = 60.0) -> dict:
        """Wait until the broker reports progress at or past ``tick``."""
        return self.wait_event(lambda e: e.get("event") == "progress" and e["tick"] >= tick,
                               timeout)

    def summary(self, timeout: float = 120.0) -> dict:
        """The broker's summary event."""
        return self.wait_event(lambda e: e.get("event") == "summary", timeout)["summary"]

    def wait(self, timeout: float) -> int:
        """Exit status (waits up to ``timeout`` s; AssertionError naming the process if not)."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{self.name} still running after {timeout} s; "
                                 f"stderr: {self.stderr[-5:]}") from None


class Missions:
    """Factory for broker and agent processes; :meth:`close` kills the survivors."""

    def __init__(self) -> None:
        self.processes: list[Process] = []

    def _start(self, name: str, argv: list[str], host=None, env=None, program: str = LAUNCH,
               python: bool = True) -> Process:
        full = [sys.executable, program, *argv] if python else [program, *argv]
        kwargs = dict(stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                      text=True, env={**QUIET, **(env or {})}, cwd=str(ROOT))
        popen = host.popen(full, **kwargs) if host is not None else subprocess.Popen(full, **kwargs)
        process = Process(name, popen)
        self.processes.append(process)
        return process

    def broker(self, endpoint: str, mission: list[str], out: Path, *extra: str,
               host=None) -> Process:
        """``launch.py broker --listen ENDPOINT MISSION --out OUT --record OUT.npz --events``."""
        argv = ["broker", "--listen", endpoint, *mission, "--out", str(out),
                "--record", str(out) + ".npz", "--events", "--no-progress", "--no-snapshot",
                *extra]
        return self._start("broker", argv, host)

    def agent(self, endpoint: str, ids: str, *extra: str, host=None, env=None) -> Process:
        """``launch.py agent --connect ENDPOINT --ids IDS`` (``env``: extra variables)."""
        return self._start(f"agent {ids}", ["agent", "--connect", endpoint, "--ids", ids, *extra],
                           host, env)

    def viewer(self, endpoint: str, *extra: str, env=None) -> Process:
        """``launch.py view --connect ENDPOINT --port 0`` (its URL: ``wait_line("live view")``)."""
        return self._start("viewer", ["view", "--connect", endpoint, "--port", "0", *extra], None, env)

    def plain_broker(self, endpoint: str, mission: list[str], out: Path, *extra: str,
                     snapshot: bool = False) -> Process:
        """``launch.py broker`` as a person runs it: no --events, its own lines on stderr
        (``snapshot``: and its snapshot, the broker's default)."""
        argv = ["broker", "--listen", endpoint, *mission, "--out", str(out), "--no-progress",
                *([] if snapshot else ["--no-snapshot"]), *extra]
        return self._start("broker", argv)

    def conformance(self, endpoint: str, ids: str, *extra: str, env=None) -> Process:
        """The agent written from docs/protocol.md alone (tests/runtime/conformance_agent.py),
        or the command in $LDRT_CONFORMANCE_AGENT (docs/protocol.md, "Writing an agent in
        another language"); a ``--mistake`` is always the built-in agent's (only it breaks
        rules on purpose)."""
        argv = ["--connect", endpoint, "--ids", ids, *extra]
        command = os.environ.get(CONFORMANCE_ENV, "").strip()
        if command and "--mistake" not in extra:
            program, *rest = shlex.split(command)
            return self._start(f"agent under test {ids}", [*rest, *argv], env=env, program=program,
                               python=False)
        return self._start(f"conformance agent {ids}", argv, env=env, program=CONFORMANCE)

    def close(self) -> None:
        """Kill (by pid) whatever is still running and reap it."""
        for process in self.processes:
            if process.popen.poll() is None:
                process.popen.kill()
        for process in self.processes:
            try:
                process.popen.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass


@pytest.fixture
def missions():
    """A :class:`Missions` whose processes are killed at the end of the test."""
    factory = Missions()
    yield factory
    factory.close()


def load_record(path: Path) -> dict[str, np.ndarray]:
    """The arrays a broker saved with ``--record``."""
    with np.load(path) as data:
        return {name: data[name] for name in data.files}


def assert_same_run(left: Path, right: Path) -> None:
    """Two recorded runs have bit-identical trajectories, series and delivery counters."""
    a, b = load_record(left), load_record(right)
    assert sorted(a) == sorted(b)
    for name in a:
        if name == "stat_names":
            continue
        if name.endswith("_counters"):
            # What the network model decides must match; wire totals and garbage counts may
            # differ (a run under attack drops more).
            names = list(a["stat_names"])
            keep = [k for k, n in enumerate(names) if not n.startswith("wire_") and n != "invalid"]
            assert np.array_equal(a[name][keep], b[name][keep]), name
        else:
            assert np.array_equal(a[name], b[name]), name
