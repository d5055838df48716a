"""The study's figures, drawn from its results (matplotlib Figure API, no pyplot)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from experiments.plots import strategy_colour, strategy_label
from experiments.study.results import BURSTS, Study, burst_point, point
from experiments.study.sets import GAIN_LABELS, LATENCIES, LOSSES, MEMORIES, SIZES, memory_label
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


def loss_curves(study: Study, path: Path) -> Path:
    """Observation against independent loss, per strategy, with 95% CI bands."""
    fig, axes = _grid(2, 2)
    for r, n in enumerate(SIZES):
        for c, gains in enumerate(("default", "tuned")):
            ax = axes[r][c]
            for k, strategy in enumerate(study.strategies("study-loss")):
                values = [study.level("study-loss", strategy, point(n, gains, network__loss=p)) for p in LOSSES]
                _band(ax, LOSSES, values, strategy_colour(strategy, k), name(strategy))
            _label(ax, f"n = m = {n}, {GAIN_LABELS[gains]}", "message loss probability p", "average observation (%)")
    fig.tight_layout()
    return _write(fig, path)


def loss_difference(study: Study, path: Path) -> Path:
    """LDRT - APF, paired per trial, against loss."""
    fig, axes = _grid(1, 2)
    for c, gains in enumerate(("default", "tuned")):
        ax = axes[0][c]
        for n, colour in zip(SIZES, ("tab:purple", "tab:orange"), strict=True):
            values = [study.difference(("study-loss", "ldrt", point(n, gains, network__loss=p)),
                                       ("study-loss", "apf", point(n, gains, network__loss=p))) for p in LOSSES]
            _band(ax, LOSSES, values, colour, f"n = m = {n}")
        ax.axhline(0.0, color="black", lw=0.8)
        _label(ax, f"LDRT - APF (paired), {GAIN_LABELS[gains]}", "message loss probability p",
               "observation difference (pp)")
    fig.tight_layout()
    return _write(fig, path)


def burst_curves(study: Study, path: Path) -> Path:
    """Bursty (Gilbert-Elliott) against independent loss at equal mean loss."""
    fig, axes = _grid(2, 2)
    for r, n in enumerate(SIZES):
        for c, gains in enumerate(("default", "tuned")):
            ax = axes[r][c]
            for k, strategy in enumerate(study.strategies("study-burst")):
                colour = strategy_colour(strategy, k)
                values = [study.level("study-loss", strategy, point(n, gains, network__loss=p)) for p in LOSSES]
                _band(ax, LOSSES, values, colour, f"{name(strategy)} independent", LINE_STYLES[0])
                for burst in BURSTS:
                    ps = [p for p in LOSSES if 0 < p < 1 and not (burst == 3 and p > 0.75)]
                    values = [study.level("study-burst", strategy, {**point(n, gains), **burst_point(p, burst)})
                              for p in ps]
                    _band(ax, ps, values, colour, f"{name(strategy)} bursts of {burst}", LINE_STYLES[burst])
            ax.set_title(f"n = m = {n}, {GAIN_LABELS[gains]}", fontsize=9)
            ax.set_xlabel("mean message loss")
            ax.set_ylabel("average observation (%)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.tight_layout()
    return _write(fig, path)


def _heat(ax, matrix, rows, cols, title, diverging=False):
    finite = matrix[np.isfinite(matrix)]
    if diverging:
        bound = max(1.0, float(np.abs(finite).max())) if finite.size else 1.0
        image = ax.imshow(matrix, cmap="RdBu", vmin=-bound, vmax=bound, aspect="auto")
    else:
        image = ax.imshow(matrix, cmap="viridis", aspect="auto")
    for i in range(matrix.shape[0]):
        for j in range(matrix.shape[1]):
            if np.isfinite(matrix[i, j]):
                ax.text(j, i, f"{matrix[i, j]:.0f}" if not diverging else f"{matrix[i, j]:+.0f}",
                        ha="center", va="center", fontsize=7,
                        color="black" if diverging else "white")
    ax.set_xticks(range(len(cols)), cols, fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    ax.set_xlabel("memory K (+x: extrapolation)")
    ax.set_ylabel("latency L (s), each message L + U[0, L)")
    ax.set_title(title, fontsize=9)
    ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.04)


def latency_heatmap(study: Study, path: Path, n: int) -> Path:
    """Observation (LDRT, APF) and LDRT - APF over latency x memory, at both gains."""
    set_name = f"study-latency-n{n}"
    memories = [m for m in MEMORIES if study.config(set_name, "ldrt", point(
        n, "tuned", network__latency=0.0, memory=m[0], extrapolate=m[1])) is not None] or list(MEMORIES)
    cols = [memory_label(*m) for m in memories]
    rows = [f"{latency:g}" for latency in LATENCIES]
    strategies = study.strategies(set_name)
    fig, axes = _grid(2, len(strategies) + 1, width=5.0, height=4.0)
    for r, gains in enumerate(("default", "tuned")):
        levels = {s: np.full((len(LATENCIES), len(memories)), np.nan) for s in strategies}
        diff = np.full((len(LATENCIES), len(memories)), np.nan)
        for i, latency in enumerate(LATENCIES):
            for j, (memory, extrapolate) in enumerate(memories):
                at = point(n, gains, network__latency=latency, memory=memory, extrapolate=extrapolate)
                for s in levels:
                    levels[s][i, j] = study.level(set_name, s, at)[0]
                diff[i, j] = study.difference((set_name, "ldrt", at), (set_name, "apf", at))[0]
        for c, s in enumerate(strategies):
            _heat(axes[r][c], levels[s], rows, cols, f"{name(s)} observation (%), {gains} gains")
        _heat(axes[r][-1], diff, rows, cols, f"LDRT - APF (pp, paired), {gains} gains", diverging=True)
    fig.suptitle(f"n = m = {n}: latency x memory (rows: {GAIN_LABELS['default']}; {GAIN_LABELS['tuned']})",
                 fontsize=10)
    fig.tight_layout()
    return _write(fig, path)


RADIO_VARIANTS = (("disc", 3.0, 0, "disc"), ("soft", 1.5, 0, "soft w=1.5"), ("soft", 3.0, 0, "soft w=3"),
                  ("soft", 6.0, 0, "soft w=6"), ("soft", 3.0, 3, "soft w=3, K=3"))


def radio_point(n: int, gains: str, radio: str, width: float, memory: int) -> dict:
    return point(n, gains, network__radio=radio, network__radio_width=width, memory=memory)


def radio_bars(study: Study, path: Path) -> Path:
    """Disc against soft-edged radios, per strategy, with 95% CIs."""
    fig, axes = _grid(2, 2, width=6.0)
    strategies = study.strategies("study-radio")
    for r, n in enumerate(SIZES):
        for c, gains in enumerate(("default", "tuned")):
            ax = axes[r][c]
            width = 0.8 / len(strategies)
            for k, strategy in enumerate(strategies):
                levels = [study.level("study-radio", strategy, radio_point(n, gains, *v[:3])) for v in RADIO_VARIANTS]
                xs = np.arange(len(RADIO_VARIANTS)) + (k - (len(strategies) - 1) / 2) * width
                ax.bar(xs, [m for m, _ in levels], width, yerr=[0 if math.isnan(h) else h for _, h in levels],
                       color=strategy_colour(strategy, k), label=name(strategy), capsize=2)
            ax.set_xticks(range(len(RADIO_VARIANTS)), [v[3] for v in RADIO_VARIANTS], fontsize=8)
            ax.set_ylabel("average observation (%)")
            ax.set_title(f"n = m = {n}, {GAIN_LABELS[gains]}", fontsize=9)
            ax.grid(True, axis="y", alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    return _write(fig, path)


def density_bias(study: Study, path: Path) -> Path:
    """What loss does to LDRT's inputs: neighbours used vs in range, c_R and c_T vs their
    perfect-network values at the same state (LDRT, both gains, n = 6 and 12)."""
    fig, axes = _grid(2, 3, width=4.6)
    panels = (("known", "in_range", "neighbours per robot"), ("c_robot", "c_robot_perfect", "c_R (eq. 6)"),
              ("c_target", "c_target_perfect", "c_T (eq. 7), robots sensing a target"))
    for r, gains in enumerate(("default", "tuned")):
        for c, (used, perfect, label) in enumerate(panels):
            ax = axes[r][c]
            for n, colour in zip(SIZES, ("tab:purple", "tab:orange"), strict=True):
                at = [point(n, gains, network__loss=p) for p in LOSSES]
                _band(ax, LOSSES, [study.estimate("study-loss", "ldrt", a, used) for a in at], colour,
                      f"n = {n}: used", "-")
                _band(ax, LOSSES, [study.estimate("study-loss", "ldrt", a, perfect) for a in at], colour,
                      f"n = {n}: perfect network, same state", "--")
            ax.set_title(f"LDRT {label}, {gains} gains", fontsize=9)
            ax.set_xlabel("message loss probability p")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.tight_layout()
    return _write(fig, path)


def write_figures(study: Study, folder: Path) -> dict[str, Path]:
    """Every figure the results allow; name -> file."""
    folder = Path(folder)
    figures: dict[str, Path] = {}
    plan = (("loss", "study-loss", loss_curves, "study_loss.png"),
            ("difference", "study-loss", loss_difference, "study_ldrt_minus_apf.png"),
            ("burst", "study-burst", burst_curves, "study_burst.png"),
            ("radio", "study-radio", radio_bars, "study_radio.png"),
            ("density", "study-loss", density_bias, "study_density.png"))
    for name, needs, draw, file in plan:
        if needs in study.sets:
            figures[name] = draw(study, folder / file)
    for n in SIZES:
        if f"study-latency-n{n}" in study.sets:
            figures[f"latency{n}"] = latency_heatmap(study, folder / f"study_latency_memory_n{n}.png", n)
    if wall_runs(study):
        figures["wall"] = wall_figure(study, folder / "study_wall.png")
    return figures
