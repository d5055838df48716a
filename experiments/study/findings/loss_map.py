"""The loss map (seed 2009): where the leader on the perfect network loses its lead, what loss
does across the band of gains, where loss helps a strategy, and best against best per loss."""

from __future__ import annotations

import math
from typing import Any

from experiments.plots import strategy_label
from experiments.report.rules import paired
from experiments.study.findings.rules import significant
from experiments.study.findings.text import _cell, _d
from experiments.study.results import Study, point
from experiments.study.sets import MAP_LOSSES, SIZES


def map_cells(study: Study) -> list[tuple[float, float]]:
    """The (alpha, beta) cells of the loss map, in the sweep file's order."""
    s = study.sets.get("study-lossmap")
    return list(dict.fromkeys((c.point["alpha"], c.point["beta"]) for c in s.configs)) if s else []


def _map_at(n: int, cell: tuple[float, float], p: float) -> dict[str, Any]:
    return point(n, alpha=cell[0], beta=cell[1], network__loss=p)


def lead_lost(study: Study, n: int, cell: tuple[float, float]) -> tuple[int, float | None]:
    """(who leads on the perfect network: +1 LDRT, -1 APF, 0 neither; the first loss at which
    that lead is no longer significant, None if it holds over the whole grid)."""
    def sign(p):
        return significant(*study.difference(("study-lossmap", "ldrt", _map_at(n, cell, p)),
                                             ("study-lossmap", "apf", _map_at(n, cell, p))))
    lead = sign(0.0)
    if lead == 0:
        return 0, 0.0
    for p in MAP_LOSSES[1:]:
        if sign(p) != lead:
            return lead, p
    return lead, None


def _shift(study: Study, n: int, cell: tuple[float, float], p: float) -> tuple[float, float]:
    """How loss p moves LDRT - APF at a cell: (LDRT - APF)(p) - (LDRT - APF)(0), per trial."""
    obs = {(s, q): study.observation("study-lossmap", s, _map_at(n, cell, q)) for s in ("ldrt", "apf")
           for q in (0.0, p)}
    if any(v is None for v in obs.values()):
        return math.nan, math.nan
    return paired(obs["ldrt", p] - obs["apf", p], obs["ldrt", 0.0] - obs["apf", 0.0])


def lossmap_findings(study: Study) -> tuple[list[str], dict[int, dict[str, Any]]]:
    """Per cell the loss at which the leader's lead is lost; what loss does across the band;
    where loss helps a strategy."""
    lines, summary = [], {}
    cells = map_cells(study)
    if not cells:
        return lines, summary
    trials = len(study.sets["study-lossmap"].configs[0].observation)
    for n in SIZES:
        leads = {cell: lead_lost(study, n, cell) for cell in cells}
        ldrt = {c: p for c, (lead, p) in leads.items() if lead == 1}
        apf = {c: p for c, (lead, p) in leads.items() if lead == -1}

        def lost(group):
            return "; ".join(f"{_cell(c)} {f'kept to {MAP_LOSSES[-1]:g}' if p is None else f'lost at {p:g}'}"
                             for c, p in group.items()) or "none"
        shifts = {c: _shift(study, n, c, 0.5) for c in cells}
        toward = [significant(*d) for d in shifts.values()]
        finite = [d[0] for d in shifts.values() if not math.isnan(d[0])]
        summary[n] = {"cells": len(cells), "ldrt": ldrt, "apf": apf, "toward_apf": toward.count(-1),
                      "toward_ldrt": toward.count(1), "shift_range": (min(finite, default=math.nan),
                                                                      max(finite, default=math.nan))}
        lines.append(
            f"- n = m = {n}, {len(cells)} cells, {trials} trials, seed 2009: on the perfect network LDRT is "
            f"significantly ahead at {len(ldrt)} cells, APF at {len(apf)}, neither at "
            f"{len(cells) - len(ldrt) - len(apf)}. LDRT's lead: {lost(ldrt)}. APF's lead: {lost(apf)}. "
            f"Loss 0.5 moves LDRT - APF by {summary[n]['shift_range'][0]:+.1f} to {summary[n]['shift_range'][1]:+.1f} "
            f"pp across the cells: significantly toward APF at {toward.count(-1)}, toward LDRT at "
            f"{toward.count(1)}, neither at {toward.count(0)} of {len(cells)}.")
    for strategy in ("ldrt", "apf"):
        helped = []
        for n in SIZES:
            for cell in cells:
                base = study.observation("study-lossmap", strategy, _map_at(n, cell, 0.0))
                best = None
                for p in MAP_LOSSES[1:]:
                    d = study.difference(("study-lossmap", strategy, _map_at(n, cell, p)),
                                         ("study-lossmap", strategy, _map_at(n, cell, 0.0)))
                    if base is not None and significant(*d) > 0 and (best is None or d[0] > best[1][0]):
                        best = (p, d)
                if best is not None:
                    at0 = _map_at(n, cell, 0.0)
                    used = study.estimate("study-lossmap", strategy, _map_at(n, cell, best[0]), "known")[0]
                    before = study.estimate("study-lossmap", strategy, at0, "known")[0]
                    helped.append(f"n={n} {_cell(cell)} (beta/alpha {cell[1] / cell[0]:g}): +{best[1][0]:.1f} pp "
                                  f"at p = {best[0]:g}, neighbours used {before:.2f} -> {used:.2f}")
        if helped:
            lines.append(f"- Loss *helps* {strategy_label(strategy)} at {len(helped)} of {2 * len(cells)} "
                         f"(n, cell) points of the map: {'; '.join(helped)}. Losing neighbours weakens the "
                         "robot-robot repulsion: where beta is large against alpha the field is over-repulsive "
                         "and thinning it helps, so a tolerance measured there rewards a bad controller (the "
                         "tolerance below is at each strategy's tuned gains).")
        else:
            lines.append(f"- Loss never significantly helps {strategy_label(strategy)} on the map.")
    return lines, summary


def lossbest_findings(study: Study) -> tuple[list[str], dict[int, list]]:
    """Best against best at every loss level, chosen per loss on the map, judged on seed 2010."""
    lines, summary = [], {}
    if "study-lossbest" not in study.sets:
        return lines, summary
    for n in SIZES:
        parts, signs = [], []
        for p in MAP_LOSSES:
            at = point(n, network__loss=p)
            d = study.difference(("study-lossbest", "ldrt", at), ("study-lossbest", "apf", at))
            if math.isnan(d[0]):
                continue
            signs.append((p, significant(*d)))
            parts.append(f"p = {p:g}: LDRT {study.gains('study-lossbest', 'ldrt', at)}, APF "
                         f"{study.gains('study-lossbest', 'apf', at)}, LDRT - APF {_d(*d)}")
        summary[n] = signs
        lines.append(f"- n = m = {n} (held-out seed 2010, 100 trials): " + "; ".join(parts) + ".")
    return lines, summary
