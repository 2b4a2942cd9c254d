"""Geometry of the synthetic profiles and surfaces (exact construction checks and seeding)."""

import math

import numpy as np
import pytest

from profiles.errors import ProfileInputError
from profiles.synthetic import (
    brownian_profile,
    koch_curve,
    sawtooth,
    self_affine_profile,
    self_affine_surface,
    sinusoid,
)


@pytest.mark.parametrize("angle", [5.0, 20.0, 45.0])
def test_isosceles_sawtooth_vertices(angle):
    x, z = sawtooth(angle, tooth_length=0.01, n_teeth=4)
    assert x.shape == z.shape == (9,)
    np.testing.assert_allclose(x, 0.005 * np.arange(9), rtol=0, atol=1e-15)
    height = 0.005 * math.tan(math.radians(angle))
    np.testing.assert_allclose(z[1::2], height, rtol=1e-15)
    np.testing.assert_array_equal(z[0::2], 0.0)


def test_right_sawtooth_rise_and_drop():
    x, z = sawtooth(30.0, tooth_length=0.01, n_teeth=3, kind="right", drop_width=1e-5)
    assert np.all(np.diff(x) > 0)
    # Rising flank over 10 mm - 0.01 mm at exactly 30 degrees, then a drop 0.01 mm wide.
    np.testing.assert_allclose(x[1::2], 0.01 * np.arange(3) + 0.01 - 1e-5, rtol=1e-14)
    np.testing.assert_allclose(np.diff(z)[0::2] / np.diff(x)[0::2], math.tan(math.radians(30.0)), rtol=1e-12)
    np.testing.assert_array_equal(z[0::2], 0.0)


def test_sawtooth_resampled_hits_vertices():
    x, z = sawtooth(20.0, tooth_length=0.01, n_teeth=2, step=1e-3)
    assert x.size == 21
    np.testing.assert_allclose(np.diff(x), 1e-3, rtol=1e-12)
    np.testing.assert_allclose(z[5], 0.005 * math.tan(math.radians(20.0)), rtol=1e-12)
    np.testing.assert_allclose(z[10], 0.0, atol=1e-18)


def test_sinusoid_values():
    x, z = sinusoid(1e-3, 20e-3, 0.1, 0.5e-3)
    assert x.size == 201
    np.testing.assert_allclose(x[-1], 0.1, rtol=1e-14)
    np.testing.assert_allclose(z, 1e-3 * np.sin(2 * np.pi * x / 20e-3), rtol=0, atol=1e-18)


@pytest.mark.parametrize("generation", [0, 1, 3, 5])
def test_koch_curve_lengths(generation):
    x, z = koch_curve(generation, length=2.0)
    assert x.size == 4**generation + 1
    segments = np.hypot(np.diff(x), np.diff(z))
    # Every segment has length L / 3^g; total length L (4/3)^g; ends at (L, 0); never below z = 0.
    np.testing.assert_allclose(segments, 2.0 / 3**generation, rtol=1e-9)
    assert segments.sum() == pytest.approx(2.0 * (4 / 3) ** generation, rel=1e-12)
    assert (x[0], z[0], x[-1], z[-1]) == (0.0, 0.0, 2.0, 0.0)
    assert z.min() > -1e-12
    if generation == 1:
        assert z.max() == pytest.approx(2.0 / 3 * math.sqrt(3) / 2, rel=1e-12)


def test_self_affine_profile_rms_seed_and_shape():
    x, z = self_affine_profile(1000, 2e-4, 0.7, 1.5e-3, seed=3)
    assert x.shape == z.shape == (1000,)
    np.testing.assert_allclose(np.diff(x), 2e-4, rtol=1e-12)
    assert np.mean(z) == pytest.approx(0.0, abs=1e-15)
    assert np.sqrt(np.mean(z * z)) == pytest.approx(1.5e-3, rel=1e-12)
    _, again = self_affine_profile(1000, 2e-4, 0.7, 1.5e-3, seed=3)
    _, other = self_affine_profile(1000, 2e-4, 0.7, 1.5e-3, seed=4)
    np.testing.assert_array_equal(z, again)  # bit-identical for the same seed
    assert not np.allclose(z, other)


def test_fgn_increments_have_the_fbm_correlation():
    # The lag-1 correlation of fGn increments is 2^(2H-1) - 1 exactly (Mandelbrot & Van Ness 1968);
    # over 8 seeds x 8191 increments its sampling standard deviation is about 0.004.
    for hurst in (0.3, 0.8):
        expected = 2 ** (2 * hurst - 1) - 1
        estimates = []
        for seed in range(8):
            _, z = self_affine_profile(8192, 1e-4, hurst, 1e-3, seed)
            d = np.diff(z)
            estimates.append(np.corrcoef(d[:-1], d[1:])[0, 1])
        assert np.mean(estimates) == pytest.approx(expected, abs=0.02)


def test_self_affine_surface_shape_rms_seed():
    z = self_affine_surface(64, 48, 1e-4, 0.6, 2e-3, 11)
    assert z.shape == (48, 64)
    assert z.dtype == np.float64
    assert np.sqrt(np.mean(z * z)) == pytest.approx(2e-3, rel=1e-12)
    np.testing.assert_array_equal(z, self_affine_surface(64, 48, 1e-4, 0.6, 2e-3, 11))
    assert not np.allclose(z, self_affine_surface(64, 48, 1e-4, 0.6, 2e-3, 12))
    # Not periodic: the window of a twice larger synthesis grid does not wrap around.
    assert abs(np.corrcoef(z[:, 0], z[:, -1])[0, 1]) < 0.9


def test_brownian_profile_increments():
    x, z = brownian_profile(20000, 1e-3, 5, increment_std=2e-4)
    assert z[0] == 0.0
    d = np.diff(z)
    # Sample std of 19999 Gaussian increments: relative sampling error ~ 0.5 %, 3 % is > 5 sigma.
    assert np.std(d) == pytest.approx(2e-4, rel=0.03)
    np.testing.assert_array_equal(z, brownian_profile(20000, 1e-3, 5, increment_std=2e-4)[1])


@pytest.mark.parametrize(
    "call",
    [
        lambda: sawtooth(90.0),
        lambda: sawtooth(-1.0),
        lambda: sawtooth(20.0, kind="square"),
        lambda: sawtooth(20.0, n_teeth=0),
        lambda: sawtooth(20.0, kind="right", drop_width=0.02),
        lambda: sinusoid(1e-3, 0.0, 0.1, 1e-3),
        lambda: sinusoid(1e-3, 0.02, 0.1, 0.1),
        lambda: koch_curve(-1),
        lambda: koch_curve(2.5),
        lambda: self_affine_profile(100, 1e-4, 1.0, 1e-3, 0),
        lambda: self_affine_profile(2, 1e-4, 0.5, 1e-3, 0),
        lambda: self_affine_profile(100, 1e-4, 0.5, 1e-3, None),
        lambda: self_affine_surface(10, 10, -1e-4, 0.5, 1e-3, 0),
        lambda: brownian_profile(100, float("nan"), 0),
    ],
)
def test_bad_parameters_raise(call):
    with pytest.raises(ProfileInputError):
        call()
