"""Ball–wall linear contact law (two-sided straight segments).

The wall is side A and the ball side B; ``n`` points from the closest point of
the segment to the ball centre. The contact stiffness is the series
combination of the ball and wall springs and the friction the smaller of the
two coefficients (the convention of :mod:`dem.laws.linear`); the force update
is the linear law with Coulomb slip.
"""

from __future__ import annotations

import math

from numba import njit

from .linear import linear_update


@njit(cache=True, inline="always", error_model="numpy")
def closest_point_on_segment(px, py, ax, ay, bx, by):
    """Closest point of segment a-b to point p; returns (cx, cy)."""
    ex = bx - ax
    ey = by - ay
    length2 = ex * ex + ey * ey
    s = 0.0
    if length2 > 0.0:
        s = ((px - ax) * ex + (py - ay) * ey) / length2
        if s < 0.0:
            s = 0.0
        elif s > 1.0:
            s = 1.0
    return ax + s * ex, ay + s * ey


@njit(cache=True, inline="always", error_model="numpy")
def wall_update(kn, ks, friction, overlap, d_un, d_us, fn, fs, normal_mode, forming):
    """Force update of a touching ball–wall contact; same arguments and returns as
    :func:`dem.laws.linear.linear_update` (B = ball, A = wall).

    References
    ----------
    Cundall, P.A. & Strack, O.D.L. (1979). Géotechnique 29(1):47-65.
    """
    return linear_update(kn, ks, friction, overlap, d_un, d_us, fn, fs, normal_mode, forming)


@njit(cache=True, inline="always", error_model="numpy")
def wall_distance(px, py, ax, ay, bx, by):
    cx, cy = closest_point_on_segment(px, py, ax, ay, bx, by)
    return math.hypot(px - cx, py - cy)
