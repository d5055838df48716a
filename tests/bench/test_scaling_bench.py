"""The scaling harness measures both engines at the paper's density and draws the curves."""

import json

from bench import scaling


def test_points_keep_the_density_and_count_what_they_ran():
    s = scaling.at_density(1000, 12.0)
    assert s.robots == s.targets == 1000 and abs(s.robot_density - 12.0) < 1e-9
    point = scaling.time_ideal_point(30, 12.0, seconds=0.01, repeat=1)
    assert point["robot_steps_per_s"] == 30 * point["trials"] * point["steps"] / point["wall_s"]
    assert point["arena_m"] == scaling.at_density(30, 12.0).arena_size


def test_harness_writes_the_figure_and_the_data(tmp_path, capsys):
    out = tmp_path / "scaling.png"
    assert scaling.main(["--ideal", "6", "12", "--networked", "--seconds", "0.01", "--repeat", "1",
                         "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(out.with_suffix(".json").read_text())
    assert [p["n"] for p in data["ideal"]] == [6, 12] and data["networked"] == []
    assert all(p["robot_steps_per_s"] > 0 for p in data["ideal"])
    printed = capsys.readouterr().out
    assert "| 6 | 70.7 |" in printed and "| 12 | 100.0 |" in printed  # the arena grows with n
