"""Scenario validation: every bad value is named with what is allowed."""

import pytest

from world.config import ConfigError, Scenario, scenario_from_dict, validate


@pytest.mark.parametrize("changes, fragment", [
    ({"robots": 0}, "robots must be an integer in [1,"),
    ({"targets": -1}, "targets must be"),
    ({"sensing_radius": -5.0}, "sensing_radius must be > 0"),
    ({"comm_radius": 500.0}, "comm_radius must be at most the arena diagonal"),
    ({"strategy": "greedy"}, "strategy must be one of ldrt, apf, sn"),
    ({"search_wall": "bounce"}, "search_wall must be one of stay, reflect, got 'bounce'"),
    ({"dt": 0.0}, "dt must be > 0"),
    ({"duration": 10.5}, "whole multiple of dt"),
    ({"alpha": float("nan")}, "alpha must be a finite number"),
    ({"trials": 0}, "trials must be"),
    ({"seed": -3}, "seed must be an integer"),
    ({"memory": -1}, "memory must be an integer number of ticks in [0, 1000]"),
    ({"memory": 5000}, "memory must be an integer number of ticks in [0, 1000]"),
    ({"network": {"radio": "cone"}}, "network.radio must be one of disc, soft"),
    ({"network": {"radio_width": 0.0}}, "network.radio_width must be > 0"),
    ({"network": {"command_loss": 1.5}}, "network.command_loss must be a probability"),
    ({"network": {"delay_table": [0.1]}}, "network.delay_table must be empty or hold 2 to"),
    ({"network": {"delay_table": [0.3, 0.1]}}, "network.delay_table must be non-decreasing"),
    ({"network": {"delay_table": [-0.1, 0.1]}}, "network.delay_table entries must be >= 0"),
])
def test_bad_values_are_named(changes, fragment):
    with pytest.raises(ConfigError, match=None) as err:
        scenario_from_dict(changes)
    assert fragment in str(err.value)
    assert "\n" not in str(err.value)


def test_bad_network_values():
    with pytest.raises(ConfigError, match=r"network.loss must be a probability in \[0, 1\]"):
        scenario_from_dict({"network": {"loss": 1.5}})
    with pytest.raises(ConfigError, match="network.decision_time"):
        scenario_from_dict({"network": {"decision_time": 2.0}})
    with pytest.raises(ConfigError, match="network.burst.p_bad_to_good"):
        scenario_from_dict({"network": {"burst": {"p_good_to_bad": 0.1, "p_bad_to_good": -1}}})


def test_unknown_and_mistyped_keys_are_rejected():
    with pytest.raises(ConfigError, match="unknown field `robot`"):
        scenario_from_dict({"robot": 3})
    with pytest.raises(ConfigError, match="Expected `int`"):
        scenario_from_dict({"robots": "many"})


def test_defaults_are_valid_and_derived_counts():
    s = validate(Scenario())
    assert s.steps == 1000
    assert s.search_leg_steps == 10
    assert s.replace(duration=20, dt=0.5).steps == 40


def test_loss_and_burst_together_are_refused_not_silently_ignored():
    with pytest.raises(ConfigError, match="network.loss must be 0 when network.burst is set"):
        scenario_from_dict({"network": {"loss": 0.2, "burst": {"p_good_to_bad": 0.1}}})
    assert scenario_from_dict({"network": {"burst": {"p_good_to_bad": 0.1}}}).network.loss == 0.0


def test_an_arena_too_large_to_compute_in_is_refused():
    with pytest.raises(ConfigError, match="arena_size must be at most 1e\\+09 m, got 1e\\+308"):
        scenario_from_dict({"arena_size": 1e308})
    assert scenario_from_dict({"arena_size": 1e9}).arena_size == 1e9


def test_memory_need_grows_with_what_the_engines_allocate():
    from metrics.coverage import work_rows
    from world.config import BROKER_TABLES, COVERAGE_CELLS, COVERAGE_SCRATCH, PAIR_TABLES, check_memory, memory_need

    small = memory_need(Scenario(), "ideal", trials_at_once=50, threads=2)
    assert sum(small.values()) < 2**20
    assert small[COVERAGE_SCRATCH] == work_rows.py_func(6) * 48  # all pairs (one trial): ~96 n^2 reserved
    # memory 0 on the disc radio: the local step from 64 robots on, no n x n table at all
    big = memory_need(Scenario(robots=20_000, trials=50), "ideal", trials_at_once=50, threads=2)
    assert big[PAIR_TABLES] == 0
    # memory 2 on the local step: still no n x n table
    remembering = Scenario(robots=20_000, trials=50, memory=2)
    assert memory_need(remembering, "ideal", trials_at_once=50, threads=2)[PAIR_TABLES] == 0
    # the all-pairs step (estimates, memory 2): 27 bytes a pair, the in-flight queue 16 per pair and state
    tables = memory_need(remembering, "ideal", trials_at_once=50, threads=2, estimates=True)[PAIR_TABLES]
    assert tables == 2 * ((27 + 16 * 3) * 20_000**2 + 2 * 20_000 * 6)
    # cell lists from metrics.coverage.CELL_MIN_N on: O(n) whatever the discs overlap (in the
    # 100 m arena every disc overlaps a quarter of the others)
    assert big[COVERAGE_CELLS] == 2 * (8 * (4 * 20_000 + 1) + 40 * 20_000 + 48 * 16)
    dense = scenario_from_dict({"robots": 20_000, "targets": 20_000, "density": 12, "trials": 50})
    assert memory_need(dense, "ideal", trials_at_once=50, threads=2)[COVERAGE_CELLS] == big[COVERAGE_CELLS]
    broker = memory_need(scenario_from_dict({"robots": 100_000, "network": {"radio": "soft"}}), "networked")
    assert broker[BROKER_TABLES] > 800 * 2**30  # every pair within reach of the soft radio
    long = memory_need(Scenario(trials=10**6, duration=1e7), "ideal", trials_at_once=10**6)
    assert long["the per-step observation and coverage series"] == 16 * 10**13
    recorded = memory_need(Scenario(duration=1e7), "networked", recorded_states=10**7 + 1)
    assert recorded["the recorded trajectories"] == (10**7 + 1) * 12 * 16

    check_memory(Scenario(), "ideal", available=2**30, total=2**30)
    check_memory(dense, "ideal", available=8 * 2**30, trials_at_once=50, threads=2)
    with pytest.raises(ConfigError, match=r"needs about 57.5 GiB of memory, mostly the n x n tables of each "
                                          r"running trial \(20000 robots, 6 targets, 1000 steps\), and 8.0 GiB "
                                          r"is available"):
        check_memory(Scenario(robots=20_000, trials=50, memory=2), "ideal", available=8 * 2**30,
                     trials_at_once=50, threads=2, estimates=True)
    # on the local step, 20,000 robots in the 100 m arena each hear about 5,700: lists, not tables
    with pytest.raises(ConfigError, match=r"mostly the rows and neighbour lists of each running trial"):
        check_memory(Scenario(robots=20_000, trials=50, memory=2), "ideal", available=8 * 2**30,
                     trials_at_once=50, threads=2)
    with pytest.raises(ConfigError, match=r"reserves about 0.0 GiB of memory, mostly the coverage scratch "
                                          r"of about 96 n\^2 .* more than this machine's 0.0 GiB"):
        check_memory(Scenario(robots=120), "ideal", available=2**30, total=2**20)
    with pytest.raises(ConfigError, match=r"needs about 385.7 GiB of memory, mostly the broker's n x n tables "
                                          r"and pair lists .* and 22.0 GiB is available"):
        check_memory(Scenario(robots=100_000), "networked", available=22 * 2**30)


def test_density_sizes_the_arena_for_the_robot_count():
    # n = m = 12 in the paper's 100 m arena is density 12; 1000 robots at it need a 912.87 m arena.
    assert scenario_from_dict({"robots": 12, "targets": 12, "density": 12}).arena_size == 100.0
    big = scenario_from_dict({"robots": 1000, "targets": 1000, "density": 12.0})
    assert big.arena_size == pytest.approx(912.870929175, rel=1e-11)
    assert big.robot_density == pytest.approx(12.0, rel=1e-12)
    assert scenario_from_dict({"density": 6}).arena_size == 100.0  # the default 6 robots
    assert Scenario().robot_density == 6.0


@pytest.mark.parametrize("data, fragment", [
    ({"density": 0}, "density must be > 0"),
    ({"density": -3.0}, "density must be > 0"),
    ({"density": float("inf")}, "density must be a finite number"),
    ({"density": "12"}, "density must be a number > 0"),
    ({"density": True}, "density must be a number > 0"),
    ({"density": 12, "arena_size": 100.0}, "give density or arena_size, not both"),
    # The arena it gives breaks another rule: the message says where the arena came from.
    ({"density": 1000}, "sensing_radius must be at most the arena diagonal"),
    ({"density": 1000}, "(arena_size 7.74597 m from density 1000 robots per 100 x 100 m with 6 robots)"),
])
def test_bad_densities_are_one_line(data, fragment):
    with pytest.raises(ConfigError) as err:
        scenario_from_dict(data)
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_a_delay_table_or_the_soft_radio_makes_the_network_imperfect():
    assert Scenario().network.is_perfect
    assert not scenario_from_dict({"network": {"radio": "soft"}}).network.is_perfect
    assert scenario_from_dict({"network": {"delay_table": [0.0, 0.25]}}).network.is_perfect
    assert not scenario_from_dict({"network": {"delay_table": [0.0, 0.26]}}).network.is_perfect
