"""The helper commands a newcomer runs from the README answer as commands do: --help prints
help and runs nothing, no interpreter warning comes first, a missing browser is one line."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=60, cwd=ROOT, **kwargs)


def test_bench_coverage_help_prints_help_and_runs_no_benchmark():
    done = run("-m", "bench.coverage", "--help")
    assert done.returncode == 0 and "--cells" in done.stdout
    assert "configurations/s" not in done.stdout + done.stderr


def test_the_parker_report_starts_with_no_runpy_warning(tmp_path):
    done = run("-m", "experiments.report.parker", str(tmp_path))
    assert "RuntimeWarning" not in done.stderr, done.stderr


def test_the_live_view_picture_without_chromium_is_one_line_and_starts_nothing(tmp_path):
    done = run("-m", "experiments.live_view_picture", str(tmp_path / "view.png"),
               env={"PATH": str(tmp_path), "RUST_LOG": "off"})
    assert done.returncode == 1 and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "apt-get install chromium chromium-driver" in lines[0], done.stderr
    assert not (tmp_path / "view.png").exists()
