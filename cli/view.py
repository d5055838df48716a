"""``launch.py view``: a web page showing a running mission live, fed by the broker's state stream.

    python launch.py view --connect tcp/HOST:7447 [--run-id R] [--port 8000]
    python launch.py view --connect tcp/HOST:7447 --user viewer --password-file FILE   # under --grant viewer=view

Prints the page's URL on its first line, then serves until Ctrl-C (or, with
``--exit-after-end``, shortly after the mission ends). Exit status: 0, 1 if it cannot reach
the broker's router, 2 on bad flags, 130 when stopped.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys

from cli.parsing import OneLineParser, valid_name
from cli.security import add_agent_flags, agent_settings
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
    try:
        return asyncio.run(_serve(args, config, tls, credentials))
    except KeyboardInterrupt:
        return 130


async def _serve(args: argparse.Namespace, config, tls, credentials) -> int:
    main_task = asyncio.current_task()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, main_task.cancel)
    try:
        session = await asyncio.to_thread(open_session, config)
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
        async with asyncio.TaskGroup() as group:
            follow = group.create_task(feed.run())
            if args.exit_after_end:
                seen = -1
                while feed.state is None or feed.state.status != "ended":
                    seen = await feed.changed(seen, 3600.0)
                await asyncio.sleep(LINGER_AFTER_END_S)
                follow.cancel()
        return 0
    except asyncio.CancelledError:
        return 130
    finally:
        if runner is not None:
            await runner.cleanup()
        session.close()
