"""How fast Zenoh liveliness notices process and link faults between two lab hosts.

``python tests/measure_liveliness.py [--lease-ms N]`` (root; builds a two-host
network-namespace lab) runs a probe router on host "broker" and a probe client on host
"agents-a", each holding a liveliness token, and reports, from ``time.monotonic()`` in the
observing process:

1. client SIGKILLed -> the router sees its token go;
2. router SIGKILLed -> the client sees the router's token go;
3. client SIGSTOPped -> the router sees its token go (the link lease expires);
4. the client's cable out for 5 s -> any token lost? a message sent after it is back;
5. the cable out for longer than the lease -> when each side gives up, when the client is
   back after the cable is.

A measurement, not a test: figures go to docs/hosts.md with this command beside them.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.netns import NetnsLab  # noqa: E402
from tests.zenoh_probe import ProbeProcess  # noqa: E402

PROBE = str(Path(__file__).with_name("zenoh_probe.py"))


def _start(host, role: str, endpoint: str, extra: list[str]) -> ProbeProcess:
    process = host.popen([sys.executable, PROBE, role, endpoint, *extra],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True,
                         env={**os.environ, "RUST_LOG": "off"})
    probe = ProbeProcess(process)
    probe.expect("ready", 20)
    return probe


def _at(line: str) -> float:
    return float(line.split()[-1])


def main(argv: list[str] | None = None) -> None:
    """Run the five fault scenarios and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lease-ms", type=int, default=None,
                        help="transport/link/tx/lease on both sides (Zenoh default 10000)")
    args = parser.parse_args(argv)
    extra = [] if args.lease_ms is None else ["--set", f"transport/link/tx/lease={args.lease_ms}"]
    lease_s = (args.lease_ms or 10_000) / 1000
    print(f"lease {lease_s:g} s")
    with NetnsLab(["broker", "agents-a"]) as lab:
        broker, agents = lab["broker"], lab["agents-a"]
        endpoint = f"tcp/{broker.address}:7447"

        router = _start(broker, "router", endpoint, extra)
        client = _start(agents, "client", endpoint, extra)
        router.expect("alive probe/alive/client", 10)
        start = time.monotonic()
        client.process.send_signal(signal.SIGKILL)
        seen = _at(router.expect("gone probe/alive/client", 30))
        print(f"1. client SIGKILL -> router notices after {seen - start:.4f} s")

        client = _start(agents, "client", endpoint, extra)
        client.expect("alive probe/alive/router", 10)
        start = time.monotonic()
        router.process.send_signal(signal.SIGKILL)
        seen = _at(client.expect("gone probe/alive/router", 30))
        print(f"2. router SIGKILL -> client notices after {seen - start:.4f} s")
        client.stop()

        router = _start(broker, "router", endpoint, extra)
        client = _start(agents, "client", endpoint, extra)
        router.expect("alive probe/alive/client", 10)
        start = time.monotonic()
        client.process.send_signal(signal.SIGSTOP)
        seen = _at(router.expect("gone probe/alive/client", lease_s + 20))
        print(f"3. client SIGSTOP -> router notices after {seen - start:.4f} s")
        client.process.send_signal(signal.SIGCONT)
        client.process.kill()

        client = _start(agents, "client", endpoint, extra)
        router.expect("alive probe/alive/client", 10)
        agents.link_down()
        during = router.drain(5.0) + client.drain(0.0)
        agents.link_up()
        back = time.monotonic()
        lost = [line.split()[1] for line in during if line.startswith("gone")]
        if lost:
            router.forget()
            client.forget()
            again = _at(router.expect("alive probe/alive/client", 30))
            print(f"4. cable out 5 s -> tokens lost: {lost}; the client is back "
                  f"{again - back:.3f} s after the cable (messages sent meanwhile are lost)")
        else:
            client.send("send 7")
            client.expect("got 7", 30)
            print(f"4. cable out 5 s -> no token lost; a message sent after the cable is back "
                  f"answered {time.monotonic() - back:.3f} s later")

        agents.link_down()
        start = time.monotonic()
        router_gave_up = _at(router.expect("gone probe/alive/client", lease_s + 20))
        client_gave_up = _at(client.expect("gone probe/alive/router", 5))
        agents.link_up()
        back = time.monotonic()
        again = _at(router.expect("alive probe/alive/client", 30))
        print(f"5. cable out -> router gives up after {router_gave_up - start:.3f} s, client after "
              f"{client_gave_up - start:.3f} s; client back {again - back:.3f} s after the cable")
        client.process.kill()
        router.process.kill()


if __name__ == "__main__":
    main()
