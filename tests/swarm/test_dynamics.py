"""Caps (eqs. 10-11), the unicycle (eq. 14) and the boundary rule."""

import math

import numpy as np
import pytest

from swarm.dynamics import apply_dynamics, dynamics_params
from world.config import Scenario


def step(pos, vel, force, dynamics="point_mass", heading=None, turn=None, **kw):
    s = Scenario(dynamics=dynamics, **kw)
    pos = np.array([pos], dtype=float)
    vel = np.array([vel], dtype=float)
    heading = np.array([0.0 if heading is None else heading])
    turn = np.array([0.0 if turn is None else turn])
    apply_dynamics(pos, vel, heading, turn, np.array([force], dtype=float), dynamics_params(s))
    return pos[0], vel[0], heading[0], turn[0]


def test_force_is_capped_at_vmax_over_dt():
    pos, vel, _, _ = step([50, 50], [0, 0], [1000.0, 0.0])
    assert vel == pytest.approx([3.0, 0.0])  # F_max * dt = v_max
    assert pos == pytest.approx([53.0, 50.0])


def test_small_force_changes_velocity_by_f_dt():
    pos, vel, _, _ = step([50, 50], [1, 0], [0.5, 0.5], dt=0.5, duration=10)
    assert vel == pytest.approx([1.25, 0.25])
    assert pos == pytest.approx([50.625, 50.125])


def test_speed_is_capped():
    _, vel, _, _ = step([50, 50], [3, 0], [0, 3.0])
    assert np.hypot(*vel) == pytest.approx(3.0)
    assert vel == pytest.approx([3 / math.sqrt(2), 3 / math.sqrt(2)])


def test_robot_stays_at_nearest_boundary():
    pos, vel, _, _ = step([99, 50], [3, 1], [3, 0])
    assert pos == pytest.approx([100.0, 50.0 + vel[1]])
    assert vel[0] == 0.0
    pos, vel, _, _ = step([1, 1], [-3, 0], [0, -3])
    assert pos[0] == 0.0 and pos[1] == 0.0
    assert vel[0] == 0.0 and vel[1] == 0.0


def test_non_finite_force_is_ignored():
    pos, vel, _, _ = step([50, 50], [1, 0], [math.nan, math.inf])
    assert vel == pytest.approx([1.0, 0.0])
    assert pos == pytest.approx([51.0, 50.0])


def test_unicycle_follows_eq14_as_printed():
    # At rest facing +x, force towards +y: the line velocity is 3, the turn is capped at pi/2.
    pos, vel, heading, turn = step([50, 50], [0, 0], [0, 3.0], dynamics="unicycle",
                                   heading=0.0, max_turn_rate=math.pi / 2)
    assert pos == pytest.approx([50.0, 50.0])  # x(t+1) = x(t) + dt * xdot(t), xdot(t) = 0
    assert turn == pytest.approx(math.pi / 2)  # v_r, capped
    assert vel == pytest.approx([3 * math.cos(math.pi / 2), 3 * math.sin(math.pi / 2)])
    assert heading == pytest.approx(0.0)  # alpha(t+1) = alpha(t) + dt * alphadot(t), alphadot(t) = 0
