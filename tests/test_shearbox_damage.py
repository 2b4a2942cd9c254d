"""Crack classification against the joint profile (dem.shearbox.damage): exact geometric cases."""
import numpy as np
import pytest

from dem.errors import DEMInputError
from dem.shearbox.damage import classify_cracks, distance_to_profile
from dem.shearbox.sample import sawtooth_profile


def test_distance_to_profile_is_the_euclidean_distance_to_the_nearest_segment():
    px, pz = np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0])  # a 45-degree tent
    d, seg = distance_to_profile([0.0, 1.0, 2.0, 0.5, 1.5, 3.0], [1.0, 2.0, 0.0, 0.0, 0.0, 0.0], px, pz)
    np.testing.assert_allclose(d, [np.sqrt(0.5), 1.0, 0.0, np.sqrt(0.125), np.sqrt(0.125), 1.0], rtol=1e-12)
    np.testing.assert_array_equal(seg[[3, 4, 5]], [0, 1, 1])


def test_cracks_on_facing_facets_other_facets_and_bulk_are_counted():
    x, z = sawtooth_profile("isosceles", 20.0, n_teeth=3, length=0.060)
    rising = np.flatnonzero(np.diff(z) > 0)
    falling = np.flatnonzero(np.diff(z) < 0)
    # points 0.1 mm off the midpoints of two rising facets, of one falling facet, and 5 mm deep
    mid = lambda k: (0.5 * (x[k] + x[k + 1]), 0.5 * (z[k] + z[k + 1]))  # noqa: E731
    points = [mid(rising[0]), mid(rising[1]), mid(falling[0])]
    cx = [p[0] for p in points] + [0.03]
    cy = [p[1] - 1e-4 for p in points] + [-0.01]
    result = classify_cracks(cx, cy, x, z, band=1e-3)
    assert (result["facing"], result["other"], result["bulk"], result["cracks"]) == (2, 1, 1, 4)
    assert result["facing_fraction"] == pytest.approx(2 / 3)
    # isosceles teeth: half of the profile length rises in +x
    assert result["facing_length_fraction"] == pytest.approx(0.5, rel=1e-9)
    assert result["concentration"] == pytest.approx(4 / 3)


def test_no_cracks_and_bad_band():
    x, z = sawtooth_profile("right", 10.0, n_teeth=2, length=0.02)
    empty = classify_cracks([], [], x, z, band=1e-3)
    assert empty["cracks"] == 0 and np.isnan(empty["facing_fraction"])
    with pytest.raises(DEMInputError, match="band"):
        classify_cracks([0.0], [0.0], x, z, band=0.0)
