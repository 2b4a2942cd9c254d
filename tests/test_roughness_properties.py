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


# --------------------------------------------------------------------------- readers on any input
# The scan reader and the profile CSV reader face files of every flavour: whatever the bytes, the
# only exception they may raise is the documented ProfileInputError (a UserWarning for merged
# duplicate points is allowed). Files are written into one module-scoped folder (hypothesis runs
# many examples per test function, so pytest's function-scoped tmp_path does not fit).
# JOINTLAB_HYPOTHESIS_RANDOM=1 draws fresh examples (a one-off wider search; CI stays reproducible).
READER_SETTINGS = settings(
    max_examples=int(os.environ.get("JOINTLAB_HYPOTHESIS_EXAMPLES", "40")),
    derandomize=os.environ.get("JOINTLAB_HYPOTHESIS_RANDOM") != "1", database=None, deadline=None,
    suppress_health_check=[HealthCheck.too_slow])
SCAN_SUFFIXES = (".txt", ".xyz", ".csv", ".asc", ".dat", ".stl", ".ply", ".obj")


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("readers")


def _only_profile_input_errors(call):
    """Run ``call``; return its result, or None for a ProfileInputError (any other error fails)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            return call()
        except ProfileInputError as error:
            assert str(error), "a ProfileInputError must say what was wrong"
            return None


# tokens a scanner export (or a mistaken file) may contain
number_text = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10**6, max_value=10**6).map(str),
    st.from_regex(r"-?\d{1,3},\d{1,4}", fullmatch=True),            # decimal comma
    st.from_regex(r"-?\d{1,3}\.\d{1,6}[eE][+-]?\d{1,3}", fullmatch=True),
)
word_text = st.sampled_from(["x", "Y", "z[mm]", "intensity", "nan", "inf", "-inf", "NaN", "1_0", "0x1f", "", "µm",
                             "#", "# comment", "1e", ".", "-", "+", "e5", "1.2.3"])
token = st.one_of(number_text, number_text, number_text, word_text)
separator = st.sampled_from([" ", "  ", "\t", ",", ";", ", ", " ;", ""])


@st.composite
def scan_text(draw):
    """Lines of tokens joined by one or several delimiters; blank, comment and header lines."""
    lines = []
    for _ in range(draw(st.integers(min_value=0, max_value=30))):
        tokens = draw(st.lists(token, min_size=0, max_size=6))
        sep = draw(separator)
        line = sep.join(tokens) if draw(st.booleans()) else "".join(t + draw(separator) for t in tokens)
        lines.append(line)
    ending = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    return ending.join(lines) + draw(st.sampled_from(["", ending]))


@READER_SETTINGS
@given(st.binary(max_size=3000), st.sampled_from(SCAN_SUFFIXES))
def test_read_scan_any_bytes(scratch, raw, suffix):
    from profiles.io import read_scan

    path = scratch / f"bytes{suffix}"
    path.write_bytes(raw)
    points = _only_profile_input_errors(lambda: read_scan(path))
    if points is not None:
        assert points.ndim == 2 and points.shape[1] == 3 and points.shape[0] >= 3
        assert np.all(np.isfinite(points))


@READER_SETTINGS
@given(scan_text(), st.sampled_from([".txt", ".csv"]), st.sampled_from([None, ",", ";", "\t"]),
       st.sampled_from(["mm", "m", "in"]))
def test_read_scan_any_lines(scratch, text, suffix, delimiter, units):
    from profiles.io import read_scan

    path = scratch / f"lines{suffix}"
    path.write_text(text, encoding="utf-8")
    points = _only_profile_input_errors(lambda: read_scan(path, delimiter=delimiter, units=units))
    if points is not None:
        assert points.shape[1] == 3 and points.shape[0] >= 3 and np.all(np.isfinite(points))


@st.composite
def scan_points(draw):
    """3-40 finite points with distinct (x, y), not all on one line, in mm."""
    n = draw(st.integers(min_value=3, max_value=40))
    coordinate = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
    xy = draw(st.lists(st.tuples(coordinate, coordinate), min_size=n, max_size=n, unique=True))
    z = draw(st.lists(coordinate, min_size=n, max_size=n))
    points = np.column_stack((np.asarray(xy, dtype=float), np.asarray(z, dtype=float)))
    centred = points[:, :2] - points[:, :2].mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    assume(singular[0] > 0 and singular[1] > 1e-6 * singular[0])
    return points


@READER_SETTINGS
@given(scan_points(), st.sampled_from([" ", "\t", ",", ";", " ; "]), st.booleans())
def test_read_scan_round_trip(scratch, points, delimiter, header):
    # Written with repr (the shortest text that reads back to the same double), the file reads
    # back to the same numbers times 1e-3 (mm -> m), bit for bit, in the file's order.
    from profiles.io import read_scan

    path = scratch / "round_trip.txt"
    lines = (["# exported points", "X Y Z"] if header else []) + [
        delimiter.join(repr(float(v)) for v in row) for row in points]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    read = read_scan(path)
    np.testing.assert_array_equal(read, points * 1e-3)


@READER_SETTINGS
@given(st.one_of(scan_text(), st.binary(max_size=2000)))
def test_read_profile_csv_any_input(scratch, content):
    from profiles.tables import read_profile_csv

    path = scratch / "profile.csv"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    result = _only_profile_input_errors(lambda: read_profile_csv(path))
    if result is not None:
        x, z = result
        assert x.size == z.size >= 3 and np.all(np.diff(x) > 0)
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(z))


@SETTINGS
@given(profiles(), st.sampled_from([1e-3, 1e3, 0.0254, 7.0]))
def test_unit_change_leaves_dimensionless_roughness(profile, factor):
    # Scaling x and z by the same factor (a change of length unit, e.g. mm -> m) keeps every
    # slope, so Z2, Rp and the inclination angles stay the same up to the rounding of one
    # multiplication per coordinate (1e-9 relative / 1e-9 deg is far above it).
    x, z = profile
    xs, zs = factor * x, factor * z
    assert rough.z2(xs, zs) == pytest.approx(rough.z2(x, z), rel=1e-9, abs=1e-12)
    assert rough.rp(xs, zs) == pytest.approx(rough.rp(x, z), rel=1e-9)
    for direction in (1, -1):
        a, b = rough.inclination_stats(x, z, direction), rough.inclination_stats(xs, zs, direction)
        for key in ("imax", "iavg", "imax_both", "iavg_both"):
            assert b[key] == pytest.approx(a[key], rel=1e-9, abs=1e-9), key
