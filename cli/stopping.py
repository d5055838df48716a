"""Ctrl-C and SIGTERM for the long-running network commands (``agent``, ``view``): stop within
a second, whatever the command is doing, with one line and exit status 128 + the signal.

A plain KeyboardInterrupt is not enough for them: while a Zenoh session is being opened (on a
thread: ``open_session`` blocks until the router answers or the connect timeout passes)
asyncio.run's shutdown waits for that thread, ~30 s, and then prints a traceback. Here the
first signal prints the line, cancels the command's main task (its ``finally`` closes what is
open: docs/zenoh.md) and arms a timer; whatever is still running when it fires (a thread
blocked in Zenoh, an interpreter exit joining Zenoh's threads) ends with the process
(``os._exit``). A signal before the event loop runs, or a second one, ends it at once.
"""

from __future__ import annotations

import asyncio
import os
import signal
import sys
import threading
from collections.abc import Coroutine
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported by launch.py before the command: kept light
    import asyncio

GRACE_S = 0.3  # for the main task to close its sessions before the process just ends
NAMES = {signal.SIGINT: "Ctrl-C (SIGINT)", signal.SIGTERM: "SIGTERM"}


_installed: Stopper | None = None


def stopper(prog: str) -> Stopper:
    """This process's Stopper, installed on first use (cli.main does it for ``agent`` and
    ``view`` before importing them, so even a signal during their imports gets one line)."""
    global _installed
    if _installed is None:
        _installed = Stopper(prog).install()
    _installed.prog = prog
    return _installed


class Stopper:
    """Install with :meth:`install`; :meth:`attach` the running loop's main task."""

    def __init__(self, prog: str, quiet: bool = False) -> None:
        self.prog = prog
        self.quiet = quiet  # a supervised process (launch.py's, a forked child): its parent says it
        self.signum: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task | None = None

    @property
    def code(self) -> int:
        """The exit status of the signal received: 130 (SIGINT), 143 (SIGTERM)."""
        return 128 + (self.signum or signal.SIGINT)

    def install(self) -> Stopper:
        """Take over SIGINT and SIGTERM in this process."""
        for signum in NAMES:
            signal.signal(signum, self._on_signal)
        return self

    def attach(self, loop: asyncio.AbstractEventLoop, task: asyncio.Task) -> None:
        """From now on a signal cancels ``task`` on ``loop`` (then the timer).

        Through the loop's own signal handling: once Zenoh's threads run, the kernel may hand
        a signal to any of them, and a Python handler then waits for the main thread's next
        wake-up (a second, or more, in an idle loop); the loop's wake-up descriptor does not."""
        self._loop, self._task = loop, task
        for signum in NAMES:
            loop.add_signal_handler(signum, self._on_signal, signum, None)
        if self.signum is not None:  # it came between install and attach
            loop.call_soon(task.cancel)

    def say(self) -> None:
        """The one line, unless quiet."""
        if not self.quiet:
            try:
                sys.stderr.write(f"{self.prog}: stopped by {NAMES[self.signum]}\n")
                sys.stderr.flush()
            except (OSError, ValueError):
                pass

    def exit_now(self) -> None:
        """End the process with :attr:`code`, flushing what it printed."""
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(self.code)

    def _on_signal(self, signum: int, _frame: Any) -> None:
        if self.signum is not None:  # the second signal: no more waiting
            self.exit_now()
        self.signum = signum
        self.say()
        loop, task = self._loop, self._task
        if loop is None or task is None or loop.is_closed() or task.done():
            self.exit_now()
        timer = threading.Timer(GRACE_S, self.exit_now)
        timer.daemon = True
        timer.start()
        loop.call_soon_threadsafe(task.cancel)

    def detach(self) -> None:
        """After the loop closed (it gave the signals back to their defaults): this
        process's handler again."""
        self._loop = self._task = None
        self.install()


def run_stopped(main: Coroutine[Any, Any, int], stopper: Stopper) -> int:
    """``asyncio.run(main)`` under ``stopper`` (attached by ``main`` to its loop): the exit
    status; after a signal the process ends at once, its sessions closed (an interpreter's
    teardown would take a second)."""
    try:
        code = asyncio.run(main)
    except (KeyboardInterrupt, asyncio.CancelledError):
        code = 1
    if stopper.signum is not None:
        stopper.exit_now()
    stopper.detach()
    return code
