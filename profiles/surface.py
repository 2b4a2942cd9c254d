"""Orient a scanned point cloud and interpolate it on a regular (x, y) grid.

physics.md §9.0 steps 1–2: rotate the scan so the shear direction is +x,
optionally remove the mean plane, then grid the heights: a lattice scan as a
grid (:class:`scipy.interpolate.RegularGridInterpolator`), a scattered scan
with :func:`scipy.interpolate.griddata` (Delaunay triangulation of the
points, in normalised coordinates), NaN outside their convex hull.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.interpolate import CloughTocher2DInterpolator, RegularGridInterpolator, griddata
from scipy.spatial import ConvexHull, QhullError
from threadpoolctl import threadpool_limits

from profiles.errors import ProfileInputError

__all__ = ["fit_plane", "orient_points", "grid_surface", "lattice_axes", "GRID_METHODS", "MAX_GRID_NODES"]

#: Interpolation methods of :func:`grid_surface` (as in ``scipy.interpolate.griddata``).
GRID_METHODS = ("linear", "cubic", "nearest")
#: Largest grid (nodes) :func:`grid_surface` builds: 4e7 float64 = 320 MB.
MAX_GRID_NODES = 40_000_000


def _as_points(points, name: str = "points") -> np.ndarray:
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ProfileInputError(f"{name}: found {type(points).__name__} that is not numeric; expected an (N, 3) "
                                "array of x, y, z in m") from None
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


def _grid_count(lower: float, upper: float, step: float) -> int:
    # Nodes lower + k*step up to upper; a 1e-9 relative slack keeps the last
    # node when (upper - lower)/step is an integer up to rounding.
    return int(np.floor((upper - lower) / step * (1.0 + 1e-12) + 1e-9)) + 1


def _grid_axis(lower: float, upper: float, step: float) -> np.ndarray:
    return lower + step * np.arange(_grid_count(lower, upper, step))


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


def _inside_hull(xy: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Mask of the query points inside (or on, to rounding) the convex hull of ``xy``."""
    try:
        hull = ConvexHull(xy)
    except QhullError as exc:
        raise ProfileInputError(
            f"points: triangulation failed ({exc}); expected a 2-D spread of (x, y)"
        ) from None
    scale = float(np.ptp(xy, axis=0).max())
    return np.all(query @ hull.equations[:, :2].T + hull.equations[:, 2] <= 1e-12 * scale, axis=1)


#: Relative tolerance (to the extent of the scan) within which coordinates count as one lattice line.
LATTICE_RTOL = 1e-9
_LATTICE_SAMPLE = 4096


def _axis_clusters(values: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values (gaps > tolerance start a new one): per-point label and per-label mean."""
    order = np.argsort(values, kind="stable")
    ordered = values[order]
    new = np.empty(values.size, dtype=bool)
    new[0] = True
    new[1:] = np.diff(ordered) > tolerance
    label_sorted = np.cumsum(new) - 1
    labels = np.empty(values.size, dtype=np.int64)
    labels[order] = label_sorted
    means = np.bincount(label_sorted, weights=ordered) / np.bincount(label_sorted)
    means[0], means[-1] = ordered[0], ordered[-1]  # the lattice spans exactly the points
    return labels, means


def lattice_axes(xy) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The axes of a full rectilinear lattice on which the (x, y) points lie, or None.

    Points form a lattice when their x take ``n_x`` distinct values and their
    y ``n_y`` distinct values (values closer than :data:`LATTICE_RTOL` times
    the extent count as one), ``n_x n_y`` equals the number of points and each
    (x, y) node holds exactly one point. Gridded scans (DEM exports, gridded
    laser scans) are lattices; scattered scans are not.

    Parameters
    ----------
    xy : (N, 2) array_like
        x, y in m.

    Returns
    -------
    (x_axis, y_axis, ix, iy) or None
        Increasing axis values in m (the end values are the extreme
        coordinates), and each point's column and row index.
    """
    xy = np.asarray(xy, dtype=np.float64)
    n = xy.shape[0]
    if n < 4:
        return None
    extent = np.ptp(xy, axis=0)
    if not np.all(extent > 0):
        return None
    tolerance = LATTICE_RTOL * extent
    if n > _LATTICE_SAMPLE:  # cheap rejection of scattered scans from an evenly strided sample
        sample = xy[:: n // _LATTICE_SAMPLE]
        counts = [np.unique(_axis_clusters(sample[:, k], tolerance[k])[0]).size for k in range(2)]
        if counts[0] * counts[1] > n:
            return None
    ix, x_axis = _axis_clusters(xy[:, 0], tolerance[0])
    iy, y_axis = _axis_clusters(xy[:, 1], tolerance[1])
    if x_axis.size < 2 or y_axis.size < 2 or x_axis.size * y_axis.size != n:
        return None
    if np.bincount(iy * x_axis.size + ix, minlength=n).max() != 1:
        return None
    return x_axis, y_axis, ix, iy


def _interpolate_lattice(lattice, z: np.ndarray, query: np.ndarray, method: str) -> np.ndarray:
    """Heights at the query points from a lattice scan, interpolated as a grid (NaN outside)."""
    x_axis, y_axis, ix, iy = lattice
    heights = np.empty((y_axis.size, x_axis.size))
    heights[iy, ix] = z
    interpolator = RegularGridInterpolator((y_axis, x_axis), heights, method=method, bounds_error=False,
                                           fill_value=np.nan)
    return interpolator(query[:, ::-1])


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
    Two cases, neither of which depends on the length unit or origin of the
    file (the same scan in m and in mm gives the same heights to rounding):

    * **Lattice scans** (every point on a node of a full rectilinear lattice,
      :func:`lattice_axes`) are interpolated as a grid with
      :class:`scipy.interpolate.RegularGridInterpolator`: bilinear for
      "linear", the nearest node for "nearest", a cubic spline for "cubic"
      (lattices of at least 4 x 4 nodes). A Delaunay triangulation of a lattice
      is not unique (the four corners of each cell are co-circular), so which
      diagonal it takes would depend on rounding, and with it the heights.
    * **Scattered scans**: the heights are those of
      :func:`scipy.interpolate.griddata` with the same method ("cubic":
      :class:`scipy.interpolate.CloughTocher2DInterpolator` with the nodal
      gradients solved to 1e-12 instead of griddata's 1e-6), computed on
      coordinates normalised to the unit square (origin at the lower corner,
      divided by the larger extent), evaluated only at nodes inside the convex
      hull of the points (the others are NaN, for "nearest" too; nodes on the
      hull within rounding count as inside). The points are passed in Z
      (Morton) order, which makes Qhull's triangulation of a 1 M-point scan
      about 1.5x faster and changes nothing but ties between co-circular
      points.

    A plane is reproduced exactly (to rounding) by "linear" and to the
    gradient-solve tolerance by "cubic". ``attrs["interpolation"]`` says
    which case applied ("lattice" or "delaunay").

    References
    ----------
    .. [1] Barber, C.B., Dobkin, D.P. & Huhdanpaa, H. (1996). The Quickhull
       algorithm for convex hulls. ACM Trans. Math. Softw. 22, 469–483.
    .. [2] Alfeld, P. (1984). A trivariate Clough–Tocher scheme for tetrahedral
       data. Comput. Aided Geom. Des. 1, 169–181 (the "cubic" scheme).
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
            f"step: found {step:.6g} m, larger than the scan extent "
            f"({float(extent[0]):.6g} m in x, {float(extent[1]):.6g} m in y); expected a spacing below both"
        )
    # count the nodes before allocating them: a scan in the wrong unit can ask for 10^13 nodes
    n_x, n_y = _grid_count(lower[0], upper[0], step), _grid_count(lower[1], upper[1], step)
    if n_x * n_y > MAX_GRID_NODES:
        raise ProfileInputError(
            f"step: found {step:.6g} m, giving a {n_y} x {n_x} grid over a scan of {float(extent[0]):.6g} m x "
            f"{float(extent[1]):.6g} m; expected at most {MAX_GRID_NODES} nodes (use a larger step, or check the "
            "scan's length unit)"
        )
    x_nodes = _grid_axis(lower[0], upper[0], step)
    y_nodes = _grid_axis(lower[1], upper[1], step)
    grid_x, grid_y = np.meshgrid(x_nodes, y_nodes)
    query = np.column_stack((grid_x.ravel(), grid_y.ravel()))
    # griddata itself falls back to a brute-force simplex search for every node
    # outside the hull, so mask the hull first and interpolate only inside it.
    lattice = lattice_axes(xy)
    lattice_method = {"linear": "linear", "nearest": "nearest", "cubic": "cubic"}[method]
    if lattice is not None and method == "cubic" and min(lattice[0].size, lattice[1].size) < 4:
        lattice = None  # a cubic spline needs 4 nodes per axis
    if lattice is not None:
        heights = _interpolate_lattice(lattice, array[:, 2], query, lattice_method)
    else:
        # Delaunay triangulation of coordinates normalised to the unit square: the triangles, and
        # so the heights, do not depend on the length unit or the origin of the file.
        scale = float(extent.max())
        unit_xy = (xy - lower) / scale
        unit_query = (query - lower) / scale
        # griddata itself falls back to a brute-force simplex search for every node
        # outside the hull, so mask the hull first and interpolate only inside it.
        inside = _inside_hull(unit_xy, unit_query)
        order = _spatial_order(unit_xy)
        heights = np.full(query.shape[0], np.nan)
        # scipy sets up one small LAPACK solve per triangle; a multi-threaded BLAS
        # only adds overhead there (measured 2-5x slower on the 2-core machine).
        with threadpool_limits(limits=1):
            if method == "cubic":  # nodal gradients solved to 1e-12 (griddata: 1e-6), so that they do not
                # depend on the coordinate scaling either
                interpolator = CloughTocher2DInterpolator(unit_xy[order], array[order, 2], tol=1e-12,
                                                          maxiter=10_000)
                heights[inside] = interpolator(unit_query[inside])
            else:
                heights[inside] = griddata(unit_xy[order], array[order, 2], unit_query[inside], method=method)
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
            "interpolation": "lattice" if lattice is not None else "delaunay",
        },
    )
