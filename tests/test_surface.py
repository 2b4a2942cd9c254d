"""profiles.surface: plane fit, orientation, gridding.

Exact oracles: linear (and Clough–Tocher) interpolation reproduces a plane;
least squares recovers a plane's coefficients; rotations are inverted by
the opposite rotation and map known vectors to known vectors.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import griddata

from profiles.errors import ProfileInputError
from profiles.surface import fit_plane, grid_surface, orient_points


def _cloud(n=3000, seed=0, side=0.03):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, side, (n, 2))
    return xy


def _plane_points(a=0.12, b=-0.31, c=0.004, n=3000, seed=0):
    xy = _cloud(n, seed)
    return np.column_stack((xy, a * xy[:, 0] + b * xy[:, 1] + c))


# --------------------------------------------------------------------------- plane fit
def test_fit_plane_recovers_exact_plane():
    a, b, c = fit_plane(_plane_points(0.12, -0.31, 0.004))
    # tolerance: rounding of ~3000-term sums of values ~1e-2, far below 1e-12
    assert a == pytest.approx(0.12, abs=1e-12)
    assert b == pytest.approx(-0.31, abs=1e-12)
    assert c == pytest.approx(0.004, abs=1e-14)


def test_fit_plane_far_from_origin():
    # scanner coordinates offset by 100 m: centring keeps the fit exact to rounding
    points = _plane_points(0.05, 0.02, 1.0)
    points[:, :2] += 100.0
    points[:, 2] = 0.05 * points[:, 0] + 0.02 * points[:, 1] + 1.0
    a, b, c = fit_plane(points)
    assert (a, b) == (pytest.approx(0.05, abs=1e-10), pytest.approx(0.02, abs=1e-10))
    assert c == pytest.approx(1.0, abs=1e-7)


def test_fit_plane_least_squares_of_symmetric_noise():
    # heights +d / -d alternate on a symmetric layout: the LS plane is z = 0 exactly
    x, y = np.meshgrid(np.arange(-2.0, 3.0), np.arange(-2.0, 3.0))
    z = np.where((x + y) % 2 == 0, 1e-3, -1e-3)
    z[2, 2] = 0.0
    # remove the constant part so the mean is zero on the checkerboard too
    z -= z.mean()
    a, b, c = fit_plane(np.column_stack((x.ravel(), y.ravel(), z.ravel())))
    assert abs(a) < 1e-15 and abs(b) < 1e-15 and abs(c) < 1e-15


@pytest.mark.parametrize("bad,match", [
    (np.zeros((5, 2)), "shape"), (np.zeros((2, 3)), "at least 3"),
    (np.array([[0, 0, 0], [1, 1, 0], [np.nan, 2, 0]]), "NaN"),
    (np.array([[0, 0, 0], [1, 1, 1], [2, 2, 5.0]]), "one line"),
])
def test_fit_plane_bad_input(bad, match):
    with pytest.raises(ProfileInputError, match=match):
        fit_plane(bad)


# --------------------------------------------------------------------------- orientation
def test_rotation_maps_shear_direction_to_plus_x():
    angle = 30.0
    direction = np.array([[np.cos(np.radians(angle)), np.sin(np.radians(angle)), 0.0],
                          [0.0, 0.0, 0.0], [0.0, 1.0, 2.0]])
    out = orient_points(direction, shear_angle_deg=angle)
    np.testing.assert_allclose(out[0], [1.0, 0.0, 0.0], atol=1e-15)
    # +y of the scanner goes to (sin 30, cos 30): a rotation by -30 degrees
    np.testing.assert_allclose(out[2], [0.5, np.sqrt(3) / 2, 2.0], atol=1e-15)


def test_rotation_round_trip_and_invariants():
    points = _plane_points()
    points[:, 2] += np.sin(points[:, 0] * 400.0) * 1e-3
    rotated = orient_points(points, shear_angle_deg=47.0)
    back = orient_points(rotated, shear_angle_deg=-47.0)
    # two rotations of coordinates <= 0.03 m: a few ulp of 0.03 (ulp 3.5e-18)
    np.testing.assert_allclose(back, points, rtol=0, atol=5e-17)
    # a rotation about z keeps z and the distances from the z axis
    np.testing.assert_array_equal(rotated[:, 2], points[:, 2])
    np.testing.assert_allclose(np.hypot(rotated[:, 0], rotated[:, 1]), np.hypot(points[:, 0], points[:, 1]),
                               rtol=1e-15)


def test_rotation_by_90_equals_appendix_convention_sign():
    # the appendix maps (x, y) -> (-y, x): the points turn by +90 deg, which is
    # what shear_angle_deg = -90 (shear along -y of the scanner) does.
    points = _plane_points()
    np.testing.assert_allclose(orient_points(points, shear_angle_deg=-90.0),
                               orient_points(points, convention="appendix"), atol=1e-17)


def test_appendix_convention_maps_x_y_to_minus_y_x():
    points = np.array([[1.0, 2.0, 3.0], [-4.0, 5.0, 6.0], [0.5, -0.25, 7.0]])
    np.testing.assert_array_equal(
        orient_points(points, convention="appendix"),
        [[-2.0, 1.0, 3.0], [-5.0, -4.0, 6.0], [0.25, 0.5, 7.0]],
    )
    assert points[0, 0] == 1.0  # input untouched


def test_remove_plane_leaves_zero_residual_for_a_plane():
    leveled = orient_points(_plane_points(0.2, 0.1, 0.01), remove_plane=True)
    assert np.abs(leveled[:, 2]).max() < 1e-15


def test_remove_plane_after_rotation():
    points = _plane_points(0.2, 0.1, 0.01)
    leveled = orient_points(points, shear_angle_deg=20.0, remove_plane=True)
    assert np.abs(leveled[:, 2]).max() < 1e-15
    np.testing.assert_allclose(leveled[:, :2], orient_points(points, shear_angle_deg=20.0)[:, :2])


@pytest.mark.parametrize("kwargs,name", [
    ({"convention": "matlab"}, "convention"), ({"convention": "appendix", "shear_angle_deg": 10.0}, "shear_angle_deg"),
    ({"shear_angle_deg": np.inf}, "shear_angle_deg"), ({"shear_angle_deg": "east"}, "shear_angle_deg"),
])
def test_orient_bad_parameters(kwargs, name):
    with pytest.raises(ProfileInputError, match=f"^{name}:"):
        orient_points(_plane_points(), **kwargs)


# --------------------------------------------------------------------------- gridding
@pytest.mark.parametrize("method", ["linear", "cubic"])
def test_plane_is_gridded_exactly(method):
    a, b, c = 0.12, -0.31, 0.004
    surface = grid_surface(_plane_points(a, b, c), step=0.5e-3, method=method)
    x, y = np.meshgrid(surface.x.values, surface.y.values)
    expected = a * x + b * y + c
    inside = np.isfinite(surface.values)
    assert inside.mean() > 0.9
    # linear: barycentric weights reproduce a plane up to rounding (1e-12 m).
    # Clough-Tocher is exact for linear data only if its nodal gradients are;
    # scipy estimates them iteratively to a relative tol of 1e-6, so the error
    # is bounded by ~ 1e-6 * |grad z| (0.33) * triangle size (~1e-3 m) = 3e-10 m.
    tolerance = 1e-12 if method == "linear" else 1e-9
    assert np.abs(surface.values[inside] - expected[inside]).max() < tolerance


def test_grid_layout_coords_and_attrs():
    points = np.array([[0.0, 0.0, 0.0], [0.010, 0.0, 0.0], [0.0, 0.004, 0.0], [0.010, 0.004, 0.0]])
    surface = grid_surface(points, step=1e-3)
    assert surface.dims == ("y", "x")
    np.testing.assert_allclose(surface.x.values, np.arange(11) * 1e-3, atol=1e-18)
    np.testing.assert_allclose(surface.y.values, np.arange(5) * 1e-3, atol=1e-18)
    assert surface.attrs["units"] == "m" and surface.attrs["long_name"] == "surface height"
    assert surface.attrs["grid_step_m"] == 1e-3 and surface.attrs["method"] == "linear"
    for axis in ("x", "y"):
        assert surface[axis].attrs["units"] == "m" and surface[axis].attrs["long_name"]
    # rectangle corners are data points: the whole grid lies in the hull, flat -> zeros
    assert np.isfinite(surface.values).all() and not surface.values.any()


def test_nan_outside_convex_hull_for_every_method():
    # triangle (0,0), (10,0), (0,10) mm: nodes with x + y > 10 mm are outside
    points = np.array([[0.0, 0.0, 1.0], [0.01, 0.0, 2.0], [0.0, 0.01, 3.0]])
    for method in ("linear", "nearest", "cubic"):
        surface = grid_surface(points, step=1e-3, method=method)
        x, y = np.meshgrid(surface.x.values, surface.y.values)
        outside = x + y > 0.01 + 1e-12
        strictly_inside = x + y < 0.01 - 1e-12
        assert np.isnan(surface.values[outside]).all(), method
        assert np.isfinite(surface.values[strictly_inside]).all(), method


def test_nearest_takes_nearest_point_value():
    points = np.array([[0.0, 0.0, 1.0], [0.01, 0.0, 2.0], [0.0, 0.01, 3.0], [0.01, 0.01, 4.0]])
    surface = grid_surface(points, step=1e-3, method="nearest")
    assert surface.sel(x=0.002, y=0.001, method="nearest").item() == 1.0
    assert surface.sel(x=0.009, y=0.008, method="nearest").item() == 4.0


@pytest.mark.parametrize("method", ["linear", "cubic", "nearest"])
def test_matches_scipy_griddata(method):
    # few points: griddata's per-triangle LAPACK set-up can take ms per triangle
    # with a multi-threaded OpenBLAS on a busy machine
    xy = _cloud(300, seed=5)
    z = np.sin(xy[:, 0] * 300.0) * np.cos(xy[:, 1] * 200.0) * 1e-3
    surface = grid_surface(np.column_stack((xy, z)), step=1e-3, method=method)
    x, y = np.meshgrid(surface.x.values, surface.y.values)
    reference = griddata(xy, z, (x, y), method=method)
    inside = np.isfinite(surface.values)
    # linear/nearest: same triangles and weights, rounding only. cubic: the
    # Clough-Tocher nodal gradients come from an iterative solve (relative tol
    # 1e-6) whose sweep order follows the point order, which grid_surface
    # changes: |dz| <~ 1e-6 * |grad z| (~0.3) * triangle size (~1e-3 m) = 3e-10 m.
    tolerance = 1e-9 if method == "cubic" else 1e-15
    np.testing.assert_allclose(surface.values[inside], reference[inside], rtol=0, atol=tolerance)
    if method != "nearest":  # griddata's nearest does not mask the hull
        assert np.array_equal(np.isnan(surface.values), np.isnan(reference))


@pytest.mark.parametrize("kwargs,name", [
    ({"step": 0.0}, "step"), ({"step": -1e-3}, "step"), ({"step": np.nan}, "step"), ({"step": "fine"}, "step"),
    ({"step": 0.05}, "step"), ({"step": 1e-7}, "step"), ({"method": "spline"}, "method"),
])
def test_grid_bad_parameters(kwargs, name):
    with pytest.raises(ProfileInputError, match=f"^{name}:"):
        grid_surface(_plane_points(), **kwargs)


def test_grid_collinear_points():
    points = np.column_stack((np.linspace(0, 0.01, 10), np.linspace(0, 0.02, 10), np.zeros(10)))
    with pytest.raises(ProfileInputError, match="one line"):
        grid_surface(points, step=1e-3)


def _clustered_cloud():
    # a dense cluster beside a sparse region, plus a long thin fan at the hull:
    # nodes there have triangles whose corners are not among their nearest points
    rng = np.random.default_rng(9)
    dense = rng.uniform([0.0, 0.0], [0.01, 0.02], (6000, 2))
    sparse = rng.uniform([0.01, 0.0], [0.03, 0.02], (60, 2))
    fan = np.column_stack((np.linspace(0.0, 0.03, 25), -0.004 + 1e-4 * rng.random(25)))
    return np.concatenate((dense, sparse, fan))


def _jittered_grid_cloud():
    rng = np.random.default_rng(4)
    x, y = np.meshgrid(np.arange(0.0, 0.02, 1.6e-4), np.arange(0.0, 0.02, 1.6e-4))
    xy = np.column_stack((x.ravel(), y.ravel()))
    return xy + rng.uniform(-0.35, 0.35, xy.shape) * 1.6e-4


@pytest.mark.parametrize("cloud", ["dense", "clustered", "jittered"])
def test_linear_equals_interpolation_on_full_delaunay(cloud):
    import matplotlib.tri as mtri

    xy = {"dense": lambda: _cloud(20_000, seed=8, side=0.02), "clustered": _clustered_cloud,
          "jittered": _jittered_grid_cloud}[cloud]()
    z = np.sin(xy[:, 0] * 500.0) * np.cos(xy[:, 1] * 300.0) * 1e-3 + 0.2 * xy[:, 0]
    surface = grid_surface(np.column_stack((xy, z)), step=0.5e-3)
    x, y = np.meshgrid(surface.x.values, surface.y.values)
    # reference: matplotlib's Delaunay (Qhull) + linear interpolation, independent
    # of profiles.surface (and of scipy's slow barycentric set-up)
    triangulation = mtri.Triangulation(xy[:, 0], xy[:, 1])
    reference = np.ma.filled(mtri.LinearTriInterpolator(triangulation, z)(x, y), np.nan)
    # same Delaunay triangles (random points: no co-circular ties); the weights
    # are computed differently (matplotlib fits a plane per triangle), so only
    # rounding: 1e-16 m = 2e-14 relative to heights of ~5e-3 m. A different
    # triangle would give differences of order 1e-6 m here.
    assert np.array_equal(np.isnan(surface.values), np.isnan(reference))
    np.testing.assert_allclose(surface.values, reference, rtol=0, atol=1e-16, equal_nan=True)
