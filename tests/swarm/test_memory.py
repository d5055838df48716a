"""A robot's memory of its neighbours (swarm.memory): ages, freshness, extrapolation, range."""

import numpy as np
import pytest

from swarm.memory import NEVER, MemoryParams, estimate, neighbour_estimates, remember_all


def params(horizon, extrapolate=False, forget_unanswered=False):
    return MemoryParams(horizon=horizon, extrapolate=extrapolate, dt=1.0, comm_radius=30.0,
                        forget_unanswered=forget_unanswered)


@pytest.mark.parametrize("horizon, age, used", [(0, 0, True), (0, 1, False), (1, 1, True),
                                                (3, 3, True), (3, 4, False)])
def test_a_report_is_used_while_at_most_k_ticks_old(horizon, age, used):
    ok, x, y = estimate(0.0, 0.0, 10, 5.0, 5.0, 1.0, 1.0, 10 + age, params(horizon))
    assert ok == used
    assert (x, y) == (5.0, 5.0)  # no extrapolation: the position as reported


def test_never_heard_is_never_a_neighbour():
    assert not estimate(0.0, 0.0, NEVER, 0.0, 0.0, 0.0, 0.0, 0, params(1000))[0]


def test_extrapolation_by_velocity_times_age():
    # reported at tick 7 at (10, 20) moving at (2, -1) m/s; at tick 10 (age 3, dt = 1 s):
    ok, x, y = estimate(0.0, 0.0, 7, 10.0, 20.0, 2.0, -1.0, 10, params(5, extrapolate=True))
    assert ok and (x, y) == (16.0, 17.0)
    ok, x, y = estimate(0.0, 0.0, 10, 10.0, 20.0, 2.0, -1.0, 10, params(5, extrapolate=True))
    assert ok and (x, y) == (10.0, 20.0)  # age 0: as reported


def test_a_neighbour_believed_beyond_cr_is_dropped():
    assert estimate(0.0, 0.0, 5, 30.0, 0.0, 0.0, 0.0, 5, params(0))[0]  # exactly at cr: in
    assert not estimate(0.0, 0.0, 5, 30.0000001, 0.0, 0.0, 0.0, 5, params(0))[0]
    # inside when reported, beyond after extrapolating 2 ticks at 3 m/s
    assert not estimate(0.0, 0.0, 3, 26.0, 0.0, 3.0, 0.0, 5, params(5, extrapolate=True))[0]
    assert estimate(0.0, 0.0, 3, 26.0, 0.0, 3.0, 0.0, 5, params(5))[0]


def test_fresher_reports_win_and_older_ones_never_overwrite():
    sent = np.full(3, NEVER, dtype=np.int64)
    pos = np.zeros((3, 2))
    vel = np.zeros((3, 2))
    remember_all(sent, pos, vel, np.array([1, 2]), np.array([4, 4]), np.array([1.0, 2.0]),
                 np.array([1.0, 2.0]), np.zeros(2), np.zeros(2))
    remember_all(sent, pos, vel, np.array([1, 2]), np.array([6, 3]), np.array([9.0, 7.0]),
                 np.array([9.0, 7.0]), np.zeros(2), np.zeros(2))
    assert sent.tolist() == [NEVER, 6, 4]
    assert pos.tolist() == [[0.0, 0.0], [9.0, 9.0], [2.0, 2.0]]


def test_row_estimates_count_and_mask():
    sent = np.array([NEVER, 9, 5, 10], dtype=np.int64)
    pos = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [40.0, 0.0]])
    est = np.zeros((4, 2))
    mask = np.zeros(4, dtype=np.bool_)
    nobody = np.zeros(4, dtype=np.bool_)
    count = neighbour_estimates(0.0, 0.0, sent, pos, np.zeros((4, 2)), nobody, 10, params(2), est, mask)
    assert mask.tolist() == [False, True, False, False]  # never; age 1; age 5 > 2; beyond cr
    assert count == 1 and est[1].tolist() == [10.0, 0.0]


def test_forget_unanswered_drops_the_silent_neighbours_believed_within_cr():
    # 1: age 1 within cr, silent -> dropped; 2: within cr and answered -> kept; 3: believed
    # beyond cr -> not counted, but kept in memory (it may come back); 0: never heard.
    sent = np.array([NEVER, 9, 10, 9], dtype=np.int64)
    pos = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [40.0, 0.0]])
    answered = np.array([False, False, True, False])
    est, mask = np.zeros((4, 2)), np.zeros(4, dtype=np.bool_)
    kept = sent.copy()
    assert neighbour_estimates(0.0, 0.0, kept, pos, np.zeros((4, 2)), answered, 10, params(2), est, mask) == 2
    assert kept.tolist() == sent.tolist()  # without the flag nothing is forgotten (the ghost stays)
    count = neighbour_estimates(0.0, 0.0, sent, pos, np.zeros((4, 2)), answered, 10,
                                params(2, forget_unanswered=True), est, mask)
    assert count == 1 and mask.tolist() == [False, False, True, False]
    assert sent.tolist() == [NEVER, NEVER, 10, 9]
