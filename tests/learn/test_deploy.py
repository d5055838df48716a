"""A learned policy deployed unchanged as Zenoh agents: on the virtual clock the networked run
equals the environment's rollout bit for bit (real broker and agent sessions over Zenoh): in one
process, with the agents as OS processes of their own (``launch.py --policy``), and with the
broker and the agents on separate hosts (network namespaces, ``launch.py agent --policy``)."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from learn.batch import BatchedWorlds
from runtime.local import run_in_process
from runtime.robot import warm_up_policy
from swarm.features import observation_size
from swarm.policy import new_policy, parameter_count, save_policy
from tests.runtime.missions import LAUNCH, QUIET, ROOT, load_record
from world.config import NetworkModel, Scenario
from world.network import COUNTER_NAMES

# The scenario of the process tests, as launch.py flags and as the Scenario they make
FLAGS = ["--robots", "5", "--targets", "4", "--duration", "60", "--trials", "2", "--seed", "9",
         "--loss", "0.3", "--latency", "0.2", "--jitter", "0.4", "--memory", "3", "--extrapolate"]
LOSSY = Scenario(robots=5, targets=4, duration=60.0, trials=2, seed=9,
                 network=NetworkModel(loss=0.3, latency=0.2, jitter=0.4), memory=3, extrapolate=True)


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


def random_policy():
    sizes = [observation_size(3, 3), 12, 2]
    return new_policy(sizes, "tanh", 3, 3, np.random.default_rng(1).normal(0, 0.6, parameter_count(sizes)))


@pytest.mark.timeout(180)
@pytest.mark.parametrize("network, memory", [(NetworkModel(), 0),
                                             (NetworkModel(loss=0.3, latency=0.2, jitter=0.4), 3)],
                         ids=["perfect", "loss-latency-memory"])
async def test_networked_policy_equals_the_env_rollout_bit_for_bit(network, memory):
    s = Scenario(robots=5, targets=4, duration=60.0, trials=2, seed=9, network=network, memory=memory,
                 extrapolate=memory > 0)
    policy = random_policy()
    track, team, counters = env_rollout(s, policy)
    warm_up_policy(policy)  # compiled before the broker's step timeout starts counting
    broker = await run_in_process(s, robots_per_node=2, policy=policy)
    assert np.ptp(track[..., 0]) > 1.0  # the policy moves the robots
    for k, r in enumerate(broker.trials):
        np.testing.assert_array_equal(r.robot_positions, track[k])
        np.testing.assert_array_equal(r.observation_series, team[k])
        for c in range(counters.shape[1]):
            assert int(r.counters[c]) == int(counters[k, c])


@pytest.mark.timeout(180)
def test_launch_policy_with_agent_processes_equals_the_env_rollout(tmp_path):
    """``launch.py --policy FILE``: a broker process and three agent processes (two robots each
    at most) on this host; each trial's eq. 1 and message counts are the environment's."""
    policy = random_policy()
    save_policy(tmp_path / "policy.npz", policy)
    _, team, counters = env_rollout(LOSSY, policy)
    done = subprocess.run([sys.executable, LAUNCH, "--policy", str(tmp_path / "policy.npz"), *FLAGS,
                           "--agents-per-process", "2", "--out", str(tmp_path / "run"), "--json",
                           "--no-progress", "--no-snapshot"],
                          capture_output=True, text=True, timeout=150, env=QUIET, cwd=str(ROOT))
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout)
    assert summary["status"] == "complete" and summary["deterministic"]
    assert summary["nodes"] == 3  # agent processes
    assert summary["messages"]["invalid"] == 0
    with open(tmp_path / "run" / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    for k, row in enumerate(rows):
        assert float(row["observation"]) == 100.0 * float(team[k].mean())
        for c, name in enumerate(COUNTER_NAMES):
            assert int(row[name]) == int(counters[k, c]), name
    assert counters[:, COUNTER_NAMES.index("responses_late")].sum() > 0


@pytest.mark.timeout(180)
def test_a_policy_agent_on_another_host_equals_the_env_rollout(netns_lab, missions, tmp_path):
    """The broker on one lab host, ``launch.py agent --policy FILE`` for every robot on another:
    the recorded trajectories, eq. 1 per state and message counts are the environment's, bit for
    bit, and the broker dropped nothing as invalid."""
    policy = random_policy()
    save_policy(tmp_path / "policy.npz", policy)
    track, team, counters = env_rollout(LOSSY, policy)
    lab = netns_lab(["broker", "agents"])
    endpoint = f"tcp/{lab['broker'].address}:7447"
    broker = missions.broker(endpoint, FLAGS, tmp_path / "hosts", "--record-trials", "2", host=lab["broker"])
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    agent = missions.agent(endpoint, "0-4", "--policy", str(tmp_path / "policy.npz"), host=lab["agents"])
    summary = broker.summary()
    assert broker.wait(30) == 0 and agent.wait(10) == 0
    assert summary["status"] == "complete" and summary["messages"]["invalid"] == 0
    record = load_record(tmp_path / "hosts.npz")
    assert np.ptp(track[..., 0]) > 1.0  # the policy moves the robots
    for k in range(2):
        np.testing.assert_array_equal(record[f"t{k}_robot_positions"], track[k])
        np.testing.assert_array_equal(record[f"t{k}_observation_series"], team[k])
        np.testing.assert_array_equal(record[f"t{k}_counters"][:len(COUNTER_NAMES)], counters[k])
