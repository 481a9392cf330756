"""Tiled analysis on Dask: equal to the single-piece result (no seams), shading per cell, streaming I/O, CLI."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

da = pytest.importorskip("dask.array")
dask = pytest.importorskip("dask")

import pvrelief  # noqa: E402
from pvrelief._opencl import opencl_available  # noqa: E402

tiled = pytest.importorskip("pvrelief.tiled")

SCALES, DIRECTIONS, SPACING = (9, 25), 4, (1.0, 1.25)
SUPPORT = SCALES[-1] - 1  # cells along x: tiles below are smaller than this
CHUNKS = (14, 19)
# the fits and the combination tile by tile; the landform's own tiles are tested on their own (its halo is wide)
ANALYSIS = {"scales": SCALES, "directions": DIRECTIONS, "relief_scale": 0.0}


@pytest.fixture(scope="module")
def raster():
    """A rough height field with an offset (float32 matters), a masked hole near a tile corner."""
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:56, 0:76]
    z = 50.0 + 0.4 * np.sin(x / 3.0) * np.cos(y / 5.0) + rng.normal(size=(56, 76)).cumsum(1) * 0.03
    valid = np.ones(z.shape, np.uint8)
    valid[26:31, 36:41] = 0
    return z, valid


_single_cache = {}


def single_piece(raster, backend, **combine_params):
    """``combine(analyze(height_field))`` reshaped to rasters: the reference the tiles must match."""
    key = (backend, tuple(sorted(combine_params.items())))
    if key not in _single_cache:
        z, valid = raster
        grid = pvrelief.height_field(z, spacing=SPACING)
        grid.point_data["relief_valid"] = valid.ravel()
        analysis = pvrelief.analyze(grid, **ANALYSIS, backend=backend)
        result = pvrelief.combine(analysis, backend=backend, **combine_params)
        out = {}
        for name, _ in tiled.PRODUCTS:
            values = np.asarray(result.point_data[name])
            out[name] = values.reshape(z.shape + values.shape[1:])
        _single_cache[key] = out
    return _single_cache[key]


def tiled_arrays(raster, backend, **params):
    z, valid = raster
    return tiled.relief_arrays(
        da.from_array(z, chunks=CHUNKS), valid=da.from_array(valid, chunks=CHUNKS), spacing=SPACING,
        **ANALYSIS, backend=backend, **params,
    )  # fmt: skip


def assert_same(result, reference, backend):
    for name, expected in reference.items():
        got = np.asarray(result[name])
        assert got.shape == expected.shape, name
        if backend == "numpy":
            # the same float64 code on the same samples: bit for bit, seams would show at once
            np.testing.assert_array_equal(got, expected, err_msg=name)
        else:
            # float32 kernels re-centre heights per tile: round-off only (near-degenerate cubics move most)
            diff = np.abs(got - expected).reshape(len(got.reshape(-1, *expected.shape[2:])), -1).max(1)
            assert np.quantile(diff, 0.995) < 1e-4, name
            assert diff.max() < 5e-2, name


BACKENDS = ["numpy", pytest.param("opencl", marks=pytest.mark.skipif(not opencl_available(), reason="no OpenCL"))]


def test_tiles_are_smaller_than_the_support_but_not_than_the_halo():
    rows, cols = tiled.halo(scales=SCALES, directions=DIRECTIONS, spacing=SPACING)
    assert max(CHUNKS) < SUPPORT
    assert CHUNKS[0] >= rows and CHUNKS[1] >= cols


@pytest.mark.parametrize("backend", BACKENDS)
def test_threaded_equals_single_piece(raster, backend):
    params = {"scale_weights": (1.0, 0.5), "gamma": 2.0, "beta": 1.5}
    out = tiled_arrays(raster, backend, **params)
    assert out["relief_alpha"].numblocks == (4, 4)
    with dask.config.set(scheduler="threads", num_workers=2):
        (result,) = dask.compute(dict(out))
    assert_same(result, single_piece(raster, backend, **params), backend)


def test_local_cluster_equals_single_piece(raster):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as client:
            result = client.compute(dict(tiled_arrays(raster, "numpy"))).result()
    assert_same(result, single_piece(raster, "numpy"), "numpy")


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_job_run_in_one_piece_equals_single_piece(raster, backend):
    z, valid = raster
    job = tiled.relief_job(z, valid=valid, spacing=SPACING, **ANALYSIS, backend=backend)
    result = job.run(z, valid)  # NumPy in, NumPy out: no dask array
    assert all(type(values) is np.ndarray for values in result.values())
    # the vertical scale of the same lattice of samples as the tiles'
    assert result.vertical_scale == tiled_arrays(raster, backend).vertical_scale == job.vertical_scale
    assert result.support_length == job.support_length
    assert_same(result, single_piece(raster, backend), backend)
    # shaded at once, it is the tiles' picture (but for the round-off of OpenCL's tiles, as above)
    picture, tiles = tiled.shade(result), tiled.shade(tiled_arrays(raster, backend)).compute()
    if backend == "numpy":
        np.testing.assert_array_equal(picture, tiles)
    else:
        differ = picture != tiles
        assert np.abs(picture.astype(int) - tiles).max() <= 1 and differ.mean() < 0.01


def test_bands_of_a_picture_share_no_key_with_two_tasks(tmp_path, caplog):
    """Tiles split across two bands of the GeoTIFF writer (grown tiles, a partial last row) keep one task each.

    Each band is a computation of its own; were they fused per band, a key would reach the scheduler with
    two different tasks (dask warns "different run_spec": it may deadlock).
    """
    distributed = pytest.importorskip("distributed")
    rows, cols = np.mgrid[0:100, 0:70]
    height = da.from_array(np.sin(cols / 5.0) * np.cos(rows / 7.0), chunks=32)  # last chunk 4 rows: grown
    picture = tiled.shade(tiled.relief_arrays(height, scales=(9,), directions=4, backend="numpy"))
    assert picture.chunks[0] != (32, 32, 32, 4)  # grown to the halo: 36 rows, split between two bands of 32
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        with dask.config.set(scheduler=client), caplog.at_level("WARNING", logger="distributed.scheduler"):
            tiled.write_geotiff(picture, tmp_path / "picture.tif", tile=16)
    assert not [r for r in caplog.records if "run_spec" in r.getMessage()]


def test_tiles_grown_to_the_halo_still_agree(raster):
    z, valid = raster
    out = tiled.relief_arrays(da.from_array(z, chunks=5), valid=valid, spacing=SPACING, **ANALYSIS,
                              backend="numpy")
    assert min(out["relief_alpha"].chunks[1][:-1]) >= tiled.halo(scales=SCALES, directions=DIRECTIONS,
                                                                  spacing=SPACING)[1]
    reference = single_piece(raster, "numpy")["relief_visibility"]
    np.testing.assert_array_equal(out["relief_visibility"].compute(), reference)


def test_the_landform_is_taken_out_tile_by_tile_without_seams():
    """The landform's filter reaches far: tiles extended by its reach give the single-piece relief, as do the
    vertical scale and the thresholds of the automatic feature filter, chosen once for the whole raster."""
    rng = np.random.default_rng(5)
    y, x = np.mgrid[0:96, 0:120]
    z = 30 * np.sin(x / 40.0) * np.cos(y / 30.0) + rng.normal(size=x.shape).cumsum(0) * 0.05
    chosen = {"scales": (5, 9), "directions": 4, "relief_scale": 4.0}
    grid = pvrelief.height_field(z, spacing=1.0)
    single = pvrelief.combine(pvrelief.analyze(grid, **chosen, backend="numpy"), backend="numpy")
    out = tiled.relief_arrays(da.from_array(z, chunks=48), spacing=1.0, **chosen, backend="numpy")
    assert out["relief_visibility"].numblocks == (2, 3) and out.landform_scale == 4.0
    assert out.vertical_scale == pytest.approx(float(single.field_data["relief_vertical_scale"][0]), rel=1e-12)
    for name in ("relief_visibility", "relief_curvature", "relief_membership"):
        expected = np.asarray(single.point_data[name]).reshape(out[name].shape)
        np.testing.assert_allclose(out[name].compute(), expected, atol=1e-9, err_msg=name)
    # the shading normals too, of the relief less the landform (float32, as analyze stores them)
    expected = np.asarray(single.point_data["relief_detail_normal"]).reshape(out["relief_detail_normal"].shape)
    np.testing.assert_allclose(out["relief_detail_normal"].compute(), expected, atol=1e-6)
    # without the landform, the hills' bends colour the slopes: the relief's curvature is another
    flat = tiled.relief_arrays(da.from_array(z, chunks=48), spacing=1.0, scales=(5, 9), directions=4,
                               relief_scale=0.0, backend="numpy")
    assert np.abs(flat["relief_curvature"].compute() - out["relief_curvature"].compute()).mean() > 1e-3


def test_missing_cells_as_nan_fall_back(raster):
    z, _ = raster
    holed = z.copy()
    holed[:3, :4] = np.nan  # at the corner: nothing to fill from inside the tile but the tile itself
    out = tiled.relief_arrays(da.from_array(holed, chunks=CHUNKS), spacing=SPACING, **ANALYSIS,
                              feature_filter=None, backend="numpy")
    (result,) = dask.compute(dict(out))
    for name, values in result.items():
        assert np.all(np.isfinite(values)), name
    assert np.all(result["relief_alpha"][:3, :4] == 0)
    np.testing.assert_array_equal(result["relief_membership"][:3, :4], np.broadcast_to([0, 1, 0], (3, 4, 3)))
    assert np.all(result["relief_alpha"][20:30, 50:60] > 0)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="height must be a 2D"):
        tiled.relief_arrays(da.zeros((4, 4, 4)))
    with pytest.raises(ValueError, match="valid must have the shape"):
        tiled.relief_arrays(da.zeros((8, 8)), valid=np.ones((8, 9)))
    with pytest.raises(ValueError, match="spacing"):
        tiled.relief_arrays(da.zeros((8, 8)), spacing=-1.0)
    with pytest.raises(ValueError, match="scale_weights"):
        tiled.relief_arrays(da.zeros((8, 8)), scales=(9,), scale_weights=(1.0, 2.0))


def test_xarray_input_keeps_coordinates(raster):
    xr = pytest.importorskip("xarray")
    z, _ = raster
    field = xr.DataArray(da.from_array(z, chunks=CHUNKS), dims=("y", "x"),
                         coords={"y": np.arange(z.shape[0]) * SPACING[1], "x": np.arange(z.shape[1]) * SPACING[0]})
    ds = tiled.relief_arrays(field, spacing=SPACING, **ANALYSIS, backend="numpy")
    assert ds["relief_membership"].dims == ("y", "x", "relief_membership_component")
    np.testing.assert_array_equal(ds["x"].values, field["x"].values)
    assert ds.attrs["relief_directions"] == DIRECTIONS


# ----------------------------------------------------------------------------- shading


def test_litsphere_lookup_orientation():
    from pvrelief.shading.cells import litsphere_lookup

    h, w = 16, 20
    u = (np.arange(w) + 0.5) / w  # texel centres
    v = 1 - (np.arange(h) + 0.5) / h  # row 0 is the top of the picture: v = 1
    picture = np.zeros((h, w, 3))
    picture[..., 0], picture[..., 1] = u[None, :], v[:, None]
    normals = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, -0.6, 0.8], [-0.3, 0.4, np.sqrt(0.75)]])
    rgb = litsphere_lookup(picture, normals)
    np.testing.assert_allclose(rgb[:, 0], 0.5 + 0.5 * normals[:, 0], atol=1 / 255)
    np.testing.assert_allclose(rgb[:, 1], 0.5 + 0.5 * normals[:, 1], atol=1 / 255)


def test_shading_formulas_on_single_cells():
    from pvrelief.shading.cells import light_direction, litsphere_lookup, shade_cells
    from pvrelief.shading.litspheres import default_litspheres

    up = np.array([[0.0, 0.0, 1.0]])
    tilted = np.array([[0.6, 0.0, 0.8]])
    cell = {"relief_membership": np.array([[0.0, 1.0, 0.0]]), "relief_alpha": np.zeros(1),
            "relief_visibility": np.array([0.25]), "relief_curvature": np.zeros(1),
            "relief_normal": tilted, "relief_detail_normal": up}
    white = (1.0, 1.0, 1.0)
    plain = shade_cells(cell, style="plain", support_length=1.0, base_color=white, light=(315, 30))
    np.testing.assert_allclose(plain, 0.5, atol=1e-12)  # n . l = sin(30 deg)
    enhanced = shade_cells(cell, style="enhanced_normals", support_length=1.0, base_color=white, light=(90, 0))
    np.testing.assert_allclose(enhanced, 0.6, atol=1e-12)  # the enhanced normal, light due east
    access = shade_cells(cell, style="accessibility", support_length=1.0, base_color=white, light=(0, 90), lambda_=2)
    np.testing.assert_allclose(access, 0.25**2, atol=1e-12)
    # zero curvature: radiance scaling is the identity
    np.testing.assert_allclose(shade_cells(cell, style="radiance_scaling", support_length=1.0, light=(315, 30)),
                               shade_cells(cell, style="plain", support_length=1.0, light=(315, 30)), atol=1e-12)
    # convexity (curvature < 0) brightens a lit cell, as in the shader
    convex = dict(cell, relief_curvature=np.array([-0.5]))
    assert (shade_cells(convex, style="radiance_scaling", support_length=1.0, base_color=(0.8,) * 3, light=(0, 90))
            > 0.8 + 1e-3).all()
    # alpha 0: the base lit-sphere; alpha 1 on a convexity: the convex one
    pictures = default_litspheres()
    np.testing.assert_allclose(shade_cells(cell, style="features", support_length=1.0),
                               litsphere_lookup(pictures["base"], up), atol=1e-12)
    convex_feature = dict(cell, relief_alpha=np.ones(1), relief_membership=np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(shade_cells(convex_feature, style="features", support_length=1.0),
                               litsphere_lookup(pictures["convex"], up), atol=1e-12)
    assert light_direction(90, 0) @ np.array([1.0, 0, 0]) == pytest.approx(1.0)


def test_tiled_picture_equals_single_piece_picture(raster):
    from pvrelief.shading.cells import shade_cells

    out = tiled_arrays(raster, "numpy")
    image = tiled.shade(out, style="combined", enhancement=2.0, backend="numpy").compute()
    reference = single_piece(raster, "numpy")
    expected = np.round(shade_cells(reference, style="combined", support_length=out.support_length,
                                    enhancement=2.0) * 255).astype(np.uint8)
    assert image.dtype == np.uint8 and image.shape == raster[0].shape + (3,)
    np.testing.assert_array_equal(image, expected)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50  # a picture, not a flat colour


@pytest.mark.skipif(not opencl_available(), reason="no OpenCL")
@pytest.mark.parametrize("style, params", [("combined", {}), ("combined", {"lambda_": 0.0, "enhancement": 3.0}),
                                           ("features", {}), ("plain", {})])
def test_cells_shaded_on_opencl_are_the_numpy_ones(raster, style, params):
    out = tiled_arrays(raster, "numpy")
    numpy = tiled.shade(out, style=style, backend="numpy", **params).compute()
    device = tiled.shade(out, style=style, backend="opencl", **params).compute()  # plain: NumPy, a lambert style
    assert numpy.std() > 10
    difference = np.abs(numpy.astype(int) - device.astype(int))
    assert difference.max() <= 1 and (difference > 0).mean() < 1e-3  # float32 against float64 rounding


# ----------------------------------------------------------------------------- I/O and CLI

def _georeference(spacing=(2.0, 2.0)):
    from pyproj import CRS

    from pvrelief.raster import Georeference

    # British National Grid, cells of `spacing` metres from (564000, 147000) at the north-west corner
    return Georeference(CRS.from_epsg(27700).to_wkt(), (spacing[0], 0.0, 564000.0, 0.0, -spacing[1], 147000.0))


def _same_crs(wkt, epsg):
    from pyproj import CRS

    return CRS.from_wkt(wkt).to_epsg() == epsg


def test_geotiff_round_trip_streams_bands_and_keeps_georeferencing(tmp_path):
    import rasterio

    z = np.random.default_rng(0).normal(size=(70, 90)).astype(np.float32)
    path = tmp_path / "dem.tif"
    bands = []
    source = da.from_array(z, chunks=(16, 32))
    geo = _georeference()
    tiled.write_geotiff(source, path, info=tiled.RasterInfo(georeference=geo), tile=16, progress=bands.append,
                        nodata=-9999.0)
    assert bands == [16, 16, 16, 16, 6]  # written band by band, never whole
    dem, info = tiled.open_raster(path, chunks=(32, 40))
    assert dem.chunksize == (32, 40)
    np.testing.assert_array_equal(dem.compute(), z)
    assert info.spacing == (2.0, 2.0) and info.nodata == -9999.0
    assert info.georeference.transform == geo.transform and _same_crs(info.georeference.crs, 27700)
    # a shaded picture keeps them too, as a Cloud-Optimised GeoTIFF with overviews
    rgba = np.random.default_rng(1).integers(0, 255, (700, 900, 4), dtype=np.uint8)
    big = tiled.RasterInfo(georeference=_georeference((0.2, 0.2)))
    tiled.write_geotiff(da.from_array(rgba, chunks=(256, 256, 4)), tmp_path / "rgba.tif", info=big, tile=32, cog=True)
    with rasterio.open(tmp_path / "rgba.tif") as f:
        assert f.profile["tiled"] and f.count == 4 and f.overviews(1)
        assert f.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert f.colorinterp[3] == rasterio.enums.ColorInterp.alpha
        assert tuple(f.transform)[:6] == big.georeference.transform and f.crs.to_epsg() == 27700
        np.testing.assert_array_equal(np.moveaxis(f.read(), 0, 2), rgba)


def test_zarr_round_trip_keeps_georeferencing(tmp_path):
    pytest.importorskip("zarr")
    z = np.arange(60 * 50, dtype=np.float32).reshape(60, 50)
    info = tiled.RasterInfo(spacing=(2.0, 2.0), nodata=-9999.0, georeference=_georeference())
    tiled.write_zarr({"elevation": da.from_array(z, chunks=(16, 20)), "other": da.zeros((60, 50), chunks=16)},
                     tmp_path / "dem.zarr", info=info)
    dem, back = tiled.open_raster(tmp_path / "dem.zarr", chunks=24)
    np.testing.assert_array_equal(dem.compute(), z)
    assert back.spacing == (2.0, 2.0) and back.nodata == -9999.0
    assert back.georeference.transform == info.georeference.transform
    assert _same_crs(back.georeference.crs, 27700)


def run_cli(capsys, *argv):
    from pvrelief import cli

    code = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def dem_tif(tmp_path_factory, raster):
    """The test raster as a north-up GeoTIFF with georeferencing, and its heights in the analysis' row order."""
    pytest.importorskip("zarr")
    z, _ = raster
    north_up = z[::-1].astype(np.float32)
    path = tmp_path_factory.mktemp("dem") / "dem.tif"
    tiled.write_geotiff(north_up, path, info=tiled.RasterInfo(georeference=_georeference(SPACING)), tile=16)
    return path, north_up[::-1]


FAST_RASTER = ["--chunk", "16", "--scales", *map(str, SCALES), "--directions", str(DIRECTIONS), "--backend", "numpy",
               "--relief-scale", "0"]


def test_render_raster_cli_writes_a_georeferenced_north_up_picture(capsys, tmp_path, dem_tif):
    import rasterio

    path, height = dem_tif
    out = tmp_path / "out.tif"
    code, stdout, err = run_cli(capsys, "render-raster", path, "-o", out, "--style", "features", "--products",
                                *FAST_RASTER)
    assert code == 0, err
    assert stdout.split() == ["wrote", str(out), "wrote", str(tmp_path / "out-products.tif")]
    assert f"{len(height)}/{len(height)} rows" in err  # progress, band by band
    with rasterio.open(out) as f:
        image = np.moveaxis(f.read(), 0, 2)
        assert f.profile["tiled"] and f.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert tuple(f.transform)[:6] == _georeference(SPACING).transform and f.crs.to_epsg() == 27700
    # the file's picture is north up: the API's picture of the flipped field, flipped back, opaque
    relief = tiled.relief_arrays(da.from_array(height, chunks=16), spacing=SPACING, **ANALYSIS,
                                 backend="numpy")
    picture = tiled.shade(relief, style="features", backend="numpy").compute()  # the command's --backend
    np.testing.assert_array_equal(image[..., :3], picture[::-1])
    assert np.all(image[..., 3] == 255)
    with rasterio.open(tmp_path / "out-products.tif") as f:
        band = f.descriptions.index("relief_visibility") + 1
        assert set(f.dtypes) == {"float32"} and np.isnan(f.nodata)
        np.testing.assert_array_equal(f.read(band)[::-1], relief["relief_visibility"].compute())


def test_render_raster_cli_analyses_a_small_raster_in_one_piece_without_dask(tmp_path, dem_tif):
    """At most 4 tiles (--chunk 64): read whole, no Dask imported, the picture and products of the tiles."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    import rasterio

    path, height = dem_tif
    assert height.size <= 4 * 64**2
    out = tmp_path / "out.tif"
    options = [*FAST_RASTER[2:], "--chunk", "64", "--style", "features", "--products"]
    script = ("import sys; from pvrelief import cli; code = cli.main(sys.argv[1:]); "
              "print(sorted(m for m in ('dask.array', 'distributed', 'xarray', 'zarr') if m in sys.modules)); "
              "sys.exit(code)")
    root = str(Path(pvrelief.__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", script, "render-raster", str(path), "-o", str(out), *options],
                         capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    assert "in one piece" in run.stderr and run.stdout.splitlines()[-1] == "[]"
    relief = tiled.relief_arrays(da.from_array(height, chunks=16), spacing=SPACING, **ANALYSIS,
                                 backend="numpy")
    with rasterio.open(out) as f:
        assert f.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        np.testing.assert_array_equal(np.moveaxis(f.read(), 0, 2)[..., :3],
                                      tiled.shade(relief, style="features", backend="numpy").compute()[::-1])
    with rasterio.open(tmp_path / "out-products.tif") as f:
        band = f.descriptions.index("relief_visibility") + 1
        np.testing.assert_array_equal(f.read(band)[::-1], relief["relief_visibility"].compute())


@pytest.mark.parametrize("chunk", ["16", "64"])  # tiles, one piece
def test_render_raster_cli_warns_of_a_nearly_empty_raster(capsys, tmp_path, raster, chunk):
    import rasterio

    z, _ = raster
    north_up = np.full(z.shape, -9999.0, np.float32)
    north_up[20:24, 30:36] = z[20:24, 30:36]  # 24 of 4256 cells hold data
    path = tmp_path / "sparse.tif"
    info = tiled.RasterInfo(georeference=dataclasses.replace(_georeference(SPACING), nodata=-9999.0), nodata=-9999.0)
    tiled.write_geotiff(north_up, path, info=info, tile=16, nodata=-9999.0)
    out = tmp_path / "out.tif"
    code, _, err = run_cli(capsys, "render-raster", path, "-o", out, "-q", *FAST_RASTER, "--chunk", chunk)
    assert code == 0, err
    assert "warning: " in err and "% of the sampled cells hold data" in err and "mostly transparent" in err
    with rasterio.open(out) as f:
        assert np.count_nonzero(f.read(4)) == 24
    # no cell at all: refused, as render refuses it, and nothing written
    tiled.write_geotiff(np.full(z.shape, -9999.0, np.float32), tmp_path / "empty.tif", info=info, tile=16,
                        nodata=-9999.0)
    code, _, err = run_cli(capsys, "render-raster", tmp_path / "empty.tif", "-o", tmp_path / "none.tif", "-q",
                           *FAST_RASTER, "--chunk", chunk)
    assert code == 2 and "no cell holds data" in err and not (tmp_path / "none.tif").exists()


def test_render_raster_cli_on_a_local_cluster_to_zarr(capsys, tmp_path, dem_tif):
    pytest.importorskip("distributed")
    zarr = pytest.importorskip("zarr")
    path, height = dem_tif
    out = tmp_path / "out.zarr"
    code, _, err = run_cli(capsys, "render-raster", path, "-o", out, "--products", "--scheduler", "local",
                           "--workers", 1, "--memory-limit", "1GB", "-q", *FAST_RASTER)
    assert code == 0, err
    assert err == ""  # -q
    group = zarr.open_group(str(out), mode="r")
    reference = tiled.relief_arrays(da.from_array(height, chunks=16), spacing=SPACING, **ANALYSIS,
                                    backend="numpy")
    # the products are stored north up, as the picture, and are those of the API
    np.testing.assert_array_equal(group["relief_visibility"][:][::-1], reference["relief_visibility"].compute())
    np.testing.assert_array_equal(group["image"][:][::-1, :, :3],
                                  tiled.shade(reference, style="combined", backend="numpy").compute())
    assert group["image"].shape == height.shape + (4,)
    back = tiled.open_raster(out)[1]
    assert back.georeference.transform == _georeference(SPACING).transform and back.spacing == SPACING


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["{tmp}/missing.tif", "-o", "{tmp}/out.tif"], "no such file"),
        (["{dem}", "-o", "{tmp}/out.png"], ".zarr"),
        (["{dem}", "-o", "{tmp}/no/such/dir/out.tif"], "does not exist"),
        (["{dem}", "-o", "{tmp}/out.tif", "--chunk", "20"], "multiple of 16"),
        (["{dem}", "-o", "{tmp}/out.tif", "--scales", "4"], "odd"),
        (["{dem}", "-o", "{tmp}/out.tif", "--scale-weights", "1"], "--scale-weights"),
        (["{dem}", "-o", "{tmp}/out.tif", "--lambda", "-1"], "--lambda"),
        (["{dem}", "-o", "{tmp}/out.tif", "--style", "sketchy"], "invalid choice"),
        (["{dem}", "-o", "{tmp}/out.tif", "--light", "0", "120"], "light"),
        (["{dem}", "-o", "{tmp}/out.tif", "--scheduler", "nowhere"], "--scheduler"),
        (["{dem}", "-o", "{tmp}/out.tif", "--scheduler", "local", "--memory-limit", "lots"], "--memory-limit"),
        (["{tmp}/garbage.tif", "-o", "{tmp}/out.tif"], "garbage.tif"),
        (["{dem}"], "--output"),
    ],
)
def test_render_raster_bad_input_gives_one_line_and_exit_2(capsys, tmp_path, dem_tif, argv, needle):
    (tmp_path / "garbage.tif").write_bytes(b"II*\x00 not a tiff")
    argv = [a.format(tmp=tmp_path, dem=dem_tif[0]) for a in argv]
    code, out, err = run_cli(capsys, "render-raster", *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pvrelief: error: ") and "Traceback" not in err
    assert needle in lines[0]
    assert not (tmp_path / "out.tif").exists()


def test_render_raster_help_has_examples(capsys):
    from pvrelief import cli

    with pytest.raises(SystemExit) as exit_info:
        cli.main(["render-raster", "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and "--scheduler" in text


def test_render_raster_refuses_a_numpy_file_naming_the_command_that_reads_it(capsys, tmp_path):
    np.save(tmp_path / "dem.npy", np.zeros((8, 8)))
    code, _, err = run_cli(capsys, "render-raster", tmp_path / "dem.npy", "-o", tmp_path / "out.tif")
    assert code == 2 and "a NumPy file is read whole: use `pvrelief render" in err
