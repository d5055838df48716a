"""`launch.py agent` says in one line that it succeeded: its robots, the ticks, the commands."""

import re

import pytest

from runtime.local import free_port


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize("per_process", [None, "1"])
def test_an_agent_that_succeeds_says_so_once(missions, tmp_path, per_process):
    where = f"tcp/127.0.0.1:{free_port()}"
    broker = missions.broker(where, ["--robots", "2", "--targets", "2", "--duration", "15",
                                     "--trials", "2"], tmp_path / "run")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    agent = missions.agent(where, "0-1", *(["--agents-per-process", per_process] if per_process else []))
    assert broker.wait(60) == 0 and agent.wait(10) == 0, agent.stderr
    said = [line for line in agent.stderr if "compil" not in line]
    assert len(said) == 1, agent.stderr
    found = re.fullmatch(r"launch\.py agent: done: robot\(s\) 0-1 ran to the end, (\d+) tick\(s\), "
                         r"(\d+) command\(s\) sent", said[0])
    assert found, said[0]
    assert (int(found[1]), int(found[2])) == (2 * 15, 2 * 2 * 15)  # 2 trials of 15 ticks, 2 robots
