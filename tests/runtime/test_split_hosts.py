"""Split roles on real separate hosts: the broker in one network namespace, agents in two others."""

from __future__ import annotations

import pytest

from runtime.local import free_port
from tests.runtime.missions import assert_same_run

MISSION = ["--robots", "6", "--targets", "6", "--seed", "11", "--duration", "40",
           "--loss", "0.2", "--latency", "0.1", "--jitter", "0.2"]

pytestmark = pytest.mark.timeout(180)


def test_three_hosts_in_virtual_time_equal_the_single_host_run(netns_lab, missions, tmp_path):
    lab = netns_lab(["broker", "agents-a", "agents-b"])
    endpoint = f"tcp/{lab['broker'].address}:7447"
    broker = missions.broker(endpoint, MISSION, tmp_path / "hosts", host=lab["broker"])
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    first = missions.agent(endpoint, "0-2", host=lab["agents-a"])
    second = missions.agent(endpoint, "3-5", host=lab["agents-b"])
    split = broker.summary()
    assert broker.wait(30) == 0
    assert first.wait(10) == 0 and second.wait(10) == 0

    local = f"tcp/127.0.0.1:{free_port()}"
    single = missions.broker(local, MISSION, tmp_path / "single")
    single.wait_event(lambda e: e.get("event") == "listening", 30)
    missions.agent(local, "0-5")
    alone = single.summary()
    assert single.wait(30) == 0

    assert split["observation"] == alone["observation"]
    assert split["coverage"] == alone["coverage"]
    assert split["messages"]["requests_lost"] == alone["messages"]["requests_lost"] > 0
    assert_same_run(tmp_path / "hosts.npz", tmp_path / "single.npz")
    assert (tmp_path / "hosts" / "trials.csv").exists()


def test_join_timeout_names_the_robots_that_never_joined(netns_lab, missions, tmp_path):
    lab = netns_lab(["broker", "agents-a"])
    endpoint = f"tcp/{lab['broker'].address}:7447"
    broker = missions.broker(endpoint, MISSION, tmp_path / "partial", "--join-timeout", "3",
                             host=lab["broker"])
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    agent = missions.agent(endpoint, "0-2", host=lab["agents-a"])
    assert broker.wait(30) == 1
    error = broker.stderr[-1]
    assert "join timeout" in error and "3-5 never joined" in error, error
    assert agent.wait(10) != 0  # told the mission ended, or lost the broker: not a success


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_thousand_robots_over_three_hosts_equal_the_ideal_engine(netns_lab, missions, tmp_path):
    """n = m = 1,000 at the paper's density, the broker on one lab host and 500 robots in four
    agent processes on each of two others; prints the run's ticks/s and the broker's memory
    (`python -m pytest tests/runtime/test_split_hosts.py -s -k thousand`, root)."""
    from world.config import scenario_from_dict
    from world.engine import run_ideal

    lab = netns_lab(["broker", "agents-a", "agents-b"])
    endpoint = f"tcp/{lab['broker'].address}:7447"
    mission = ["--robots", "1000", "--targets", "1000", "--density", "12", "--seed", "3", "--duration", "100"]
    broker = missions.broker(endpoint, mission, tmp_path / "big", host=lab["broker"])
    broker.wait_event(lambda e: e.get("event") == "listening", 60)
    first = missions.agent(endpoint, "0-499", "--agents-per-process", "125", host=lab["agents-a"])
    second = missions.agent(endpoint, "500-999", "--agents-per-process", "125", host=lab["agents-b"])
    summary = broker.summary(timeout=240)
    assert broker.wait(60) == 0
    assert first.wait(30) == 0 and second.wait(30) == 0
    assert summary["status"] == "complete", summary.get("status_reason")
    ideal = run_ideal(scenario_from_dict({"robots": 1000, "targets": 1000, "density": 12, "seed": 3,
                                          "duration": 100}))
    assert summary["observation"] == float(ideal.observation[0])  # bit for bit, as on one host
    assert summary["coverage"] == float(ideal.coverage[0])
    t = summary["timing"]
    print(f"\n1,000 robots over three lab hosts: {t['ticks_per_s']:.1f} ticks/s, "
          f"broker peak memory {t['broker_peak_rss_mib']:.0f} MiB")
