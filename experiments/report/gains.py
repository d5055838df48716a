"""The gains map: every strategy over alpha x beta, and where LDRT beats the others.

Reads the ``gains-map`` set (experiments/sensitivity/gains-map.toml): rows alpha, columns beta,
at each n = m of the set. Draws ``figures/gains_{metric}_n{n}.png`` (each strategy's level and
LDRT minus each other strategy, with the sign boundary) and writes the tables and sentences of
the report's gains section and brief. All differences are paired (same seeds per cell).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from experiments.plots import plot_gain_maps
from experiments.report.heldout import DEFAULT_GAINS, MAP, Heldout, set_strategies, strategy_name
from experiments.report.results import SetResults, same_value
from experiments.report.rules import fmt, paired
from metrics.stats import mean_ci95

METRICS = ("observation", "coverage")


def level_matrix(s: SetResults, strategy: str, n: float, metric: str) -> np.ndarray:
    """Mean of `metric` per (alpha, beta) cell at n = m = `n` (NaN where missing)."""
    alphas, betas = s.xs("alpha"), s.xs("beta")
    out = np.full((len(alphas), len(betas)), np.nan)
    for i, a in enumerate(alphas):
        for j, b in enumerate(betas):
            c = s.get(strategy, robots=n, alpha=a, beta=b)
            if c is not None:
                out[i, j] = c.values(metric).mean()
    return out


def diff_matrix(s: SetResults, a: str, b: str, n: float, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """Paired mean difference a − b and its 95% CI half-width per cell."""
    alphas, betas = s.xs("alpha"), s.xs("beta")
    mean = np.full((len(alphas), len(betas)), np.nan)
    half = np.full_like(mean, np.nan)
    for i, x in enumerate(alphas):
        for j, y in enumerate(betas):
            ca = s.get(a, robots=n, alpha=x, beta=y)
            cb = s.get(b, robots=n, alpha=x, beta=y)
            if ca is not None and cb is not None:
                mean[i, j], half[i, j] = paired(ca.values(metric), cb.values(metric))
    return mean, half


def ahead_from(mean: np.ndarray, half: np.ndarray, betas: list) -> list[str]:
    """Per alpha row: the smallest beta from which the first strategy is significantly ahead
    at every larger beta of the grid ('every beta', a value, or 'no beta')."""
    out = []
    for i in range(mean.shape[0]):
        ahead = (mean[i] - half[i]) > 0
        j = len(betas)
        while j > 0 and ahead[j - 1]:
            j -= 1
        out.append("every beta" if j == 0 else "no beta" if j == len(betas) else f"beta ≥ {betas[j]:g}")
    return out


def markers(held: dict[str, Heldout]) -> dict[str, tuple[float, float, str]]:
    """Where the default and the tuned gains sit on the map."""
    found = {"default gains": (*DEFAULT_GAINS, "s")}
    for h in held.values():
        for strategy, (a, b) in h.gains.items():
            if h.tune.objective == "paper":
                found["nearest the paper's levels"] = (a, b, "D")
            else:
                found[f"{strategy_name(strategy)} best"] = (a, b, "*" if strategy == "ldrt" else "P")
    return found


def point_labels(held: dict[str, Heldout]) -> dict[tuple[float, float], str]:
    """(alpha, beta) -> what sits there ("default gains, APF best")."""
    out: dict[tuple[float, float], list[str]] = {}
    for label, (a, b, _) in markers(held).items():
        out.setdefault((a, b), []).append(label)
    return {k: ", ".join(v) for k, v in out.items()}


def gains_figures(s: SetResults, figures: Path, held: dict[str, Heldout]) -> list[Path]:
    """figures/gains_{metric}_n{n}.png for every n and metric of the map."""
    if s is None or not s.configs:
        return []
    written = []
    order = set_strategies(s)
    first = order[0]
    for n in s.xs("robots"):
        for metric in METRICS:
            panels = [{"title": f"{strategy_name(x)} {metric} (%)", "kind": "level",
                       "values": level_matrix(s, x, n, metric)} for x in order]
            boundary = None
            for other in order[1:]:
                mean, half = diff_matrix(s, first, other, n, metric)
                boundary = mean if boundary is None else boundary
                panels.append({"title": f"{strategy_name(first)} − {strategy_name(other)} (pp, paired; blue: "
                                        f"{strategy_name(first)} ahead); line: 0",
                               "kind": "difference", "values": mean,
                               "significant": np.abs(mean) > half})
            title = (f"The gains map: {metric} at n = m = {n:g}, "
                     f"{len(s.configs[0].observation)} trials per cell")
            written.append(plot_gain_maps(figures / f"gains_{metric}_n{n:g}.png", s.xs("alpha"),
                                          s.xs("beta"), panels, boundary, markers(held), title))
    return written


def _table(values, alphas, betas, cell) -> list[str]:
    lines = ["| alpha \\ beta | " + " | ".join(f"{b:g}" for b in betas) + " |",
             "| --- | " + " | ".join("---" for _ in betas) + " |"]
    for i, a in enumerate(alphas):
        cells = []
        for j, b in enumerate(betas):
            text = cell(i, j)
            default = same_value(a, DEFAULT_GAINS[0]) and same_value(b, DEFAULT_GAINS[1])
            cells.append(f"**{text}**" if default else text)
        lines.append(f"| {a:g} | " + " | ".join(cells) + " |")
    return lines


def counts(s: SetResults, n: float, other: str = "apf") -> tuple[int, int, int]:
    """(first significantly above `other`, below, neither) over the cells at n = m = `n`."""
    mean, half = diff_matrix(s, set_strategies(s)[0], other, n, "observation")
    ok = np.isfinite(mean)
    above = int(((mean - half) > 0)[ok].sum())
    below = int(((mean + half) < 0)[ok].sum())
    return above, below, int(ok.sum()) - above - below


def gains_section(results: dict[str, SetResults], figures: list[Path], report: Path) -> list[str]:
    """The map: figures, the sign boundary per alpha, counts, best cells, full tables."""
    s = results.get(MAP)
    if s is None or not s.configs:
        return ["Not run: `python launch.py reproduce --sensitivity` (experiments/sensitivity/"
                "gains-map.toml)."]
    order = set_strategies(s)
    first, others = order[0], order[1:]
    alphas, betas = s.xs("alpha"), s.xs("beta")
    trials = len(s.configs[0].observation)
    seed = s.configs[0].scenario["seed"]
    lines = [f"{', '.join(strategy_name(x) for x in order)} over alpha x beta ({len(alphas)} x {len(betas)} "
             f"cells, 1-2-5 series), n = m = {', '.join(f'{n:g}' for n in s.xs('robots'))}, "
             f"{trials} trials per cell, seed {seed}, every other field at its default; every "
             "strategy in a cell runs on the same trials, so differences are paired. In the "
             "figures the difference is blue where the first strategy is ahead and red where it is "
             "behind, the black line is its sign boundary, dots mark cells "
             "whose paired 95% CI includes 0, and the markers show the default and the tuned "
             "gains (next section).", ""]
    lines += [f"![{p.stem}]({os.path.relpath(p, report.parent)})" for p in figures]
    for other in others:
        lines += ["", f"**Where {strategy_name(first)} is significantly above {strategy_name(other)}** (observation, "
                  "paired 95% CI above 0, at that beta and every larger one):", "",
                  "| alpha | " + " | ".join(f"n = m = {n:g}" for n in s.xs("robots")) + " |",
                  "| --- | " + " | ".join("---" for _ in s.xs("robots")) + " |"]
        columns = [ahead_from(*diff_matrix(s, first, other, n, "observation"), betas)
                   for n in s.xs("robots")]
        for i, a in enumerate(alphas):
            lines.append(f"| {a:g} | " + " | ".join(col[i] for col in columns) + " |")
        lines.append("")
        for n in s.xs("robots"):
            above, below, tie = counts(s, n, other)
            mean, _ = diff_matrix(s, first, other, n, "observation")
            hi, lo = np.unravel_index(np.nanargmax(mean), mean.shape), np.unravel_index(np.nanargmin(mean), mean.shape)
            lines.append(f"- n = m = {n:g}: {strategy_name(first)} above in {above}, below in {below}, level "
                         f"in {tie} of {above + below + tie} cells; the difference runs from "
                         f"{mean[lo]:+.1f} pp at ({alphas[lo[0]]:g}, {betas[lo[1]]:g}) to "
                         f"{mean[hi]:+.1f} pp at ({alphas[hi[0]]:g}, {betas[hi[1]]:g}).")
    lines += ["", "**Each strategy's best cell** (observation, mean over trials):", ""]
    for n in s.xs("robots"):
        parts = []
        for x in order:
            m = level_matrix(s, x, n, "observation")
            i, j = np.unravel_index(np.nanargmax(m), m.shape)
            parts.append(f"{strategy_name(x)} {m[i, j]:.1f}% at ({alphas[i]:g}, {betas[j]:g}) "
                         f"(range {np.nanmin(m):.1f}-{np.nanmax(m):.1f})")
        lines.append(f"- n = m = {n:g}: " + "; ".join(parts) + ".")
    lines += ["", "<details><summary>Every cell (rows alpha, columns beta; the default in bold)"
              "</summary>", ""]
    for n in s.xs("robots"):
        for metric in METRICS:
            for x in order:
                m = level_matrix(s, x, n, metric)
                lines += [f"**{strategy_name(x)} {metric} (%), n = m = {n:g}**", ""]
                lines += _table(m, alphas, betas, lambda i, j, m=m: f"{m[i, j]:.1f}") + [""]
            for other in others:
                mean, half = diff_matrix(s, first, other, n, metric)
                title = f"{strategy_name(first)} − {strategy_name(other)} {metric} (pp, paired), n = m = {n:g}"
                lines += [f"**{title}**", ""]
                lines += _table(mean, alphas, betas,
                                lambda i, j, m=mean, h=half: f"{m[i, j]:+.1f} ± {h[i, j]:.1f}") + [""]
    lines.append("</details>")
    return lines


def gains_headline(results: dict[str, SetResults]) -> list[str]:
    """The brief's lines: where LDRT beats APF on the map, and by how much."""
    s = results.get(MAP)
    if s is None or not s.configs or "apf" not in set_strategies(s):
        return ["- **Where LDRT beats APF:** the gains map was not run "
                "(`python launch.py reproduce --sensitivity`)."]
    first = set_strategies(s)[0]
    alphas, betas = s.xs("alpha"), s.xs("beta")
    lines = []
    parts, spans = [], []
    for n in s.xs("robots"):
        above, below, tie = counts(s, n)
        parts.append(f"{above} of {above + below + tie} cells at n = m = {n:g} (APF ahead in {below})")
        mean, _ = diff_matrix(s, first, "apf", n, "observation")
        spans.append(f"{np.nanmin(mean):+.1f} to {np.nanmax(mean):+.1f} pp at n = m = {n:g}")
    n0 = s.xs("robots")[0]
    mean, half = diff_matrix(s, first, "apf", n0, "observation")
    rows = ahead_from(mean, half, betas)
    runs: list[list] = []  # consecutive alphas with the same answer, as one entry
    for a, r in zip(alphas, rows, strict=True):
        if runs and runs[-1][1] == r:
            runs[-1][0].append(a)
        else:
            runs.append([[a], r])
    boundary = "; ".join(f"alpha {a[0]:g}" + (f"-{a[-1]:g}" if len(a) > 1 else "") + f": {r}"
                         for a, r in runs)
    ratio = np.array(betas)[None, :] / np.array(alphas)[:, None]
    ahead, behind = (mean - half) > 0, (mean + half) < 0
    ratios = (f" The median beta / alpha is {np.median(ratio[ahead]):.2g} over the cells where "
              f"LDRT is ahead and {np.median(ratio[behind]):.2g} where APF is."
              if ahead.any() and behind.any() else "")
    lines.append(f"- **Where LDRT beats APF.** Over the {len(alphas)} x {len(betas)} gains map "
                 f"(alpha {alphas[0]:g}-{alphas[-1]:g}, beta {betas[0]:g}-{betas[-1]:g}, "
                 f"{len(s.configs[0].observation)} trials per cell) LDRT's observation is "
                 f"significantly above APF's in {'; '.join(parts)}. At n = m = {n0:g}, LDRT is "
                 f"ahead for {boundary} (figures/gains_observation_*.png).{ratios}")
    ours = s.get(first, robots=n0, alpha=DEFAULT_GAINS[0], beta=DEFAULT_GAINS[1])
    theirs = s.get("apf", robots=n0, alpha=DEFAULT_GAINS[0], beta=DEFAULT_GAINS[1])
    at_default = ""
    if ours is not None and theirs is not None:
        d, h = paired(ours.observation, theirs.observation)
        best = np.nanmax(level_matrix(s, "apf", n0, "observation"))
        at_default = (f". At our default gains ({DEFAULT_GAINS[0]:g}, {DEFAULT_GAINS[1]:g}) it is "
                      f"{fmt(d, h)} pp at n = m = {n0:g}, where APF observes "
                      f"{fmt(*mean_ci95(theirs.observation))}% against {best:.1f}% in its best cell")
    lines.append(f"- **By how much.** LDRT − APF runs from {'; '.join(spans)}{at_default}.")
    return lines
