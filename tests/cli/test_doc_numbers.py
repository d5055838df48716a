"""Numbers in README.md and docs/ that come from a run or from the code, checked against the
command or the definition beside them, so that none goes stale. Times are benchmarks: they
are marked as measured (with the date and the load) and never asserted."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.study import crosscheck, wall

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
WORDS = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve"]


@pytest.mark.timeout(180)
def test_the_seed_1_figures_of_docs_hosts_are_what_the_command_prints(tmp_path):
    text = (ROOT / "docs" / "hosts.md").read_text()
    found = re.search(r"`python launch.py (--engine ideal [^`]+)`: observation ([\d.]+) %,\s+coverage ([\d.]+) %",
                      text)
    assert found, "docs/hosts.md: the ideal-engine command and its two figures"
    args = [*found[1].split(), "--json", "--no-progress", "--no-snapshot", "--out", str(tmp_path / "run")]
    done = subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True,
                          timeout=150, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert (f"{summary['observation']:.2f}", f"{summary['coverage']:.2f}") == (found[2], found[3])


def test_the_readme_counts_the_study_cross_checks_and_wall_runs_it_has():
    checks = re.search(r"checks (\w+) sampled points on the networked engine", README)
    assert checks, "README: the count of the study's cross-checked points"
    assert checks[1] == WORDS[len(crosscheck.POINTS)]
    runs = re.search(r"launch.py study --wall +# the real network: (\d+) wall-clock runs", README)
    assert runs, "README: the count of the real-network runs"
    assert int(runs[1]) == len(wall.plan())


def test_times_in_the_readme_say_when_and_at_what_load_they_were_measured():
    wall_time = re.search(r"wall-clock runs over Zenoh \(([^)]*)\)", README)
    assert wall_time, "README: the real-network section's time"
    assert re.search(r"measured on \d{4}-\d\d-\d\d at load [\d.]+", wall_time[1]), wall_time[1]
