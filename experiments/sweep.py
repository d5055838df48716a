"""Declarative experiment sweeps: a TOML file becomes a validated list of configurations.

A sweep file names a set of experiments, the strategies, the trials and the seed, the
scenario fields shared by every configuration (``[base]``) and the fields that vary
(``[[axis]]``): the axes are crossed with each other, and the keys inside one axis vary
together (``robots`` and ``targets`` side by side give n/m = 1). ``[[plot]]`` tables say
which figures to draw from the results::

    name = "fig5"                       # results folder; letters, digits, - and _
    title = "Figs. 5-6: n/m = 1"
    strategies = ["ldrt", "apf", "sn"]
    trials = 100
    seed = 2009

    [base]                              # any Scenario field except strategy, seed, trials
    sensing_radius = 15.0               # (density = 12 instead of arena_size: the arena grows with n)

    [[axis]]
    robots  = [2, 4, 6, 8, 10, 12]
    targets = [2, 4, 6, 8, 10, 12]

    [[plot]]
    metric = "observation"              # observation | coverage (curves)
    x = "robots"                        # an axis key
    file = "fig5_observation.png"

    [[skip]]                            # grid points a strategy does not run (optional)
    strategy = "sn"                     # the strategy (left out: every strategy)
    robots = 2                          # and axis values, all of which must match

Every strategy at every grid point runs on the same seed, so strategies are compared on the
same initial worlds (common random numbers). Any problem is a :class:`SweepError` whose one
line names the file, the line and the key.

A ``[tune]`` table makes a set whose values of some fields are chosen from another set's
results before it runs (experiments.tuning): tuned on that set's seed, run on this file's, so
the choice is judged on held-out seeds::

    [tune]
    source = "gains-map"                # the set whose results choose (run first)
    keys = ["alpha", "beta"]            # axis keys of the source set, chosen together
    objective = "best"                  # best: per strategy, the highest mean of `metric`
                                        # paper: one point for all strategies, nearest `paper`
    metric = "observation"
    paper = { ldrt = 88.0, apf = 79.0 } # objective "paper": each strategy's stated value
    per = ["network.loss"]              # optional: a choice per value of these keys (axis keys
                                        # of both sets): each loss gets its own best gains
    where = { "network.loss" = 0.0 }    # optional: choose only from the source's points at
                                        # these values (e.g. the perfect network)
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import re
from pathlib import Path
from typing import Any, Literal

import msgspec

from experiments.sweep_lines import Lines, describe, msgspec_path, table_name
from world.config import (
    STRATEGIES,
    ConfigError,
    NetworkModel,
    Scenario,
    scenario_from_dict,
    scenario_to_dict,
)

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


def load_sweep(path: str | Path, trials: int | None = None) -> Sweep:
    """Read and validate a sweep file; `trials` overrides the file's count. Raises SweepError."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SweepError(f"{path}: cannot read the sweep file ({exc.strerror})") from None
    return parse_sweep(text, path, trials)


def parse_sweep(text: str, path: str | Path = "<sweep>", trials: int | None = None) -> Sweep:
    """Validate the TOML text of a sweep (see the module doc). Raises SweepError."""
    path = Path(path)
    check = _Checker(path, text)
    try:
        raw = msgspec.toml.decode(text.encode())
    except msgspec.DecodeError as exc:
        match = re.search(r"line (\d+)", str(exc))
        prefix = f"{path}:{match.group(1)}" if match else f"{path}"
        raise SweepError(f"{prefix}: malformed TOML: {exc}") from None
    try:
        spec = msgspec.convert(raw, _SweepFile)
    except msgspec.ValidationError as exc:
        message = str(exc)
        where = msgspec_path(message)
        unknown = re.match(r"Object contains unknown field `(\w+)`", message)
        if unknown:
            where = where + (unknown.group(1),)
            allowed = {"plot": Plot, "tune": Tune}.get(where[0] if len(where) > 1 else "",
                                                        _SweepFile).__struct_fields__
            check.fail(where, f"unknown key '{unknown.group(1)}' in {table_name(where[:-1])}; "
                              f"allowed: {', '.join(allowed)}")
        missing = re.match(r"Object missing required field `(\w+)`", message)
        if missing:
            check.fail(where, f"{describe(where) if where else 'the file'}: missing required "
                              f"key '{missing.group(1)}'")
        detail = re.sub(r" - at `\$.*`$", "", message)
        check.fail(where, f"{describe(where)}: {detail}")
        raise AssertionError("unreachable") from None

    if not _NAME.match(spec.name):
        check.fail(("name",), f"name must be letters, digits, '-' and '_', got {spec.name!r}")
    if not spec.strategies:
        check.fail(("strategies",), "strategies must name at least one of " + ", ".join(STRATEGIES))
    for strategy in spec.strategies:
        if strategy not in STRATEGIES:
            check.fail(("strategies",), f"strategies: unknown strategy {strategy!r}; "
                                        f"allowed: {', '.join(STRATEGIES)}")
    if len(set(spec.strategies)) != len(spec.strategies):
        check.fail(("strategies",), "strategies: each strategy may appear only once")
    count = spec.trials if trials is None else trials
    if not 1 <= count <= 1_000_000:
        where = ("trials",) if trials is None else ()
        check.fail(where, f"trials must be an integer in [1, 10^6], got {count}")

    base = _flatten(spec.base)
    # Where each scenario key comes from, to blame the right line when a value is rejected.
    origin: dict[str, tuple] = {"seed": ("seed",), "trials": ("trials",) if trials is None else ()}
    for key in base:
        where = ("base",) + tuple(key.split("."))
        check.check_key(where, key)
        origin[key] = where

    axes: list[dict[str, list[Any]]] = []
    seen: dict[str, int] = {}
    for index, table in enumerate(spec.axis):
        axis = _flatten(table)
        if not axis:
            check.fail(("axis", index), f"[[axis]] {index + 1} is empty; give it key = [values]")
        length = None
        for key, values in axis.items():
            where = ("axis", index) + tuple(key.split("."))
            check.check_key(where, key)
            if key in seen or key in base:
                other = f"[[axis]] {seen[key] + 1}" if key in seen else "[base]"
                check.fail(where, f"{describe(where)}: '{key}' is already set in {other}")
            if not isinstance(values, list) or not values:
                check.fail(where, f"{describe(where)}: must be a non-empty list of values")
            if length is not None and len(values) != length:
                check.fail(where, f"{describe(where)}: has {len(values)} values but the other "
                                  f"keys of [[axis]] {index + 1} have {length}; keys in one axis "
                                  f"vary together")
            length = len(values)
            seen[key] = index
            origin[key] = where
        axes.append(axis)

    if "density" in origin and "arena_size" in origin:
        where = max(origin["density"], origin["arena_size"], key=lambda w: check.lines.line(w) or 0)
        check.fail(where, f"{describe(where)}: give density or arena_size, not both (density sizes "
                          "each configuration's arena for its robot count)")

    record = spec.record or any(p.kind != "curve" for p in spec.plot)
    axis_keys = [k for axis in axes for k in axis]
    files = set()
    for index, plot in enumerate(spec.plot):
        where = ("plot", index)
        if plot.kind == "curve" and plot.x not in axis_keys:
            check.fail(where + ("x",), f"x in [[plot]] {index + 1} must be one of the axis keys "
                                       f"({', '.join(axis_keys) or 'none: add an [[axis]]'}), "
                                       f"got {plot.x!r}")
        suffix = ".gif" if plot.kind == "animation" else ".png"
        if not plot.file.endswith(suffix) or "/" in plot.file or "\\" in plot.file:
            check.fail(where + ("file",), f"file in [[plot]] {index + 1} must be a plain name "
                                          f"ending in {suffix}, got {plot.file!r}")
        if plot.kind != "curve" and len(spec.strategies) > 1 and "{strategy}" not in plot.file:
            check.fail(where + ("file",), f"file in [[plot]] {index + 1} must contain "
                                          "'{strategy}' (one picture per strategy)")
        if plot.file in files:
            check.fail(where + ("file",), f"file in [[plot]] {index + 1}: {plot.file!r} is used twice")
        files.add(plot.file)

    if spec.tune is not None:
        _check_tune(check, spec, set(base) | set(axis_keys), axis_keys)
    skips = _check_skips(check, spec, axes)

    configurations: list[Configuration] = []
    for combo in itertools.product(*[range(len(next(iter(a.values())))) for a in axes]):
        point = {k: v[i] for axis, i in zip(axes, combo, strict=True) for k, v in axis.items()}
        for strategy in spec.strategies:
            if any(all((strategy if k == "strategy" else point[k]) == v for k, v in skip.items())
                   for skip in skips):
                continue
            data: dict[str, Any] = {}
            for key, value in {**base, **point}.items():
                _set_dotted(data, key, value)
            data.update(strategy=strategy, seed=spec.seed, trials=count)
            where_point = ", ".join(f"{k}={v!r}" for k, v in point.items())
            scenario = check.scenario(data, origin,
                                      f" (at grid point {where_point})" if point else "")
            configurations.append(Configuration(
                set_name=spec.name, id=configuration_id(scenario, record, spec.estimates, spec.coverage),
                strategy=strategy, point=point, scenario=scenario, record=record,
                estimates=spec.estimates, coverage=spec.coverage))
    if record and len(configurations) > 100:
        check.fail(("record",), f"record keeps every trajectory: at most 100 configurations, "
                                f"this sweep has {len(configurations)}")
    return Sweep(path=path, name=spec.name, title=spec.title or spec.name,
                 strategies=tuple(spec.strategies), trials=count, seed=spec.seed, record=record,
                 base=base, axes=tuple(axes), plots=tuple(spec.plot),
                 configurations=tuple(configurations), tune=spec.tune,
                 estimates=spec.estimates)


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


def with_tuned(sweep: Sweep, chosen: dict) -> Sweep:
    """`sweep` with the tuned fields of each strategy set to `chosen[strategy]` (validated);
    with ``[tune] per``, `chosen` is keyed first by the tuple of the configuration's values of
    the ``per`` keys: ``chosen[(0.3,)][strategy]``.

    The chosen values join each configuration's point, so results name them; ids follow.
    """
    per = sweep.tune.per if sweep.tune is not None else []
    configurations = []
    for c in sweep.configurations:
        values = chosen[tuple(c.point[k] for k in per)][c.strategy] if per else chosen[c.strategy]
        data = scenario_to_dict(c.scenario)
        for key, value in values.items():
            _set_dotted(data, key, value)
        scenario = scenario_from_dict(data)  # converts as a file's values are (1 -> 1.0)
        configurations.append(Configuration(
            set_name=c.set_name, id=configuration_id(scenario, c.record, c.estimates, c.coverage),
            strategy=c.strategy, point={**c.point, **values}, scenario=scenario, record=c.record,
            estimates=c.estimates, coverage=c.coverage))
    return dataclasses.replace(sweep, configurations=tuple(configurations))
