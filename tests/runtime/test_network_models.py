"""Issue 19's network-model features on the networked virtual clock, bit for bit against the
ideal engine (broker and agents over real Zenoh sessions, as tests/runtime/test_broker.py)."""

import numpy as np
import pytest

from runtime.local import run_in_process
from tests.runtime.test_broker import STAT, assert_same_as_ideal
from world.config import NetworkModel, Scenario
from world.engine import run_ideal


@pytest.mark.timeout(120)
@pytest.mark.parametrize("strategy, memory", [("ldrt", 2), ("acmommt", 1)])
async def test_exponential_delays_with_memory_equal_the_ideal_engine(strategy, memory):
    s = Scenario(robots=5, targets=5, strategy=strategy, seed=11, duration=120.0, trials=2, memory=memory,
                 network=NetworkModel(loss=0.1, latency=0.1, jitter=0.2, delay_model="exponential"))
    broker = await run_in_process(s, robots_per_node=2)
    assert_same_as_ideal(s, broker)
    late = sum(int(r.counters[STAT["responses_late"]]) for r in broker.trials)
    sent = sum(int(r.counters[STAT["responses_sent"]]) for r in broker.trials)
    assert 0 < late < sent  # partial delivery: the tail makes some late, not all


@pytest.mark.timeout(120)
async def test_too_old_responses_are_counted_alike_on_the_virtual_clock():
    # The old study's L = 0.5 with K = 1: every response late, half of them too old.
    s = Scenario(robots=5, targets=5, seed=12, duration=100.0, trials=2, memory=1,
                 network=NetworkModel(latency=0.5, jitter=0.5))
    broker = await run_in_process(s, robots_per_node=3)
    assert_same_as_ideal(s, broker)  # every counter of world.network, responses_too_old too
    c = sum(r.counters for r in broker.trials)
    assert 0 < c[STAT["responses_too_old"]] < c[STAT["responses_late"]] == c[STAT["responses_sent"]]


@pytest.mark.timeout(60)
@pytest.mark.parametrize("memory", [0, 1])
async def test_wall_clock_too_old_are_the_late_responses_nobody_keeps(memory):
    # Round trips of 0.6 to 1.6 s: late, and those after the tick's end (1 s) never kept.
    s = Scenario(robots=4, targets=4, seed=3, duration=30.0, comm_radius=140.0, memory=memory,
                 network=NetworkModel(latency=0.3, jitter=0.5))
    broker = await run_in_process(s, robots_per_node=2, clock="wall", time_scale=20.0)
    c = broker.trials[0].counters
    late, too_old = int(c[STAT["responses_late"]]), int(c[STAT["responses_too_old"]])
    assert late > 0
    if memory == 0:
        assert too_old == late
    else:
        assert 0 < too_old < late


@pytest.mark.timeout(120)
@pytest.mark.parametrize("strategy, memory, extrapolate, network", [
    ("ldrt", 3, True, NetworkModel(loss=0.2, latency=0.2, jitter=0.4)),
    ("apf", 2, False, NetworkModel(latency=0.3, jitter=0.5, delay_model="exponential")),
    ("acmommt", 4, False, NetworkModel(loss=0.3)),
], ids=["ldrt-loss-latency", "apf-exponential", "acmommt-loss"])
async def test_forget_unanswered_equals_the_ideal_engine(strategy, memory, extrapolate, network):
    s = Scenario(robots=6, targets=6, strategy=strategy, seed=13, duration=120.0, trials=2, memory=memory,
                 extrapolate=extrapolate, forget_unanswered=True, network=network)
    broker = await run_in_process(s, robots_per_node=2)
    assert_same_as_ideal(s, broker)
    ghosts = run_ideal(s.replace(forget_unanswered=False), record=True)
    assert not np.array_equal(ghosts.robot_positions[0], broker.trials[0].robot_positions)  # it mattered


@pytest.mark.timeout(120)
@pytest.mark.parametrize("groups, per_node", [(1, 2), (3, 3), (6, 1)])
async def test_correlated_delays_equal_the_ideal_engine(groups, per_node):
    # the model's groups need not be the test's process layout: the draw is the broker's
    s = Scenario(robots=6, targets=6, seed=14, duration=120.0, trials=2, memory=2,
                 network=NetworkModel(loss=0.1, delay_table=(0.05, 0.2, 0.9), delay_groups=groups))
    broker = await run_in_process(s, robots_per_node=per_node)
    assert_same_as_ideal(s, broker)
    independent = run_ideal(s.replace(network=NetworkModel(loss=0.1, delay_table=(0.05, 0.2, 0.9))))
    assert independent.messages["responses_late"].sum() != sum(int(r.counters[STAT["responses_late"]])
                                                              for r in broker.trials)
