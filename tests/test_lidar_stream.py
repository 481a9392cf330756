"""LiDAR beyond memory: files streamed into the grid, mosaics of tiles, COPC, and their bad inputs.

Every gridding here is compared with :func:`pvrelief.lidar.grid_points` of the
same points held in memory (the reference): the same frame, the same holes,
the same heights to float64 rounding (the points of a cell are summed in
another order).
"""

import io
import struct

import numpy as np
import pytest

laspy = pytest.importorskip("laspy")

import pvrelief  # noqa: E402
from pvrelief import cli, lidar, lidar_stream  # noqa: E402
from pvrelief.raster import Georeference  # noqa: E402

FAST = ["--scales", "5", "9", "--directions", "4", "--backend", "numpy", "-q"]
OFFSETS = [500000.0, 4000000.0, 0.0]  # one for every tile: the merged cloud has the very same coordinates


def header(epsg=32633, scale=0.001, offsets=OFFSETS):
    import pyproj

    h = laspy.LasHeader(point_format=6, version="1.4")
    h.scales, h.offsets = [scale] * 3, list(offsets)
    if epsg is not None:
        h.add_crs(pyproj.CRS.from_epsg(epsg))
    return h


def write_cloud(path, x, y, z, classification, **options):
    cloud = laspy.LasData(header(**options))
    cloud.x, cloud.y, cloud.z = x, y, z
    cloud.classification = classification
    cloud.write(str(path))
    return path


def surface(x, y):
    x, y = x - 500000.0, y - 4000000.0
    return 300.0 + 5.0 * np.sin(x / 15.0) * np.cos(y / 20.0) + 0.02 * x + 0.5 * (x > 61.0)  # a step: a cliff


def points_of(paths):
    """The points of files, as laspy scales them: ``(x, y, z, classification)``."""
    parts = [laspy.read(str(p)) for p in paths]
    return tuple(np.concatenate([np.asarray(getattr(c, name)) for c in parts])
                 for name in ("x", "y", "z", "classification"))


def reference(paths, *, classes="ground", **options):
    x, y, z, c = points_of(paths)
    keep = c == 2 if classes == "ground" else np.ones(len(x), bool)
    return lidar.grid_points(x[keep], y[keep], z[keep], **options)


def assert_same_grid(elevation, transform, expected, expected_transform):
    assert transform == expected_transform
    assert elevation.shape == expected.shape
    np.testing.assert_array_equal(np.isnan(elevation), np.isnan(expected))
    np.testing.assert_allclose(elevation, expected, rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def tiles(tmp_path_factory):
    """Six tiles of 60 x 50 m (2 rows of 3), 8 points per m^2 (a quarter of them trees 9 m up), with holes.

    A narrow gap (2 m) runs across a tile border, so that a small hole is shared by two tiles; a pond (12 m
    across) straddles another border; the tiles' borders are not on cell boundaries of the default cell.
    """
    folder = tmp_path_factory.mktemp("tiles")
    rng = np.random.default_rng(3)
    for i in range(2):
        for j in range(3):
            n = 24000
            x = rng.uniform(500000 + 60 * j, 500060 + 60 * j, n)
            y = rng.uniform(4000000 + 50 * i, 4000050 + 50 * i, n)
            gap = (np.abs(y - 4000050.0) < 1.0) & (x > 500020) & (x < 500150)
            pond = np.hypot(x - 500120.0, y - 4000030.0) < 6.0
            keep = ~gap & ~pond
            x, y = x[keep], y[keep]
            trees = rng.random(len(x)) < 0.25
            z = surface(x, y) + np.where(trees, 9.0, rng.normal(0, 0.02, len(x)))
            write_cloud(folder / f"tile_{i}_{j}.laz", x, y, z, np.where(trees, 5, 2).astype(np.uint8))
    return folder


@pytest.fixture
def small_parts(monkeypatch):
    """Parts of 5,000 points read in chunks of 1,000: a file is sorted by several tasks, chunk by chunk."""
    monkeypatch.setattr(lidar_stream, "POINTS_PER_PART", 5000)
    monkeypatch.setattr(lidar_stream, "CHUNK_POINTS", 1000)


@pytest.mark.parametrize("cell_size", [None, 1.0, 0.7])
def test_mosaic_of_a_folder_of_tiles_equals_the_gridding_of_the_merged_points(tiles, small_parts, cell_size):
    files = sorted(tiles.glob("*.laz"))
    expected, expected_transform = reference(files, cell_size=cell_size)
    assert np.isnan(expected).any() and (~np.isnan(expected)).sum() > 0.9 * expected.size  # the pond stays
    elevation, gridded = lidar_stream.grid_to_array(tiles, cell_size=cell_size)
    assert_same_grid(elevation, gridded.frame.transform, expected, expected_transform)
    assert "ground points (class 2)" in gridded.description and "in 6 files" in gridded.description
    # a list of the files, in another order, is the same mosaic
    elevation, gridded = lidar_stream.grid_to_array([str(p) for p in files[::-1]], cell_size=cell_size)
    assert_same_grid(elevation, gridded.frame.transform, expected, expected_transform)


@pytest.mark.parametrize("chunk", [32, 80])
def test_tiled_gridding_to_zarr_equals_the_gridding_of_the_merged_points(tiles, small_parts, tmp_path, chunk):
    dask = pytest.importorskip("dask")
    from pvrelief.tiled import open_raster

    expected, expected_transform = reference(sorted(tiles.glob("*.laz")))
    with dask.config.set(scheduler="threads"):
        gridded = lidar_stream.grid_to_zarr(tiles, tmp_path / "dem.zarr", chunk=chunk)
    dem, info = open_raster(tmp_path / "dem.zarr", chunks=chunk)
    assert dem.chunksize == (chunk, chunk)
    assert_same_grid(dem.compute(), info.georeference.transform, expected, expected_transform)
    assert gridded.frame.transform == expected_transform and np.isnan(info.nodata)
    from pyproj import CRS

    assert CRS.from_wkt(info.georeference.crs).to_epsg() == 32633
    assert [p.name for p in tmp_path.iterdir()] == ["dem.zarr"]  # no scratch left


def test_the_tiles_border_cells_take_the_points_of_both_tiles(tiles):
    """No seam: the cells a tile border crosses take the mean of the points of both tiles."""
    files = sorted(tiles.glob("*.laz"))
    elevation, gridded = lidar_stream.grid_to_array(tiles, cell_size=0.7)  # 60 m is no multiple of 0.7
    frame = gridded.frame
    border = int((500060.0 - frame.west) / frame.cell)  # the column the border x = 500060 crosses
    assert frame.west + border * frame.cell < 500060.0 < frame.west + (border + 1) * frame.cell
    x, y, z, c = points_of(files)
    ground = c == 2
    row, col = frame.indices(x, y)
    shared = 0
    for r in range(frame.rows):
        cell = ground & (col == border) & (row == r)
        if (cell & (x < 500060.0)).any() and (cell & (x >= 500060.0)).any():  # points of both tiles
            np.testing.assert_allclose(elevation[r, border], z[cell].mean(), rtol=0, atol=1e-9)
            shared += 1
    assert shared > frame.rows / 4


def test_render_raster_of_tiles_is_the_picture_of_the_merged_cloud(tiles, tmp_path, capsys):
    """Seen as a picture: the mosaic of the six tiles and one file of all their points give the same pixels."""
    rasterio = pytest.importorskip("rasterio")
    pytest.importorskip("dask")
    files = sorted(tiles.glob("*.laz"))
    x, y, z, c = points_of(files)
    merged = write_cloud(tmp_path / "merged.laz", x, y, z, c)
    pictures = []
    for name, source in (("mosaic", [str(tiles)]), ("merged", [str(merged)]), ("list", list(map(str, files)))):
        out = tmp_path / f"{name}.tif"
        code = cli.main(["render-raster", *source, "-o", str(out), "--chunk", "64", *FAST])
        assert code == 0, capsys.readouterr().err
        with rasterio.open(out) as f:
            pictures.append(f.read())
            assert f.crs.to_epsg() == 32633
    mosaic, whole, listed = (p.astype(int) for p in pictures)
    np.testing.assert_array_equal(mosaic, listed)
    np.testing.assert_array_equal(mosaic[3], whole[3])  # the same cells hold data (alpha)
    # the heights agree to 1e-9 m: a shade may round to the next level in a rare pixel, never more
    assert np.abs(mosaic - whole).max() <= 1 and np.count_nonzero(mosaic != whole) <= 1e-3 * mosaic.size
    assert not any(p.name.startswith(".pvrelief") for p in tmp_path.iterdir())  # the scratch DEM is gone


def test_a_large_file_is_streamed_into_the_grid_as_in_memory(tiles, small_parts, monkeypatch, tmp_path):
    """pvrelief.read of a file of more than STREAM_POINTS points: gridded chunk by chunk, the same grid."""
    path = sorted(tiles.glob("*.laz"))[2]  # half the pond: cells without data
    in_memory = pvrelief.read(path)
    monkeypatch.setattr(lidar, "STREAM_POINTS", 10000)
    streamed = pvrelief.read(path)
    assert streamed.dimensions == in_memory.dimensions and streamed.spacing == in_memory.spacing
    assert Georeference.of(streamed) == Georeference.of(in_memory)
    np.testing.assert_array_equal(streamed["relief_valid"], in_memory["relief_valid"])
    np.testing.assert_allclose(streamed["relief_height"], in_memory["relief_height"], rtol=0, atol=1e-9)


def test_holes_are_told_small_or_large_across_tiles_and_filled_as_on_the_whole_grid(tmp_path):
    """A 4-cell-wide gap crossing 15 tiles is filled; a like gap leading into a pond far away stays nodata."""
    dask = pytest.importorskip("dask")
    cx, cy = np.meshgrid(np.arange(240) + 0.5, np.arange(160) + 0.5)
    x, y = cx.ravel() + 500000.0, cy.ravel() + 4000000.0
    u, v = cx.ravel(), cy.ravel()
    hole = (v > 30) & (v < 34) & (u > 5) & (u < 235)  # small: 4 cells across, 230 long
    hole |= (v > 70) & (v < 74) & (u > 5) & (u < 200)  # as narrow, but it opens into the pond
    hole |= (u > 200) & (u < 230) & (v > 60) & (v < 90)  # the pond, 30 cells across
    hole |= (np.abs(u - 0.5 * v - 60) < 1.6) & (v > 100) & (v < 155)  # a slanted small one
    keep = ~hole
    path = write_cloud(tmp_path / "holes.laz", x[keep], y[keep], surface(x, y)[keep] + 0.01 * u[keep] * v[keep],
                       np.full(keep.sum(), 2, np.uint8))
    expected, expected_transform = reference([path], cell_size=1.0)
    gap = expected[160 - 33 : 160 - 30, 10:230]
    assert np.isfinite(gap).all()  # the reference fills it ...
    assert np.isnan(expected[160 - 73 : 160 - 70, 10:195]).all()  # ... and not the one into the pond
    with dask.config.set(scheduler="threads"):
        lidar_stream.grid_to_zarr(path, tmp_path / "dem.zarr", chunk=32, cell_size=1.0)  # a halo of 60 cells
    import zarr

    dem = zarr.open_group(str(tmp_path / "dem.zarr"), mode="r")["elevation"][:]
    assert_same_grid(dem, expected_transform, expected, expected_transform)


def test_a_header_that_understates_the_bounds_of_its_points(tiles, tmp_path):
    """The blocks follow the headers' bounds; points beyond them still fall in their cells."""
    dask = pytest.importorskip("dask")
    files = sorted(tiles.glob("*.laz"))[:2]
    short = tmp_path / "short.laz"
    data = bytearray(files[1].read_bytes())
    max_x, min_x, max_y = struct.unpack_from("<3d", data, 179)  # LAS 1.4: max x, min x, max y, min y, ...
    struct.pack_into("<3d", data, 179, max_x - 30.0, min_x + 10.0, max_y - 20.0)
    short.write_bytes(bytes(data))
    assert laspy.open(str(short)).header.maxs[0] == max_x - 30.0
    expected, expected_transform = reference(files, cell_size=1.0)
    with dask.config.set(scheduler="threads"):
        lidar_stream.grid_to_zarr([files[0], short], tmp_path / "dem.zarr", chunk=16, cell_size=1.0)
    import zarr

    dem = zarr.open_group(str(tmp_path / "dem.zarr"), mode="r")["elevation"][:]
    assert_same_grid(dem, expected_transform, expected, expected_transform)


def test_all_classes_explicit_classes_and_an_unclassified_mosaic(tiles, tmp_path):
    files = sorted(tiles.glob("*.laz"))[:2]
    elevation, gridded = lidar_stream.grid_to_array(files, cell_size=1.0, classes="all")
    assert_same_grid(elevation, gridded.frame.transform, *reference(files, classes="all", cell_size=1.0))
    trees, _ = lidar_stream.grid_to_array(files, cell_size=2.0, classes=[5])
    ground, _ = lidar_stream.grid_to_array(files, cell_size=2.0)
    assert 8.8 < np.nanmean(trees) - np.nanmean(ground) < 9.2  # the trees stand 9 m over the ground
    with pytest.raises(ValueError, match="no point of class 7"):
        lidar_stream.grid_to_array(files, classes=[7])
    rng = np.random.default_rng(1)
    for k in range(2):
        x, y = rng.uniform(500000 + 30 * k, 500030 + 30 * k, 3000), rng.uniform(4000000, 4000030, 3000)
        write_cloud(tmp_path / f"u{k}.las", x, y, surface(x, y), np.ones(3000, np.uint8), epsg=None)
    elevation, gridded = lidar_stream.grid_to_array(tmp_path)
    assert gridded.crs is None and "(none classified ground)" in gridded.description
    assert_same_grid(elevation, gridded.frame.transform,
                     *reference(sorted(tmp_path.glob("*.las")), classes="all"))


def write_copc(path, x, y, z, classification):
    """A COPC file: a LAZ 1.4 whose first VLR is COPC's info and whose hierarchy EVLR lists one node, the root."""
    h = header(offsets=[float(np.floor(x.min())), float(np.floor(y.min())), 0.0])
    h.vlrs.insert(0, laspy.VLR(user_id="copc", record_id=1, description="copc info", record_data=bytes(160)))
    h.evlrs = laspy.vlrs.vlrlist.VLRList([laspy.VLR(user_id="copc", record_id=1000, description="EPT hierarchy",
                                                    record_data=bytes(32))])
    cloud = laspy.LasData(h)
    cloud.x, cloud.y, cloud.z, cloud.classification = x, y, z, classification
    cloud.write(str(path))  # fewer points than a LAZ chunk: one chunk, the root node's
    data = bytearray(path.read_bytes())
    written = laspy.LasHeader.read_from(io.BytesIO(bytes(data)))
    start = written.offset_to_point_data
    chunk_table = struct.unpack_from("<q", data, start)[0]
    hierarchy = written.start_of_first_evlr + 60  # the EVLR's data, after its header
    mins, maxs = np.asarray(written.mins), np.asarray(written.maxs)
    half = float(np.max(maxs - mins)) / 2
    info = 375 + 54  # the LAS 1.4 header, then the first VLR's header
    assert data[info - 52 : info - 48] == b"copc"
    data[info : info + 160] = struct.pack("<5d2Q2d", *(mins + maxs) / 2, half, half / 64, hierarchy, 32, 0.0,
                                          0.0) + bytes(88)
    data[hierarchy : hierarchy + 32] = struct.pack("<4iQii", 0, 0, 0, 0, start + 8, chunk_table - start - 8, len(x))
    path.write_bytes(bytes(data))
    return path


def test_a_copc_file_is_read_as_the_laz_it_is(tmp_path, capsys):
    rasterio = pytest.importorskip("rasterio")
    rng = np.random.default_rng(5)
    x, y = rng.uniform(500000, 500100, 30000), rng.uniform(4000000, 4000080, 30000)
    path = write_copc(tmp_path / "scan.copc.laz", x, y, surface(x, y), np.full(30000, 2, np.uint8))
    with laspy.CopcReader.open(str(path)) as reader:  # a COPC file, as laspy's COPC reader sees it
        assert len(reader.query()) == 30000
    expected, expected_transform = reference([path])
    elevation, gridded = lidar_stream.grid_to_array(path)
    assert_same_grid(elevation, gridded.frame.transform, expected, expected_transform)
    out = tmp_path / "scan.tif"
    code = cli.main(["render-raster", str(path), "-o", str(out), "--chunk", "32", "--dem", str(tmp_path / "dem.tif"),
                     *FAST])
    assert code == 0, capsys.readouterr().err
    with rasterio.open(tmp_path / "dem.tif") as f:
        assert f.dtypes[0] == "float64" and f.crs.to_epsg() == 32633 and tuple(f.transform)[:6] == (
            expected_transform[0], 0.0, expected_transform[2], 0.0, expected_transform[4], expected_transform[5])
        np.testing.assert_allclose(f.read(1), expected, rtol=0, atol=1e-9)


def test_render_raster_on_a_local_cluster_grids_on_its_workers(tiles, tmp_path, capsys):
    """--scheduler local: the workers sort and grid the tiles; the same DEM and picture as on threads."""
    rasterio = pytest.importorskip("rasterio")
    pytest.importorskip("distributed")
    zarr = pytest.importorskip("zarr")
    pictures = []
    for scheduler in ("threads", "local"):
        out, dem = tmp_path / f"{scheduler}.tif", tmp_path / f"{scheduler}-dem.zarr"
        code = cli.main(["render-raster", str(tiles), "-o", str(out), "--chunk", "64", "--dem", str(dem),
                         "--scheduler", scheduler, "--workers", "2", "--memory-limit", "1GB", *FAST])
        assert code == 0, capsys.readouterr().err
        with rasterio.open(out) as f:
            pictures.append(f.read())
    expected, _ = reference(sorted(tiles.glob("*.laz")))
    for scheduler in ("threads", "local"):
        dem = zarr.open_group(str(tmp_path / f"{scheduler}-dem.zarr"), mode="r")["elevation"][:]
        np.testing.assert_allclose(dem, expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(*pictures)


def test_analyze_and_render_take_a_mosaic(tiles, tmp_path, capsys):
    rasterio = pytest.importorskip("rasterio")
    files = sorted(tiles.glob("*.laz"))
    out = tmp_path / "mosaic.tif"
    code = cli.main(["analyze", str(tiles), "-o", str(out), "--cell-size", "1", *FAST])
    assert code == 0, capsys.readouterr().err
    expected, transform = reference(files, cell_size=1.0)
    with rasterio.open(out) as f:
        assert f.shape == expected.shape and tuple(f.transform)[:6] == (transform[0], 0.0, transform[2], 0.0,
                                                                        transform[4], transform[5])
        visibility = f.read(f.descriptions.index("relief_visibility") + 1)
        np.testing.assert_array_equal(np.isnan(visibility), np.isnan(expected))
    picture = tmp_path / "mosaic.png"
    code = cli.main(["render", *map(str, files[:3]), "--mosaic", "-o", str(picture), "--cell-size", "1", *FAST])
    assert code == 0, capsys.readouterr().err
    assert picture.exists() and len(list(tmp_path.iterdir())) == 2  # one picture of the three


def test_bad_inputs_are_refused_with_a_clear_message(tiles, tmp_path):
    files = sorted(tiles.glob("*.laz"))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="empty.*holds no .las/.laz point cloud.*it is empty"):
        lidar_stream.grid_to_array(empty)
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "readme.txt").write_text("nothing")
    with pytest.raises(ValueError, match="holds no .las/.laz point cloud.*readme.txt"):
        lidar_stream.grid_to_array(notes)
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "a.laz").write_bytes(files[0].read_bytes())
    (mixed / "dem.tif").write_bytes(b"II*\x00")
    with pytest.raises(ValueError, match="other inputs than point clouds.*dem.tif"):
        lidar_stream.grid_to_array(mixed)
    (mixed / "dem.tif").unlink()
    (mixed / "junk.laz").write_bytes(b"LASF" + bytes(300))  # a .laz that is no LAS file
    with pytest.raises(ValueError, match="could not read point cloud .*junk.laz"):
        lidar_stream.grid_to_array(mixed)
    with pytest.raises(ValueError, match="is not a .las/.laz point cloud"):
        lidar_stream.grid_to_array([files[0], tmp_path / "notes" / "readme.txt"])
    with pytest.raises(ValueError, match="given twice"):
        lidar_stream.grid_to_array([files[0], files[1], files[0]])
    with pytest.raises(ValueError, match="no such file"):
        lidar_stream.grid_to_array([files[0], tmp_path / "missing.laz"])
    rng = np.random.default_rng(2)
    x, y = rng.uniform(500000, 500050, 500), rng.uniform(4000000, 4000050, 500)
    other = write_cloud(tmp_path / "utm34.laz", x, y, surface(x, y), np.full(500, 2, np.uint8), epsg=32634)
    with pytest.raises(ValueError, match="mixed CRS.*EPSG:32633.*utm34.laz.*EPSG:32634"):
        lidar_stream.grid_to_array([files[0], other])
    bare = write_cloud(tmp_path / "bare.laz", x, y, surface(x, y), np.full(500, 2, np.uint8), epsg=None)
    with pytest.raises(ValueError, match="mixed CRS.*bare.laz.*no CRS"):
        lidar_stream.grid_to_array([files[0], bare])
    # an empty tile is left out of a mosaic, with a warning
    hollow = write_cloud(tmp_path / "hollow.laz", np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.uint8))
    with pytest.warns(UserWarning, match="hollow.laz.*holds no points: left out"):
        elevation, _ = lidar_stream.grid_to_array([files[0], hollow], cell_size=1.0)
    assert_same_grid(elevation, _.frame.transform, *reference([files[0]], cell_size=1.0))
    # a truncated tile: its points stop before its header's count
    cut = tmp_path / "cut.las"
    x, y = rng.uniform(500000, 500050, 5000), rng.uniform(4000000, 4000050, 5000)
    write_cloud(cut, x, y, surface(x, y), np.full(5000, 2, np.uint8))
    cut.write_bytes(cut.read_bytes()[:-30 * 2000])
    with pytest.raises(ValueError, match="cut.las.*truncated"):
        lidar_stream.grid_to_array([files[0], cut])


@pytest.mark.parametrize(
    "command, needle",
    [
        (["render-raster", "{empty}", "-o", "{tmp}/out.tif"], "holds no .las/.laz point cloud"),
        (["render-raster", "{a}", "{utm34}", "-o", "{tmp}/out.tif"], "mixed CRS"),
        (["render-raster", "{a}", "{tmp}/notes.txt", "-o", "{tmp}/out.tif"], "not a .las/.laz point cloud"),
        (["render-raster", "{a}", "-o", "{tmp}/out.tif", "--dem", "{tmp}/dem.png"], "the DEM must be"),
        (["render-raster", "{tmp}/dem.npy", "-o", "{tmp}/out.tif", "--dem", "{tmp}/dem.zarr"], "only point clouds"),
        (["analyze", "{empty}", "-o", "{tmp}/out.vti"], "not a file"),
        (["analyze", "{a}", "{utm34}", "-o", "{tmp}/out.vti"], "mixed CRS"),
        (["render", "{a}", "{tmp}/notes.txt", "--mosaic", "-o", "{tmp}/out.png"], "not a .las/.laz point cloud"),
        (["render", "{tmp}/dem.npy", "--mosaic", "-o", "{tmp}/out.png"], "dem.npy: --mosaic grids .las/.laz"),
    ],
)
def test_cli_bad_mosaics_give_one_line_and_exit_2(tiles, tmp_path, capsys, command, needle):
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.txt").write_text("nothing")
    np.save(tmp_path / "dem.npy", np.add.outer(np.arange(40.0), np.arange(50.0)))
    rng = np.random.default_rng(2)
    x, y = rng.uniform(500000, 500050, 500), rng.uniform(4000000, 4000050, 500)
    write_cloud(tmp_path / "utm34.laz", x, y, surface(x, y), np.full(500, 2, np.uint8), epsg=32634)
    names = {"tmp": tmp_path, "empty": tmp_path / "empty", "a": sorted(tiles.glob("*.laz"))[0],
             "utm34": tmp_path / "utm34.laz"}
    code = cli.main([part.format(**names) for part in command])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert needle in err
    assert not any(p.name.startswith("out") for p in tmp_path.iterdir())
