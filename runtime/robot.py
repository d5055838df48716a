"""One robot's reactions in the paper's LDRT loop (runtime.agent drives it over Zenoh).

A :class:`RobotAgent` receives its pose and sensed targets, sends a request with its
coordinates, answers the requests it hears with its coordinates and the ids of the targets it
observes (A-CMOMMT's weights need them), and at its decision point computes its force with
``swarm.control.control_force`` (the same compiled function the ideal engine calls, with
neighbours and targets in ascending id order so the float sums match bit for bit) and sends
it as a command. It never moves itself: the broker applies the dynamics.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from runtime import wire
from swarm.control import ACMOMMT, LOCAL, control_force, control_params, search_heading_at_wall
from swarm.memory import NEVER, memory_params, neighbour_estimates, remember_all
from world.config import Scenario
from world.search import search_headings


class RobotAgent:
    """One robot's reactions to what the broker delivers (pure apart from its own state).

    Its state is its memory of the other robots (swarm.memory): the last report heard from
    each, with the tick it was sent, kept across ticks (and forgotten at a new trial).
    """

    def __init__(self, robot: int, scenario: Scenario) -> None:
        self.robot = robot
        self.s = scenario
        self.params = control_params(scenario)
        self.memory = memory_params(scenario)
        self._trial: int | None = None
        self._table = np.zeros(0)
        self._leg = -1
        self._leg_steps = scenario.search_leg_steps
        self._heading = 0.0  # this leg's search heading, after the wall rule
        self._sensing: wire.RobotSensing | None = None
        self._tick = -1
        n = scenario.robots
        self._sent = np.full(n, NEVER, dtype=np.int64)  # tick of each robot's last report
        self._pos = np.zeros((n, 2))
        self._vel = np.zeros((n, 2))
        self._est = np.zeros((n, 2))
        self._mask = np.zeros(n, dtype=np.bool_)
        # Who answered since our last decision (forget_unanswered, swarm.memory): every sender
        # of the responses delivered for this decision point, on time or late.
        self._answered = np.zeros(n, dtype=np.bool_)
        # The targets each robot's last report said it observed (A-CMOMMT's weights), kept
        # with that report (robot id -> target ids): only robots heard from have one.
        self._reported: dict[int, list[int]] = {}
        self._reads_observed = self.params.strategy in (ACMOMMT, LOCAL)
        self.decided = True

    def on_sensing(self, trial: int, tick: int, sensing: wire.RobotSensing) -> wire.Request:
        """A tick begins: remember pose and targets, broadcast a request with our coordinates."""
        if trial != self._trial:
            self._trial = trial
            self._table = search_headings(self.s.seed, trial, self.robot, self.s.search_legs)
            self._leg = -1
            self._sent[:] = NEVER  # a new trial: nobody heard yet
            self._answered[:] = False
            self._reported.clear()
        # The wall rule from our own position, tick by tick, as the ideal engine applies it.
        leg = min(tick // self._leg_steps, len(self._table) - 1)
        if leg != self._leg:
            self._leg = leg
            self._heading = float(self._table[leg])
        self._heading = float(search_heading_at_wall(self._heading, sensing.x, sensing.y, self.params))
        self._sensing = sensing
        self._tick = tick
        self.decided = False
        return wire.Request(robot=self.robot, x=sensing.x, y=sensing.y)

    def on_requests(self, heard: wire.Heard) -> wire.Response:
        """Answer every request heard, with our coordinates and velocity (LDRT: "respond their
        current coordinates"; the velocity lets a listener extrapolate) and the targets we
        observe (A-CMOMMT's weights)."""
        sensing = self._sensing
        return wire.Response(robot=self.robot, x=sensing.x, y=sensing.y, vx=sensing.vx,
                             vy=sensing.vy, to=list(heard.senders), targets=sorted(sensing.target_ids))

    def on_responses(self, heard: wire.HeardResponses) -> None:
        """Keep the reports that arrived (fresher than what we hold). One that comes after our
        decision (wall clock) is not wasted: it is memory for the next tick."""
        if heard.senders:
            self._answered[np.asarray(heard.senders, dtype=np.int64)] = True
            sent, reported = self._sent, self._reported
            for j, tick, targets in zip(heard.senders, heard.sent, heard.targets, strict=True):
                if tick > sent[j]:  # the reports remember_all will keep
                    reported[j] = targets
            remember_all(self._sent, self._pos, self._vel, np.asarray(heard.senders, dtype=np.int64),
                         np.asarray(heard.sent, dtype=np.int64), np.asarray(heard.x, dtype=np.float64),
                         np.asarray(heard.y, dtype=np.float64), np.asarray(heard.vx, dtype=np.float64),
                         np.asarray(heard.vy, dtype=np.float64))

    def decide(self) -> wire.Command:
        """The force from the neighbours our memory lets us use and the sensed targets
        (eqs. 3-9), as a command."""
        sensing = self._sensing
        self.decided = True
        answered = self._answered.copy()
        self._answered[:] = False  # what arrives from now on answers our next decision
        if not self._reads_observed:  # one compiled call: estimates, rows, control law
            fx, fy = decided_force(sensing.x, sensing.y, sensing.vx, sensing.vy, self._sent, self._pos,
                                   self._vel, answered, self._tick, self.memory, self._est, self._mask,
                                   np.asarray(sensing.target_ids, dtype=np.int64),
                                   np.asarray(sensing.target_x, dtype=np.float64),
                                   np.asarray(sensing.target_y, dtype=np.float64), self._heading, self.params)
            return wire.Command(robot=self.robot, fx=float(fx), fy=float(fy))
        neighbour_estimates(sensing.x, sensing.y, self._sent, self._pos, self._vel, answered, self._tick,
                            self.memory, self._est, self._mask)
        tgt = _target_rows(np.asarray(sensing.target_ids, dtype=np.int64),
                           np.asarray(sensing.target_x, dtype=np.float64),
                           np.asarray(sensing.target_y, dtype=np.float64))
        # Only the neighbours' rows, in ascending id order: control_force reads no other row, so
        # its sums run over the same rows in the same order as with all n (the ideal engine's).
        rows = np.flatnonzero(self._mask)
        # The neighbour rows' observed targets, in the columns of our target rows (ids ascending).
        observed = np.zeros((rows.shape[0], tgt.shape[0]), dtype=np.bool_)
        if observed.size:
            columns = np.sort(np.asarray(sensing.target_ids, dtype=np.int64))
            for r, j in enumerate(rows.tolist()):
                observed[r] = np.isin(columns, self._reported.get(j, ()))
        fx, fy = control_force(np.array([sensing.x, sensing.y]), np.array([sensing.vx, sensing.vy]),
                               self._est[rows], np.ones(rows.shape[0], dtype=np.bool_), observed, tgt,
                               np.ones(tgt.shape[0], dtype=np.bool_), self._heading, self.params)
        return wire.Command(robot=self.robot, fx=float(fx), fy=float(fy))


@njit(cache=True)
def _target_rows(ids, xs, ys):
    """float[l, 2] of the sensed targets in ascending id order (normally already so)."""
    order = np.argsort(ids, kind="mergesort")
    tgt = np.empty((ids.shape[0], 2))
    for r in range(ids.shape[0]):
        tgt[r, 0] = xs[order[r]]
        tgt[r, 1] = ys[order[r]]
    return tgt


@njit(cache=True)
def decided_force(x, y, vx, vy, sent, pos, vel, answered, tick, mp, est, mask, target_ids, target_x, target_y,
                  heading, p):
    """One robot's force (swarm.control.control_force) from its memory row (swarm.memory) and
    its sensed targets, for the strategies that do not read the neighbours' observed targets:
    the neighbour rows in ascending id order, the targets in ascending id order."""
    count = neighbour_estimates(x, y, sent, pos, vel, answered, tick, mp, est, mask)
    nbr = np.empty((count, 2))
    k = 0
    for j in range(mask.shape[0]):
        if mask[j]:
            nbr[k, 0] = est[j, 0]
            nbr[k, 1] = est[j, 1]
            k += 1
    tgt = _target_rows(target_ids, target_x, target_y)
    return control_force(np.array([x, y]), np.array([vx, vy]), nbr, np.ones(count, dtype=np.bool_),
                         np.zeros((count, tgt.shape[0]), dtype=np.bool_), tgt,
                         np.ones(tgt.shape[0], dtype=np.bool_), heading, p)
