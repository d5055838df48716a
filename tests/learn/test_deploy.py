"""A learned policy deployed unchanged as Zenoh agents: on the virtual clock the networked run
equals the environment's rollout bit for bit (real broker and agent sessions over Zenoh)."""

import numpy as np
import pytest

from learn.batch import BatchedWorlds
from runtime.local import run_in_process
from runtime.robot import warm_up_policy
from swarm.features import observation_size
from swarm.policy import new_policy, parameter_count
from world.config import NetworkModel, Scenario


def env_rollout(s, policy):
    env = BatchedWorlds(s, s.trials, max_targets=policy.max_targets, max_neighbours=policy.max_neighbours)
    env.reset(seed=s.seed)
    track, team = [env.state.robot_pos.copy()], []
    done = False
    while not done:
        _, _, done = env.step(env.policy_forces(policy))
        track.append(env.state.robot_pos.copy())
        team.append(env.team.copy())
    return np.stack(track, axis=1), np.stack(team, axis=1), env.counters


@pytest.mark.timeout(180)
@pytest.mark.parametrize("network, memory", [(NetworkModel(), 0),
                                             (NetworkModel(loss=0.3, latency=0.2, jitter=0.4), 3)],
                         ids=["perfect", "loss-latency-memory"])
async def test_networked_policy_equals_the_env_rollout_bit_for_bit(network, memory):
    s = Scenario(robots=5, targets=4, duration=60.0, trials=2, seed=9, network=network, memory=memory,
                 extrapolate=memory > 0)
    sizes = [observation_size(3, 3), 12, 2]
    policy = new_policy(sizes, "tanh", 3, 3, np.random.default_rng(1).normal(0, 0.6, parameter_count(sizes)))
    track, team, counters = env_rollout(s, policy)
    warm_up_policy(policy)  # compiled before the broker's step timeout starts counting
    broker = await run_in_process(s, robots_per_node=2, policy=policy)
    assert np.ptp(track[..., 0]) > 1.0  # the policy moves the robots
    for k, r in enumerate(broker.trials):
        np.testing.assert_array_equal(r.robot_positions, track[k])
        np.testing.assert_array_equal(r.observation_series, team[k])
        for c in range(counters.shape[1]):
            assert int(r.counters[c]) == int(counters[k, c])
