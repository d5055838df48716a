"""The networked engine on one machine: start a broker and robot agents as OS processes.

``python launch.py --robots 6 --targets 6`` (``--engine networked``, the default) comes here.
:func:`run_networked_mission` starts ``launch.py broker`` (a Zenoh router on a free loopback
port) and ``launch.py agent`` processes (``agents_per_process`` robots each) as fresh
interpreters: never ``fork`` after a Zenoh session is open (ZENOH-NOTES.md), and this process
opens none. The broker reports progress, trial rows and the summary as JSON lines on its
stdout; it writes the run folder itself.

Every child runs in its own session (so a terminal's Ctrl-C reaches only this process) and
dies with its parent (Linux ``PR_SET_PDEATHSIG``). On Ctrl-C, an error, or a child dying, every
child still alive gets SIGTERM (they close their Zenoh sessions and exit within ~0.1 s), then
SIGKILL after :data:`TERMINATE_GRACE_S`: none is left behind, within 2 s.
"""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import signal
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from world.config import Scenario, scenario_to_dict

LAUNCH = Path(__file__).resolve().parents[1] / "launch.py"
TERMINATE_GRACE_S = 1.0
LISTEN_ATTEMPTS = 3  # a free port may be taken between choosing it and the broker binding it


class NetworkedError(RuntimeError):
    """The networked mission failed (a process died, nothing listened, a timeout)."""


def die_with_parent() -> None:
    """Ask Linux to SIGTERM this process when its parent dies (no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the parent died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port on ``host`` that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


def id_chunks(robots: int, per_process: int) -> list[str]:
    """--ids arguments: robots 0..n-1 in chunks of ``per_process`` ("0-2", "3-5", ...)."""
    chunks = []
    for first in range(0, robots, per_process):
        last = min(robots, first + per_process) - 1
        chunks.append(f"{first}-{last}" if last > first else f"{first}")
    return chunks


class _Children:
    """The processes this mission started; stopped together, by pid, never by name."""

    def __init__(self) -> None:
        self.procs: list[tuple[str, asyncio.subprocess.Process]] = []

    async def start(self, name: str, argv: list[str], **kwargs: Any) -> asyncio.subprocess.Process:
        proc = await asyncio.create_subprocess_exec(*argv, start_new_session=True, **kwargs)
        self.procs.append((name, proc))
        return proc

    def alive(self) -> list[tuple[str, asyncio.subprocess.Process]]:
        return [(n, p) for n, p in self.procs if p.returncode is None]

    async def stop(self) -> None:
        """SIGTERM every live child, SIGKILL what is left after the grace period, reap all."""
        for _, proc in self.alive():
            try:
                proc.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + TERMINATE_GRACE_S
        for _, proc in self.procs:
            remaining = deadline - time.monotonic()
            try:
                await asyncio.wait_for(asyncio.shield(proc.wait()), max(remaining, 0.01))
            except TimeoutError:
                try:
                    proc.kill()
                except ProcessLookupError:
                    pass
        for _, proc in self.procs:
            await proc.wait()


async def run_networked_mission(s: Scenario, out_dir: Path, *, clock: str = "virtual",
                                time_scale: float = 1.0, agents_per_process: int = 1,
                                progress: bool = True, picture: bool = True,
                                host: str = "127.0.0.1", join_timeout: float = 30.0,
                                step_timeout: float = 10.0, record_path: Path | None = None,
                                record_trials: int = 1) -> dict[str, Any]:
    """Run the mission with a broker process and agent processes; return the broker's summary.

    The summary (the ideal engine's keys plus message statistics) gains ``startup_s``: wall
    seconds from the start of this call to the first tick (all robots joined).
    """
    from tqdm import tqdm

    if agents_per_process < 1:
        raise ValueError(f"agents_per_process must be >= 1, got {agents_per_process}")
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    run = f"r{secrets.token_hex(4)}"
    children = _Children()
    with tempfile.NamedTemporaryFile("w", suffix=".json", prefix="ldrt-scenario-", delete=False) as f:
        json.dump(scenario_to_dict(s), f)
        scenario_file = f.name
    bar = tqdm(total=s.trials * s.steps, desc=f"{s.strategy} networked", unit="tick",
               file=sys.stderr, disable=not progress, leave=False)
    try:
        for attempt in range(LISTEN_ATTEMPTS):
            endpoint = f"tcp/{host}:{free_port(host)}"
            argv = [sys.executable, str(LAUNCH), "broker", "--config", scenario_file,
                    "--listen", endpoint, "--run-id", run, "--out", str(out_dir), "--events",
                    "--exit-with-parent", "--no-progress", "--clock", clock,
                    "--time-scale", repr(float(time_scale)), "--join-timeout", repr(join_timeout),
                    "--step-timeout", repr(step_timeout), "--record-trials", str(record_trials)]
            if not picture:
                argv.append("--no-snapshot")
            if record_path is not None:
                argv += ["--record", str(record_path)]
            broker = await children.start("broker", argv, stdout=asyncio.subprocess.PIPE)
            # Agents start at once (their imports overlap the broker's); their client sessions
            # retry connecting until the router listens.
            first = await broker.stdout.readline()
            event = _parse_event(first)
            if event is not None and event.get("event") == "listening":
                break
            await broker.wait()
            if attempt == LISTEN_ATTEMPTS - 1:
                raise NetworkedError(f"the broker could not listen on {endpoint} "
                                     f"(exit status {broker.returncode})")
        for ids in id_chunks(s.robots, agents_per_process):
            await children.start(f"agent {ids}", [
                sys.executable, str(LAUNCH), "agent", "--connect", endpoint, "--ids", ids,
                "--run-id", run, "--exit-with-parent", "--join-timeout", repr(join_timeout)])
        summary = await _follow(broker, children, bar, t0)
        return summary
    finally:
        bar.close()
        await children.stop()
        os.unlink(scenario_file)


def _parse_event(line: bytes) -> dict[str, Any] | None:
    try:
        event = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    return event if isinstance(event, dict) else None


async def _follow(broker: asyncio.subprocess.Process, children: _Children, bar, t0: float) -> dict[str, Any]:
    """Read the broker's events until its summary; fail fast if any child dies early."""
    summary: dict[str, Any] | None = None
    startup_s: float | None = None
    done_ticks = 0
    agents = [p for name, p in children.procs if name.startswith("agent")]
    watchers = {asyncio.ensure_future(p.wait()): name for name, p in children.procs
                if name.startswith("agent")}
    reader = asyncio.ensure_future(broker.stdout.readline())
    try:
        while True:
            finished, _ = await asyncio.wait([reader, *watchers], return_when=asyncio.FIRST_COMPLETED)
            for task in [t for t in finished if t is not reader]:
                name = watchers.pop(task)
                code = task.result()
                if code != 0 and summary is None:
                    # The broker notices a vanished agent by itself (liveliness) and says why;
                    # give it a moment to do so before reporting this exit status.
                    try:
                        await asyncio.wait_for(asyncio.shield(broker.wait()), 3.0)
                    except TimeoutError:
                        pass
                    raise NetworkedError(f"{name} exited with status {code}"
                                         + ("" if broker.returncode is None else
                                            f"; broker exited with status {broker.returncode}"))
            if reader not in finished:
                continue
            line = reader.result()
            if not line:  # the broker's stdout closed: it is exiting
                code = await broker.wait()
                if summary is not None and code == 0:
                    break
                raise NetworkedError(f"the broker exited with status {code} (see its error above)")
            event = _parse_event(line) or {}
            kind = event.get("event")
            if kind == "started":
                startup_s = time.perf_counter() - t0
            elif kind == "progress":
                tick = int(event["trial"]) * int(event["steps"]) + int(event["tick"])
                bar.update(tick - done_ticks)
                done_ticks = tick
            elif kind == "summary":
                summary = event["summary"]
            reader = asyncio.ensure_future(broker.stdout.readline())
        # Agents exit on End; wait for them briefly (stop() kills stragglers).
        try:
            await asyncio.wait_for(asyncio.gather(*(p.wait() for p in agents)), 2.0)
        except TimeoutError:
            pass
    finally:
        for task in [reader, *watchers]:
            task.cancel()
    summary.setdefault("timing", {})["startup_s"] = startup_s
    return summary
