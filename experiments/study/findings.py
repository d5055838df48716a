"""The study's findings, each computed from the results by a fixed rule written out in RULES."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from experiments.plots import strategy_label
from experiments.report.rules import paired
from experiments.study.results import BURSTS, MARGIN, Study, burst_point, identical_groups, point
from experiments.study.sets import (
    BURST_LOSSES,
    LATENCIES,
    LOSSES,
    MAP_LOSSES,
    MEMORY_KEYS,
    SIZES,
    memory_label,
)
from experiments.study.wall_section import WALL_RULE, wall_in_short
from metrics.stats import DIFFERENT, EQUIVALENT, INCONCLUSIVE, Equivalence, equivalence

RULES = f"""\
- **Significant**: a paired difference (same seed and trial numbers, so the same worlds) is
  significant when its 95% CI over the trials (Student t) excludes 0; otherwise a tie.
- **Equivalent, different, inconclusive** (every "recovers", "tolerates", "the same"): a paired
  difference is *equivalent* when its 90% CI lies inside +-{MARGIN:g} pp (two one-sided tests at
  5 %, TOST), *different* when it is not and its 95% CI excludes 0, *inconclusive* otherwise
  (the trials cannot tell). Inconclusive claims are counted as such, never as "the same".
- **Seeds**: the loss map (study-lossmap, 30 trials) and A-CMOMMT's map are on seed 2009 and
  only *choose* (the [tune] protocol: each strategy's cell with the highest observation over
  n = m = 6 and 12); every set at "tuned" gains runs on seed 2010 (100 trials), so what it
  reports was not used to choose. "Tuned" means chosen by that protocol, nothing else.
- **Lead lost at p** (a cell of the loss map): the first loss of the grid at which the
  strategy ahead on the perfect network is no longer significantly ahead.
- **Loss tolerance** of a strategy at its tuned gains: the largest p of the grid such that at
  every p' <= p observation(p') - observation(0) is equivalent to 0; **loss helps** when it is
  significantly above 0.
- **Bursty against independent** loss: at the loss per link and tick each bursty run measured
  (its counters), against the independent curve interpolated there, trial by trial.
- **The latency cliff**: with memory 0, a latency at which every response misses the decision
  gives, trial by trial, exactly the observation of loss 1.
- **Memory K recovers latency L** when memory 0 at L is different from (below) the perfect
  network and memory K at L is equivalent to it; each K is judged on its own (no best of the
  grid, so no selection on the reported trials).
- **Counted once**: configurations with the same per-trial values bit for bit are the same run
  (found by their values); a comparison of two such is structurally zero (0 +- 0) and is left
  out of every effect and count, reported apart.
""" + WALL_RULE

WORDS = {EQUIVALENT: "equivalent", DIFFERENT: "different", INCONCLUSIVE: "inconclusive"}


def significant(mean: float, half: float) -> int:
    """+1 / -1 if the CI lies above / below 0, 0 for a tie (or NaN)."""
    if math.isnan(mean) or math.isnan(half):
        return 0
    return 1 if mean - half > 0 else -1 if mean + half < 0 else 0


def _d(mean: float, half: float) -> str:
    return "—" if math.isnan(mean) else f"{mean:+.1f} ± {half:.1f} pp"


def _e(e: Equivalence | None) -> str:
    """'+1.2 ± 0.8 pp, equivalent' (the 95% CI and the verdict class)."""
    return "—" if e is None else f"{e.mean:+.1f} ± {e.half95:.1f} pp, {WORDS[e.verdict]}"


def _cell(cell: tuple[float, float]) -> str:
    return f"({cell[0]:g}, {cell[1]:g})"


def _list(values: list[float]) -> str:
    return ", ".join(f"{v:g}" for v in values) if values else "none"


def _seconds(values: list[float]) -> str:
    """'0.2, 0.25 s' or 'none'."""
    return f"{_list(values)} s" if values else "none"


def _counts(verdicts: list[str]) -> str:
    """'3 equivalent, 1 different, 2 inconclusive'."""
    return ", ".join(f"{verdicts.count(v)} {WORDS[v]}" for v in (EQUIVALENT, DIFFERENT, INCONCLUSIVE))


# ------------------------------------------------------------------ the loss map (seed 2009)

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


# ------------------------------------------------------------------ loss at the tuned gains (seed 2010)

def tolerance(study: Study, set_name: str, strategy: str, n: int) -> dict[str, Any]:
    """Tolerance (equivalence at every p' <= p), the first p where loss is different, where it
    helps, the verdicts, and what total loss costs."""
    base = (set_name, strategy, point(n, network__loss=0.0))
    verdicts, tolerated, first_different, helps = [], 0.0, None, []
    ok = True
    for p in LOSSES[1:]:
        e = study.equivalent((set_name, strategy, point(n, network__loss=p)), base)
        if e is None:
            continue
        verdicts.append(e.verdict)
        if ok and e.verdict == EQUIVALENT:
            tolerated = p
        else:
            ok = False
        if e.verdict == DIFFERENT and first_different is None:
            first_different = p
        if e.mean - e.half95 > 0:
            helps.append(f"p = {p:g} ({e.mean:+.1f} ± {e.half95:.1f})")
    total = study.difference((set_name, strategy, point(n, network__loss=1.0)), base)
    return {"tolerated": tolerated, "first_different": first_different, "helps": helps,
            "verdicts": verdicts, "total": total}


def loss_findings(study: Study) -> tuple[list[str], dict[int, dict[str, Any]]]:
    """Loss tolerance at each strategy's tuned gains (and A-CMOMMT's default ranges, labelled)."""
    lines, summary = [], {}
    for n in SIZES:
        parts, summary[n] = [], {}
        for set_name, strategy, label in (("study-loss", "ldrt", None), ("study-loss", "apf", None),
                                          ("study-loss", "acmommt", None),
                                          ("study-loss-untuned", "acmommt", "default ranges (15, 30), sensitivity")):
            at = point(n, network__loss=0.0)
            if study.config(set_name, strategy, at) is None:
                continue
            t = tolerance(study, set_name, strategy, n)
            summary[n][(strategy, label)] = t
            gains = label or f"tuned {study.gains(set_name, strategy, at)}"
            first = "never" if t["first_different"] is None else f"from p = {t['first_different']:g}"
            parts.append(
                f"{strategy_label(strategy)} at {gains}: tolerates loss up to p = {t['tolerated']:g} "
                f"(+-{MARGIN:g} pp; {_counts(t['verdicts'])} of the p > 0), different {first}"
                + (f", loss HELPS at {', '.join(t['helps'])}" if t["helps"] else "")
                + f"; total loss costs it {_d(*t['total'])}")
        if parts:
            lines.append(f"- n = m = {n}: " + "; ".join(parts) + ".")
    return lines, summary


def acmommt_lines(study: Study) -> list[str]:
    """A-CMOMMT at its tuned ranges against LDRT at its tuned gains (same seed), perfect and deaf."""
    parts = []
    for n in SIZES:
        at = {p: point(n, network__loss=p) for p in (0.0, 1.0)}
        if study.config("study-loss", "acmommt", at[0.0]) is None:
            return []
        lead = {p: study.difference(("study-loss", "acmommt", at[p]), ("study-loss", "ldrt", at[p])) for p in at}
        untuned = study.difference(("study-loss-untuned", "acmommt", at[0.0]), ("study-loss", "ldrt", at[0.0]))
        parts.append(f"n = m = {n}: A-CMOMMT {study.gains('study-loss', 'acmommt', at[0.0])} - LDRT "
                     f"{study.gains('study-loss', 'ldrt', at[0.0])} is {_d(*lead[0.0])} on a perfect network and "
                     f"{_d(*lead[1.0])} at loss 1 (at its default ranges (15, 30): {_d(*untuned)} on a perfect "
                     "network)")
    return parts


def burst_curve(study: Study, strategy: str, n: int, burst: int) -> list[tuple[float, float, Equivalence]]:
    """(nominal mean loss, measured loss per link and tick, bursty - independent at that measured
    loss) for each burst point; the independent curve (study-loss, same seed and gains)
    interpolated trial by trial at the measured loss."""
    xs, rows = [], []
    for p in LOSSES:
        values = study.observation("study-loss", strategy, point(n, network__loss=p))
        if values is None:
            return []
        xs.append(p if p in (0.0, 1.0) else study.measured_loss("study-loss", strategy, point(n, network__loss=p)))
        rows.append(values)
    xs, rows = np.asarray(xs), np.vstack(rows)  # rows: (loss, trial)
    order = np.argsort(xs)
    xs, rows = xs[order], rows[order]
    out = []
    for p in BURST_LOSSES:
        at = {**point(n), **burst_point(p, burst)}
        bursty = study.observation("study-burst", strategy, at)
        measured = study.measured_loss("study-burst", strategy, at)
        if bursty is None or math.isnan(measured):
            continue
        independent = np.array([np.interp(measured, xs, rows[:, k]) for k in range(rows.shape[1])])
        out.append((p, measured, equivalence(bursty - independent, MARGIN)))
    return out


def burst_findings(study: Study) -> list[str]:
    """Bursty against independent loss at the same loss per link and tick."""
    lines = []
    for burst in BURSTS:
        parts, verdicts, excess = [], [], []
        for n in SIZES:
            for strategy in study.strategies("study-burst", moving=True):
                curve = burst_curve(study, strategy, n, burst)
                if not curve:
                    continue
                verdicts += [e.verdict for _, _, e in curve]
                excess += [m - p for p, m, _ in curve]
                parts.append(f"{strategy_label(strategy)} n={n}: " + ", ".join(
                    f"{p:g} (measured {m:.3f}) {e.mean:+.1f} ± {e.half95:.1f} {WORDS[e.verdict]}" for p, m, e in curve))
        if parts:
            lines.append(
                f"- Bursts of {burst} messages, bursty - independent at the same loss per link and tick "
                f"(nominal mean loss, the loss the run measured, the paired difference; {_counts(verdicts)}; "
                f"measured - nominal {min(excess):+.3f} to {max(excess):+.3f}): " + "; ".join(parts) + ".")
    return lines


# ------------------------------------------------------------------ latency x memory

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


# ------------------------------------------------------------------ radio, density, checks

RADIO_VARIANTS = (("disc", 3.0, 0, "disc"), ("soft", 1.5, 0, "soft w=1.5"), ("soft", 3.0, 0, "soft w=3"),
                  ("soft", 6.0, 0, "soft w=6"), ("disc", 3.0, 3, "disc, K=3"), ("soft", 3.0, 3, "soft w=3, K=3"))


def radio_point(n: int, radio: str, width: float, memory: int) -> dict:
    """A grid point of study-radio.toml."""
    return point(n, network__radio=radio, network__radio_width=width, memory=memory)


def radio_findings(study: Study) -> list[str]:
    """The soft radio against the disc at the same memory."""
    lines = []
    for n in SIZES:
        parts = []
        for strategy in study.strategies("study-radio", moving=True):
            diffs = []
            for radio, width, memory, label in RADIO_VARIANTS:
                if radio == "disc":
                    continue
                e = study.equivalent(("study-radio", strategy, radio_point(n, radio, width, memory)),
                                     ("study-radio", strategy, radio_point(n, "disc", 3.0, memory)))
                diffs.append(f"{label} - disc{', K=3' if memory else ''}: {_e(e)}")
            parts.append(f"{strategy_label(strategy)}: {'; '.join(diffs)}")
        lines.append(f"- n = m = {n}, each strategy at its tuned gains: {'. '.join(parts)}.")
    return lines


def density_findings(study: Study) -> list[str]:
    """What loss does to LDRT's density estimates (at its tuned gains)."""
    lines = []
    for n in SIZES:
        parts = []
        for p in (0.0, 0.3, 0.9):
            at = point(n, network__loss=p)
            e = {k: study.estimate("study-loss", "ldrt", at, k)[0] for k in
                 ("known", "in_range", "c_robot", "c_robot_perfect", "c_target", "c_target_perfect")}
            parts.append(f"p = {p:g}: {e['known']:.2f} neighbours used of {e['in_range']:.2f} in range, c_R "
                         f"{e['c_robot']:.3f} (perfect {e['c_robot_perfect']:.3f}), c_T {e['c_target']:.2f} "
                         f"(perfect {e['c_target_perfect']:.2f})")
        lines.append(f"- LDRT, n = m = {n}, {study.gains('study-loss', 'ldrt', point(n, network__loss=0.0))}: "
                     f"{'; '.join(parts)}.")
    return lines


def check_findings(study: Study) -> list[str]:
    """APF at loss 1 against APF with beta = 0; LDRT at loss 1 against APF; SN under loss."""
    lines = []
    for n in SIZES:
        deaf = study.observation("study-checks", "apf", point(n, beta=0.1, network__loss=1.0))
        no_beta = study.observation("study-checks", "apf", point(n, beta=0.0, network__loss=0.0))
        ldrt = study.observation("study-checks", "ldrt", point(n, beta=0.1, network__loss=1.0))
        if deaf is not None and no_beta is not None and ldrt is not None:
            same = "equals" if np.array_equal(deaf, no_beta) else "differs from"
            lines.append(f"- n = m = {n}, alpha 0.2: APF at loss 1 {same} "
                         f"APF with beta = 0 on a perfect network, and LDRT at loss 1 "
                         f"{'equals' if np.array_equal(deaf, ldrt) else 'differs from'} APF at loss 1, trial by trial.")
        seen = [c.observation for c in study.sets["study-loss-untuned"].configs
                if c.strategy == "sn" and c.point.get("robots") == n] if "study-loss-untuned" in study.sets else []
        if seen:
            same = all(np.array_equal(seen[0], s) for s in seen[1:])
            lines.append(f"- SN, n = m = {n}: {'the same' if same else 'NOT the same'} observation, trial by trial, "
                         f"under all {len(seen)} losses (its robots never move).")
    return lines


def duplicate_lines(study: Study) -> list[str]:
    """Configurations that are the same run (bit-identical per-trial values), by group."""
    groups = identical_groups(study)
    total = sum(len(s.configs) for s in study.sets.values())
    distinct = total - sum(len(g) - 1 for g in groups)

    def name(entry):
        set_name, c = entry
        keys = {k: v for k, v in c.point.items() if k not in ("targets",)}
        return f"{set_name} {strategy_label(c.strategy)} " + " ".join(f"{k.removeprefix('network.')}={v}"
                                                                      for k, v in keys.items())
    shown = [f"{len(g)} x ({name(g[0])}; {name(g[1])}{' ...' if len(g) > 2 else ''})" for g in groups[:6]]
    return [f"- {total} configurations, {distinct} distinct by their per-trial values; {len(groups)} groups run "
            f"the same trials bit for bit" + (f", the largest: {'; '.join(shown)}" if shown else "") + "."]


# ------------------------------------------------------------------ In short

def in_short(study: Study, smoke: bool = False) -> list[str]:
    """The study's headline, from the same rules (STUDY.md's first section, quoted by the README)."""
    lines = []
    if smoke:
        lines.append("- **A smoke run** (5 trials per configuration): the pipeline works end to end; no "
                     "number here is a finding.")
    _, maps = lossmap_findings(study)
    if maps:
        parts = []
        for n, m in sorted(maps.items()):
            lost = sorted({p for p in m["ldrt"].values() if p is not None})
            kept = sum(p is None for p in m["ldrt"].values())
            parts.append(f"n = m = {n}: LDRT leads on the perfect network at {len(m['ldrt'])} of {m['cells']} cells "
                         f"and loses that lead at p = {_list(lost)}"
                         + (f" (kept to {MAP_LOSSES[-1]:g} at {kept})" if kept else "")
                         + f"; APF leads at {len(m['apf'])}; loss 0.5 moves LDRT - APF toward APF at "
                         f"{m['toward_apf']} cells and toward LDRT at {m['toward_ldrt']}")
        everywhere = all(m["toward_apf"] == m["cells"] for m in maps.values())
        lines.append("- **Loss, over a band of the gains map** (20 cells, 30 trials, seed 2009): " + "; ".join(parts)
                     + ". Where LDRT's lead ends depends on the gains; "
                     + ("that loss moves the comparison toward APF holds at every cell of the band."
                        if everywhere else "that loss moves the comparison toward APF is the common case, not a "
                        "rule of the band (the counts above; where loss helps a strategy: Findings)."))
    _, best = lossbest_findings(study)
    if best:
        def where(sign):
            return " and ".join((f"p = {_list(ps)}" if ps else "no loss level") + f" (n = m = {n})"
                                for n, v in sorted(best.items()) for ps in [[p for p, s in v if s == sign]])
        lines.append("- **Best against best at every loss** (each strategy's cell chosen on the map at that loss, "
                     f"judged on seed 2010): LDRT - APF significantly above 0 at {where(1)}; below 0 at "
                     f"{where(-1)}.")
    _, tol = loss_findings(study)
    if tol:
        parts = []
        for n, by in sorted(tol.items()):
            parts.append(f"n = m = {n}: " + ", ".join(
                f"{strategy_label(s)}{' (default ranges)' if label else ''} {t['tolerated']:g}"
                for (s, label), t in by.items()))
        lines.append(f"- **Loss tolerance at each strategy's tuned gains** (the largest p with every p' <= p "
                     f"equivalent to the perfect network within +-{MARGIN:g} pp): " + "; ".join(parts) + ".")
    _, lat = latency_findings(study)
    if lat:
        parts = []
        for n, by in sorted(lat.items()):
            for s, v in by.items():
                k3 = [L for key, got in v["recovers"].items() if key.startswith("K=3") for L in got]
                parts.append(f"{strategy_label(s)} n={n}: cliff from {_seconds(v['cliff'][:1])}, "
                             f"K=3 recovers L = {_seconds(sorted(set(k3)))}")
        lines.append("- **Latency** (L + 0.1 s x Exp(1) per message): with memory 0 every latency from the cliff on "
                     "observes, trial by trial, what loss 1 observes; " + "; ".join(parts) + ".")
    acm = acmommt_lines(study)
    if acm:
        lines.append("- **A-CMOMMT as we read it** (Parker's magnitude functions; our weights and actuation), at "
                     "its tuned ranges: " + "; ".join(acm) + ".")
    lines += wall_in_short(study)
    return lines
