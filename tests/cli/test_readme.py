"""The README's example output is what its command prints today (so it cannot go stale)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(180)
def test_the_readme_example_is_what_the_command_prints(tmp_path):
    readme = (ROOT / "README.md").read_text()
    found = re.search(r"`launch.py (--robots [^`]+ --out /tmp/example)`\nprints .*?```\n(.*?)```", readme,
                      re.S)
    assert found, "README: the example command and its output block"
    args = found[1].replace("/tmp/example", str(tmp_path / "example")).split()
    done = subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True,
                          timeout=150, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.replace(str(tmp_path / "example"), "/tmp/example") == found[2]


def test_ci_runs_exactly_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    found = re.search(r"Run the tests \(this is what `\.ci/run` runs\):\n\n```sh\n(.*?)\n```", readme, re.S)
    assert found, "README: the test command"
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert found[1] in ci, ".ci/run does not run the README's test command as written"
    assert not any("apt-get" in line for line in ci if not line.lstrip().startswith("#")), \
        ".ci/run installs something the README's command does not"
