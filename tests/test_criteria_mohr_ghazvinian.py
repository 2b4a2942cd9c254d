"""Mohr–Coulomb (direct and fitted) and Ghazvinian et al. (2012) against values computed by hand.

The decimal values below were worked out on paper (tangent from tan of the whole degree plus
sec^2 times the remainder in radians), not by running the code; tolerances are stated per test.
"""
import math

import numpy as np
import pytest

from profiles.criteria import (
    fit_mohr_coulomb,
    ghazvinian_shear_strength,
    mohr_coulomb_shear_strength,
)
from profiles.errors import ProfileInputError

MPA = 1e6


def test_mohr_coulomb_hand_values():
    # c = 0.5 MPa, phi = 30 deg, sigma_n = 2 MPa: 0.5 + 2 * 0.577350 = 1.654701 MPa (tan 30 = 1/sqrt 3).
    assert mohr_coulomb_shear_strength(2 * MPA, 30.0, 0.5 * MPA) == pytest.approx(1.654701 * MPA, rel=1e-6)
    # reduced criterion (thesis Eq. 2.11): phi = 45 deg -> tau = sigma_n exactly (to rounding)
    assert mohr_coulomb_shear_strength(3 * MPA, 45.0) == pytest.approx(3 * MPA, rel=1e-15)
    values = mohr_coulomb_shear_strength(np.array([0.0, 1.0]) * MPA, 30.0, 0.5 * MPA)
    assert values.shape == (2,) and values[0] == 0.5 * MPA


def test_fit_mohr_coulomb_hand_values():
    # collinear: (1, 1.2), (2, 1.9), (3, 2.6) MPa -> slope 0.7, c = 0.5 MPa, phi = atan 0.7 = 34.9920 deg
    c, phi = fit_mohr_coulomb(np.array([1.0, 2.0, 3.0]) * MPA, np.array([1.2, 1.9, 2.6]) * MPA)
    assert c == pytest.approx(0.5 * MPA, rel=1e-9)
    assert phi == pytest.approx(34.9920, abs=5e-5)
    # least squares by hand: (1, 1), (2, 2), (3, 2.5): Sxy = 1.5, Sxx = 2 -> slope 0.75 (3-4-5: 36.8699 deg),
    # c = 11/6 - 0.75 * 2 = 1/3 MPa; a nan pair (failed run) is left out
    c, phi = fit_mohr_coulomb([1 * MPA, 2 * MPA, 3 * MPA, 4 * MPA], [1 * MPA, 2 * MPA, 2.5 * MPA, np.nan])
    assert c == pytest.approx(MPA / 3, rel=1e-9)
    assert phi == pytest.approx(36.8699, abs=5e-5)
    # fewer than two distinct normal stresses: undefined
    assert all(math.isnan(v) for v in fit_mohr_coulomb([1 * MPA, 1 * MPA], [0.6 * MPA, 0.7 * MPA]))


def test_ghazvinian_hand_values():
    # sigma_n 1 MPa, sigma_t 10 MPa (x = 10), JRC 10, phi_b 30: a = 19.4 + 0.374 + 10 = 29.774,
    # angle = 30 + 29.774 * 10/11 = 57.06727 deg, tan = 1.539865 + 3.37118 * 0.0011741 = 1.54382.
    tau = ghazvinian_shear_strength(1 * MPA, 10 * MPA, 10.0, 30.0)
    assert tau == pytest.approx(1.54382 * MPA, rel=1e-5)  # 6 figures worked by hand
    # sigma_n 2 MPa, sigma_t 1 MPa (x = 0.5), JRC 5, phi_b 31.4: a = 19.4 + 7.48 + 5 = 31.88,
    # angle = 31.4 + 31.88 / 3 = 42.02667 deg, tan = 0.900404 + 1.810728 * 4.6542e-4 = 0.901247 -> 1.80249 MPa.
    tau = ghazvinian_shear_strength(2 * MPA, 1 * MPA, 5.0, 31.4)
    assert tau == pytest.approx(1.80249 * MPA, rel=1e-5)
    # arrays broadcast; the closed form written out term by term, exact to rounding (1e-12)
    sigma = np.array([0.5, 1.0, 4.0]) * MPA
    x = 8 * MPA / sigma
    expected = sigma * np.tan(np.radians(31.0 + (19.4 + 3.74 / x + 12.0) * x / (1 + x)))
    np.testing.assert_allclose(ghazvinian_shear_strength(sigma, 8 * MPA, 12.0, 31.0), expected, rtol=1e-12)


def test_ghazvinian_limits():
    # added angle -> 19.4 + JRC as sigma_t / sigma_n -> infinity and -> 3.74 deg as it -> 0 (1e-5 deg: x = 1e7)
    for jrc in (0.0, 8.0):
        angle = math.degrees(math.atan(ghazvinian_shear_strength(1.0, 1e7, jrc, 30.0)))
        assert angle - 30.0 == pytest.approx(19.4 + jrc, abs=1e-5)
    angle = math.degrees(math.atan(ghazvinian_shear_strength(1e7, 1.0, 8.0, 30.0) / 1e7))
    assert angle - 30.0 == pytest.approx(3.74, abs=1e-5)
    # the total angle is capped at 70 deg (JRC beyond 20): tau = sigma_n tan 70 deg = 2.747477 sigma_n
    assert ghazvinian_shear_strength(1 * MPA, 1e3 * MPA, 40.0, 30.0) == pytest.approx(2.747477 * MPA, rel=1e-6)


@pytest.mark.parametrize("call, name", [
    (lambda: mohr_coulomb_shear_strength(-1.0, 30.0), "normal_stress"),
    (lambda: mohr_coulomb_shear_strength(1.0, 90.0), "friction_deg"),
    (lambda: mohr_coulomb_shear_strength(1.0, 30.0, -1.0), "cohesion"),
    (lambda: mohr_coulomb_shear_strength("x", 30.0), "normal_stress"),
    (lambda: fit_mohr_coulomb([1.0, 2.0], [1.0]), "equal lengths"),
    (lambda: ghazvinian_shear_strength(0.0, 1.0, 10.0, 30.0), "normal_stress"),
    (lambda: ghazvinian_shear_strength(1.0, -1.0, 10.0, 30.0), "tensile_strength"),
    (lambda: ghazvinian_shear_strength(1.0, 1.0, -1.0, 30.0), "jrc"),
    (lambda: ghazvinian_shear_strength(1.0, 1.0, 10.0, -1.0), "basic_friction_deg"),
    (lambda: ghazvinian_shear_strength(1.0, 1.0, 10.0, 30.0, max_angle_deg=90.0), "max_angle_deg"),
    (lambda: ghazvinian_shear_strength(float("inf"), 1.0, 10.0, 30.0), "normal_stress"),
])
def test_bad_input_names_the_parameter(call, name):
    with pytest.raises(ProfileInputError, match=name):
        call()
