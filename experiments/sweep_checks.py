"""The checks of a sweep file, each failing with one line that names the file, the line and the
key: axis and base keys, scenario values (blamed on the key that set them), ``[[skip]]`` and
``[tune]``. The format: experiments.sweep."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from experiments.sweep_lines import Lines, describe, table_name
from experiments.sweep_model import (
    _NAME,
    NETWORK_FIELDS,
    RESERVED,
    SCENARIO_FIELDS,
    SweepError,
    _flatten,
    _SweepFile,
)
from world.config import ConfigError, Scenario, scenario_from_dict


class _Checker:
    def __init__(self, path: Path, text: str):
        self.path = path
        self.lines = Lines(text)

    def fail(self, where: tuple, message: str) -> None:
        line = self.lines.line(where)
        prefix = f"{self.path}:{line}" if line is not None else f"{self.path}"
        raise SweepError(f"{prefix}: {message}")

    def check_key(self, where: tuple, key: str) -> None:
        """An axis or base key must be a Scenario field (or network.<field>), not reserved."""
        if key in RESERVED:
            self.fail(where, f"{describe(where)}: '{key}' is set once for the sweep at the top "
                             f"level ({', '.join(RESERVED)}), not per configuration")
        head, _, rest = key.partition(".")
        if head == "network" and rest:
            if rest.split(".")[0] not in NETWORK_FIELDS:
                self.fail(where, f"unknown key '{where[-1]}' in {table_name(where[:-1])}; "
                                 f"network keys allowed: {', '.join(NETWORK_FIELDS)}")
            return
        if key not in SCENARIO_FIELDS:
            self.fail(where, f"unknown key '{key}' in {table_name(where[:-1])}; allowed: "
                             f"{', '.join(SCENARIO_FIELDS)}")

    def scenario(self, data: dict[str, Any], origin: dict[str, tuple], context: str) -> Scenario:
        """Build a Scenario, blaming the key (and its line) that ConfigError names."""
        try:
            return scenario_from_dict(data)
        except ConfigError as exc:
            message = str(exc)
            key = None
            match = re.search(r"at `\$\.([\w.]+)", message)
            if match:
                key = match.group(1)
            else:
                first = message.split(" ", 1)[0]
                key = first if first in origin else None
                if key is None and "from density" in message and "density" in origin:
                    key = "density"  # the arena it sized broke a rule of the other fields
            if key is not None:
                # Blame the most specific key the error names (network.loss, then network).
                candidates = [k for k in origin if key == k or key.startswith(k + ".")
                              or k.startswith(key + ".")]
                where = origin[max(candidates, key=len)] if candidates else ()
            else:
                where = ()
            message = message.removeprefix("invalid configuration: ")
            message = re.sub(r" - at `\$.*`$", "", message)
            self.fail(where, f"{describe(where) if where else 'scenario'}: {message}{context}")
            raise AssertionError("unreachable") from None


def _check_skips(check: _Checker, spec: _SweepFile, axes: list[dict[str, list[Any]]]) -> list[dict[str, Any]]:
    """The [[skip]] tables, flattened: keys 'strategy' (one of the sweep's) or axis keys, each
    at a value it takes."""
    values = {k: v for axis in axes for k, v in axis.items()}
    skips = []
    for index, table in enumerate(spec.skip):
        skip = _flatten(table)
        if not skip:
            check.fail(("skip", index), f"[[skip]] {index + 1} is empty; give it strategy = NAME "
                                        "and/or axis keys at one of their values")
        for key, value in skip.items():
            where = ("skip", index) + tuple(key.split("."))
            if key == "strategy":
                if value not in spec.strategies:
                    check.fail(where, f"{describe(where)}: {value!r} is not one of this sweep's "
                                      f"strategies ({', '.join(spec.strategies)})")
            elif key not in values:
                check.fail(where, f"unknown key '{key}' in [[skip]] {index + 1}; allowed: strategy, "
                                  f"{', '.join(values) or '(no axis keys: add an [[axis]])'}")
            elif value not in values[key]:
                check.fail(where, f"{describe(where)}: {value!r} is not a value of the axis "
                                  f"({', '.join(map(repr, values[key]))})")
        skips.append(skip)
    return skips


def _check_tune(check: _Checker, spec: _SweepFile, fixed: set[str], axis_keys: list[str]) -> None:
    tune = spec.tune
    for key in tune.per:
        if key not in axis_keys:
            check.fail(("tune", "per"), f"per in [tune]: '{key}' must be an axis key of this set "
                                        f"({', '.join(axis_keys) or 'none: add an [[axis]]'}): a choice is made "
                                        "for each of its values")
        if key in tune.keys:
            check.fail(("tune", "per"), f"per in [tune]: '{key}' is also a tuned key")
    for key in tune.where:
        check.check_key(("tune", "where"), key)
        if key in tune.keys or key in tune.per:
            check.fail(("tune", "where"), f"where in [tune]: '{key}' is also in keys or per")
    if not _NAME.match(tune.source) or tune.source == spec.name:
        check.fail(("tune", "source"), f"source in [tune] must name another set, got {tune.source!r}")
    if not tune.keys:
        check.fail(("tune", "keys"), "keys in [tune] must name at least one field to choose")
    for key in tune.keys:
        check.check_key(("tune", "keys"), key)
        if key in fixed:
            check.fail(("tune", "keys"), f"keys in [tune]: '{key}' is also set in [base] or an "
                                         "[[axis]]; a tuned field is chosen, not set")
    if tune.objective == "paper":
        wanted = set(spec.strategies)
        if set(tune.paper) != wanted:
            check.fail(("tune", "paper"), f"paper in [tune] must give one value for each strategy "
                                          f"({', '.join(spec.strategies)}), got "
                                          f"{', '.join(tune.paper) or 'none'}")
    elif tune.paper:
        check.fail(("tune", "paper"), "paper in [tune] is only used with objective = \"paper\"")
