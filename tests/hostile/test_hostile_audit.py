"""Hostile audit (issue 26), the leftovers and a fresh pass: the viewer's bounds and signals, paired outputs, bounds
of the tiled analysis, options that would be ignored."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from hostile_helpers import FAST, leftovers, one_line_error, run, write_tif

import pvrelief
from pvrelief import _validate, workflow
from pvrelief.safeio import TEMP_MARK

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def raster(tmp_path):
    path = tmp_path / "dem.npy"
    np.save(path, np.random.default_rng(0).normal(size=(32, 32)))
    return path


# -- the viewer --------------------------------------------------------------------------------


def test_the_viewer_refuses_a_filter_range_beyond_its_slider():
    pytest.importorskip("trame")
    from pvrelief.viewer.app import ReliefViewer

    viewer = ReliefViewer(pvrelief.height_field(np.zeros((16, 16))), window_size=(64, 64))
    try:
        check = viewer._client_checks()["filter_range"]
        top = viewer.state.filter_max
        assert check([0.0, top]) == [0.0, top] and check([0.25 * top, 0.5 * top]) == [0.25 * top, 0.5 * top]
        for bad in ([1e308, 1e308], [0.0, 2 * top], [0.5 * top, 0.25 * top]):
            with pytest.raises(ValueError):
                check(bad)
    finally:
        viewer.close()


def test_the_viewer_finds_a_free_port_on_an_ipv6_host_and_names_a_bad_host():
    from pvrelief.viewer.app import _free_port

    try:
        with socket.socket(socket.AF_INET6) as sock:
            sock.bind(("::1", 0))
    except OSError:
        pytest.skip("no IPv6 loopback")
    port = _free_port("::1")
    with socket.socket(socket.AF_INET6) as sock:
        sock.bind(("::1", port))
    with pytest.raises(ValueError, match="host 'no-such-host.invalid'"):
        _free_port("no-such-host.invalid")


@pytest.mark.parametrize("signum, code, line", [(signal.SIGTERM, 143, "pvrelief: terminated"),
                                                (signal.SIGINT, 130, "pvrelief: interrupted")])
def test_view_stopped_by_a_signal_exits_with_that_signal_s_code_and_line(raster, signum, code, line):
    pytest.importorskip("trame")
    command = [sys.executable, "-m", "pvrelief", "view", str(raster)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert "pvrelief viewer: http://127.0.0.1:" in process.stdout.readline()
        process.send_signal(signum)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
        process.wait()
    # (the analysis running meanwhile may have warned first)
    assert process.returncode == code and err.splitlines()[-1] == line and "Traceback" not in err, err


# -- render-raster's two outputs ------------------------------------------------------------------


def test_render_raster_products_that_fail_leave_the_earlier_picture(capsys, tmp_path, monkeypatch):
    tiled_io = pytest.importorskip("pvrelief.tiled.render")  # the writers as render_raster calls them
    dem = write_tif(tmp_path / "dem.tif")
    out = tmp_path / "pic.tif"
    assert run(capsys, "render-raster", dem, "-o", out, *FAST)[0] == 0
    before = out.read_bytes()
    write_geotiff = tiled_io.write_geotiff

    def failing_products(array, path, **kwargs):
        if kwargs.get("descriptions"):  # the products' file
            raise OSError(f"cannot write {str(path)!r}: no space left on device")
        return write_geotiff(array, path, **kwargs)

    monkeypatch.setattr(tiled_io, "write_geotiff", failing_products)
    code, _, err = run(capsys, "render-raster", dem, "-o", out, "--products", "--gamma", "2", *FAST)
    line = one_line_error(code, "", err)
    assert "pic-products.tif" in line and TEMP_MARK not in line
    assert out.read_bytes() == before  # the picture still matches no newer products
    assert not (tmp_path / "pic-products.tif").exists() and leftovers(tmp_path) == []


# -- the tiled analysis's bounds ----------------------------------------------------------------


def test_the_tiled_analysis_checks_cell_sizes_scales_and_memory_before_the_work(capsys, tmp_path, monkeypatch):
    tiled = pytest.importorskip("pvrelief.tiled.analysis")
    height = np.zeros((40, 40))
    with pytest.raises(ValueError, match="cell size"):
        tiled.relief_job(height, spacing=1e-300, scales=(5,), directions=4, backend="numpy")
    with pytest.raises(ValueError, match="extent"):
        tiled.relief_job(height, scales=(5, 201), directions=4, backend="numpy")
    monkeypatch.setattr(_validate, "available_memory", lambda: 2**20)
    with pytest.raises(ValueError, match="tile of 40 x 40 cells .* memory"):
        tiled.relief_job(height, scales=(5, 9), directions=4, backend="numpy")
    monkeypatch.undo()
    dem = write_tif(tmp_path / "dem.tif")
    line = one_line_error(*run(capsys, "render-raster", dem, "-o", tmp_path / "pic.tif", "--scales", 5, 201, "-q"))
    assert "extent" in line and not (tmp_path / "pic.tif").exists()


# -- options that would be ignored --------------------------------------------------------------


def test_a_relief_scale_for_a_split_mesh_is_refused(capsys, raster, tmp_path, monkeypatch):
    split = pv.Plane(i_resolution=15, j_resolution=15).triangulate()
    split.point_data["relief_height"] = np.zeros(split.n_points)
    with pytest.raises(ValueError, match="relief_scale 3: .* already split"):
        workflow.relief(split, relief_scale=3, scales=(5,), directions=4)
    split.save(tmp_path / "split.vtp")
    monkeypatch.setattr(workflow, "analyze_with", lambda *a, **k: pytest.fail("the work started"))
    line = one_line_error(*run(capsys, "render", tmp_path / "split.vtp", "-o", tmp_path / "a.png", "--relief-scale",
                               3, *FAST))
    assert "relief_scale 3" in line
    # a height field's relief scale is its landform's: taken
    monkeypatch.undo()
    grid = workflow.relief(pvrelief.height_field(np.random.default_rng(0).normal(size=(32, 32))), relief_scale=3,
                           scales=(5,), directions=4, backend="numpy")
    assert grid.field_data["relief_landform_scale"][0] == 3


# -- the fresh audit ------------------------------------------------------------------------------


def test_a_raster_whose_header_claims_more_cells_than_memory_holds_is_refused_before_reading(capsys, tmp_path):
    import rasterio

    path = tmp_path / "claim.tif"  # 200000 x 200000 cells claimed, none written (a few hundred bytes)
    with rasterio.open(path, "w", driver="GTiff", width=200000, height=200000, count=1, dtype="float32", tiled=True,
                       sparse_ok=True, BIGTIFF="YES", crs="EPSG:32633",
                       transform=rasterio.Affine(1, 0, 0, 0, -1, 200000)):
        pass
    line = one_line_error(*run(capsys, "render", path, "-o", tmp_path / "a.png", *FAST))
    assert "claim.tif" in line and "200,000 x 200,000 cells" in line and "memory" in line


def test_a_mesh_of_zero_area_is_refused_in_one_line(capsys, tmp_path):
    import pyvista as pv

    flat = pv.PolyData(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], float), faces=[3, 0, 1, 2, 3, 1, 2, 3])
    with pytest.raises(ValueError, match="zero area"):
        pvrelief.decompose(flat)
    flat.save(tmp_path / "flat.ply")
    assert "zero area" in one_line_error(*run(capsys, "render", tmp_path / "flat.ply", "-o", tmp_path / "a.png",
                                              *FAST))


def test_a_mesh_whose_points_all_coincide_is_refused_in_one_line(capsys, tmp_path):
    """Merged, its coincident points leave no face (and once left an empty mesh whose arrays PyVista refused)."""
    points = np.zeros((12, 3))
    points[6:] = 1.0  # two clusters: every face's corners in one of them
    mesh = pv.PolyData(points, faces=[3, 0, 1, 2, 3, 3, 4, 5, 3, 6, 7, 8])
    mesh.point_data["Normals"] = np.tile([0.0, 0.0, 1.0], (12, 1))
    mesh.save(tmp_path / "coincident.ply")
    line = one_line_error(*run(capsys, "render", tmp_path / "coincident.ply", "-o", tmp_path / "a.png", *FAST))
    assert "coincident.ply" in line and "no face of three distinct points" in line


def test_directions_are_bounded(capsys, raster, tmp_path, monkeypatch):
    monkeypatch.setattr(workflow, "analyze_with", lambda *a, **k: pytest.fail("the work started"))
    line = one_line_error(*run(capsys, "render", raster, "-o", tmp_path / "a.png", "--scales", 5, "--directions",
                               100000, "-q"))
    assert "directions must be at most 360" in line
    assert pvrelief.params.check_directions(360) == 360


def test_an_image_without_heights_is_refused_as_such(capsys, tmp_path):
    import pyvista as pv

    image = pv.ImageData(dimensions=(16, 16, 1))
    image.point_data["elevation"] = np.zeros(256)
    image.save(tmp_path / "dem.vti")
    line = one_line_error(*run(capsys, "render", tmp_path / "dem.vti", "-o", tmp_path / "a.png", *FAST))
    assert "without a relief_height point array" in line and "mesh must be" not in line


def test_an_interrupt_while_a_step_cannot_stop_waits_for_its_end():
    # what render-raster's LocalCluster start is held in: a cluster interrupted half made cannot be closed
    script = (
        "import os, signal, sys, time\n"
        "sys.argv = ['pvrelief']\n"
        "from pvrelief import interrupt\n"
        "done = []\n"
        "try:\n"
        "    with interrupt.raising():\n"
        "        with interrupt.deferred():\n"
        "            os.kill(os.getpid(), signal.SIGTERM)\n"
        "            time.sleep(0.3)\n"
        "            done.append('the step')\n"
        "except KeyboardInterrupt as stop:\n"
        "    print(done, type(stop).__name__)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.stdout.strip() == "['the step'] Terminated", (done.stdout, done.stderr)


shutil_usage = namedtuple("usage", "total used free")  # what shutil.disk_usage returns


def test_render_raster_refuses_outputs_that_cannot_fit_on_the_disk_before_the_work(capsys, tmp_path, monkeypatch):
    render = pytest.importorskip("pvrelief.tiled.render")
    dem = write_tif(tmp_path / "dem.tif")
    out = tmp_path / "pic.tif"
    out.write_bytes(b"an earlier picture")
    monkeypatch.setattr(render.shutil, "disk_usage", lambda path: shutil_usage(total=10**9, used=10**9, free=1000))
    monkeypatch.setattr(render, "relief_job", lambda *a, **k: pytest.fail("the work started"))
    line = one_line_error(*run(capsys, "render-raster", dem, "-o", out, *FAST))
    assert "GiB free" in line and "pic.tif" in line
    assert out.read_bytes() == b"an earlier picture" and leftovers(tmp_path) == []


# -- the audit of 2026-12-25's leftovers ---------------------------------------------------------


def test_a_raster_with_no_cell_to_draw_is_refused_not_written_transparent(capsys, tmp_path):
    heights = np.full((40, 40), np.nan)
    heights[20, 20] = 1.0  # one valid cell: no triangle has three valid corners
    path = tmp_path / "one.npy"
    np.save(path, heights)
    code, out, err = run(capsys, "render", path, "-o", tmp_path / "one.png", *FAST)
    assert code == 2 and out == "", err
    assert err.strip().splitlines()[-1] == ("pvrelief: error: nothing to draw: no cell of the raster has three "
                                            "valid neighbours to be drawn with (it holds 1 valid cell)")
    assert not (tmp_path / "one.png").exists() and leftovers(tmp_path) == []
    heights[20:23, 20:23] = 1.0  # a block of 3 x 3: drawn
    np.save(path, heights)
    code, out, err = run(capsys, "render", path, "-o", tmp_path / "nine.png", *FAST)
    assert code == 0 and (tmp_path / "nine.png").is_file(), err


def test_a_picture_narrower_than_the_least_side_is_refused(capsys, raster, tmp_path):
    line = one_line_error(*run(capsys, "render", raster, "--size", 1, 1000, "-o", tmp_path / "x.png", *FAST))
    assert "at least 16 pixels a side" in line and "1 x 1000" in line
    with pytest.raises(ValueError, match="at least 16 pixels a side"):
        pvrelief.screenshot(pvrelief.height_field(np.zeros((8, 8))), tmp_path / "y.png", window_size=(15, 200))


def test_stored_fits_that_are_mostly_invalid_are_warned_of_when_combined_again(tmp_path):
    analysis = pvrelief.analyze(pvrelief.height_field(np.random.default_rng(1).normal(size=(24, 24))),
                                scales=(5, 9), directions=4, backend="numpy")
    fits = np.array(analysis["relief_fits"])
    fits[: len(fits) * 3 // 4] = np.nan
    analysis["relief_fits"] = fits
    analysis.save(tmp_path / "saved.vti")
    share = 100 * np.isfinite(fits.reshape(-1, 5)[:, 4]).mean()  # (some near the borders were invalid already)
    assert 0 < share < 25
    with pytest.warns(UserWarning, match=rf"only {share:.1f}% of the stored fits \(relief_fits\) are valid"):
        workflow.relief(pv.read(tmp_path / "saved.vti"), backend="numpy")


def test_raster_options_for_a_saved_height_field_name_it_as_such(capsys, tmp_path):
    path = tmp_path / "saved.vti"
    pvrelief.height_field(np.zeros((8, 8))).save(path)
    line = one_line_error(*run(capsys, "render", path, "--cell-size", 1, "-o", tmp_path / "x.png", *FAST))
    assert "is a VTK dataset, read as it was saved" in line and "mesh" not in line
