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

This module reads a file into a :class:`Sweep` (load_sweep, parse_sweep) and sets a tuned set's
chosen fields (with_tuned); the typed model, the ids and dotted keys are in
experiments.sweep_model, the checks in experiments.sweep_checks, and every public name of those
is importable from here.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path
from typing import Any

import msgspec

from experiments.sweep_checks import _check_skips, _check_tune, _Checker
from experiments.sweep_lines import describe, msgspec_path, table_name
from experiments.sweep_model import (
    _NAME,
    METRICS,
    NETWORK_FIELDS,
    RESERVED,
    SCENARIO_FIELDS,
    Configuration,
    Plot,
    Sweep,
    SweepError,
    Tune,
    _flatten,
    _set_dotted,
    _SweepFile,
    configuration_id,
)
from world.config import STRATEGIES, scenario_from_dict, scenario_to_dict

__all__ = ["METRICS", "NETWORK_FIELDS", "RESERVED", "SCENARIO_FIELDS", "Configuration", "Plot", "Sweep",
           "SweepError", "Tune", "configuration_id", "load_sweep", "parse_sweep", "with_tuned"]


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
