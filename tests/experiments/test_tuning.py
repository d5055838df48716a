"""Tuned sets ([tune]): parsing, the choice on the source's results, and held-out runs end to end."""

import json

import numpy as np
import pytest

from cli.reproduce import main
from experiments.report import ConfigResult, SetResults, load_set
from experiments.sweep import SweepError, parse_sweep, with_tuned
from experiments.tuning import TuningError, choose, resolve

TUNED = """\
name = "held"
strategies = ["ldrt", "apf"]
trials = 3
seed = 77

[base]
duration = 40.0

[tune]
source = "map"
keys = ["alpha", "beta"]
objective = "best"

[[axis]]
robots  = [2, 3]
targets = [2, 3]
"""

MAP = """\
name = "map"
strategies = ["ldrt", "apf"]
trials = 3
seed = 5

[base]
duration = 40.0
robots = 3
targets = 3

[[axis]]
alpha = [0.1, 1.0]

[[axis]]
beta = [0.1, 1.0]
"""


def synthetic_map(levels: dict, trials: int = 50, complete: bool = True) -> SetResults:
    """levels: {(strategy, alpha, beta): mean observation}, two n points each (paired trials)."""
    rng = np.random.default_rng(0)
    shared = rng.normal(0, 5, trials)  # world-to-world spread, common to every cell
    configs = []
    for k, ((strategy, a, b), level) in enumerate(levels.items()):
        for n in (6, 12):
            obs = level + shared + (1.0 if n == 12 else -1.0)
            configs.append(ConfigResult(id=f"{k}-{n}", strategy=strategy,
                                        point={"robots": n, "targets": n, "alpha": a, "beta": b},
                                        scenario={}, observation=obs, coverage=obs / 2, seconds=0.0))
    return SetResults(name="map", title="map", axes=[["robots", "targets"], ["alpha"], ["beta"]],
                      total=len(configs) + (0 if complete else 1), configs=configs, folder=None)


LEVELS = {("ldrt", 0.1, 0.1): 70.0, ("ldrt", 0.1, 1.0): 86.0, ("ldrt", 1.0, 0.1): 75.0,
          ("ldrt", 1.0, 1.0): 80.0, ("apf", 0.1, 0.1): 85.0, ("apf", 0.1, 1.0): 78.0,
          ("apf", 1.0, 0.1): 90.0, ("apf", 1.0, 1.0): 93.0}


def test_best_gives_each_strategy_its_own_highest_cell():
    sweep = parse_sweep(TUNED, "held.toml")
    choice = choose(sweep.tune, sweep.strategies, synthetic_map(LEVELS))
    assert choice.chosen == {"ldrt": {"alpha": 0.1, "beta": 1.0}, "apf": {"alpha": 1.0, "beta": 1.0}}
    assert choice.score("ldrt") == pytest.approx(86.0 + np.random.default_rng(0).normal(0, 5, 50).mean())


def test_paper_gives_one_cell_nearest_the_stated_values():
    text = TUNED.replace('objective = "best"', 'objective = "paper"\npaper = { ldrt = 88.0, apf = 79.0 }')
    sweep = parse_sweep(text, "held.toml")
    shift = np.random.default_rng(0).normal(0, 5, 50).mean()  # the shared spread's mean
    levels = {k: v - shift for k, v in LEVELS.items()}  # scores exactly LEVELS
    choice = choose(sweep.tune, sweep.strategies, synthetic_map(levels))
    # (0.1, 1): (86 - 88)^2 + (78 - 79)^2 = 5, the least of the four cells
    assert choice.chosen == {"ldrt": {"alpha": 0.1, "beta": 1.0}, "apf": {"alpha": 0.1, "beta": 1.0}}


def test_the_source_must_be_complete_and_hold_the_keys():
    sweep = parse_sweep(TUNED, "held.toml")
    with pytest.raises(TuningError, match="has no results"):
        choose(sweep.tune, sweep.strategies, None)
    with pytest.raises(TuningError, match="incomplete"):
        choose(sweep.tune, sweep.strategies, synthetic_map(LEVELS, complete=False))
    other = parse_sweep(TUNED.replace('keys = ["alpha", "beta"]', 'keys = ["alpha", "search_leg"]'), "h.toml")
    with pytest.raises(TuningError, match="search_leg are not axis keys"):
        choose(other.tune, other.strategies, synthetic_map(LEVELS))


def test_with_tuned_sets_each_strategys_values_and_new_ids():
    sweep = parse_sweep(TUNED, "held.toml")
    tuned = with_tuned(sweep, {"ldrt": {"alpha": 1, "beta": 0.5}, "apf": {"alpha": 2.0, "beta": 0.25}})
    for before, after in zip(sweep.configurations, tuned.configurations, strict=True):
        wanted = (1.0, 0.5) if after.strategy == "ldrt" else (2.0, 0.25)
        assert (after.scenario.alpha, after.scenario.beta) == wanted
        assert isinstance(after.scenario.alpha, float)  # 1 -> 1.0, as a file's value would be
        assert after.point["alpha"] == wanted[0] and after.point["robots"] == before.point["robots"]
        assert after.scenario.seed == 77 and after.id != before.id


@pytest.mark.parametrize("old, new, text", [
    ('keys = ["alpha", "beta"]', 'keys = ["alpha", "duration"]', "'duration' is also set in [base]"),
    ('keys = ["alpha", "beta"]', 'keys = ["alpah"]', "unknown key 'alpah'"),
    ('keys = ["alpha", "beta"]', "keys = []", "must name at least one field"),
    ('source = "map"', 'source = "held"', "must name another set"),
    ('objective = "best"', 'objective = "paper"', "paper in [tune] must give one value for each strategy"),
    ('objective = "best"', 'objective = "best"\npaper = { ldrt = 1.0, apf = 2.0 }', "only used with"),
    ('objective = "best"', 'objectiv = "best"', "unknown key 'objectiv' in [tune]; allowed: source, keys"),
])
def test_malformed_tune_table_is_one_line_naming_it(old, new, text):
    with pytest.raises(SweepError) as info:
        parse_sweep(TUNED.replace(old, new, 1), "bad.toml")
    assert "\n" not in str(info.value) and text in str(info.value), str(info.value)
    assert str(info.value).startswith("bad.toml:")


@pytest.mark.timeout(180)
def test_tuned_set_runs_after_its_source_with_the_chosen_gains_on_its_own_seed(tmp_path, capsys):
    (tmp_path / "map.toml").write_text(MAP)
    (tmp_path / "held.toml").write_text(TUNED)
    out = tmp_path / "out"
    alone = ["--jobs", "1", "--out", str(tmp_path / "empty"), "--no-report", "--no-progress"]
    assert main([str(tmp_path / "held.toml"), *alone]) == 2  # its source has no results there
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[tune] source set 'map' has no results" in err
    # Tuned sets run last whatever the order on the command line.
    assert main([str(tmp_path / "held.toml"), str(tmp_path / "map.toml"), "--jobs", "1",
                 "--out", str(out), "--figures", str(out / "figures"), "--report",
                 str(out / "R.md"), "--no-progress"]) == 0
    held = json.loads((out / "held" / "summary.json").read_text())
    assert held["complete"]
    sweep = parse_sweep(TUNED, "held.toml")
    choice = choose(sweep.tune, sweep.strategies, load_set(out / "map"))
    for entry in held["configurations"]:
        gains = {k: entry["scenario"][k] for k in ("alpha", "beta")}
        assert gains == choice.chosen[entry["strategy"]] == {k: entry["point"][k] for k in gains}
        assert entry["scenario"]["seed"] == 77  # held out: not the map's seed 5
    report = (out / "R.md").read_text()
    assert "(`held`, held-out seeds)" in report and "- **Each strategy at its best** (" in report


def loss_map(levels: dict, trials: int = 40) -> SetResults:
    """levels: {(strategy, alpha, loss): mean observation} at beta 1, n = m = 6 and 12."""
    rng = np.random.default_rng(1)
    shared = rng.normal(0, 5, trials)
    configs = [ConfigResult(id=f"{k}-{n}", strategy=s, point={"robots": n, "targets": n, "alpha": a, "beta": 1.0,
                                                              "network.loss": p},
                            scenario={}, observation=level + shared, coverage=level + shared, seconds=0.0)
               for k, ((s, a, p), level) in enumerate(levels.items()) for n in (6, 12)]
    return SetResults(name="map", title="map", axes=[["robots", "targets"], ["alpha"], ["beta"], ["network.loss"]],
                      total=len(configs), configs=configs, folder=None)


# LDRT is best at alpha 0.1 on a perfect network and at alpha 1 under loss 0.5; APF the other way
PER_LOSS = {("ldrt", 0.1, 0.0): 85.0, ("ldrt", 1.0, 0.0): 80.0, ("ldrt", 0.1, 0.5): 60.0, ("ldrt", 1.0, 0.5): 70.0,
            ("apf", 0.1, 0.0): 75.0, ("apf", 1.0, 0.0): 90.0, ("apf", 0.1, 0.5): 72.0, ("apf", 1.0, 0.5): 65.0}
PER_TUNED = TUNED.replace('objective = "best"', 'objective = "best"\nper = ["network.loss"]') + \
    "\n[[axis]]\nnetwork.loss = [0.0, 0.5]\n"


def test_per_makes_one_choice_for_each_loss_and_each_configuration_gets_its_own():
    sweep = parse_sweep(PER_TUNED, "held.toml")
    tuned, choices = resolve(sweep, loss_map(PER_LOSS))
    assert {at: c.chosen for at, c in choices.items()} == {
        (0.0,): {"ldrt": {"alpha": 0.1, "beta": 1.0}, "apf": {"alpha": 1.0, "beta": 1.0}},
        (0.5,): {"ldrt": {"alpha": 1.0, "beta": 1.0}, "apf": {"alpha": 0.1, "beta": 1.0}}}
    for c in tuned.configurations:
        wanted = choices[(c.point["network.loss"],)].chosen[c.strategy]["alpha"]
        assert c.scenario.alpha == wanted and c.scenario.network.loss == c.point["network.loss"]
    assert len({c.id for c in tuned.configurations}) == len(tuned.configurations) == 8


def test_where_chooses_on_the_perfect_network_only():
    text = TUNED.replace('objective = "best"', 'objective = "best"\nwhere = { "network.loss" = 0.0 }')
    sweep = parse_sweep(text, "held.toml")
    choice = choose(sweep.tune, sweep.strategies, loss_map(PER_LOSS))
    assert choice.chosen == {"ldrt": {"alpha": 0.1, "beta": 1.0}, "apf": {"alpha": 1.0, "beta": 1.0}}
    # over both losses LDRT's best would be alpha 1 (75 against 72.5): the restriction decides
    unrestricted = choose(parse_sweep(TUNED, "held.toml").tune, sweep.strategies, loss_map(PER_LOSS))
    assert unrestricted.chosen["ldrt"] == {"alpha": 1.0, "beta": 1.0}
    bad = parse_sweep(text.replace('= 0.0 }', '= 0.3 }'), "held.toml")
    with pytest.raises(TuningError, match="no grid point at network.loss = 0.3"):
        choose(bad.tune, bad.strategies, loss_map(PER_LOSS))


@pytest.mark.parametrize("old, new, text", [
    ('per = ["network.loss"]', 'per = ["memory"]', "'memory' must be an axis key of this set"),
    ('per = ["network.loss"]', 'per = ["alpha"]', "'alpha' must be an axis key"),
])
def test_per_must_name_an_axis_key_of_the_tuned_set(old, new, text):
    with pytest.raises(SweepError) as info:
        parse_sweep(PER_TUNED.replace(old, new), "bad.toml")
    assert "\n" not in str(info.value) and text in str(info.value), str(info.value)
