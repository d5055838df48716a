"""Issue 19's network-model features on the networked virtual clock, bit for bit against the
ideal engine (broker and agents over real Zenoh sessions, as tests/runtime/test_broker.py)."""

import pytest

from runtime.local import run_in_process
from tests.runtime.test_broker import STAT, assert_same_as_ideal
from world.config import NetworkModel, Scenario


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
