"""``launch.py compare``: paired differences on hand cases, resume, unpaired folders, bad --vary."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.compare import all_late_note, delivery_shares
from world.config import Scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["--robots", "6", "--targets", "6", "--duration", "60", "--trials", "6", "--no-progress"]


def launch(*args, timeout=600):
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def compare_json(*args) -> dict:
    done = launch("compare", *SMALL, "--json", *args)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_loss_1_equals_nobody_in_range_bit_for_bit(tmp_path):
    # Every message lost, or nobody within cr: either way no robot hears a neighbour, so the
    # two settings are the same runs, trial by trial: difference 0 +- 0, equivalent.
    result = compare_json("--vary", "loss=1,0", "--vary", "comm-radius=30,0.001", "--zip",
                          "--out", str(tmp_path / "c"))
    lossy, alone = result["settings"]
    assert (lossy["label"], alone["label"]) == ("loss=1 comm-radius=30", "loss=0 comm-radius=0.001")
    for metric in ("observation", "coverage"):
        d = alone["difference"][metric]
        assert (d["mean"], d["ci95"], d["verdict"]) == (0.0, 0.0, "equivalent"), d
        assert lossy[metric] == alone[metric]
    assert Path(lossy["out"]) == tmp_path / "c" / "01_loss=1_comm-radius=30"
    a = (Path(lossy["out"]) / "trials.csv").read_text().splitlines()
    b = (Path(alone["out"]) / "trials.csv").read_text().splitlines()
    assert [r.split(",")[:3] for r in a] == [r.split(",")[:3] for r in b]  # trial, observation, coverage
    assert lossy["shares"]["lost"] == 1.0 and alone["shares"] is None


def test_known_sign_and_resume(tmp_path):
    # A sensing radius of 5 m instead of 15 m sees fewer targets in every world.
    out = tmp_path / "c"
    result = compare_json("--vary", "sensing_radius=15,5", "--margin", "0.5", "--out", str(out))
    d = result["settings"][1]["difference"]["observation"]
    assert d["mean"] + d["ci95"] < 0 and d["verdict"] == "different", d
    # The same command again computes nothing: both settings are reused from the folder.
    again = launch("compare", *SMALL, "--json", "--vary", "sensing_radius=15,5", "--margin", "0.5",
                   "--out", str(out))
    assert again.returncode == 0 and again.stderr.count("finished earlier, reused") == 2, again.stderr
    assert json.loads(again.stdout)["settings"] == result["settings"]
    # Another comparison there is refused in one line.
    other = launch("compare", *SMALL, "--vary", "sensing_radius=15,6", "--out", str(out))
    assert other.returncode == 2 and "holds another comparison" in other.stderr
    assert len(other.stderr.strip().splitlines()) == 1


def test_baseline_flag_flips_the_sign(tmp_path):
    result = compare_json("--vary", "sensing_radius=15,5", "--baseline", "sensing_radius=5",
                          "--out", str(tmp_path / "c"))
    assert result["baseline"] == "sensing_radius=5"
    assert result["settings"][0]["difference"]["observation"]["mean"] > 0


def mission(out: Path, *args: str) -> Path:
    done = launch("--engine", "ideal", *SMALL, "--no-snapshot", "--out", str(out), *args)
    assert done.returncode == 0, done.stderr
    return out


def test_run_folders_paired_and_refused(tmp_path):
    a = mission(tmp_path / "a")
    b = mission(tmp_path / "b", "--loss", "1")
    done = launch("compare", str(a), str(b), "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["settings"][1]["differs_in"] == {"network.loss": 1.0}
    assert "differs from the baseline in: network.loss 1.0" in done.stderr
    seed = mission(tmp_path / "seed", "--seed", "1")
    fewer = mission(tmp_path / "fewer", "--trials", "5")
    for other, why in ((seed, "seed 0 against 1"), (fewer, "trials 0-5 (6) against 0-4 (5)")):
        refused = launch("compare", str(a), str(other))
        assert refused.returncode == 2, refused.stderr
        lines = refused.stderr.strip().splitlines()
        assert len(lines) == 1 and "not paired" in lines[0] and why in lines[0], lines


@pytest.mark.parametrize("args, fragment", [
    (["--vary", "loss"], "--vary takes NAME=V1,V2,..."),
    (["--vary", "los=0,1"], "--vary los: not a scenario field or flag"),
    (["--vary", "loss=0,2"], "--vary loss=2: network.loss must be a probability in [0, 1]"),
    (["--vary", "memory=0,x"], "--vary memory=x: must be an integer"),
    (["--vary", "loss=0,,1"], "an empty value"),
    (["--vary", "seed=0,1"], "every setting on the same seed"),
    (["--vary", "loss=0"], "compare needs at least two settings"),
    (["--vary", "loss=0,0.1", "--vary", "memory=0,1,2", "--zip"], "the same number of values"),
    (["--vary", "loss=0,0.1", "--baseline", "loss=0.5"], "--baseline loss=0.5: not one of the settings"),
    (["--vary", "loss=0,0.1", "--margin", "0"], "--margin must be"),
    (["--vary", "burst=off,0.1"], "--vary burst=0.1: burst takes off or PGB:PBG"),
    (["--vary", "strategy=ldrt,greedy"], "--vary strategy=greedy: strategy must be one of"),
    (["--vary", "loss=0,0.1", "--animate", "x.gif"], "--animate is a mission's flag"),
    ([], "compare needs --vary"),
])
def test_bad_input_is_one_line(args, fragment, tmp_path):
    done = launch("compare", "--out", str(tmp_path / "c"), *args)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], lines
    assert not (tmp_path / "c").exists()


def test_delivery_shares_and_the_late_line():
    counters = {"requests_in_range": 100, "requests_lost": 20, "requests_late": 0,
                "responses_sent": 80, "responses_lost": 16, "responses_late": 64}
    assert delivery_shares(counters) == {"on_time": 0.0, "late": 0.64, "lost": 0.36}
    s = Scenario()
    assert all_late_note(counters, s) == ("every response arrived after the decision point (0.5 s): "
                                          "with memory 0 this is loss 1")
    assert "reports kept in memory (<= 3 ticks old)" in all_late_note(counters, scenario_from_dict({"memory": 3}))
    assert all_late_note({**counters, "responses_late": 63}, s) is None  # one was on time
    # With the too-old counter: late responses split into those memory can use and the rest.
    counted = {**counters, "responses_too_old": 16}
    assert delivery_shares(counted) == {"on_time": 0.0, "late_within_memory": 0.48, "too_old": 0.16,
                                        "lost": 0.36}
    every = {**counters, "responses_too_old": 64}
    assert all_late_note(every, scenario_from_dict({"memory": 3})).endswith(
        "all too old for memory 3, so this is loss 1")
    assert delivery_shares({"requests_in_range": 0}) is None


def test_a_mission_says_when_every_response_was_late(tmp_path):
    done = launch("--engine", "ideal", *SMALL, "--no-snapshot", "--latency", "0.3",
                  "--out", str(tmp_path / "m"))
    assert done.returncode == 0, done.stderr
    assert "every response arrived after the decision point (0.5 s): with memory 0 this is loss 1" \
        in done.stdout


@pytest.mark.timeout(300)
def test_the_readme_example_is_what_the_command_prints(tmp_path):
    import re

    readme = (ROOT / "README.md").read_text()
    found = re.search(r"`launch.py (compare [^`]+ --out /tmp/compare)`\nprints .*?```\n(.*?)```", readme, re.S)
    assert found, "README: the compare example and its output block"
    args = found[1].replace("/tmp/compare", str(tmp_path / "compare")).split()
    done = launch(*args)
    assert done.returncode == 0, done.stderr
    assert done.stdout.replace(str(tmp_path / "compare"), "/tmp/compare") == found[2]


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_ctrl_c_keeps_the_finished_settings_and_the_same_command_resumes(tmp_path):
    import signal

    out = tmp_path / "c"
    args = [sys.executable, str(ROOT / "launch.py"), "compare", "--trials", "40", "--duration", "1000",
            "--no-progress", "--vary", "sensing_radius=15,10,5", "--out", str(out)]
    run = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    said = []
    for line in run.stderr:
        said.append(line)
        if line.startswith("setting 2/3"):
            run.send_signal(signal.SIGINT)
            break
    rest = run.communicate(timeout=120)[1]
    assert run.returncode == 130, "".join(said) + rest
    assert "interrupted after 1 of 3 setting(s)" in rest and "rerun the same command to resume" in rest
    again = subprocess.run(args + ["--json"], cwd=ROOT, capture_output=True, text=True, timeout=280)
    assert again.returncode == 0, again.stderr
    assert "setting 1/3 (sensing_radius=15): finished earlier, reused" in again.stderr
    assert "setting 2/3 (sensing_radius=10): 40 trial(s)" in again.stderr
    assert [s["trials"] for s in json.loads(again.stdout)["settings"]] == [40, 40, 40]
