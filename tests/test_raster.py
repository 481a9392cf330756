"""GDAL rasters: CRS, transform and nodata round trips; COG pictures; products; nodata never filled; bad rasters."""

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
import rasterio.shutil  # noqa: E402, F811  (the submodule, after the skip)
from affine import Affine  # noqa: E402

import pvrelief  # noqa: E402
from pvrelief.raster import Georeference, write_cog, write_products  # noqa: E402
from pvrelief.shading.georeferenced import write_picture  # noqa: E402

TRANSFORM = Affine(2.0, 0.0, 500000.0, 0.0, -3.0, 4000000.0)  # non-square cells, 2 m east, 3 m north


def dem(rows=48, cols=64):
    y, x = np.mgrid[0:rows, 0:cols]
    z = 100.0 + 4.0 * np.sin(x / 5.0) * np.cos(y / 7.0) + 0.05 * x
    z[18:26, 30:40] = -9999.0  # a hole
    return z.astype(np.float32)


def write(path, data, *, driver="GTiff", crs="EPSG:32633", transform=TRANSFORM, nodata=-9999.0, count=1, **kw):
    with rasterio.open(path, "w", driver=driver, width=data.shape[-1], height=data.shape[-2], count=count,
                       dtype=data.dtype, crs=crs, transform=transform, nodata=nodata, **kw) as out:
        out.write(data if count > 1 else data[None])


def analysed(path, **read_options):
    grid = pvrelief.read(path, **read_options)
    return pvrelief.combine(pvrelief.analyze(grid, scales=(5, 9), directions=4, backend="numpy"))


@pytest.mark.parametrize("driver, suffix", [("GTiff", ".tif"), ("AAIGrid", ".asc"), ("HFA", ".img")])
def test_read_keeps_crs_transform_nodata(tmp_path, driver, suffix):
    path = tmp_path / f"dem{suffix}"
    data = dem()
    transform = TRANSFORM if driver != "AAIGrid" else Affine(2.0, 0.0, 500000.0, 0.0, -2.0, 4000000.0)  # square
    if driver == "AAIGrid":
        from rasterio.io import MemoryFile

        with MemoryFile() as memory:  # AAIGrid is a copy-only driver
            with memory.open(driver="GTiff", width=64, height=48, count=1, dtype="float32", crs="EPSG:32633",
                             transform=transform, nodata=-9999.0) as staging:
                staging.write(data[None])
                rasterio.shutil.copy(staging, path, driver="AAIGrid")
    else:
        write(path, data, driver=driver, transform=transform)
    grid = pvrelief.read(path)
    geo = Georeference.of(grid)
    assert geo.transform == tuple(transform)[:6]
    assert rasterio.crs.CRS.from_wkt(geo.crs).to_epsg() == 32633
    assert geo.nodata == -9999.0
    assert grid.spacing[:2] == (transform.a, -transform.e)
    missing = grid["relief_valid"].reshape(48, 64)[::-1] == 0
    np.testing.assert_array_equal(missing, data == -9999.0)
    height = grid["relief_height"].reshape(48, 64)[::-1]
    np.testing.assert_allclose(height[~missing], data[~missing], rtol=1e-6)
    # and through a .vti file
    grid.save(tmp_path / "grid.vti")
    assert Georeference.of(pvrelief.read(tmp_path / "grid.vti")) == geo


def test_vrt_south_up_and_height_units(tmp_path):
    data = dem()
    flipped = Affine(2.0, 0.0, 500000.0, 0.0, 3.0, 4000000.0 - 3.0 * 48)  # row 0 at the south
    write(tmp_path / "south.tif", data[::-1].copy(), transform=flipped)
    rasterio.shutil.copy(tmp_path / "south.tif", tmp_path / "south.vrt", driver="VRT")
    grid = pvrelief.read(tmp_path / "south.vrt")
    assert Georeference.of(grid).transform == tuple(TRANSFORM)[:6]  # turned north up
    height = grid["relief_height"].reshape(48, 64)[::-1]
    np.testing.assert_allclose(height[data != -9999], data[data != -9999], rtol=1e-6)
    # heights in feet over metre cells: the cells are converted to feet
    path = tmp_path / "feet.tif"
    with rasterio.open(path, "w", driver="GTiff", width=64, height=48, count=1, dtype="float32", crs="EPSG:32633",
                       transform=TRANSFORM, nodata=-9999.0) as out:
        out.write(data[None])
        out.units = ("ft",)
    feet = pvrelief.read(path)
    np.testing.assert_allclose(feet.spacing[:2], (2.0 / 0.3048, 3.0 / 0.3048))
    assert Georeference.of(feet).height_unit == "ft"
    # a geographic raster: degrees become metres on the ground
    write(tmp_path / "geo.tif", data, crs="EPSG:4326", transform=Affine(0.001, 0, 10.0, 0, -0.001, 45.0))
    dx, dy, _ = pvrelief.read(tmp_path / "geo.tif").spacing
    assert 78 < dx < 80 and 110 < dy < 112  # at 45 degrees north


def test_products_geotiff_round_trip(tmp_path):
    path = tmp_path / "dem.tif"
    data = dem()
    write(path, data)
    relief = analysed(path)
    out = tmp_path / "products.tif"
    write_products(relief, out)
    with rasterio.open(out) as f:
        assert f.crs.to_epsg() == 32633 and tuple(f.transform)[:6] == tuple(TRANSFORM)[:6]
        assert set(f.dtypes) == {"float32"} and np.isnan(f.nodata)
        names = f.descriptions
        assert {"relief_visibility", "relief_curvature"} <= set(names)
        assert "relief_mean_curvature" in names and "relief_membership_concavity" in names
        visibility = f.read(names.index("relief_visibility") + 1)
        membership = f.read(names.index("relief_membership_convexity") + 1)
    hole = data == -9999.0
    assert np.isnan(visibility[hole]).all() and np.isfinite(visibility[~hole]).all()  # nodata exactly where
    assert np.isnan(membership[hole]).all()
    expected = relief["relief_visibility"].reshape(48, 64)[::-1]
    np.testing.assert_array_equal(visibility[~hole], expected[~hole])


def test_cog_is_valid_and_transparent_on_nodata(tmp_path):
    path = tmp_path / "dem.tif"
    data = dem()
    write(path, data)
    relief = analysed(path)
    out = tmp_path / "picture.tif"
    write_picture(relief, out, style="combined")
    with rasterio.open(out) as f:
        assert f.driver == "GTiff" and f.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert f.profile["tiled"] and f.count == 4 and f.dtypes[0] == "uint8"
        assert f.colorinterp[3] == rasterio.enums.ColorInterp.alpha
        assert f.crs.to_epsg() == 32633 and tuple(f.transform)[:6] == tuple(TRANSFORM)[:6]
        picture = f.read()
    hole = data == -9999.0
    assert (picture[3][hole] == 0).all() and (picture[3][~hole] == 255).all()
    assert len(np.unique(picture[:3, ~hole].T, axis=0)) > 50  # a picture, not a flat colour
    # a large one gets internal overviews, as GDAL's COG driver lays them out
    big = np.random.default_rng(0).integers(0, 256, (1100, 1300, 4), dtype=np.uint8)
    write_cog(big, tmp_path / "big.tif", georeference=Georeference(None, tuple(TRANSFORM)[:6]))
    with rasterio.open(tmp_path / "big.tif") as f:
        assert f.overviews(1) == [2, 4] and f.block_shapes[0] == (512, 512)
        assert f.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"


def test_no_filled_value_shows_next_to_a_hole(tmp_path):
    """On a plane with a hole, every valid cell keeps the plane's normal: the hole's fill enters nothing."""
    y, x = np.mgrid[0:40, 0:50]
    plane = (0.4 * x - 0.2 * y + 10.0).astype(np.float32)
    plane[15:25, 20:30] = -9999.0
    path = tmp_path / "plane.tif"
    write(path, plane, transform=Affine(1.0, 0, 0, 0, -1.0, 40.0))
    relief = analysed(path)
    valid = relief["relief_valid"] == 1
    normal = np.array([-0.4, -0.2, 1.0])  # row 0 of the file is north: y grows northwards, so dz/dy = +0.2
    normal /= np.linalg.norm(normal)
    np.testing.assert_allclose(relief["relief_detail_normal"][valid], np.tile(normal, (valid.sum(), 1)), atol=1e-5)


def test_png_picture_is_transparent_on_nodata(tmp_path):
    skimage_io = pytest.importorskip("skimage.io")
    from pvrelief import cli

    path = tmp_path / "dem.tif"
    data = dem(60, 60)
    data[:] = np.where(data == -9999.0, 100.0, data)
    data[20:40, 20:40] = -9999.0  # a hole in the middle
    write(path, data, transform=Affine(1.0, 0, 0, 0, -1.0, 60.0))
    out = tmp_path / "picture.png"
    assert cli.main([str(path), "-o", str(out)][:0] + ["render", str(path), "-o", str(out), "--scales", "5", "9",
                                                       "--directions", "4", "--size", "300", "300", "-q"]) == 0
    picture = skimage_io.imread(out)
    assert picture.shape == (300, 300, 4)
    assert picture[150, 150, 3] == 0  # the hole's centre
    assert picture[60, 60, 3] == 255 and picture[240, 240, 3] == 255  # data on both sides of it


@pytest.mark.parametrize("case, needle", [
    ("three_bands", "3 bands"),
    ("no_georeferencing", "no georeferencing"),
    ("unknown_crs", "unknown CRS"),
    ("rotated", "rotated"),
])
def test_bad_rasters_give_one_line_and_exit_2(tmp_path, capsys, case, needle):
    from pvrelief import cli

    path = tmp_path / f"{case}.tif"
    data = dem()
    if case == "three_bands":
        write(path, np.stack([data] * 3).astype(np.uint8), count=3, nodata=None)
    elif case == "no_georeferencing":
        import tifffile

        tifffile.imwrite(path, data)
    elif case == "unknown_crs":
        write(path, data, crs='LOCAL_CS["unknown",UNIT["unknown",1],AXIS["X",EAST],AXIS["Y",NORTH]]')
    else:
        write(path, data, transform=Affine(2.0, 0.5, 500000.0, 0.5, -3.0, 4000000.0))
    for argv in (["render", str(path), "-o", str(tmp_path / "out.png")],
                 ["render-raster", str(path), "-o", str(tmp_path / "out.tif")]):
        code = cli.main(argv)
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("pvrelief: error: ") and needle in lines[0], err
    assert not (tmp_path / "out.png").exists() and not (tmp_path / "out.tif").exists()
    # the cell size given, a plain TIFF is read as a grid
    if case == "no_georeferencing":
        assert pvrelief.read(path, spacing=2.0).spacing[:2] == (2.0, 2.0)


def test_render_raster_leaves_nodata_out_of_the_cog_and_the_products(tmp_path, capsys):
    pytest.importorskip("dask")
    from pvrelief import cli

    path = tmp_path / "dem.asc"
    data = dem()
    from rasterio.io import MemoryFile

    with MemoryFile() as memory:
        with memory.open(driver="GTiff", width=64, height=48, count=1, dtype="float32", crs="EPSG:32633",
                         transform=Affine(2.0, 0, 500000.0, 0, -2.0, 4000000.0), nodata=-9999.0) as staging:
            staging.write(data[None])
            rasterio.shutil.copy(staging, path, driver="AAIGrid")
    out = tmp_path / "picture.tif"
    code = cli.main(["render-raster", str(path), "-o", str(out), "--products", "--chunk", "16", "--scales", "5", "9",
                     "--directions", "4", "--backend", "numpy", "-q"])
    assert code == 0, capsys.readouterr().err
    hole = data == -9999.0
    with rasterio.open(out) as f:
        assert f.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG" and f.count == 4 and f.crs.to_epsg() == 32633
        alpha = f.read(4)
    assert (alpha[hole] == 0).all() and (alpha[~hole] == 255).all()
    with rasterio.open(tmp_path / "picture-products.tif") as f:
        assert "relief_membership_inflection" in f.descriptions
        for band in range(1, f.count + 1):
            values = f.read(band)
            assert np.isnan(values[hole]).all() and np.isfinite(values[~hole]).all()
