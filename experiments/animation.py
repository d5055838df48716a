"""Animations of one trial, drawn like the paper's Figs. 2-4: GIF (Pillow) or MP4 (ffmpeg).

A frame shows the state at the start of one tick: robots (red) with their sensing discs, a
robot that senses a target filled ("tracking"), one that senses none hollow ("searching"),
a failed robot as a black cross; targets (blue squares) with a short trail; the links that
delivered at that tick (robot i heard robot j: gray line), and the pairs in range whose
request or response was lost or late (red dotted line); the tick, the simulated time and
the running observation. Links come from :func:`world.links.replay_links` (the network
model replayed on the recorded trajectory) unless the caller passes what a run recorded.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.animation import FFMpegWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle
from PIL import Image

from experiments.titles import network_settings
from metrics.observation import observed_fraction

FORMATS = {".gif": "GIF through Pillow", ".mp4": "MP4 through ffmpeg (must be on PATH)"}
TRAIL_TICKS = 10  # how many past target positions a trail shows
DEFAULT_FPS = 10
FIGURE_INCHES = (6.0, 6.6)  # with DPI: frames of 600 x 660 px, every title line inside
DPI = 100


# The colours a frame uses; the GIF palette holds each blended with white in a few steps
# (antialiased edges), so every frame maps onto one small fixed palette.
_INKS = ("black", "0.45", "gray", "red", "tab:red", "tab:blue", "0.3")


class AnimationError(ValueError):
    """The animation cannot be made as asked (bad path or format, no ffmpeg); one line."""


@dataclass(frozen=True)
class Film:
    """What one trial's animation shows; ``T`` ticks, ``n`` robots, ``m`` targets."""

    robot_positions: np.ndarray  # float[T+1, n, 2], the state at each tick's start (and the end)
    target_positions: np.ndarray  # float[T+1, m, 2]
    heard: np.ndarray  # bool[T, n, n]: robot i learned robot j's position at tick t
    in_range: np.ndarray  # bool[T, n, n]: robot j was within cr of robot i at tick t
    failed_at: np.ndarray  # int[n]: first tick at which the robot was failed (T + 1: never)
    sensing_radius: float
    arena_size: float
    dt: float
    title: str = ""

    @property
    def ticks(self) -> int:
        """Number of ticks the film covers."""
        return self.heard.shape[0]


def check_path(path: Path) -> str:
    """The format of ``path`` by its suffix; AnimationError (one line) if it cannot be written."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise AnimationError(f"--animate {path}: the file must end in "
                             f"{' or '.join(FORMATS)} ({'; '.join(f'{k}: {v}' for k, v in FORMATS.items())})")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise AnimationError(f"--animate {path}: MP4 needs ffmpeg on PATH (not found); use a .gif path")
    return suffix


def running_observation(film: Film) -> np.ndarray:
    """Percent, after each tick: the mean of eq. 1 over the states after ticks 0..t, counting
    only robots not failed by then (as the broker does)."""
    values = np.empty(film.ticks)
    for t in range(film.ticks):
        alive = film.failed_at > t
        robots = np.ascontiguousarray(film.robot_positions[t + 1][alive])
        values[t] = observed_fraction(robots, np.ascontiguousarray(film.target_positions[t + 1]),
                                      film.sensing_radius) if robots.shape[0] else 0.0
    return 100.0 * np.cumsum(values) / np.arange(1, film.ticks + 1)


class _GifFrames:
    """Frames kept as palette images, written as one looping GIF (a few hundred KiB for a
    hundred frames, where Pillow's RGBA frames would take megabytes)."""

    def __init__(self) -> None:
        shades = [tuple(round(255 * (w + (1 - w) * c)) for c in to_rgb(ink))
                  for ink in _INKS for w in (0.0, 0.25, 0.5, 0.75)]
        colours = [(255, 255, 255), *dict.fromkeys(shades)]
        self._palette = Image.new("P", (1, 1))
        self._palette.putpalette([v for rgb in colours for v in rgb] + [255] * 3 * (256 - len(colours)))
        self.frames: list[Image.Image] = []

    def grab(self, fig: Figure) -> None:
        fig.canvas.draw()
        width, height = fig.canvas.get_width_height()
        rgb = Image.frombuffer("RGBA", (width, height), fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        self.frames.append(rgb.convert("RGB").quantize(palette=self._palette, dither=Image.Dither.NONE))

    def save(self, path: Path, fps: int, comment: str) -> None:
        self.frames[0].save(path, save_all=True, append_images=self.frames[1:],
                            duration=round(1000 / fps), loop=0, optimize=True, comment=comment)


def _link_segments(pos: np.ndarray, mask: np.ndarray) -> np.ndarray:
    i, j = np.nonzero(mask)
    return np.stack([pos[i], pos[j]], axis=1) if i.size else np.zeros((0, 2, 2))


def render(film: Film, path: Path, *, ticks: int | None = None, fps: int = DEFAULT_FPS,
           dpi: int = DPI, comment: str = "") -> Path:
    """Write the first ``ticks`` ticks (all by default) of ``film`` to ``path`` (.gif or .mp4);
    a GIF carries ``comment`` (see :func:`gif_comment`). At the default ``dpi`` a frame is
    FIGURE_INCHES x DPI: 600 x 660 px."""
    path = Path(path)
    suffix = check_path(path)
    count = film.ticks if ticks is None else max(1, min(int(ticks), film.ticks))
    fig, draw = _stage(film)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        fig.set_dpi(dpi)
        gif = _GifFrames()
        for t in range(count):
            draw(t)
            gif.grab(fig)
        gif.save(path, fps, comment)
        return path
    writer = FFMpegWriter(fps=fps)
    with writer.saving(fig, str(path), dpi):
        for t in range(count):
            draw(t)
            writer.grab_frame()
    return path


def _stage(film: Film):
    """The figure and a function drawing tick ``t`` on it."""
    observation = running_observation(film)
    size = film.arena_size
    n = film.robot_positions.shape[1]
    fig = Figure(figsize=FIGURE_INCHES)
    FigureCanvasAgg(fig)
    title_lines = film.title.splitlines() or [""]
    line = 0.03  # of the figure's height per line of 8 pt text, with spacing
    caption_y = 0.985 - line * (len(title_lines) + 0.5)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.04, top=caption_y - 0.6 * line)
    ax = fig.add_subplot()
    ax.set_xlim(-0.02 * size, 1.02 * size)
    ax.set_ylim(-0.02 * size, 1.02 * size)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.add_patch(Rectangle((0, 0), size, size, fill=False, edgecolor="black", lw=1))
    discs = [ax.add_patch(Circle((0, 0), film.sensing_radius, fill=False, edgecolor="gray", lw=0.7))
             for _ in range(n)]
    heard_lines = ax.add_collection(LineCollection([], colors="0.45", linewidths=0.9, zorder=2))
    lost_lines = ax.add_collection(LineCollection([], colors="tab:red", linewidths=0.9,
                                                  linestyles=":", zorder=2))
    trails = [ax.plot([], [], color="tab:blue", lw=0.8, alpha=0.5)[0]
              for _ in range(film.target_positions.shape[1])]
    targets = ax.scatter([], [], s=22, color="tab:blue", marker="s", zorder=4)
    tracking = ax.scatter([], [], s=28, color="red", marker="o", zorder=5)
    searching = ax.scatter([], [], s=28, facecolors="white", edgecolors="red", marker="o", zorder=5)
    failed = ax.scatter([], [], s=36, color="black", marker="x", zorder=5)
    for k, text in enumerate(title_lines):
        fig.text(0.5, 0.985 - line * (k + 0.5), text, ha="center", va="center", fontsize=8)
    caption = fig.text(0.5, caption_y, "", ha="center", va="center", fontsize=8)
    fig.text(0.5, 0.012, "filled: tracking   hollow: searching   x: failed   "
             "gray line: heard   red dots: lost or late", ha="center", va="bottom", fontsize=7,
             color="0.3")
    r2 = film.sensing_radius ** 2

    def draw(t: int) -> None:
        pos = film.robot_positions[t]
        tpos = film.target_positions[t]
        down = film.failed_at <= t
        d2 = ((pos[:, None, :] - tpos[None, :, :]) ** 2).sum(axis=-1)
        sees = (d2 <= r2).any(axis=1) & ~down
        for i, disc in enumerate(discs):
            disc.center = (pos[i, 0], pos[i, 1])
            disc.set_visible(not down[i])
        live = ~down[:, None] & ~down[None, :]
        heard_lines.set_segments(_link_segments(pos, film.heard[t] & live))
        lost_lines.set_segments(_link_segments(pos, film.in_range[t] & ~film.heard[t] & live))
        first = max(0, t - TRAIL_TICKS)
        for k, trail in enumerate(trails):
            trail.set_data(film.target_positions[first:t + 1, k, 0], film.target_positions[first:t + 1, k, 1])
        targets.set_offsets(tpos)
        tracking.set_offsets(pos[sees].reshape(-1, 2))
        searching.set_offsets(pos[~sees & ~down].reshape(-1, 2))
        failed.set_offsets(pos[down].reshape(-1, 2))
        caption.set_text(f"tick {t}   t = {t * film.dt:g} s   observation so far {observation[t]:.1f} %")

    return fig, draw


def film_of_run(s, trial: int, robot_positions: np.ndarray, target_positions: np.ndarray, *,
                failures: list[dict] | tuple = (), title: str = "") -> Film:
    """The Film of one recorded trial of scenario ``s``: links replayed with the network model
    (world.links), robots failed from the tick of their first failure in ``failures`` (the
    broker's records: dicts with robot, trial, tick, reason)."""
    from world.links import replay_links

    heard, in_range = replay_links(s, trial, robot_positions)
    ticks = heard.shape[0]
    failed_at = np.full(s.robots, ticks + 1, dtype=np.int64)
    for event in failures:
        if event.get("trial") == trial and event.get("reason") != "resumed":
            robot = int(event["robot"])
            failed_at[robot] = min(failed_at[robot], int(event["tick"]))
    return Film(np.asarray(robot_positions, dtype=float), np.asarray(target_positions, dtype=float),
                heard, in_range, failed_at, float(s.sensing_radius), float(s.arena_size), float(s.dt),
                title)


def animation_title(s, engine: str) -> str:
    """Two lines naming what the film shows: the mission, then its network."""
    return (f"{s.strategy.upper()} ({engine}): {s.robots} robots, {s.targets} targets, "
            f"sr {s.sensing_radius:g} m, seed {s.seed}, trial 0\n{network_settings(s)}")


def gif_comment(path: Path) -> str:
    """The comment a GIF at ``path`` carries ("" if there is none, or no readable GIF)."""
    try:
        with Image.open(path) as gif:
            comment = gif.info.get("comment", b"")
    except (OSError, ValueError):
        return ""
    return comment.decode(errors="replace") if isinstance(comment, bytes) else str(comment)
