"""Latency x memory: the latency cliff, what each memory setting recovers, extrapolation,
forgetting unanswered neighbours, memory alone on a perfect network, and responses too old
to use."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from experiments.plots import strategy_label
from experiments.study.findings.rules import significant
from experiments.study.findings.text import _counts, _e, _seconds
from experiments.study.results import MARGIN, Study, point
from experiments.study.sets import LATENCIES, MEMORY_KEYS, SIZES, memory_label
from metrics.stats import EQUIVALENT


def memory_settings(study: Study, name: str) -> list[dict[str, Any]]:
    """The memory settings (MEMORY_KEYS present in the set) of a latency set, in file order."""
    s = study.sets.get(name)
    if s is None:
        return []
    keys = [k for axis in s.axes for k in axis if k in MEMORY_KEYS]
    return [dict(zip(keys, v, strict=True)) for v in
            dict.fromkeys(tuple(c.point[k] for k in keys) for c in s.configs)]


def _label(m: dict[str, Any]) -> str:
    return memory_label(m["memory"], m.get("extrapolate", False), m.get("forget_unanswered", False))


def _zero_memory(m: dict[str, Any]) -> dict[str, Any]:
    return {k: (0 if k == "memory" else False) for k in m}


def _latency_sets(study: Study):
    for n in SIZES:
        name = f"study-latency-n{n}"
        if name in study.sets:
            yield n, name, memory_settings(study, name)


def latency_findings(study: Study) -> tuple[list[str], dict[int, dict[str, Any]]]:
    """The cliff, delivery shares, what each memory setting recovers, extrapolation, memory
    alone on a perfect network."""
    lines, summary = [], {}
    for n, name, memories in _latency_sets(study):
        summary[n] = {}
        zero = _zero_memory(memories[0])
        for strategy in study.strategies(name, moving=True):
            deaf = study.observation("study-loss", strategy, point(n, network__loss=1.0))
            perfect = (name, strategy, point(n, network__latency=0.0, **zero))
            cliff, partial = [], []
            for L in LATENCIES[1:]:
                at = point(n, network__latency=L, **zero)
                values = study.observation(name, strategy, at)
                if values is None:
                    continue
                if deaf is not None and np.array_equal(values, deaf):
                    cliff.append(L)
                share = study.shares(name, strategy, at)["on_time"]
                if not math.isnan(share) and 0.0 < share < 1.0:
                    partial.append(f"{L:g} s: {100 * share:.0f} %")
            recovers, verdicts = {}, []
            for m in memories:
                if m["memory"] == 0:
                    continue
                got = []
                for L in LATENCIES[1:]:
                    forgetful = study.difference((name, strategy, point(n, network__latency=L, **zero)), perfect)
                    e = study.equivalent((name, strategy, point(n, network__latency=L, **m)), perfect)
                    if e is None or significant(*forgetful) >= 0:
                        continue  # memory 0 is not below the perfect network there: nothing to recover
                    verdicts.append(e.verdict)
                    if e.verdict == EQUIVALENT:
                        got.append(L)
                recovers[_label(m)] = got
            summary[n][strategy] = {"cliff": cliff, "recovers": recovers}
            lines.append(
                f"- n = m = {n}, {strategy_label(strategy)} at {study.gains(name, strategy, perfect[2])}: with memory "
                f"0, latencies {_seconds(cliff)} give exactly the observation of loss 1 (the cliff; memory 0 at "
                f"longer latencies is not run, every response misses the decision there too); responses on time "
                f"where delivery is partial: {', '.join(partial) or 'none'}. Memory recovers the perfect network "
                f"(within +-{MARGIN:g} pp) at latencies: "
                + "; ".join(f"{k}: {_seconds(v)}" for k, v in recovers.items())
                + f" ({_counts(verdicts)} of the (L, K) points where memory 0 is below the perfect network).")
        lines += _extrapolation_lines(study, n, name, memories)
        lines += _forget_lines(study, n, name, memories)
        lines += _memory_alone_lines(study, n, name, memories)
    lines += _too_old_lines(study)
    return lines, summary


def _extrapolation_lines(study: Study, n: int, name: str, memories: list[dict[str, Any]]) -> list[str]:
    lines = []
    for m in memories:
        if not m.get("extrapolate"):
            continue
        plain = {**m, "extrapolate": False}
        if plain not in memories:
            continue
        for strategy in study.strategies(name, moving=True):
            curve, zeros, last = [], [], None
            for L in LATENCIES:
                a = (name, strategy, point(n, network__latency=L, **m))
                b = (name, strategy, point(n, network__latency=L, **plain))
                if study.observation(*a) is None or study.observation(*b) is None:
                    continue
                if study.identical(a, b):
                    zeros.append(L)
                    continue
                if last is not None and study.identical(a, last[0]) and study.identical(b, last[1]):
                    curve[-1] = curve[-1].split(":")[0].split("-")[0] + f"-{L:g}:" + curve[-1].split(":", 1)[1]
                    last = (a, b)
                    continue  # the same two runs as the latency before (every response on time): once
                e = study.equivalent(a, b)
                curve.append(f"L={L:g}: {e.mean:+.1f} ± {e.half95:.1f}")
                last = (a, b)
            if curve:
                lines.append(f"- n = m = {n}, {strategy_label(strategy)}, extrapolation at {_label(plain)} "
                             f"(extrapolated - not, pp): {'; '.join(curve)}"
                             + (f"; the same run at L = {_seconds(zeros)} (nothing remembered to extrapolate: "
                                "left out)" if zeros else "") + ".")
    return lines


def _forget_lines(study: Study, n: int, name: str, memories: list[dict[str, Any]]) -> list[str]:
    """The two forgetting rules against each other at every latency: forget_unanswered - keep."""
    lines = []
    for m in memories:
        if not m.get("forget_unanswered"):
            continue
        kept = {**m, "forget_unanswered": False}
        if kept not in memories:
            continue
        for strategy in study.strategies(name, moving=True):
            curve, verdicts = [], []
            for L in LATENCIES:
                a = (name, strategy, point(n, network__latency=L, **m))
                b = (name, strategy, point(n, network__latency=L, **kept))
                if study.observation(*a) is None or study.observation(*b) is None or study.identical(a, b):
                    continue
                e = study.equivalent(a, b)
                verdicts.append(e.verdict)
                curve.append(f"L={L:g}: {e.mean:+.1f} ± {e.half95:.1f}")
            if curve:
                lines.append(f"- n = m = {n}, {strategy_label(strategy)}, forgetting unanswered neighbours at "
                             f"{_label(kept)} ({_label(m)} - {_label(kept)}, pp; {_counts(verdicts)}): "
                             f"{'; '.join(curve)}.")
    return lines


def _memory_alone_lines(study: Study, n: int, name: str, memories: list[dict[str, Any]]) -> list[str]:
    parts = []
    zero = _zero_memory(memories[0]) if memories else {}
    for strategy in study.strategies(name, moving=True):
        diffs = []
        for m in memories:
            if m["memory"] == 0:
                continue
            e = study.equivalent((name, strategy, point(n, network__latency=0.0, **m)),
                                 (name, strategy, point(n, network__latency=0.0, **zero)))
            if e is not None:
                diffs.append(f"{_label(m)}: {_e(e)}")
        if diffs:
            parts.append(f"{strategy_label(strategy)}: {'; '.join(diffs)}")
    if not parts:
        return []
    forget = any(m.get("forget_unanswered") for m in memories)
    return [f"- n = m = {n}, memory alone on a perfect network (against memory 0; without +f a remembered neighbour "
            "that left cr keeps counting while its stale position is inside cr, a ghost"
            + ("; +f forgets a neighbour inside cr that did not answer" if forget else "")
            + "): " + ". ".join(parts) + "."]


def _too_old_lines(study: Study) -> list[str]:
    lines = []
    for n, name, memories in _latency_sets(study):
        for m in memories:
            if m["memory"] != 1 or m.get("extrapolate") or m.get("forget_unanswered"):
                continue
            for strategy in study.strategies(name, moving=True)[:1]:
                shares = study.shares(name, strategy, point(n, network__latency=0.5, **m))
                if not math.isnan(shares["on_time"]):
                    lines.append(f"- n = m = {n}, K = 1 at L = 0.5 s ({strategy_label(strategy)}): "
                                 + ", ".join(f"{k.replace('_', ' ')} {100 * v:.1f} %" for k, v in shares.items())
                                 + " of the responses asked for: K = 1 uses the late responses one tick old, "
                                   "never those two or more ticks old.")
    return lines
