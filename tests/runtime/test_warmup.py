"""A compile is announced once, with a line of progress while it lasts and its time at the end;
a warm cache says nothing."""

import subprocess
import sys
import time
from pathlib import Path

from numba import njit

from runtime import warmup

ROOT = Path(__file__).resolve().parents[2]


def test_a_cold_compile_is_announced_with_progress_and_its_time(monkeypatch):
    monkeypatch.setattr(warmup, "cached", lambda functions: False)

    def compile_something():
        njit(lambda x: x + 1)(1)  # a real compilation, counted through numba's events
        time.sleep(0.35)

    lines = []
    warmup.warm_up_telling(compile_something, (), "the thing", lines.append, every=0.1)
    assert lines[0].startswith("compiling the thing once")
    progress = [line for line in lines[1:-1] if line.startswith("still compiling the thing: ")]
    assert progress and len(progress) == len(lines) - 2
    assert lines[-1].startswith("compiled the thing in ")
    assert int(lines[-1].rsplit("(", 1)[1].split()[0]) >= 1


def test_a_warm_cache_says_nothing(monkeypatch):
    monkeypatch.setattr(warmup, "cached", lambda functions: True)
    lines = []
    warmup.warm_up_telling(lambda: None, (), "the thing", lines.append, every=0.01)
    assert lines == []


def test_launch_warm_help_and_a_bad_argument():
    launch = [sys.executable, str(ROOT / "launch.py"), "warm"]
    helped = subprocess.run([*launch, "--help"], capture_output=True, text=True, timeout=60)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: launch.py warm")
    bad = subprocess.run([*launch, "--now"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.strip() == "launch.py warm: error: unrecognized arguments: --now"
