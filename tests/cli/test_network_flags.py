"""Issue 19's mission flags reach the scenario (and bad values are refused by argparse)."""

import pytest

from cli.mission import mission_parser, scenario_from_args


def scenario(*argv):
    return scenario_from_args(mission_parser().parse_args(list(argv)))


def test_delay_model_flag():
    s = scenario("--latency", "0.1", "--jitter", "0.2", "--delay-model", "exponential")
    assert (s.network.latency, s.network.jitter, s.network.delay_model) == (0.1, 0.2, "exponential")
    assert scenario("--latency", "0.1").network.delay_model == "uniform"
    with pytest.raises(SystemExit) as refused:
        scenario("--delay-model", "lognormal")
    assert refused.value.code == 2


def test_the_help_says_what_latency_and_jitter_mean():
    text = " ".join(mission_parser().format_help().split())
    assert "--latency L --jitter L is L + U[0, L)" in text
    assert "latency + JITTER x Exp(1), minimum L, mean L + JITTER" in text


def test_forget_unanswered_flag():
    assert scenario("--memory", "3", "--forget-unanswered").forget_unanswered is True
    assert scenario("--memory", "3").forget_unanswered is False


def test_delay_groups_flag(capsys):
    assert scenario("--delay-groups", "3").network.delay_groups == 3
    with pytest.raises(SystemExit) as refused:
        scenario("--robots", "4", "--delay-groups", "5")
    assert refused.value.code == 2
    assert capsys.readouterr().err.strip() == ("launch.py: error: --delay-groups must be an integer in "
                                               "[0, robots = 4] (0: a delay_table draw per message), got 5")
