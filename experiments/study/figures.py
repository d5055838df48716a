"""The study's figures, drawn from its results (matplotlib Figure API, no pyplot)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from experiments.plots import strategy_colour, strategy_label
from experiments.study import findings as F
from experiments.study.results import BURSTS, MARGIN, Study, point
from experiments.study.sets import LATENCIES, LOSSES, MAP_LOSSES, SIZES
from experiments.study.wall_analysis import wall_runs
from experiments.study.wall_figure import wall_figure

name = strategy_label  # a strategy's name in the study's figures and tables
LINE_STYLES = {0: "-", 3: "--", 20: ":"}  # Bernoulli, bursts of 3, bursts of 20


def _write(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, format="png", dpi=100)
    return path


def _band(ax, xs, values, colour, label, style="-"):
    """A mean line with its 95% CI band; values: (mean, half) pairs (NaN skipped)."""
    xs = np.asarray(xs, dtype=float)
    mean = np.array([m for m, _ in values], dtype=float)
    half = np.array([0.0 if math.isnan(h) else h for _, h in values], dtype=float)
    keep = ~np.isnan(mean)
    if not keep.any():
        return
    ax.plot(xs[keep], mean[keep], color=colour, ls=style, marker="o", ms=3, lw=1.4, label=label)
    ax.fill_between(xs[keep], (mean - half)[keep], (mean + half)[keep], color=colour, alpha=0.15, lw=0)


def _grid(rows: int, cols: int, width: float = 5.2, height: float = 3.8):
    fig = Figure(figsize=(width * cols, height * rows))
    axes = [[fig.add_subplot(rows, cols, r * cols + c + 1) for c in range(cols)] for r in range(rows)]
    return fig, axes


def _label(ax, title: str, xlabel: str, ylabel: str) -> None:
    """A panel's title, axis labels, grid and legend, alike in every study figure."""
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)


def _text_colour(image, value) -> str:
    """Black or white, whichever reads on the cell's colour (by its luminance)."""
    r, g, b, _ = image.cmap(image.norm(value))
    return "black" if 0.2126 * r + 0.7152 * g + 0.0722 * b > 0.5 else "white"


def _diverging(ax, matrix, labels, rows, cols, title, xlabel, ylabel):
    """A map of a difference: RdBu with limits symmetric about 0 (blue: positive, LDRT ahead),
    each cell labelled in black or white by its luminance."""
    finite = matrix[np.isfinite(matrix)]
    bound = max(1.0, float(np.abs(finite).max())) if finite.size else 1.0
    image = ax.imshow(matrix, cmap="RdBu", vmin=-bound, vmax=bound, aspect="auto")
    for i in range(matrix.shape[0]):
        for j in range(matrix.shape[1]):
            if np.isfinite(matrix[i, j]):
                ax.text(j, i, labels[i][j], ha="center", va="center", fontsize=7,
                        color=_text_colour(image, matrix[i, j]))
    ax.set_xticks(range(len(cols)), cols, fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.04)


def loss_map(study: Study, path: Path) -> Path:
    """Over the loss map's (alpha, beta) cells: LDRT - APF on the perfect network (colour) and
    the loss at which the leader's lead is lost (label)."""
    cells = F.map_cells(study)
    alphas = sorted({a for a, _ in cells})
    betas = sorted({b for _, b in cells})
    fig, axes = _grid(1, len(SIZES), width=6.0, height=4.6)
    for c, n in enumerate(SIZES):
        matrix = np.full((len(alphas), len(betas)), np.nan)
        labels = [["" for _ in betas] for _ in alphas]
        for cell in cells:
            i, j = alphas.index(cell[0]), betas.index(cell[1])
            d = study.difference(("study-lossmap", "ldrt", F._map_at(n, cell, 0.0)),
                                 ("study-lossmap", "apf", F._map_at(n, cell, 0.0)))
            lead, lost = F.lead_lost(study, n, cell)
            matrix[i, j] = d[0]
            who = {1: "LDRT", -1: "APF", 0: "tie"}[lead]
            labels[i][j] = f"{d[0]:+.1f}\n{who}" + ("" if lead == 0 else " kept" if lost is None else f" to <{lost:g}")
        _diverging(axes[0][c], matrix, labels, [f"{a:g}" for a in alphas], [f"{b:g}" for b in betas],
                   f"n = m = {n}: LDRT - APF at p = 0 (pp, blue: LDRT ahead); where the lead ends",
                   "beta", "alpha")
    fig.tight_layout()
    return _write(fig, path)


def lossbest_curves(study: Study, path: Path) -> Path:
    """Best against best at every loss level (held-out seed), with the chosen cells."""
    fig, axes = _grid(1, 1, width=7.0, height=4.4)
    ax = axes[0][0]
    for n, colour in zip(SIZES, ("tab:purple", "tab:orange"), strict=True):
        values = [study.difference(("study-lossbest", "ldrt", point(n, network__loss=p)),
                                   ("study-lossbest", "apf", point(n, network__loss=p))) for p in MAP_LOSSES]
        _band(ax, MAP_LOSSES, values, colour, f"n = m = {n}")
    ax.axhline(0.0, color="black", lw=0.8)
    _label(ax, "LDRT - APF, each at its cell chosen at that loss (seed 2009), judged on seed 2010",
           "message loss probability p", "observation difference (pp)")
    fig.tight_layout()
    return _write(fig, path)


def loss_curves(study: Study, path: Path) -> Path:
    """Observation against independent loss at each strategy's tuned gains (A-CMOMMT also at its
    default ranges, dashed), with 95% CI bands."""
    fig, axes = _grid(1, len(SIZES))
    for c, n in enumerate(SIZES):
        ax = axes[0][c]
        for k, strategy in enumerate(study.strategies("study-loss")):
            values = [study.level("study-loss", strategy, point(n, network__loss=p)) for p in LOSSES]
            _band(ax, LOSSES, values, strategy_colour(strategy, k),
                  f"{name(strategy)} {study.gains('study-loss', strategy, point(n, network__loss=0.0))}")
        for k, strategy in enumerate(study.strategies("study-loss-untuned")):
            values = [study.level("study-loss-untuned", strategy, point(n, network__loss=p)) for p in LOSSES]
            _band(ax, LOSSES, values, strategy_colour(strategy, k + 3),
                  f"{name(strategy)}{' default ranges' if strategy == 'acmommt' else ''}", "--")
        _label(ax, f"n = m = {n}, each strategy at its tuned gains (seed 2010)", "message loss probability p",
               "average observation (%)")
    fig.tight_layout()
    return _write(fig, path)


def burst_curves(study: Study, path: Path) -> Path:
    """Bursty - independent at the loss per link and tick each bursty run measured."""
    fig, axes = _grid(1, len(SIZES))
    for c, n in enumerate(SIZES):
        ax = axes[0][c]
        for k, strategy in enumerate(study.strategies("study-burst", moving=True)):
            for burst in BURSTS:
                curve = F.burst_curve(study, strategy, n, burst)
                if curve:
                    _band(ax, [m for _, m, _ in curve], [(e.mean, e.half95) for _, _, e in curve],
                          strategy_colour(strategy, k), f"{name(strategy)} bursts of {burst}", LINE_STYLES[burst])
        ax.axhline(0.0, color="black", lw=0.8)
        for bound in (-MARGIN, MARGIN):
            ax.axhline(bound, color="grey", lw=0.6, ls=":")
        _label(ax, f"n = m = {n}: bursty - independent at the same loss (dotted: +-{MARGIN:g} pp)",
               "measured loss per link and tick", "observation difference (pp)")
    fig.tight_layout()
    return _write(fig, path)


SHARE_COLOURS = {"on_time": "tab:green", "late_within_memory": "tab:olive", "too_old": "tab:orange",
                 "lost": "tab:grey"}


def latency_curves(study: Study, path: Path, n: int) -> Path:
    """Observation against latency for every memory setting, per strategy, beside the delivery
    shares of the responses (on time, late within memory, too old, lost) at memory 1."""
    set_name = f"study-latency-n{n}"
    memories = F.memory_settings(study, set_name)
    strategies = study.strategies(set_name, moving=True)
    fig, axes = _grid(1, len(strategies) + 1, width=4.8, height=4.0)
    styles = ("-", "--", "-.", ":")
    for c, strategy in enumerate(strategies):
        ax = axes[0][c]
        for k, m in enumerate(memories):
            values = [study.level(set_name, strategy, point(n, network__latency=L, **m)) for L in LATENCIES]
            _band(ax, range(len(LATENCIES)), values, f"C{k}", F._label(m), styles[k % len(styles)])
        ax.set_xticks(range(len(LATENCIES)), [f"{L:g}" for L in LATENCIES], fontsize=7)  # grid points, evenly
        _label(ax, f"{name(strategy)} {study.gains(set_name, strategy, point(n, network__latency=0.0))}",
               "latency L (s), + 0.1 s x Exp(1) (L = 0: none)", "average observation (%)")
    ax = axes[0][-1]
    shown = next((m for m in memories if m["memory"] == 1), memories[0] if memories else None)
    if shown is not None and strategies:
        shares = [study.shares(set_name, strategies[0], point(n, network__latency=L, **shown)) for L in LATENCIES]
        bottom = np.zeros(len(LATENCIES))
        xs = np.arange(len(LATENCIES))
        for key, colour in SHARE_COLOURS.items():
            heights = np.nan_to_num(np.array([100 * s[key] for s in shares]))
            ax.bar(xs, heights, 0.8, bottom=bottom, color=colour, label=key.replace("_", " "))
            bottom += heights
        ax.set_xticks(xs, [f"{L:g}" for L in LATENCIES], fontsize=7)
        _label(ax, f"responses asked for, {name(strategies[0])} {F._label(shown)}", "latency L (s)", "share (%)")
    fig.suptitle(f"n = m = {n}: latency x memory (+x extrapolation, +f forget unanswered)", fontsize=10)
    fig.tight_layout()
    return _write(fig, path)


def radio_bars(study: Study, path: Path) -> Path:
    """Disc against soft-edged radios at the same memory, per strategy, with 95% CIs."""
    fig, axes = _grid(1, len(SIZES), width=6.5)
    strategies = study.strategies("study-radio")
    for c, n in enumerate(SIZES):
        ax = axes[0][c]
        width = 0.8 / max(1, len(strategies))
        for k, strategy in enumerate(strategies):
            levels = [study.level("study-radio", strategy, F.radio_point(n, *v[:3])) for v in F.RADIO_VARIANTS]
            xs = np.arange(len(F.RADIO_VARIANTS)) + (k - (len(strategies) - 1) / 2) * width
            ax.bar(xs, [m for m, _ in levels], width, yerr=[0 if math.isnan(h) else h for _, h in levels],
                   color=strategy_colour(strategy, k), label=name(strategy), capsize=2)
        ax.set_xticks(range(len(F.RADIO_VARIANTS)), [v[3] for v in F.RADIO_VARIANTS], fontsize=8)
        ax.set_ylabel("average observation (%)")
        ax.set_title(f"n = m = {n}, each strategy at its tuned gains", fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _write(fig, path)


def density_bias(study: Study, path: Path) -> Path:
    """What loss does to LDRT's inputs: neighbours used vs in range, c_R and c_T vs their
    perfect-network values at the same state (LDRT at its tuned gains, n = 6 and 12)."""
    fig, axes = _grid(1, 3, width=4.6)
    panels = (("known", "in_range", "neighbours per robot"), ("c_robot", "c_robot_perfect", "c_R (eq. 6)"),
              ("c_target", "c_target_perfect", "c_T (eq. 7), robots sensing a target"))
    for c, (used, perfect, label) in enumerate(panels):
        ax = axes[0][c]
        for n, colour in zip(SIZES, ("tab:purple", "tab:orange"), strict=True):
            at = [point(n, network__loss=p) for p in LOSSES]
            _band(ax, LOSSES, [study.estimate("study-loss", "ldrt", a, used) for a in at], colour,
                  f"n = {n}: used", "-")
            _band(ax, LOSSES, [study.estimate("study-loss", "ldrt", a, perfect) for a in at], colour,
                  f"n = {n}: perfect network, same state", "--")
        _label(ax, f"LDRT {label}, tuned gains", "message loss probability p", "")
    fig.tight_layout()
    return _write(fig, path)


def write_figures(study: Study, folder: Path) -> dict[str, Path]:
    """Every figure the results allow; name -> file."""
    folder = Path(folder)
    figures: dict[str, Path] = {}
    plan = (("lossmap", "study-lossmap", loss_map, "study_loss_map.png"),
            ("lossbest", "study-lossbest", lossbest_curves, "study_best_against_best.png"),
            ("loss", "study-loss", loss_curves, "study_loss.png"),
            ("burst", "study-burst", burst_curves, "study_burst.png"),
            ("radio", "study-radio", radio_bars, "study_radio.png"),
            ("density", "study-loss", density_bias, "study_density.png"))
    for name, needs, draw, file in plan:
        if needs in study.sets:
            figures[name] = draw(study, folder / file)
    for n in SIZES:
        if f"study-latency-n{n}" in study.sets:
            figures[f"latency{n}"] = latency_curves(study, folder / f"study_latency_memory_n{n}.png", n)
    if wall_runs(study):
        figures["wall"] = wall_figure(study, folder / "study_wall.png")
    return figures
