"""experiments.store's summary.json text: the entries are encoded once and joined, and the
file is byte for byte what encoding the whole summary gives (readers, checksums and diffs of
results/ see no change)."""

import json
import math

from experiments.results import json_safe
from experiments.store import summary_text


def _header(**extra):
    return {"schema": "ldrt-sweep/2", "set": "s", "axes": [["robots", "targets"]], "done": 2, **extra,
            "configurations": []}


def test_summary_text_is_the_whole_summary_encoded():
    entries = [
        {"id": "a", "point": {"robots": 6, "network.loss": 0.1}, "observation": {"mean": 71.5, "ci95": 0.6},
         "estimates": {"neighbours_used": {"mean": 1.25, "ci95": math.nan}}},
        {"id": "b", "point": {}, "observation": {"mean": 0.0, "ci95": None}, "note": "two\nlines",
         "list": [1, [2, {}]]},
    ]
    header = _header()
    text = summary_text(header, [json.dumps(json_safe(e), indent=1) for e in entries])
    whole = json.dumps(json_safe({**header, "configurations": entries}), indent=1) + "\n"
    assert text == whole
    assert json.loads(text)["configurations"][1]["note"] == "two\nlines"


def test_summary_text_without_entries():
    header = _header(done=0)
    assert summary_text(header, []) == json.dumps(header, indent=1) + "\n"
