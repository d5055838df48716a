"""The real-network figure: per n, the protocol per repeat and the out-of-sample predictions,
against the time scale (matplotlib Figure API, no pyplot)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from experiments.study import wall_analysis as A
from experiments.study.wall_predict import CORRELATED, INDEPENDENT

COLOURS = {"per-robot": "tab:blue", "one-process": "tab:red"}
MARKERS = ("o", "s", "^", "v", "D")
STYLES = {"effect": ("-", "real - perfect network"), INDEPENDENT: ("--", "real - independent model"),
          CORRELATED: (":", "real - correlated model")}


def wall_figure(study, path: Path) -> Path:
    """Left: late responses and missing commands per repeat; right: real - perfect network and
    real - model (each kind) per counted cell, 95 % CIs. One row per n."""
    runs = A.wall_runs(study)
    sizes = sorted({r["robots"] for r in runs})
    fig = Figure(figsize=(11.0, 3.9 * max(1, len(sizes))))
    cells = A.cells(study)
    for row, n in enumerate(sizes):
        shares = fig.add_subplot(len(sizes), 2, 2 * row + 1)
        errors = fig.add_subplot(len(sizes), 2, 2 * row + 2)
        for layout in sorted({r["layout"] for r in runs if r["robots"] == n}):
            colour = COLOURS.get(layout, "tab:green")
            for repeat in sorted({r["repeat"] for r in runs if r["robots"] == n and r["layout"] == layout}):
                mine = sorted((r for r in runs if (r["robots"], r["layout"], r["repeat"]) == (n, layout, repeat)),
                              key=lambda r: r["scale"])
                marker = MARKERS[repeat % len(MARKERS)]
                scales = [r["scale"] for r in mine]
                shares.plot(scales, [100 * r["late_responses"] for r in mine], color=colour, marker=marker, ms=4,
                            lw=1, label=f"{layout} r{repeat}: late responses")
                shares.plot(scales, [100 * r["missing_commands"] for r in mine], color=colour, marker=marker, ms=4,
                            lw=1, ls="--", label=f"{layout} r{repeat}: missing commands")
            mine = [c for c in cells if c.robots == n and c.layout == layout and c.counted]
            for k, (key, (style, what)) in enumerate(STYLES.items()):
                points = [(c.scale * (1 + 0.04 * (k - 1)), c.effect if key == "effect" else
                           (c.error(key).mean, c.error(key).half95)) for c in mine if key == "effect" or key in c.model]
                if not points:
                    continue
                xs = np.array([p[0] for p in points])
                means = np.array([p[1][0] for p in points])
                halves = np.nan_to_num(np.array([p[1][1] for p in points]))
                errors.errorbar(xs, means, yerr=halves, color=colour, ls=style, marker="o", ms=3, lw=1.2,
                                capsize=2, label=f"{layout}: {what}")
        shares.set_yscale("symlog", linthresh=1.0)  # the 1 % line and the 90 % one both visible
        shares.axhline(100 * A.PROTOCOL_LIMIT, color="black", lw=0.8)
        shares.axhline(100 * A.SATURATED, color="grey", lw=0.8, ls=":")
        errors.axhline(0.0, color="black", lw=0.8)
        errors.axhspan(-A.MARGIN, A.MARGIN, color="grey", alpha=0.15, lw=0)
        for ax, title, ylabel in (
                (shares, f"n = m = {n}: late responses, missing commands (lines: 1 %, {100 * A.SATURATED:.0f} %)",
                 "% of responses / commands"),
                (errors, f"n = m = {n}: prediction runs, paired per trial (band: ±{A.MARGIN:g} pp)",
                 "observation difference (pp)")):
            ax.set_xscale("log")
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("time scale (simulated s per wall s)")
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=6)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, format="png", dpi=100)
    return path
