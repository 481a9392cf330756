"""Outputs never destroy inputs and are complete or absent: pvrelief.safeio and every writer that uses it."""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import pyvista as pv
from PIL import Image

import pvrelief
import pvrelief.export
import pvrelief.shading.picture
from pvrelief import cli
from pvrelief.safeio import TEMP_MARK, atomic_output, check_output, discard, same_file

FAST = ["--scales", "7", "11", "--directions", "4", "-q"]


def run(capsys, *argv):
    code = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def snapshot(path):
    """Every file under ``path`` (a file or a folder) with its bytes."""
    if os.path.isfile(path):
        return {"": open(path, "rb").read()}
    return {os.path.relpath(os.path.join(root, f), path): open(os.path.join(root, f), "rb").read()
            for root, _, files in os.walk(path) for f in files}


def leftovers(folder):
    return [name for name in os.listdir(folder) if name.startswith(TEMP_MARK)]


def unwritable_folder(tmp_path):
    """A folder that takes no new file, for this process (root ignores permission bits)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        (folder / "probe").touch()
    except OSError:
        return folder
    (folder / "probe").unlink()
    if os.path.isdir("/sys"):  # sysfs refuses new files even to root
        try:
            open("/sys/pvrelief-probe", "xb").close()
        except OSError:
            return "/sys"
    pytest.skip("no folder refuses files to this user")


@pytest.fixture
def dem(tmp_path):
    """A small GeoTIFF, a Zarr group holding it as 'elevation', and a .npy of it."""
    zarr = pytest.importorskip("zarr")
    from pvrelief.raster import Georeference, write_geotiff_rows

    y, x = np.mgrid[0:48, 0:48]
    z = (np.sin(x / 4.0) + np.cos(y / 6.0)).astype(np.float32)
    tif = tmp_path / "dem.tif"
    write_geotiff_rows(tif, [(0, z[..., None])], shape=z.shape + (1,), dtype="float32",
                       georeference=Georeference(None, (1.0, 0.0, 0.0, 0.0, -1.0, 48.0)))
    store = tmp_path / "dem.zarr"
    group = zarr.open_group(str(store), mode="w")
    group.attrs["pvrelief_raster"] = {"spacing": [1.0, 1.0]}  # a Zarr raster needs its cell size
    group.create_array("elevation", shape=z.shape, dtype="f4", chunks=(16, 16))[:] = z
    npy = tmp_path / "dem.npy"
    np.save(npy, z)
    return {"tif": tif, "zarr": store, "npy": npy}


# -- check_output -----------------------------------------------------------------------------


def test_same_file_through_symbolic_and_hard_links(tmp_path):
    a = tmp_path / "a.tif"
    a.write_bytes(b"x")
    (tmp_path / "soft.tif").symlink_to(a)
    os.link(a, tmp_path / "hard.tif")
    (tmp_path / "other.tif").write_bytes(b"x")
    assert same_file(a, tmp_path / "soft.tif") and same_file(a, tmp_path / "hard.tif")
    assert same_file(a, tmp_path / "sub" / ".." / "a.tif")
    assert not same_file(a, tmp_path / "other.tif")
    assert not same_file(a, tmp_path / "missing.tif")


@pytest.mark.parametrize("output, needle", [
    ("in.tif", "is the input"),
    ("soft.tif", "is the input"),
    ("hard.tif", "is the input"),
    ("store.zarr", "is the input"),
    ("store.zarr/inner.zarr", "lies inside the input"),
    ("store.zarr/elevation/../x.tif", "lies inside the input"),
])
def test_check_output_refuses_an_output_that_is_an_input(tmp_path, output, needle):
    (tmp_path / "in.tif").write_bytes(b"x")
    (tmp_path / "soft.tif").symlink_to(tmp_path / "in.tif")
    os.link(tmp_path / "in.tif", tmp_path / "hard.tif")
    (tmp_path / "store.zarr" / "elevation").mkdir(parents=True)
    with pytest.raises(ValueError, match=needle):
        check_output(tmp_path / output, [tmp_path / "in.tif", tmp_path / "store.zarr"])
    # a store holding an input (the array of a group) would be replaced with it
    with pytest.raises(ValueError, match="holds the input"):
        check_output(tmp_path / "store.zarr", [tmp_path / "store.zarr" / "elevation"])
    assert check_output(tmp_path / "out.tif", [tmp_path / "in.tif"]) == tmp_path / "out.tif"
    assert leftovers(tmp_path) == []


def test_check_output_refuses_missing_and_unwritable_folders(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        check_output(tmp_path / "no" / "out.png")
    with pytest.raises(ValueError, match="cannot write"):
        check_output(os.path.join(unwritable_folder(tmp_path), "out.png"))


# -- atomic writes ----------------------------------------------------------------------------


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_an_interrupted_write_keeps_the_old_output_and_leaves_nothing(tmp_path, error):
    out = tmp_path / "out.png"
    out.write_bytes(b"old picture")
    with pytest.raises(error):
        with atomic_output(out) as partial:
            assert partial.parent == tmp_path and partial.suffix == ".png" and partial.name.startswith(".")
            partial.write_bytes(b"half a pict")
            raise error
    assert out.read_bytes() == b"old picture"
    assert leftovers(tmp_path) == []


def test_a_folder_output_replaces_the_old_folder_whole(tmp_path):
    out = tmp_path / "out.zarr"
    (out / "stale").mkdir(parents=True)
    with atomic_output(out) as partial:
        (partial / "image").mkdir(parents=True)
    assert sorted(os.listdir(out)) == ["image"]
    assert leftovers(tmp_path) == []


def test_a_link_at_the_output_is_replaced_not_written_through(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_text("keep")
    (tmp_path / "out.txt").symlink_to(target)
    with atomic_output(tmp_path / "out.txt") as partial:
        partial.write_text("new")
    assert target.read_text() == "keep"
    assert not (tmp_path / "out.txt").is_symlink() and (tmp_path / "out.txt").read_text() == "new"


# -- the tiled writers ------------------------------------------------------------------------


def test_tiled_writers_refuse_to_overwrite_what_they_read(dem):
    tiled = pytest.importorskip("pvrelief.tiled")
    for key in ("tif", "zarr"):
        before = snapshot(dem[key])
        source, _ = tiled.open_raster(dem[key], chunks=16)
        with pytest.raises(ValueError, match="is the input|holds the input"):
            tiled.write_zarr({"image": source * 2}, dem[key])
        if key == "tif":
            with pytest.raises(ValueError, match="is the input"):
                tiled.write_geotiff(source * 2, dem[key], tile=16)
        else:
            with pytest.raises(ValueError, match="lies inside the input"):
                tiled.write_zarr({"image": source * 2}, dem[key] / "inner.zarr")
        assert snapshot(dem[key]) == before


@pytest.mark.parametrize("writer", ["geotiff", "zarr", "zarr-delayed"])
def test_tiled_writers_failing_midway_leave_the_old_output_and_no_partial(tmp_path, writer):
    tiled = pytest.importorskip("pvrelief.tiled")
    da = pytest.importorskip("dask.array")
    out = tmp_path / ("old.tif" if writer == "geotiff" else "old.zarr")
    good = da.ones((64, 64), chunks=16, dtype="f4")
    if writer == "geotiff":
        tiled.write_geotiff(good, out, tile=16)
    else:
        tiled.write_zarr(good, out)
    before = snapshot(out)

    def fail_late(block, block_info=None):
        if block_info[0]["chunk-location"] == (3, 3):  # one tile fails; others are being written meanwhile
            raise RuntimeError("worker lost")
        return block + 1

    bad = good.map_blocks(fail_late, dtype="f4")
    with pytest.raises(RuntimeError, match="worker lost"):
        if writer == "geotiff":
            tiled.write_geotiff(bad, out, tile=16)
        elif writer == "zarr":
            tiled.write_zarr(bad, out)
        else:
            # The caller's own graph raises at the first failure while other tasks still run: the caller waits
            # for them (its pool's shutdown) before removing what they write into.
            with ThreadPoolExecutor(2) as pool:
                tiled.write_zarr(bad, out, compute=False).compute(scheduler="threads", pool=pool)
    assert snapshot(out) == before
    if writer == "zarr-delayed":  # nothing runs after a failed task of the caller's graph: a hidden store stays
        assert [name.endswith(out.name) for name in leftovers(tmp_path)] == [True]
        for name in leftovers(tmp_path):
            discard(tmp_path / name)
    assert leftovers(tmp_path) == []
    # and a complete write does replace it
    if writer == "geotiff":
        tiled.write_geotiff(good + 1, out, tile=16)
    else:
        tiled.write_zarr(good + 1, out, compute=False).compute()
    assert float(tiled.open_raster(out, spacing=1.0)[0][0, 0].compute()) == 2.0
    assert leftovers(tmp_path) == []


def test_write_zarr_failing_returns_only_once_no_chunk_is_being_written(tmp_path, monkeypatch):
    """The threaded scheduler raises at the first failed task while others still write: the writer waits for them.

    Otherwise a chunk written after the partial store's removal brings it back after the writer has returned.
    """
    tiled = pytest.importorskip("pvrelief.tiled")
    da = pytest.importorskip("dask.array")
    dask = pytest.importorskip("dask")
    zarr = pytest.importorskip("zarr")
    out = tmp_path / "out.zarr"
    writing, failed, returned = threading.Event(), threading.Event(), threading.Event()
    late_writes = []  # for each chunk written after the failure: whether the writer had returned by its end
    write_chunk = zarr.Array.__setitem__

    def slow_write(self, index, values):
        late = not writing.is_set() and not failed.is_set()
        if late:  # the first chunk written: still being written when the failure comes
            writing.set()
            assert failed.wait(60)
            returned.wait(0.5)  # a writer that does not wait returns meanwhile
        write_chunk(self, index, values)
        if late:
            late_writes.append(returned.is_set())

    def fail_while_writing(block, block_info=None):
        if block_info[0]["chunk-location"] == (3, 3):
            assert writing.wait(60)
            failed.set()
            raise RuntimeError("worker lost")
        return block + 1

    monkeypatch.setattr(zarr.Array, "__setitem__", slow_write)
    bad = da.ones((64, 64), chunks=16, dtype="f4").map_blocks(fail_while_writing, dtype="f4")
    with ThreadPoolExecutor(2) as pool, dask.config.set(scheduler="threads", pool=pool):
        with pytest.raises(RuntimeError, match="worker lost"):
            tiled.write_zarr(bad, out)
        returned.set()
        assert leftovers(tmp_path) == [] and not out.exists()
    assert late_writes == [False]
    assert leftovers(tmp_path) == []


# -- the commands -----------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["render-raster", "{zarr}", "-o", "{zarr}"],
    ["render-raster", "{zarr}", "-o", "{zarr}/inner.zarr"],
    ["render-raster", "{zarr}/elevation", "-o", "{zarr}"],
    ["render-raster", "{tif}", "-o", "{tif}"],
    ["render-raster", "{tif}", "-o", "{hard}"],
    ["render", "{tif}", "-o", "{tif}"],
    ["render", "{tif}", "-o", "{soft}"],
    ["render", "{tif}", "-o", "{hard}"],
    ["analyze", "{vti}", "-o", "{vti}"],
])
def test_commands_refuse_an_output_that_is_their_input_before_any_work(capsys, tmp_path, dem, monkeypatch, argv):
    if argv[0] == "render-raster":
        pytest.importorskip("pvrelief.tiled")
    os.link(dem["tif"], tmp_path / "hard.tif")
    (tmp_path / "soft.tif").symlink_to(dem["tif"])
    vti = tmp_path / "dem.vti"
    pvrelief.height_field(np.load(dem["npy"])).save(vti)
    names = {**dem, "hard": tmp_path / "hard.tif", "soft": tmp_path / "soft.tif", "vti": vti}
    argv = [a.format(**names) for a in argv]
    before = {key: snapshot(path) for key, path in names.items()}

    def no_work(*args, **kwargs):
        raise AssertionError("the work started")

    monkeypatch.setattr(pvrelief.workflow, "analyze_with", no_work)  # the names the commands call
    monkeypatch.setattr(cli.relief, "read", no_work)
    monkeypatch.setattr(cli.relief, "read_grid", no_work)
    code, out, err = run(capsys, *argv, *FAST)
    assert code == 2, err
    assert out == "" and len(err.strip().splitlines()) == 1 and "refusing" in err
    assert {key: snapshot(path) for key, path in names.items()} == before
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("command", ["demo", "render", "analyze", "render-raster"])
def test_an_unwritable_output_folder_fails_at_once_with_one_line(capsys, tmp_path, dem, monkeypatch, command):
    if command == "render-raster":
        render = pytest.importorskip("pvrelief.tiled.render")
        monkeypatch.setattr(render, "open_raster_source", lambda *a, **k: pytest.fail("the work started"))
    folder = unwritable_folder(tmp_path)
    monkeypatch.setattr(pvrelief.workflow, "analyze_with", lambda *a, **k: pytest.fail("the work started"))
    for name in ("read", "read_grid"):
        monkeypatch.setattr(cli.relief, name, lambda *a, **k: pytest.fail("the work started"))
    monkeypatch.setattr(pvrelief.datasets, "load_tablet", lambda *a, **k: pytest.fail("the work started"))
    suffix = {"demo": ".png", "render": ".png", "analyze": ".vti", "render-raster": ".tif"}[command]
    argv = [command] + ([] if command == "demo" else [dem["tif"]]) + ["-o", os.path.join(folder, "out" + suffix)]
    code, out, err = run(capsys, *argv, *(FAST if command != "demo" else ["-q"]))
    assert code == 2
    assert out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("pvrelief: error: ") and "cannot write" in err


def test_render_interrupted_while_writing_the_picture_leaves_no_picture(capsys, tmp_path, dem, monkeypatch):
    out = tmp_path / "out.png"

    def interrupted_screenshot(self, filename=None, **kwargs):
        with open(filename, "wb") as stream:
            stream.write(b"\x89PNG\r\n\x1a\n half")  # a truncated picture
        raise KeyboardInterrupt

    def interrupted_save(self, fp, *args, **kwargs):  # Pillow's writer (pictures other than PNG)
        interrupted_screenshot(None, fp)

    def interrupted_png(picture, path):  # the writer of PNG pictures, the height field's seen from above among them
        interrupted_screenshot(None, path)

    monkeypatch.setattr(pv.Plotter, "screenshot", interrupted_screenshot)
    monkeypatch.setattr(Image.Image, "save", interrupted_save)
    monkeypatch.setattr(pvrelief.shading.picture, "_write_png", interrupted_png)
    code, out_text, err = run(capsys, "render", dem["npy"], "-o", out, *FAST)
    assert code == 130
    assert err.strip() == "pvrelief: interrupted"
    assert not out.exists() and leftovers(tmp_path) == []


def test_analyze_failing_while_saving_keeps_the_old_file(capsys, tmp_path, dem, monkeypatch):
    out = tmp_path / "out.vti"
    out.write_bytes(b"the previous analysis")

    def broken_write(dataset, partial, path):
        with open(partial, "wb") as stream:
            stream.write(b"<VTKFile")
        raise OSError("disk full")

    monkeypatch.setattr(pvrelief.export, "_write_xml", broken_write)
    code, _, err = run(capsys, "analyze", dem["npy"], "-o", out, *FAST)
    assert code == 2 and "disk full" in err
    assert out.read_bytes() == b"the previous analysis" and leftovers(tmp_path) == []
