"""Tests for experiments/sweep.py: grids, ids, and errors that name the file, line and key."""

import re

import pytest

from experiments.sweep import SweepError, configuration_id, load_sweep, parse_sweep

GOOD = """\
name = "demo"
title = "a demo"
strategies = ["ldrt", "apf"]
trials = 7
seed = 11

[base]
duration = 20.0

[base.network]
loss = 0.1

[[axis]]
robots  = [2, 4, 6]
targets = [3, 5, 7]

[[axis]]
sensing_radius = [10.0, 20.0]

[[plot]]
metric = "coverage"
x = "robots"
file = "demo.png"
"""


def test_grid_is_axes_crossed_keys_zipped_times_strategies():
    sweep = parse_sweep(GOOD, "demo.toml")
    assert sweep.name == "demo" and sweep.axis_keys == ("robots", "targets", "sensing_radius")
    assert len(sweep.configurations) == 3 * 2 * 2
    pairs = {(c.scenario.robots, c.scenario.targets) for c in sweep.configurations}
    assert pairs == {(2, 3), (4, 5), (6, 7)}  # zipped, never crossed
    radii = {c.scenario.sensing_radius for c in sweep.configurations}
    assert radii == {10.0, 20.0}
    for c in sweep.configurations:
        assert c.scenario.trials == 7 and c.scenario.seed == 11
        assert c.scenario.duration == 20.0 and c.scenario.network.loss == 0.1
        assert c.scenario.strategy == c.strategy
        assert c.point == {"robots": c.scenario.robots, "targets": c.scenario.targets,
                           "sensing_radius": c.scenario.sensing_radius}
    assert len({c.id for c in sweep.configurations}) == len(sweep.configurations)


def test_ids_are_stable_and_depend_only_on_what_is_computed(tmp_path):
    a = parse_sweep(GOOD, "a.toml")
    b = parse_sweep(GOOD.replace('name = "demo"', 'name = "other"'), "b.toml")
    assert [c.id for c in a.configurations] == [c.id for c in b.configurations]
    c = parse_sweep(GOOD, "a.toml", trials=8)
    assert all(x.scenario.trials == 8 for x in c.configurations)
    assert not {x.id for x in a.configurations} & {x.id for x in c.configurations}
    first = a.configurations[0]
    assert configuration_id(first.scenario, record=True) != first.id


def test_load_sweep_reads_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(GOOD)
    assert len(load_sweep(path).configurations) == 12
    with pytest.raises(SweepError, match=r"missing\.toml: cannot read the sweep file"):
        load_sweep(tmp_path / "missing.toml")


def test_the_paper_sets_load(tmp_path):
    from experiments.reproduce import paper_sweep_files, sensitivity_sweep_files

    files = paper_sweep_files() + sensitivity_sweep_files()
    names = [load_sweep(f).name for f in files]
    assert {"fig2-4", "fig5-6", "fig7", "fig8", "fig9"} <= set(names)
    assert len(names) == len(set(names))


# (text to replace, replacement, line the error must name, text the error must contain)
MALFORMED = [
    ("duration = 20.0", "duraton = 20.0", 8, "unknown key 'duraton' in [base]"),
    ("loss = 0.1", "los = 0.1", 11, "unknown key 'los' in [base.network]"),
    ("loss = 0.1", "loss = 1.5", 11, "network.loss must be a probability"),
    ("duration = 20.0", "duration = -3.0", 8, "duration must be > 0"),
    ("targets = [3, 5, 7]", "targets = [3, 5]", 15, "targets in [[axis]] 1: has 2 values"),
    ("targets = [3, 5, 7]", "targets = [3, 0, 7]", 15, "targets must be an integer in [1,"),
    ("robots  = [2, 4, 6]", "robots  = [2, 4.5, 6]", 14, "robots in [[axis]] 1: Expected `int`, got `float`"),
    ("sensing_radius = [10.0, 20.0]", "sensing_radius = 12.0", 18, "must be a non-empty list"),
    ("sensing_radius = [10.0, 20.0]", "seed = [1, 2]", 18, "'seed' is set once for the sweep"),
    ("sensing_radius = [10.0, 20.0]", "robots = [1, 2]", 18, "'robots' is already set in [[axis]] 1"),
    ('x = "robots"', 'x = "robot"', 22, "x in [[plot]] 1 must be one of the axis keys"),
    ('metric = "coverage"', 'metric = "cover"', 21, "metric in [[plot]] 1: Invalid enum value 'cover'"),
    ('metric = "coverage"', 'metrc = "coverage"', 21, "unknown key 'metrc' in [[plot]] 1"),
    ('file = "demo.png"', 'file = "../demo.png"', 23, "must be a plain name ending in .png"),
    ("trials = 7", "trails = 7", 4, "unknown key 'trails' in the top level"),
    ("trials = 7", 'trials = "7"', 4, "trials: Expected `int`, got `str`"),
    ("trials = 7", "trials = 0", 4, "trials must be an integer in [1, 10^6]"),
    ("seed = 11", "seed = -1", 5, "seed must be an integer in [0, 2^63-1]"),
    ('strategies = ["ldrt", "apf"]', 'strategies = ["ldrt", "apx"]', 3, "unknown strategy 'apx'"),
    ("[base.network]", "[base.network", 10, "malformed TOML"),
    ('name = "demo"', 'name = "a b"', 1, "name must be letters, digits"),
]


@pytest.mark.parametrize("old, new, line, text", MALFORMED)
def test_malformed_sweep_names_file_line_and_key(old, new, line, text):
    assert old in GOOD
    with pytest.raises(SweepError) as info:
        parse_sweep(GOOD.replace(old, new, 1), "bad.toml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"bad.toml:{line}: "), message
    assert text in message, message


def test_missing_required_key_is_named():
    with pytest.raises(SweepError, match=re.escape("missing required key 'strategies'")):
        parse_sweep('name = "x"\n', "bad.toml")


def test_density_in_base_grows_each_arena_with_its_robot_count():
    text = GOOD.replace("duration = 20.0", "duration = 20.0\ndensity = 12")
    sweep = parse_sweep(text, "demo.toml")
    for c in sweep.configurations:
        assert c.scenario.arena_size == pytest.approx(100.0 * (c.scenario.robots / 12) ** 0.5, rel=1e-12)
    assert len({c.scenario.arena_size for c in sweep.configurations}) == 3


def test_density_with_arena_size_names_the_later_line():
    text = GOOD.replace("duration = 20.0", "duration = 20.0\ndensity = 12").replace(
        "sensing_radius = [10.0, 20.0]", "arena_size = [80.0, 90.0]")
    with pytest.raises(SweepError, match=r"demo.toml:19: arena_size in \[\[axis\]\] 2: give density or "
                                         r"arena_size, not both"):
        parse_sweep(text, "demo.toml")


SKIP = '\n[[skip]]\nstrategy = "apf"\nrobots = 4\n'


def test_skip_tables_leave_out_the_matching_strategy_at_the_matching_points():
    sweep = parse_sweep(GOOD + SKIP, "demo.toml")
    left_out = {(c.strategy, c.scenario.robots) for c in parse_sweep(GOOD, "demo.toml").configurations} - {
        (c.strategy, c.scenario.robots) for c in sweep.configurations}
    assert left_out == {("apf", 4)} and len(sweep.configurations) == 3 * 2 * 2 - 2  # both radii
    every = parse_sweep(GOOD + "\n[[skip]]\nsensing_radius = 20.0\n", "demo.toml")
    assert {c.scenario.sensing_radius for c in every.configurations} == {10.0}  # every strategy


@pytest.mark.parametrize("old, new, text", [
    ('strategy = "apf"', 'strategy = "sn"', "strategy in [[skip]] 1: 'sn' is not one of this sweep's strategies"),
    ("robots = 4", "robots = 5", "robots in [[skip]] 1: 5 is not a value of the axis (2, 4, 6)"),
    ("robots = 4", "duration = 20.0", "unknown key 'duration' in [[skip]] 1; allowed: strategy, robots"),
    ('strategy = "apf"\nrobots = 4\n', "", "[[skip]] 1 is empty"),
])
def test_a_bad_skip_table_gets_one_line_naming_it(old, new, text):
    with pytest.raises(SweepError) as info:
        parse_sweep(GOOD + SKIP.replace(old, new), "bad.toml")
    message = str(info.value)
    assert "\n" not in message and message.startswith("bad.toml:") and text in message, message
