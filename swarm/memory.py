"""What a robot remembers of its neighbours, and where it believes they are now.

The paper's exchange gives robot i the coordinates of each neighbour that answered its
request this tick; anything not heard is gone. Real robots keep what they last heard. Here a
robot keeps, per other robot j, the last state j reported (position and velocity) with the
tick it was measured (``sent``). At its decision at tick t it uses j while the age
``t - sent`` is at most ``memory`` ticks (0: only this tick's responses, the paper's
exchange), at the remembered position or, with ``extrapolate``, at that position advanced by
velocity x age x dt. A response that arrives after the decision point (late) is kept too and
used from the next decision on. A fresher report always replaces an older one.

Whatever is remembered, a robot counts j as a neighbour only while its estimated position is
within ``cr`` of the robot's own: eq. 8's repulsion is zero at ``cr`` and would turn into an
attraction beyond it, and eqs. 3-4 count the robots inside the communication disc. On the
disc radio, with this tick's responses, the test passes for every neighbour heard (it is the
broker's range test on the same numbers), so ``memory = 0`` is the paper's exchange exactly.

With ``forget_unanswered`` (disc radio only, world.config) a robot also drops a remembered
neighbour it believes within ``cr`` but that did not answer at this decision point: on the
disc radio a neighbour that is really within ``cr`` is asked every tick, so its silence means
its messages were lost, or late, or that it has left and the estimate is a ghost (a neighbour
that left keeps counting while its stale position is inside ``cr``). "Answered" means a
response from it reached the robot at this decision point: this tick's on time, or a late one
of an earlier tick that arrives now (so under a latency that makes every response one tick
late, neighbours in range keep answering); a response of this tick still in flight does not
count. The dropped report is forgotten (sent = NEVER), as if never heard; a later response
brings it back. docs/decisions.md #26.

The memory is the robot's own state. A networked agent holds it as arrays over the other
robots (tick, position, velocity of each one's last report); the ideal engine holds every
robot's report ticks as an ``[n, n]`` array and the states they refer to in a ring of the
last K + 1 ticks (world.inflight). Both decide with :func:`estimate`.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

NEVER = -1  # the sent tick of a robot never heard from


class MemoryParams(NamedTuple):
    """Scalars of the memory, in a form compiled code can take."""

    horizon: int  # K: the oldest usable report, in ticks
    extrapolate: bool
    dt: float
    comm_radius: float
    forget_unanswered: bool  # drop a neighbour believed within cr that did not answer now


def memory_params(scenario) -> MemoryParams:
    """MemoryParams of a validated Scenario."""
    return MemoryParams(horizon=int(scenario.memory), extrapolate=bool(scenario.extrapolate),
                        dt=float(scenario.dt), comm_radius=float(scenario.comm_radius),
                        forget_unanswered=bool(scenario.forget_unanswered))


@njit(cache=True, inline="always")
def estimate(own_x, own_y, sent, x, y, vx, vy, tick, mp):
    """(neighbour?, x, y): where a robot at (own_x, own_y) believes another robot is at
    ``tick``, given that robot's last report (position x, y and velocity vx, vy measured at
    tick ``sent``), and whether it counts as a neighbour: heard at all, at most K ticks old,
    and (estimated) within cr. Extrapolation adds velocity x age x dt."""
    age = tick - sent
    if sent == NEVER or age > mp.horizon:
        return False, x, y
    if mp.extrapolate and age > 0:
        x += vx * (age * mp.dt)
        y += vy * (age * mp.dt)
    dx = x - own_x  # the range test of world.network.within_range, on the estimate
    dy = y - own_y
    return dx * dx + dy * dy <= mp.comm_radius * mp.comm_radius, x, y


@njit(cache=True, inline="always")
def forgets(counted, answered, mp) -> bool:
    """forget_unanswered: whether a neighbour that :func:`estimate` counts (believed within cr)
    is dropped from memory because it did not answer at this decision point."""
    return mp.forget_unanswered and counted and not answered


@njit(cache=True)
def remember_all(sent, pos, vel, senders, ticks, xs, ys, vxs, vys) -> None:
    """Keep each report of a delivery that is fresher than what the memory row holds.

    sent: int[n]; pos, vel: float[n, 2] (one robot's memory); the rest parallel arrays.
    """
    for k in range(senders.shape[0]):
        j = senders[k]
        if ticks[k] > sent[j]:
            sent[j] = ticks[k]
            pos[j, 0] = xs[k]
            pos[j, 1] = ys[k]
            vel[j, 0] = vxs[k]
            vel[j, 1] = vys[k]


@njit(cache=True)
def neighbour_estimates(own_x, own_y, sent, pos, vel, answered, tick, mp, est, mask) -> int:
    """:func:`estimate` over one robot's memory row; fills est: float[n, 2] and mask: bool[n]
    for swarm.control.control_force and returns the number of neighbours. answered: bool[n],
    who answered at this decision point (read with forget_unanswered only, which drops the
    others it would count: sent[j] = NEVER)."""
    count = 0
    for j in range(sent.shape[0]):
        ok, x, y = estimate(own_x, own_y, sent[j], pos[j, 0], pos[j, 1], vel[j, 0], vel[j, 1], tick, mp)
        if forgets(ok, answered[j], mp):
            sent[j] = NEVER
            ok = False
        mask[j] = ok
        est[j, 0] = x
        est[j, 1] = y
        if ok:
            count += 1
    return count
