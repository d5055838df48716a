"""The network study (launch.py study): its sweep files, STUDY.md from nothing and resumed, the
written rules on hand-made results and the estimates in the summaries (the real-network section:
test_study_wall.py)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli.study import main
from experiments.report import ConfigResult, SetResults
from experiments.study.crosscheck import POINTS
from experiments.study.findings import duplicate_lines, loss_findings, significant, tolerance
from experiments.study.results import Study, identical_groups, load_study, point
from experiments.study.sets import BURST_LOSSES, LATENCIES, LOSSES, MAP_LOSSES, load_study_sweeps

ROOT = Path(__file__).resolve().parents[2]


def test_the_study_sets_choose_on_seed_2009_and_report_on_2010():
    sweeps = {s.name: s for s in load_study_sweeps()}
    assert {"study-lossmap", "study-lossbest", "study-loss", "study-loss-acmommt", "study-loss-untuned",
            "study-burst", "study-latency-n6", "study-latency-n12", "study-radio", "acmommt-map"} <= set(sweeps)
    for name, s in sweeps.items():
        if s.tune is not None:  # held out: tuned on a seed-2009 source, run on 2010 with 100 trials
            assert s.seed == 2010 and s.trials == 100 and sweeps[s.tune.source].seed == 2009, name
        if "acmommt" in s.strategies and name not in ("study-loss-untuned", "acmommt-map"):
            assert s.tune is not None and s.tune.keys == ["dr1", "dr2"], name  # its tuned ranges
    lossmap = sweeps["study-lossmap"]
    cells = {(c.scenario.alpha, c.scenario.beta) for c in lossmap.configurations}
    # both strategies' best cells of the gains map, the paper-levels cell, the default gains
    assert {(0.2, 1.0), (1.0, 0.5), (0.1, 1.0), (0.2, 0.1)} <= cells and len(cells) == 20
    assert sorted({c.scenario.network.loss for c in lossmap.configurations}) == list(MAP_LOSSES)
    assert sweeps["study-lossbest"].tune.per == ["network.loss"]
    assert sweeps["study-loss"].tune.where == {"network.loss": 0.0}
    n6 = sweeps["study-latency-n6"]
    # a jitter not tied to L (none at L = 0: the perfect network), exponential, both forgetting rules
    assert {(c.scenario.network.latency == 0.0, c.scenario.network.jitter) for c in n6.configurations} == {
        (True, 0.0), (False, 0.1)}
    assert {c.scenario.network.delay_model for c in n6.configurations} == {"exponential"}
    assert {c.scenario.forget_unanswered for c in n6.configurations if c.scenario.memory} == {False, True}
    assert sorted({c.scenario.network.latency for c in n6.configurations}) == list(LATENCIES)
    for c in sweeps["study-burst"].configurations:  # bursts at the stated mean losses
        b = c.scenario.network.burst
        mean = b.p_good_to_bad / (b.p_good_to_bad + b.p_bad_to_good)
        assert min(abs(mean - p) for p in BURST_LOSSES) < 1e-6 and round(1 / b.p_bad_to_good) in (3, 20)


def _config(strategy, values, **point_keys):
    values = np.asarray(values, dtype=float)
    return ConfigResult(id=f"{strategy}{sorted(point_keys.items())}", strategy=strategy,
                        point={"robots": 6, "targets": 6, **point_keys}, scenario={"alpha": 0.2, "beta": 1.0},
                        observation=values, coverage=np.zeros(len(values)), seconds=0.0)


def _set(name, axes, configs):
    return SetResults(name, "t", axes, len(configs), configs, Path("."))


def test_the_tolerance_verdicts_are_the_equivalence_classes_as_written():
    rng = np.random.default_rng(1)
    base = rng.normal(70, 5, 100)
    shift = {0.0: 0.0, 0.05: 0.1, 0.1: -0.3, 0.2: -1.0, 0.3: -4.0, 0.5: -6.0, 0.7: -8.0, 0.9: -9.0, 1.0: -30.0}
    configs = [_config("ldrt", base + shift[p] + rng.normal(0, 0.5, 100), **{"network.loss": p}) for p in LOSSES]
    wide = rng.normal(0, 12, 100)  # a strategy too noisy to tell: every verdict inconclusive
    configs += [_config("apf", base + (wide if p else 0.0), **{"network.loss": p}) for p in LOSSES]
    study = Study(out=Path("."), sets={"study-loss": _set("study-loss", [["robots", "targets"], ["network.loss"]],
                                                          configs)}, estimates={})
    t = tolerance(study, "study-loss", "ldrt", 6)
    assert t["tolerated"] == 0.2 and t["first_different"] == 0.3  # -1 pp is inside +-2 pp: equivalent
    assert t["verdicts"] == ["equivalent"] * 3 + ["different"] * 5
    noisy = tolerance(study, "study-loss", "apf", 6)
    assert noisy["tolerated"] == 0.0 and noisy["verdicts"].count("inconclusive") == len(noisy["verdicts"])
    lines, _ = loss_findings(study)
    assert "LDRT at tuned (0.2, 1): tolerates loss up to p = 0.2 (+-2 pp; 3 equivalent, 5 different, 0 " \
           "inconclusive of the p > 0), different from p = 0.3" in lines[0]
    assert "8 inconclusive" in lines[0] and "never" in lines[0]  # not read as "the same"
    assert significant(1.0, 0.5) == 1 and significant(-1.0, 0.5) == -1 and significant(0.2, 0.5) == 0
    assert significant(math.nan, 1.0) == 0


def test_bit_identical_configurations_are_found_by_their_values_not_their_names():
    rng = np.random.default_rng(2)
    deaf = rng.normal(40, 5, 50)
    heard = deaf + rng.normal(20, 1, 50)
    a = [_config("ldrt", deaf, **{"network.loss": 1.0}), _config("ldrt", heard, **{"network.loss": 0.0})]
    b = [_config("ldrt", deaf.copy(), **{"network.latency": 0.5, "memory": 0}),  # the cliff: loss 1 again
         _config("ldrt", deaf + 1e-12, **{"network.latency": 0.25, "memory": 0}),  # close is not the same
         _config("ldrt", heard.copy(), **{"network.latency": 0.1, "memory": 0})]
    study = Study(out=Path("."), estimates={}, sets={
        "study-loss": _set("study-loss", [["robots", "targets"], ["network.loss"]], a),
        "study-latency-n6": _set("study-latency-n6", [["network.latency"], ["memory"]], b)})
    groups = identical_groups(study)
    assert [sorted(c.point.get("network.loss", c.point.get("network.latency")) for _, c in g) for g in groups] == [
        [0.5, 1.0], [0.0, 0.1]]
    assert study.identical(("study-loss", "ldrt", point(6, network__loss=1.0)),
                           ("study-latency-n6", "ldrt", point(6, network__latency=0.5, memory=0)))
    assert "5 configurations, 3 distinct by their per-trial values; 2 groups" in duplicate_lines(study)[0]


def test_a_cmommt_is_read_from_the_twin_set_at_its_tuned_ranges():
    runs = np.full(100, 60.0)
    acm = ConfigResult(id="a", strategy="acmommt", point={"robots": 6, "targets": 6, "network.loss": 0.0},
                       scenario={"dr1": 5.0, "dr2": 15.0}, observation=runs, coverage=runs, seconds=0.0)
    axes = [["robots", "targets"], ["network.loss"]]
    study = Study(out=Path("."), estimates={}, sets={
        "study-loss": _set("study-loss", axes, [_config("ldrt", runs, **{"network.loss": 0.0})]),
        "study-loss-acmommt": _set("study-loss-acmommt", axes, [acm])})
    assert study.strategies("study-loss") == ["ldrt", "acmommt"]
    assert study.config("study-loss", "acmommt", point(6, network__loss=0.0)) is acm
    assert study.gains("study-loss", "acmommt", point(6, network__loss=0.0)) == "(dr1, dr2) = (5.0, 15.0)"
    assert study.gains("study-loss", "ldrt", point(6, network__loss=0.0)) == "(0.2, 1)"


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_study_writes_study_md_and_figures_from_nothing_and_resumes(study_from_nothing):
    status, out, args = study_from_nothing
    assert status == 0
    text = (out / "STUDY.md").read_text()
    for heading in ("## Setup", "## Findings", "## Figures", "## Tables", "## The real network beside the model",
                    "## Cross-check: networked virtual clock against the ideal engine", "## Compute"):
        assert heading in text
    assert f"{len(POINTS)} of {len(POINTS)} points equal bit for bit" in text
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figures == ["study_best_against_best.png", "study_burst.png", "study_density.png",
                       "study_latency_memory_n12.png", "study_latency_memory_n6.png", "study_loss.png",
                       "study_loss_map.png", "study_radio.png"]
    assert text.count("From an empty results folder") == 1 and "The last run" not in text  # one run, once
    study = load_study(out)
    sweeps = load_study_sweeps(trials=2)
    planned = sum(len(s.configurations) for s in sweeps)  # tuned sets: as many once chosen
    assert sum(len(s.configs) for s in study.sets.values()) == planned
    loss = json.loads((out / "study-loss" / "summary.json").read_text())
    entry = next(e for e in loss["configurations"] if e["point"]["network.loss"] == 0.0)
    assert entry["estimates"]["known"]["mean"] == entry["estimates"]["in_range"]["mean"]  # perfect network
    assert entry["coverage"]["mean"] is None  # not computed by the study
    assert main(args) == 0  # everything is already there
    first, again = json.loads((out / "study-compute.json").read_text())["runs"]
    assert first["computed"] < planned and first["already_done"] == 0  # some shared between sets
    assert again["computed"] == 0 and again["already_done"] == planned


def test_bad_study_flags_get_one_line_and_exit_2(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "launch.py"), "study", "--trials", "0", "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "--trials: must be a positive integer, got 0" in lines[0], out.stderr


TINY = """\
name = "study-tiny"
strategies = ["ldrt", "apf"]
trials = 2
seed = 2010
coverage = false

[base]
duration = 20.0
robots = 3
targets = 3

[[axis]]
network.loss = [0.0, 0.5]
"""


def _tiny_study(tmp_path, monkeypatch):
    import experiments.study.sets as sets

    sweep = tmp_path / "study-tiny.toml"
    sweep.write_text(TINY)
    monkeypatch.setattr(sets, "study_sweep_files", lambda: [sweep])


@pytest.mark.timeout(900)  # the first run after an edit of the engine compiles it
def test_study_out_writes_everything_inside_out_and_quick_says_smoke_run(tmp_path, monkeypatch):
    _tiny_study(tmp_path, monkeypatch)
    here = tmp_path / "cwd"  # where the committed STUDY.md and figures/ would be
    here.mkdir()
    monkeypatch.chdir(here)
    out = tmp_path / "scratch"
    assert main(["--out", str(out), "--no-crosscheck", "--no-progress", "--jobs", "1"]) == 0
    assert list(here.iterdir()) == []  # nothing beside the results: no STUDY.md, no figures/
    text = (out / "STUDY.md").read_text()
    assert "SMOKE RUN" not in text and (out / "study-tiny" / "summary.json").exists()
    assert main(["--quick", "--out", str(tmp_path / "quick"), "--no-crosscheck", "--no-progress", "--jobs", "1"]) == 0
    quick = (tmp_path / "quick" / "STUDY.md").read_text()
    assert quick.splitlines()[0].endswith("(SMOKE RUN, 5 trials: no finding)")
    assert "**A smoke run** (5 trials per configuration)" in quick
    assert "none s" not in quick and "p = none" not in quick
    assert list(here.iterdir()) == []


@pytest.mark.parametrize("where, says", [("/proc/x", "--out /proc/x: cannot write there"), ("FILE", "is a file")])
def test_study_out_that_cannot_take_results_is_one_line_and_exit_2(tmp_path, capsys, where, says):
    if where == "FILE":
        where = str(tmp_path / "a-file")
        (tmp_path / "a-file").write_text("x")
        says = f"--out {where} is a file, not a folder"
    assert main(["--out", where, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("launch.py study: error: ") and says in err, err


def test_the_two_forgetting_rules_are_compared_at_each_latency_and_identical_runs_left_out():
    from experiments.study.findings import latency_findings

    rng = np.random.default_rng(3)
    base = rng.normal(80, 4, 100)
    configs = []
    for L in (0.0, 0.2):
        for memory, forget, shift in ((0, False, 0.0), (3, False, -1.0), (3, True, -1.0 if L == 0.2 else 3.0)):
            values = base + (shift if memory else (0.0 if L == 0.0 else -10.0))
            if memory and L == 0.2:
                values = values + 0.0  # K=3 with and without forgetting: the same run at 0.2 s
            configs.append(_config("ldrt", values, **{"network.latency": L, "memory": memory,
                                                      "forget_unanswered": forget}))
    axes = [["network.latency"], ["memory", "forget_unanswered"]]
    study = Study(out=Path("."), estimates={}, sets={"study-latency-n6": _set("study-latency-n6", axes, configs)})
    lines, _ = latency_findings(study)
    forget = next(line for line in lines if "forgetting unanswered neighbours" in line)
    assert "K=3+f - K=3" in forget and "L=0: +4.0 ± 0.0" in forget and "L=0.2" not in forget  # identical: left out
    alone = next(line for line in lines if "memory alone on a perfect network" in line)
    assert "K=3: -1.0 ± 0.0 pp, equivalent" in alone and "K=3+f: +3.0 ± 0.0 pp, different" in alone
