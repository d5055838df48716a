"""Fixtures shared across the test folders: the network-namespace lab hosts (tests/netns.py) and
real broker/agent processes on them or on loopback (tests/runtime/missions.py); and the
browser that the tests marked ``browser`` drive, installed once per session (tests/chromium.py)."""

import signal
import sys

from tests import chromium
from tests.netns import netns_lab  # noqa: F401  (fixture)
from tests.runtime.missions import missions  # noqa: F401  (fixture)

# A shell starts a background job (`.ci/run &`, nohup) with Ctrl-C ignored, and ignored signals
# stay ignored across exec: every process the tests start would ignore the SIGINT that the
# Ctrl-C tests send it. Catching it here gives the children the default disposition again.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_finish(session):
    """Before any test runs: provide Chromium if a selected test needs it (announced in one line)."""
    if session.config.option.collectonly or not any(item.get_closest_marker("browser") for item in session.items):
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")

    def announce(line: str) -> None:
        if reporter is not None:
            reporter.write_line(line)
        else:
            sys.stderr.write(line + "\n")

    chromium.prepare(announce)
