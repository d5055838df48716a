"""Faults across lab hosts: processes killed or frozen, cables pulled. Each has a defined,
recorded outcome (docs/hosts.md)."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest

from tests.netns import netns_lab  # noqa: F401 (fixture)
from tests.world.missions import missions  # noqa: F401 (fixture)

LONG = ["--robots", "6", "--targets", "6", "--seed", "5", "--duration", "100000"]

pytestmark = pytest.mark.timeout(120)


def namespace_pids(host) -> list[int]:
    out = subprocess.run(["ip", "netns", "pids", host.namespace], capture_output=True,
                         text=True, timeout=10).stdout
    return [int(p) for p in out.split()]


def test_broker_killed_every_agent_exits_with_a_clear_error_within_5_s(netns_lab, missions,
                                                                        tmp_path):
    lab = netns_lab(["broker", "agents-a", "agents-b"])
    endpoint = f"tcp/{lab['broker'].address}:7447"
    broker = missions.broker(endpoint, LONG, tmp_path / "run", host=lab["broker"])
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    agents = [missions.agent(endpoint, "0-2", host=lab["agents-a"]),
              missions.agent(endpoint, "3-5", host=lab["agents-b"])]
    broker.wait_tick(20)
    killed = time.monotonic()
    broker.popen.send_signal(signal.SIGKILL)
    for agent in agents:
        code = agent.wait(timeout=10)
        took = time.monotonic() - killed
        assert took < 5.0, f"{agent.name} took {took:.2f} s to exit"
        assert code != 0
        said = [line for line in agent.stderr if line.strip()]
        assert said and all("launch.py agent: error: the broker is gone" in line
                            for line in said), said
    # No process is left on the agent hosts.
    for name in ("agents-a", "agents-b"):
        assert namespace_pids(lab[name]) == [], f"processes left on {name}"
