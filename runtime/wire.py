"""The wire protocol between the world broker and robot agents: one schema, versioned.

Every message is a tagged ``msgspec.Struct`` encoded as MessagePack. The tag (field
``type``) says which message it is, so one typed decoder per direction validates a payload
completely (types, ranges, required fields, no unknown fields) or rejects it. The JSON
Schema of every message (``python launch.py schema``, :func:`json_schema`) lets a robot
written in another language join. docs/protocol.md describes the exchange; in short, per
tick of simulated time the broker and each *node* (an agent process carrying one or more
robots) do three round trips:

====  ===========================  ===========================
step  broker -> node (``down``)    node -> broker (``up``)
====  ===========================  ===========================
1     :class:`Sensing`             :class:`Requests`
2     :class:`RequestDelivery`     :class:`Responses`
3     :class:`ResponseDelivery`    :class:`Commands`
====  ===========================  ===========================

before which a node sends :class:`Join` and gets :class:`Welcome` (or :class:`Reject`), and
after which the broker sends :class:`End`; :class:`Failed` tells a node, at any time, that
the broker failed some of its robots and why. Each down message carries the entries of
every robot of that node (batching keeps the round trips at three per tick whatever the
number of robots per process); an up message may carry any subset of the node's robots, and
the broker judges each entry on its own (a bad entry is dropped and counted, the others
stand). Repeated per-link data (targets seen, messages heard) is sent as parallel arrays,
which is much cheaper to build and parse than one map per item.

Key expressions, all under ``ldrt/<run id>/`` so two runs never mix:

* ``ldrt/<run>/join``: Join (node -> broker);
* ``ldrt/<run>/node/<node>/up``: Requests, Responses, Commands, Leave (node -> broker);
  the broker accepts only messages about the robots that node joined as;
* ``ldrt/<run>/node/<node>/down``: Welcome, Reject, Sensing, RequestDelivery,
  ResponseDelivery, Failed, End (broker -> node);
* liveliness tokens ``ldrt/<run>/alive/broker`` and ``ldrt/<run>/alive/node/<node>``: each
  side notices when the other's process is gone.
"""

from __future__ import annotations

import json
from typing import Annotated, Literal

import msgspec

from world.config import (
    ACMOMMT_WEIGHTS,
    ATTRACTIONS,
    DENSITY_AREAS,
    DYNAMICS,
    SEARCH_WALLS,
    STRATEGIES,
    TARGET_SPEEDS,
    Scenario,
)

SCHEMA_VERSION = 5
"""Bumped on every incompatible change; Join carries it and the broker rejects a mismatch.

2: Failed (down), Welcome.deadline and Welcome.first_deadline, an empty Response may be
omitted, entries judged one by one, enums for the scenario's string fields.
3: a Response carries the responder's velocity, and a ResponseDelivery carries, per
response, the velocity and the tick it was sent (late responses arrive in later ticks).
4: Response.targets (the ids of the targets its sender observes), delivered with each response
(HeardResponses.targets, as of the tick it was sent); the scenario's A-CMOMMT fields.
5: the scenario's new fields (network.delay_model, network.delay_groups, forget_unanswered,
predictive_tracking; a version-4 agent's decoder refuses a Welcome carrying fields it does not
know, so the version says it); the messages are unchanged."""

KEY_ROOT = "ldrt"
NAME_PATTERN = "^[A-Za-z0-9_-]{1,64}$"  # run and node ids: safe as one key-expression chunk

RobotId = Annotated[int, msgspec.Meta(ge=0, le=99_999)]
Tick = Annotated[int, msgspec.Meta(ge=0)]
Name = Annotated[str, msgspec.Meta(pattern=NAME_PATTERN)]
Coordinate = Annotated[float, msgspec.Meta(description=(
    "The robot's own x (or y) exactly as its Sensing gave it this tick: the same 64-bit "
    "float, bit for bit, or the entry is rejected (wrong_position)"))]

FAILURE_REASONS = ("unresponsive", "rejected", "disconnected")
"""Why the broker fails a robot, one reason per kind of loss: ``unresponsive``, nothing from it
for a step within the deadline; ``rejected``, its entries came but were invalid (the detail
names the check) and no valid one came by the deadline; ``disconnected``, its node is gone
(it said Leave, or its Zenoh session closed or expired)."""
FailureReason = Literal[FAILURE_REASONS]


class _Message(msgspec.Struct, frozen=True, forbid_unknown_fields=True, tag_field="type"):
    """Base of every wire message (not sent itself)."""


# --- join / leave -------------------------------------------------------------------------


class Join(_Message, tag="join"):
    """A node asks to drive ``robots``. Sent repeatedly until answered (the first may race
    the broker's subscription); the broker answers each copy, so it is idempotent."""

    schema: int
    node: Name
    robots: list[RobotId]


class Welcome(_Message, tag="welcome"):
    """The broker admits a node: the scenario tells the agents everything else (seed, gains,
    strategy, network model), so an agent needs only the broker's address and its ids."""

    schema: int
    run: Name
    node: Name
    robots: list[RobotId]
    scenario: Scenario
    clock: Literal["virtual", "wall"]
    time_scale: float  # wall clock only: simulated seconds per wall second
    # Wall seconds the broker waits for a live robot's message of a step (virtual clock) or
    # lets it stay silent (wall clock) before it fails the robot; first_deadline applies to
    # the mission's first tick (trial 0, tick 0) instead.
    deadline: float
    first_deadline: float


class Reject(_Message, tag="reject"):
    """The broker refuses a Join (wrong schema, ids taken or out of range); the agent exits."""

    node: Name
    reason: str


class Leave(_Message, tag="leave"):
    """A node says goodbye (it is stopping)."""

    node: Name


class End(_Message, tag="end"):
    """The mission is over (``reason`` = "done") or aborted (the reason); agents exit."""

    reason: str


class Failed(_Message, tag="failed"):
    """The broker failed ``robots`` (all of this node's) at ``trial``/``tick``: from now on it
    sends nothing for them and drops what comes from them (counted as stale, not invalid).
    Final with the virtual clock; with the wall clock an ``unresponsive`` or ``rejected`` robot
    is resumed as soon as a valid entry of it arrives. ``detail`` says what was missing or
    which check an entry failed, in one line."""

    trial: int
    tick: Tick
    robots: list[RobotId]
    reason: FailureReason
    detail: str


# --- per tick ------------------------------------------------------------------------------


class RobotSensing(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What one robot senses at tick start: its own state (self-localisation) and the targets
    within its sensing radius (ids ascending, parallel arrays)."""

    robot: RobotId
    x: float
    y: float
    vx: float
    vy: float
    heading: float
    target_ids: list[int]
    target_x: list[float]
    target_y: list[float]


class Sensing(_Message, tag="sensing"):
    """Step 1 (down): a new tick begins at simulated time ``time`` = tick * dt."""

    trial: int
    tick: Tick
    time: float
    robots: list[RobotSensing]


class Request(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One robot broadcasts its coordinates and asks its neighbours for theirs (paper:
    "Send (request, q_i(t)) within the communication range")."""

    robot: RobotId
    x: Coordinate
    y: Coordinate


class Requests(_Message, tag="requests"):
    """Step 1 (up): requests of some of the node's robots."""

    trial: int
    tick: Tick
    requests: list[Request]


class Heard(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Requests delivered to one robot: sender ids (ascending), their coordinates, and the
    simulated delay after tick start at which each arrived (parallel arrays)."""

    robot: RobotId
    senders: list[int]
    x: list[float]
    y: list[float]
    arrival: list[float]


class RequestDelivery(_Message, tag="request_delivery"):
    """Step 2 (down): the requests that reached each of the node's robots (possibly none)."""

    trial: int
    tick: Tick
    robots: list[Heard]


class Response(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Robot ``robot`` at (x, y) moving at (vx, vy) (its Sensing of this tick, bit for bit),
    observing the targets ``targets``, answers the requests of the robots in ``to``."""

    robot: RobotId
    x: Coordinate
    y: Coordinate
    vx: Annotated[float, msgspec.Meta(description="The responder's velocity of its Sensing this tick, bit for bit")]
    vy: Annotated[float, msgspec.Meta(description="The responder's velocity of its Sensing this tick, bit for bit")]
    to: Annotated[list[int], msgspec.Meta(description=(
        "Ids of robots whose request this robot received this tick (from its RequestDelivery "
        "entry), each at most once"))]
    targets: Annotated[list[int], msgspec.Meta(description=(
        "Ids of the targets this robot observes: its Sensing target_ids this tick, ascending, "
        "exactly, or the entry is rejected (wrong_targets)"))]


class Responses(_Message, tag="responses"):
    """Step 2 (up): one entry per robot that heard at least one request this tick. A robot
    that heard none may send an entry with an empty ``to`` or none at all: the broker waits
    only for robots that have something to answer."""

    trial: int
    tick: Tick
    responses: list[Response]


class HeardResponses(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Responses delivered to one robot (parallel arrays, ``senders`` ascending, one entry per
    sender): the responder's coordinates and velocity as of tick ``sent``, the ids of the
    targets it observed then (``targets[k]``, ascending), and the simulated delay after the
    start of that tick at which the response arrived. ``sent`` is this tick for a response on
    time; an earlier tick for a late one (memory >= 1 only, see docs/protocol.md)."""

    robot: RobotId
    senders: list[int]
    x: list[float]
    y: list[float]
    vx: list[float]
    vy: list[float]
    sent: list[int]
    arrival: list[float]
    targets: list[list[int]]


class ResponseDelivery(_Message, tag="response_delivery"):
    """Step 3 (down): the responses each robot hears at this tick's decision point."""

    trial: int
    tick: Tick
    robots: list[HeardResponses]


class Command(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The force a robot asks for (never a position: the broker applies the dynamics)."""

    robot: RobotId
    fx: float
    fy: float


class Commands(_Message, tag="commands"):
    """Step 3 (up): commands of some of the node's robots."""

    trial: int
    tick: Tick
    commands: list[Command]


UpMessage = Join | Leave | Requests | Responses | Commands
DownMessage = Welcome | Reject | Sensing | RequestDelivery | ResponseDelivery | Failed | End
MESSAGE_TYPES = (Join, Welcome, Reject, Leave, End, Failed, Sensing, Requests, RequestDelivery,
                 Responses, ResponseDelivery, Commands)

_encoder = msgspec.msgpack.Encoder()
_up_decoder = msgspec.msgpack.Decoder(UpMessage)
_down_decoder = msgspec.msgpack.Decoder(DownMessage)

encode = _encoder.encode
"""Message -> MessagePack bytes."""


def decode_up(payload: bytes) -> UpMessage:
    """Typed decode of a node -> broker payload; msgspec.DecodeError/ValidationError if invalid."""
    return _up_decoder.decode(payload)


def decode_down(payload: bytes) -> DownMessage:
    """Typed decode of a broker -> node payload; msgspec.DecodeError/ValidationError if invalid."""
    return _down_decoder.decode(payload)


DecodeErrors = (msgspec.DecodeError, msgspec.ValidationError)


# --- key expressions -----------------------------------------------------------------------


def join_key(run: str) -> str:
    """Where nodes publish Join."""
    return f"{KEY_ROOT}/{run}/join"


def up_key(run: str, node: str) -> str:
    """Where a node publishes its per-tick messages."""
    return f"{KEY_ROOT}/{run}/node/{node}/up"


def down_key(run: str, node: str) -> str:
    """Where the broker publishes to one node."""
    return f"{KEY_ROOT}/{run}/node/{node}/down"


def all_up_keys(run: str) -> str:
    """The broker's subscription to every node's up key."""
    return f"{KEY_ROOT}/{run}/node/*/up"


def node_of_up_key(run: str, key: str) -> str | None:
    """The node id in an up key of this run, or None if the key is not one."""
    prefix = f"{KEY_ROOT}/{run}/node/"
    if not (key.startswith(prefix) and key.endswith("/up")):
        return None
    node = key[len(prefix):-len("/up")]
    return node if node and "/" not in node else None


def broker_token_key(run: str) -> str:
    """Liveliness token of the broker."""
    return f"{KEY_ROOT}/{run}/alive/broker"


def node_token_key(run: str, node: str) -> str:
    """Liveliness token of one node."""
    return f"{KEY_ROOT}/{run}/alive/node/{node}"


def all_node_tokens(run: str) -> str:
    """The broker's liveliness subscription to every node."""
    return f"{KEY_ROOT}/{run}/alive/node/*"


SCENARIO_ENUMS = {"strategy": STRATEGIES, "attraction": ATTRACTIONS, "dynamics": DYNAMICS,
                  "density_area": DENSITY_AREAS, "target_speed": TARGET_SPEEDS,
                  "search_wall": SEARCH_WALLS, "acmommt_weights": ACMOMMT_WEIGHTS}


def json_schema() -> str:
    """JSON Schema (draft 2020-12) of every wire message, with the schema version."""
    (schemas,), components = msgspec.json.schema_components(
        [UpMessage | DownMessage], ref_template="#/$defs/{name}")
    # The scenario's string fields are checked by world.config.validate, not by their type:
    # name the allowed values here so an implementer in another language sees them.
    for name, values in SCENARIO_ENUMS.items():
        components["Scenario"]["properties"][name]["enum"] = list(values)
    document = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"LDRT broker/agent wire protocol, schema version {SCHEMA_VERSION}",
        "description": ("MessagePack on the wire; the 'type' field names the message. "
                        "See docs/protocol.md for the exchange and key expressions."),
        "x-schema-version": SCHEMA_VERSION,
        **schemas,
        "$defs": components,
    }
    return json.dumps(document, indent=2, sort_keys=True)
