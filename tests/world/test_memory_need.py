"""world.config.memory_need against the memory real runs take: the peak resident memory of a
fresh process (VmHWM; ru_maxrss would carry the pytest process's peak across fork and exec)
after the run, minus the same reading after its imports and a small warm-up run that loads
the same compiled code, within 2x of the estimate either way."""

import asyncio
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from world.config import (
    AGENT_MEMORY,
    AGENT_SPARSE,
    BROKER_TABLES,
    LOCAL_STEP_MIN_N,
    PAIR_TABLES,
    ConfigError,
    check_memory,
    local_step,
    memory_need,
    scenario_from_dict,
)

ROOT = Path(__file__).resolve().parents[2]

CHILD = """
import json, sys
def peak():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
from world.config import scenario_from_dict
from world.engine import run_ideal
spec = json.loads(sys.argv[1])
estimates = spec.pop("estimates", False)  # True: the all-pairs step
run_ideal(scenario_from_dict(dict(spec, robots=100, targets=100, trials=1, duration=2.0)), estimates=estimates)
base = peak()
run_ideal(scenario_from_dict(spec), estimates=estimates)
print(peak() - base)
"""


def ideal_growth(spec: dict) -> int:
    """Peak resident memory growth (bytes) of run_ideal(spec) in a fresh one-thread process."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}  # one running trial, as estimated below
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300, check=True)
    return int(done.stdout.split()[-1])


def paper_density(n: int, **fields) -> dict:
    return {"robots": n, "targets": n, "density": 12, **fields}


@pytest.mark.slow
@pytest.mark.parametrize("spec", [
    paper_density(1000, trials=50, duration=5.0),  # the local step: O(n) per trial
    paper_density(10_000, trials=4, duration=5.0),
    paper_density(1000, trials=20, duration=5.0, memory=3, network={"loss": 0.3, "latency": 0.3}),
    paper_density(1000, trials=20, duration=5.0, network={"radio": "soft"}),
    paper_density(1000, trials=2, duration=5.0, memory=1, estimates=True),  # the all-pairs step's n x n tables
], ids=["local-1000", "local-10000", "local-1000-memory-3", "local-1000-soft", "all-pairs-1000-memory-1"])
def test_the_ideal_estimate_is_within_2x_of_the_measured_peak(spec):
    estimates = spec.get("estimates", False)
    s = scenario_from_dict({k: v for k, v in spec.items() if k != "estimates"})
    estimate = sum(memory_need(s, "ideal", trials_at_once=s.trials, threads=1, estimates=estimates).values())
    measured = ideal_growth(spec)
    print(f"\nideal {spec}: estimate {estimate / 2**20:.1f} MiB, measured {measured / 2**20:.1f} MiB")
    assert measured > 2 * 2**20  # enough to measure: more than the allocator's slack
    assert measured / 2 <= estimate <= 2 * measured, (estimate, measured)


@pytest.mark.slow
def test_the_broker_estimate_is_within_2x_of_its_measured_peak_at_1000_robots():
    # The broker's own peak (runtime.broker reports VmHWM) at 1,000 robots minus at 8, both with
    # 8 agent processes (each maps a Zenoh pool into it) on the virtual clock.
    from runtime.local import run_networked_mission

    peaks, estimates = {}, {}
    # 8 robots first and last: a first run after an edit compiles the world model in the broker,
    # which peaks higher than any mission here
    for n in (8, 1000, 8):
        s = scenario_from_dict(paper_density(n, trials=1, duration=20.0))
        with tempfile.TemporaryDirectory(prefix="ldrt-memory-") as out:
            summary = asyncio.run(run_networked_mission(s, Path(out), agents_per_process=-(-n // 8),
                                                        progress=False, picture=False))
        peaks[n] = min(peaks.get(n, float("inf")), summary["timing"]["broker_peak_rss_mib"] * 2**20)
        need = memory_need(s, "networked", recorded_states=s.steps + 1)
        estimates[n] = sum(v for k, v in need.items() if k not in (AGENT_MEMORY, AGENT_SPARSE))
    measured = peaks[1000] - peaks[8]
    estimate = estimates[1000] - estimates[8]
    print(f"\nbroker, 1,000 robots less 8: estimate {estimate / 2**20:.1f} MiB, measured {measured / 2**20:.1f} MiB")
    assert measured > 10 * 2**20
    assert measured / 2 <= estimate <= 2 * measured, (estimate, measured)


def test_a_20000_robot_networked_run_is_not_refused_for_tables_it_does_not_allocate():
    s = scenario_from_dict(paper_density(20_000))
    need = memory_need(s, "networked", recorded_states=s.steps + 1)
    # on the virtual clock with memory 0 and the disc radio the broker holds no n x n table, only
    # lists over the pairs within cr (about 4.4 a robot at the paper's density)
    assert need[BROKER_TABLES] < 16 * 2**20
    # every robot's memory of the others is there, wherever the agents run: 10 bytes written a pair
    assert need[AGENT_MEMORY] == 10 * 20_000**2
    check_memory(s, "networked", available=8 * 2**30, total=22 * 2**30, recorded_states=s.steps + 1)
    # what the broker does allocate is still counted: memory 3's in-flight queue of late responses
    late = scenario_from_dict(paper_density(20_000, memory=3))
    with pytest.raises(ConfigError, match=r"needs about 35.3 GiB of memory, mostly the broker's n x n tables and "
                                          r"pair lists \(20000 robots, 20000 targets, 1000 steps\), and 22.0 GiB "
                                          r"is available"):
        check_memory(late, "networked", available=22 * 2**30, recorded_states=late.steps + 1)
    # and so is the wall clock's record of deliveries
    assert memory_need(s, "networked", clock="wall")[BROKER_TABLES] == 9 * 20_000**2 + need[BROKER_TABLES]
    # a broker alone (launch.py broker: its agents run on their own hosts) counts no agent
    assert AGENT_MEMORY not in memory_need(s, "networked", agents=False)


def test_the_estimate_takes_the_step_the_engine_takes():
    from world.engine import local_step_applies
    from world.local_step import LOCAL_MIN_N

    assert LOCAL_STEP_MIN_N == LOCAL_MIN_N
    cases = [paper_density(n, **fields) for n in (LOCAL_MIN_N - 1, LOCAL_MIN_N, 1000)
             for fields in ({}, {"memory": 2}, {"network": {"radio": "soft"}}, {"predictive_tracking": True,
                                                                             "strategy": "acmommt"},
                            {"network": {"burst": {"p_good_to_bad": 0.1}}})]
    for spec in cases:
        s = scenario_from_dict(spec)
        for estimates in (False, True):
            assert local_step(s, estimates) == local_step_applies(s, estimates), spec
            tables = memory_need(s, "ideal", estimates=estimates)[PAIR_TABLES]
            assert (tables >= s.robots ** 2) == (not local_step(s, estimates) or "network" in spec
                                                 and "burst" in spec["network"]), spec
