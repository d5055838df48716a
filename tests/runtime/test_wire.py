"""The wire schema: typed round trips, rejection of anything malformed, JSON Schema, keys."""

import json

import msgspec
import pytest

from runtime import wire
from world.config import Scenario

UP = [
    wire.Join(schema=wire.SCHEMA_VERSION, node="n1", robots=[0, 2]),
    wire.Leave(node="n1"),
    wire.Requests(trial=0, tick=3, requests=[wire.Request(robot=0, x=1.5, y=-0.0)]),
    wire.Responses(trial=0, tick=3, responses=[wire.Response(robot=2, x=1.0, y=2.0, vx=-0.5, vy=3.0,
                                                               to=[0, 5], targets=[1, 4])]),
    wire.Commands(trial=1, tick=9, commands=[wire.Command(robot=0, fx=1e300, fy=-3.25)]),
]
DOWN = [
    wire.Welcome(schema=wire.SCHEMA_VERSION, run="r1", node="n1", robots=[0, 2],
                 scenario=Scenario(robots=3), clock="virtual", time_scale=1.0, deadline=2.0,
                 first_deadline=10.0),
    wire.Failed(trial=0, tick=7, robots=[0, 2], reason="rejected",
                detail="wrong_position: robot 0 claims (1.0, 2.0)"),
    wire.Reject(node="n1", reason="no"),
    wire.End(reason="done"),
    wire.Sensing(trial=0, tick=0, time=0.0, robots=[wire.RobotSensing(
        robot=0, x=0.1, y=0.2, vx=0.0, vy=0.0, heading=3.0, target_ids=[1, 4],
        target_x=[1.0, 2.0], target_y=[3.0, 4.0])]),
    wire.RequestDelivery(trial=0, tick=0, robots=[wire.Heard(robot=0, senders=[1], x=[1.0], y=[2.0],
                                                             arrival=[0.25])]),
    wire.ResponseDelivery(trial=0, tick=0, robots=[wire.HeardResponses(
        robot=0, senders=[], x=[], y=[], vx=[], vy=[], sent=[], arrival=[], targets=[])]),
    wire.ResponseDelivery(trial=0, tick=7, robots=[wire.HeardResponses(
        robot=0, senders=[2, 3], x=[1.0, 2.0], y=[3.0, 4.0], vx=[0.5, -1.0], vy=[0.0, 2.0], sent=[7, 5],
        arrival=[0.25, 2.75], targets=[[1, 4], []])]),
]


@pytest.mark.parametrize("msg", UP, ids=lambda m: type(m).__name__)
def test_up_messages_round_trip_exactly(msg):
    assert wire.decode_up(wire.encode(msg)) == msg


@pytest.mark.parametrize("msg", DOWN, ids=lambda m: type(m).__name__)
def test_down_messages_round_trip_exactly(msg):
    assert wire.decode_down(wire.encode(msg)) == msg


def test_floats_survive_bit_for_bit():
    # The equivalence with the ideal engine needs every coordinate unchanged by the wire.
    values = [0.1 + 0.2, 5e-324, -0.0, 1.7976931348623157e308, 2.0 ** -1074 * 3]
    msg = wire.Requests(trial=0, tick=0, requests=[wire.Request(robot=i, x=v, y=-v)
                                                   for i, v in enumerate(values)])
    back = wire.decode_up(wire.encode(msg))
    assert [r.x.hex() for r in back.requests] == [v.hex() for v in values]


def test_direction_is_enforced():
    with pytest.raises(wire.DecodeErrors):
        wire.decode_up(wire.encode(DOWN[0]))
    with pytest.raises(wire.DecodeErrors):
        wire.decode_down(wire.encode(UP[0]))


@pytest.mark.parametrize("payload", [
    b"",
    b"\xff\xfe garbage",
    msgspec.msgpack.encode({"type": "join", "schema": 1, "node": "n1"}),  # missing field
    msgspec.msgpack.encode({"type": "join", "schema": 1, "node": "n1", "robots": [0], "x": 1}),  # unknown
    msgspec.msgpack.encode({"type": "join", "schema": 1, "node": "a/b", "robots": [0]}),  # bad name
    msgspec.msgpack.encode({"type": "join", "schema": 1, "node": "n1", "robots": [-1]}),  # bad id
    msgspec.msgpack.encode({"type": "commands", "trial": 0, "tick": 0,
                            "commands": [{"robot": 0, "fx": "1", "fy": 0.0}]}),  # wrong type
    msgspec.msgpack.encode({"type": "teleport", "robot": 0, "x": 1.0, "y": 1.0}),  # unknown tag
    msgspec.msgpack.encode({"type": "responses", "trial": 0, "tick": 0,  # schema 3: no targets
                            "responses": [{"robot": 0, "x": 1.0, "y": 1.0, "vx": 0.0, "vy": 0.0,
                                           "to": [1]}]}),
    msgspec.msgpack.encode([1, 2, 3]),
])
def test_malformed_payloads_are_rejected(payload):
    with pytest.raises(wire.DecodeErrors):
        wire.decode_up(payload)


def test_json_schema_describes_every_message():
    doc = json.loads(wire.json_schema())
    assert doc["x-schema-version"] == wire.SCHEMA_VERSION
    tags = set()
    for schema in doc["$defs"].values():
        tag = schema.get("properties", {}).get("type", {}).get("enum")
        if tag:
            tags.update(tag)
    assert tags == {"join", "welcome", "reject", "leave", "end", "failed", "sensing", "requests",
                    "request_delivery", "responses", "response_delivery", "commands"}
    assert doc["$defs"]["Join"]["properties"]["node"]["pattern"] == wire.NAME_PATTERN
    assert set(doc["$defs"]["Failed"]["properties"]["reason"]["enum"]) == set(wire.FAILURE_REASONS)


def test_json_schema_names_the_allowed_values_of_every_scenario_string():
    from world.config import (
        ACMOMMT_WEIGHTS,
        ATTRACTIONS,
        DENSITY_AREAS,
        DYNAMICS,
        SEARCH_WALLS,
        STRATEGIES,
        TARGET_SPEEDS,
    )

    scenario = json.loads(wire.json_schema())["$defs"]["Scenario"]["properties"]
    strings = {name for name, prop in scenario.items() if prop.get("type") == "string"}
    assert strings == set(wire.SCENARIO_ENUMS)  # every string field has its enum
    for name, values in [("strategy", STRATEGIES), ("attraction", ATTRACTIONS), ("dynamics", DYNAMICS),
                         ("density_area", DENSITY_AREAS), ("target_speed", TARGET_SPEEDS),
                         ("search_wall", SEARCH_WALLS), ("acmommt_weights", ACMOMMT_WEIGHTS)]:
        assert set(scenario[name]["enum"]) == set(values), name


def test_a_failure_reason_outside_the_enum_is_rejected():
    payload = msgspec.msgpack.encode({"type": "failed", "trial": 0, "tick": 0, "robots": [0],
                                      "reason": "tired", "detail": ""})
    with pytest.raises(wire.DecodeErrors):
        wire.decode_down(payload)


def test_keys_are_namespaced_by_run_and_parsed_back():
    assert wire.up_key("r1", "n7") == "ldrt/r1/node/n7/up"
    assert wire.node_of_up_key("r1", "ldrt/r1/node/n7/up") == "n7"
    assert wire.node_of_up_key("r2", "ldrt/r1/node/n7/up") is None  # another run
    assert wire.node_of_up_key("r1", "ldrt/r1/node/n7/down") is None
    assert wire.node_of_up_key("r1", "ldrt/r1/node/a/b/up") is None
    assert wire.node_of_up_key("r1", "ldrt/r1/node//up") is None


def test_a_schema_4_welcome_lacks_what_schema_5_added_and_refuses_what_it_cannot_say():
    from world.config import NetworkModel

    def welcome(s):
        return wire.Welcome(schema=wire.SCHEMA_VERSION, run="r", node="a", robots=[0], scenario=s,
                            clock="virtual", time_scale=1.0, deadline=2.0, first_deadline=10.0)

    four = msgspec.msgpack.decode(wire.welcome_payload(welcome(Scenario(robots=2)), 4))
    assert four["schema"] == 4 and "forget_unanswered" not in four["scenario"]
    assert "delay_model" not in four["scenario"]["network"] and "delay_groups" not in four["scenario"]["network"]
    assert four["scenario"]["robots"] == 2
    assert wire.decode_down(wire.welcome_payload(welcome(Scenario(robots=2)), 5)).scenario == Scenario(robots=2)
    changed = Scenario(robots=2, memory=1, forget_unanswered=True, network=NetworkModel(delay_groups=1))
    with pytest.raises(ValueError, match=r"sets network.delay_groups, forget_unanswered, which schema version 4"):
        wire.welcome_payload(welcome(changed), 4)
