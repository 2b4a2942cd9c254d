"""Hurst exponents: numerically-zero scales dropped, minimum points and scales, physical bounds, fit quality."""

from __future__ import annotations

import math

import numpy as np
import pytest

from profiles.roughness import (MIN_HURST_POINTS, MIN_HURST_SCALES, fractal_dimension_divider,
                                hurst_roughness_length, hurst_variogram, profile_roughness)
from profiles.synthetic import sawtooth, self_affine_profile


@pytest.mark.parametrize("hurst", [0.3, 0.5, 0.8])
def test_exact_fbm_hurst_and_fit_quality(hurst):
    x, z = self_affine_profile(4001, 0.05e-3, hurst, 0.5e-3, 1)
    result = hurst_variogram(x, z)
    # exact fBm: gamma = K h^(2H) in expectation; one sample of 4000 steps gives |bias| <~ 0.02
    assert result["hurst"] == pytest.approx(hurst, abs=0.03)
    assert result["dimension"] == pytest.approx(2.0 - result["hurst"], abs=1e-15)
    assert result["r_squared"] > 0.98 and result["n_scales"] >= MIN_HURST_SCALES and result["reason"] == ""
    assert result["fit_range_m"][0] == pytest.approx(0.05e-3) and result["fit_range_m"][1] <= 0.1 * 0.2


def test_periodic_profile_drops_zero_lags():
    # teeth of 1 mm sampled at 0.05 mm: at lags of 1, 2, ... mm the increments vanish exactly
    # (gamma is rounding noise, ~1e-32 of the height range squared); such lags are dropped
    x, z = sawtooth(20.0, tooth_length=1e-3, n_teeth=60, step=0.05e-3)
    result = hurst_variogram(x, z)
    gamma = result["variogram"]
    lags = np.rint(result["lags_m"] / 0.05e-3).astype(int)
    assert np.any(lags % 20 == 0)
    assert np.all(gamma[lags % 20 == 0] < 1e-25 * np.max(gamma))
    assert result["n_scales"] == np.count_nonzero(lags % 20 != 0)
    assert (0.0 < result["hurst"] <= 1.0) or (math.isnan(result["hurst"]) and result["reason"])


@pytest.mark.parametrize("segments", [5, 7, 20])
def test_short_profiles_give_nan_with_a_reason(segments):
    x, z = self_affine_profile(segments + 1, 1e-3, 0.7, 0.3e-3, 2)
    for function in (hurst_variogram, hurst_roughness_length):
        result = function(x, z)
        assert math.isnan(result["hurst"]) and math.isnan(result["dimension"])
        assert f"at least {MIN_HURST_POINTS}" in result["reason"]
    row = profile_roughness(x, z)
    assert math.isnan(row["hurst_exponent"]) and math.isnan(row["fractal_dimension_variogram"])


def test_hurst_outside_physical_bounds_is_nan():
    # a smooth profile (a sine sampled finely) has gamma ~ h^2 at small lags: H -> 1, and the
    # roughness-length estimate of a straight-piece sawtooth exceeds 1: nan, raw value kept
    x, z = sawtooth(20.0, step=0.05e-3)
    result = hurst_roughness_length(x, z)
    assert result["hurst_raw"] > 1.0
    assert math.isnan(result["hurst"]) and "outside the physical range" in result["reason"]


def test_flat_profile_has_no_hurst():
    x = np.arange(101) * 1e-3
    result = hurst_variogram(x, np.zeros_like(x))
    assert math.isnan(result["hurst"]) and result["reason"] == "flat profile"


def test_variogram_dimension_is_unit_free_while_divider_is_not():
    # D = 2 - H does not change when the heights are exaggerated; the divider dimension does
    x, z = self_affine_profile(4001, 0.05e-3, 0.3, 0.5e-3, 1)
    row_m = profile_roughness(x, z)
    row_x10 = profile_roughness(x, 10.0 * z, step=0.05e-3)
    assert row_x10["fractal_dimension_variogram"] == pytest.approx(row_m["fractal_dimension_variogram"], abs=1e-12)
    divider = fractal_dimension_divider(x, z)["dimension"]
    divider_x10 = fractal_dimension_divider(x, 10.0 * z)["dimension"]
    assert divider < 1.05 and divider_x10 > divider + 0.1
    assert row_m["hurst_r2"] > 0.98 and row_m["hurst_n_lags"] >= MIN_HURST_SCALES
