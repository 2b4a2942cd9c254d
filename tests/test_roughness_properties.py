"""Property-based tests (hypothesis) of the roughness API: robustness and invariances."""

import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from profiles import roughness as rough
from profiles.errors import ProfileInputError

# More examples for a deeper one-off search: JOINTLAB_HYPOTHESIS_EXAMPLES=1000 pytest ...
SETTINGS = settings(
    max_examples=int(os.environ.get("JOINTLAB_HYPOTHESIS_EXAMPLES", "60")),
    derandomize=True,  # reproducible CI, like the rest of the suite
    deadline=None, suppress_health_check=[HealthCheck.too_slow])

ALL_FUNCTIONS = [
    rough.z2,
    rough.rp,
    rough.structure_function,
    rough.ra,
    rough.rq,
    rough.peak_to_valley,
    rough.inclination_stats,
    lambda x, z: rough.inclination_stats(x, z, -1),
    rough.theta_max_c1,
    rough.fractal_dimension_divider,
    rough.hurst_variogram,
    rough.hurst_roughness_length,
    rough.profile_roughness,
]

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
any_list = st.lists(any_float, min_size=0, max_size=24)


@st.composite
def increasing_x(draw, min_size=0, max_size=24):
    """Strictly increasing x of any magnitude (often valid, sometimes overflowing)."""
    start = draw(st.floats(min_value=-1e300, max_value=1e300))
    steps = draw(st.lists(st.floats(min_value=5e-324, max_value=1e300), min_size=min_size, max_size=max_size))
    with np.errstate(over="ignore"):
        return list(start + np.concatenate(([0.0], np.cumsum(steps))))


@st.composite
def any_profile(draw):
    if draw(st.booleans()):
        return draw(any_list), draw(any_list)
    x = draw(increasing_x())
    z = draw(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=len(x), max_size=len(x)))
    return x, z


@SETTINGS
@given(any_profile())
def test_only_profile_input_errors(profile):
    x, z = profile
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # overflow RuntimeWarnings and RegressionStepWarning are allowed
        for func in ALL_FUNCTIONS:
            try:
                func(x, z)
            except ProfileInputError:
                pass


# --------------------------------------------------------------------------- realistic profiles
@st.composite
def profiles(draw, uniform=None):
    """Uniform (or jittered) profiles, 3-80 points, step 0.01-10 mm, heights within ±20 mm."""
    n = draw(st.integers(min_value=3, max_value=80))
    step = draw(st.floats(min_value=1e-5, max_value=1e-2))
    is_uniform = draw(st.booleans()) if uniform is None else uniform
    if is_uniform:
        x = step * np.arange(n, dtype=float)
    else:
        jitter = draw(st.lists(st.floats(min_value=0.2, max_value=1.8), min_size=n - 1, max_size=n - 1))
        x = np.concatenate(([0.0], np.cumsum(step * np.asarray(jitter))))
    # Heights on a 1 nm grid (far finer than any scan): a height step below the rounding of
    # z + shift (~1e-16 m) would flip a facet between "facing" and "flat" under a shift.
    nanometres = draw(st.lists(st.integers(min_value=-20_000_000, max_value=20_000_000), min_size=n, max_size=n))
    return x, np.asarray(nanometres, dtype=float) * 1e-9


def _quiet(func, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rough.RegressionStepWarning)
        return func(*args, **kwargs)


def _near_threshold(x, z, direction, n_thresholds=100):
    """True if a facing angle lies (to 1e-6 relative) on a fit threshold of theta_max_c1: the
    survival function is a step function there, so rounding may legitimately move the fit."""
    theta = direction * np.degrees(np.arctan2(np.diff(z), np.diff(x)))
    facing = theta[theta > 0]
    if facing.size == 0:
        return False
    grid = facing.max() * np.arange(n_thresholds) / n_thresholds
    return bool(np.any(np.abs(facing[:, None] - grid[None, :]) <= 1e-6 * facing.max()))


SCALARS = ["z2", "rp", "ra", "rq", "peak_to_valley"]


@SETTINGS
@given(profiles(), st.floats(min_value=-10.0, max_value=10.0), st.floats(min_value=-1.0, max_value=1.0))
def test_shift_invariance(profile, shift_x, shift_z):
    # Adding constants changes the differences only by rounding (≤ ~1e-15 m on Δx ≥ 2e-6 m),
    # so 1e-6 relative / 1e-9 deg absolute tolerances hold with a wide margin.
    x, z = profile
    xs, zs = x + shift_x, z + shift_z
    assume(np.all(np.diff(xs) > 0))
    for name in SCALARS:
        func = getattr(rough, name)
        assert func(xs, zs) == pytest.approx(func(x, z), rel=1e-6, abs=1e-12), name
    for direction in (1, -1):
        a = rough.inclination_stats(x, z, direction)
        b = rough.inclination_stats(xs, zs, direction)
        for key in ("imax", "iavg", "imax_both", "iavg_both", "sigma_i"):
            assert b[key] == pytest.approx(a[key], rel=1e-6, abs=1e-6), key
        ta = rough.theta_max_c1(x, z, direction)
        tb = rough.theta_max_c1(xs, zs, direction)
        assert tb["theta_max_deg"] == pytest.approx(ta["theta_max_deg"], rel=1e-6, abs=1e-6)
        assert tb["l0"] == pytest.approx(ta["l0"], rel=1e-6, abs=1e-9)
        if not (_near_threshold(x, z, direction) or _near_threshold(xs, zs, direction)):
            assert tb["theta_max_c1_deg"] == pytest.approx(ta["theta_max_c1_deg"], rel=1e-4, abs=1e-6)


@SETTINGS
@given(profiles(), st.floats(min_value=1e-3, max_value=1e3))
def test_z2_scales_with_vertical_exaggeration(profile, factor):
    x, z = profile
    assert rough.z2(x, factor * z) == pytest.approx(factor * rough.z2(x, z), rel=1e-12, abs=1e-300)
    assert rough.rq(x, factor * z) == pytest.approx(factor * rough.rq(x, z), rel=1e-12, abs=1e-300)
    assert rough.peak_to_valley(x, factor * z) == pytest.approx(factor * rough.peak_to_valley(x, z), rel=1e-12)
    # Inclinations grow with the exaggeration (monotone), Rp never drops below 1.
    if factor >= 1:
        assert rough.inclination_stats(x, factor * z)["iavg_both"] >= rough.inclination_stats(x, z)["iavg_both"] - 1e-9
    assert rough.rp(x, factor * z) >= 1.0 - 1e-12


@SETTINGS
@given(profiles())
def test_mirror_swaps_directions(profile):
    # Mirror x -> -x: a segment facing +x now faces -x. Negation is exact in floating point,
    # so only summation order differs (1e-9 relative).
    x, z = profile
    xm, zm = -x[::-1], z[::-1]
    plus, minus = rough.inclination_stats(x, z, +1), rough.inclination_stats(x, z, -1)
    mplus, mminus = rough.inclination_stats(xm, zm, +1), rough.inclination_stats(xm, zm, -1)
    for key in ("imax", "iavg"):
        assert mplus[key] == pytest.approx(minus[key], rel=1e-9, abs=1e-12)
        assert mminus[key] == pytest.approx(plus[key], rel=1e-9, abs=1e-12)
    for key in ("imax_both", "iavg_both", "sigma_i"):
        assert mplus[key] == pytest.approx(plus[key], rel=1e-9, abs=1e-12)
    assert rough.z2(xm, zm) == pytest.approx(rough.z2(x, z), rel=1e-12, abs=1e-300)
    for direction in (1, -1):
        a = rough.theta_max_c1(x, z, direction)
        b = rough.theta_max_c1(xm, zm, -direction)
        for key in ("theta_max_deg", "l0", "theta_max_c1_deg"):
            assert b[key] == pytest.approx(a[key], rel=1e-6, abs=1e-9), key


@SETTINGS
@given(profiles(uniform=True))
def test_profile_roughness_mirror_and_types(profile):
    x, z = profile
    out = _quiet(rough.profile_roughness, x, z)
    mirrored = _quiet(rough.profile_roughness, -x[::-1], z[::-1])
    assert tuple(out) == rough.ROUGHNESS_KEYS
    assert isinstance(out["n_segments"], int)
    assert all(isinstance(value, float) for key, value in out.items() if key != "n_segments")
    pairs = [("imax_deg", "imax_reverse_deg"), ("iavg_deg", "iavg_reverse_deg"),
             ("theta_max_c1_deg", "theta_max_c1_reverse_deg")]
    for forward, reverse in pairs:
        assert mirrored[forward] == pytest.approx(out[reverse], rel=1e-6, abs=1e-9)
        assert mirrored[reverse] == pytest.approx(out[forward], rel=1e-6, abs=1e-9)
    # Direction -1 on the original equals +1 on the mirror image.
    backwards = _quiet(rough.profile_roughness, x, z, direction=-1)
    assert backwards["imax_deg"] == pytest.approx(out["imax_reverse_deg"], rel=1e-12, abs=1e-12)
    # Bounds that hold for every profile.
    assert out["rp"] >= 1.0 - 1e-12
    assert 0.0 <= out["imax_deg"] <= out["imax_both_deg"] + 1e-12 < 90.0
    assert out["iavg_deg"] <= out["imax_deg"] + 1e-9
    assert 0.0 <= out["l0"] <= 1.0 + 1e-12
    assert out["theta_max_c1_deg"] <= out["theta_max_deg"] + 1e-9
    assert out["ra_mm"] <= out["rq_mm"] * (1 + 1e-12) + 1e-15  # mean |d| <= rms d


@SETTINGS
@given(profiles(uniform=True))
def test_structure_function_matches_z2(profile):
    x, z = profile
    step = (x[-1] - x[0]) / (x.size - 1)
    assert math.sqrt(rough.structure_function(x, z)) / step == pytest.approx(rough.z2(x, z), rel=1e-6)
