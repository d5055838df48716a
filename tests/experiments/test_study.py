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
from experiments.study.findings import loss_findings, significant
from experiments.study.results import Study, load_study, point
from experiments.study.sets import GAINS, LOSSES, load_study_sweeps

ROOT = Path(__file__).resolve().parents[2]


def test_the_study_sets_cover_the_grid_with_paired_seeds():
    sweeps = {s.name: s for s in load_study_sweeps()}
    assert set(sweeps) == {"study-loss", "study-burst", "study-latency-n6", "study-latency-n12",
                           "study-radio", "study-checks"}
    assert {s.seed for s in sweeps.values()} == {2009} and {s.trials for s in sweeps.values()} == {100}
    loss = sweeps["study-loss"]
    assert loss.strategies == ("ldrt", "apf", "sn", "acmommt") and loss.estimates
    assert len(loss.configurations) == 2 * len(LOSSES) * (2 * 3 + 1)  # A-CMOMMT at one gain setting
    for name in ("study-burst", "study-latency-n6", "study-latency-n12", "study-radio"):
        assert "acmommt" in sweeps[name].strategies  # the fourth strategy everywhere LDRT is
    assert sorted({c.scenario.network.loss for c in loss.configurations}) == list(LOSSES)
    n6 = sweeps["study-latency-n6"]
    assert {(c.scenario.memory, c.scenario.extrapolate) for c in n6.configurations} == {
        (0, False), (1, False), (1, True), (3, False), (3, True), (10, False), (10, True)}
    assert {c.scenario.network.jitter for c in n6.configurations} == {c.scenario.network.latency
                                                                     for c in n6.configurations}
    for c in sweeps["study-burst"].configurations:  # bursts at the stated mean losses
        b = c.scenario.network.burst
        mean = b.p_good_to_bad / (b.p_good_to_bad + b.p_bad_to_good)
        assert min(abs(mean - p) for p in LOSSES) < 1e-6 and round(1 / b.p_bad_to_good) in (3, 20)


def _config(strategy, p, values, gains="tuned"):
    return ConfigResult(id=f"{strategy}{p}{gains}", strategy=strategy,
                        point={**point(6, gains), "network.loss": p}, scenario={},
                        observation=np.asarray(values, dtype=float), coverage=np.zeros(len(values)),
                        seconds=0.0)


def test_the_survival_rule_on_hand_made_results():
    rng = np.random.default_rng(1)
    base = rng.normal(70, 5, 100)
    configs = []
    for p in LOSSES:  # LDRT 3 pp ahead up to p = 0.2, then level, at every trial
        lead = 3.0 if p <= 0.2 else 0.0
        noise = rng.normal(0, 0.5, 100)
        configs += [_config("ldrt", p, base + lead + noise), _config("apf", p, base)]
    sets = {"study-loss": SetResults("study-loss", "t", [["robots", "targets"], ["alpha", "beta"],
                                                         ["network.loss"]], len(configs), configs, Path("."))}
    _, survives = loss_findings(Study(out=Path("."), sets=sets, estimates={}))
    assert survives[6] == "0.2"
    assert significant(1.0, 0.5) == 1 and significant(-1.0, 0.5) == -1 and significant(0.2, 0.5) == 0
    assert significant(math.nan, 1.0) == 0


def test_a_gainless_strategy_is_counted_once_and_shown_under_both_gains():
    runs = np.full(100, 60.0)
    configs = [_config("acmommt", 0.0, runs, "default"), _config("ldrt", 0.0, runs, "tuned")]
    sets = {"study-loss": SetResults("study-loss", "t", [["robots", "targets"], ["alpha", "beta"],
                                                         ["network.loss"]], len(configs), configs, Path("."))}
    study = Study(out=Path("."), sets=sets, estimates={})
    assert study.strategies("study-loss", gains="default") == ["acmommt", "ldrt"]
    assert study.strategies("study-loss", gains="tuned") == ["ldrt"]
    assert study.strategies("study-loss") == ["acmommt", "ldrt"]  # tables and figures show it
    at_tuned = study.config("study-loss", "acmommt", point(6, "tuned", network__loss=0.0))
    assert at_tuned is configs[0]  # the default-gains runs, the only ones it has
    assert study.config("study-loss", "ldrt", point(6, "default", network__loss=0.0)) is None


def test_the_study_runs_a_cmommt_at_one_gain_setting_only():
    for sweep in load_study_sweeps():
        gains = {(c.scenario.alpha, c.scenario.beta) for c in sweep.configurations if c.strategy == "acmommt"}
        assert gains in (set(), {GAINS["default"]}), sweep.name


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_study_writes_study_md_and_figures_from_nothing_and_resumes(tmp_path):
    out = tmp_path / "r"
    args = ["--trials", "2", "--out", str(out), "--figures", str(out / "figures"),
            "--report", str(out / "STUDY.md"), "--no-progress"]
    assert main(args) == 0
    text = (out / "STUDY.md").read_text()
    for heading in ("## Setup", "## Findings", "## Figures", "## Tables", "## The real network beside the model",
                    "## Cross-check: networked virtual clock against the ideal engine", "## Compute"):
        assert heading in text
    assert f"{len(POINTS)} of {len(POINTS)} points equal bit for bit" in text
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figures == ["study_burst.png", "study_density.png", "study_latency_memory_n12.png",
                       "study_latency_memory_n6.png", "study_ldrt_minus_apf.png", "study_loss.png",
                       "study_radio.png"]
    study = load_study(out)
    sweeps = load_study_sweeps(trials=2)
    planned = sum(len(s.configurations) for s in sweeps)  # 680
    distinct = len({c.id for s in sweeps for c in s.configurations})  # 656: some shared between sets
    assert sum(len(s.configs) for s in study.sets.values()) == planned
    loss = json.loads((out / "study-loss" / "summary.json").read_text())
    entry = next(e for e in loss["configurations"] if e["point"]["network.loss"] == 0.0)
    assert entry["estimates"]["known"]["mean"] == entry["estimates"]["in_range"]["mean"]  # perfect network
    assert entry["coverage"]["mean"] is None  # not computed by the study
    assert main(args) == 0  # everything is already there
    first, again = json.loads((out / "study-compute.json").read_text())["runs"]
    assert first["computed"] == distinct < planned and first["already_done"] == 0
    assert again["computed"] == 0 and again["already_done"] == planned


def test_bad_study_flags_get_one_line_and_exit_2(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "launch.py"), "study", "--trials", "0", "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "--trials: must be a positive integer, got 0" in lines[0], out.stderr


