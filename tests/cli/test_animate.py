"""`--animate` on a mission: the file is written for either engine; a bad path is one line."""

import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]


def launch(*args):
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


@pytest.mark.parametrize("engine", ["ideal", "networked"])
def test_animate_writes_trial_0(engine, tmp_path):
    out = launch("--engine", engine, "--robots", "3", "--targets", "3", "--duration", "30", "--loss", "0.2",
                 "--no-progress", "--no-snapshot", "--out", str(tmp_path / "run"),
                 "--animate", str(tmp_path / "film.gif"), "--animate-ticks", "12")
    assert out.returncode == 0, out.stderr
    with Image.open(tmp_path / "film.gif") as gif:
        assert gif.n_frames == 12
    # The end of the output names every file written, the animation included.
    assert out.stdout.splitlines()[-3:] == [f"results in {tmp_path / 'run'}",
                                            "  files config.json, trials.csv, summary.json",
                                            f"animation in {tmp_path / 'film.gif'}"], out.stdout


@pytest.mark.parametrize("args, fragment", [
    (["--animate", "film.avi"], "--animate film.avi: the file must end in .gif or .mp4"),
    (["--animate", "film.gif", "--animate-ticks", "0"], "--animate-ticks must be an integer >= 1"),
])
def test_bad_animation_flags_are_one_line_and_exit_2(args, fragment, tmp_path):
    out = launch("--engine", "ideal", "--out", str(tmp_path / "r"), *args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], out.stderr
