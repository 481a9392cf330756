"""LAS/LAZ point clouds: gridded to height fields within stated tolerances, CRS kept, bad clouds refused."""

import numpy as np
import pytest

laspy = pytest.importorskip("laspy")

import pvrelief  # noqa: E402
from pvrelief.raster import Georeference  # noqa: E402


def write_cloud(path, x, y, z, classification=None, *, epsg=32633):
    import pyproj

    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = [0.0001, 0.0001, 0.0001]
    header.offsets = [float(np.floor(x.min())) if len(x) else 0.0, float(np.floor(y.min())) if len(y) else 0.0, 0.0]
    if epsg is not None:
        header.add_crs(pyproj.CRS.from_epsg(epsg))
    cloud = laspy.LasData(header)
    cloud.x, cloud.y, cloud.z = x, y, z
    if classification is not None:
        cloud.classification = classification
    cloud.write(str(path))


def surface(x, y):
    return 5.0 * np.sin(x / 15.0) * np.cos(y / 20.0) + 0.02 * x + 300.0


# |grad surface| <= 5/15 + 0.02 (x) and 5/20 (y): at most 0.42 m per m
MAX_SLOPE = np.hypot(5.0 / 15.0 + 0.02, 5.0 / 20.0)


@pytest.fixture(scope="module")
def terrain(tmp_path_factory):
    """A 200 x 150 m LAZ tile: 60,000 ground points on the analytic surface, 20,000 'trees' 8 m above it."""
    rng = np.random.default_rng(7)
    x, y = rng.uniform(500000, 500200, 60000), rng.uniform(4000000, 4000150, 60000)
    tx, ty = rng.uniform(500000, 500200, 20000), rng.uniform(4000000, 4000150, 20000)
    path = tmp_path_factory.mktemp("lidar") / "tile.laz"
    write_cloud(path, np.concatenate([x, tx]), np.concatenate([y, ty]),
                np.concatenate([surface(x, y), surface(tx, ty) + 8.0]),
                np.concatenate([np.full(60000, 2), np.full(20000, 5)]).astype(np.uint8))
    return path


def cell_centres(grid):
    geo = Georeference.of(grid)
    nx, ny, _ = grid.dimensions
    a, _, c, _, e, f = geo.transform
    cols, rows = np.meshgrid(np.arange(nx), np.arange(ny))
    return (c + a * (cols + 0.5))[::-1].ravel(), (f + e * (rows + 0.5))[::-1].ravel()  # the grid's row order


def test_laz_tile_of_an_analytic_surface_is_gridded_within_tolerance(terrain):
    grid = pvrelief.read(terrain)
    # cell from the ground density: sqrt(2 / (60000 / 30000 m^2)) = 1 m
    assert grid.spacing[:2] == (1.0, 1.0)
    assert grid.dimensions[:2] == (200, 150)  # cells aligned to whole metres
    x, y = cell_centres(grid)
    valid = grid["relief_valid"] == 1 if "relief_valid" in grid.point_data else np.ones(grid.n_points, bool)
    error = grid["relief_height"] - surface(x, y)
    # mean of points within a cell: off by at most the slope times half the cell's diagonal (+ curvature)
    bound = MAX_SLOPE * np.sqrt(2) / 2 + 0.01
    assert np.abs(error[valid]).max() < bound
    assert np.sqrt(np.mean(error[valid] ** 2)) < 0.1  # a few centimetres on average
    # the trees (class 5) are left out: they would lift the mean by metres
    assert np.abs(error[valid]).mean() < 0.1
    assert Georeference.of(grid).crs is not None
    from pyproj import CRS

    assert CRS.from_wkt(Georeference.of(grid).crs).to_epsg() == 32633


def test_classes_option_and_an_unclassified_cloud(terrain, tmp_path):
    everything = pvrelief.read(terrain, classes="all", spacing=2.0)
    ground = pvrelief.read(terrain, spacing=2.0)
    assert everything.spacing[:2] == (2.0, 2.0)
    lift = np.mean(everything["relief_height"] - ground["relief_height"])
    assert 1.0 < lift < 3.0  # a quarter of the points 8 m up: about 2 m on average
    # without class 2 every point is ground
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 50, 5000), rng.uniform(0, 50, 5000)
    path = tmp_path / "unclassified.las"
    write_cloud(path, x, y, surface(x, y), np.ones(5000, np.uint8), epsg=None)
    grid = pvrelief.read(path)
    assert Georeference.of(grid).crs is None
    assert np.isfinite(grid["relief_height"]).all()
    with pytest.raises(ValueError, match="no point of class 2"):
        pvrelief.read(path, classes=[2])


def test_small_holes_interpolated_exactly_on_a_plane_large_ones_nodata(tmp_path):
    # one point at the centre of every 1 m cell of a plane: every cell holds the plane's value
    cx, cy = np.meshgrid(np.arange(60) + 0.5, np.arange(40) + 0.5)
    x, y = cx.ravel(), cy.ravel()
    small = (np.abs(x - 15) < 1.6) & (np.abs(y - 20) < 1.6)  # 3 x 3 cells
    large = np.hypot(x - 42, y - 20) < 8  # 16 cells across
    keep = ~(small | large)
    path = tmp_path / "plane.laz"
    plane = 0.3 * x + 0.1 * y + 12.0
    write_cloud(path, x[keep], y[keep], plane[keep], np.full(keep.sum(), 2, np.uint8))
    grid = pvrelief.read(path, spacing=1.0)
    assert grid.dimensions[:2] == (60, 40)
    gx, gy = cell_centres(grid)
    valid = grid["relief_valid"] == 1
    # harmonic interpolation reproduces a plane: the small hole is filled with it
    in_small = (np.abs(gx - 15) < 1.6) & (np.abs(gy - 20) < 1.6)
    assert valid[in_small].all()
    np.testing.assert_allclose(grid["relief_height"][in_small], (0.3 * gx + 0.1 * gy + 12.0)[in_small], atol=1e-3)
    # the large hole stays nodata, every cell of it
    in_large = np.hypot(gx - 42, gy - 20) < 8
    assert not valid[in_large].any()
    assert valid[~in_large].all()


def test_empty_cloud_and_bad_crs(tmp_path):
    path = tmp_path / "empty.las"
    write_cloud(path, np.zeros(0), np.zeros(0), np.zeros(0))
    with pytest.raises(ValueError, match="empty.las.*no points"):
        pvrelief.read(path)
    path = tmp_path / "junk.laz"
    path.write_bytes(b"LASF" + bytes(300))
    with pytest.raises(ValueError, match="junk.laz"):
        pvrelief.read(path)
    with pytest.raises(ValueError, match="classes"):
        pvrelief.read(tmp_path / "empty.las", classes=[300])
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.vlrs.append(laspy.vlrs.known.WktCoordinateSystemVlr('PROJCS["garbage'))
    cloud = laspy.LasData(header)
    cloud.x, cloud.y, cloud.z = np.arange(10.0), np.arange(10.0), np.zeros(10)
    cloud.write(str(tmp_path / "bad_crs.las"))
    with pytest.raises(ValueError, match="bad_crs.las.*unknown CRS"):
        pvrelief.read(tmp_path / "bad_crs.las")


def test_cli_renders_and_analyses_a_laz_tile(terrain, tmp_path, capsys):
    import rasterio

    from pvrelief import cli

    out, products = tmp_path / "tile.tif", tmp_path / "tile-products.tif"
    code = cli.main(["render", str(terrain), "-o", str(out), "--products", str(products), "--scales", "5", "9",
                     "--directions", "4", "--backend", "numpy", "--cell-size", "2", "-q"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    with rasterio.open(out) as f:
        assert f.count == 4 and f.crs.to_epsg() == 32633 and f.transform.a == 2.0 and f.shape == (75, 100)
    with rasterio.open(products) as f:
        assert "relief_visibility" in f.descriptions and f.crs.to_epsg() == 32633
    empty = tmp_path / "empty.laz"
    write_cloud(empty, np.zeros(0), np.zeros(0), np.zeros(0))
    code = cli.main(["analyze", str(empty), "-o", str(tmp_path / "e.vti")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "no points" in err
