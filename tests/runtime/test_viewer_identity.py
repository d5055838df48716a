"""A read-only viewer identity (--grant NAME=view) reads the state stream and can write nothing:
what it puts reaches neither the broker nor another viewer, and the run is the same as one
nobody watched."""

import threading

import pytest
import zenoh

from runtime import wire
from runtime.local import free_port
from runtime.security import PASSWORD_ENV, Credentials, credentials_settings, write_dictionary
from runtime.state_stream import decode_state, state_key
from runtime.transport import client_config, open_session
from tests.runtime.missions import assert_same_run

MISSION = ["--robots", "4", "--targets", "4", "--seed", "12", "--duration", "300"]
AGENTS = Credentials("agents", "pw-agents-1")
VIEWER = Credentials("watcher", "pw-watch-2")

pytestmark = pytest.mark.timeout(180)


def run(missions, tmp_path, name: str, intrude=None):
    users = write_dictionary(tmp_path / "users", [AGENTS, VIEWER])
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    broker = missions.broker(endpoint, MISSION, tmp_path / name, "--users", str(users),
                             "--grant", "agents=*", "--grant", "watcher=view")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    agent = missions.agent(endpoint, "0-3", "--user", AGENTS.user, env={PASSWORD_ENV: AGENTS.password})
    result = intrude(endpoint, broker) if intrude else None
    summary = broker.summary()
    assert broker.wait(30) == 0 and agent.wait(10) == 0, agent.stderr[-3:]
    return tmp_path / name, summary, result


def watch_and_forge(endpoint: str, broker) -> dict:
    """As the viewer: read states, then try every write a viewer should not have."""
    reader = open_session(client_config([endpoint], extra=credentials_settings(VIEWER)))
    forger = open_session(client_config([endpoint], extra=credentials_settings(VIEWER)))
    got: list = []
    garbage: list[bytes] = []
    first = threading.Event()

    def take(sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        try:
            got.append(decode_state(payload))
        except Exception:  # noqa: BLE001 - anything undecodable is a forgery that got through
            garbage.append(payload)
        first.set()

    subscriber = reader.declare_subscriber(state_key("default"), take)
    try:
        assert first.wait(60), "the viewer never received a state"
        fake = got[-1]
        forged = [
            (wire.join_key("default"), wire.encode(wire.Join(schema=wire.SCHEMA_VERSION, node="watcher",
                                                             robots=[0]))),
            (wire.up_key("default", "watcher"), wire.encode(wire.Join(schema=wire.SCHEMA_VERSION,
                                                                      node="watcher", robots=[0]))),
            (wire.up_key("default", "agents"), wire.encode(wire.Commands(
                trial=0, tick=fake.tick + 1, commands=[wire.Command(robot=0, fx=9.0, fy=9.0)]))),
            (state_key("default"), b"a forged state"),
        ]
        for key, payload in forged * 20:
            forger.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
        token = forger.liveliness().declare_token(wire.node_token_key("default", "watcher"))
        broker.wait_tick(fake.tick + 20)
        token.undeclare()
        return {"states": list(got), "garbage": list(garbage)}
    finally:
        subscriber.undeclare()
        reader.close()
        forger.close()


def test_a_viewer_reads_the_stream_and_writes_nothing(missions, tmp_path):
    clean_out, clean, _ = run(missions, tmp_path, "clean")
    watched_out, watched, seen = run(missions, tmp_path, "watched", watch_and_forge)
    states = seen["states"]
    assert states and all(st.run == "default" for st in states)  # it could read
    assert seen["garbage"] == []  # its forged state reached no other viewer
    assert watched["messages"]["invalid"] == 0 and watched["invalid_reasons"] == {}
    assert watched["failures"] == [] and watched["nodes"] == 1
    assert watched["messages"]["wire_received"] == clean["messages"]["wire_received"]
    assert_same_run(clean_out.with_suffix(".npz"), watched_out.with_suffix(".npz"))
