"""A sweep file's typed model and what it becomes: the keys a file may set, the tables it may
hold (``[[plot]]``, ``[tune]``), the validated :class:`Sweep` and its configurations, the
configuration id, and dotted keys (``network.loss``). The format: experiments.sweep."""

from __future__ import annotations

import dataclasses
import hashlib
import re
from pathlib import Path
from typing import Any, Literal

import msgspec

from world.config import NetworkModel, Scenario

RESERVED = ("strategy", "seed", "trials")  # set once for the sweep, not per configuration
# `density` (robots per 100 x 100 m) sizes each configuration's arena for its robot count
# (world.config.scenario_from_dict): with robots on an axis the arena grows with n.
SCENARIO_FIELDS = tuple(f for f in Scenario.__struct_fields__ if f not in RESERVED) + ("density",)
NETWORK_FIELDS = NetworkModel.__struct_fields__
METRICS = ("observation", "coverage")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]*$")


class SweepError(ValueError):
    """A sweep file is malformed; the message is one line naming file, line and key."""


class Plot(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One figure drawn from a sweep's results."""

    file: str  # PNG name inside the figures folder; for snapshots "{strategy}" is replaced
    kind: Literal["curve", "snapshot", "animation"] = "curve"
    metric: Literal["observation", "coverage"] = "observation"
    x: str = ""  # curves: the axis key on the x axis
    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    upto: int | None = None  # snapshots, animations: steps drawn (None: the whole mission)


class Tune(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Fields of a set chosen from another set's results (``[tune]``; see the module doc)."""

    source: str
    keys: list[str]
    objective: Literal["best", "paper"] = "best"
    metric: Literal["observation", "coverage"] = "observation"
    paper: dict[str, float] = {}
    per: list[str] = []  # one choice per value of these keys (axis keys of the source and this set)
    where: dict[str, Any] = {}  # only the source's grid points at these values


class _SweepFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    name: str
    strategies: list[str]
    title: str = ""
    trials: int = 100
    seed: int = 0
    record: bool = False  # keep trajectories (needed by snapshot plots)
    estimates: bool = False  # also measure LDRT's inputs (world.engine.ESTIMATE_NAMES)
    coverage: bool = True  # false: skip eq. 2 (coverage NaN), for sets that never report it
    base: dict[str, Any] = {}
    axis: list[dict[str, Any]] = []
    plot: list[Plot] = []
    tune: Tune | None = None
    skip: list[dict[str, Any]] = []


@dataclasses.dataclass(frozen=True)
class Configuration:
    """One strategy at one grid point: what a worker runs (all trials at once)."""

    set_name: str
    id: str  # hash of the scenario and the record flag: equal ids give equal results
    strategy: str
    point: dict[str, Any]  # axis key -> value at this grid point
    scenario: Scenario
    record: bool
    estimates: bool = False  # also measure world.engine.ESTIMATE_NAMES (summary entry)
    coverage: bool = True  # False: coverage not computed (NaN)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    path: Path
    name: str
    title: str
    strategies: tuple[str, ...]
    trials: int
    seed: int
    record: bool
    base: dict[str, Any]
    axes: tuple[dict[str, list[Any]], ...]
    plots: tuple[Plot, ...]
    configurations: tuple[Configuration, ...]  # tuned keys at their base values until chosen
    tune: Tune | None = None  # chosen from another set's results (experiments.tuning)
    estimates: bool = False

    @property
    def axis_keys(self) -> tuple[str, ...]:
        """Every varied key, in file order."""
        return tuple(k for axis in self.axes for k in axis)


def configuration_id(scenario: Scenario, record: bool, estimates: bool = False,
                     coverage: bool = True) -> str:
    """Stable short id of what a configuration computes (its scenario and the record,
    estimates and coverage flags; the last two only when not at their defaults, so older ids
    stay as they were)."""
    blob = msgspec.json.encode({"scenario": scenario, "record": record,
                                **({"estimates": True} if estimates else {}),
                                **({"coverage": False} if not coverage else {})})
    return hashlib.sha256(blob).hexdigest()[:16]


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'network': {'loss': [..]}} -> {'network.loss': [..]} (dotted axis keys)."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    head, _, rest = key.partition(".")
    if rest:
        data[head] = dict(data.get(head, {}))
        _set_dotted(data[head], rest, value)
    else:
        data[head] = value
