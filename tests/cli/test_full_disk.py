"""A disk that fills under a run: one line, no traceback, no half-written file left.

The disk is a small tmpfs mounted for the test (root only: CI and this machine run as root)
and unmounted after it; it fills when the test writes a filler file beside the run as soon
as the run has started writing (past the free-space check, as a disk shared with other
work fills).
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def small_disk(tmp_path):
    """A 16 MiB tmpfs, unmounted afterwards."""
    if os.geteuid() != 0:
        pytest.fail("this test mounts a tmpfs: run it as root (CI does)")
    where = tmp_path / "disk"
    where.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(where)], check=True)
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=True)


def fill_when_started(proc: subprocess.Popen, disk: Path, started: Path, timeout: float = 120) -> None:
    until = time.monotonic() + timeout
    while time.monotonic() < until and proc.poll() is None:
        if started.exists() and started.stat().st_size > 0:
            break
        time.sleep(0.05)
    assert started.exists(), "the run never started writing"
    with open(disk / "filler", "wb") as f:
        try:
            while True:
                f.write(bytes(1 << 20))
        except OSError:
            pass


def said(err: str) -> list[str]:
    return [line for line in err.splitlines() if "compil" not in line]


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("engine", ["ideal", "networked"])
def test_a_mission_whose_disk_fills_says_it_once(small_disk, engine):
    out = small_disk / "run"
    trials = "20000" if engine == "ideal" else "2000"
    robots = "3" if engine == "ideal" else "2"
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "--engine", engine, "--robots",
                             robots, "--targets", robots, "--duration", "5", "--trials", trials,
                             "--no-progress", "--no-snapshot", "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        fill_when_started(proc, small_disk, out / "trials.csv")
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    assert said(err) == [f"launch.py: error: cannot write the results to {out}: No space left on "
                         "device"], err
    assert not list(out.glob("*.tmp")), list(out.iterdir())


@pytest.mark.timeout(120)
def test_reproduce_checks_the_free_space_before_it_runs(small_disk):
    with open(small_disk / "filler", "wb") as f:  # leave about 1 MiB free
        f.write(bytes(15 * 2**20))
    out = small_disk / "r"
    done = subprocess.run([sys.executable, str(ROOT / "launch.py"), "reproduce", "--quick",
                           "--no-progress", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=100)
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.splitlines()
    assert line.startswith(f"launch.py reproduce: error: --out {out}: ") and "MiB free, the sets need about" in line
    assert not list(out.rglob("*")) if out.exists() else True  # nothing written
