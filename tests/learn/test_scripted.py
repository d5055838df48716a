"""The environment steps the ideal engine's own tick: the scripted strategies, offered as its
policies, give run_ideal's trajectories, observation and message counts bit for bit."""

import numpy as np
import pytest

from learn.batch import BatchedWorlds
from world.config import GilbertElliott, NetworkModel, Scenario
from world.engine import run_ideal

# loss, latency past the decision point (late responses), memory with extrapolation, command loss
NETWORK = {"network": NetworkModel(loss=0.3, latency=0.2, jitter=0.4, command_loss=0.05), "memory": 3,
           "extrapolate": True}
# the features the study added: exponential delays, unanswered neighbours forgotten, bursts
FORGETFUL = {"network": NetworkModel(latency=0.15, jitter=0.1, delay_model="exponential",
                                     burst=GilbertElliott(p_good_to_bad=0.1, p_bad_to_good=0.3)),
             "memory": 2, "forget_unanswered": True}
SETTINGS = {"perfect": {}, "lossy": NETWORK, "forgetful": FORGETFUL}


def rollout(s: Scenario, batch: int):
    env = BatchedWorlds(s, batch)
    env.reset(seed=s.seed)
    track = [env.state.robot_pos.copy()]
    team = []
    done = False
    while not done:
        _, _, done = env.step(env.scripted_forces())
        track.append(env.state.robot_pos.copy())
        team.append(env.team.copy())
    return np.stack(track, axis=1), np.stack(team, axis=1), env.counters


@pytest.mark.parametrize("strategy", ["ldrt", "apf", "sn", "acmommt"])
@pytest.mark.parametrize("network", list(SETTINGS))
def test_scripted_policy_is_the_ideal_engine_bit_for_bit(strategy, network):
    """run_ideal's loop and the environment's phases (world.engine) are the same tick."""
    extra = {"predictive_tracking": True} if strategy == "acmommt" and network == "forgetful" else {}
    s = Scenario(robots=6, targets=5, strategy=strategy, duration=150, trials=3, seed=11,
                 **SETTINGS[network], **extra)
    ideal = run_ideal(s, record=True, cells=False)
    track, team, counters = rollout(s, batch=3)
    assert np.array_equal(track, ideal.robot_positions)
    assert np.array_equal(team, ideal.observation_series)
    for c, values in enumerate(ideal.messages.values()):
        assert np.array_equal(counters[:, c], values)
    if network == "lossy":
        assert ideal.messages["responses_lost"].sum() > 0 and ideal.messages["responses_late"].sum() > 0
    if strategy != "sn":
        assert np.ptp(track[..., 0]) > 0  # the robots moved


def test_episode_k_of_a_seed_is_trial_k():
    s = Scenario(robots=4, targets=3, duration=30, trials=3, seed=5, **NETWORK)
    ideal = run_ideal(s, record=True)
    env = BatchedWorlds(s, 1)
    for k in range(3):
        env.reset(seed=5) if k == 0 else env.reset()
        track = [env.state.robot_pos[0].copy()]
        done = False
        while not done:
            _, _, done = env.step(env.scripted_forces())
            track.append(env.state.robot_pos[0].copy())
        assert np.array_equal(np.stack(track), ideal.robot_positions[k])
