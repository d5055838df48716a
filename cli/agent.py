"""``launch.py agent``: robot agents that join a broker, one process or several.

    python launch.py agent --connect tcp/HOST:7447 --ids 0-2 [--agents-per-process K]

Parses the flags, checks every file and key before connecting, loads (or compiles, the first
time) the control law, and only then joins: the first tick costs what any tick costs. It drives
the robots with runtime.agent.AgentNode: in this process, or in one forked child per chunk of
ids (forked from a warm parent that has no Zenoh session and no other thread; fresh
interpreters otherwise). A command says each outcome once, however many processes it runs:
the children report their last word to the parent, which merges the same outcome of several
children into one line (their robots together). Exit status: 0 after End("done"), 1 on a run
error (rejected, the broker gone, the link lost, all of its robots failed, the mission aborted),
2 on bad flags, 130 / 143 when stopped by Ctrl-C / SIGTERM (within a second, at any moment:
cli.stopping). On success it says so in one line (robots, ticks, commands sent).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import select
import signal
import subprocess
import sys
import threading
from typing import Any

import zenoh

import cli.single_thread  # noqa: F401  (before numpy loads: no OpenBLAS thread, so forking is safe)
from cli import stopping
from cli.parsing import OneLineParser, add_version, parse_ids, valid_name
from cli.security import add_agent_flags, agent_settings
from cli.stopping import GRACE_S, Stopper, run_stopped
from runtime import wire
from runtime.agent import AgentError, AgentNode, warm_up
from runtime.broker.records import id_ranges
from runtime.local import die_with_parent
from runtime.robot import warm_up_policy
from runtime.security import SecurityError, explain_connect_failure
from runtime.transport import TransportError, client_config, endpoint_listens, open_session
from runtime.warmup import warm_up_telling
from swarm.control import control_force
from swarm.policy import PolicyError, load_policy

PREFIX = "launch.py agent: "


def parser() -> argparse.ArgumentParser:
    """The flags of ``launch.py agent``."""
    p = OneLineParser(prog="launch.py agent",
                      description="Run robot agents that join a broker and take everything else from it.")
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                   help="broker endpoint, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--ids", required=True, help="robot ids to drive, e.g. 0-2,5")
    p.add_argument("--run-id", default="default", help="run id of the broker (default 'default')")
    p.add_argument("--node", help="name of this agent node (default: generated)")
    p.add_argument("--join-timeout", type=float, default=30.0, help="seconds to wait for the broker")
    p.add_argument("--connect-timeout", type=float,
                   help="seconds to keep trying to reach the endpoint (default: the join timeout)")
    p.add_argument("--link-grace", type=float, default=3.0,
                   help="seconds the link to the broker may stay down before the agent gives up (default 3)")
    p.add_argument("--zenoh-config", help="Zenoh JSON5 config file to start from (TLS, auth, ...)")
    p.add_argument("--agents-per-process", type=int, default=0, metavar="K",
                   help="split the ids into processes of K robots each (default: all in this one); "
                        "the processes are forked after start-up, before any Zenoh session opens")
    p.add_argument("--policy", metavar="FILE",
                   help="drive the robots with a learned policy (.npz, docs/rl.md) instead of the strategy")
    add_agent_flags(p)
    p.add_argument("--exit-with-parent", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--status-fd", type=int, help=argparse.SUPPRESS)  # report to a parent command
    add_version(p)
    return p


def main(argv: list[str]) -> int:
    """``launch.py agent``: exit 0 after End("done"), 1 on a run error, 2 on bad flags,
    130 / 143 when stopped."""
    args = parser().parse_args(argv)
    # A supervised process (launch.py's own agents, a command's children) stops quietly:
    # its parent says what happened.
    stopper = stopping.stopper("launch.py agent")
    stopper.quiet = args.exit_with_parent or args.status_fd is not None
    try:
        ids = parse_ids(args.ids)
    except ValueError as exc:
        print(f"launch.py agent: error: {exc}", file=sys.stderr)
        return 2
    if args.node is not None and not valid_name(args.node):
        print(f"launch.py agent: error: --node must match {wire.NAME_PATTERN}, got {args.node!r}",
              file=sys.stderr)
        return 2
    if not valid_name(args.run_id):
        print(f"launch.py agent: error: --run-id must match {wire.NAME_PATTERN}, got {args.run_id!r}",
              file=sys.stderr)
        return 2
    if args.agents_per_process < 0:
        print(f"launch.py agent: error: --agents-per-process must be >= 1, got {args.agents_per_process}",
              file=sys.stderr)
        return 2
    args.policy_data = None
    if args.policy is not None:
        try:
            args.policy_data = load_policy(args.policy)
        except PolicyError as exc:
            print(f"launch.py agent: error: --policy: {exc}", file=sys.stderr)
            return 2
    if args.exit_with_parent:
        die_with_parent()
    per = args.agents_per_process or len(ids)
    chunks = [ids[k:k + per] for k in range(0, len(ids), per)]
    try:
        args.security = agent_settings(args)
        client_config(args.connect, extra=args.security[0], config_file=args.zenoh_config,
                      flag="--connect")
    except (SecurityError, TransportError) as exc:  # bad files or keys: before connecting
        print(f"launch.py agent: error: {exc}", file=sys.stderr)
        return 2
    if args.status_fd is None:  # a spawned child of a command: its parent warmed up
        warm_up_telling(warm_up, (control_force,), "the control law",
                        lambda line: print(PREFIX + line, file=sys.stderr, flush=True))
        if args.policy_data is not None:
            warm_up_policy(args.policy_data)
    if len(chunks) == 1:
        if args.node is None and args.user is not None:
            args.node = args.user  # the node name an access-control grant names
        return _run(args, ids, _reporter(args.status_fd, hide_done=args.exit_with_parent), stopper)
    return _run_forked(args, chunks, stopper)


def _run(args: argparse.Namespace, ids: list[int], report, stopper: Stopper) -> int:
    """The robots ``ids`` in this process; the exit status."""
    return run_stopped(_agent_main(args, ids, report, stopper), stopper)


# Outcomes the broker decided: launch.py's own agents leave them to the mission's lines.
SAID_BY_THE_MISSION = ("done", "aborted")


def _reporter(fd: int | None, hide_done: bool = False):
    """How this process tells its last word: on stderr, or as a JSON line to its parent.
    ``hide_done``: the broker's outcomes (done, aborted) go unsaid (launch.py's own agents:
    the mission prints the summary, or the broker's reason)."""
    if fd is None:
        def say(report: dict[str, Any]) -> None:
            if not (hide_done and report["group"] in SAID_BY_THE_MISSION):
                print(PREFIX + _text(report), file=sys.stderr, flush=True)
        return say

    def report(record: dict[str, Any]) -> None:
        os.write(fd, (json.dumps(record) + "\n").encode())
    return report


def _text(report: dict[str, Any]) -> str:
    robots = report["robots"]
    values = report.get("values", {})
    return report["template"] if robots is None else report["template"].format(robots=id_ranges(robots), **values)


def _threads() -> int:
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return -1


def _run_forked(args: argparse.Namespace, chunks: list[list[int]], stopper: Stopper) -> int:
    """One warm parent, one forked child per chunk of ids; return the worst exit status.

    Forking is safe here because this process has no Zenoh session and no other thread
    (checked; OpenBLAS is kept single-threaded by OPENBLAS_NUM_THREADS=1): each child opens
    its own session after the fork. The children share the parent's imported and compiled
    code, which is what makes start-up fast. If the check fails, the chunks are started as
    fresh interpreters instead.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    read_end, write_end = os.pipe()
    if _threads() != 1:
        return _run_spawned(args, chunks, read_end, write_end, stopper)
    children: list[int] = []
    for chunk in chunks:
        pid = os.fork()
        if pid == 0:  # child
            code = 1
            try:
                os.close(read_end)
                stopper.quiet = True  # the parent says it once
                die_with_parent()
                code = _run(args, chunk, _reporter(write_end), stopper)
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        children.append(pid)
    os.close(write_end)
    return _supervise(children, read_end, stopper)


def _run_spawned(args: argparse.Namespace, chunks: list[list[int]], read_end: int,
                 write_end: int, stopper: Stopper) -> int:
    base = [sys.executable, sys.argv[0], "agent", "--run-id", args.run_id,
            "--join-timeout", repr(args.join_timeout), "--link-grace", repr(args.link_grace),
            "--exit-with-parent", "--status-fd", str(write_end)]
    for endpoint in args.connect:
        base += ["--connect", endpoint]
    if args.connect_timeout is not None:
        base += ["--connect-timeout", repr(args.connect_timeout)]
    if args.zenoh_config:
        base += ["--zenoh-config", args.zenoh_config]
    for flag in ("tls_ca", "tls_cert", "tls_key", "user", "password_file", "policy"):
        if getattr(args, flag) is not None:
            base += ["--" + flag.replace("_", "-"), getattr(args, flag)]
    procs = [subprocess.Popen(base + ["--ids", ",".join(map(str, chunk))], pass_fds=(write_end,))
             for chunk in chunks]
    os.close(write_end)
    return _supervise([p.pid for p in procs], read_end, stopper)


def _supervise(children: list[int], reports: int, stopper: Stopper) -> int:
    """Wait for the children, saying their outcomes once each (merged); pass SIGTERM/SIGINT
    on to them (by pid), say it in one line, and if they have not exited after the grace
    period, SIGKILL them and exit."""
    def send(signum: int) -> None:
        for pid in children:
            try:
                os.kill(pid, signum)
            except ProcessLookupError:
                pass

    def last_resort() -> None:
        send(signal.SIGKILL)
        stopper.exit_now()

    def forward(signum: int, _frame: Any) -> None:
        send(signal.SIGTERM)
        if stopper.signum is None:
            stopper.signum = signum
            stopper.say()
            timer = threading.Timer(2 * GRACE_S, last_resort)  # the children take GRACE_S
            timer.daemon = True
            timer.start()

    signal.signal(signal.SIGTERM, forward)
    signal.signal(signal.SIGINT, forward)
    if stopper.signum is not None:  # a signal came while the children were being started
        send(signal.SIGTERM)
    _say_merged(reports, hide_done=stopper.quiet)
    worst = 0
    for pid in children:
        while True:
            try:
                _, status = os.waitpid(pid, 0)
                break
            except InterruptedError:
                continue
        code = os.waitstatus_to_exitcode(status)
        code = 128 - code if code < 0 else code  # killed by signal N -> 128 + N
        worst = max(worst, code)
    if stopper.signum is not None:
        stopper.exit_now()  # the children are gone; an interpreter's teardown takes a second
    return worst


MERGE_WINDOW_S = 0.2  # children's outcomes that come this close together are said as one line


def _say_merged(fd: int, hide_done: bool = False) -> None:
    """Read the children's reports until every child closed the pipe; print each outcome
    once, the robots of the children that reported it merged."""
    groups: dict[str, dict[str, Any]] = {}
    buffer = b""
    with os.fdopen(fd, "rb", buffering=0) as pipe:
        while True:
            ready, _, _ = select.select([pipe], [], [], MERGE_WINDOW_S)
            if not ready:
                _print_groups(groups, hide_done)
                continue
            chunk = pipe.read(65536)
            if not chunk:
                break
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                report = json.loads(line)
                group = groups.setdefault(report["group"], report)
                if group is not report and report["robots"] is not None:
                    group["robots"] = sorted(set(group["robots"]) | set(report["robots"]))
                    if "values" in group:  # "done": commands add up, ticks are the most any sent
                        group["values"]["commands"] += report["values"]["commands"]
                        group["values"]["ticks"] = max(group["values"]["ticks"], report["values"]["ticks"])
    _print_groups(groups, hide_done)


def _print_groups(groups: dict[str, dict[str, Any]], hide_done: bool = False) -> None:
    for report in groups.values():
        if not (hide_done and report["group"] in SAID_BY_THE_MISSION):
            print(PREFIX + _text(report), file=sys.stderr, flush=True)
    groups.clear()


def _error(template: str, robots: list[int] | None = None, group: str | None = None) -> dict:
    return {"template": "error: " + template, "robots": robots, "group": group or template}


async def _agent_main(args: argparse.Namespace, ids: list[int], report, stopper: Stopper) -> int:
    stopper.attach(asyncio.get_running_loop(), asyncio.current_task())
    try:
        connect_timeout = args.join_timeout if args.connect_timeout is None else args.connect_timeout
        extra, tls, credentials = args.security
        config = client_config(args.connect, timeout_ms=int(connect_timeout * 1000),
                               extra=extra, config_file=args.zenoh_config)
        session = await asyncio.to_thread(open_session, config)
    except (TransportError, zenoh.ZError) as exc:
        # Zenoh says only "timeout" for every refusal: probe the endpoint to say why.
        reasons = [explain_connect_failure(e, tls=tls, credentials=credentials)
                   for e in args.connect]
        report(_error(f"{'; '.join(reasons)} ({exc})"))
        return 1
    except asyncio.CancelledError:
        return stopper.code
    try:
        node = AgentNode(session, args.run_id, ids, node=args.node, join_timeout=args.join_timeout,
                         link_grace=args.link_grace,
                         probe=lambda: _listens(args.connect), policy=args.policy_data)
        reason = await node.run()
    except AgentError as exc:
        report(_error(exc.template, exc.robots, exc.group))
        return 1
    except asyncio.CancelledError:
        return stopper.code
    finally:
        session.close()
    if reason != "done":
        text = f"mission aborted by the broker: {reason}"
        report({"template": text, "robots": None, "group": "aborted", "aborted": text})
        return 1
    report({"template": "done: robot(s) {robots} ran to the end, {ticks} tick(s), {commands} command(s) sent",
            "robots": node.robots, "group": "done",
            "values": {"ticks": node.ticks_run, "commands": node.commands_sent}})
    return 0


def _listens(endpoints: list[str]) -> bool | None:
    """False when every endpoint refuses connections (the broker's process is gone)."""
    answers = [endpoint_listens(e) for e in endpoints]
    return False if all(a is False for a in answers) else (True if any(answers) else None)
