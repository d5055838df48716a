"""``launch.py schema``: the JSON Schema of the broker/agent wire messages (runtime.wire)."""

from __future__ import annotations

import json
import sys

import msgspec

from runtime.state_stream import STATE_SCHEMA_VERSION, State
from runtime.wire import KEY_ROOT, json_schema


def full_schema() -> str:
    """The wire messages' JSON Schema, with the state stream's ``State`` (key
    ``ldrt/<run>/state``, its own version) beside them under ``$defs``."""
    document = json.loads(json_schema())
    (state,), components = msgspec.json.schema_components([State], ref_template="#/$defs/{name}")
    document["$defs"].update(components)
    document["x-state-stream"] = {"key": f"{KEY_ROOT}/<run>/state", "schema": STATE_SCHEMA_VERSION,
                                  "message": state,
                                  "description": "published by the broker for viewers, best effort "
                                                 "(docs/protocol.md, 'The state stream')"}
    return json.dumps(document, indent=2, sort_keys=True)


def main(argv: list[str]) -> int:
    """Print the JSON Schema; 0, or 2 on unknown arguments."""
    if argv and argv[0] in ("-h", "--help"):
        print("usage: launch.py schema\n\nPrint the JSON Schema (draft 2020-12) of every "
              "broker/agent wire message (MessagePack on the wire), and of the broker's state "
              "stream for viewers (x-state-stream).")
        return 0
    if argv:
        print(f"launch.py schema: error: unrecognized arguments: {' '.join(argv)}", file=sys.stderr)
        return 2
    print(full_schema())
    return 0
