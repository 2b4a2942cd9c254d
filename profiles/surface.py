"""Orient a scanned point cloud and interpolate it on a regular (x, y) grid.

physics.md §9.0 steps 1–2: rotate the scan so the shear direction is +x,
optionally remove the mean plane, then grid the heights with
:func:`scipy.interpolate.griddata`-type interpolation on the Delaunay
triangulation of the points, NaN outside their convex hull. The linear
scheme locates each node's Delaunay triangle locally (a Numba kernel on the
node's nearest points, verified by the empty-circle property against all
points), so a 1 M-point scan is gridded without triangulating all of it.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numba import njit
from scipy.interpolate import CloughTocher2DInterpolator, LinearNDInterpolator, NearestNDInterpolator
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from profiles.errors import ProfileInputError

__all__ = ["fit_plane", "orient_points", "grid_surface", "GRID_METHODS", "MAX_GRID_NODES"]

#: Interpolation methods of :func:`grid_surface` (as in ``scipy.interpolate.griddata``).
GRID_METHODS = ("linear", "cubic", "nearest")
#: Largest grid (nodes) :func:`grid_surface` builds: 4e7 float64 = 320 MB.
MAX_GRID_NODES = 40_000_000


def _as_points(points, name: str = "points") -> np.ndarray:
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ProfileInputError(f"{name}: found shape {array.shape}; expected (N, 3) x, y, z in m")
    if array.shape[0] < 3:
        raise ProfileInputError(f"{name}: found {array.shape[0]} point(s); expected at least 3")
    if not np.isfinite(array).all():
        raise ProfileInputError(f"{name}: found NaN or inf coordinates; expected finite values")
    return array


def _check_not_collinear(xy: np.ndarray, name: str) -> None:
    centred = xy - xy.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    if singular[0] == 0.0 or singular[1] <= 1e-9 * singular[0]:
        raise ProfileInputError(
            f"{name}: found (x, y) all on one line; expected points spread over a surface"
        )


def fit_plane(points) -> tuple[float, float, float]:
    """Least-squares plane ``z = a x + b y + c`` through a point cloud.

    Parameters
    ----------
    points : (N, 3) array_like
        x, y, z in m; N ≥ 3, (x, y) not all on one line.

    Returns
    -------
    (a, b, c) : tuple of float
        Slopes ``a = dz/dx``, ``b = dz/dy`` (dimensionless) and intercept
        ``c`` in m, minimising ``Σ (z − a x − b y − c)²``.

    Notes
    -----
    Solved about the centroid (better conditioned for scanner coordinates
    far from the origin), then shifted back.

    References
    ----------
    .. [1] Björck, Å. (1996). Numerical Methods for Least Squares Problems.
       SIAM (linear least squares via orthogonal factorisation).
    """
    array = _as_points(points)
    _check_not_collinear(array[:, :2], "points")
    centre = array.mean(axis=0)
    centred = array - centre
    design = centred[:, :2]
    (a, b), *_ = np.linalg.lstsq(design, centred[:, 2], rcond=None)
    c = centre[2] - a * centre[0] - b * centre[1]
    return float(a), float(b), float(c)


def orient_points(points, *, shear_angle_deg: float = 0.0, convention: str | None = None,
                  remove_plane: bool = False) -> np.ndarray:
    """Rotate a scan about z so the shear direction is +x; optionally level it.

    Parameters
    ----------
    points : (N, 3) array_like
        x, y, z in m, in the scanner's frame.
    shear_angle_deg : float
        Direction of shear in the scanner frame, in degrees counter-clockwise
        from +x. The points are rotated by ``-shear_angle_deg`` about z, so
        that direction becomes +x.
    convention : {None, "appendix"}
        ``"appendix"``: the thesis' Appendix A change of frame ``x' = −y``,
        ``y' = x`` (a rotation by +90°, i.e. shear along −y of the scanner).
        Cannot be combined with a non-zero ``shear_angle_deg``.
    remove_plane : bool
        Subtract the least-squares plane ``z = a x + b y + c`` (after the
        rotation), so the mean plane is z = 0.

    Returns
    -------
    oriented : ndarray, shape (N, 3)
        New array; the input is not modified.

    References
    ----------
    .. [1] The thesis of this project, Appendix A (``X = -data(:,2)``,
       ``Y = data(:,1)``).
    .. [2] Tatone, B.S.A. & Grasselli, G. (2009). A method to evaluate the
       three-dimensional roughness of fracture surfaces in brittle geomaterials.
       Rev. Sci. Instrum. 80, 125110 (scan aligned to the shear direction and
       mean plane before analysis).
    """
    array = _as_points(points)
    try:
        angle = float(shear_angle_deg)
    except (TypeError, ValueError):
        raise ProfileInputError(
            f"shear_angle_deg: found {shear_angle_deg!r}; expected an angle in degrees"
        ) from None
    if not np.isfinite(angle):
        raise ProfileInputError(f"shear_angle_deg: found {shear_angle_deg!r}; expected a finite angle")
    oriented = array.copy()
    if convention is not None:
        if convention != "appendix":
            raise ProfileInputError(
                f"convention: found {convention!r}; expected None or 'appendix'"
            )
        if angle != 0.0:
            raise ProfileInputError(
                f"shear_angle_deg: found {angle!r} together with convention='appendix'; expected "
                "one of the two (the appendix convention fixes the rotation)"
            )
        oriented[:, 0] = -array[:, 1]
        oriented[:, 1] = array[:, 0]
    elif angle != 0.0:
        theta = np.deg2rad(angle)
        cos, sin = np.cos(theta), np.sin(theta)
        oriented[:, 0] = cos * array[:, 0] + sin * array[:, 1]
        oriented[:, 1] = -sin * array[:, 0] + cos * array[:, 1]
    if remove_plane:
        a, b, c = fit_plane(oriented)
        oriented[:, 2] -= a * oriented[:, 0] + b * oriented[:, 1] + c
    return oriented


def _grid_axis(lower: float, upper: float, step: float) -> np.ndarray:
    # Nodes lower + k*step up to upper; a 1e-9 relative slack keeps the last
    # node when (upper - lower)/step is an integer up to rounding.
    count = int(np.floor((upper - lower) / step * (1.0 + 1e-12) + 1e-9)) + 1
    return lower + step * np.arange(count)


def _barycentric_transforms(triangulation: Delaunay) -> np.ndarray:
    """Closed-form 2-D barycentric transforms, laid out as ``Delaunay.transform``.

    ``transform[s, :2, :]`` is the inverse of ``[r0 - r2, r1 - r2]`` (columns)
    and ``transform[s, 2, :]`` is ``r2``; degenerate triangles get NaN, as in
    scipy.
    """
    vertices = triangulation.points[triangulation.simplices]
    origin = vertices[:, 2, :]
    a = vertices[:, 0, 0] - origin[:, 0]
    b = vertices[:, 1, 0] - origin[:, 0]
    c = vertices[:, 0, 1] - origin[:, 1]
    d = vertices[:, 1, 1] - origin[:, 1]
    determinant = a * d - b * c
    scale = np.maximum(np.abs(a * d), np.abs(b * c))
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = np.stack((np.stack((d, -b), axis=-1), np.stack((-c, a), axis=-1)), axis=1)
        inverse /= determinant[:, None, None]
    inverse[np.abs(determinant) <= 1e3 * np.finfo(float).eps * scale] = np.nan
    return np.ascontiguousarray(np.concatenate((inverse, origin[:, None, :]), axis=1))


def _spread_bits(values: np.ndarray) -> np.ndarray:
    """Insert a zero bit between the 16 low bits of each value (Morton code helper)."""
    v = values.astype(np.uint64)
    v = (v | (v << np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    v = (v | (v << np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    v = (v | (v << np.uint64(2))) & np.uint64(0x3333333333333333)
    v = (v | (v << np.uint64(1))) & np.uint64(0x5555555555555555)
    return v


def _spatial_order(xy: np.ndarray) -> np.ndarray:
    """Permutation putting points in Z (Morton) order on a 65536 x 65536 raster.

    Qhull inserts points in input order; neighbours in memory make that about
    twice as fast for a randomly ordered 1 M-point scan (measured 19 s -> 11 s
    CPU on the project machine). The triangulation is the same up to ties
    between co-circular points.
    """
    lower = xy.min(axis=0)
    extent = np.ptp(xy, axis=0)
    extent[extent == 0.0] = 1.0
    cells = np.minimum(((xy - lower) / extent * 65535.0).astype(np.int64), 65535)
    keys = _spread_bits(cells[:, 0]) | (_spread_bits(cells[:, 1]) << np.uint64(1))
    return np.argsort(keys, kind="stable")


def _triangulate(xy: np.ndarray) -> Delaunay:
    """Delaunay triangulation with its barycentric transforms precomputed.

    scipy computes ``Delaunay.transform`` lazily with one small LAPACK call
    per triangle; with a multi-threaded OpenBLAS on a busy machine that took
    2–7 s for 40 000 triangles (measured), against milliseconds for the
    vectorised closed form. The closed form is installed in the cache slot
    scipy reads (``_transform``); if a scipy version lacks it, scipy's own
    (slow but correct) computation is used.
    """
    try:
        triangulation = Delaunay(xy)
    except QhullError as exc:
        raise ProfileInputError(
            f"points: triangulation failed ({exc}); expected a 2-D spread of (x, y)"
        ) from None
    if getattr(triangulation, "_transform", "missing") is None:
        triangulation._transform = _barycentric_transforms(triangulation)
    return triangulation


def _circumcircles(points: np.ndarray, simplices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (M, 2) and radii (M,) of the circumcircles of triangles ``simplices``."""
    a = points[simplices[:, 0]]
    b = points[simplices[:, 1]] - a
    c = points[simplices[:, 2]] - a
    b2 = np.einsum("ij,ij->i", b, b)
    c2 = np.einsum("ij,ij->i", c, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
        ux = (c[:, 1] * b2 - b[:, 1] * c2) / d
        uy = (b[:, 0] * c2 - c[:, 0] * b2) / d
    return a + np.column_stack((ux, uy)), np.hypot(ux, uy)


@njit(cache=True)
def _node_triangles_kernel(node_x, node_y, point_x, point_y, neighbours):
    """For each node, a triangle of its k nearest points that contains it and
    whose circumcircle holds none of those k points (a Delaunay triangle of the
    neighbourhood). Returns vertex indices (-1: none found), barycentric
    weights, circumcentres and circumradii.
    """
    n_nodes, k = neighbours.shape
    vertices = np.full((n_nodes, 3), -1, dtype=np.int64)
    weights = np.zeros((n_nodes, 3))
    centre_x = np.zeros(n_nodes)
    centre_y = np.zeros(n_nodes)
    radius = np.zeros(n_nodes)
    for m in range(n_nodes):
        qx = node_x[m]
        qy = node_y[m]
        found = False
        for a in range(k - 2):
            ia = neighbours[m, a]
            xa = point_x[ia]
            ya = point_y[ia]
            for b in range(a + 1, k - 1):
                ib = neighbours[m, b]
                xb = point_x[ib]
                yb = point_y[ib]
                for c in range(b + 1, k):
                    ic = neighbours[m, c]
                    xc = point_x[ic]
                    yc = point_y[ic]
                    area2 = (xb - xa) * (yc - ya) - (yb - ya) * (xc - xa)
                    if area2 == 0.0:
                        continue
                    wa = ((xb - qx) * (yc - qy) - (yb - qy) * (xc - qx)) / area2
                    wb = ((xc - qx) * (ya - qy) - (yc - qy) * (xa - qx)) / area2
                    wc = 1.0 - wa - wb
                    if wa < -1e-12 or wb < -1e-12 or wc < -1e-12:
                        continue
                    # circumcircle, relative to vertex a
                    bx = xb - xa
                    by = yb - ya
                    cx = xc - xa
                    cy = yc - ya
                    d = 2.0 * (bx * cy - by * cx)
                    b2 = bx * bx + by * by
                    c2 = cx * cx + cy * cy
                    ux = (cy * b2 - by * c2) / d
                    uy = (bx * c2 - cx * b2) / d
                    r2 = ux * ux + uy * uy
                    ox = xa + ux
                    oy = ya + uy
                    empty = True
                    for j in range(k):
                        if j == a or j == b or j == c:
                            continue
                        dx = point_x[neighbours[m, j]] - ox
                        dy = point_y[neighbours[m, j]] - oy
                        if dx * dx + dy * dy < r2 * (1.0 - 1e-10):
                            empty = False
                            break
                    if empty:
                        vertices[m, 0] = ia
                        vertices[m, 1] = ib
                        vertices[m, 2] = ic
                        weights[m, 0] = wa
                        weights[m, 1] = wb
                        weights[m, 2] = wc
                        centre_x[m] = ox
                        centre_y[m] = oy
                        radius[m] = np.sqrt(r2)
                        found = True
                        break
                if found:
                    break
            if found:
                break
    return vertices, weights, centre_x, centre_y, radius


#: Nearest points searched per grid node for its Delaunay triangle (then verified globally).
NODE_NEIGHBOURS = 12


def _linear_on_nodes(xy: np.ndarray, z: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Linear interpolation on the Delaunay triangulation of all points, at grid nodes.

    Equal (up to ties between co-circular points, where any Delaunay
    triangulation is as valid, and rounding of the barycentric weights) to
    ``LinearNDInterpolator(Delaunay(xy), z)(query)`` with NaN outside the
    convex hull, without triangulating the whole scan. A triangle with
    vertices in the scan that contains the node and whose circumcircle holds
    no point of the whole scan is a Delaunay triangle of the scan (the
    empty-circle property), so the node's height from it is exact. Candidate
    triangles come from the node's nearest points (Numba kernel) and are
    checked against all points with a k-d tree; nodes left over (long
    triangles at the hull edge) get the triangle of the Delaunay triangulation
    of the points near them, checked the same way, with a radius doubling each
    round; the last resort is the triangulation of all points.
    """
    heights = np.full(query.shape[0], np.nan)
    scale = float(np.ptp(xy, axis=0).max())
    hull = ConvexHull(xy)
    # nodes outside the convex hull of the points stay NaN (as griddata)
    in_hull = np.all(query @ hull.equations[:, :2].T + hull.equations[:, 2] <= 1e-12 * scale, axis=1)
    pending = np.flatnonzero(in_hull)
    if pending.size == 0:
        return heights
    tree = cKDTree(xy)

    # Round 0: each node's triangle among its nearest points (Numba), accepted
    # only if its circumcircle is empty of *all* points (k-d tree count).
    k = min(NODE_NEIGHBOURS, xy.shape[0])
    _, neighbours = tree.query(query[pending], k=k)
    vertices, weights, centre_x, centre_y, circumradius = _node_triangles_kernel(
        query[pending, 0].copy(), query[pending, 1].copy(), xy[:, 0].copy(), xy[:, 1].copy(),
        np.ascontiguousarray(neighbours, dtype=np.int64))
    found = vertices[:, 0] >= 0
    inside_count = tree.query_ball_point(np.column_stack((centre_x[found], centre_y[found])),
                                         circumradius[found] * (1.0 - 1e-10), return_length=True)
    found[found] = inside_count == 0
    heights[pending[found]] = np.einsum("ij,ij->i", weights[found], z[vertices[found]])
    pending = pending[~found]

    # Further rounds for the rest (e.g. long triangles at the hull): triangulate
    # the points near the pending nodes, with a radius doubling each round.
    spacing = np.sqrt(hull.volume / xy.shape[0])  # hull.volume is the area in 2-D
    radius = 3.0 * spacing
    while pending.size:
        near_pending = cKDTree(query[pending])
        distance, _ = near_pending.query(xy, distance_upper_bound=radius)
        chosen = np.flatnonzero(np.isfinite(distance))
        full = chosen.size > 0.6 * xy.shape[0] or radius > scale
        subset = np.arange(xy.shape[0]) if full else chosen
        radius *= 2.0
        if subset.size < 3:
            continue
        subset = subset[_spatial_order(xy[subset])]
        points = xy[subset]
        try:
            triangulation = _triangulate(points)
        except ProfileInputError:  # a subset on one line: try a wider one
            continue
        simplex = triangulation.find_simplex(query[pending])
        found = simplex >= 0
        if not full:
            centre, circumradius = _circumcircles(points, triangulation.simplices[simplex[found]])
            inside_count = tree.query_ball_point(centre, circumradius * (1.0 - 1e-10), return_length=True)
            found[found] = inside_count == 0
        nodes = pending[found]
        if nodes.size:
            heights[nodes] = LinearNDInterpolator(triangulation, z[subset])(query[nodes])
        pending = pending[~found]
        if full:
            break
    return heights


def grid_surface(points, *, step: float = 0.5e-3, method: str = "linear") -> xr.DataArray:
    """Interpolate scan heights on a regular grid ``z(y, x)``.

    Parameters
    ----------
    points : (N, 3) array_like
        x, y, z in m (oriented: x is the shear direction).
    step : float
        Grid spacing in m, the same along x and y (default 0.5 mm, the
        thesis' Appendix A). Must be > 0 and not larger than the extent of
        the scan in x or y.
    method : {"linear", "cubic", "nearest"}
        As in :func:`scipy.interpolate.griddata`: piecewise-linear on the
        Delaunay triangulation (default), Clough–Tocher C1 cubic, or the
        nearest point. All three give NaN outside the convex hull of the
        points (for ``"nearest"`` the hull mask is applied explicitly).

    Returns
    -------
    surface : xarray.DataArray
        ``z`` with dims ``("y", "x")``, coords x and y in m (nodes
        ``min + k*step`` up to the maximum of the points), attrs ``units``,
        ``long_name``, ``grid_step_m``, ``method``, ``n_points``.

    Notes
    -----
    All methods interpolate on the Delaunay triangulation of the points, as
    :func:`scipy.interpolate.griddata`. "linear" finds, for each node, the
    Delaunay triangle containing it without triangulating the whole scan
    (nearest points + empty-circumcircle check against all points; see
    ``_linear_on_nodes``); the heights equal griddata's to rounding, except
    where co-circular points make the Delaunay triangulation non-unique (any
    choice is valid; griddata's is arbitrary too). Nodes outside the convex
    hull are NaN; nodes on the hull boundary within rounding count as inside
    for "linear" and may be NaN for "cubic"/"nearest". "cubic" and "nearest"
    triangulate all points, with the barycentric transforms computed in
    closed form (``_triangulate``). A plane is reproduced exactly (to
    rounding) by "linear" and to the gradient-solve tolerance by "cubic".

    References
    ----------
    .. [1] Barber, C.B., Dobkin, D.P. & Huhdanpaa, H. (1996). The Quickhull
       algorithm for convex hulls. ACM Trans. Math. Softw. 22, 469–483.
    .. [2] Alfeld, P. (1984). A trivariate Clough–Tocher scheme for tetrahedral
       data. Comput. Aided Geom. Des. 1, 169–181 (the "cubic" scheme).
    .. [3] Delaunay, B. (1934). Sur la sphère vide. Bull. Acad. Sci. URSS,
       Classe Sci. Math. Nat. 6, 793–800 (the empty-circle property).
    """
    array = _as_points(points)
    if method not in GRID_METHODS:
        raise ProfileInputError(f"method: found {method!r}; expected one of {GRID_METHODS}")
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise ProfileInputError(f"step: found {step!r}; expected a grid spacing in m") from None
    if not np.isfinite(step) or step <= 0.0:
        raise ProfileInputError(f"step: found {step!r} m; expected a finite spacing > 0 m")
    xy = array[:, :2]
    _check_not_collinear(xy, "points")
    lower = xy.min(axis=0)
    upper = xy.max(axis=0)
    extent = upper - lower
    if step > extent.min():
        raise ProfileInputError(
            f"step: found {step!r} m, larger than the scan extent "
            f"({extent[0]!r} m in x, {extent[1]!r} m in y); expected a spacing below both"
        )
    x_nodes = _grid_axis(lower[0], upper[0], step)
    y_nodes = _grid_axis(lower[1], upper[1], step)
    if x_nodes.size * y_nodes.size > MAX_GRID_NODES:
        raise ProfileInputError(
            f"step: found {step!r} m, giving a {y_nodes.size} x {x_nodes.size} grid; expected at "
            f"most {MAX_GRID_NODES} nodes (use a larger step)"
        )
    grid_x, grid_y = np.meshgrid(x_nodes, y_nodes)
    query = np.column_stack((grid_x.ravel(), grid_y.ravel()))
    if method == "linear":
        heights = _linear_on_nodes(xy, array[:, 2], query)
    else:
        order = _spatial_order(xy)
        xy = xy[order]
        z = array[order, 2]
        triangulation = _triangulate(xy)
        # Mask the hull first and interpolate only inside it: scipy's interpolators
        # fall back to a brute-force simplex search for every query outside the
        # hull, which costs seconds for a grid with a wide NaN margin.
        inside = triangulation.find_simplex(query) >= 0
        heights = np.full(query.shape[0], np.nan)
        if method == "cubic":
            interpolator = CloughTocher2DInterpolator(triangulation, z)
        else:
            interpolator = NearestNDInterpolator(xy, z)
        heights[inside] = interpolator(query[inside])
    heights = heights.reshape(grid_x.shape)
    return xr.DataArray(
        heights,
        dims=("y", "x"),
        coords={
            "y": ("y", y_nodes, {"units": "m", "long_name": "y (across shear)"}),
            "x": ("x", x_nodes, {"units": "m", "long_name": "x (shear direction)"}),
        },
        name="z",
        attrs={
            "units": "m",
            "long_name": "surface height",
            "grid_step_m": step,
            "method": method,
            "n_points": int(array.shape[0]),
        },
    )
