"""`launch.py agent` and `launch.py view` stop within 1 s of Ctrl-C or SIGTERM at any moment:
one line on stderr, exit status 130 (SIGINT) or 143 (SIGTERM), nothing left running.

Real processes, with no broker at the endpoint: they wait for one (the case that used to take
~27 s and end in a traceback). The time is measured from the signal and printed; the tests'
own timeouts are generous, the assertion is on the measured time.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from runtime.local import free_port
from tests.processes import alive, descendants

ROOT = Path(__file__).resolve().parents[2]
WARM_UP = ("compiling", "compiled")  # a first run's compile notice, not an answer to the signal


def start(command: str, *extra: str) -> subprocess.Popen:
    port = free_port()
    argv = [sys.executable, str(ROOT / "launch.py"), command, "--connect", f"tcp/127.0.0.1:{port}"]
    argv += ["--ids", "0-1", "--join-timeout", "60"] if command == "agent" else ["--port", "0"]
    return subprocess.Popen(argv + list(extra), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def threads(pid: int) -> int:
    try:
        return len(os.listdir(f"/proc/{pid}/task"))
    except FileNotFoundError:
        return 0


def handles_sigterm(pid: int) -> bool:
    """The process catches SIGTERM (/proc/PID/status SigCgt, bit 15)."""
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    except FileNotFoundError:
        pass
    return False


def waiting(proc: subprocess.Popen, children: int = 0, timeout: float = 50.0) -> None:
    """Until the process (or each of its ``children``) waits for its broker: Zenoh's threads
    are up."""
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        assert proc.poll() is None, proc.communicate()
        pids = sorted(descendants(proc.pid)) if children else [proc.pid]
        if len(pids) >= max(children, 1) and all(threads(pid) > 3 for pid in pids):
            time.sleep(0.5)  # well inside the connect wait
            return
        time.sleep(0.1)
    raise AssertionError("the process never started waiting for its broker")


def stop(proc: subprocess.Popen, signum: int) -> tuple[float, str]:
    """Send ``signum``; (seconds until it exited, its stderr)."""
    below = descendants(proc.pid)
    sent = time.monotonic()
    proc.send_signal(signum)
    try:
        proc.wait(timeout=30)  # generous: the assertion is on the measured time
    finally:
        proc.kill()
    took = time.monotonic() - sent
    _, err = proc.communicate()
    print(f"{signal.Signals(signum).name}: exited {took:.3f} s after the signal")
    for pid in below:
        for _ in range(20):  # children exit with their parent (allow their last moment)
            if not alive(pid):
                break
            time.sleep(0.05)
        assert not alive(pid), f"process {pid} left running"
    return took, err


def said(err: str) -> list[str]:
    return [line for line in err.splitlines() if not any(w in line for w in WARM_UP)]


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("command", ["agent", "view"])
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_waiting_command_stops_within_a_second(command, signum, code):
    proc = start(command)
    waiting(proc)
    took, err = stop(proc, signum)
    assert proc.returncode == code, err
    name = "Ctrl-C (SIGINT)" if signum == signal.SIGINT else "SIGTERM"
    assert said(err) == [f"launch.py {command}: stopped by {name}"], err
    assert took < 1.0


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_an_agent_of_several_processes_stops_with_all_of_them():
    proc = start("agent", "--agents-per-process", "1")
    waiting(proc, children=2)  # one forked process per robot
    took, err = stop(proc, signal.SIGTERM)
    assert proc.returncode == 143, err
    assert said(err) == ["launch.py agent: stopped by SIGTERM"], err
    assert took < 1.0


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize("command", ["agent", "view"])
def test_a_command_stopped_while_it_starts_says_one_line(command):
    proc = start(command)
    until = time.monotonic() + 30
    while not handles_sigterm(proc.pid) and time.monotonic() < until:
        time.sleep(0.005)
    assert handles_sigterm(proc.pid)  # launch.py took the signals over: it is importing the command
    took, err = stop(proc, signal.SIGINT)
    assert proc.returncode == 130, err
    assert said(err) == [f"launch.py {command}: stopped by Ctrl-C (SIGINT)"], err
    assert took < 1.0
