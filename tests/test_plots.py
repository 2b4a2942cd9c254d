"""Figures (surface map, stacked profiles) and the off-screen 3-D rendering."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure

import profiles.render as render
from profiles.errors import ProfileInputError
from profiles.plots import plot_profiles, plot_surface_map

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _surface():
    x = np.arange(0.0, 0.03, 0.5e-3)
    y = np.arange(0.0, 0.02, 0.5e-3)
    grid_x, grid_y = np.meshgrid(x, y)
    z = 1e-3 * np.sin(2 * np.pi * grid_x / 0.01) * np.cos(2 * np.pi * grid_y / 0.02)
    z[(grid_x - 0.015) ** 2 + (grid_y - 0.01) ** 2 > 0.012 ** 2] = np.nan
    return xr.DataArray(z, dims=("y", "x"), coords={"y": y, "x": x})


def test_surface_map_in_mm_with_colour_bar(tmp_path):
    surface = _surface()
    figure = plot_surface_map(surface, tmp_path / "map.png", profile_y=[0.005, 0.01])
    assert isinstance(figure, Figure)
    main_axes, colour_axes = figure.axes
    assert "[mm]" in main_axes.get_xlabel() and "[mm]" in main_axes.get_ylabel()
    assert colour_axes.get_ylabel() == "height z [mm]"
    mesh = main_axes.collections[0]
    values = mesh.get_array()
    # heights shown in mm, NaN outside the scan masked
    assert values.max() == pytest.approx(np.nanmax(surface.values) * 1e3, rel=1e-12)
    assert np.ma.count_masked(values) == int(np.isnan(surface.values).sum())
    x_limits = main_axes.get_xlim()
    assert x_limits[1] == pytest.approx(surface["x"].values[-1] * 1e3 + 0.25, rel=1e-9)  # half a cell beyond
    # two dashed profile lines at y = 5 and 10 mm
    assert sorted(line.get_ydata()[0] for line in main_axes.lines) == pytest.approx([5.0, 10.0])
    assert (tmp_path / "map.png").read_bytes()[:8] == PNG_MAGIC
    assert [p.name for p in tmp_path.iterdir()] == ["map.png"]


def test_profiles_are_stacked_with_the_given_offset(tmp_path):
    x = np.linspace(0.0, 0.02, 41)
    profiles = [(x, 1e-4 * np.sin(300 * x + k)) for k in range(3)]
    figure = plot_profiles(profiles, tmp_path / "p.png", step=0.5e-3, offset=2e-3)
    axes = figure.axes[0]
    solid = [line for line in axes.lines if line.get_linestyle() == "-"]
    assert len(solid) == 3
    for k, line in enumerate(solid):
        np.testing.assert_allclose(line.get_xdata(), x * 1e3, rtol=1e-15)
        np.testing.assert_allclose(line.get_ydata(), (profiles[k][1] - k * 2e-3) * 1e3, rtol=1e-12, atol=1e-15)
    assert "0.5 mm" in axes.get_title()
    assert (tmp_path / "p.png").read_bytes()[:8] == PNG_MAGIC


def test_default_offset_separates_profiles():
    x = np.linspace(0.0, 0.01, 11)
    z = np.where(np.arange(11) % 2 == 0, 0.0, 1e-3)  # peak-to-valley 1 mm
    axes = plot_profiles([(x, z), (x, z)]).axes[0]
    first, second = axes.lines[0].get_ydata(), axes.lines[1].get_ydata()
    assert first.min() - second.max() == pytest.approx(0.2, rel=1e-9)  # offset 1.2 x peak-to-valley


def test_plot_input_errors():
    with pytest.raises(ProfileInputError, match="dims"):
        plot_surface_map(xr.DataArray(np.zeros((2, 2)), dims=("a", "b")))
    with pytest.raises(ProfileInputError, match="no profiles"):
        plot_profiles([])
    with pytest.raises(ProfileInputError, match="labels"):
        plot_profiles([(np.arange(3.0), np.zeros(3))], labels=["a", "b"])


def test_render_skips_when_disabled(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("JOINTLAB_NO_RENDER", "1")
    assert render.render_surface(_surface(), tmp_path / "r.png") is None
    assert "rendering skipped (JOINTLAB_NO_RENDER is set)" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_render_survives_a_crashing_renderer(tmp_path, monkeypatch, capsys):
    # a child killed by SIGSEGV (returncode -11) must not take the caller down
    def crashed(command, **kwargs):
        return subprocess.CompletedProcess(command, -11, stdout="", stderr="Segmentation fault\n")

    monkeypatch.delenv("JOINTLAB_NO_RENDER", raising=False)
    monkeypatch.setattr(render.subprocess, "run", crashed)
    assert render.render_surface(_surface(), tmp_path / "r.png") is None
    assert "Segmentation fault" in capsys.readouterr().err

    def hung(command, **kwargs):
        raise subprocess.TimeoutExpired(command, kwargs.get("timeout", 1))

    monkeypatch.setattr(render.subprocess, "run", hung)
    assert render.render_surface(_surface(), tmp_path / "r.png", timeout=5) is None
    assert "more than 5 s" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_render_writes_png_where_a_backend_exists(tmp_path, monkeypatch):
    monkeypatch.delenv("JOINTLAB_NO_RENDER", raising=False)
    if not render.rendering_available():
        pytest.skip("no off-screen VTK back end on this machine")
    path = render.render_surface(_surface(), tmp_path / "r.png", window_size=(320, 240))
    assert path == tmp_path / "r.png"
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert int.from_bytes(data[16:20], "big") == 320 and int.from_bytes(data[20:24], "big") == 240
    assert [p.name for p in tmp_path.iterdir()] == ["r.png"]
