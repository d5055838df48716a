"""The networked engine on one machine: start a broker and robot agents as OS processes.

``python launch.py --robots 6 --targets 6`` (``--engine networked``, the default) comes here.
:func:`run_networked_mission` starts ``launch.py broker`` (a Zenoh router on a free loopback
port) and ``launch.py agent`` processes (``agents_per_process`` robots each) as fresh
interpreters: never ``fork`` after a Zenoh session is open (docs/zenoh.md), and this process
opens none. The broker reports progress, trial rows and the summary as JSON lines on its
stdout; it writes the run folder itself.

Every child runs in its own session (so a terminal's Ctrl-C reaches only this process) and
dies with its parent (Linux ``PR_SET_PDEATHSIG``). On Ctrl-C, an error, or a child dying, every
child's process group (an agent command and the processes it forked) gets SIGTERM at once,
agents first (they close their Zenoh sessions and exit within ~0.1 s, before any of them can
notice the broker going and say so), then SIGKILL after :data:`TERMINATE_GRACE_S`: none is left
behind, within 2 s.

The scenario and the run's password file reach the broker as anonymous in-memory files
(Linux ``memfd``, inherited as ``/dev/fd/N``): nothing is written to disk, so nothing is left
in the temporary folder even if this process is killed with SIGKILL.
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
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

from runtime.security import PASSWORD_ENV, Credentials, dictionary_text
from world.config import Scenario, scenario_to_dict

LAUNCH = Path(__file__).resolve().parents[1] / "launch.py"
TERMINATE_GRACE_S = 1.0
LISTEN_ATTEMPTS = 3  # a free port may be taken between choosing it and the broker binding it
MAX_AGENT_PROCESSES = 24  # default layout: one robot per process, but no more processes than this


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


class _Children:
    """The processes this mission started; stopped together, by pid, never by name.

    Their stderr comes through this process (``write``, a line at a time), so that once the
    mission is being stopped on purpose (Ctrl-C) what they say about it (the broker gone,
    a robot disconnected) is not shown: the user asked for it, and gets one line.
    """

    def __init__(self, write: Any = None) -> None:
        self.procs: list[tuple[str, asyncio.subprocess.Process]] = []
        self._write = write or (lambda line: print(line, file=sys.stderr, flush=True))
        self._relays: list[asyncio.Task] = []
        self.quiet = False

    async def start(self, name: str, argv: list[str], **kwargs: Any) -> asyncio.subprocess.Process:
        # One BLAS thread: nothing here multiplies matrices, two cores are shared by many
        # processes, and a single-threaded agent process may fork its robots' processes.
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", **kwargs.pop("env", {})}
        proc = await asyncio.create_subprocess_exec(*argv, start_new_session=True, env=env,
                                                    stderr=asyncio.subprocess.PIPE, **kwargs)
        self.procs.append((name, proc))
        self._relays.append(asyncio.ensure_future(self._relay(proc.stderr)))
        return proc

    async def _relay(self, stream: asyncio.StreamReader) -> None:
        while True:
            try:
                line = await stream.readline()
            except ValueError:  # a line longer than the stream's limit: pass on what is there
                line = await stream.read(65536)
            if not line:
                return
            if not self.quiet:
                self._write(line.decode(errors="replace").rstrip("\n"))

    def alive(self) -> list[tuple[str, asyncio.subprocess.Process]]:
        return [(n, p) for n, p in self.procs if p.returncode is None]

    @staticmethod
    def _signal(proc: asyncio.subprocess.Process, signum: int) -> None:
        """``signum`` to the child's process group (it leads its own session: pgid = pid)."""
        try:
            os.killpg(proc.pid, signum)
        except (ProcessLookupError, PermissionError):
            try:
                proc.send_signal(signum)
            except ProcessLookupError:
                pass

    async def stop(self) -> None:
        """SIGTERM every live child's group (agents first), SIGKILL what is left after the
        grace period, reap all, and pass on what they said before exiting (nothing once
        :attr:`quiet`: the user stopped the mission)."""
        for _, proc in sorted(self.alive(), key=lambda item: item[0] == "broker"):
            self._signal(proc, signal.SIGTERM)
        deadline = time.monotonic() + TERMINATE_GRACE_S
        for _, proc in self.procs:
            remaining = deadline - time.monotonic()
            try:
                await asyncio.wait_for(asyncio.shield(proc.wait()), max(remaining, 0.01))
            except TimeoutError:
                self._signal(proc, signal.SIGKILL)
        for _, proc in self.procs:
            await proc.wait()
            self._signal(proc, signal.SIGKILL)  # a forked agent left in the group, if any
        if self._relays:  # each ends at the end of its stream (its processes are gone)
            _, late = await asyncio.wait(self._relays, timeout=TERMINATE_GRACE_S)
            for task in late:
                task.cancel()


class _HandedFiles:
    """Small files handed to a child by descriptor: memfd where Linux has it (never on disk),
    else private temporary files deleted on close."""

    def __init__(self) -> None:
        self._fds: list[int] = []
        self._paths: list[str] = []

    def add(self, name: str, text: str, mode: int = 0o600) -> str:
        """A path the child can open to read ``text`` (pass :attr:`fds` to the child)."""
        data = text.encode()
        if hasattr(os, "memfd_create"):
            fd = os.memfd_create(name, os.MFD_CLOEXEC)
            os.write(fd, data)
            os.lseek(fd, 0, os.SEEK_SET)
            self._fds.append(fd)
            return f"/dev/fd/{fd}"
        fd, path = tempfile.mkstemp(prefix=f"ldrt-{name}-")
        os.chmod(path, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        self._paths.append(path)
        return path

    @property
    def fds(self) -> tuple[int, ...]:
        return tuple(self._fds)

    def close(self) -> None:
        for fd in self._fds:
            os.close(fd)
        for path in self._paths:
            try:
                os.unlink(path)
            except FileNotFoundError:
                pass
        self._fds, self._paths = [], []


async def run_networked_mission(s: Scenario, out_dir: Path, *, clock: str = "virtual",
                                time_scale: float = 1.0, agents_per_process: int | None = None,
                                progress: bool = True, picture: bool = True,
                                host: str = "127.0.0.1", join_timeout: float = 30.0,
                                step_timeout: float = 2.0, record_path: Path | None = None,
                                record_trials: int = 1, command: list[str] | None = None,
                                snapshot_format: str = "png", animation: Path | None = None,
                                animation_ticks: int | None = None, view_port: int | None = None,
                                on_summary: Callable[[dict[str, Any]], Awaitable[None]] | None = None,
                                policy_file: Path | None = None) -> dict[str, Any]:
    """Run the mission with a broker process and agent processes; return the broker's summary.

    The summary (the ideal engine's keys plus message statistics) gains ``startup_s``: wall
    seconds from the start of this call to the first tick (all robots joined).

    Only the agents started here can join: the broker admits one user, ``agents``, with a
    random password made for this run (handed to the agents in their environment, never on
    a command line), and Zenoh's access control keeps everyone else off the run's keys
    (docs/security.md). ``step_timeout`` is the broker's deadline (``--deadline``).
    ``command`` (default ``sys.argv``) is what the run folder records as the user's command.
    ``out_dir`` must be new or empty (the caller checks it).

    ``view_port``: also start ``launch.py view`` on that port (0: any free one) as a read-only
    identity of its own; its URL is printed on stderr and put in the summary as ``view_url``.
    ``on_summary`` is awaited with the summary before the processes are stopped (a caller
    that wants the page to keep showing the end waits there).
    """
    from tqdm import tqdm

    if agents_per_process is None:  # one robot per process, at most MAX_AGENT_PROCESSES of them
        agents_per_process = max(1, -(-s.robots // MAX_AGENT_PROCESSES))
    if agents_per_process < 1:
        raise ValueError(f"agents_per_process must be >= 1, got {agents_per_process}")
    if clock == "wall":
        print(f"networked engine, wall clock (time scale {time_scale:g}): real timers and real "
              "message delays; this run is NOT deterministic", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    run = f"r{secrets.token_hex(4)}"
    children = _Children(write=lambda line: tqdm.write(line, file=sys.stderr))
    handed = _HandedFiles()
    password = secrets.token_urlsafe(24)
    viewer_password = secrets.token_urlsafe(24)
    launched_by = json.dumps({"command": list(sys.argv if command is None else command),
                              "agents_per_process": agents_per_process})
    bar = tqdm(total=s.trials * s.steps, desc=f"{s.strategy} networked", unit="tick",
               file=sys.stderr, disable=not progress, leave=False)
    try:
        scenario_file = handed.add("scenario", json.dumps(scenario_to_dict(s)))
        users_file = handed.add("users", dictionary_text([Credentials("agents", password),
                                                          Credentials("viewer", viewer_password)]))
        for attempt in range(LISTEN_ATTEMPTS):
            endpoint = f"tcp/{host}:{free_port(host)}"
            argv = [sys.executable, str(LAUNCH), "broker", "--config", scenario_file,
                    "--listen", endpoint, "--run-id", run, "--out", str(out_dir), "--overwrite",
                    "--events", "--exit-with-parent", "--no-progress", "--clock", clock,
                    "--time-scale", repr(float(time_scale)), "--join-timeout", repr(join_timeout),
                    "--step-timeout", repr(step_timeout), "--record-trials", str(record_trials),
                    "--users", users_file, "--grant", "agents=*", "--grant", "viewer=view",
                    "--launched-by", launched_by,
                    "--snapshot-format", snapshot_format]
            if not picture:
                argv.append("--no-snapshot")
            if record_path is not None:
                argv += ["--record", str(record_path)]
            if animation is not None:
                argv += ["--animate", str(animation)]
                if animation_ticks is not None:
                    argv += ["--animate-ticks", str(animation_ticks)]
            broker = await children.start("broker", argv, stdout=asyncio.subprocess.PIPE,
                                          pass_fds=handed.fds)
            # Agents start at once (their imports overlap the broker's); their client sessions
            # retry connecting until the router listens.
            first = await broker.stdout.readline()
            event = _parse_event(first)
            if event is not None and event.get("event") == "listening":
                break
            code = await broker.wait()
            if code == 2 or attempt == LISTEN_ATTEMPTS - 1:  # 2: it refused its arguments
                raise NetworkedError(f"the broker could not start listening on {endpoint} "
                                     f"(exit status {code}; its error is above)")
        # One agent command for all robots: it starts up once and forks a process per
        # chunk of agents_per_process robots (before any Zenoh session exists).
        await children.start("agents", [
            sys.executable, str(LAUNCH), "agent", "--connect", endpoint,
            "--ids", f"0-{s.robots - 1}", "--agents-per-process", str(agents_per_process),
            "--run-id", run, "--exit-with-parent", "--join-timeout", repr(join_timeout),
            "--user", "agents", *(["--policy", str(Path(policy_file).resolve())] if policy_file else [])],
            env={**os.environ, PASSWORD_ENV: password})
        view_url = None
        if view_port is not None:
            viewer = await children.start("viewer", [
                sys.executable, str(LAUNCH), "view", "--connect", endpoint, "--run-id", run,
                "--port", str(view_port), "--user", "viewer", "--exit-with-parent"],
                env={**os.environ, PASSWORD_ENV: viewer_password}, stdout=asyncio.subprocess.PIPE)
            line = (await viewer.stdout.readline()).decode(errors="replace").strip()
            if not line.startswith("live view of run"):
                raise NetworkedError(f"the viewer did not start (exit status {await viewer.wait()})")
            view_url = line.rsplit(" ", 1)[-1]
            bar.write(f"live view: {view_url}", file=sys.stderr)
        summary = await _follow(broker, children, bar, t0)
        if view_url is not None:
            summary["view_url"] = view_url
        if on_summary is not None:
            bar.close()
            await on_summary(summary)
        return summary
    except (asyncio.CancelledError, KeyboardInterrupt):
        children.quiet = True  # stopped by the user: the children's last words are noise
        raise
    finally:
        bar.close()
        await children.stop()
        handed.close()


def _parse_event(line: bytes) -> dict[str, Any] | None:
    try:
        event = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    return event if isinstance(event, dict) else None


async def _follow(broker: asyncio.subprocess.Process, children: _Children, bar, t0: float) -> dict[str, Any]:
    """Read the broker's events until its summary; fail fast if any child dies early."""
    summary: dict[str, Any] | None = None
    error: str | None = None
    startup_s: float | None = None
    done_ticks = 0
    agents = [p for name, p in children.procs if name == "agents"]
    watchers = {asyncio.ensure_future(p.wait()): name for name, p in children.procs
                if name == "agents"}
    reader = asyncio.ensure_future(broker.stdout.readline())
    try:
        while True:
            finished, _ = await asyncio.wait([reader, *watchers], return_when=asyncio.FIRST_COMPLETED)
            for task in [t for t in finished if t is not reader]:
                name = watchers.pop(task)
                code = task.result()
                if code != 0 and summary is None:
                    # The broker notices a vanished agent by itself (liveliness) and says why;
                    # give it a moment to do so before reporting this exit status. If it ends
                    # the mission meanwhile, its summary (still to read) says what happened.
                    try:
                        await asyncio.wait_for(asyncio.shield(broker.wait()), 3.0)
                    except TimeoutError:
                        pass
                    if broker.returncode is None:
                        raise NetworkedError(f"{name} exited with status {code}")
            if reader not in finished:
                continue
            line = reader.result()
            if not line:  # the broker's stdout closed: it is exiting
                code = await broker.wait()
                if summary is not None and summary.get("status") == "failed":
                    raise NetworkedError(f"the run failed: {summary['status_reason']} (results in "
                                         f"{summary['out']})")
                if summary is not None and code == 0:
                    break
                if error is not None:  # it said why (--events): that is the mission's error
                    raise NetworkedError(error)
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
            elif kind == "error":
                error = str(event.get("error"))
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


async def run_in_process(s: Scenario, *, robots_per_node: int | None = None, clock: str = "virtual",
                         time_scale: float = 1.0, host: str = "127.0.0.1", run: str | None = None,
                         record_trials: int | None = None, join_timeout: float = 10.0,
                         step_timeout: float = 10.0, recording=None, policy=None):
    """Broker and agent nodes as tasks of this event loop, over real Zenoh sessions.

    The same code paths as the multi-process run (router session, client sessions, the wire,
    the bridge), without process start-up: for tests and for comparing engines in a sweep.
    Returns the Broker (its ``trials`` hold the TrialRecords, all recorded by default).
    ``recording``: a runtime.recording.Recording the broker writes its trial to.
    """
    # Here, not at the top: starting processes (the rest of this module) needs none of these.
    from runtime.agent import AgentNode
    from runtime.broker import Broker
    from runtime.transport import client_config, open_session, router_config

    per = robots_per_node or s.robots
    run = run or f"r{secrets.token_hex(4)}"
    endpoint = f"tcp/{host}:{free_port(host)}"
    router = open_session(router_config([endpoint]))
    clients = []
    try:
        broker = Broker(router, s, run, clock=clock, time_scale=time_scale, join_timeout=join_timeout,
                        step_timeout=step_timeout,
                        record_trials=s.trials if record_trials is None else record_trials,
                        recording=recording)
        nodes = []
        for first in range(0, s.robots, per):
            client = open_session(client_config([endpoint]))
            clients.append(client)
            nodes.append(AgentNode(client, run, list(range(first, min(s.robots, first + per))),
                                   join_timeout=join_timeout, policy=policy))
        async with asyncio.TaskGroup() as group:
            group.create_task(broker.run())
            for node in nodes:
                group.create_task(node.run())
        return broker
    finally:
        for client in clients:
            client.close()
        router.close()
