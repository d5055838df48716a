"""Animations: real GIF files with one frame per tick, and one-line errors for what cannot be made."""

import numpy as np
import pytest
from PIL import Image

from experiments import animation
from experiments.animation import AnimationError, Film, check_path, film_of_run, render, running_observation
from world.config import NetworkModel, Scenario
from world.engine import run_ideal


def test_a_gif_has_one_frame_per_tick_and_stays_small(tmp_path):
    s = Scenario(robots=6, targets=6, duration=60, seed=1, network=NetworkModel(loss=0.3))
    run = run_ideal(s, record=True)
    film = film_of_run(s, 0, run.robot_positions[0], run.target_positions[0], title="test")
    path = render(film, tmp_path / "a.gif", ticks=40)
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == 40
        assert gif.info["duration"] == 100 and gif.info.get("loop") == 0
    assert path.stat().st_size < 640 * 1024  # ~430 KiB for 40 frames of 600 x 660 px: README-sized


def test_the_running_observation_is_the_engines_on_a_whole_film():
    s = Scenario(robots=4, targets=5, duration=80, seed=2)
    run = run_ideal(s, record=True)
    film = film_of_run(s, 0, run.robot_positions[0], run.target_positions[0])
    assert running_observation(film)[-1] == pytest.approx(run.observation[0], abs=1e-9)


def test_failed_robots_leave_the_observation_from_their_failure_on():
    s = Scenario(robots=3, targets=3, duration=30, seed=4)
    run = run_ideal(s, record=True)
    alive = film_of_run(s, 0, run.robot_positions[0], run.target_positions[0])
    dead = film_of_run(s, 0, run.robot_positions[0], run.target_positions[0],
                       failures=[{"robot": r, "trial": 0, "tick": 0, "reason": "left"} for r in range(3)])
    assert list(dead.failed_at) == [0, 0, 0] and list(alive.failed_at) == [31, 31, 31]
    assert (running_observation(dead) == 0).all() and running_observation(alive)[-1] > 0


@pytest.mark.parametrize("name, fragment", [
    ("run.avi", "must end in .gif or .mp4"),
    ("run", "must end in .gif or .mp4"),
])
def test_unknown_formats_are_refused(tmp_path, name, fragment):
    with pytest.raises(AnimationError, match=fragment):
        check_path(tmp_path / name)


def test_mp4_without_ffmpeg_is_refused_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(animation.shutil, "which", lambda _name: None)
    with pytest.raises(AnimationError, match="MP4 needs ffmpeg on PATH"):
        check_path(tmp_path / "run.mp4")


def test_a_film_of_zero_robots_alive_still_renders(tmp_path):
    track = np.zeros((3, 2, 2))
    film = Film(track, np.full((3, 1, 2), 50.0), np.zeros((2, 2, 2), bool), np.zeros((2, 2, 2), bool),
                np.zeros(2, dtype=np.int64), 15.0, 100.0, 1.0)
    with Image.open(render(film, tmp_path / "dead.gif")) as gif:
        assert gif.n_frames == 2


SWEEP = """
name = "anim"
strategies = ["ldrt", "sn"]
trials = 1
seed = 4

[base]
robots = 3
targets = 2
duration = 12.0

[[plot]]
kind = "animation"
file = "anim_{strategy}.gif"
title = "{strategy}"
upto = UPTO
"""


def test_reproduce_draws_one_animation_per_strategy_and_redraws_only_what_changed(tmp_path):
    from cli.reproduce import main

    def run(upto: int) -> dict[str, float]:
        sweep = tmp_path / "anim.toml"
        sweep.write_text(SWEEP.replace("UPTO", str(upto)))
        assert main([str(sweep), "--out", str(tmp_path / "out"), "--figures", str(tmp_path / "fig"),
                     "--report", str(tmp_path / "R.md"), "--jobs", "1", "--no-progress"]) == 0
        return {p.name: p.stat().st_mtime_ns for p in (tmp_path / "fig").glob("*.gif")}

    first = run(8)
    assert sorted(first) == ["anim_ldrt.gif", "anim_sn.gif"]
    with Image.open(tmp_path / "fig" / "anim_sn.gif") as gif:
        assert gif.n_frames == 8
    assert run(8) == first  # nothing changed: not redrawn
    changed = run(10)
    assert all(changed[name] != first[name] for name in first)
    with Image.open(tmp_path / "fig" / "anim_ldrt.gif") as gif:
        assert gif.n_frames == 10


def test_a_frame_is_at_least_600_px_with_every_title_line_inside(tmp_path):
    from experiments.animation import _stage

    s = Scenario(robots=4, targets=4, duration=5, seed=3, network=NetworkModel(loss=0.2, latency=0.1))
    run = run_ideal(s, record=True)
    title = animation.animation_title(s, "ideal")
    film = film_of_run(s, 0, run.robot_positions[0], run.target_positions[0], title=title)
    with Image.open(render(film, tmp_path / "f.gif")) as gif:
        assert min(gif.size) >= 600, gif.size
    fig, draw = _stage(film)
    fig.set_dpi(animation.DPI)
    draw(4)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    texts = [t for t in fig.texts if t.get_text()]
    assert {t.get_text() for t in texts} >= set(title.splitlines())
    axes = fig.axes[0].get_window_extent(renderer)
    for t in texts:
        box = t.get_window_extent(renderer)
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height, t.get_text()
        if box.y0 > axes.y0:  # the title and caption lines sit above the arena, not over it
            assert box.y0 >= axes.y1 - 1, t.get_text()
