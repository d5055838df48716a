"""Tests for experiments/plots.py: real PNG files of sensible size, clear errors on bad shapes."""

import struct

import numpy as np
import pytest

from experiments.plots import plot_curves, plot_gain_maps, plot_snapshot

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path):
    """(width, height) read from the IHDR chunk; fails the test if the file is not a PNG."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height, len(data)


def random_walk(rng, steps, count, size):
    start = rng.uniform(0, size, (1, count, 2))
    walk = np.cumsum(rng.normal(0, 1.0, (steps, count, 2)), axis=0)
    return np.clip(np.concatenate([start, start + walk]), 0, size)


@pytest.mark.timeout(60)
def test_snapshot_writes_png_of_sensible_size(tmp_path):
    rng = np.random.default_rng(1)
    robots = random_walk(rng, 100, 4, 100.0)
    targets = random_walk(rng, 100, 4, 100.0)
    out = plot_snapshot(tmp_path / "sub" / "snap.png", robots, targets, 15.0, 100.0,
                        title="LDRT after 50 s", upto=50)
    assert out == tmp_path / "sub" / "snap.png"
    width, height, nbytes = png_size(out)
    assert 300 <= width <= 2000 and 300 <= height <= 2000
    assert 5_000 < nbytes < 1_000_000


@pytest.mark.timeout(60)
def test_snapshot_upto_changes_the_picture(tmp_path):
    rng = np.random.default_rng(2)
    robots = random_walk(rng, 60, 3, 100.0)
    targets = random_walk(rng, 60, 2, 100.0)
    a = plot_snapshot(tmp_path / "a.png", robots, targets, 10.0, 100.0, upto=5)
    b = plot_snapshot(tmp_path / "b.png", robots, targets, 10.0, 100.0)
    assert a.read_bytes() != b.read_bytes()


@pytest.mark.parametrize(
    "robots_shape, targets_shape, match",
    [
        ((11, 4), (11, 4, 2), "robot_positions must have shape"),
        ((11, 4, 3), (11, 4, 2), "robot_positions must have shape"),
        ((11, 4, 2), (11, 4), "target_positions must have shape"),
        ((11, 4, 2), (12, 4, 2), "same steps"),
    ],
)
def test_snapshot_bad_shape_raises_clear_value_error(tmp_path, robots_shape, targets_shape, match):
    with pytest.raises(ValueError, match=match):
        plot_snapshot(tmp_path / "x.png", np.zeros(robots_shape), np.zeros(targets_shape),
                      10.0, 100.0)
    assert not (tmp_path / "x.png").exists()


def test_snapshot_bad_upto_and_radius_raise(tmp_path):
    robots = np.zeros((11, 2, 2))
    with pytest.raises(ValueError, match=r"upto must be an integer in \[0, 10\]"):
        plot_snapshot(tmp_path / "x.png", robots, robots, 10.0, 100.0, upto=11)
    with pytest.raises(ValueError, match="sensing_radius"):
        plot_snapshot(tmp_path / "x.png", robots, robots, -1.0, 100.0)


@pytest.mark.timeout(60)
def test_curves_writes_png_with_bands_and_paper_points(tmp_path):
    x = np.arange(2, 13, 2)
    series = {
        "ldrt": (np.linspace(60, 90, 6), np.full(6, 2.0)),
        "apf": (np.linspace(55, 80, 6), np.full(6, 2.5)),
        "sn": (np.linspace(10, 55, 6), np.full(6, 1.0)),
    }
    paper = {"sn": [(2, 11.4), (12, 56.4)]}
    out = plot_curves(tmp_path / "fig5.png", x, series, "robots n", "observation (%)",
                      "Fig. 5", paper=paper)
    width, height, nbytes = png_size(out)
    assert 300 <= width <= 2000 and 200 <= height <= 2000
    assert 5_000 < nbytes < 1_000_000
    without = plot_curves(tmp_path / "fig5b.png", x, series, "robots n", "observation (%)",
                          "Fig. 5")
    assert without.read_bytes() != out.read_bytes()


@pytest.mark.timeout(60)
def test_curves_accepts_categorical_x(tmp_path):
    series = {"ldrt": ([70, 75, 80], [1, 1, 1])}
    out = plot_curves(tmp_path / "cat.png", ["10/20", "15/30", "20/40"], series,
                      "sr/cr", "observation (%)", "Fig. 9")
    assert png_size(out)[2] > 5_000


def test_curves_bad_shape_raises_clear_value_error(tmp_path):
    x = [2, 4, 6]
    with pytest.raises(ValueError, match=r"series\['ldrt'\] mean and ci_half_width must have shape \(3,\)"):
        plot_curves(tmp_path / "x.png", x, {"ldrt": ([1, 2], [0, 0])}, "x", "y", "t")
    with pytest.raises(ValueError, match=r"series\['apf'\] must be \(mean, ci_half_width\)"):
        plot_curves(tmp_path / "x.png", x, {"apf": [1, 2, 3]}, "x", "y", "t")
    with pytest.raises(ValueError, match=r"paper\['sn'\] must be a list of \(x, y\) points"):
        plot_curves(tmp_path / "x.png", x, {"sn": ([1, 2, 3], [0, 0, 0])}, "x", "y", "t",
                    paper={"sn": [1, 2, 3]})
    assert not (tmp_path / "x.png").exists()


def _inside(fig, artist):
    box = artist.get_window_extent(fig.canvas.get_renderer())
    return box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height


@pytest.mark.timeout(60)
def test_snapshot_title_and_labels_fit_even_at_the_arena_edges():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from experiments.missions import snapshot_title
    from experiments.plots import snapshot_figure
    from world.config import Scenario

    corners = np.array([[99.9, 99.9], [99.9, 0.1], [0.1, 99.9], [0.1, 0.1], [50.0, 99.5], [99.5, 50.0]])
    robots = np.repeat(corners[None], 51, axis=0)
    targets = robots[:, ::-1, :].copy()
    s = Scenario(robots=6, targets=6, seed=123456789, strategy="ldrt")
    title = snapshot_title(s, 50, engine="networked, virtual clock")
    assert title.startswith("LDRT after 50 s (networked, virtual clock)\n")
    fig = snapshot_figure(robots, targets, 15.0, 100.0, title=title, upto=50)
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    ax = fig.axes[0]
    assert _inside(fig, ax.title)
    labels = [t for t in ax.texts if t.get_text()[:1] in "RT"]
    assert len(labels) == 12
    for label in labels:
        assert _inside(fig, label), label.get_text()


@pytest.mark.timeout(60)
def test_snapshot_writes_vector_formats(tmp_path):
    rng = np.random.default_rng(3)
    robots = random_walk(rng, 20, 3, 100.0)
    targets = random_walk(rng, 20, 2, 100.0)
    assert plot_snapshot(tmp_path / "s.svg", robots, targets, 10.0, 100.0).read_bytes().startswith(b"<?xml")
    assert plot_snapshot(tmp_path / "s.pdf", robots, targets, 10.0, 100.0).read_bytes().startswith(b"%PDF")
    with pytest.raises(ValueError, match="must end in .png, .pdf, .svg"):
        plot_snapshot(tmp_path / "s.gif", robots, targets, 10.0, 100.0)


def test_the_snapshot_of_the_first_50_s_is_that_of_the_full_mission():
    from world.config import Scenario
    from world.engine import run_ideal

    s = Scenario(robots=4, targets=3, duration=300.0, seed=8, trials=1)
    full = run_ideal(s, record=True)
    short = run_ideal(s.replace(duration=50.0), record=True)
    assert np.array_equal(full.robot_positions[0, :51], short.robot_positions[0])
    assert np.array_equal(full.target_positions[0, :51], short.target_positions[0])


@pytest.mark.timeout(60)
def test_gain_maps_draw_levels_differences_and_the_sign_boundary(tmp_path):
    alphas = betas = [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0]
    grid = np.log10(np.array(betas))[None, :] - np.log10(np.array(alphas))[:, None]
    diff = 10.0 * grid  # positive where beta > alpha: the boundary is the diagonal
    panels = [{"title": "LDRT", "kind": "level", "values": 70.0 + diff},
              {"title": "APF", "kind": "level", "values": 70.0 - diff},
              {"title": "LDRT − APF", "kind": "difference", "values": 2 * diff,
               "significant": np.abs(diff) > 1.0}]
    out = plot_gain_maps(tmp_path / "gains.png", alphas, betas, panels, boundary=diff,
                         markers={"default": (0.2, 0.1, "s"), "off the grid": (0.3, 0.3, "*")},
                         title="map")
    width, height, nbytes = png_size(out)
    assert width > 2 * height and 20_000 < nbytes < 2_000_000
    with pytest.raises(ValueError, match=r"must have shape \(8, 8\)"):
        plot_gain_maps(tmp_path / "bad.png", alphas, betas,
                       [{"title": "x", "kind": "level", "values": np.zeros((8, 7))}])
    with pytest.raises(ValueError, match="at least one map"):
        plot_gain_maps(tmp_path / "none.png", alphas, betas, [])


def test_cell_labels_are_black_on_yellow_and_white_on_dark_blue():
    from matplotlib import colormaps

    from experiments.plots import DIFFERENCE_CMAP, label_colour

    assert label_colour((1.0, 1.0, 0.0, 1.0)) == "black"  # yellow
    assert label_colour(colormaps["viridis"](1.0)) == "black"  # viridis' top: yellow
    assert label_colour((0.0, 0.0, 0.5, 1.0)) == "white"  # dark blue
    assert label_colour(colormaps["viridis"](0.0)) == "white"  # viridis' bottom: dark purple
    # "LDRT ahead" (positive) is blue in every difference map, behind red.
    top, bottom = colormaps[DIFFERENCE_CMAP](1.0), colormaps[DIFFERENCE_CMAP](0.0)
    assert top[2] > top[0] and bottom[0] > bottom[2]


@pytest.mark.timeout(60)
def test_gain_map_numbers_use_the_luminance_rule_and_markers_leave_them_free():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from experiments import plots

    figures = []
    real_save = plots._save
    plots._save = lambda fig, path: figures.append(fig) or path
    try:
        values = np.array([[40.0, 95.0], [95.0, 40.0]])  # dark purple and yellow cells
        plots.plot_gain_maps("x.png", [0.1, 1.0], [0.1, 1.0],
                             [{"title": "LDRT", "kind": "level", "values": values}],
                             markers={"default": (0.1, 1.0, "s")})
    finally:
        plots._save = real_save
    fig = figures[0]
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    ax = fig.axes[0]
    colours = {t.get_text(): t.get_color() for t in ax.texts}
    assert colours == {"40": "white", "95": "black"}
    renderer = fig.canvas.get_renderer()
    marker = next(c for c in ax.collections if c.get_offsets().shape == (1, 2))
    (mx, my), = ax.transData.transform(marker.get_offsets())
    number = next(t for t in ax.texts if tuple(t.get_position()) == (1, 0)).get_window_extent(renderer)
    assert not (number.x0 - 6 <= mx <= number.x1 + 6 and number.y0 - 6 <= my <= number.y1 + 6)


def test_snapshot_and_animation_titles_name_the_network():
    from experiments.animation import animation_title
    from experiments.missions import snapshot_title
    from world.config import scenario_from_dict

    s = scenario_from_dict({"network": {"loss": 0.2, "latency": 0.1, "jitter": 0.3}, "memory": 3,
                            "extrapolate": True})
    network = "loss 0.2, latency 0.1 s + U[0, 0.3) s, memory 3 extrapolated, disc radio, cr 30 m"
    assert snapshot_title(s, 50).splitlines()[-1] == network
    assert animation_title(s, "ideal").splitlines()[-1] == network
    bursty = scenario_from_dict({"network": {"burst": {"p_good_to_bad": 0.05}, "radio": "soft"}})
    assert snapshot_title(bursty, 50).splitlines()[-1].startswith(
        "bursty loss (good->bad 0.05, bad->good 0.25, loss 0/1), latency 0 s, memory 0, soft radio")
    exponential = scenario_from_dict({"network": {"latency": 0.1, "jitter": 0.2, "delay_model": "exponential"}})
    assert "latency 0.1 s + 0.2 s x Exp(1)" in snapshot_title(exponential, 50).splitlines()[-1]
    assert snapshot_title(scenario_from_dict({}), 50).splitlines()[-1] == "ideal network, memory 0, disc radio, cr 30 m"
