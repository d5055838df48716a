"""Targets: straight lines, mirror reflection."""

import numpy as np
import pytest

from world.targets import move_targets


def test_straight_line_inside():
    pos, vel = np.array([[10.0, 20.0]]), np.array([[2.0, -1.0]])
    move_targets(pos, vel, 1.0, 100.0)
    assert pos[0] == pytest.approx([12.0, 19.0])
    assert vel[0] == pytest.approx([2.0, -1.0])


def test_mirror_reflection_at_walls_and_corner():
    pos, vel = np.array([[99.5, 50.0], [0.5, 0.5]]), np.array([[2.0, 0.0], [-2.0, -1.0]])
    move_targets(pos, vel, 1.0, 100.0)
    assert pos[0] == pytest.approx([98.5, 50.0])
    assert vel[0] == pytest.approx([-2.0, 0.0])
    assert pos[1] == pytest.approx([1.5, 0.5])
    assert vel[1] == pytest.approx([2.0, 1.0])


def test_speed_is_preserved_over_many_reflections():
    rng = np.random.default_rng(1)
    pos = rng.uniform(0, 100, (50, 2))
    vel = rng.normal(size=(50, 2))
    speed = np.hypot(vel[:, 0], vel[:, 1]).copy()
    for _ in range(500):
        move_targets(pos, vel, 1.0, 100.0)
        assert np.all((pos >= 0) & (pos <= 100))
    assert np.hypot(vel[:, 0], vel[:, 1]) == pytest.approx(speed)
