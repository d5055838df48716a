"""Figures in the style of the paper: mission snapshots (Figs. 2-4) and metric curves (Figs. 5-9).

Figures are built on `matplotlib.figure.Figure` directly, never through pyplot, so no GUI
backend is ever touched and no global figure state leaks between calls. The file's suffix
picks the format: PNG (Agg), or vector PDF and SVG.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

# One colour per strategy across every figure, so LDRT/APF/SN read the same everywhere.
STRATEGY_COLOURS = {"ldrt": "tab:red", "apf": "tab:blue", "sn": "tab:green", "acmommt": "tab:purple",
                    "local": "tab:orange", "random": "tab:gray"}
STRATEGY_LABELS = {"acmommt": "A-CMOMMT"}  # as its author writes it; the others upper-cased


def strategy_label(strategy: str) -> str:
    """A strategy's name in figures and tables: its code upper-cased unless named otherwise."""
    return STRATEGY_LABELS.get(strategy, strategy.upper())


_FALLBACK_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
DPI = 100


def _trajectory(name: str, value) -> np.ndarray:
    """Return `value` as float[steps+1, k, 2], or raise ValueError naming `name`."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 3 or arr.shape[2] != 2 or arr.shape[0] < 1:
        raise ValueError(
            f"{name} must have shape (steps+1, count, 2), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    return arr


FORMATS = ("png", "pdf", "svg")


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    if fmt not in FORMATS:
        raise ValueError(f"a figure file must end in {', '.join('.' + f for f in FORMATS)}, got {path.name}")
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, format=fmt, dpi=DPI)
    return path


def strategy_colour(strategy: str, index: int = 0) -> str:
    """The colour used for `strategy` in every figure."""
    return STRATEGY_COLOURS.get(strategy.lower(), _FALLBACK_COLOURS[index % len(_FALLBACK_COLOURS)])


def plot_snapshot(
    path,
    robot_positions,
    target_positions,
    sensing_radius: float,
    arena_size: float,
    title: str = "",
    upto: int | None = None,
) -> Path:
    """Draw one mission like the paper's Figs. 2-4 and write it at `path` (.png, .pdf or .svg).

    robot_positions: float[steps+1, n, 2]; target_positions: float[steps+1, m, 2] (same
    steps). `upto` is the number of steps drawn (50 for "after 50 s" with dt = 1); None
    draws the whole mission. Initial robots are red hollow circles, initial targets blue
    hollow squares, traces gray (robots solid, targets dashed), final robots red solid
    circles with a gray sensing circle, final targets blue solid squares, labelled R0.. and
    T0... Returns the path written.
    """
    return _save(snapshot_figure(robot_positions, target_positions, sensing_radius, arena_size,
                                 title=title, upto=upto), path)


def snapshot_figure(robot_positions, target_positions, sensing_radius: float, arena_size: float,
                    title: str = "", upto: int | None = None) -> Figure:
    """The Figure of :func:`plot_snapshot`: the title (one or two lines) and every label
    inside the figure, whatever the positions."""
    robots = _trajectory("robot_positions", robot_positions)
    targets = _trajectory("target_positions", target_positions)
    if robots.shape[0] != targets.shape[0]:
        raise ValueError(
            "robot_positions and target_positions must cover the same steps, got "
            f"{robots.shape[0]} and {targets.shape[0]} rows"
        )
    if not (np.isfinite(sensing_radius) and sensing_radius > 0):
        raise ValueError(f"sensing_radius must be a positive number, got {sensing_radius!r}")
    if not (np.isfinite(arena_size) and arena_size > 0):
        raise ValueError(f"arena_size must be a positive number, got {arena_size!r}")
    steps = robots.shape[0] - 1
    if upto is None:
        upto = steps
    if isinstance(upto, bool) or not isinstance(upto, (int, np.integer)) or not 0 <= upto <= steps:
        raise ValueError(f"upto must be an integer in [0, {steps}], got {upto!r}")
    robots = robots[: upto + 1]
    targets = targets[: upto + 1]

    fig = Figure(figsize=(6.0, 6.4))
    fig.subplots_adjust(left=0.11, right=0.96, bottom=0.08, top=0.92 - 0.035 * title.count("\n"))
    ax = fig.add_subplot()
    ax.add_patch(Rectangle((0, 0), arena_size, arena_size, fill=False, edgecolor="black", lw=1))
    for i in range(robots.shape[1]):
        ax.plot(robots[:, i, 0], robots[:, i, 1], color="gray", lw=0.8, ls="-")
    for j in range(targets.shape[1]):
        ax.plot(targets[:, j, 0], targets[:, j, 1], color="gray", lw=0.8, ls="--")
    ax.scatter(robots[0, :, 0], robots[0, :, 1], s=30, facecolors="none",
               edgecolors="red", marker="o", label="robot start", zorder=3)
    ax.scatter(targets[0, :, 0], targets[0, :, 1], s=30, facecolors="none",
               edgecolors="blue", marker="s", label="target start", zorder=3)
    ax.scatter(robots[-1, :, 0], robots[-1, :, 1], s=30, color="red", marker="o",
               label="robot", zorder=4)
    ax.scatter(targets[-1, :, 0], targets[-1, :, 1], s=30, color="blue", marker="s",
               label="target", zorder=4)
    for i, (x, y) in enumerate(robots[-1]):
        ax.add_patch(Circle((x, y), sensing_radius, fill=False, edgecolor="gray", lw=0.8))
        _label(ax, f"R{i}", x, y, arena_size, "red", above=True)
    for j, (x, y) in enumerate(targets[-1]):
        _label(ax, f"T{j}", x, y, arena_size, "blue", above=False)
    ax.set_xlim(0, arena_size)
    ax.set_ylim(0, arena_size)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        longest = max(len(line) for line in title.splitlines())
        ax.set_title(title, fontsize=9 if longest > 66 else 10 if "\n" in title or longest > 60 else 12)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return fig


def _label(ax, text: str, x: float, y: float, arena_size: float, colour: str, above: bool) -> None:
    """A name beside its marker, turned inwards near the arena's edges so it is never cut off."""
    near_right = x > 0.9 * arena_size
    high = y > 0.92 * arena_size
    low = y < 0.08 * arena_size
    dy = (-1 if high else 1) if above else (1 if low else -1)
    ax.annotate(text, (x, y), xytext=(-4 if near_right else 4, 4 * dy), textcoords="offset points",
                ha="right" if near_right else "left", va="bottom" if dy > 0 else "top",
                fontsize=8, color=colour, annotation_clip=True)


def plot_curves(
    path,
    x,
    series: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    xlabel: str,
    ylabel: str,
    title: str,
    paper: Mapping[str, Sequence[tuple[float, float]]] | None = None,
) -> Path:
    """Draw one line per strategy with its 95% CI band, like the paper's Figs. 5-9.

    x: float[k]. series: {strategy: (mean[k], ci_half_width[k])}. paper: optional
    {strategy: [(x, y), ...]}, numbers stated in the paper's text, drawn as markers labelled
    "<STRATEGY> paper (text)" (key "all", a statement about every strategy: "paper (text)").
    Non-numeric x (e.g. "10/20") is drawn at positions 0..k-1 with the values as tick labels.
    Returns the path written.
    """
    x_values = list(x) if not isinstance(x, np.ndarray) else list(x.tolist())
    if len(x_values) == 0:
        raise ValueError("x must hold at least one value")
    try:
        xs = np.asarray(x_values, dtype=float)
        tick_labels = None
    except (TypeError, ValueError):
        xs = np.arange(len(x_values), dtype=float)
        tick_labels = [str(v) for v in x_values]
    if xs.ndim != 1:
        raise ValueError(f"x must be one-dimensional, got shape {xs.shape}")
    if not series:
        raise ValueError("series must hold at least one strategy")

    fig = Figure(figsize=(6.4, 4.4))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.11, top=0.92)
    ax = fig.add_subplot()
    for index, (strategy, pair) in enumerate(series.items()):
        if not isinstance(pair, (tuple, list)) or len(pair) != 2:
            raise ValueError(f"series[{strategy!r}] must be (mean, ci_half_width)")
        mean = np.asarray(pair[0], dtype=float)
        half = np.asarray(pair[1], dtype=float)
        if mean.shape != xs.shape or half.shape != xs.shape:
            raise ValueError(
                f"series[{strategy!r}] mean and ci_half_width must have shape {xs.shape} "
                f"like x, got {mean.shape} and {half.shape}"
            )
        if np.any(half < 0):
            raise ValueError(f"series[{strategy!r}] ci_half_width must be >= 0")
        colour = strategy_colour(strategy, index)
        ax.plot(xs, mean, color=colour, marker="o", ms=3, lw=1.5, label=strategy_label(strategy))
        ax.fill_between(xs, mean - half, mean + half, color=colour, alpha=0.2, lw=0)
    for index, (strategy, points) in enumerate((paper or {}).items()):
        pts = np.asarray(points, dtype=float)
        if pts.size == 0:
            continue
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"paper[{strategy!r}] must be a list of (x, y) points")
        if tick_labels is not None:
            raise ValueError("paper points need numeric x; give x as numbers")
        colour = strategy_colour(strategy, index)
        ax.scatter(pts[:, 0], pts[:, 1], marker="*", s=110, color=colour,
                   edgecolors="black", linewidths=0.6, zorder=5,
                   label="paper (text)" if strategy == "all" else f"{strategy.upper()} paper (text)")
    if tick_labels is not None:
        ax.set_xticks(xs, tick_labels)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


# Differences in every map: positive (the first strategy, e.g. LDRT, ahead) blue, negative red,
# limits symmetric about 0; the network study's maps use the same.
DIFFERENCE_CMAP = "RdBu"
DARK_LUMINANCE = 0.45  # a cell darker than this gets a white label, a lighter one black


def relative_luminance(rgba) -> float:
    """WCAG relative luminance (0 black, 1 white) of an sRGB(A) colour with channels in 0-1."""
    def linear(c: float) -> float:
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    r, g, b = (linear(float(c)) for c in rgba[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def label_colour(rgba) -> str:
    """The colour a number printed on a cell of colour ``rgba`` is readable in: black on light
    cells (yellow), white on dark ones (dark blue)."""
    return "white" if relative_luminance(rgba) < DARK_LUMINANCE else "black"


def _log_ticks(values: Sequence[float]) -> list[str]:
    return [f"{v:g}" for v in values]


def plot_gain_maps(
    path,
    alphas: Sequence[float],
    betas: Sequence[float],
    panels: Sequence[Mapping],
    boundary: np.ndarray | None = None,
    markers: Mapping[str, tuple[float, float, str]] | None = None,
    title: str = "",
) -> Path:
    """Heat maps over a grid of gains (rows alpha, columns beta), one panel per entry.

    panels: [{"title": str, "values": float[len(alphas), len(betas)], "kind": "level" |
    "difference", "significant": bool[...] (differences only; cells whose 95% CI includes 0
    are dotted)}]. Level panels share one colour scale; differences use a diverging scale
    symmetric about 0 (DIFFERENCE_CMAP: blue, the first strategy ahead; red, behind). Each
    cell's value is printed in black or white by the cell's luminance (:func:`label_colour`).
    boundary: values whose 0 contour (the sign boundary) is drawn as a black line on every
    panel. markers: {label: (alpha, beta, style)} with matplotlib marker styles, drawn small
    in the upper-left corner of the cell holding those values, clear of its number. The gain
    values sit at equal spacing (the grid is logarithmic). Returns the path written.
    """
    alphas = [float(a) for a in alphas]
    betas = [float(b) for b in betas]
    shape = (len(alphas), len(betas))
    if not panels:
        raise ValueError("panels must hold at least one map")
    for panel in panels:
        if np.shape(panel["values"]) != shape:
            raise ValueError(f"panel {panel['title']!r} must have shape {shape} (alpha x beta), "
                             f"got {np.shape(panel['values'])}")
    levels = [np.asarray(p["values"], dtype=float) for p in panels if p["kind"] == "level"]
    low = min(np.nanmin(v) for v in levels) if levels else 0.0
    high = max(np.nanmax(v) for v in levels) if levels else 1.0
    fig = Figure(figsize=(4.7 * len(panels), 4.8))
    fig.subplots_adjust(left=0.06, right=0.95, bottom=0.17, top=0.86, wspace=0.35)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, panel in zip(axes, panels, strict=True):
        values = np.asarray(panel["values"], dtype=float)
        if panel["kind"] == "level":
            image = ax.imshow(values, origin="lower", cmap="viridis", vmin=low, vmax=high,
                              aspect="auto")
        else:
            span = float(np.nanmax(np.abs(values))) or 1.0
            image = ax.imshow(values, origin="lower", cmap=DIFFERENCE_CMAP, vmin=-span, vmax=span,
                              aspect="auto")
            significant = panel.get("significant")
            if significant is not None:
                rows, cols = np.nonzero(~np.asarray(significant, dtype=bool))
                ax.scatter(cols + 0.32, rows + 0.3, marker=".", s=16, color="black", zorder=3,
                           label="95% CI includes 0")
        for (i, j), v in np.ndenumerate(values):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.0f}" if panel["kind"] == "level" else f"{v:+.0f}",
                        ha="center", va="center", fontsize=7,
                        color=label_colour(image.cmap(image.norm(v))), zorder=2)
        if boundary is not None and np.nanmin(boundary) < 0 < np.nanmax(boundary):
            ax.contour(np.arange(len(betas)), np.arange(len(alphas)), boundary, levels=[0.0],
                       colors="black", linewidths=1.4, zorder=4)
        for a, b, style in (markers or {}).values():
            if a in alphas and b in betas:
                i, j = alphas.index(a), betas.index(b)
                edge = label_colour(image.cmap(image.norm(values[i, j]))) if np.isfinite(values[i, j]) else "black"
                ax.scatter([j - 0.3], [i + 0.28], marker=style, s=26, facecolors="none",
                           edgecolors=edge, linewidths=1.0, zorder=5)
        ax.set_xticks(range(len(betas)), _log_ticks(betas), fontsize=7)
        ax.set_yticks(range(len(alphas)), _log_ticks(alphas), fontsize=7)
        ax.set_xlabel("beta (repulsion, eq. 8)")
        ax.set_ylabel("alpha (attraction, eq. 9)")
        ax.set_title(panel["title"], fontsize=9)
        fig.colorbar(image, ax=ax, fraction=0.046, pad=0.03)
    handles, labels = axes[-1].get_legend_handles_labels()
    for label, (a, b, style) in (markers or {}).items():  # in black, whatever cell they sit on
        if a in alphas and b in betas:
            handles.append(Line2D([], [], marker=style, linestyle="none", markersize=7,
                                  markerfacecolor="none", markeredgecolor="black"))
            labels.append(label)
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=len(handles), fontsize=7,
                   frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)
