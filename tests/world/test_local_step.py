"""The engine's local step (world.local_step) against its all-pairs step: the same neighbours,
sensed targets, counters and forces, and whole runs equal bit for bit (observation and coverage
series, counters, every recorded position), on random layouts at several n, robots exactly on
cell edges, pairs exactly at cr and robot-target pairs exactly at sr, for every strategy on
perfect, lossy, late, bursty and delay-table disc networks."""

import subprocess
import sys

import numpy as np
import pytest

from metrics.cells import build_grid
from metrics.observation import sensed_targets
from swarm.control import control_force, control_params
from world.config import Scenario, scenario_from_dict
from world.engine import World, initial_world, local_step_applies, run_ideal, run_worlds
from world.local_step import LOCAL_MIN_N, local_force, local_lists, observed_rows_needed
from world.network import COUNTER_NAMES, advance_links, delay_table, known_neighbours, network_params

NETWORKS = {
    "perfect": {},
    "lossy, late": {"loss": 0.3, "latency": 0.1, "jitter": 0.4},
    "bursty": {"burst": {"p_good_to_bad": 0.2, "p_bad_to_good": 0.3}, "latency": 0.2, "jitter": 0.2},
    "delay table": {"delay_table": [0.0, 0.1, 0.3, 0.6], "loss": 0.1},
}
STRATEGIES = ["ldrt", "apf", "sn", "acmommt", "local"]


def layouts(cr, sr, seed=0):
    """(name, robots, targets): random; on the cells' edges; pairs exactly at cr and at sr."""
    rng = np.random.default_rng(seed)
    yield "random", rng.uniform(0, 400, (250, 2)), rng.uniform(0, 400, (200, 2))
    # x0 = y0 = 0 (a robot and a target at the origin): every point on a cell corner
    robot_side = build_grid(np.array([[0.0, 0.0], [300.0, 300.0]]), cr)[2]
    target_side = build_grid(np.array([[0.0, 0.0], [300.0, 300.0]]), sr)[2]
    robots = np.concatenate([[[0.0, 0.0]], rng.integers(0, 10, (200, 2)) * robot_side])
    targets = np.concatenate([[[0.0, 0.0]], rng.integers(0, 20, (200, 2)) * target_side])
    yield "on cell edges", robots, targets
    base = rng.integers(40, 360, (80, 2)).astype(np.float64)  # whole metres: base + cr is exact
    robots = np.concatenate([base, base + [cr, 0.0], base + [0.0, cr]])
    targets = np.concatenate([base + [sr, 0.0], base + [0.0, -sr], base + [-sr, 0.0]])
    yield "pairs exactly at cr and sr", robots, targets


def bits(*values):
    return np.array(values, dtype=np.float64).tobytes()


@pytest.mark.parametrize("network", NETWORKS)
def test_lists_and_forces_are_those_of_all_pairs(network):
    for strategy in STRATEGIES:
        s = scenario_from_dict({"robots": 2, "strategy": strategy, "network": NETWORKS[network]})
        npar, cp, table = network_params(s), control_params(s), delay_table(s)
        cr, sr = s.comm_radius, s.sensing_radius
        for name, robots, targets in layouts(cr, sr):
            robots = np.ascontiguousarray(robots, dtype=np.float64)
            targets = np.ascontiguousarray(targets, dtype=np.float64)
            n, m = len(robots), len(targets)
            vel = np.random.default_rng(1).uniform(-2, 2, (n, 2))
            bad = np.zeros((n, n), dtype=np.bool_)
            known = np.zeros((n, n), dtype=np.bool_)
            arrival = np.zeros((n, n))
            sensed = np.zeros((n, m), dtype=np.bool_)
            all_pairs = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
            local = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
            for t in range(2):
                key = np.uint64(5)
                advance_links(bad, key, t, npar)
                known_neighbours(robots, bad, key, t, npar, table, known, arrival, all_pairs)
                sensed_targets(robots, targets, sr, sensed)
                heard_at, heard, sensed_at, sensed_list = local_lists(robots, targets, bad, key, t, npar, table,
                                                                      local, sr)
                assert list(local) == list(all_pairs), (strategy, name)
                observed = np.zeros(observed_rows_needed(heard_at, sensed_at, cp), dtype=np.bool_)
                nbr, tgt, valid = np.zeros((n, 2)), np.zeros((m, 2)), np.ones(max(n, m), dtype=np.bool_)
                for i in range(n):
                    assert list(heard[heard_at[i]:heard_at[i + 1]]) == list(np.flatnonzero(known[i]))
                    assert list(sensed_list[sensed_at[i]:sensed_at[i + 1]]) == list(np.flatnonzero(sensed[i]))
                    heading = 0.1 * i
                    want = control_force(robots[i], vel[i], robots, known[i], sensed, targets, sensed[i],
                                         heading, cp)
                    got = local_force(i, robots, vel, targets, heard_at, heard, sensed_at, sensed_list,
                                      heading, cp, nbr, tgt, observed, valid)
                    assert bits(*got) == bits(*want), (strategy, name, t, i)
            if name == "pairs exactly at cr and sr":
                assert sensed[:80, :80].diagonal().all()  # exactly at sr: sensed
                if network == "perfect":
                    assert known[:80, 80:160].diagonal().all()  # exactly at cr: heard
            assert all_pairs[COUNTER_NAMES.index("requests_in_range")] > 0


def assert_same_run(a, b, what):
    for field in ("observation_series", "coverage_series", "robot_positions", "target_positions"):
        assert getattr(a, field).tobytes() == getattr(b, field).tobytes(), (what, field)
    for name in COUNTER_NAMES:
        assert list(a.messages[name]) == list(b.messages[name]), (what, name)


@pytest.mark.parametrize("network", NETWORKS)
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_runs_are_those_of_all_pairs_bit_for_bit(strategy, network):
    for n in (7, 40):
        s = scenario_from_dict({"robots": n, "targets": n + 3, "density": 12, "strategy": strategy,
                                "network": NETWORKS[network], "trials": 2, "duration": 30.0, "seed": n})
        assert local_step_applies(s, cells=True) and not local_step_applies(s, cells=False)
        local, all_pairs = run_ideal(s, record=True, cells=True), run_ideal(s, record=True, cells=False)
        assert_same_run(local, all_pairs, (strategy, network, n))
        assert all_pairs.messages["requests_in_range"].sum() > 0
        if strategy != "sn":
            assert not np.array_equal(local.robot_positions[:, 0], local.robot_positions[:, -1])


def hand_made(s: Scenario, robots, targets) -> list[World]:
    """Trial 0's world of ``s`` with the robots and targets put where given."""
    w = initial_world(s, 0)
    return [World(np.ascontiguousarray(robots, dtype=np.float64), w.robot_vel, w.robot_heading,
                  w.robot_turn_rate, np.ascontiguousarray(targets, dtype=np.float64), w.target_vel,
                  w.search_table, w.network_key)]


@pytest.mark.parametrize("strategy", ["ldrt", "sn", "acmommt"])
def test_runs_from_cell_edges_and_exact_ranges_are_those_of_all_pairs(strategy):
    probe = Scenario()
    for name, robots, targets in layouts(probe.comm_radius, probe.sensing_radius, seed=3):
        for network in ("perfect", "lossy, late"):
            s = scenario_from_dict({"robots": len(robots), "targets": len(targets), "arena_size": 400.0,
                                    "strategy": strategy, "network": NETWORKS[network], "duration": 8.0})
            worlds = hand_made(s, robots, targets)
            local = run_worlds(s, worlds, record=True, cells=True)
            all_pairs = run_worlds(s, hand_made(s, robots, targets), record=True, cells=False)
            assert_same_run(local, all_pairs, (strategy, name, network))


def test_which_runs_take_the_local_step():
    big = Scenario(robots=LOCAL_MIN_N, targets=LOCAL_MIN_N)
    assert local_step_applies(big) and not local_step_applies(big.replace(robots=LOCAL_MIN_N - 1))
    assert local_step_applies(big.replace(network=scenario_from_dict({"network": {"loss": 0.2}}).network))
    assert not local_step_applies(big, estimates=True)
    assert not local_step_applies(big.replace(memory=2))
    assert not local_step_applies(big.replace(network=scenario_from_dict({"network": {"radio": "soft"}}).network))
    # where it does not apply, cells=True changes nothing: the all-pairs step runs
    s = Scenario(robots=12, targets=12, memory=2, trials=2, duration=20.0)
    assert_same_run(run_ideal(s, record=True, cells=True), run_ideal(s, record=True, cells=False), "memory 2")


def test_a_large_swarm_holds_no_table_of_all_pairs():
    """n = m = 20,000 on a lossy network: one n x n table of bools would be 400 MB; the local
    step's memory grows with n only (peak resident memory of a fresh process, before and after)."""
    code = ("import resource; from world.config import scenario_from_dict; from world.engine import run_ideal;"
            "s = scenario_from_dict({'robots': 20000, 'targets': 20000, 'density': 12, 'duration': 2.0,"
            " 'network': {'loss': 0.2}});"
            "run_ideal(s.replace(robots=100, targets=100));"
            "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss;"
            "r = run_ideal(s, coverage=False);"
            "assert r.messages['requests_in_range'].sum() > 0;"
            "print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) // 1024)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    grown_mib = int(out.stdout.strip())
    assert grown_mib < 100, f"the run grew the process by {grown_mib} MiB"
