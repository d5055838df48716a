"""``launch.py broker``: serve one mission to the robot agents that connect.

    python launch.py broker --listen tcp/HOST:7447 [--users FILE --grant NAME=IDS ...] [mission flags]

The mission flags are those of a mission (cli.mission) except the two the broker has no use
for (``--engine``: it is the networked engine; ``--agents-per-process``: the agents' hosts
choose), which it refuses; the broker's own add where to listen, the run id, the deadlines,
recording and security (docs/hosts.md, docs/security.md). Everything is checked before the
router opens, the results folder and the memory the run needs included. Exit status: 0 when
the mission completed (robots may have failed on the way: the summary says which), 1 on a run
error or a failed run (a trial ended with no robot left: one line names the robots and why),
2 on bad flags, 130 when stopped (Ctrl-C, SIGTERM).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import signal
import sys
from typing import Any

from cli.mission import (
    animation_options,
    check_run_memory,
    mission_parser,
    networked_options,
    record_option,
    scenario_from_args,
)
from cli.output import print_summary
from cli.parsing import fail, valid_name
from cli.security import add_broker_flags, broker_settings
from experiments.results import RunFolderError, new_run_dir, prepare_run_dir
from experiments.served_mission import serve_networked_mission
from runtime import wire
from runtime.broker import DEFAULT_DEADLINE_S, BrokerError
from runtime.local import die_with_parent
from runtime.security import SecurityError
from runtime.transport import TransportError, router_config


def broker_parser():
    """The mission flags of launch.py plus the broker's own."""
    p = mission_parser("launch.py broker", broker=True)
    p.description = ("Run the world broker: listen for robot agents (launch.py agent), run the "
                     "mission for them, write the results like a mission does.")
    p.epilog = None
    add = p.add_argument
    add("--listen", action="append", metavar="ENDPOINT",
        help="Zenoh endpoint to listen on (repeatable; default tcp/127.0.0.1:7447)")
    add("--run-id", default="default", help="run id namespacing the key expressions (default 'default')")
    add("--join-timeout", type=float, default=30.0, help="seconds to wait for every robot to join (default 30)")
    add("--deadline", "--step-timeout", dest="step_timeout", type=float, default=DEFAULT_DEADLINE_S,
        metavar="SECONDS",
        help=f"wall seconds a robot may stay silent (virtual clock: per step) before it is marked "
             f"failed and the run goes on without it (default {DEFAULT_DEADLINE_S:g})")
    add("--zenoh-config", help="Zenoh JSON5 config file to start from (TLS, auth, ...)")
    add("--record-trials", type=int, default=1, help="how many trials (from 0) to record (default 1)")
    add_broker_flags(p)
    add("--events", action="store_true", help=argparse.SUPPRESS)  # JSON lines for launch.py
    add("--exit-with-parent", action="store_true", help=argparse.SUPPRESS)
    add("--launched-by", help=argparse.SUPPRESS)  # launch.py's own mission: the user's command (JSON)
    return p


# Mission flags that mean nothing to a broker: refused, not silently ignored.
NOT_FOR_THE_BROKER = {
    "engine": "--engine: the broker is the networked engine (for the ideal engine run launch.py "
              "--engine ideal, without 'broker')",
    "agents_per_process": "--agents-per-process: the agents' hosts choose it (launch.py agent "
                          "--agents-per-process K)",
}


def main(argv: list[str]) -> int:
    """``launch.py broker``: exit 0 when the mission completed, 1 on a run error or a failed
    run, 2 on bad flags."""
    prog = "launch.py broker"
    args = broker_parser().parse_args(argv)
    args.prog = prog
    for name, message in NOT_FOR_THE_BROKER.items():
        if getattr(args, name) is not None:
            fail(message, prog)
    scenario = scenario_from_args(args)
    args.engine = args.agents_per_process = None  # a run folder's config.json may name them: not ours
    clock, time_scale = networked_options(args)
    animation, animation_ticks = animation_options(args)
    record_path = record_option(args, (".mcap", ".npz"))
    if not valid_name(args.run_id):
        fail(f"--run-id must match {wire.NAME_PATTERN}, got {args.run_id!r}", prog)
    for name in ("join_timeout", "step_timeout"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            fail(f"--{name.replace('_', '-')} must be a number of seconds > 0, got {value}", prog)
    if args.record_trials < 0:
        fail(f"--record-trials must be >= 0, got {args.record_trials}", prog)
    try:
        launched_by = json.loads(args.launched_by) if args.launched_by else None
    except ValueError:
        fail("--launched-by must be JSON", prog)
    if args.exit_with_parent:
        die_with_parent()
    listen = args.listen or ["tcp/127.0.0.1:7447"]
    try:
        security, roster = broker_settings(args, listen, args.run_id, scenario.robots)
    except SecurityError as exc:
        fail(str(exc), prog)
    try:  # the endpoints, the Zenoh config file and the security keys, before anything starts
        router_config(listen, extra=security, config_file=args.zenoh_config, flag="--listen")
    except TransportError as exc:
        fail(str(exc), prog)
    recorded = max(args.record_trials, 0 if args.no_snapshot else 1)
    check_run_memory(scenario, "networked", prog, recorded_states=recorded * (scenario.steps + 1), clock=clock,
                     agents=False)  # the agents run on their own hosts
    try:
        out = (prepare_run_dir(args.out, scenario, overwrite=args.overwrite, picture=not args.no_snapshot)
               if args.out is not None else new_run_dir("runs", f"{scenario.strategy}-networked"))
    except RunFolderError as exc:
        fail(str(exc), prog)
    if roster is None:
        print("launch.py broker: warning: no --grant: any session that reaches "
              f"{', '.join(listen)} may act for any robot (docs/security.md)",
              file=sys.stderr, flush=True)

    async def _main() -> dict[str, Any]:
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, asyncio.current_task().cancel)
        return await serve_networked_mission(
            scenario, listen, args.run_id, out, clock=clock, time_scale=time_scale,
            join_timeout=args.join_timeout, step_timeout=args.step_timeout, events=args.events,
            progress=not args.no_progress, picture=not args.no_snapshot, record_path=record_path,
            record_trials=args.record_trials, zenoh_config=args.zenoh_config,
            security=security, roster=roster, launched_by=launched_by,
            snapshot_format=args.snapshot_format, animation=animation, animation_ticks=animation_ticks)

    try:
        summary = asyncio.run(_main())
    except (BrokerError, TransportError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        return 1
    except OSError as exc:  # the results folder failed under the run (disk full, removed)
        message = f"cannot write the results to {out}: {exc.strerror or exc}"
        if args.events:  # launch.py's mission says it, once
            print(json.dumps({"event": "error", "error": message}), flush=True)
        else:
            print(f"{prog}: error: {message}", file=sys.stderr, flush=True)
        return 1
    except (KeyboardInterrupt, asyncio.CancelledError):
        if not args.events:  # under launch.py, its own line says it
            print(f"{prog}: stopped; what was done is in {out} (summary.json: interrupted)",
                  file=sys.stderr, flush=True)
        return 130
    if not args.events:
        print_summary(summary, as_json=args.json, animation=animation)
    if summary["status"] == "failed":
        if not args.events:  # with --events the supervising launch.py says it
            print(f"launch.py broker: error: the run failed: {summary['status_reason']} (results in "
                  f"{summary['out']})", file=sys.stderr, flush=True)
        return 1
    return 0
