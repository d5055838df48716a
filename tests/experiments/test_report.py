"""Tests for experiments/report/: each verdict rule on synthetic per-trial values."""

import re

import numpy as np
import pytest

from experiments import report
from experiments.report import ConfigResult, SetResults
from metrics.stats import mean_ci95


def make_set(name, key, values, axes=None):
    """values: {(strategy, x): per-trial observation array}; coverage = observation / 2."""
    configs = []
    for k, ((strategy, x), obs) in enumerate(values.items()):
        obs = np.asarray(obs, dtype=float)
        configs.append(ConfigResult(id=f"{k}", strategy=strategy, point={key: x},
                                    scenario={"sensing_radius": 15.0, "arena_size": 100.0},
                                    observation=obs, coverage=obs / 2, seconds=0.1))
    return SetResults(name=name, title=name, axes=axes or [[key]], total=len(configs),
                      configs=configs, folder=None)


def noisy(mean, n=100, sd=2.0, seed=0):
    """n values of exactly this mean and about this spread."""
    x = np.random.default_rng(seed).normal(0, sd, n)
    return mean + x - x.mean()


def test_level_rule_is_a_fixed_band_around_the_paper():
    s = make_set("fig5-6", "robots", {("sn", 2): noisy(11.4), ("sn", 12): noisy(59.0)})
    results = {"fig5-6": s}
    assert report.level("fig5-6", "sn", "observation", {"robots": 2}, 11.4)(results).verdict \
        == "reproduced"
    v = report.level("fig5-6", "sn", "observation", {"robots": 12}, 56.4)(results)
    assert v.verdict == "not reproduced" and "+2.6 ± 0.4 pp" in v.reason and "±2 pp" in v.reason
    assert report.level("fig5-6", "sn", "observation", {"robots": 12}, 56.4, approx=True)(
        results).verdict == "reproduced"
    missing = report.level("fig5-6", "sn", "observation", {"robots": 4}, 20.0)(results)
    assert missing.verdict == "not comparable"
    assert report.level("fig7", "sn", "observation", {"robots": 2}, 1.0)({}).verdict == \
        "not comparable"


def test_better_is_paired_and_distinguishes_reversed_from_tie():
    base = noisy(70.0, sd=10.0)  # large world-to-world spread, shared by both strategies
    s = make_set("fig8", "robots", {("ldrt", 2): base + 1.0, ("apf", 2): base,
                                    ("sn", 2): base + noisy(0.0, sd=3.0, seed=5)})
    results = {"fig8": s}
    # +1 pp against a 10 pp spread: only pairing can see it.
    assert report.better("fig8", "ldrt", "apf", "observation")(results).verdict == "reproduced"
    reversed_ = report.better("fig8", "apf", "ldrt", "observation")(results)
    assert reversed_.verdict == "not reproduced" and reversed_.reason.startswith("reversed")
    tie = report.better("fig8", "sn", "apf", "observation")(results)
    assert tie.verdict == "not reproduced" and "no significant difference" in tie.reason


def test_same_rule_uses_the_equivalence_margin():
    base = noisy(50.0)
    s = make_set("fig7", "targets", {("ldrt", 10): base + 2.5, ("apf", 10): base,
                                     ("ldrt", 12): base + 4.0, ("apf", 12): base})
    results = {"fig7": s}
    assert report.same("fig7", "ldrt", "apf", "observation", {"targets": 10})(results).verdict \
        == "reproduced"
    assert report.same("fig7", "ldrt", "apf", "observation", {"targets": 12})(results).verdict \
        == "not reproduced"


def test_best_at_accepts_statistical_ties_only():
    base = noisy(80.0, sd=5.0)
    s = make_set("fig7", "targets", {("ldrt", 2): base + noisy(0.05, sd=3.0, seed=7), ("ldrt", 4): base,
                                     ("ldrt", 6): base - 5.0})
    results = {"fig7": s}
    assert report.best_at("fig7", "ldrt", "observation", "targets", 2)(results).verdict == "reproduced"
    tied = report.best_at("fig7", "ldrt", "observation", "targets", 4)(results)
    assert tied.verdict == "reproduced" and "within 2 pp" in tied.reason
    assert report.best_at("fig7", "ldrt", "observation", "targets", 6)(results).verdict == \
        "not reproduced"


def test_increases_and_total_average():
    base = noisy(30.0)
    rising = {("sn", x): base + 5 * k for k, x in enumerate([2, 4, 6])}
    dip = {("ldrt", 2): base, ("ldrt", 4): base + 5, ("ldrt", 6): base + 4}
    s = make_set("fig5-6", "robots", {**rising, **dip})
    results = {"fig5-6": s}
    assert report.increases("fig5-6", "sn", "observation", "robots")(results).verdict == "reproduced"
    v = report.increases("fig5-6", "ldrt", "observation", "robots")(results)
    assert v.verdict == "not reproduced" and "4→6" in v.reason
    total = report.total_level("fig5-6", "sn", "observation", base.mean() + 5, approx=False)(results)
    assert total.verdict == "reproduced"
    assert report.total_level("fig5-6", "sn", "observation", base.mean() + 9, approx=False)(
        results).verdict == "not reproduced"


def test_every_claim_is_checked_and_missing_sets_are_not_comparable():
    claims = report.claims()
    assert len(claims) >= 30
    verdicts = [c.check({}) for c in claims]
    assert {v.verdict for v in verdicts} == {"not comparable"}
    figures = {c.figure for c in claims}
    assert figures == {"5", "6", "7", "8", "9"}


def test_paper_points_come_from_the_claims():
    points = report.paper_points("fig5-6", "observation")
    assert points == {"sn": [(2, 11.4), (12, 56.4)]}
    assert report.paper_points("fig7", "observation")["ldrt"] == [(4, 89.1)]
    assert report.paper_points("fig9", "coverage") == {}


@pytest.mark.timeout(60)
def test_render_lists_every_claim_with_a_verdict(tmp_path):
    s = make_set("fig5-6", "robots", {("sn", 2): noisy(11.0), ("sn", 12): noisy(56.0),
                                      ("ldrt", 2): noisy(80.0), ("ldrt", 12): noisy(90.0)})
    text = report.render({"fig5-6": s}, [], tmp_path / "R.md", "python launch.py reproduce")
    numbered = [line for line in text.splitlines()
                if line.startswith("| ") and line.split("|")[1].strip().isdigit()]
    assert len(numbered) == len(report.claims())
    assert all(any(v in line for v in ("reproduced", "inconclusive", "not comparable"))
               for line in numbered)
    assert "| SN: 11.4% with 2 robots | 11.4 | 11.0 ± 0.4 | **not reproduced**" not in text
    assert "| SN: 11.4% with 2 robots | 11.4 | 11.0 ± 0.4 | **reproduced**" in text


@pytest.mark.parametrize("offset, verdict", [(0.5, "reproduced"), (-1.0, "reproduced"),
                                             (8.0, "not reproduced"), (-9.0, "not reproduced")])
def test_level_rule_gives_the_same_verdict_at_20_and_100_trials(offset, verdict):
    # The true value is fixed (paper + offset) and the sample mean equals it exactly; only the
    # number of trials, hence the CI, changes. The band does not widen with the CI.
    for trials in (20, 100):
        s = make_set("fig5-6", "robots", {("ldrt", 6): noisy(88.0 + offset, n=trials, sd=4.0)})
        v = report.level("fig5-6", "ldrt", "observation", {"robots": 6}, 88.0, approx=True)({"fig5-6": s})
        assert v.verdict == verdict, (trials, v)


def test_fewer_trials_never_turn_a_level_verdict_more_favourable():
    # Near the band's edge 20 trials may be inconclusive where 100 decide, never the reverse,
    # and never "reproduced" where 100 trials say "not reproduced" (the old rule did: its
    # tolerance grew with the CI).
    for offset in np.linspace(0.0, 8.0, 33):
        verdicts = {}
        for trials in (20, 100):
            verdicts[trials] = report.level_verdict(*mean_ci95(noisy(88.0 + offset, n=trials, sd=4.0)),
                                                    88.0, approx=True).verdict
        assert verdicts[20] in (verdicts[100], "inconclusive"), (offset, verdicts)


def _written_kind(claim) -> str:
    """The kinds as RULES writes them, applied to the statement's own words."""
    text = claim.text
    named = sorted((text.find(name), name) for name in ("LDRT", "APF", "SN") if name in text)
    first = named[0][1] if named else ""
    stated = re.search(r"\d+(\.\d+)?%", text) is not None or claim.paper.startswith("≈")
    if first == "LDRT" and "APF" in text:
        return "comparison"  # LDRT's standing against APF
    if first == "SN" and stated:
        return "circular"  # an SN level: depends only on sr, chosen from the SN numbers
    if stated:
        return "level"
    return "trend"


def test_every_claim_has_the_kind_the_rules_describe():
    claims = report.claims()
    assert [c.kind for c in claims] == [_written_kind(c) for c in claims]
    kinds = {kind: [k for k, c in enumerate(claims, start=1) if c.kind == kind] for kind in report.KINDS}
    assert kinds["circular"] == [5, 6, 20, 27]  # the four SN percentages of Figs. 5, 7, 8
    assert 3 in kinds["comparison"] and 1 in kinds["level"] and 4 in kinds["trend"]


def test_the_headline_counts_each_kind_from_its_own_table(tmp_path):
    base = noisy(50.0)
    s = make_set("fig5-6", "robots", {("sn", 2): noisy(11.0), ("sn", 12): noisy(56.0),
                                      ("ldrt", 2): base + 9.0, ("apf", 2): base,
                                      ("ldrt", 12): base + 12.0, ("apf", 12): base + 1.0})
    text = report.render({"fig5-6": s}, [], tmp_path / "R.md", "python launch.py reproduce")
    headline = next(line for line in text.splitlines() if "statements, by kind" in line)
    tables = text.split("**" + report.KINDS["comparison"] + "**")[1]
    for kind, short in (("comparison", "comparisons of LDRT with APF"), ("level", "levels"),
                        ("circular", "circular SN levels (no evidence)")):
        section = text.split("**" + report.KINDS[kind] + "**")[1].split("\n\n**")[0]
        rows = [line for line in section.splitlines() if line.startswith("| ") and line.split("|")[1].strip().isdigit()]
        held = sum("**reproduced**" in line for line in rows)
        judged = sum(("**" in line.split("|")[6]) for line in rows)
        assert judged, kind
        assert f"{short}: {held} of {judged} reproduced" in headline, (kind, headline)
    assert tables  # the comparison table exists
    assert "#3" not in headline  # the headline counts; the findings list the numbers


def test_smoke_report_says_so_and_counts_nothing(tmp_path):
    s = make_set("fig5-6", "robots", {("sn", 2): noisy(11.0, n=5), ("sn", 12): noisy(56.0, n=5)})
    text = report.render({"fig5-6": s}, [], tmp_path / "R.md", "python launch.py reproduce --quick",
                         smoke=True)
    title = text.splitlines()[0]
    assert title.startswith("# Smoke run") and "not a reproduction" in title and "5 trials" in title
    assert "statements, by kind" not in text and "**reproduced**" not in text


def test_the_paper_levels_cells_verdicts_are_counted_with_the_circular_ones():
    from experiments.report.render import _headline_count

    line = _headline_count([], ["reproduced", "inconclusive"])
    assert "circular SN levels and the paper-levels cell's LDRT and APF levels (no evidence): 1 of 2 reproduced " \
           "(1 inconclusive)" in line
    assert "paper-levels" not in _headline_count([])
