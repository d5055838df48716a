"""The links replayed from a recorded trajectory are the ones the engine decided."""

import numpy as np
import pytest

from world.config import GilbertElliott, NetworkModel, Scenario
from world.engine import run_ideal
from world.links import replay_links


@pytest.mark.parametrize("network", [
    NetworkModel(),
    NetworkModel(loss=0.3, latency=0.1, jitter=0.4),
    NetworkModel(burst=GilbertElliott(p_good_to_bad=0.2, p_bad_to_good=0.3)),
])
def test_replayed_links_add_up_to_the_engines_message_counters(network):
    s = Scenario(robots=7, targets=5, duration=150, seed=3, network=network)
    run = run_ideal(s, record=True)
    heard, in_range = replay_links(s, 0, run.robot_positions[0])
    m = {name: int(values[0]) for name, values in run.messages.items()}
    assert in_range.sum() == m["requests_in_range"]
    known = m["responses_sent"] - m["responses_lost"] - m["responses_late"]
    assert heard.sum() == known
    assert not (heard & ~in_range).any()  # only robots in range are ever heard
    assert not heard[:, np.arange(7), np.arange(7)].any()
    if network.loss or network.burst:
        assert heard.sum() < in_range.sum()
    else:
        assert np.array_equal(heard, in_range)


def test_replay_rejects_a_track_of_another_swarm():
    s = Scenario(robots=3, targets=2, duration=10)
    run = run_ideal(s.replace(robots=4), record=True)
    with pytest.raises(ValueError, match="4 robots, the scenario 3"):
        replay_links(s, 0, run.robot_positions[0])
