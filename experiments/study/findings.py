"""The study's findings, each computed from the results by a fixed rule written out in RULES."""

from __future__ import annotations

import math

import numpy as np

from experiments.plots import strategy_label
from experiments.study.results import BURSTS, Study, burst_point, point
from experiments.study.sets import LATENCIES, LOSSES, MEMORIES, SIZES, memory_label
from experiments.study.wall_section import WALL_RULE, wall_in_short

RULES = """\
- **Significant**: a paired difference (same seed and trial numbers, so the same worlds) is
  significant when its 95% CI over the 100 trials (Student t) excludes 0; otherwise a tie.
- **Loss tolerance** of a strategy: the largest p of the grid such that, at every p' <= p,
  observation(p') - observation(0) is not significantly below 0.
- **LDRT's advantage survives up to p**: LDRT - APF is significantly above 0 at every
  p' <= p (reported for each n and gain setting; "none" if not even at p = 0).
- **Bursts matter at mean loss p** when bursty - independent (same mean loss) is significant.
- **The latency cliff**: with memory 0, a latency at which every response misses the decision
  gives, trial by trial, exactly the observation of loss 1.
- **Memory recovers latency L** when, at L, memory 0 is significantly below the perfect network
  (latency 0, memory 0) and the best memory setting of the grid is not.
- **Extrapolation helps / hurts** at (L, K) when extrapolated - not extrapolated is
  significantly above / below 0.
- **The soft radio matters** for a strategy when soft - disc is significant.
""" + WALL_RULE


def significant(mean: float, half: float) -> int:
    """+1 / -1 if the CI lies above / below 0, 0 for a tie (or NaN)."""
    if math.isnan(mean) or math.isnan(half):
        return 0
    return 1 if mean - half > 0 else -1 if mean + half < 0 else 0


def _d(mean: float, half: float) -> str:
    return "—" if math.isnan(mean) else f"{mean:+.1f} ± {half:.1f} pp"


def _examples(word: str, items: list[str], k: int = 8) -> str:
    """' Word: a, b, c ...' for the first k items (nothing if none)."""
    if not items:
        return ""
    return f" {word}: {', '.join(items[:k])}{' ...' if len(items) > k else ''}."


def loss_findings(study: Study) -> tuple[list[str], dict[int, str]]:
    """Loss costs, tolerances, and where LDRT's lead survives."""
    lines, survives = [], {}
    for gains in ("default", "tuned"):
        for n in SIZES:
            parts = []
            for strategy in study.strategies("study-loss", moving=True, gains=gains):
                tolerance = "none"
                for p in LOSSES:
                    d = study.difference(("study-loss", strategy, point(n, gains, network__loss=p)),
                                         ("study-loss", strategy, point(n, gains, network__loss=0.0)))
                    if significant(*d) < 0:
                        break
                    tolerance = f"{p:g}"
                total = study.difference(("study-loss", strategy, point(n, gains, network__loss=1.0)),
                                         ("study-loss", strategy, point(n, gains, network__loss=0.0)))
                parts.append(f"{strategy_label(strategy)} tolerates loss up to p = {tolerance}, total loss costs "
                             f"it {_d(*total)}")
            lead, last = None, "none"
            for p in LOSSES:
                d = study.difference(("study-loss", "ldrt", point(n, gains, network__loss=p)),
                                     ("study-loss", "apf", point(n, gains, network__loss=p)))
                if lead is None:
                    lead = significant(*d)
                if significant(*d) != 1:
                    break
                last = f"{p:g}"
            at_one = study.difference(("study-loss", "ldrt", point(n, gains, network__loss=1.0)),
                                      ("study-loss", "apf", point(n, gains, network__loss=1.0)))
            perfect = study.difference(("study-loss", "ldrt", point(n, gains, network__loss=0.0)),
                                       ("study-loss", "apf", point(n, gains, network__loss=0.0)))
            if gains == "tuned":
                survives[n] = last
            verdict = (f"LDRT's advantage ({_d(*perfect)} on the perfect network) survives up to p = {last}"
                       if lead == 1 else f"LDRT - APF on the perfect network is {_d(*perfect)}: no advantage "
                                         "to survive")
            lines.append(f"- n = m = {n}, {gains} gains: {'; '.join(parts)}. {verdict}; at p = 1 "
                         f"LDRT - APF is {_d(*at_one)}.")
    return lines, survives


def burst_findings(study: Study) -> list[str]:
    """Bursty against independent loss at equal mean loss."""
    lines = []
    for burst in BURSTS:
        ps = [p for p in LOSSES if 0 < p < 1 and not (burst == 3 and p > 0.75)]
        counts = {1: [], -1: [], 0: []}
        measured = []
        for gains in ("default", "tuned"):
            for n in SIZES:
                for strategy in study.strategies("study-burst", moving=True, gains=gains):
                    for p in ps:
                        at = {**point(n, gains), **burst_point(p, burst)}
                        d = study.difference(("study-burst", strategy, at),
                                             ("study-loss", strategy, point(n, gains, network__loss=p)))
                        if not math.isnan(d[0]):
                            counts[significant(*d)].append(
                                f"{strategy_label(strategy)} n={n} {gains} p={p:g} ({d[0]:+.1f})")
                            measured.append(study.measured_loss("study-burst", strategy, at) - p)
        total = sum(len(v) for v in counts.values())
        if not total:
            continue
        lines.append(
            f"- Bursts of {burst} messages against independent loss at the same mean loss: bursty is "
            f"significantly better at {len(counts[1])}, worse at {len(counts[-1])}, tied at {len(counts[0])} of "
            f"{total} points (strategy x n x gains x p); measured mean loss - nominal: "
            f"{np.nanmean(measured):+.4f} on average." + _examples("Better", counts[1])
            + _examples("Worse", counts[-1]))
    return lines


def _latency_sets(study: Study):
    for n in SIZES:
        name = f"study-latency-n{n}"
        if name in study.sets:
            memories = [m for m in MEMORIES if study.config(name, "ldrt", point(
                n, "tuned", network__latency=0.0, memory=m[0], extrapolate=m[1])) is not None]
            yield n, name, memories


def latency_findings(study: Study) -> tuple[list[str], dict[int, str]]:
    """The cliff, what memory recovers, and extrapolation."""
    lines, recovered = [], {}
    for n, name, memories in _latency_sets(study):
        for gains in ("default", "tuned"):
            for strategy in study.strategies(name, moving=True, gains=gains):
                deaf = study.observation("study-loss", strategy, point(n, gains, network__loss=1.0))
                cliff = [L for L in LATENCIES if L > 0 and deaf is not None and np.array_equal(
                    study.observation(name, strategy, point(n, gains, network__latency=L, memory=0,
                                                            extrapolate=False)), deaf)]
                perfect = (name, strategy, point(n, gains, network__latency=0.0, memory=0, extrapolate=False))
                rescued, best_text = [], []
                for L in LATENCIES[1:]:
                    best = max(memories, key=lambda m, L=L: study.level(name, strategy, point(
                        n, gains, network__latency=L, memory=m[0], extrapolate=m[1]))[0])
                    at = (name, strategy, point(n, gains, network__latency=L, memory=best[0], extrapolate=best[1]))
                    gap = study.difference(at, perfect)
                    forgetful = study.difference((name, strategy, point(n, gains, network__latency=L, memory=0,
                                                                         extrapolate=False)), perfect)
                    if significant(*forgetful) < 0 and significant(*gap) >= 0:
                        rescued.append(f"{L:g}")
                    best_text.append(f"L={L:g}: {memory_label(*best)} {_d(*gap)}")
                if strategy == "ldrt" and gains == "tuned":
                    recovered[n] = ", ".join(rescued) or "none"
                lines.append(
                    f"- n = m = {n}, {gains} gains, {strategy_label(strategy)}: with memory 0, latencies "
                    f"{', '.join(f'{L:g}' for L in cliff) or 'none'} s give exactly the observation of loss 1 "
                    f"(the cliff). Memory recovers the perfect network at latencies "
                    f"{', '.join(rescued) or 'none'} s (best memory against the perfect network: "
                    f"{'; '.join(best_text)}).")
        ex = {1: [], -1: [], 0: []}
        for gains in ("default", "tuned"):
            for strategy in study.strategies(name, moving=True, gains=gains):
                for L in LATENCIES:
                    for memory in sorted({m for m, x in memories if x}):
                        d = study.difference(
                            (name, strategy, point(n, gains, network__latency=L, memory=memory, extrapolate=True)),
                            (name, strategy, point(n, gains, network__latency=L, memory=memory, extrapolate=False)))
                        if not math.isnan(d[0]):
                            ex[significant(*d)].append(
                                f"{strategy_label(strategy)} {gains} L={L:g} K={memory} ({d[0]:+.1f})")
        total = sum(len(v) for v in ex.values())
        if total:
            lines.append(f"- n = m = {n}: extrapolation helps at {len(ex[1])}, hurts at {len(ex[-1])}, ties at "
                         f"{len(ex[0])} of {total} (strategy x gains x latency x K) points."
                         + _examples("Helps", ex[1], 10) + _examples("Hurts", ex[-1], 10))
        memory_alone = []
        for memory in sorted({m for m, _ in memories if m > 0}):
            d = study.difference((name, "ldrt", point(n, "tuned", network__latency=0.0, memory=memory,
                                                       extrapolate=False)),
                                 (name, "ldrt", point(n, "tuned", network__latency=0.0, memory=0, extrapolate=False)))
            memory_alone.append(f"K={memory}: {_d(*d)}")
        if memory_alone:
            lines.append(f"- n = m = {n}, perfect network, LDRT at the tuned gains: memory alone (robots also "
                         f"remember neighbours that left range) changes observation by {'; '.join(memory_alone)}.")
    return lines, recovered


def radio_findings(study: Study) -> list[str]:
    """The soft radio against the disc, and memory on the soft radio."""
    from experiments.study.figures import RADIO_VARIANTS, radio_point

    lines = []
    for gains in ("default", "tuned"):
        for n in SIZES:
            parts = []
            for strategy in study.strategies("study-radio", moving=True, gains=gains):
                disc = ("study-radio", strategy, radio_point(n, gains, "disc", 3.0, 0))
                diffs = []
                for radio, width, memory, label in RADIO_VARIANTS[1:]:
                    soft = ("study-radio", strategy, radio_point(n, gains, radio, width, memory))
                    diffs.append(f"{label}: {_d(*study.difference(soft, disc))}")
                parts.append(f"{strategy_label(strategy)} against the disc: {'; '.join(diffs)}")
            lines.append(f"- n = m = {n}, {gains} gains: {'. '.join(parts)}.")
    return lines


def density_findings(study: Study) -> list[str]:
    """What loss does to LDRT's density estimates."""
    lines = []
    for gains in ("default", "tuned"):
        for n in SIZES:
            parts = []
            for p in (0.0, 0.3, 0.9):
                at = point(n, gains, network__loss=p)
                known = study.estimate("study-loss", "ldrt", at, "known")[0]
                in_range = study.estimate("study-loss", "ldrt", at, "in_range")[0]
                c_r = study.estimate("study-loss", "ldrt", at, "c_robot")[0]
                c_r0 = study.estimate("study-loss", "ldrt", at, "c_robot_perfect")[0]
                c_t = study.estimate("study-loss", "ldrt", at, "c_target")[0]
                c_t0 = study.estimate("study-loss", "ldrt", at, "c_target_perfect")[0]
                parts.append(f"p = {p:g}: {known:.2f} neighbours used of {in_range:.2f} in range, c_R {c_r:.3f} "
                             f"(perfect {c_r0:.3f}), c_T {c_t:.2f} (perfect {c_t0:.2f})")
            lines.append(f"- LDRT, n = m = {n}, {gains} gains: {'; '.join(parts)}.")
    return lines


def check_findings(study: Study) -> list[str]:
    """APF at loss 1 against APF with beta = 0; SN against every network setting."""
    lines = []
    for n in SIZES:
        for gains, alpha in (("default", 0.2), ("tuned", 0.15)):
            deaf = study.observation("study-loss", "apf", point(n, gains, network__loss=1.0))
            no_beta = study.observation("study-checks", "apf", {"robots": n, "targets": n, "alpha": alpha,
                                                                 "beta": 0.0})
            if deaf is not None and no_beta is not None:
                same = "equals" if np.array_equal(deaf, no_beta) else "differs from"
                lines.append(f"- APF, n = m = {n}, alpha {alpha:g}: loss 1 {same} beta = 0 on a perfect "
                             "network, trial by trial.")
    for n in SIZES:
        seen = [c.observation for name in ("study-loss", "study-radio") if name in study.sets
                for c in study.sets[name].configs if c.strategy == "sn" and c.point.get("robots") == n]
        if seen:
            same = all(np.array_equal(seen[0], s) for s in seen[1:])
            lines.append(f"- SN, n = m = {n}: {'the same' if same else 'NOT the same'} observation, trial by trial, "
                         f"under all {len(seen)} network settings and gains (its robots never move).")
    return lines


def _first_below(study: Study, n: int, gains: str) -> str:
    """The first loss p at which LDRT - APF is significantly below 0 ('none')."""
    for p in LOSSES:
        d = study.difference(("study-loss", "ldrt", point(n, gains, network__loss=p)),
                             ("study-loss", "apf", point(n, gains, network__loss=p)))
        if significant(*d) < 0:
            return f"{p:g}"
    return "none"


def _acmommt_in_short(study: Study) -> list[str]:
    """A-CMOMMT against LDRT (tuned gains) on a perfect network and under total loss, and
    what total loss costs each: its weights read what neighbours report observing."""
    parts = []
    for n in SIZES:
        at = {p: point(n, "tuned", network__loss=p) for p in (0.0, 1.0)}
        if study.config("study-loss", "acmommt", at[0.0]) is None:
            return []
        lead = {p: study.difference(("study-loss", "acmommt", at[p]), ("study-loss", "ldrt", at[p])) for p in at}
        cost = {x: study.difference(("study-loss", x, at[1.0]), ("study-loss", x, at[0.0]))
                for x in ("acmommt", "ldrt")}
        parts.append(f"n = m = {n}: A-CMOMMT - LDRT is {_d(*lead[0.0])} on a perfect network and "
                     f"{_d(*lead[1.0])} at loss 1; total loss costs A-CMOMMT {_d(*cost['acmommt'])}, "
                     f"LDRT {_d(*cost['ldrt'])}")
    return ["- **A-CMOMMT** (weights from the targets neighbours report observing; LDRT at the gains "
            "where it leads APF). " + "; ".join(parts) + "."]


def in_short(study: Study) -> list[str]:
    """The study's headline, from the same rules (STUDY.md's first section, quoted by the README)."""
    _, survives = loss_findings(study)
    _, recovered = latency_findings(study)
    lines = []
    if survives:
        lines.append(
            "- **Loss.** At the gains where LDRT leads on a perfect network, its advantage over APF survives "
            "independent loss up to p = " + " and ".join(f"{p} (n = m = {n})" for n, p in sorted(survives.items()))
            + "; APF is significantly ahead from p = " + " and ".join(
                f"{_first_below(study, n, 'tuned')} (n = m = {n})" for n in sorted(survives))
            + ". At the default gains APF is significantly ahead from p = " + " and ".join(
                f"{_first_below(study, n, 'default')} (n = m = {n})" for n in sorted(survives)) + ".")
    if recovered:
        cliffs, gains = set(LATENCIES), []
        for n, name, memories in _latency_sets(study):
            deaf = study.observation("study-loss", "ldrt", point(n, "tuned", network__loss=1.0))
            cliffs &= {L for L in LATENCIES if L > 0 and deaf is not None and np.array_equal(
                study.observation(name, "ldrt", point(n, "tuned", network__latency=L, memory=0, extrapolate=False)),
                deaf)}
            at = point(n, "tuned", network__latency=1.0)
            best = max(memories, key=lambda m, at=at: study.level(name, "ldrt", {**at, "memory": m[0],
                                                                             "extrapolate": m[1]})[0])
            d = study.difference((name, "ldrt", {**at, "memory": best[0], "extrapolate": best[1]}),
                                 (name, "ldrt", {**at, "memory": 0, "extrapolate": False}))
            gains.append(f"{_d(*d)} with {memory_label(*best)} (n = m = {n})")
        lines.append(
            "- **Latency.** With memory 0, LDRT at latencies "
            f"{', '.join(f'{L:g}' for L in sorted(cliffs)) or 'none'} s observes, trial by trial, exactly what it "
            "observes at loss 1 (tuned gains, n = m = 6 and 12). Memory recovers its perfect-network "
            "observation at latencies " + " and ".join(f"{v}{'' if v == 'none' else ' s'} (n = m = {n})"
                                                       for n, v in sorted(recovered.items()))
            + "; at 1 s the best memory of the grid gains " + " and ".join(gains) + " over memory 0.")
    lines += _acmommt_in_short(study)
    lines += wall_in_short(study)
    return lines
