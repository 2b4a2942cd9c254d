"""Plane geometry of material vessels and zones: simple polygons and polylines.

A vessel is a simple polygon, ``(m, 2)`` vertices in metres, counter-clockwise
(:func:`validate_polygon`): a rectangle (:func:`rectangle_vessel`) or a block bounded by
a joint profile (:func:`profile_vessel`). The point tests and distances are compiled
(Numba) because disk placement calls them for every candidate position.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .errors import DEMInputError

__all__ = ["rectangle_vessel", "profile_vessel", "polygon_area", "validate_polygon", "point_in_polygon",
           "polygon_edge_distance", "polyline_distance", "distances_to_path", "points_in_polygon",
           "distance_to_polygon", "distance_to_polyline", "check_polyline", "zone_area"]


def rectangle_vessel(width, height, origin=(0.0, 0.0)) -> np.ndarray:
    """Counter-clockwise (4, 2) polygon of a ``width × height`` rectangle from ``origin`` [m]."""
    if not (width > 0 and height > 0):
        raise DEMInputError(f"rectangle_vessel: expected width, height > 0 m, found {width!r}, {height!r}")
    x0, y0 = float(origin[0]), float(origin[1])
    return np.array([[x0, y0], [x0 + width, y0], [x0 + width, y0 + height], [x0, y0 + height]])


def profile_vessel(profile_x, profile_z, *, side, level) -> np.ndarray:
    """Polygon of a block bounded by a joint-profile polyline and a flat face.

    Parameters
    ----------
    profile_x, profile_z : (m,) arrays
        Joint profile (strictly increasing x) [m].
    side : {"below", "above"}
        ``"below"``: the block lies under the profile (lower block, flat base at
        ``level``); ``"above"``: over it (upper block, flat top at ``level``).
    level : float
        Height of the flat face [m]; must lie entirely below (above) the profile.

    Returns
    -------
    vertices : (m + 2, 2) counter-clockwise polygon.
    """
    x = np.asarray(profile_x, dtype=float).ravel()
    z = np.asarray(profile_z, dtype=float).ravel()
    if x.shape != z.shape or x.size < 2 or np.any(np.diff(x) <= 0) or not np.all(np.isfinite(z)):
        raise DEMInputError("profile_vessel: expected finite profile_x, profile_z of equal length >= 2 with "
                            "strictly increasing x")
    if side == "below":
        if not level < z.min():
            raise DEMInputError(f"profile_vessel: level {level!r} must lie below the profile (min z {z.min()!r})")
        vertices = np.vstack([[[x[0], level], [x[-1], level]], np.column_stack([x, z])[::-1]])
    elif side == "above":
        if not level > z.max():
            raise DEMInputError(f"profile_vessel: level {level!r} must lie above the profile (max z {z.max()!r})")
        vertices = np.vstack([np.column_stack([x, z]), [[x[-1], level], [x[0], level]]])
    else:
        raise DEMInputError(f"profile_vessel: side: expected 'below' or 'above', found {side!r}")
    return validate_polygon(vertices)


def polygon_area(vertices) -> float:
    """Signed shoelace area [m²] (positive for counter-clockwise vertices)."""
    v = np.asarray(vertices, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _segments_cross(p, q, r, s):
    """True where segments p-q and r-s properly intersect (vectorised over rows)."""
    def orient(a, b, c):
        return np.sign((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
                       - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))
    return (orient(p, q, r) * orient(p, q, s) < 0) & (orient(r, s, p) * orient(r, s, q) < 0)


def validate_polygon(vertices) -> np.ndarray:
    """Check a simple polygon and return it counter-clockwise as a float (m, 2) array.

    Raises
    ------
    DEMInputError
        Fewer than 3 vertices, non-finite values, repeated consecutive
        vertices, zero area or crossing edges.
    """
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
        raise DEMInputError(f"vessel: expected a finite (m >= 3, 2) polygon, found shape {v.shape}")
    edge = np.roll(v, -1, axis=0) - v
    if np.any(np.hypot(edge[:, 0], edge[:, 1]) == 0):
        raise DEMInputError("vessel: repeated consecutive vertices (zero-length edge)")
    m = len(v)
    a, b = v, np.roll(v, -1, axis=0)
    i, j = np.triu_indices(m, k=2)
    keep = ~((i == 0) & (j == m - 1))  # first and last edges share a vertex
    i, j = i[keep], j[keep]
    cross = _segments_cross(a[i], b[i], a[j], b[j])
    if np.any(cross):
        k = int(np.argmax(cross))
        raise DEMInputError(f"vessel: edges {int(i[k])} and {int(j[k])} cross; expected a simple polygon")
    area = polygon_area(v)
    if area == 0:
        raise DEMInputError("vessel: polygon has zero area")
    return v if area > 0 else v[::-1].copy()


@njit(cache=True)
def point_in_polygon(px, py, vx, vy):
    """Whether the point (px, py) lies inside the polygon of vertices (vx, vy) (even-odd rule)."""
    inside = False
    m = vx.shape[0]
    j = m - 1
    for i in range(m):
        if (vy[i] > py) != (vy[j] > py):
            xc = vx[i] + (py - vy[i]) * (vx[j] - vx[i]) / (vy[j] - vy[i])
            if px < xc:
                inside = not inside
        j = i
    return inside


@njit(cache=True)
def _segment_distance(px, py, ax, ay, bx, by):
    """Distance of the point (px, py) to the segment a -> b."""
    ex = bx - ax
    ey = by - ay
    s = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
    s = min(max(s, 0.0), 1.0)
    dx = px - ax - s * ex
    dy = py - ay - s * ey
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _path_distance(px, py, vx, vy, closed):
    """Distance of a point to the segments k -> k + 1 of a vertex path, plus the closing edge
    last -> first when ``closed`` (a polygon's edges)."""
    m = vx.shape[0]
    best = np.inf
    for i in range(m if closed else m - 1):
        k = (i + 1) % m
        d = _segment_distance(px, py, vx[i], vy[i], vx[k], vy[k])
        if d < best:
            best = d
    return best


@njit(cache=True)
def polygon_edge_distance(px, py, vx, vy):
    """Distance of a point to the edges of a closed polygon."""
    return _path_distance(px, py, vx, vy, True)


@njit(cache=True)
def polyline_distance(px, py, lx, ly):
    """Distance of a point to an open polyline (no closing edge)."""
    return _path_distance(px, py, lx, ly, False)


@njit(cache=True)
def _zone_area(vx, vy, lx, ly, band, x0, y0, spacing, nx, ny):
    """Area of the polygon (vx, vy) within ``band`` of the polyline (lx, ly), midpoint rule on a
    square grid of ``spacing`` from (x0, y0)."""
    count = 0
    for iy in range(ny):
        py = y0 + (iy + 0.5) * spacing
        for ix in range(nx):
            px = x0 + (ix + 0.5) * spacing
            if point_in_polygon(px, py, vx, vy) and polyline_distance(px, py, lx, ly) < band:
                count += 1
    return count * spacing * spacing


@njit(cache=True)
def _inside_many(points, vx, vy):
    out = np.empty(points.shape[0], dtype=np.bool_)
    for p in range(points.shape[0]):
        out[p] = point_in_polygon(points[p, 0], points[p, 1], vx, vy)
    return out


@njit(cache=True)
def distances_to_path(points, vx, vy, closed=True):
    """Distance of each of the (n, 2) ``points`` to the vertex path (vx, vy): a polygon's edges
    when ``closed``, else an open polyline [m]."""
    out = np.empty(points.shape[0])
    for p in range(points.shape[0]):
        out[p] = _path_distance(points[p, 0], points[p, 1], vx, vy, closed)
    return out


def points_in_polygon(points, vertices) -> np.ndarray:
    """Boolean mask of points strictly inside the polygon (even-odd rule)."""
    v = np.ascontiguousarray(vertices, dtype=float)
    return _inside_many(np.ascontiguousarray(points, dtype=float).reshape(-1, 2), v[:, 0].copy(), v[:, 1].copy())


def distance_to_polygon(points, vertices) -> np.ndarray:
    """Distance of each point to the nearest polygon edge [m]."""
    v = np.ascontiguousarray(vertices, dtype=float)
    return distances_to_path(np.ascontiguousarray(points, dtype=float).reshape(-1, 2), v[:, 0].copy(), v[:, 1].copy())


def distance_to_polyline(points, line) -> np.ndarray:
    """Distance of each point to an open polyline ``line`` ((k >= 2, 2) vertices) [m]."""
    v = check_polyline(line, "line")
    return distances_to_path(np.ascontiguousarray(points, dtype=float).reshape(-1, 2), v[:, 0].copy(),
                             v[:, 1].copy(), False)


def check_polyline(line, name):
    """``line`` as a C-contiguous float (k, 2) array; raises :class:`dem.errors.DEMInputError`
    (naming it ``name``) unless it is a finite polyline of k >= 2 distinct consecutive vertices."""
    v = np.asarray(line, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2 or not np.all(np.isfinite(v)):
        raise DEMInputError(f"{name}: expected a finite (k >= 2, 2) polyline, found shape {v.shape}")
    edge = np.diff(v, axis=0)
    if np.any(np.hypot(edge[:, 0], edge[:, 1]) == 0):
        raise DEMInputError(f"{name}: repeated consecutive vertices (zero-length segment)")
    return np.ascontiguousarray(v)


def zone_area(vertices, line, band, spacing) -> float:
    """Area [m²] of the polygon ``vertices`` within distance ``band`` of the open polyline ``line``
    (midpoint rule on a square grid of ``spacing``; error ~ perimeter × spacing / 2 at worst)."""
    v = validate_polygon(vertices)
    w = check_polyline(line, "line")
    if not (band > 0 and spacing > 0):
        raise DEMInputError(f"zone_area: expected band > 0 and spacing > 0 m, found {band!r}, {spacing!r}")
    lo, hi = v.min(axis=0), v.max(axis=0)
    nx, ny = int(math.ceil((hi[0] - lo[0]) / spacing)), int(math.ceil((hi[1] - lo[1]) / spacing))
    return float(_zone_area(v[:, 0].copy(), v[:, 1].copy(), w[:, 0].copy(), w[:, 1].copy(), float(band),
                            float(lo[0]), float(lo[1]), float(spacing), nx, ny))
