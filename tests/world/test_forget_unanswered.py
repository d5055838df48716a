"""forget_unanswered (issue 19 item 4, docs/decisions.md #26) in the ideal engine, on hand-made
layouts: a neighbour that leaves cr is dropped at once (without the flag its ghost stays), one
that is silent inside cr under loss is dropped too, one that answers late is kept."""

import dataclasses
import math

import numpy as np
import pytest

from world.config import ConfigError, NetworkModel, Scenario
from world.engine import initial_world, run_ideal, run_worlds


def parting(s):
    """Two robots 20 m apart in the middle of a big arena, searching away from each other."""
    w = initial_world(s, 0)
    table = np.empty_like(w.search_table)
    table[0], table[1] = math.pi, 0.0  # robot 0 heads -x, robot 1 +x
    return dataclasses.replace(w, robot_pos=np.array([[490.0, 500.0], [510.0, 500.0]]), search_table=table)


def ghost_ticks(s, track):
    """Robot-ticks at which a robot believes the other within cr from a report up to K ticks old
    (the last tick it was in range) although it is out of range now: the ghosts, from the track."""
    cr, k = s.comm_radius, s.memory
    count = 0
    for i, j in ((0, 1), (1, 0)):
        last = None
        for t in range(s.steps):
            pos = track[t]
            if np.hypot(*(pos[j] - pos[i])) <= cr:
                last = t
            elif last is not None and t - last <= k and np.hypot(*(track[last][j] - pos[i])) <= cr:
                count += 1
    return count


@pytest.mark.parametrize("memory", [2, 5])
def test_a_neighbour_that_leaves_is_a_ghost_without_the_flag_and_dropped_with_it(memory):
    s = Scenario(robots=2, targets=1, strategy="random", arena_size=1000.0, duration=12.0, memory=memory)
    kept = run_worlds(s, [parting(s)], record=True, estimates=True)
    ghosts = ghost_ticks(s, kept.robot_positions[0])
    assert ghosts > 0  # the layout makes some
    robot_ticks = s.robots * s.steps
    assert kept.estimates["remembered"][0] * robot_ticks == ghosts  # each one counted, none else
    forget = s.replace(forget_unanswered=True)
    dropped = run_worlds(forget, [parting(forget)], estimates=True)
    assert dropped.estimates["remembered"][0] == 0.0
    assert dropped.estimates["known"][0] == dropped.estimates["in_range"][0]  # exactly those in range


def test_under_loss_a_silent_neighbour_inside_cr_is_dropped_too():
    # SN robots never move: every neighbour stays where it is, so memory only bridges losses.
    s = Scenario(robots=8, targets=4, strategy="sn", duration=200.0, trials=2, memory=3,
                 network=NetworkModel(loss=0.4))
    kept = run_ideal(s, estimates=True).estimates
    dropped = run_ideal(s.replace(forget_unanswered=True), estimates=True).estimates
    assert (kept["remembered"] > 0).all() and (dropped["remembered"] == 0).all()
    assert (dropped["known"] < kept["known"]).all()


def test_with_loss_and_no_latency_the_flag_makes_any_memory_the_paper_s_exchange():
    s = Scenario(robots=6, targets=6, duration=200.0, trials=3, seed=3, network=NetworkModel(loss=0.3))
    for strategy in ("ldrt", "acmommt"):
        base = s.replace(strategy=strategy)
        k0 = run_ideal(base, record=True)
        k4 = run_ideal(base.replace(memory=4, forget_unanswered=True), record=True)
        np.testing.assert_array_equal(k4.robot_positions, k0.robot_positions)
        assert not np.array_equal(run_ideal(base.replace(memory=4), record=True).robot_positions,
                                  k0.robot_positions)


def test_late_answers_keep_a_neighbour():
    # Every response 0.6 s after the tick start: one tick late, never on time. With the flag a
    # neighbour in range answers every tick (late), so it is kept and used.
    s = Scenario(robots=6, targets=6, duration=200.0, trials=2, seed=4, memory=1, forget_unanswered=True,
                 network=NetworkModel(latency=0.3))
    e = run_ideal(s, estimates=True).estimates
    assert (e["known"] > 0).all() and (e["remembered"] == e["known"]).all()  # all used are late ones


def test_the_soft_radio_refuses_it():
    with pytest.raises(ConfigError, match="^forget_unanswered needs network.radio disc"):
        Scenario(memory=2, forget_unanswered=True).replace(network=NetworkModel(radio="soft"))
