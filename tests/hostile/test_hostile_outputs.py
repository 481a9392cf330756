"""Hostile outputs (issue 26): outputs that are files an input reads, full disks, folders, one path twice, SIGTERM."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import pyvista as pv
from hostile_helpers import FAST, leftovers, run, snapshot, write_tif

import pvrelief
from pvrelief import cli
from pvrelief.safeio import check_output, discard_partial_outputs, input_files, partial_path

TASKS = "/proc/{pid}/task"  # a process's threads (Linux)


def write_vrt(path, source, size=48):
    path.write_text(f"""<VRTDataset rasterXSize="{size}" rasterYSize="{size}">
  <SRS>EPSG:32633</SRS>
  <GeoTransform>500000, 10, 0, {4000000 + 10 * size}, 0, -10</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1">
    <SimpleSource>
      <SourceFilename relativeToVRT="1">{source}</SourceFilename>
      <SourceBand>1</SourceBand>
    </SimpleSource>
  </VRTRasterBand>
</VRTDataset>
""")
    return path


def write_mesh(path, n=30):
    mesh = pv.Plane(i_resolution=n, j_resolution=n).triangulate()
    points = mesh.points
    points[:, 2] = 0.02 * np.sin(points[:, 0] * 20) * np.cos(points[:, 1] * 15)
    mesh.points = points
    mesh.save(path)
    return path


@pytest.fixture
def dem(tmp_path):
    """``src.tif`` and ``dem.vrt``, a VRT that reads it."""
    pytest.importorskip("rasterio")
    tif = write_tif(tmp_path / "src.tif")
    return {"tif": tif, "vrt": write_vrt(tmp_path / "dem.vrt", "src.tif"), "png": tmp_path / "out.png",
            "zarr": tmp_path / "out.zarr"}


def no_work(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("the work started")

    monkeypatch.setattr(pvrelief.workflow, "analyze_with", fail)
    monkeypatch.setattr(cli.relief, "read", fail)
    monkeypatch.setattr(cli.relief, "read_grid", fail)


# -- 1. the output is a file an input reads ---------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["render", "{vrt}", "-o", "{tif}"],
    ["analyze", "{vrt}", "-o", "{tif}"],
    ["render-raster", "{vrt}", "-o", "{tif}"],
    ["render", "{vrt}", "-o", "{png}", "--products", "{tif}"],
])
def test_an_output_that_a_vrt_reads_is_refused_before_any_work(capsys, dem, monkeypatch, argv):
    if argv[0] == "render-raster":
        render = pytest.importorskip("pvrelief.tiled.render")
        monkeypatch.setattr(render, "open_raster_source", lambda *a, **k: pytest.fail("the work started"))
    no_work(monkeypatch)
    before = snapshot(dem["tif"])
    code, out, err = run(capsys, *[a.format(**dem) for a in argv], *FAST)
    assert code == 2, err
    assert out == "" and len(err.strip().splitlines()) == 1 and "refusing" in err and "dem.vrt" in err
    assert snapshot(dem["tif"]) == before


def test_a_piece_of_a_multiblock_input_is_refused(capsys, tmp_path, monkeypatch):
    write_mesh(tmp_path / "scan.ply")
    pv.MultiBlock([pv.read(tmp_path / "scan.ply")]).save(tmp_path / "scan.vtm")
    piece = tmp_path / "scan" / "scan_0.vtp"
    before = snapshot(piece)
    no_work(monkeypatch)
    code, out, err = run(capsys, "analyze", tmp_path / "scan.vtm", "-o", piece, *FAST)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "refusing" in err
    assert snapshot(piece) == before


def test_input_files_lists_sidecars_and_the_sources_of_nested_vrts(dem, tmp_path):
    for sidecar in ("src.tif.aux.xml", "src.tfw", "src.tif.ovr"):
        (tmp_path / sidecar).write_text("x")
    outer = write_vrt(tmp_path / "outer.vrt", "dem.vrt")
    names = {p.name for p in input_files(outer)}
    assert {"outer.vrt", "dem.vrt", "src.tif", "src.tif.aux.xml", "src.tfw", "src.tif.ovr"} <= names
    for read in ("dem.vrt", "src.tif", "src.tfw", "src.tif.aux.xml"):
        with pytest.raises(ValueError, match="reads"):
            check_output(tmp_path / read, [outer])
    check_output(tmp_path / "other.tif", [outer])


# -- 3. a folder that is no Zarr store of pvrelief --------------------------------------------


@pytest.mark.parametrize("store", [False, True])
def test_render_raster_refuses_to_replace_a_folder_holding_other_files(capsys, dem, store):
    pytest.importorskip("pvrelief.tiled")
    out = dem["zarr"]
    if store:  # a store pvrelief wrote, which the user put a file into
        assert run(capsys, "render-raster", dem["tif"], "-o", out, *FAST)[0] == 0
    else:
        out.mkdir()
    (out / "notes.txt").write_text("my notes")
    before = snapshot(out)
    code, stdout, err = run(capsys, "render-raster", dem["tif"], "-o", out, *FAST)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "refusing to replace" in err
    assert snapshot(out) == before and leftovers(out.parent) == []


def test_render_raster_replaces_its_own_zarr_store(capsys, dem):
    pytest.importorskip("pvrelief.tiled")
    assert run(capsys, "render-raster", dem["tif"], "-o", dem["zarr"], *FAST)[0] == 0
    code, _, err = run(capsys, "render-raster", dem["tif"], "-o", dem["zarr"], "--products", *FAST)
    assert code == 0, err
    assert (dem["zarr"] / "relief_visibility").is_dir()


# -- 4. two outputs of one command on one file ------------------------------------------------


@pytest.mark.parametrize("how", ["same", "link"])
def test_the_picture_and_the_products_on_one_file_are_refused(capsys, dem, tmp_path, monkeypatch, how):
    no_work(monkeypatch)
    products = tmp_path / "same.tif"
    if how == "link":
        products = tmp_path / "link.tif"
        products.symlink_to(tmp_path / "same.tif")
    code, out, err = run(capsys, "render", dem["tif"], "-o", tmp_path / "same.tif", "--products", products, *FAST)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "same file" in err


def test_render_raster_refuses_products_linked_to_its_picture(capsys, dem, tmp_path, monkeypatch):
    render = pytest.importorskip("pvrelief.tiled.render")
    monkeypatch.setattr(render, "open_raster_source", lambda *a, **k: pytest.fail("the work started"))
    (tmp_path / "pic-products.tif").symlink_to(tmp_path / "pic.tif")
    code, _, err = run(capsys, "render-raster", dem["tif"], "-o", tmp_path / "pic.tif", "--products", *FAST)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "same file" in err


# -- 2, 6, 9. a full disk ---------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs (root only), unmounted afterwards."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    folder = tmp_path / "disk"
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(folder)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


def fill(folder, free_kb):
    """Fill ``folder``'s file system up to ``free_kb`` kB free (a file ``filler``)."""
    filler = folder / "filler"
    with contextlib.suppress(FileNotFoundError):
        filler.unlink()
    stat = os.statvfs(folder)
    size = stat.f_bavail * stat.f_frsize - free_kb * 1024
    if size > 0:
        with open(filler, "wb") as stream:
            stream.write(b"\0" * size)


@pytest.mark.parametrize("free", [0.0, 0.5])
@pytest.mark.parametrize("command, output", [
    ("analyze", "x.vti"), ("analyze", "products.tif"), ("render", "picture.tif"), ("render-raster", "big.tif"),
    ("analyze", "x.ply"),
])
def test_a_full_disk_fails_in_one_line_and_keeps_the_earlier_output(capsys, tmp_path, small_disk, command, output,
                                                                   free):
    """``free``: the room left, as a share of the earlier output's size (which the new one has too)."""
    if command == "render-raster":
        pytest.importorskip("pvrelief.tiled")
    tif = write_tif(tmp_path / "dem.tif", size=96)
    out = small_disk / output
    assert run(capsys, command, tif, "-o", out, *FAST)[0] == 0
    before = snapshot(out)
    fill(small_disk, int(free * out.stat().st_size) // 1024)
    code, stdout, err = run(capsys, command, tif, "-o", out, *FAST)
    assert code == 2, err
    # (render-raster may refuse before the work: outputs that cannot fit even deflated)
    refused = command == "render-raster" and err.startswith(f"pvrelief: error: {out}: the outputs take up to")
    assert stdout == "" and len(err.strip().splitlines()) == 1
    assert refused or err.strip() == f"pvrelief: error: cannot write {str(out)!r}: no space left on device"
    assert snapshot(out) == before and leftovers(small_disk) == []


@pytest.mark.skipif(sys.platform != "linux", reason="needs Linux's tmpfs")
def test_saving_the_fits_on_a_nearly_full_disk_fails_cleanly(small_disk, tmp_path):
    """VTK's inline XML writer corrupts memory on a full disk (a signal death): the write must fail in one line."""
    mesh = write_mesh(tmp_path / "scan.ply")
    out = small_disk / "scan.vtp"
    command = [sys.executable, "-m", "pvrelief", "analyze", str(mesh), "-o", str(out), "--fits", *FAST]
    assert subprocess.run(command, capture_output=True).returncode == 0
    before = snapshot(out)
    for free_kb in (12, 20, 40):
        fill(small_disk, free_kb)
        done = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2, (free_kb, done.returncode, done.stderr[-2000:])
        assert done.stderr.strip() == f"pvrelief: error: cannot write {str(out)!r}: no space left on device"
        assert snapshot(out) == before and leftovers(small_disk) == []


# -- 10. interrupted COGs, SIGTERM --------------------------------------------------------------


def test_gdal_temporaries_beside_a_partial_file_go_with_it(tmp_path):
    partial = partial_path(tmp_path / "out.tif")
    partial.write_bytes(b"half")
    companion = partial.with_name(partial.name + ".ovr.tmp")  # what GDAL's COG driver writes beside it
    companion.write_bytes(b"overviews")
    (tmp_path / "out.tif.ovr.tmp").write_bytes(b"someone else's")
    discard_partial_outputs()
    assert leftovers(tmp_path) == [] and (tmp_path / "out.tif.ovr.tmp").exists()


def test_ctrl_c_while_the_overviews_are_built_leaves_nothing(capsys, dem, tmp_path, monkeypatch):
    import rasterio.shutil

    copy = rasterio.shutil.copy

    def interrupted_copy(source, target, *args, **kwargs):
        with open(os.fspath(target) + ".ovr.tmp", "wb") as stream:  # GDAL's temporary overviews
            stream.write(b"overviews")
        raise KeyboardInterrupt

    out = tmp_path / "picture.tif"
    monkeypatch.setattr(rasterio.shutil, "copy", interrupted_copy)
    code, _, err = run(capsys, "render", dem["tif"], "-o", out, *FAST)
    monkeypatch.setattr(rasterio.shutil, "copy", copy)
    assert code == 130 and err.strip() == "pvrelief: interrupted"
    assert not out.exists() and leftovers(tmp_path) == []


def wait_until_handled(process, timeout=120):
    """Wait until the program handles its signals (its watcher thread has started)."""
    deadline = time.monotonic() + timeout
    while len(os.listdir(TASKS.format(pid=process.pid))) <= 1:
        if process.poll() is not None:
            pytest.fail(f"the program ended (exit {process.returncode}) before it handled signals")
        if time.monotonic() > deadline:
            pytest.fail(f"the program did not handle signals within {timeout} s")
        time.sleep(0.001)
    return time.perf_counter()


@pytest.mark.skipif(not os.path.isdir(TASKS.format(pid=os.getpid())), reason="needs Linux's /proc")
def test_sigterm_exits_143_with_one_line_and_no_partial_output(tmp_path):
    mesh = write_mesh(tmp_path / "scan.ply", n=60)
    out = tmp_path / "scan.vtp"
    command = [sys.executable, "-m", "pvrelief", "analyze", str(mesh), "-o", str(out), "--fits", *FAST]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    ready = wait_until_handled(process)
    assert process.communicate(timeout=300) and process.returncode == 0
    work = time.perf_counter() - ready
    out.unlink()
    for share in (0.5, 0.9):
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready = wait_until_handled(process)
        time.sleep(max(0.0, ready + share * work - time.perf_counter()))
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
        if process.returncode == 0:  # it had finished
            out.unlink()
            continue
        assert process.returncode == 143, (share, process.returncode, err)
        assert err.strip() == "pvrelief: terminated"
        assert leftovers(tmp_path) == []
        if out.exists():  # terminated after the output was renamed into place: it is whole
            assert "relief_fits" in pv.read(out).point_data
            out.unlink()
