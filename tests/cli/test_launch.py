"""The command line: one-line errors with exit 2, the JSON summary, the run folder."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def launch(*args, timeout=300):
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.mark.parametrize("args, fragment", [
    (["--robots", "0"], "--robots must be an integer in [1, 100000], got 0"),
    (["--robots", "-1"], "--robots must be"),
    (["--sensing-radius", "-5"], "--sensing-radius must be > 0"),
    (["--strategy", "greedy"], "invalid choice: 'greedy'"),
    (["--search-wall", "bounce"], "invalid choice: 'bounce' (choose from 'stay', 'reflect')"),
    (["--comm-radius", "1000"], "--comm-radius must be at most the arena diagonal"),
    (["--loss", "2"], "--loss must be a probability in [0, 1]"),
    (["--burst", "0.1"], "--burst takes PGB,PBG"),
    (["--trials", "many"], "invalid int value: 'many'"),
    (["--nonsense"], "unrecognized arguments: --nonsense"),
    (["--density", "0"], "--density must be > 0 (robots per 100 x 100 m"),
    (["--density", "12", "--arena-size", "50"], "--density and --arena-size cannot be combined"),
    (["--memory", "-2"], "--memory must be an integer number of ticks in [0, 1000], got -2"),
    (["--memory", "two"], "invalid int value: 'two'"),
    (["--radio", "cone"], "invalid choice: 'cone'"),
    (["--radio-width", "0"], "--radio-width must be > 0"),
    (["--command-loss", "-0.5"], "--command-loss must be a probability in [0, 1]"),
    (["--do1", "7"], "--do1 must keep do1 < do2, got do1 = 7 and do2 = 6"),
    (["--dr2", "-1"], "--dr2 must be >= 0"),
    (["--acmommt-weights", "half"], "invalid choice: 'half'"),
    (["--acmommt-observed-weight", "2"], "--acmommt-observed-weight must be a probability in [0, 1]"),
])
def test_bad_flags_get_one_line_and_exit_2(args, fragment, tmp_path):
    out = launch("--engine", "ideal", "--out", str(tmp_path / "r"), *args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], out.stderr
    assert "Traceback" not in out.stderr


def test_malformed_config_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("robots = [\n")
    out = launch("--engine", "ideal", "--config", str(bad))
    assert out.returncode == 2 and "malformed TOML" in out.stderr
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("robotz = 3\n")
    out = launch("--engine", "ideal", "--config", str(unknown))
    assert out.returncode == 2 and "unknown field `robotz`" in out.stderr


def test_mission_writes_results_and_json(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text('strategy = "apf"\nduration = 100\n[network]\nloss = 0.1\n')
    out = launch("--engine", "ideal", "--config", str(cfg), "--robots", "4", "--trials", "3",
                 "--seed", "5", "--out", str(tmp_path / "run"), "--json", "--no-progress")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    for key in ("observation", "coverage", "observation_ci95", "coverage_ci95", "trials", "seed",
                "configuration"):
        assert key in summary
    assert summary["trials"] == 3 and summary["seed"] == 5
    assert summary["configuration"]["robots"] == 4
    assert summary["configuration"]["strategy"] == "apf"  # from the file
    assert summary["configuration"]["network"]["loss"] == 0.1
    run = tmp_path / "run"
    rows = list(csv.DictReader(open(run / "trials.csv")))
    assert [int(r["trial"]) for r in rows] == [0, 1, 2]
    mean = sum(float(r["observation"]) for r in rows) / 3
    assert abs(mean - summary["observation"]) < 1e-9
    assert json.loads((run / "config.json").read_text())["scenario"]["seed"] == 5
    assert (run / "snapshot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_density_grows_the_arena_and_overrides_a_files_arena(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text("arena_size = 50.0\nduration = 5\n")
    out = launch("--engine", "ideal", "--config", str(cfg), "--density", "12", "--robots", "48",
                 "--targets", "48", "--out", str(tmp_path / "run"), "--json", "--no-progress",
                 "--no-snapshot")
    assert out.returncode == 0, out.stderr
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["scenario"]["arena_size"] == 200.0  # 48 robots at 12 per 100 x 100 m
    assert "--density" in config["command"]
