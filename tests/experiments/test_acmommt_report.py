"""The report's A-CMOMMT sections (experiments/report/parker.py, acmommt.py) on synthetic per-trial values."""

import numpy as np

from experiments.report import ConfigResult, SetResults
from experiments.report.parker import PARKER_SET, main, parker_section


def make_set(values):
    """values: {(strategy, m): per-trial observation}; n = 6 robots."""
    configs = [ConfigResult(id=str(k), strategy=strategy, point={"targets": m},
                            scenario={"robots": 6, "targets": m}, observation=np.asarray(obs, float),
                            coverage=np.asarray(obs, float) / 2, seconds=0.1)
               for k, ((strategy, m), obs) in enumerate(values.items())]
    return SetResults(name=PARKER_SET, title="", axes=[["targets"]], total=len(configs),
                      configs=configs, folder=None)


def world(mean, seed):
    x = np.random.default_rng(seed).normal(0, 5.0, 50)
    return mean + x - x.mean()


def test_paired_differences_and_the_verdict_follow_the_values():
    base3, base12 = world(60.0, 1), world(40.0, 2)
    s = make_set({
        ("acmommt", 3): base3 + 1.0, ("local", 3): base3 + 2.0, ("random", 3): base3 - 30,
        ("sn", 3): base3 - 25,
        ("acmommt", 12): base12 + 2.0, ("local", 12): base12, ("random", 12): base12 - 10,
        ("sn", 12): base12 - 5,
    })
    text = "\n".join(parker_section({PARKER_SET: s}))
    # m = 3: below Local by exactly 1 pp (paired: zero spread); m = 12: above all three
    rows = {line.split(" | ")[0]: line.split(" | ") for line in text.splitlines() if line[:4] in ("| 3 ", "| 12")}
    assert rows["| 3"][1] == "1/2" and rows["| 12"][1] == "2"
    assert [cell.split(" ±")[0] for cell in rows["| 3"][2:6]] == ["61.0", "62.0", "30.0", "35.0"]
    assert rows["| 3"][6:] == ["-1.0 ± 0.0", "**31.0 ± 0.0**", "**26.0 ± 0.0** |"]
    assert rows["| 12"][6:] == ["**2.0 ± 0.0**", "**12.0 ± 0.0**", "**7.0 ± 0.0** |"]
    assert "Against **Local**: A-CMOMMT above at 1 of 2 points (m = 12), no significant difference " \
           "at 0, below at 1." in text
    assert "Against **Random**: A-CMOMMT above at 2 of 2 points" in text
    assert "partly reproduced** — A-CMOMMT is significantly above all three baselines at 1 of 2" in text
    assert "no number of hers is compared" in text


def test_without_results_the_section_says_how_to_run_them(tmp_path, capsys):
    assert parker_section({})[-1].startswith("Not run: `python launch.py reproduce ")
    assert main([str(tmp_path)]) == 0
    assert "Not run" in capsys.readouterr().out


def test_the_sweep_file_loads_with_parkers_four_strategies():
    from experiments.report.parker import SWEEP_PATH
    from experiments.sweep import load_sweep

    sweep = load_sweep(SWEEP_PATH)
    assert sweep.name == PARKER_SET
    assert sweep.strategies == ("acmommt", "local", "random", "sn")
    assert {c.scenario.robots for c in sweep.configurations} == {6}


def _config(k, strategy, point, scenario, obs):
    obs = np.asarray(obs, float)
    return ConfigResult(id=str(k), strategy=strategy, point=point, scenario=scenario,
                        observation=obs, coverage=obs / 2, seconds=0.1)


def _tuned_results(ran_with):
    """acmommt-map (two pairs), heldout-best-acmommt (run with `ran_with`), heldout-best."""
    map_configs = []
    for k, ((dr1, dr2), n, level) in enumerate([((2.5, 15.0), 6, 88.0), ((2.5, 15.0), 12, 94.0),
                                                ((15.0, 30.0), 6, 83.0), ((15.0, 30.0), 12, 92.0)]):
        map_configs.append(_config(k, "acmommt", {"robots": n, "targets": n, "dr1": dr1, "dr2": dr2},
                                   {"robots": n, "dr1": dr1, "dr2": dr2, "seed": 2009}, world(level, k)))
    acm_map = SetResults(name="acmommt-map", title="", axes=[["robots", "targets"], ["dr1", "dr2"]],
                         total=4, configs=map_configs, folder=None)
    base2, base4 = world(80.0, 10), world(85.0, 11)
    held = SetResults(name="heldout-best-acmommt", title="", axes=[["robots", "targets"]], total=2,
                      folder=None, configs=[
        _config(10 + n, "acmommt", {"robots": n, "targets": n},
                {"robots": n, "dr1": ran_with[0], "dr2": ran_with[1], "seed": 2010}, base + 1.0)
        for n, base in ((2, base2), (4, base4))])
    rivals = SetResults(name="heldout-best", title="", axes=[["robots", "targets"]], total=4,
                        folder=None, configs=[
        _config(20 + k, s, {"robots": n, "targets": n}, {"robots": n, "seed": 2010}, base + shift)
        for k, (s, n, base, shift) in enumerate([("ldrt", 2, base2, -5.0), ("apf", 2, base2, 3.0),
                                                 ("ldrt", 4, base4, -5.0), ("apf", 4, base4, 3.0)])])
    return {s.name: s for s in (acm_map, held, rivals)}


def _sweeps():
    from experiments.reproduce import sensitivity_sweep_files
    from experiments.sweep import load_sweep

    return [load_sweep(f) for f in sensitivity_sweep_files() if "acmommt" in f.name]


def test_acmommt_at_its_best_is_paired_with_ldrt_and_apf_at_theirs():
    from experiments.report.acmommt import acmommt_heldout_section

    text = "\n".join(acmommt_heldout_section(_tuned_results((2.5, 15.0)), _sweeps()))
    assert "chooses (dr1, dr2) = (2.5, 15) m, score 91.0 (the defaults (15, 30) m score 87.5)" in text
    assert "| 2 | 81.0 ± " in text and "| +6.0 ± 0.0 | -2.0 ± 0.0 |" in text  # paired: exact
    assert "| total | 83.5 ± " in text and "stale" not in text


def test_acmommt_run_with_ranges_its_map_does_not_choose_is_stale():
    from experiments.report.acmommt import acmommt_heldout_section

    text = "\n".join(acmommt_heldout_section(_tuned_results((15.0, 30.0)), _sweeps()))
    assert "`heldout-best-acmommt` is stale" in text


def test_the_gains_sections_leave_acmommts_tuned_set_alone():
    from experiments.report.heldout import heldout_sets

    results = _tuned_results((2.5, 15.0))
    assert heldout_sets(results, _sweeps()) == {}  # tuned on dr1, dr2: not a gains set
    assert list(heldout_sets(results, _sweeps(), source="acmommt-map")) == ["heldout-best-acmommt"]


def test_predictive_tracking_is_paired_with_the_same_trials_without_it_and_with_local():
    from experiments.report.parker import PREDICTIVE_SET

    base3, base12 = world(60.0, 1), world(40.0, 2)
    s = make_set({("acmommt", 3): base3 + 1.0, ("local", 3): base3 + 2.0, ("random", 3): base3 - 30,
                  ("sn", 3): base3 - 25, ("acmommt", 12): base12, ("local", 12): base12 + 1.0,
                  ("random", 12): base12 - 10, ("sn", 12): base12 - 5})
    without = "\n".join(parker_section({PARKER_SET: s}))
    assert without.splitlines()[-1] == ("Not run: `python launch.py reproduce "
                                        "experiments/parker/parker-predictive.toml --no-report`.")
    p = make_set({("acmommt", 3): base3 + 1.5, ("acmommt", 12): base12 + 3.0})
    p.name = PREDICTIVE_SET
    text = "\n".join(parker_section({PARKER_SET: s, PREDICTIVE_SET: p}))
    section = text.split("### With predictive tracking")[1]
    rows = {line.split(" | ")[0]: line.split(" | ") for line in section.splitlines() if line[:4] in ("| 3 ", "| 12")}
    # m = 3: +0.5 over itself without it, still 0.5 below Local; m = 12: +3 and +2
    assert rows["| 3"][2].split(" ±")[0] == "61.5" and rows["| 12"][2].split(" ±")[0] == "43.0"
    assert rows["| 3"][3:] == ["**0.5 ± 0.0**", "-0.5 ± 0.0 |"]
    assert rows["| 12"][3:] == ["**3.0 ± 0.0**", "**2.0 ± 0.0** |"]
    # at the report's +-3 pp: +0.5 and -0.5 are too small to matter, +3.0 is not
    assert ("- Predictive tracking against none: above at m = 3, 12; at +-3 pp (two one-sided tests) "
            "equivalent at 1, different at 1, inconclusive at 0 of 2.") in text
    assert ("A-CMOMMT against **Local**: above at m = 12; below at m = 3; at +-3 pp (two one-sided tests) "
            "equivalent at 2, different at 0, inconclusive at 0 of 2 (without it: above at 0 of 2).") in text
