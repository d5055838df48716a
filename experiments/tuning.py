"""Choosing a set's tuned fields from another set's results: the protocol of ``[tune]``.

A tuned set (experiments.sweep, ``[tune]``) names a source set, the fields to choose (its
axis keys, e.g. alpha and beta) and an objective. The source runs first, on its own seed;
the choice is made from its per-trial values; the tuned set then runs on its own seed, so
what it reports was not used to choose (held-out seeds). The objective of one candidate
(one combination of the tuned keys) is, per strategy, the mean over trials of the per-trial
average of ``metric`` over the source's other grid points (e.g. n = m = 6 and 12):

* ``best``: each strategy gets its own candidate, the one with the highest objective;
* ``paper``: one candidate for every strategy, the one whose objectives are nearest the
  paper's stated values (least sum of squared differences).

``where`` restricts the source to its grid points at the given values (e.g. the perfect
network of a loss map); ``per`` makes one choice for each value of the given keys (axis keys of
both sets: each loss level of a tuned set gets the gains chosen at that loss on the source).

Ties go to the first candidate in the source's grid order. The chooser reads nothing but the
results it is given: the same results always give the same choice.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments.sweep import Sweep, SweepError, Tune, with_tuned


class TuningError(SweepError):
    """The source of a tuned set has no (complete) results or lacks the tuned keys."""


@dataclass
class Choice:
    """What a tuned set runs with, and the scores it was chosen from."""

    tune: Tune
    chosen: dict[str, dict[str, Any]]  # strategy -> tuned key -> value
    # strategy -> candidate (tuple of values in tune.keys order) -> objective on the source seeds
    scores: dict[str, dict[tuple, float]] = field(default_factory=dict)
    trials: int = 0  # trials per configuration of the source set

    def score(self, strategy: str, values: dict[str, Any] | None = None) -> float:
        """The objective of `strategy` at `values` (default: what it was given) on the source."""
        values = self.chosen[strategy] if values is None else values
        return self.scores[strategy][tuple(values[k] for k in self.tune.keys)]


def candidate_scores(source, strategy: str, keys: list[str], metric: str) -> dict[tuple, float]:
    """Objective of every candidate of `strategy` in `source` (a report SetResults)."""
    groups: dict[tuple, list[np.ndarray]] = {}
    for c in source.configs:
        if c.strategy == strategy:
            groups.setdefault(tuple(c.point[k] for k in keys), []).append(c.values(metric))
    scores = {}
    for candidate, arrays in groups.items():
        n = min(len(a) for a in arrays)
        scores[candidate] = float(np.mean([a[:n] for a in arrays], axis=0).mean())
    return scores


def _restricted(source, keep):
    """``source`` (a report SetResults) with only the configurations ``keep`` accepts."""
    return dataclasses.replace(source, configs=[c for c in source.configs if keep(c)])


def _at(c, values: dict[str, Any]) -> bool:
    """The configuration's point holds these values (numbers compared as numbers: 1 == 1.0)."""
    def same(a, b):
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
        return a == b

    return all(k in c.point and same(c.point[k], v) for k, v in values.items())


def choose(tune: Tune, strategies: tuple[str, ...], source) -> Choice:
    """Apply the objective of `tune` to the results of its source set (its ``where`` points);
    with ``per``, use :func:`choose_per`."""
    _check_source(tune, source)
    if tune.where:
        source = _restricted(source, lambda c: _at(c, tune.where))
        if not source.configs:
            raise TuningError(f"[tune] set {tune.source!r} has no grid point at "
                              + ", ".join(f"{k} = {v!r}" for k, v in tune.where.items()))
    return _choose(tune, strategies, source)


def choose_per(tune: Tune, strategies: tuple[str, ...], source, values: list[tuple]) -> dict[tuple, Choice]:
    """One choice for each tuple of ``per`` values in ``values`` (the tuned set's), each from the
    source's points at those values (and at ``where``)."""
    _check_source(tune, source)
    choices = {}
    for at in values:
        wanted = {**tune.where, **dict(zip(tune.per, at, strict=True))}
        sub = _restricted(source, lambda c, wanted=wanted: _at(c, wanted))
        if not sub.configs:
            raise TuningError(f"[tune] set {tune.source!r} has no grid point at "
                              + ", ".join(f"{k} = {v!r}" for k, v in wanted.items()))
        choices[at] = _choose(tune, strategies, sub)
    return choices


def _check_source(tune: Tune, source) -> None:
    if source is None or not source.configs:
        raise TuningError(f"[tune] source set {tune.source!r} has no results: run it first "
                          f"(it is in `launch.py reproduce --sensitivity`)")
    if not source.complete:
        raise TuningError(f"[tune] source set {tune.source!r} is incomplete ({len(source.configs)} of "
                          f"{source.total} configurations): rerun to finish it first")
    axis_keys = {k for axis in source.axes for k in axis}
    missing = [k for k in [*tune.per, *tune.where] if k not in axis_keys]
    if missing:
        raise TuningError(f"[tune] per / where keys {', '.join(missing)} are not axis keys of set "
                          f"{tune.source!r} (its axes: {', '.join(sorted(axis_keys))})")


def _choose(tune: Tune, strategies: tuple[str, ...], source) -> Choice:
    axis_keys = {k for axis in source.axes for k in axis}
    missing = [k for k in tune.keys if k not in axis_keys]
    if missing:
        raise TuningError(f"[tune] keys {', '.join(missing)} are not axis keys of set {tune.source!r} "
                          f"(its axes: {', '.join(sorted(axis_keys))})")
    scores = {s: candidate_scores(source, s, tune.keys, tune.metric) for s in strategies}
    absent = [s for s in strategies if not scores[s]]
    if absent:
        raise TuningError(f"[tune] set {tune.source!r} has no results for {', '.join(absent)}")
    if tune.objective == "best":
        picks = {s: max(scores[s], key=scores[s].get) for s in strategies}
    else:
        common = [c for c in scores[strategies[0]] if all(c in scores[s] for s in strategies)]
        pick = min(common, key=lambda c: sum((scores[s][c] - tune.paper[s]) ** 2 for s in strategies))
        picks = dict.fromkeys(strategies, pick)
    chosen = {s: dict(zip(tune.keys, picks[s], strict=True)) for s in strategies}
    trials = min(len(c.observation) for c in source.configs)
    return Choice(tune=tune, chosen=chosen, scores=scores, trials=trials)


def per_values(sweep: Sweep) -> list[tuple]:
    """The tuples of ``[tune] per`` values a tuned set runs at, in grid order."""
    return list(dict.fromkeys(tuple(c.point[k] for k in sweep.tune.per) for c in sweep.configurations))


def resolve(sweep: Sweep, source) -> tuple[Sweep, Choice | dict[tuple, Choice]]:
    """The runnable form of a tuned `sweep`, its fields chosen from `source`'s results (with
    ``per``: one choice per value tuple, returned as a dict)."""
    if sweep.tune.per:
        choices = choose_per(sweep.tune, sweep.strategies, source, per_values(sweep))
        return with_tuned(sweep, {at: c.chosen for at, c in choices.items()}), choices
    choice = choose(sweep.tune, sweep.strategies, source)
    return with_tuned(sweep, choice.chosen), choice
