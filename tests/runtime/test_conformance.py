"""An agent written from docs/protocol.md alone (tests/runtime/conformance_agent.py: only zenoh
and a MessagePack codec) runs missions with the real broker: alone, beside ``launch.py agent``,
with loss, latency, credentials, several trials and both clocks, and not one of its messages
is invalid. Breaking a rule on purpose shows what the broker does then: it drops only the bad
entry, fails only that robot, tells its node, and a run with no robot left fails loudly.

``LDRT_CONFORMANCE_AGENT="COMMAND ARGS"`` runs the tests without a mistake against another
agent (docs/protocol.md, "Writing an agent in another language"); what they check is the
protocol's outcome (exit status, the broker's results, the words of the Failed notice)."""

from __future__ import annotations

import ast
import csv
import json
from pathlib import Path

import pytest

from runtime.local import free_port
from tests.runtime.missions import CONFORMANCE

pytestmark = pytest.mark.timeout(180)
ROOT = Path(__file__).resolve().parents[2]

LOSSY = ["--robots", "6", "--targets", "6", "--seed", "3", "--duration", "60", "--trials", "2",
         "--loss", "0.2", "--latency", "0.1", "--jitter", "0.3"]


def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


def users_file(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    path = tmp_path / "users"
    path.write_text("agents:conformance-secret\n")
    path.chmod(0o600)
    return path, {"LDRT_ZENOH_PASSWORD": "conformance-secret"}


def test_the_conformance_agent_imports_nothing_of_the_project():
    tree = ast.parse(Path(CONFORMANCE).read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module}
    project = {p.name for p in Path(CONFORMANCE).parents[2].iterdir() if (p / "__init__.py").exists()}
    assert imported & project == set(), imported & project
    assert {"zenoh"} <= imported and imported & {"msgpack", "msgspec"}


def test_alone_with_credentials_loss_latency_and_two_trials(missions, tmp_path):
    users, env = users_file(tmp_path)
    where = endpoint()
    broker = missions.broker(where, LOSSY, tmp_path / "alone", "--users", str(users),
                             "--grant", "agents=*")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    agent = missions.conformance(where, "0-5", "--user", "agents", env=env)
    summary = broker.summary()
    assert broker.wait(30) == 0 and agent.wait(10) == 0, agent.stderr
    assert summary["messages"]["invalid"] == 0, summary["invalid_reasons"]
    assert summary["status"] == "complete" and summary["trials"] == 2 and summary["deterministic"]
    assert summary["messages"]["requests_lost"] > 0 and summary["messages"]["responses_late"] > 0


def test_the_tests_can_be_pointed_at_another_agent(missions, tmp_path, monkeypatch):
    """$LDRT_CONFORMANCE_AGENT names the agent command; here launch.py agent stands in for it."""
    import sys

    monkeypatch.setenv("LDRT_CONFORMANCE_AGENT", f"{sys.executable} {ROOT / 'launch.py'} agent")
    test_alone_with_credentials_loss_latency_and_two_trials(missions, tmp_path)
    (agent,) = [p for p in missions.processes if p.name.startswith("agent under test")]
    assert agent.popen.args[:3] == [sys.executable, str(ROOT / "launch.py"), "agent"]


@pytest.mark.parametrize("clock", ["virtual", "wall"])
def test_mixed_with_launch_py_agents(missions, tmp_path, clock):
    where = endpoint()
    extra = ["--clock", "wall", "--time-scale", "20"] if clock == "wall" else []
    broker = missions.broker(where, LOSSY, tmp_path / clock, *extra)
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    outsider = missions.conformance(where, "0-2")
    ours = missions.agent(where, "3-5")
    summary = broker.summary()
    assert broker.wait(30) == 0 and outsider.wait(10) == 0 and ours.wait(10) == 0, outsider.stderr
    assert summary["messages"]["invalid"] == 0, summary["invalid_reasons"]
    assert summary["status"] == "complete", summary["failures"]
    assert summary["messages"]["commands_applied"] > 0


def test_sending_empty_responses_is_allowed_too(missions, tmp_path):
    where = endpoint()
    broker = missions.broker(where, LOSSY, tmp_path / "empty")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    outsider = missions.conformance(where, "0-2", "--mistake", "empty-responses")
    ours = missions.agent(where, "3-5")  # these omit them
    summary = broker.summary()
    assert broker.wait(30) == 0 and outsider.wait(10) == 0 and ours.wait(10) == 0
    assert summary["messages"]["invalid"] == 0 and summary["status"] == "complete"


def test_one_bad_entry_costs_that_robot_only_and_its_node_is_told(missions, tmp_path):
    where = endpoint()
    out = tmp_path / "bad-entry"
    broker = missions.broker(where, LOSSY, out, "--deadline", "0.5")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    outsider = missions.conformance(where, "0-2", "--mistake", "bad-entry")  # robot 0's position rounded
    ours = missions.agent(where, "3-5")
    summary = broker.summary()
    assert broker.wait(30) == 0 and ours.wait(10) == 0
    assert outsider.wait(10) == 0  # its robots 1 and 2 finished the mission
    failures = [(f["robot"], f["reason"]) for f in summary["failures"]]
    assert failures == [(0, "rejected")], summary["failures"]
    assert "wrong_position" in summary["failures"][0]["detail"]
    # one invalid entry, not the batch: robots 1 and 2 of the same message went on
    assert summary["invalid_reasons"] == {"wrong_position": 1}
    assert summary["status"] == "degraded" and not summary["deterministic"]
    # Told: what it shows of the Failed notice carries the protocol's words (reason, check).
    notices = [line for line in outsider.stderr if "rejected" in line]
    assert len(notices) == 1 and "wrong_position" in notices[0], outsider.stderr
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert [r["robots_failed"] for r in rows] == ["1", "1"] and rows[0]["failures"] == "0@0:rejected"
    assert rows[1]["failures"] == "" and int(rows[1]["robots_live_at_end"]) == 5


def test_an_undecodable_message_is_named_in_the_failed_notice(missions, tmp_path):
    """Its robots are unresponsive (nothing valid came), and the notice says why."""
    where = endpoint()
    broker = missions.broker(where, LOSSY, tmp_path / "undecodable", "--deadline", "0.5")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    outsider = missions.conformance(where, "0-2", "--mistake", "undecodable")  # from tick 1 on
    ours = missions.agent(where, "3-5")
    summary = broker.summary()
    assert broker.wait(30) == 0 and ours.wait(10) == 0 and outsider.wait(10) == 1
    unresponsive = [f for f in summary["failures"] if f["reason"] != "disconnected"]  # it left then
    assert [(f["robot"], f["reason"], f["tick"]) for f in unresponsive] == [
        (r, "unresponsive", 1) for r in (0, 1, 2)]
    detail = unresponsive[0]["detail"]
    assert "1 message(s) from its node" in detail and "failed decoding" in detail, detail
    assert summary["invalid_reasons"] == {"undecodable": 1}
    # What the node was told (the Failed message's detail, as the agent shows it) says it too.
    assert any("unresponsive" in line and "failed decoding" in line for line in outsider.stderr)


def test_a_response_claiming_targets_it_does_not_sense_costs_that_robot(missions, tmp_path):
    where = endpoint()
    broker = missions.broker(where, LOSSY, tmp_path / "wrong-targets", "--deadline", "0.5")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    outsider = missions.conformance(where, "0-2", "--mistake", "wrong-targets")  # robot 0 lies
    ours = missions.agent(where, "3-5")
    summary = broker.summary()
    assert broker.wait(30) == 0 and ours.wait(10) == 0 and outsider.wait(10) == 0
    assert [(f["robot"], f["reason"]) for f in summary["failures"]] == [(0, "rejected")]
    assert "wrong_targets" in summary["failures"][0]["detail"]
    assert summary["invalid_reasons"] == {"wrong_targets": 1}


@pytest.mark.parametrize("snapshot", [False, True], ids=["no-snapshot", "snapshot"])
def test_a_run_whose_robots_all_fail_is_a_failed_run(missions, tmp_path, snapshot):
    where = endpoint()
    out = tmp_path / "float32"
    broker = missions.plain_broker(where, [*LOSSY[:6], "--duration", "60"], out, "--deadline", "0.5",
                                   snapshot=snapshot)
    outsider = missions.conformance(where, "0-5", "--mistake", "float32")  # every coordinate rounded
    assert broker.wait(60) == 1
    assert outsider.wait(10) == 1
    errors = [line for line in broker.stderr if "error" in line]
    assert len(errors) == 1 and not any("Traceback" in line for line in broker.stderr), broker.stderr
    assert errors[0].startswith("launch.py broker: error: the run failed: every robot failed in "
                                "trial 0: robot(s) 0-5 rejected at trial 0 tick 0"), errors[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["trials"] == 1 and not summary["deterministic"]
    assert summary["robots_failed"] == 6
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert rows[0]["ticks"] == "1" and rows[0]["robots_live_at_end"] == "0"
    assert any("rejected" in line and "wrong_position" in line for line in outsider.stderr)
    assert (out / "snapshot.png").exists() == snapshot  # what there was: the one tick run


def test_a_slow_first_tick_does_not_cost_the_robots(missions, tmp_path):
    # The deadline is 1 s; the agent's first tick takes 3 s: the first tick's longer deadline
    # (Welcome.first_deadline, 10 s) keeps its robots.
    where = endpoint()
    broker = missions.broker(where, LOSSY, tmp_path / "slow", "--deadline", "1")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    outsider = missions.conformance(where, "0-2", "--mistake", "slow-first-tick")
    ours = missions.agent(where, "3-5")
    summary = broker.summary()
    assert broker.wait(30) == 0 and outsider.wait(10) == 0 and ours.wait(10) == 0
    assert summary["failures"] == [] and summary["status"] == "complete"
    assert summary["first_deadline_s"] == 10.0 and summary["deadline_s"] == 1.0


def test_a_schema_4_agent_runs_a_mission_that_needs_nothing_of_schema_5(missions, tmp_path):
    """Schema 4 stays accepted: its messages are 5's, and its Welcome carries the scenario
    without the fields 5 added (wire.SCHEMA_5_FIELDS), which this mission leaves at their
    defaults; beside a schema-5 agent, nothing is invalid and the run is the ideal engine's."""
    where = endpoint()
    broker = missions.broker(where, LOSSY, tmp_path / "four")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    old = missions.conformance(where, "0-2", "--schema", "4")
    new = missions.conformance(where, "3-5")
    summary = broker.summary()
    assert broker.wait(30) == 0 and old.wait(10) == 0 and new.wait(10) == 0, old.stderr
    assert summary["messages"]["invalid"] == 0, summary["invalid_reasons"]
    assert summary["status"] == "complete" and summary["deterministic"]


def test_a_schema_4_agent_is_refused_a_mission_it_could_not_run(missions, tmp_path):
    where = endpoint()
    broker = missions.broker(where, [*LOSSY, "--delay-model", "exponential"], tmp_path / "refused",
                             "--join-timeout", "5")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    old = missions.conformance(where, "0-5", "--schema", "4", "--join-timeout", "5")
    assert old.wait(20) != 0
    assert any("network.delay_model, which schema version 4 does not have" in line for line in old.stderr)
    assert broker.wait(30) != 0
