"""Target motion: straight lines at uniform speed, mirror reflection at the walls."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def move_targets(pos, vel, dt: float, size: float) -> None:
    """Advance every target one tick, in place (pos, vel: float[m, 2]).

    A target that would cross a wall is reflected back into the arena and its velocity
    component normal to that wall flips sign (config validation keeps a step shorter than
    the arena, so one reflection per axis suffices).
    """
    for l in range(pos.shape[0]):
        for axis in range(2):
            x = pos[l, axis] + vel[l, axis] * dt
            if x < 0.0:
                x = -x
                vel[l, axis] = -vel[l, axis]
            elif x > size:
                x = 2.0 * size - x
                vel[l, axis] = -vel[l, axis]
            pos[l, axis] = x
