"""The observation row: its slots hold the nearest rows in (squared distance, row) order, as the
layout documents, whatever the ties; and worlds stepped on numba's threads step the same."""

import numpy as np
import pytest

from learn.batch import BatchedWorlds
from swarm.features import NEIGHBOUR_COLUMNS, TARGET_COLUMNS, feature_params, observation_size, robot_features
from world.config import ConfigError, NetworkModel, Scenario


def reference_slots(x, y, pos, mask, k):
    """The documented choice, by sorting: masked rows by (d2, row), the first k."""
    d2 = [((pos[j, 0] - x) ** 2 + (pos[j, 1] - y) ** 2, j) for j in range(len(pos)) if mask[j]]
    return [j for _, j in sorted(d2)[:k]]


@pytest.mark.parametrize("seed", range(30))
def test_slots_are_the_nearest_rows_ties_to_the_lower_row(seed):
    rng = np.random.default_rng(seed)
    s = Scenario(robots=9, targets=8)
    kt, kr = int(rng.integers(0, 9)), int(rng.integers(0, 9))
    fp = feature_params(s, kt, kr)
    x, y = 50.0, 50.0
    # a coarse grid of offsets: many rows at the same distance (ties) and at the same place
    targets = x + rng.integers(-3, 4, (8, 2)) * 5.0
    neighbours = x + rng.integers(-3, 4, (9, 2)) * 5.0
    tmask, nmask = rng.random(8) < 0.7, rng.random(9) < 0.7
    vel = rng.normal(0, 1, (9, 2))
    ages = rng.integers(0, 4, 9)
    out = np.full(observation_size(kt, kr), np.nan)
    robot_features(x, y, 1.0, -1.0, targets, tmask, neighbours, vel, ages, nmask, 7, fp, out)
    got = out[4:4 + TARGET_COLUMNS * kt].reshape(kt, TARGET_COLUMNS)
    want = reference_slots(x, y, targets, tmask, kt)
    for slot, j in enumerate(want):
        assert got[slot, 0] == (targets[j, 0] - x) / fp.sensing_radius
        assert got[slot, 1] == (targets[j, 1] - y) / fp.sensing_radius
        assert got[slot, 2] == 1.0
    assert (got[len(want):] == 0).all()
    rows = out[4 + TARGET_COLUMNS * kt:-1].reshape(kr, NEIGHBOUR_COLUMNS)
    want = reference_slots(x, y, neighbours, nmask, kr)
    for slot, j in enumerate(want):
        assert rows[slot, 0] == (neighbours[j, 0] - x) / fp.comm_radius
        assert rows[slot, 2] == vel[j, 0] / fp.max_speed
        assert rows[slot, 4] == ages[j] / fp.age_scale
        assert rows[slot, 5] == 1.0
    assert (rows[len(want):] == 0).all()
    assert out[-1] == 7 / fp.steps and not np.isnan(out).any()


def rollout(env, ticks):
    env.reset(seed=4)
    obs, team = [], []
    for _ in range(ticks):
        o, _, _ = env.step(env.scripted_forces())
        obs.append(o.copy())
        team.append(env.team.copy())
    return np.array(obs), np.array(team), env.state.robot_pos.copy(), env.counters.copy()


def test_worlds_stepped_on_threads_are_the_same_bit_for_bit():
    s = Scenario(robots=6, targets=5, duration=40, network=NetworkModel(loss=0.3, latency=0.2, jitter=0.4),
                 memory=2, extrapolate=True)
    one = rollout(BatchedWorlds(s, 7), 40)
    threads = rollout(BatchedWorlds(s, 7, threads=True), 40)
    for a, b in zip(one, threads, strict=True):
        assert np.array_equal(a, b)
    assert one[3].sum() > 0


def test_bad_threads_is_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"^threads must be True, False or None \(from 64 worlds on\), got 2$"):
        BatchedWorlds(Scenario(), 2, threads=2)
