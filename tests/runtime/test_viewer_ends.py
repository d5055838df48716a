"""`launch.py view` says when the mission ends and when its broker dies, and with
--exit-after-end it exits then: 0 after the end, 1 when the broker went first."""

import signal
import time

import pytest

from runtime.local import free_port

MISSION = ["--robots", "2", "--targets", "2", "--duration", "20"]


def lines_after_url(viewer) -> list[str]:
    return [line for line in viewer.stderr if "compil" not in line]


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_the_viewer_says_the_broker_died_and_exits(missions, tmp_path):
    where = f"tcp/127.0.0.1:{free_port()}"
    broker = missions.broker(where, MISSION, tmp_path / "run", "--join-timeout", "60")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    viewer = missions.viewer(where, "--exit-after-end")
    viewer.wait_line("live view of run", 60)
    time.sleep(1.0)  # it has seen the broker's token
    broker.popen.send_signal(signal.SIGKILL)
    killed = time.monotonic()
    assert viewer.wait(15) == 1
    print(f"the viewer exited {time.monotonic() - killed:.2f} s after the broker was killed")
    (line,) = lines_after_url(viewer)
    assert line.startswith("launch.py view: error: the broker is gone"), viewer.stderr


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_the_viewer_says_the_mission_ended_and_exits(missions, tmp_path):
    where = f"tcp/127.0.0.1:{free_port()}"
    broker = missions.broker(where, MISSION, tmp_path / "run")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    viewer = missions.viewer(where, "--exit-after-end")
    viewer.wait_line("live view of run", 60)
    agent = missions.agent(where, "0-1")
    assert broker.wait(60) == 0 and agent.wait(10) == 0
    assert viewer.wait(15) == 0
    assert lines_after_url(viewer) == ["launch.py view: mission ended: done"], viewer.stderr
