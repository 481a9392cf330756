"""Hostile options and saved data: bounds checked before the work, in one line (CLI) or one ValueError (API)."""

from __future__ import annotations

import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from hostile_helpers import one_line_error, run

import pvrelief
from pvrelief import _validate, workflow

FAST = ["--scales", "7", "11", "--directions", "4", "-q"]
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def raster(tmp_path):
    path = tmp_path / "dem.npy"
    np.save(path, np.random.default_rng(0).normal(size=(32, 32)))
    return path


@pytest.fixture
def no_work(monkeypatch):
    """Any analysis fails the test: the option must be refused before it."""
    monkeypatch.setattr(workflow, "relief", lambda *a, **k: pytest.fail("the work started"))


def small_memory(monkeypatch, nbytes=64 * 2**20):
    monkeypatch.setattr(_validate, "available_memory", lambda: nbytes)


# -- 8: options without an upper bound -----------------------------------------------------------


def test_picture_size_is_bounded_per_side_and_by_memory(capsys, raster, tmp_path, monkeypatch, no_work):
    line = one_line_error(*run(capsys, "render", raster, "-o", tmp_path / "a.png", "--size", 100000, 100000, *FAST))
    assert "--size" in line and "16384" in line
    small_memory(monkeypatch)
    line = one_line_error(*run(capsys, "render", raster, "-o", tmp_path / "a.png", "--size", 4000, 4000, *FAST))
    assert "4000 x 4000" in line and "memory" in line


@pytest.mark.parametrize("window_size", [(0, 0), (100000, 10), (10,)])
def test_screenshot_refuses_a_window_size_out_of_range(window_size):
    grid = pvrelief.height_field(np.zeros((8, 8)))
    with pytest.raises(ValueError, match="window_size"):
        pvrelief.screenshot(grid, window_size=window_size)


def test_scales_are_bounded_by_a_maximum_the_data_extent_and_memory(capsys, raster, tmp_path, monkeypatch):
    grid = pvrelief.height_field(np.zeros((64, 64)))
    with pytest.raises(ValueError, match="at most 10001"):
        pvrelief.analyze(grid, scales=(20001,), backend="numpy")
    with pytest.raises(ValueError, match="extent"):
        pvrelief.analyze(grid, scales=(7, 201), backend="numpy")
    line = one_line_error(*run(capsys, "render", raster, "-o", tmp_path / "a.png", "--scales", 20001, "-q"))
    assert "scales" in line
    small_memory(monkeypatch, 2**20)
    with pytest.raises(ValueError, match="analysis of 4,096 points .* memory"):
        pvrelief.analyze(grid, scales=(7, 11), directions=4, backend="numpy")


def test_las_cell_size_is_checked_against_memory_before_gridding(capsys, tmp_path, monkeypatch):
    laspy = pytest.importorskip("laspy")
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 100, 500), rng.uniform(0, 100, 500)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = [0.001] * 3
    cloud = laspy.LasData(header)
    cloud.x, cloud.y, cloud.z = x, y, 0.01 * x
    cloud.write(str(tmp_path / "tile.las"))
    small_memory(monkeypatch)
    line = one_line_error(*run(capsys, "render", tmp_path / "tile.las", "-o", tmp_path / "a.png", "--cell-size",
                               0.003, *FAST))
    assert "cell_size 0.003" in line and "memory" in line


# -- 17: options and saved data ------------------------------------------------------------------


def test_relief_scale_beyond_the_object_is_refused(capsys, tmp_path):
    sphere = pv.Sphere(theta_resolution=12, phi_resolution=12)
    with pytest.raises(ValueError, match="at most the mesh's size"):
        pvrelief.decompose(sphere, scale=1e9)
    sphere.save(tmp_path / "sphere.ply")
    one_line_error(*run(capsys, "render", tmp_path / "sphere.ply", "-o", tmp_path / "a.png", "--relief-scale",
                        1e9, *FAST))


@pytest.mark.parametrize("option, value", [("--cell-size", "1e-300"), ("--vertical-scale", "1e300"),
                                           ("--vertical-scale", "1e-300")])
def test_cell_size_and_vertical_scale_outside_float32_are_refused_before_the_work(capsys, raster, tmp_path, no_work,
                                                                                 option, value):
    line = one_line_error(*run(capsys, "render", raster, "-o", tmp_path / "a.png", option, value, *FAST))
    assert option in line


def test_analyze_refuses_cell_sizes_and_vertical_scales_outside_float32():
    with pytest.raises(ValueError, match="cell size"):
        pvrelief.analyze(pvrelief.height_field(np.zeros((16, 16)), spacing=1e-300), scales=(5,), backend="numpy")
    for value in (1e300, 1e-300):
        with pytest.raises(ValueError, match="vertical_scale"):
            pvrelief.analyze(pvrelief.height_field(np.zeros((16, 16))), vertical_scale=value, scales=(5,))


def test_analysis_options_that_a_saved_analysis_cannot_honour_are_refused(capsys, raster, tmp_path):
    saved = tmp_path / "saved.vti"
    code, _, err = run(capsys, "analyze", raster, "-o", saved, "--fits", *FAST)
    assert code == 0, err
    line = one_line_error(*run(capsys, "render", saved, "-o", tmp_path / "a.png", "--scales", 35, 55, "-q"))
    assert "saved.vti is an analysis at scales (7, 11); --scales cannot change them" in line
    for option in (["--directions", 8], ["--vertical-scale", 2], ["--relief-scale", 3]):
        one_line_error(*run(capsys, "render", saved, "-o", tmp_path / "a.png", *option, "-q"))
    code, _, err = run(capsys, "render", saved, "-o", tmp_path / "a.png", *FAST)  # the saved ones: fine
    assert code == 0, err


@pytest.mark.parametrize("field, value", [("relief_scales", [2, 9]), ("relief_scales", [5, 1e9]),
                                          ("relief_scales", [5.5, 9.5]), ("relief_directions", [4.9])])
def test_tampered_saved_scales_and_directions_are_refused(field, value):
    analysis = pvrelief.analyze(pvrelief.height_field(np.random.default_rng(0).normal(size=(16, 16))),
                                scales=(5, 9), directions=4, backend="numpy")
    analysis.field_data[field] = np.asarray(value, dtype=np.float64)
    with pytest.raises(ValueError, match=field):
        pvrelief.combine(analysis, backend="numpy")


def test_a_zarr_raster_without_cell_size_is_refused_unless_given(tmp_path):
    zarr = pytest.importorskip("zarr")
    from pvrelief.tiled.io import open_raster_source

    group = zarr.open_group(str(tmp_path / "dem.zarr"), mode="w")
    group.create_array("elevation", shape=(16, 16), dtype="f4", chunks=(16, 16))[:] = 0
    with pytest.raises(ValueError, match="no cell size"):
        open_raster_source(tmp_path / "dem.zarr")
    assert open_raster_source(tmp_path / "dem.zarr", spacing=2.0).info.spacing == (2.0, 2.0)


# -- 18: options -----------------------------------------------------------------------------------


def test_an_output_that_is_a_folder_is_refused_before_the_work(capsys, raster, tmp_path, no_work):
    # (render -o FOLDER writes its picture into the folder, as cp does: tests/test_cli.py)
    (tmp_path / "dir.vti").mkdir()
    assert "is a folder" in one_line_error(*run(capsys, "analyze", raster, "-o", tmp_path / "dir.vti", *FAST))


def _fake_viewer(monkeypatch):
    calls = []
    fake = types.ModuleType("pvrelief.viewer")
    fake.serve = lambda path, **kw: calls.append(kw)
    monkeypatch.setitem(sys.modules, "pvrelief.viewer", fake)
    monkeypatch.setattr(pvrelief, "viewer", fake, raising=False)
    return calls


def test_view_on_ipv6_without_a_port_leaves_the_port_to_the_viewer(capsys, monkeypatch, raster):
    calls = _fake_viewer(monkeypatch)
    run(capsys, "view", raster, "--host", "::1")
    # 0: serve picks a free one, on the host's address family (test_hostile_audit)
    assert calls and calls[0]["host"] == "::1" and calls[0]["port"] == 0


def test_view_stopped_by_an_interrupt_exits_130_with_its_line(capsys, monkeypatch, raster):
    _fake_viewer(monkeypatch)  # serve returns: the server was stopped by a signal
    code, _, err = run(capsys, "view", raster, "--port", 8123)
    assert code == 130 and err.strip() == "pvrelief: interrupted"


def test_an_interrupt_while_the_exit_s_needs_are_imported_exits_cleanly(tmp_path):
    # SIGINT arrives while pvrelief.safeio is being imported, the first import of install_for_program
    script = (
        "import os, signal, sys\n"
        "sys.argv = ['pvrelief']\n"
        "class Interrupt:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'pvrelief.safeio':\n"
        "            os.kill(os.getpid(), signal.SIGINT)\n"
        "        return None\n"
        "sys.meta_path.insert(0, Interrupt())\n"
        "import pvrelief\n"
        "print('not interrupted')\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 130 and done.stderr.strip() == "pvrelief: interrupted", done.stderr
