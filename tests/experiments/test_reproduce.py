"""Tests for `launch.py reproduce` (cli.reproduce, experiments.runner): end to end, resume after
a real kill, CLI errors."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli.reproduce import main
from metrics.stats import mean_ci95
from tests.experiments.sweeps import SMALL, SNAP, read_rows

ROOT = Path(__file__).resolve().parents[2]

def run_small(tmp_path, jobs, name="out"):
    (tmp_path / "small.toml").write_text(SMALL)
    (tmp_path / "snap.toml").write_text(SNAP)
    out = tmp_path / name
    status = main([str(tmp_path / "small.toml"), str(tmp_path / "snap.toml"), "--jobs", str(jobs),
                   "--out", str(out), "--figures", str(out / "figures"),
                   "--report", str(out / "REPRODUCTION.md"), "--no-progress"])
    assert status == 0
    return out


@pytest.mark.timeout(120)
def test_small_sweep_end_to_end_writes_csv_json_figures_report(tmp_path):
    out = run_small(tmp_path, jobs=1)
    rows = read_rows(out / "small" / "trials.csv")
    assert len(rows) == 2 * 2 * 3  # points x strategies x trials
    assert list(rows[0]) == ["config_id", "strategy", "robots", "targets", "trial",
                             "observation", "coverage"]
    summary = json.loads((out / "small" / "summary.json").read_text())
    assert summary["complete"] and summary["done"] == summary["total"] == 4
    for entry in summary["configurations"]:
        mine = [float(r["observation"]) for r in rows if r["config_id"] == entry["id"]]
        assert len(mine) == 3
        mean, half = mean_ci95(mine)
        assert entry["observation"]["mean"] == pytest.approx(mean, abs=1e-12)
        assert entry["observation"]["ci95"] == pytest.approx(half, abs=1e-12)
        assert entry["scenario"]["strategy"] == entry["strategy"]
        assert 0.0 <= mean <= 100.0
    for png in ("small_observation.png", "snap_ldrt.png", "snap_apf.png"):
        data = (out / "figures" / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000
    tracks = list((out / "snap" / "tracks").glob("*.npz"))
    assert len(tracks) == 2
    with np.load(tracks[0]) as t:
        assert t["robot_positions"].shape == (1, 31, 3, 2)
        assert t["target_positions"].shape == (1, 31, 2, 2)
    report = (out / "REPRODUCTION.md").read_text()
    assert "![small_observation](figures/small_observation.png)" in report
    assert "| small | 4 of 4 |" in report
    assert "not comparable" in report  # the paper's sets were not run here


@pytest.mark.timeout(120)
def test_the_report_leaves_out_sets_of_other_pipelines_in_the_same_folder(tmp_path):
    out = run_small(tmp_path, jobs=1)
    other = json.loads((out / "small" / "summary.json").read_text())
    other["set"] = "study-other"  # what the network study writes beside the reproduction
    (out / "study-other").mkdir()
    (out / "study-other" / "summary.json").write_text(json.dumps(other))
    (out / "study-other" / "trials.csv").write_bytes((out / "small" / "trials.csv").read_bytes())
    run_small(tmp_path, jobs=1)  # resumes: nothing to compute, the report again
    report = (out / "REPRODUCTION.md").read_text()
    assert "| small | 4 of 4 |" in report and "study-other" not in report


@pytest.mark.timeout(180)
def test_spawned_workers_give_the_same_numbers_as_one_process(tmp_path):
    one = run_small(tmp_path, jobs=1, name="one")
    two = run_small(tmp_path, jobs=2, name="two")
    key = lambda r: (r["config_id"], int(r["trial"]))  # noqa: E731 - completion order differs
    a = sorted(read_rows(one / "small" / "trials.csv"), key=key)
    b = sorted(read_rows(two / "small" / "trials.csv"), key=key)
    assert a == b
    pids = {e["run"] for e in json.loads((two / "small" / "summary.json").read_text())["configurations"]}
    assert len(pids) == 1


RESUME = """\
name = "resume"
strategies = ["ldrt", "apf", "sn"]
trials = 40
seed = 9

[base]
duration = 1500.0

[[axis]]
robots  = [10, 12]
targets = [10, 12]
"""


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_killed_sweep_resumes_and_computes_only_the_rest(tmp_path):
    sweep = tmp_path / "resume.toml"
    sweep.write_text(RESUME)
    out = tmp_path / "out"
    command = [sys.executable, str(ROOT / "launch.py"), "reproduce", str(sweep), "--jobs", "1",
               "--out", str(out), "--no-report", "--no-progress", "--verbose"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    first = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=env, start_new_session=True)
    try:
        line = first.stdout.readline()  # the event: the first configuration is on disk
        assert line.startswith("done resume "), (line, first.stderr.read())
        os.killpg(first.pid, signal.SIGKILL)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=30)
        first.stdout.close()
        first.stderr.close()
    assert first.returncode == -signal.SIGKILL

    summary = json.loads((out / "resume" / "summary.json").read_text())
    done_before = {e["id"]: e for e in summary["configurations"]}
    total = summary["total"]
    assert total == 6 and 1 <= len(done_before) < total
    # A kill can tear a row mid-write: the resume must drop it, not trust it.
    with open(out / "resume" / "trials.csv", "a") as f:
        f.write("deadbeef,ldrt,10,10,3,0.5")

    second = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env,
                            timeout=200)
    assert second.returncode == 0, second.stderr
    k = len(done_before)
    assert f"resuming: {k} of {total} configurations already done, computing {total - k}" \
        in second.stdout
    assert second.stdout.count("done resume ") == total - k
    summary = json.loads((out / "resume" / "summary.json").read_text())
    assert summary["complete"]
    entries = {e["id"]: e for e in summary["configurations"]}
    runs = {e["run"] for e in entries.values()}
    assert len(runs) == 2  # the killed run's and the resuming run's
    for config_id, before in done_before.items():
        assert entries[config_id] == before  # kept, not recomputed
    rows = read_rows(out / "resume" / "trials.csv")
    assert len(rows) == total * 40
    assert len({(r["config_id"], r["trial"]) for r in rows}) == total * 40
    assert set(r["config_id"] for r in rows) == set(entries)

    third = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env, timeout=60)
    assert third.returncode == 0
    assert f"resuming: {total} of {total} configurations already done, computing 0" in third.stdout
    assert json.loads((out / "resume" / "summary.json").read_text()) == summary


def test_malformed_sweep_exits_2_with_one_line_naming_key_and_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.replace("duration = 40.0", "duraton = 40.0"))
    assert main([str(bad), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{bad}:7: unknown key 'duraton' in [base]" in err
    assert not (tmp_path / "o").exists()


def test_bad_flags_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["--jobs", "0"])
    assert info.value.code == 2
    assert "--jobs: must be a positive integer, got 0" in capsys.readouterr().err
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(SMALL)
    b.write_text(SMALL)
    assert main([str(a), str(b), "--out", str(tmp_path / "o")]) == 2
    assert "two sweep files use the name 'small'" in capsys.readouterr().err


def test_same_configuration_in_two_sets_is_computed_once(tmp_path):
    (tmp_path / "a.toml").write_text(SMALL)
    (tmp_path / "b.toml").write_text(SMALL.replace('name = "small"', 'name = "again"'))
    out = tmp_path / "out"
    assert main([str(tmp_path / "a.toml"), str(tmp_path / "b.toml"), "--jobs", "1", "--out",
                 str(out), "--no-report", "--no-progress"]) == 0
    a = json.loads((out / "small" / "summary.json").read_text())["configurations"]
    b = json.loads((out / "again" / "summary.json").read_text())["configurations"]
    assert [e["id"] for e in a] == [e["id"] for e in b]
    assert all("reused_from" in e for e in b) and not any("reused_from" in e for e in a)
    rows_a = read_rows(out / "small" / "trials.csv")
    rows_b = read_rows(out / "again" / "trials.csv")
    assert rows_a == rows_b


def test_results_of_other_engine_code_are_recomputed(tmp_path, capsys):
    (tmp_path / "small.toml").write_text(SMALL)
    args = [str(tmp_path / "small.toml"), "--jobs", "1", "--out", str(tmp_path / "out"),
            "--no-report", "--no-progress"]
    assert main(args) == 0
    path = tmp_path / "out" / "small" / "summary.json"
    summary = json.loads(path.read_text())
    assert len(summary["engine"]) == 16
    capsys.readouterr()
    assert main(args) == 0
    assert "computing 0" in capsys.readouterr().out
    summary["engine"] = "0" * 16  # as if written by different engine code
    path.write_text(json.dumps(summary))
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "resuming" not in out and "computed 4 configurations" in out
    assert len(read_rows(tmp_path / "out" / "small" / "trials.csv")) == 12
