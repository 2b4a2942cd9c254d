"""profiles.io.read_scan: text flavours, meshes, units, and every bad-input case.

Oracles are exact: the numbers written to a file are known, so reading them
back must give them times the unit factor (to 1 ulp-level rounding: the
product x * 1e-3 of a decimal parsed to the nearest double).
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import trimesh

from profiles.errors import ProfileInputError
from profiles.io import read_scan

# A small non-degenerate cloud: 4 x 3 nodes with distinct heights, written with
# values exactly representable in decimal text.
GRID_X, GRID_Y = np.meshgrid([0.0, 1.5, 3.0, 4.5], [-2.0, 0.25, 2.5])
POINTS_MM = np.column_stack((GRID_X.ravel(), GRID_Y.ravel(),
                             (0.125 * GRID_X + 0.5 * GRID_Y + 7.0).ravel()))


def _lines(points, delimiter=" "):
    return [delimiter.join(f"{v:.6g}" for v in row) for row in points]


def _write(tmp_path, name, text, mode="w"):
    path = tmp_path / name
    if mode == "wb":
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def _assert_error(path, match, line=None, **kwargs):
    with pytest.raises(ProfileInputError) as info:
        read_scan(path, **kwargs)
    message = str(info.value)
    assert str(path) in message, message
    if line is not None:
        assert f"line {line}" in message, message
    assert re.search(match, message), message
    return message


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("delimiter,suffix", [(" ", ".xyz"), ("\t", ".txt"), (",", ".csv"),
                                              (", ", ".csv"), (";", ".asc"), ("   ", ".txt")])
def test_text_delimiters_round_trip(tmp_path, delimiter, suffix):
    path = _write(tmp_path, "scan" + suffix, "\n".join(_lines(POINTS_MM, delimiter)) + "\n")
    points = read_scan(path)
    assert points.dtype == np.float64 and points.shape == POINTS_MM.shape
    np.testing.assert_allclose(points, POINTS_MM * 1e-3, rtol=1e-15, atol=0)


def test_header_comments_blank_lines_and_trailing_comments(tmp_path):
    lines = _lines(POINTS_MM, ";")
    text = "\n".join(
        ["# exported by scanner 1.0", "ATS scan; units mm", "X;Y;Z", "# data follows", ""]
        + lines[:5] + ["# a comment in the middle", "   "] + [lines[5] + "  # trailing"] + lines[6:]
    )  # no newline at the end of the file
    points = read_scan(_write(tmp_path, "scan.csv", text))
    np.testing.assert_allclose(points, POINTS_MM * 1e-3, rtol=1e-15, atol=0)


def test_windows_line_endings(tmp_path):
    path = _write(tmp_path, "scan.txt", ("x y z\r\n" + "\r\n".join(_lines(POINTS_MM)) + "\r\n").encode(), "wb")
    np.testing.assert_allclose(read_scan(path), POINTS_MM * 1e-3, rtol=1e-15, atol=0)


def test_latin1_header_is_accepted(tmp_path):
    text = "x [\xb5m] y z\n" + "\n".join(_lines(POINTS_MM)) + "\n"
    path = _write(tmp_path, "scan.txt", text.encode("latin-1"), "wb")
    np.testing.assert_allclose(read_scan(path), POINTS_MM * 1e-3, rtol=1e-15, atol=0)


def test_extra_columns_and_column_choice(tmp_path):
    intensity = np.arange(len(POINTS_MM), dtype=float)
    table = np.column_stack((intensity, POINTS_MM[:, 2], POINTS_MM[:, 0], POINTS_MM[:, 1], intensity))
    path = _write(tmp_path, "scan.txt", "\n".join(_lines(table, ",")) + "\n")
    points = read_scan(path, columns=(2, 3, 1))
    np.testing.assert_allclose(points, POINTS_MM * 1e-3, rtol=1e-15, atol=0)


def test_explicit_delimiter(tmp_path):
    path = _write(tmp_path, "scan.txt", "\n".join(_lines(POINTS_MM, "|")) + "\n")
    np.testing.assert_allclose(read_scan(path, delimiter="|"), POINTS_MM * 1e-3, rtol=1e-15)


@pytest.mark.parametrize("units,factor", [("m", 1.0), ("mm", 1e-3), ("um", 1e-6), ("cm", 1e-2), ("in", 0.0254)])
def test_unit_conversion(tmp_path, units, factor):
    path = _write(tmp_path, "scan.txt", "\n".join(_lines(POINTS_MM)) + "\n")
    np.testing.assert_allclose(read_scan(path, units=units), POINTS_MM * factor, rtol=1e-15, atol=0)


def test_inch_is_exactly_25_4_mm(tmp_path):
    path = _write(tmp_path, "scan.txt", "0 0 0\n1 0 0\n0 1 1\n")
    points = read_scan(path, units="in")
    assert points[1, 0] == 0.0254 and points[2, 2] == 0.0254


def test_duplicate_xy_are_merged_with_mean_z_and_warning(tmp_path):
    text = "0 0 1\n1 0 2\n0 0 3\n0 1 4\n0 0 5\n1 0 2\n"
    path = _write(tmp_path, "dups.txt", text)
    with pytest.warns(UserWarning, match=r"dups\.txt.*3 duplicate") as record:
        points = read_scan(path, units="m")
    # one merge warning (heights of 1-5 m over a 1 m extent also give a ScanSizeWarning)
    assert sum("duplicate(s) removed" in str(r.message) for r in record) == 1
    assert points.shape == (3, 3)
    by_xy = {(x, y): z for x, y, z in points}
    assert by_xy == {(0.0, 0.0): 3.0, (1.0, 0.0): 2.0, (0.0, 1.0): 4.0}  # (1+3+5)/3, (2+2)/2


def test_no_warning_without_duplicates(tmp_path):
    path = _write(tmp_path, "scan.txt", "\n".join(_lines(POINTS_MM)) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_scan(path)


# --------------------------------------------------------------------------- meshes
def _grid_mesh():
    vertices = POINTS_MM.copy()
    faces = []
    nx = GRID_X.shape[1]
    for j in range(GRID_X.shape[0] - 1):
        for i in range(nx - 1):
            a = j * nx + i
            faces += [[a, a + 1, a + nx], [a + 1, a + nx + 1, a + nx]]
    return trimesh.Trimesh(vertices, np.array(faces), process=False)


def _sorted_rows(array):
    return array[np.lexsort((array[:, 2], array[:, 1], array[:, 0]))]


@pytest.mark.parametrize("suffix", [".stl", ".ply", ".obj"])
def test_mesh_round_trip_vertices_and_centroids(tmp_path, suffix):
    mesh = _grid_mesh()
    path = tmp_path / f"scan{suffix}"
    mesh.export(path)
    vertices = read_scan(path)
    # STL stores float32: compare at float32 resolution of values up to ~10 mm
    np.testing.assert_allclose(_sorted_rows(vertices), _sorted_rows(POINTS_MM * 1e-3), rtol=0, atol=1e-9)
    centroids = read_scan(path, mesh_points="centroids")
    expected = POINTS_MM[mesh.faces].mean(axis=1) * 1e-3  # centroid = mean of the 3 corners
    assert centroids.shape == expected.shape
    np.testing.assert_allclose(_sorted_rows(centroids), _sorted_rows(expected), rtol=0, atol=1e-9)


def test_point_cloud_ply(tmp_path):
    path = tmp_path / "cloud.ply"
    trimesh.PointCloud(POINTS_MM).export(path)
    np.testing.assert_allclose(_sorted_rows(read_scan(path)), _sorted_rows(POINTS_MM * 1e-3), atol=1e-12)
    _assert_error(path, "no facets|without facets", mesh_points="centroids")


@pytest.mark.parametrize("suffix,content", [
    (".stl", b"this is not an stl file at all"),
    (".ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n"),
    (".obj", b""),
])
def test_corrupt_mesh(tmp_path, suffix, content):
    path = _write(tmp_path, "bad" + suffix, content, "wb")
    _assert_error(path, "mesh")


# --------------------------------------------------------------------------- bad input
def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.txt"
    with pytest.raises(FileNotFoundError, match=re.escape(str(path))):
        read_scan(path)


def test_folder_instead_of_file(tmp_path):
    _assert_error(tmp_path, "folder")


@pytest.mark.parametrize("text", ["", "   \n\n\t\n"])
def test_empty_file(tmp_path, text):
    _assert_error(_write(tmp_path, "empty.txt", text), "empty")


def test_only_header_and_comments(tmp_path):
    _assert_error(_write(tmp_path, "head.txt", "x y z\n# nothing else\n"), "no data lines")


def test_non_numeric_token_is_quoted_with_line_and_column(tmp_path):
    lines = _lines(POINTS_MM)
    lines[4] = "1.0 abc 2.0"
    message = _assert_error(_write(tmp_path, "bad.txt", "x y z\n" + "\n".join(lines)), r"'abc'", line=6)
    assert "column 2" in message


def test_wrong_column_count_fewer(tmp_path):
    lines = _lines(POINTS_MM)
    lines[3] = "1.0 2.0"
    message = _assert_error(_write(tmp_path, "short.txt", "\n".join(lines)), "found 2 columns", line=4)
    assert "expected 3" in message


def test_wrong_column_count_more(tmp_path):
    lines = _lines(POINTS_MM)
    lines[7] = "1.0 2.0 3.0 4.0"
    _assert_error(_write(tmp_path, "long.txt", "\n".join(lines)), "found 4 columns", line=8)


def test_too_few_columns_for_requested_columns(tmp_path):
    path = _write(tmp_path, "three.txt", "\n".join(_lines(POINTS_MM)))
    _assert_error(path, r"at least 4 columns", line=1, columns=(0, 1, 3))


def test_header_in_the_middle_of_data(tmp_path):
    lines = _lines(POINTS_MM)
    text = "\n".join(["X Y Z"] + lines[:6] + ["X Y Z"] + lines[6:])
    _assert_error(_write(tmp_path, "twice.txt", text), "header line in the middle", line=8)


def test_decimal_commas_first_line(tmp_path):
    text = "1,5;2,3;0,7\n2,5;2,3;0,8\n1,5;3,3;0,9\n"
    _assert_error(_write(tmp_path, "comma.csv", text), "decimal comma", line=1)


def test_decimal_commas_whitespace_delimited(tmp_path):
    text = "x y z\n1,5 2,3 0,7\n2,5 2,3 0,8\n"
    _assert_error(_write(tmp_path, "comma.txt", text), "decimal comma", line=2)


def test_decimal_commas_later_line(tmp_path):
    lines = _lines(POINTS_MM, ";")
    lines[5] = "1,5;2,3;0,7"
    _assert_error(_write(tmp_path, "comma.csv", "\n".join(lines)), "decimal comma", line=6)


def test_mixed_delimiters_within_first_line(tmp_path):
    _assert_error(_write(tmp_path, "mixed.txt", "1;2,3\n"), "mixes delimiters", line=1)


def test_mixed_delimiters_between_lines(tmp_path):
    lines = _lines(POINTS_MM)
    lines[2] = "1,2,3"
    _assert_error(_write(tmp_path, "mixed.txt", "\n".join(lines)), "delimiter is whitespace", line=3)


@pytest.mark.parametrize("token", ["nan", "NaN", "inf", "-inf"])
def test_non_finite_values(tmp_path, token):
    lines = _lines(POINTS_MM)
    lines[9] = f"1.0 {token} 2.0"
    text = "# header comment\n" + "\n".join(lines[:3]) + "\n# comment\n\n" + "\n".join(lines[3:])
    # line 1 comment, lines 2-4 data 0-2, line 5 comment, line 6 blank, line 7 + k data 3 + k
    _assert_error(_write(tmp_path, "nan.txt", text), "non-finite", line=13)


def test_fewer_than_three_points(tmp_path):
    _assert_error(_write(tmp_path, "two.txt", "0 0 0\n1 1 1\n"), "2 distinct point")


def test_three_points_left_after_merging_duplicates_is_too_few(tmp_path):
    path = _write(tmp_path, "dup2.txt", "0 0 0\n0 0 1\n1 1 1\n")
    with pytest.warns(UserWarning):
        _assert_error(path, "2 distinct point")


def test_collinear_points(tmp_path):
    text = "\n".join(f"{t} {2 * t + 1} {t * t}" for t in range(10))
    _assert_error(_write(tmp_path, "line.txt", text), "on one line")


def test_binary_garbage(tmp_path):
    garbage = bytes(np.random.default_rng(3).integers(0, 256, 4000, dtype=np.uint8))
    _assert_error(_write(tmp_path, "garbage.txt", garbage, "wb"), "binary|undecodable")


def test_undecodable_bytes_without_control_characters(tmp_path):
    path = _write(tmp_path, "odd.txt", b"1 2 3\n\x81\x8d\x8f 2 3\n", "wb")
    _assert_error(path, "undecodable")


@pytest.mark.parametrize("kwargs,name", [
    ({"units": "km"}, "units"), ({"units": None}, "units"),
    ({"columns": (0, 1)}, "columns"), ({"columns": (0, 0, 1)}, "columns"), ({"columns": (0, 1, -1)}, "columns"),
    ({"columns": (0, 1, 2.5)}, "columns"),
    ({"delimiter": ".."}, "delimiter"), ({"delimiter": "."}, "delimiter"),
    ({"mesh_points": "faces"}, "mesh_points"),
])
def test_bad_parameters_name_the_parameter(tmp_path, kwargs, name):
    path = _write(tmp_path, "scan.txt", "\n".join(_lines(POINTS_MM)))
    with pytest.raises(ProfileInputError, match=f"^{name}:"):
        read_scan(path, **kwargs)


def test_large_file_parses_exactly(tmp_path):
    # 200 000 lines through the fast parser: every value must come back exactly.
    rng = np.random.default_rng(11)
    xy = rng.permutation(200_000)
    table = np.column_stack((xy % 500 * 0.125, xy // 500 * 0.125, rng.integers(-9999, 9999, xy.size) * 1e-4))
    path = tmp_path / "big.xyz"
    np.savetxt(path, table, fmt="%.4f", header="x y z", comments="")
    points = read_scan(path, units="m")
    np.testing.assert_array_equal(points, np.round(table, 4))


def test_error_line_numbers_with_windows_line_endings(tmp_path):
    text = "x y z\r\n1 2 3\r\n4 five 6\r\n7 8 9\r\n"
    _assert_error(_write(tmp_path, "crlf.txt", text.encode(), "wb"), r"'five'", line=3)


@pytest.mark.parametrize("head,kind", [
    (b"\x89HDF\r\n\x1a\n", "netCDF-4/HDF5"), (b"CDF\x01", "netCDF-3"), (b"CDF\x02", "netCDF-3"),
    (b"PK\x03\x04", "zip archive"), (b"\x93NUMPY", "NumPy .npy"),
])
def test_known_binary_formats_are_named(tmp_path, head, kind):
    # A netCDF (or an npz/npy) given instead of a scan is named as such, for any suffix.
    for suffix in (".txt", ".nc", ".xyz"):
        path = _write(tmp_path, f"file{suffix}", head + bytes(64), "wb")
        with pytest.raises(ProfileInputError, match=re.escape(kind)) as caught:
            read_scan(path)
        assert str(path) in str(caught.value) and "expected a text file" in str(caught.value)


def test_given_delimiter_that_matches_no_line_is_named(tmp_path):
    path = _write(tmp_path, "blanks.txt", "\n".join(_lines(POINTS_MM)))
    with pytest.raises(ProfileInputError, match="no data lines; expected x y z data lines separated by the "
                                                "given delimiter semicolon"):
        read_scan(path, delimiter=";")
