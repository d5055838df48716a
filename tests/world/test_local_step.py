"""The engine's local step (world.local_step) against its all-pairs step: the same neighbours,
sensed targets, counters and forces, and whole runs equal bit for bit (observation and coverage
series, counters, every recorded position), on random layouts at several n, robots exactly on
cell edges, pairs exactly at cr and robot-target pairs exactly at sr, for every strategy on
perfect, lossy, late, bursty and delay-table disc networks; and with memory (1, 3, 10: the
reports and the late queue as lists), extrapolation, forget_unanswered, predictive tracking and
the soft radio (its pairs beyond world.network.radio_reach never drawn: no message of the
all-pairs runs over such a pair is received, or the counters would differ)."""

import subprocess
import sys

import numpy as np
import pytest

from metrics.cells import build_grid
from metrics.observation import sensed_targets
from swarm.control import control_force, control_params
from world.config import Scenario, scenario_from_dict
from world.engine import World, initial_world, local_step_applies, run_ideal, run_worlds
from world.inflight import empty_late_lists, empty_queue, hold_late, hold_late_lists, release_due, release_due_lists
from world.local_step import LOCAL_MIN_N, local_force, local_lists, observed_rows_needed
from world.network import (
    COUNTER_NAMES,
    REQUEST,
    REQUEST_RADIO,
    SOFT_EPSILON,
    advance_links,
    delay_table,
    known_neighbours,
    network_params,
    radio_reach,
    reception_probability,
)
from world.seeding import draw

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
    assert local_step_applies(big.replace(memory=2))
    assert local_step_applies(big.replace(network=scenario_from_dict({"network": {"radio": "soft"}}).network))
    assert not local_step_applies(big, estimates=True)
    assert not local_step_applies(big.replace(memory=2), cells=False)


# Memory, extrapolation, the forget rule, latency (both delay models), bursts and the soft radio,
# each with something late, lost or beyond cr to remember.
MEMORY_CASES = {
    "memory 1, late": {"memory": 1, "network": {"latency": 0.2, "jitter": 0.4}},
    "memory 3, loss 0.3": {"memory": 3, "network": {"loss": 0.3}},
    "memory 3, exponential delays, extrapolation": {
        "memory": 3, "extrapolate": True,
        "network": {"loss": 0.1, "latency": 0.1, "jitter": 0.4, "delay_model": "exponential"}},
    "memory 3, forget_unanswered": {"memory": 3, "forget_unanswered": True,
                                    "network": {"loss": 0.2, "latency": 0.2, "jitter": 0.3}},
    "memory 10, bursty, late": {"memory": 10, "extrapolate": True, "network": {
        "burst": {"p_good_to_bad": 0.2, "p_bad_to_good": 0.3}, "latency": 0.2, "jitter": 0.2}},
    "memory 10, delay table, forget": {"memory": 10, "forget_unanswered": True,
                                       "network": {"delay_table": [0.0, 0.1, 0.3, 0.6], "loss": 0.1}},
    "soft radio": {"network": {"radio": "soft"}},
    "soft radio, memory 3, late, lossy": {"memory": 3, "extrapolate": True, "network": {
        "radio": "soft", "radio_width": 5.0, "loss": 0.1, "latency": 0.2, "jitter": 0.3,
        "delay_model": "exponential"}},
}
ALL_STRATEGIES = [*STRATEGIES, "random"]


@pytest.mark.parametrize("case", MEMORY_CASES)
@pytest.mark.parametrize("strategy", ALL_STRATEGIES)
def test_runs_with_memory_and_the_soft_radio_are_those_of_all_pairs_bit_for_bit(strategy, case):
    fields = MEMORY_CASES[case]
    for n in (7, 30):
        s = scenario_from_dict({"robots": n, "targets": n + 3, "density": 12, "strategy": strategy,
                                "trials": 2, "duration": 30.0, "seed": n, **fields})
        local, all_pairs = run_ideal(s, record=True, cells=True), run_ideal(s, record=True, cells=False)
        assert_same_run(local, all_pairs, (strategy, case, n))
        if "latency" in fields["network"]:
            assert all_pairs.messages["responses_late"].sum() > all_pairs.messages["responses_too_old"].sum()
    if strategy == "ldrt" and fields.get("memory", 0) > 0:  # what the memory keeps changes the run
        forgetful = run_ideal(s.replace(memory=0, extrapolate=False, forget_unanswered=False), record=True,
                              cells=True)
        assert forgetful.robot_positions.tobytes() != local.robot_positions.tobytes()


@pytest.mark.parametrize("memory", [0, 3])
def test_predictive_tracking_on_the_local_step_is_that_of_all_pairs(memory):
    for network in ({"loss": 0.3, "latency": 0.2, "jitter": 0.4}, {"radio": "soft"}, {}):
        s = scenario_from_dict({"robots": 30, "targets": 40, "density": 12, "strategy": "acmommt",
                                "predictive_tracking": True, "memory": memory, "trials": 2, "duration": 40.0,
                                "network": network})
        local, all_pairs = run_ideal(s, record=True, cells=True), run_ideal(s, record=True, cells=False)
        assert_same_run(local, all_pairs, (memory, network))
        plain = run_ideal(s.replace(predictive_tracking=False), record=True, cells=True)
        assert plain.robot_positions.tobytes() != local.robot_positions.tobytes()


@pytest.mark.parametrize("fields", [
    {"memory": 3, "forget_unanswered": True, "extrapolate": True,
     "network": {"loss": 0.2, "latency": 0.1, "jitter": 0.5, "delay_model": "exponential"}},
    {"memory": 3, "strategy": "acmommt", "predictive_tracking": True,
     "network": {"radio": "soft", "loss": 0.1, "latency": 0.2, "jitter": 0.3}},
])
def test_three_hundred_robots_with_memory_on_the_local_step_are_those_of_all_pairs(fields):
    s = scenario_from_dict({"robots": 300, "targets": 300, "density": 12, "trials": 1, "duration": 25.0,
                            "seed": 11, **fields})
    assert local_step_applies(s)
    assert_same_run(run_ideal(s, record=True), run_ideal(s, record=True, cells=False), fields)


def test_the_soft_radio_reach_is_where_reception_falls_below_epsilon():
    p = network_params(scenario_from_dict({"network": {"radio": "soft", "radio_width": 3.0}}))
    reach = radio_reach(p)
    assert reach == pytest.approx(30.0 + 3.0 * np.log(1e9 - 1.0))  # 92.2 m
    assert reception_probability(reach, p) == pytest.approx(SOFT_EPSILON, rel=1e-6)
    assert all(reception_probability(reach + d, p) < SOFT_EPSILON for d in (1e-6, 1.0, 10.0, 1000.0))
    disc = network_params(Scenario())
    assert radio_reach(disc) == disc.comm_radius


def test_reception_without_the_exponential_is_the_probability_test():
    """world.network.received's shortcuts (1/2 at cr, the bounds 2, 5 and 10 widths beyond)
    decide as u < reception_probability does, at and around every bound."""
    from world.network import received

    p = network_params(scenario_from_dict({"network": {"radio": "soft", "radio_width": 3.0}}))
    rng = np.random.default_rng(4)
    distances = [30.0 + k * 3.0 + e for k in (0.0, 2.0, 5.0, 10.0) for e in (-1e-12, 0.0, 1e-12, 0.5)]
    distances += list(rng.uniform(0.0, radio_reach(p) + 10.0, 300))
    for d in distances:
        prob = reception_probability(d, p)
        draws = [prob, np.nextafter(prob, 0.0), np.nextafter(prob, 1.0), prob * (1 + 1e-9), 0.5, 0.0]
        for u in [*draws, *rng.uniform(0.0, 1.0, 50), *rng.uniform(0.0, 2 * prob, 50)]:
            assert received(u, d, p) == (u < prob), (d, u)


@pytest.mark.parametrize("case", ["soft radio", "soft radio, memory 3, late, lossy"])
def test_no_request_beyond_the_soft_reach_is_received_in_the_test_runs(case):
    """The draws the local step skips: every request between robots beyond radio_reach in the
    all-pairs runs above (recorded positions of each tick) is lost, by its loss draw or its
    reception draw, as the local step counts it."""
    beyond = 0
    for n in (7, 30):
        s = scenario_from_dict({"robots": n, "targets": n + 3, "density": 12, "trials": 2, "duration": 30.0,
                                "seed": n, **MEMORY_CASES[case]})
        p = network_params(s)
        reach = radio_reach(p)
        run = run_ideal(s, record=True, cells=False)
        for trial in range(s.trials):
            key = np.uint64(initial_world(s, trial).network_key)
            for t in range(s.steps):
                pos = run.robot_positions[trial, t]
                d = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(axis=2))
                for i, j in zip(*np.nonzero(d > reach), strict=True):
                    beyond += 1
                    lost = p.loss > 0.0 and draw(key, t, i, j, REQUEST) < p.loss
                    assert lost or draw(key, t, i, j, REQUEST_RADIO) >= reception_probability(d[i, j], p)
    assert beyond > 1000  # the arena is wider than the reach: many pairs were never drawn


def test_the_late_queue_as_lists_holds_what_the_table_holds_and_grows():
    s = scenario_from_dict({"robots": 2, "memory": 4, "network": {"latency": 0.3, "jitter": 2.0}})
    p, horizon, n = network_params(s), 4, 40
    rng = np.random.default_rng(2)
    q_sent, q_delay = empty_queue(n, horizon)
    queue = empty_late_lists(horizon, 1)  # far too small: it has to grow
    for t in range(30):
        pairs = rng.integers(0, n, (300, 2))
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
        arrival = rng.uniform(0.5, 5.0, len(pairs))
        offsets = np.searchsorted(pairs[:, 0], np.arange(n + 1)).astype(np.int64)
        sent, unused = np.full((n, n), -1, dtype=np.int64), np.zeros((n, n))
        heard = release_due(q_sent, q_delay, t, sent, unused)
        due_at, due_from, due_sent = release_due_lists(queue, t, n)
        listed = np.full((n, n), -1, dtype=np.int64)
        for i in range(n):
            for e in range(due_at[i], due_at[i + 1]):
                listed[i, due_from[e]] = max(listed[i, due_from[e]], due_sent[e])
        assert np.array_equal(listed, sent), t
        assert len(due_from) >= heard
        for (i, j), a in zip(pairs, arrival, strict=True):
            hold_late(q_sent, q_delay, i, j, t, a, horizon, p)
        queue = hold_late_lists(queue, offsets, np.ascontiguousarray(pairs[:, 1]), arrival, t, horizon, p)
    assert queue[0].shape[1] > 100


@pytest.mark.parametrize("fields", ["'network': {'loss': 0.2}",
                                    "'memory': 3, 'network': {'loss': 0.2, 'latency': 0.3, 'jitter': 0.4}",
                                    "'memory': 3, 'network': {'radio': 'soft'}"])
def test_a_large_swarm_holds_no_table_of_all_pairs(fields):
    """n = m = 20,000 on a lossy network (with memory and latency, and on the soft radio): one
    n x n table of bools would be 400 MB; the local step's memory grows with n only (peak resident
    memory of a fresh process, before and after)."""
    code = ("import resource; from world.config import scenario_from_dict; from world.engine import run_ideal;"
            "s = scenario_from_dict({'robots': 20000, 'targets': 20000, 'density': 12, 'duration': 4.0,"
            f" {fields}}});"
            "run_ideal(s.replace(robots=100, targets=100));"
            "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss;"
            "r = run_ideal(s, coverage=False);"
            "assert r.messages['requests_in_range'].sum() > 0;"
            "print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) // 1024)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    grown_mib = int(out.stdout.strip())
    assert grown_mib < 100, f"the run grew the process by {grown_mib} MiB"


@pytest.mark.slow
@pytest.mark.timeout(240)
async def test_three_hundred_networked_robots_with_memory_latency_and_the_soft_radio_equal_the_local_step():
    """The networked engine on its virtual clock (broker and agents over real Zenoh sessions)
    against run_ideal, which takes the local step at n = 300: memory 3, latency and the soft
    radio; trajectories, metric series and message counters bit for bit."""
    from runtime.local import run_in_process

    s = scenario_from_dict({"robots": 300, "targets": 300, "density": 12, "seed": 5, "duration": 40.0,
                            "memory": 3, "extrapolate": True,
                            "network": {"radio": "soft", "loss": 0.1, "latency": 0.2, "jitter": 0.3}})
    assert local_step_applies(s)
    broker = await run_in_process(s, robots_per_node=50, join_timeout=60.0, step_timeout=120.0)
    ideal = run_ideal(s, record=True)
    (trial,) = broker.trials
    assert trial.robot_positions.tobytes() == ideal.robot_positions[0].tobytes()
    assert trial.target_positions.tobytes() == ideal.target_positions[0].tobytes()
    assert trial.observation_series.tobytes() == ideal.observation_series[0].tobytes()
    assert trial.coverage_series.tobytes() == ideal.coverage_series[0].tobytes()
    for c, name in enumerate(COUNTER_NAMES):
        assert int(trial.counters[c]) == int(ideal.messages[name][0]), name
    assert ideal.messages["responses_late"][0] > ideal.messages["responses_too_old"][0]
