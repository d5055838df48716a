"""The study's headline (STUDY.md's first section, quoted by the README), from the same rules
as the findings it sums up."""

from __future__ import annotations

from experiments.plots import strategy_label
from experiments.study.findings.latency import latency_findings
from experiments.study.findings.loss import acmommt_lines, loss_findings
from experiments.study.findings.loss_map import lossbest_findings, lossmap_findings
from experiments.study.findings.text import _list, _seconds
from experiments.study.results import MARGIN, Study
from experiments.study.sets import MAP_LOSSES
from experiments.study.wall_section import wall_in_short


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
