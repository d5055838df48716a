"""Hand-computed cases of A-CMOMMT: Parker's two magnitude functions at the edges of their
bands, the weights with zero, one and two neighbours observing a target, and whole forces."""

import math

import numpy as np
import pytest

from swarm.acmommt import ANY, NONE, SHARE, robot_magnitude, target_magnitude, target_weight
from swarm.control import control_force, control_force_py, control_params
from world.config import ConfigError, Scenario

DO1, DO2, DO3, PTR, DR1, DR2 = 3.0, 6.0, 15.0, 20.0, 15.0, 30.0
V_MAX = 3.0  # the default robot_max_speed; dt = 1


def params(weights="share", strategy="acmommt", **changes):
    return control_params(Scenario(strategy=strategy, do1=DO1, do2=DO2, do3=DO3,
                                   predictive_tracking_range=PTR, dr1=DR1, dr2=DR2,
                                   acmommt_weights=weights, **changes))


@pytest.mark.parametrize("d, expected", [
    (0.0, -1.0),  # on the target: full repulsion
    (1.5, -0.5),  # halfway to do1
    (DO1, 0.0),  # the edge of the repulsive zone
    (4.5, 0.5),  # halfway up the ramp
    (DO2, 1.0),  # the tracking band starts
    (10.0, 1.0),
    (DO3, 1.0),  # ... and ends
    (17.5, 0.5),  # halfway down to the predictive tracking range
    (PTR, 0.0),
    (25.0, 0.0),
])
def test_target_magnitude_at_the_band_edges(d, expected):
    assert target_magnitude(d, DO1, DO2, DO3, PTR) == pytest.approx(expected, abs=1e-15)


def test_target_magnitude_without_a_predictive_band_drops_to_zero_past_do3():
    assert target_magnitude(DO3, DO1, DO2, DO3, DO3) == 1.0
    assert target_magnitude(DO3 + 1e-9, DO1, DO2, DO3, DO3) == 0.0


@pytest.mark.parametrize("d, expected", [
    (0.0, -1.0),
    (DR1, -1.0),  # full repulsion up to dr1
    (22.5, -0.5),  # halfway from dr1 to dr2
    (DR2, 0.0),
    (40.0, 0.0),
])
def test_robot_magnitude_at_the_band_edges(d, expected):
    assert robot_magnitude(d, DR1, DR2) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("mode, expected", [
    (SHARE, (1.0, 1 / 2, 1 / 3)),  # an equal share among the robots observing it
    (ANY, (1.0, 0.4, 0.4)),  # one fixed weight once anyone else observes it
    (NONE, (1.0, 1.0, 1.0)),  # Parker's "Local": no weights
])
def test_weights_with_zero_one_and_two_neighbours_observing(mode, expected):
    assert tuple(target_weight(c, mode, 0.4) for c in (0, 1, 2)) == pytest.approx(expected)


# One target at 4.5 m (magnitude 0.5); neighbours at 40 m, beyond dr2, so known (they answered)
# but not repelling: only the weight changes the force. Desired velocity v_max * 0.5 * w along
# +x, from rest in one tick of 1 s: force 1.5 w.
TARGET = [[4.5, 0.0]]
FAR_NEIGHBOURS = [[0.0, 40.0], [0.0, -40.0]]


@pytest.mark.parametrize("observing, weight", [
    ([[False], [False]], 1.0),
    ([[True], [False]], 1 / 2),
    ([[True], [True]], 1 / 3),
])
def test_force_with_zero_one_and_two_neighbours_observing_the_target(observing, weight):
    fx, fy = control_force_py([0, 0], [0, 0], FAR_NEIGHBOURS, TARGET, 0.0, params(),
                              nbr_observed=observing)
    assert fx == pytest.approx(V_MAX * 0.5 * weight)
    assert fy == pytest.approx(0.0, abs=1e-15)


def test_unweighted_local_ignores_what_neighbours_observe():
    fx, _ = control_force_py([0, 0], [0, 0], FAR_NEIGHBOURS, TARGET, 0.0, params(strategy="local"),
                             nbr_observed=[[True], [True]])
    assert fx == pytest.approx(V_MAX * 0.5)


def test_target_and_neighbour_terms_add_as_a_desired_velocity():
    # target at 4.5 m (0.5, w = 1/2 as the neighbour observes it) and the neighbour at 22.5 m
    # straight up (-0.5): vec = (0.25, -0.5), desired velocity 3 vec, from velocity (1, 0).
    fx, fy = control_force_py([0, 0], [1.0, 0.0], [[0.0, 22.5]], TARGET, 0.0, params(),
                              nbr_observed=[[True]])
    assert (fx, fy) == pytest.approx((3 * 0.25 - 1.0, 3 * -0.5))


def test_desired_velocity_is_capped_at_full_speed():
    # two targets in the band, same direction: magnitude 2, capped to v_max
    fx, fy = control_force_py([0, 0], [0, 0], [], [[10.0, 0.0], [12.0, 0.0]], 0.0, params())
    assert (fx, fy) == pytest.approx((V_MAX, 0.0))


def test_too_close_to_a_target_backs_off():
    fx, _ = control_force_py([0, 0], [0, 0], [], [[1.5, 0.0]], 0.0, params())
    assert fx == pytest.approx(V_MAX * -0.5)


def test_no_target_in_view_follows_the_search_heading_still_repelled():
    heading = math.pi / 2
    fx, fy = control_force_py([0, 0], [0, 0], [], [], heading, params())
    assert (fx, fy) == pytest.approx((0.0, V_MAX))
    # a neighbour at 22.5 m along +y pushes back half a unit: desired velocity 3 * (1 - 0.5)
    fx, fy = control_force_py([0, 0], [0, 0], [[0.0, 22.5]], [], heading, params())
    assert (fx, fy) == pytest.approx((0.0, V_MAX * 0.5))


def test_random_motion_ignores_targets_and_robots():
    p = control_params(Scenario(strategy="random"))
    fx, fy = control_force_py([0, 0], [1.0, 0.0], [[1.0, 0.0]], [[2.0, 0.0]], math.pi, p)
    assert (fx, fy) == pytest.approx((-V_MAX - 1.0, 0.0))


def test_default_ranges_follow_the_sensing_radius():
    s = Scenario(sensing_radius=10.0)
    assert s.acmommt_ranges() == (2.0, 4.0, 10.0, 10.0, 10.0, 20.0)
    assert Scenario(sensing_radius=10.0, do3=8.0).acmommt_ranges()[2] == 8.0


@pytest.mark.parametrize("changes, message", [
    ({"do1": 7.0, "do2": 6.0}, "do2 must keep do1 < do2, got do1 = 7 and do2 = 6"),
    ({"do1": 7.0}, "do1 must keep do1 < do2, got do1 = 7 and do2 = 6 "),  # the default do2 = 0.4 sr
    ({"do3": 20.0}, "do3 must keep do3 <= predictive_tracking_range"),  # past the default ptr = sr
    ({"dr1": 40.0}, "dr1 must keep dr1 < dr2"),
    ({"do1": -1.0}, "do1 must be >= 0"),
    ({"dr2": float("nan")}, "dr2 must be a finite number"),
    ({"acmommt_weights": "none"}, "acmommt_weights must be one of share, any"),  # that is "local"
    ({"acmommt_observed_weight": 1.5}, "acmommt_observed_weight must be a probability"),
])
def test_bad_acmommt_parameters_are_rejected_in_one_line(changes, message):
    with pytest.raises(ConfigError, match=message) as err:
        Scenario().replace(**changes)
    assert "\n" not in str(err.value)


def _predicting(nbr, observed, predictive=True, heading=math.pi / 2):
    """No target in view; one unsensed target column (row masked out) the neighbours may report."""
    nbr = np.asarray(nbr, dtype=np.float64)
    return control_force(np.zeros(2), np.zeros(2), nbr, np.ones(len(nbr), dtype=np.bool_),
                         np.asarray(observed, dtype=np.bool_).reshape(len(nbr), 1), np.array([[99.0, 99.0]]),
                         np.zeros(1, dtype=np.bool_), heading, params(predictive_tracking=True)
                         if predictive else params())


def test_predictive_tracking_pulls_towards_the_reporters_of_a_target_not_in_view():
    # The neighbour at 18 m reports the target: attraction w 1/2 x (PTR - 18) / (PTR - DO3) = 0.2
    # towards it, its repulsion (18 - DR1) / (DR2 - DR1) - 1 = -0.8: vec (-0.6, 0), no search.
    fx, fy = _predicting([[18.0, 0.0]], [True])
    assert (fx, fy) == pytest.approx((V_MAX * -0.6, 0.0))
    # two reporters, at (18, 0) and (18, 4): towards their mean (18, 2) with weight 1/3
    d = math.hypot(18.0, 2.0)
    pull = (1 / 3) * (PTR - d) / (PTR - DO3) / d
    rep_x = (18.0 - DR1) / (DR2 - DR1) - 1.0
    rep2 = (math.hypot(18.0, 4.0) - DR1) / (DR2 - DR1) - 1.0
    vx = pull * 18.0 + rep_x + rep2 * 18.0 / math.hypot(18.0, 4.0)
    vy = pull * 2.0 + rep2 * 4.0 / math.hypot(18.0, 4.0)
    fx, fy = _predicting([[18.0, 0.0], [18.0, 4.0]], [True, True])
    scale = min(1.0, 1.0 / math.hypot(vx, vy))  # the desired velocity is capped at v_max
    assert (fx, fy) == pytest.approx((V_MAX * vx * scale, V_MAX * vy * scale))


def test_without_predictive_tracking_or_a_report_the_robot_searches():
    searching = _predicting([[18.0, 0.0]], [True], predictive=False)
    assert searching == _predicting([[18.0, 0.0]], [False])  # nobody reports it: search as before
    assert searching[1] > 0.0  # the heading (+y) is followed
    assert params(predictive_tracking=True, strategy="local").predictive_tracking is False


def test_predictive_tracking_range_defaults_beyond_sr_with_it():
    assert Scenario(sensing_radius=10.0, predictive_tracking=True).acmommt_ranges()[3] == 20.0
