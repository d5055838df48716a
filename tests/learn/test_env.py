"""The PettingZoo ParallelEnv and the Gymnasium views pass their libraries' own checks."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

from learn.batch import BatchedWorlds
from learn.env import TrackingParallelEnv
from learn.vector import SingleRobotEnv, TrackingVectorEnv
from swarm.features import observation_size
from world.config import ConfigError, NetworkModel, Scenario

LOSSY = Scenario(robots=4, targets=3, duration=60, network=NetworkModel(loss=0.3, latency=0.2, jitter=0.4),
                 memory=2, extrapolate=True)


def test_parallel_api_test_passes():
    parallel_api_test(TrackingParallelEnv(LOSSY), num_cycles=100)


def test_parallel_seed_test_passes():
    parallel_seed_test(lambda: TrackingParallelEnv(LOSSY), num_cycles=100)


def test_gymnasium_env_checker_passes_on_the_single_robot_view():
    check_env(SingleRobotEnv(LOSSY), skip_render_check=True)


def test_an_episode_is_the_mission_and_every_agent_leaves_at_its_end():
    env = TrackingParallelEnv(LOSSY)
    obs, _ = env.reset(seed=3)
    assert set(obs) == {f"robot_{i}" for i in range(4)}
    assert all(o.shape == (observation_size(3, 3),) for o in obs.values())
    steps = 0
    while env.agents:
        obs, rewards, terminations, truncations, _ = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
        assert len(set(rewards.values())) == 1  # eq. 1 of the team, shared
        assert not any(terminations.values())
    assert steps == LOSSY.steps and all(truncations.values())
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())


def test_observations_hold_the_network_model_neighbours_with_their_age():
    """With memory, some neighbour slots hold reports older than this tick (age > 0)."""
    env = BatchedWorlds(LOSSY.replace(robots=6, arena_size=50.0), 4, max_neighbours=5)
    env.reset(seed=1)
    ages, masks = [], []
    for _ in range(40):
        obs, _, _ = env.step(env.scripted_forces())
        slots = obs[..., 4 + 3 * env.max_targets:-1].reshape(4, 6, 5, 6)
        ages.append(slots[..., 4])
        masks.append(slots[..., 5])
    ages, masks = np.array(ages), np.array(masks)
    assert masks.sum() > 0 and (ages[masks == 1] > 0).any() and (ages[masks == 1] == 0).any()
    assert (ages[masks == 0] == 0).all()


def test_vector_env_is_every_robot_of_every_world():
    env = TrackingVectorEnv(LOSSY.replace(duration=5), batch=3)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (12, env.single_observation_space.shape[0])
    for _ in range(5):
        obs, rewards, terminated, truncated, _ = env.step(env.action_space.sample())
    assert truncated.all() and not terminated.any() and rewards.shape == (12,)
    obs2, rewards, _, truncated, _ = env.step(env.action_space.sample())  # next-step autoreset
    assert not truncated.any() and (rewards == 0).all()
    assert env.world.episode == 1


def test_own_reward_and_coverage_term():
    s = LOSSY.replace(robots=5, targets=6, arena_size=60.0)
    team = BatchedWorlds(s, 2)
    own = BatchedWorlds(s, 2, reward="own")
    cov = BatchedWorlds(s, 2, coverage_weight=1.0)
    for env in (team, own, cov):
        env.reset(seed=2)
    for _ in range(20):
        r_team = team.step(team.scripted_forces())[1].copy()
        r_own = own.step(own.scripted_forces())[1].copy()
        r_cov = cov.step(cov.scripted_forces())[1].copy()
    assert (r_own <= r_team + 1e-12).all() and r_own.sum() > 0  # a robot's share <= the team's
    assert (r_cov > r_team).all()  # the covered share is added


@pytest.mark.parametrize("options, fragment", [
    ({"max_targets": 9}, "max_targets must be an integer in [0, 3], got 9"),
    ({"max_neighbours": -1}, "max_neighbours must be an integer in [0, 3], got -1"),
    ({"reward": "gold"}, "reward must be one of team, own, got 'gold'"),
    ({"coverage_weight": float("nan")}, "coverage_weight must be a finite number >= 0"),
])
def test_bad_options_are_refused_in_one_line(options, fragment):
    with pytest.raises(ConfigError) as err:
        TrackingParallelEnv(LOSSY, **options)
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_bad_scenario_fields_are_refused_as_world_config_does():
    bad = Scenario(robots=4, targets=3, network=NetworkModel(loss=1.5))
    with pytest.raises(ConfigError, match=r"^network.loss must be a probability in \[0, 1\], got 1.5$"):
        TrackingParallelEnv(bad)
