"""The ideal engine: determinism, invariants, SN against geometry, loss against the binomial."""

import hashlib
import math
import subprocess
import sys

import numpy as np
import pytest

from world.config import GilbertElliott, NetworkModel, Scenario
from world.engine import initial_world, run_ideal

SMALL = Scenario(robots=5, targets=4, duration=200, trials=6, seed=7)


def digest(result) -> str:
    h = hashlib.sha256()
    for a in (result.observation_series, result.coverage_series, result.robot_positions,
              result.target_positions):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("strategy", ["ldrt", "apf", "sn"])
def test_same_seed_same_result_bit_for_bit(strategy):
    s = SMALL.replace(strategy=strategy)
    assert digest(run_ideal(s, record=True)) == digest(run_ideal(s, record=True))


def test_different_seeds_differ():
    assert digest(run_ideal(SMALL, record=True)) != digest(run_ideal(SMALL.replace(seed=8), record=True))


def test_same_result_across_processes():
    code = ("import hashlib, numpy as np; from world.config import Scenario; from world.engine import run_ideal;"
            "r = run_ideal(Scenario(robots=5, targets=4, duration=200, trials=6, seed=7), record=True);"
            "h = hashlib.sha256();"
            "[h.update(np.ascontiguousarray(a).tobytes()) for a in (r.observation_series, r.coverage_series,"
            " r.robot_positions, r.target_positions)];"
            "print(h.hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip() == digest(run_ideal(SMALL, record=True))


def test_trial_depends_only_on_its_index():
    whole = run_ideal(SMALL, record=True)
    tail = run_ideal(SMALL.replace(trials=2), record=True, first_trial=4)
    assert np.array_equal(whole.robot_positions[4:], tail.robot_positions)
    assert np.array_equal(whole.observation[4:], tail.observation)


def test_adding_robots_keeps_the_targets():
    a = initial_world(SMALL, 0)
    b = initial_world(SMALL.replace(robots=9), 0)
    assert np.array_equal(a.target_pos, b.target_pos)
    assert np.array_equal(a.robot_pos, b.robot_pos[:5])


def test_robots_respect_arena_and_speed_cap():
    for strategy in ("ldrt", "apf"):
        r = run_ideal(SMALL.replace(strategy=strategy), record=True)
        pos = r.robot_positions
        assert pos.min() >= 0.0 and pos.max() <= 100.0
        step = np.linalg.norm(np.diff(pos, axis=1), axis=-1)
        assert step.max() <= 3.0 + 1e-9
        assert step.max() > 2.9  # they do move at full speed at times


def test_sn_robots_never_move():
    r = run_ideal(SMALL.replace(strategy="sn"), record=True)
    assert np.array_equal(r.robot_positions[:, 0], r.robot_positions[:, -1])


def test_observation_matches_an_independent_recount():
    r = run_ideal(SMALL, record=True)
    robots, targets = r.robot_positions[:, 1:], r.target_positions[:, 1:]
    d = np.linalg.norm(robots[:, :, :, None, :] - targets[:, :, None, :, :], axis=-1)
    observed = (d <= SMALL.sensing_radius).any(axis=2).mean(axis=2)
    assert np.allclose(observed, r.observation_series)
    assert np.allclose(100 * observed.mean(axis=1), r.observation)


def test_sn_observation_matches_the_probability_a_uniform_target_is_covered():
    """SN is interpretation-free: static discs, targets whose long-run position is uniform."""
    s = Scenario(strategy="sn", robots=4, targets=6, trials=100, seed=3, duration=1000)
    r = run_ideal(s, record=True)
    # Independent of metrics.coverage: a fine grid of cell centres per layout.
    g = (np.arange(400) + 0.5) * (100 / 400)
    gx, gy = np.meshgrid(g, g)
    probabilities = []
    for layout in r.robot_positions[:, 0]:
        inside = np.zeros_like(gx, dtype=bool)
        for x, y in layout:
            inside |= (gx - x) ** 2 + (gy - y) ** 2 <= s.sensing_radius**2
        probabilities.append(inside.mean())
    p = 100 * np.mean(probabilities)
    obs = r.observation
    half = 1.984 * obs.std(ddof=1) / math.sqrt(len(obs))
    assert abs(obs.mean() - p) <= half, (obs.mean(), p, half)


def binomial_99(n, p):
    half = 2.576 * math.sqrt(p * (1 - p) / n)
    return p - half, p + half


@pytest.mark.parametrize("loss", [0.2, 0.5])
def test_independent_loss_rate_within_binomial_interval(loss):
    s = SMALL.replace(network=NetworkModel(loss=loss), trials=4)
    m = run_ideal(s).messages
    sent = m["requests_in_range"].sum() + m["responses_sent"].sum()
    lost = m["requests_lost"].sum() + m["responses_lost"].sum()
    lo, hi = binomial_99(sent, loss)
    assert lo <= lost / sent <= hi


def test_loss_reduces_what_robots_know_and_changes_the_run():
    clean = run_ideal(SMALL, record=True)
    lossy = run_ideal(SMALL.replace(network=NetworkModel(loss=0.5)), record=True)
    assert not np.array_equal(clean.robot_positions, lossy.robot_positions)
    assert lossy.messages["responses_sent"].sum() < lossy.messages["requests_in_range"].sum()


def test_bursty_loss_is_bursty():
    ge = GilbertElliott(p_good_to_bad=0.05, p_bad_to_good=0.2, loss_good=0.0, loss_bad=1.0)
    s = SMALL.replace(network=NetworkModel(burst=ge), trials=4)
    m = run_ideal(s).messages
    sent = m["requests_in_range"].sum() + m["responses_sent"].sum()
    lost = m["requests_lost"].sum() + m["responses_lost"].sum()
    stationary_bad = 0.05 / (0.05 + 0.2)
    lo, hi = binomial_99(sent, stationary_bad)
    # Bursts correlate losses, so allow 3x the independent interval around the stationary rate.
    assert stationary_bad - 3 * (stationary_bad - lo) <= lost / sent <= stationary_bad + 3 * (hi - stationary_bad)


def test_latency_makes_responses_late():
    late = SMALL.replace(network=NetworkModel(latency=0.3, decision_time=0.5))
    m = run_ideal(late).messages
    assert m["responses_late"].sum() == m["responses_sent"].sum() > 0  # 0.6 s round trip > 0.5 s
    on_time = SMALL.replace(network=NetworkModel(latency=0.2, jitter=0.1, decision_time=0.5))
    m = run_ideal(on_time).messages
    assert 0 < m["responses_late"].sum() < m["responses_sent"].sum()


# --- memory, late responses and the estimates (issue 9) -------------------------------------

MEMO = Scenario(robots=6, targets=6, duration=200, trials=4, seed=11)


def test_memory_cannot_help_when_nothing_is_ever_heard():
    deaf = MEMO.replace(network=NetworkModel(loss=1.0))
    assert digest(run_ideal(deaf, record=True)) == \
        digest(run_ideal(deaf.replace(memory=10, extrapolate=True), record=True))


def test_responses_one_tick_late_are_wasted_without_memory_and_used_with_it():
    # latency 0.3 s per message: every response arrives 0.6 s after the tick start, after the
    # 0.5 s decision point, and is heard at the next one (age 1).
    late = MEMO.replace(network=NetworkModel(latency=0.3))
    deaf = run_ideal(MEMO.replace(network=NetworkModel(loss=1.0)), record=True)
    forgetful = run_ideal(late, record=True)
    remembering = run_ideal(late.replace(memory=1), record=True, estimates=True)
    assert np.array_equal(forgetful.robot_positions, deaf.robot_positions)  # K = 0: as if lost
    assert not np.array_equal(remembering.robot_positions, forgetful.robot_positions)
    assert np.array_equal(remembering.messages["responses_late"], remembering.messages["responses_sent"])
    # every neighbour a robot uses is a remembered one
    assert np.all(remembering.estimates["remembered"] == remembering.estimates["known"])
    assert np.all(remembering.estimates["known"] > 0)


def test_estimates_on_a_perfect_network_are_the_perfect_values():
    r = run_ideal(MEMO, estimates=True)
    e = r.estimates
    assert np.array_equal(e["known"], e["in_range"]) and np.all(e["in_range"] > 0)
    assert np.array_equal(e["c_robot"], e["c_robot_perfect"])
    assert np.array_equal(e["c_target"], e["c_target_perfect"])
    assert np.all(e["remembered"] == 0)
    # asking for the estimates changes nothing else
    assert np.array_equal(r.observation, run_ideal(MEMO).observation)


def test_estimates_when_nothing_is_heard():
    e = run_ideal(MEMO.replace(network=NetworkModel(loss=1.0)), estimates=True).estimates
    assert np.all(e["known"] == 0) and np.all(e["in_range"] > 0)
    assert np.all(e["c_target"] == 1.0)  # eq. 7's fallback: no robot density


@pytest.mark.parametrize("network", [NetworkModel(), NetworkModel(loss=0.3, latency=0.6)])
def test_acmommt_does_not_read_the_apf_gains(network):
    """The network study runs A-CMOMMT at one gain setting and shows it under both: true only
    while alpha and beta change nothing of it (and they do change LDRT)."""
    base = Scenario(robots=6, targets=6, trials=3, duration=120.0, seed=5, network=network, memory=2)
    runs = {(strategy, beta): run_ideal(base.replace(strategy=strategy, alpha=alpha, beta=beta))
            for strategy in ("acmommt", "ldrt") for alpha, beta in ((0.2, 0.1), (0.15, 1.0))}
    assert np.array_equal(runs["acmommt", 0.1].observation_series, runs["acmommt", 1.0].observation_series)
    assert np.array_equal(runs["acmommt", 0.1].coverage_series, runs["acmommt", 1.0].coverage_series)
    assert not np.array_equal(runs["ldrt", 0.1].observation_series, runs["ldrt", 1.0].observation_series)
