"""Sweeps on a Dask cluster (``--scheduler``): a real ``dask scheduler`` and two ``dask worker``
processes on loopback. The results are those of a local run bit for bit, a resume recomputes
only what is missing or damaged, and a worker killed mid-sweep loses and doubles nothing."""

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from experiments.pools import PoolError, WrongWorker, run_checked, scheduler_address, worker_identity
from experiments.runner import run_sweeps
from experiments.sweep import load_sweep
from tests.dask_lab import dask_lab
from tests.experiments.sweeps import SMALL, SNAP, read_rows

ROOT = Path(__file__).resolve().parents[2]

# Long enough per configuration (~0.3-1 s) that a worker is mid-task when it is killed.
SLOW = """\
name = "slow"
strategies = ["ldrt", "apf"]
trials = 40
seed = 9

[base]
duration = 1000.0

[[axis]]
robots  = [8, 9, 10, 11, 12]
targets = [8, 9, 10, 11, 12]
"""


def reproduce(*args, timeout=240):
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), "reproduce", "--no-report", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def rows_of(out, name):
    """trials.csv's rows as sorted tuples: every column, values as written."""
    return sorted(tuple(r.values()) for r in read_rows(out / name / "trials.csv"))


def entries_of(out, name):
    """summary.json's entries without what differs between runs (when, how long, which run)."""
    summary = json.loads((out / name / "summary.json").read_text())
    return {e["id"]: {k: v for k, v in e.items() if k not in ("seconds", "run", "finished")}
            for e in summary["configurations"]}


def local_run(tmp_path, files, name="local"):
    out = tmp_path / name
    run_sweeps([load_sweep(f) for f in files], out, jobs=1, progress=False, log=open(os.devnull, "w"))
    return out


@pytest.mark.slow
def test_a_cluster_sweep_equals_the_local_one_and_resumes_the_same(tmp_path):
    files = [tmp_path / "small.toml", tmp_path / "snap.toml"]
    files[0].write_text(SMALL)
    files[1].write_text(SNAP)
    local = local_run(tmp_path, files)
    with dask_lab(tmp_path) as lab:
        out = tmp_path / "cluster"
        done = reproduce(*map(str, files), "--scheduler", lab.address, "--out", str(out))
        assert done.returncode == 0, done.stderr
        assert f"on {lab.address}" in done.stdout and "(2 workers there now)" in done.stdout
        assert "reproduce: 100%" in done.stderr and "6/6" in done.stderr  # the same progress bar
        for name in ("small", "snap"):
            assert rows_of(out, name) == rows_of(local, name)
            assert entries_of(out, name) == entries_of(local, name)  # checksums included
        # Tracks computed on a worker are the same file bytes as here.
        for track in (local / "snap" / "tracks").iterdir():
            assert (out / "snap" / "tracks" / track.name).read_bytes() == track.read_bytes()

        # Resume: nothing to do; then damage one row and lose a whole configuration's entry.
        again = reproduce(*map(str, files), "--scheduler", lab.address, "--out", str(out))
        assert again.returncode == 0 and "computed 0 configurations" in again.stdout, again.stdout
        path = out / "small" / "trials.csv"
        lines = path.read_text().splitlines(keepends=True)
        cells = lines[1].rstrip("\n").split(",")
        cells[-1] = cells[-1][:5]  # a value cut short, as by a kill mid-write
        lines[1] = ",".join(cells) + "\n"
        path.write_text("".join(lines))
        resumed = reproduce(*map(str, files), "--scheduler", lab.address, "--out", str(out))
        assert resumed.returncode == 0, resumed.stderr
        assert "failed their checksum" in resumed.stdout
        assert "computed 1 configurations" in resumed.stdout, resumed.stdout
        assert rows_of(out, "small") == rows_of(local, "small")


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_and_doubles_nothing(tmp_path):
    (tmp_path / "slow.toml").write_text(SLOW)
    sweep = load_sweep(tmp_path / "slow.toml")
    local = local_run(tmp_path, [tmp_path / "slow.toml"])
    first_done = threading.Event()

    class Log:
        """The runner's --verbose lines: the first says one configuration is finished."""

        def write(self, text):
            if text.startswith("done "):
                first_done.set()

        def flush(self):
            pass

    with dask_lab(tmp_path) as lab:
        out = tmp_path / "cluster"
        failure = []

        def sweep_on_cluster():
            try:
                run_sweeps([sweep], out, jobs=1, progress=False, verbose=True, log=Log(),
                           scheduler=lab.address)
            except BaseException as exc:  # reported by the assertion below
                failure.append(exc)
                first_done.set()

        runner = threading.Thread(target=sweep_on_cluster)
        runner.start()
        assert first_done.wait(timeout=180) and not failure, failure
        with lab.client() as client:
            names = {a: w["name"] for a, w in client.scheduler_info(n_workers=-1)["workers"].items()}
            busy = [names[a] for a, keys in client.processing().items() if keys]
            assert busy, "no worker had a configuration in flight"
            lab.kill_worker(busy[0])
        runner.join(timeout=240)
        assert not runner.is_alive() and not failure, failure
    rows = rows_of(out, "slow")
    keys = [(r[0], r[-3]) for r in rows]  # (config_id, trial)
    assert len(keys) == len(set(keys)) == len(sweep.configurations) * sweep.trials
    assert rows == rows_of(local, "slow")
    assert entries_of(out, "slow") == entries_of(local, "slow")


def test_scheduler_addresses_are_checked():
    assert scheduler_address("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    assert scheduler_address("tls://[::1]:8786") == "tls://[::1]:8786"
    for bad in ("localhost", "127.0.0.1:8786", "tcp://host", "tcp://host:0", "tcp://host:99999",
                "http://host:8786", "tcp://:8786"):
        with pytest.raises(PoolError, match="must be tcp://HOST:PORT"):
            scheduler_address(bad)


def test_a_worker_of_other_code_refuses_the_task():
    mine = worker_identity()
    expected = {"engine": mine["engine"], "versions": mine["versions"]}
    assert run_checked(expected, sum, [1, 2]) == 3
    with pytest.raises(WrongWorker, match="runs engine .* the client engine 0000 .* same checkout"):
        run_checked({**expected, "engine": "0000"}, sum, [1, 2])
    with pytest.raises(WrongWorker, match="numba 0.0"):
        run_checked({**expected, "versions": {**expected["versions"], "numba": "0.0"}}, sum, [1])


@pytest.mark.parametrize("args, fragment", [
    (["--scheduler", "localhost"], "argument --scheduler: must be tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"], "--jobs and --scheduler cannot be combined"),
])
def test_bad_scheduler_flags_are_one_line(args, fragment, tmp_path):
    (tmp_path / "small.toml").write_text(SMALL)
    done = reproduce(str(tmp_path / "small.toml"), "--out", str(tmp_path / "o"), *args)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and fragment in lines[0], done.stderr


@pytest.mark.slow  # the client tries for experiments.pools.CONNECT_TIMEOUT_S (10 s) before giving up
def test_an_unreachable_scheduler_is_one_line_before_anything_runs(tmp_path):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    (tmp_path / "small.toml").write_text(SMALL)
    done = reproduce(str(tmp_path / "small.toml"), "--out", str(tmp_path / "o"),
                     "--scheduler", f"tcp://127.0.0.1:{port}")
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in lines[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
@pytest.mark.timeout(900)  # with the local study of the fixture when this test asks for it first
def test_the_study_runs_its_sweeps_on_a_cluster_with_the_local_numbers(tmp_path, study_from_nothing):
    def study(*args):
        return subprocess.run([sys.executable, str(ROOT / "launch.py"), "study", "--trials", "2",
                               "--no-crosscheck", "--no-progress", *args], capture_output=True, text=True,
                              timeout=400, cwd=ROOT)

    status, local, _ = study_from_nothing  # the same study at 2 trials, run here on local processes
    assert status == 0
    with dask_lab(tmp_path) as lab:
        out = tmp_path / "cluster"
        done = study("--out", str(out), "--figures", str(out / "figures"), "--report", str(out / "S.md"),
                     "--scheduler", lab.address)
        assert done.returncode == 0, done.stderr
        assert f"on {lab.address}" in done.stdout
    sets = sorted(p.name for p in local.iterdir() if (p / "trials.csv").exists())
    assert sets and sets == sorted(p.name for p in out.iterdir() if (p / "trials.csv").exists())
    for name in sets:
        assert rows_of(out, name) == rows_of(local, name), name


def test_study_takes_the_scheduler_flag_with_one_line_errors(tmp_path):
    for args, fragment in ((["--scheduler", "localhost"], "argument --scheduler: must be tcp://HOST:PORT"),
                           (["--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"],
                            "--jobs and --scheduler cannot be combined")):
        done = subprocess.run([sys.executable, str(ROOT / "launch.py"), "study", "--out", str(tmp_path / "o"),
                               *args], capture_output=True, text=True, timeout=120, cwd=ROOT)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and fragment in lines[0], done.stderr
