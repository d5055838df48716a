"""``launch.py view``: a web page showing a running mission live, fed by the broker's state stream.

    python launch.py view --connect tcp/HOST:7447 [--run-id R] [--port 8000]
    python launch.py view --connect tcp/HOST:7447 --user viewer --password-file FILE   # under --grant viewer=view

Prints the page's URL on its first line, then serves until Ctrl-C (or, with
``--exit-after-end``, shortly after the mission ends or its broker is gone). It says on
stderr, one line each, when the mission ends and when the broker goes before it did. Exit
status: 0, 1 if it cannot reach the broker's router (or, with ``--exit-after-end``, the broker
went before the mission ended), 2 on bad flags, 130 / 143 when stopped by Ctrl-C / SIGTERM
(within a second, at any moment: cli.stopping).
"""

from __future__ import annotations

import argparse
import asyncio
import sys

from cli import stopping
from cli.parsing import OneLineParser, valid_name
from cli.security import add_agent_flags, agent_settings
from cli.stopping import Stopper, run_stopped
from runtime import wire
from runtime.local import die_with_parent
from runtime.security import SecurityError, explain_connect_failure
from runtime.transport import TransportError, client_config, open_session
from runtime.viewer.feed import StateFeed
from runtime.viewer.server import start_server

LINGER_AFTER_END_S = 1.0  # with --exit-after-end: time for the pages to get the last state


def parser() -> argparse.ArgumentParser:
    """The flags of ``launch.py view``."""
    p = OneLineParser(prog="launch.py view",
                      description="Serve a web page that shows a running mission live (robots, links, "
                                  "observation and coverage curves, message statistics, failures).")
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                   help="the broker's endpoint, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--run-id", default="default", help="run id of the broker (default 'default')")
    p.add_argument("--host", default="127.0.0.1", help="address the page is served on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port of the page (default 8000; 0: any free port)")
    p.add_argument("--connect-timeout", type=float, default=30.0,
                   help="seconds to keep trying to reach the endpoint (default 30)")
    p.add_argument("--zenoh-config", help="Zenoh JSON5 config file to start from (TLS, auth, ...)")
    p.add_argument("--exit-after-end", action="store_true",
                   help="stop once the mission has ended (default: serve until Ctrl-C)")
    add_agent_flags(p)
    p.add_argument("--exit-with-parent", action="store_true", help=argparse.SUPPRESS)
    return p


def main(argv: list[str]) -> int:
    """``launch.py view``: returns the exit status."""
    args = parser().parse_args(argv)
    stopper = stopping.stopper("launch.py view")
    stopper.quiet = args.exit_with_parent
    if not valid_name(args.run_id):
        print(f"launch.py view: error: --run-id must match {wire.NAME_PATTERN}, got {args.run_id!r}",
              file=sys.stderr)
        return 2
    if not 0 <= args.port <= 65535:
        print(f"launch.py view: error: --port must be in [0, 65535], got {args.port}", file=sys.stderr)
        return 2
    if not args.connect_timeout > 0:
        print(f"launch.py view: error: --connect-timeout must be > 0, got {args.connect_timeout}",
              file=sys.stderr)
        return 2
    try:
        extra, tls, credentials = agent_settings(args)
        config = client_config(args.connect, timeout_ms=int(args.connect_timeout * 1000), extra=extra,
                               config_file=args.zenoh_config)
    except (SecurityError, TransportError) as exc:
        print(f"launch.py view: error: {exc}", file=sys.stderr)
        return 2
    if args.exit_with_parent:
        die_with_parent()
    return run_stopped(_serve(args, config, tls, credentials, stopper), stopper)


GONE = "the broker is gone"  # StateFeed.status begins so when the broker went before the end


async def _serve(args: argparse.Namespace, config, tls, credentials, stopper: Stopper) -> int:
    stopper.attach(asyncio.get_running_loop(), asyncio.current_task())
    try:
        session = await asyncio.to_thread(open_session, config)
    except asyncio.CancelledError:
        return stopper.code
    except TransportError as exc:
        reasons = [explain_connect_failure(e, tls=tls, credentials=credentials) for e in args.connect]
        print(f"launch.py view: error: {'; '.join(reasons)} ({exc})", file=sys.stderr)
        return 1
    runner = None
    try:
        feed = StateFeed(session, args.run_id)
        try:
            runner, url = await start_server(feed, args.host, args.port)
        except OSError as exc:
            print(f"launch.py view: error: cannot serve the page on {args.host}:{args.port} "
                  f"({exc.strerror or exc})", file=sys.stderr)
            return 1
        print(f"live view of run {args.run_id}: {url}", flush=True)
        code = 0
        async with asyncio.TaskGroup() as group:
            follow = group.create_task(feed.run())
            said = ""
            seen = -1
            while True:  # say each ending once; with --exit-after-end, stop at it
                seen = await feed.changed(seen, 3600.0)
                status = feed.status
                ended = feed.state is not None and feed.state.status == "ended"
                if status == said or not (ended or status.startswith(GONE)):
                    continue
                said = status
                if args.exit_with_parent:  # launch.py --view: the mission says how it ended
                    pass
                elif ended:
                    print(f"launch.py view: {status}", file=sys.stderr, flush=True)
                else:
                    print(f"launch.py view: error: {status}; the page shows the last state it got",
                          file=sys.stderr, flush=True)
                if args.exit_after_end:
                    code = 0 if ended else 1
                    await asyncio.sleep(LINGER_AFTER_END_S)
                    follow.cancel()
                    break
        return code
    except asyncio.CancelledError:
        return stopper.code
    finally:
        if runner is not None:
            await runner.cleanup()
        session.close()
