"""Fixtures shared across the test folders: the network-namespace lab hosts (tests/netns.py) and
real broker/agent processes on them or on loopback (tests/runtime/missions.py)."""

import signal

from tests.netns import netns_lab  # noqa: F401  (fixture)
from tests.runtime.missions import missions  # noqa: F401  (fixture)

# A shell starts a background job (`.ci/run &`, nohup) with Ctrl-C ignored, and ignored signals
# stay ignored across exec: every process the tests start would ignore the SIGINT that the
# Ctrl-C tests send it. Catching it here gives the children the default disposition again.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
