"""Checks on the results: LDRT's density estimates under loss, APF and LDRT deaf against APF
without repulsion, SN under loss, and the configurations that are the same run."""

from __future__ import annotations

import numpy as np

from experiments.plots import strategy_label
from experiments.study.results import Study, identical_groups, point
from experiments.study.sets import SIZES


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
