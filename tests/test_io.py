"""read(): meshes and rasters round-trip through files; bad files give clear errors naming the path."""

import warnings

import numpy as np
import pytest
import pyvista as pv
import skimage.io
import tifffile

import pvrelief


def _mesh():
    sphere = pv.Sphere(radius=2.0, theta_resolution=12, phi_resolution=10)
    sphere.points[:, 0] += 1.5
    return sphere


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".stl", ".vtp", ".vtk"])
def test_mesh_round_trip(tmp_path, suffix):
    mesh = _mesh()
    path = tmp_path / f"scan{suffix}"
    mesh.save(path)
    back = pvrelief.read(path)
    assert isinstance(back, pv.PolyData)
    assert back.n_cells == mesh.n_cells
    np.testing.assert_allclose(back.bounds, mesh.bounds, atol=1e-5)
    assert back.volume == pytest.approx(mesh.volume, rel=1e-5)
    # And it goes straight into decompose.
    assert pvrelief.decompose(back)["relief_height"].shape == (back.n_points,)


def test_str_path_and_upper_case_suffix(tmp_path):
    _mesh().save(tmp_path / "x.ply")
    path = tmp_path / "SCAN.PLY"
    (tmp_path / "x.ply").rename(path)
    assert pvrelief.read(str(path)).n_cells == _mesh().n_cells


def test_volume_file_gives_its_surface(tmp_path):
    grid = pv.ImageData(dimensions=(4, 5, 6)).cast_to_unstructured_grid()
    path = tmp_path / "block.vtu"
    grid.save(path)
    surface = pvrelief.read(path)
    assert isinstance(surface, pv.PolyData)
    np.testing.assert_allclose(surface.bounds, grid.bounds)
    assert surface.n_cells == 2 * (3 * 4 + 3 * 5 + 4 * 5)


def _raster():
    return np.arange(30, dtype=np.float32).reshape(5, 6) * 1.5 + 200.0


def _check_flipped(grid, elevation, spacing=(1.0, 1.0)):
    assert isinstance(grid, pv.ImageData)
    assert grid.dimensions == (elevation.shape[1], elevation.shape[0], 1)
    np.testing.assert_allclose(grid.spacing[:2], spacing)
    np.testing.assert_allclose(grid["relief_height"], elevation[::-1].ravel())
    # Row 0 of the file (north, the top) lies at the largest y.
    top_left = np.argmin(np.hypot(grid.points[:, 0], grid.points[:, 1] - grid.bounds[3]))
    assert grid["relief_height"][top_left] == elevation[0, 0]


def test_npy_round_trip(tmp_path):
    path = tmp_path / "dem.npy"
    np.save(path, _raster())
    _check_flipped(pvrelief.read(path), _raster())


def test_npz_prefers_elevation_else_first(tmp_path):
    other = np.zeros((3, 3))
    path = tmp_path / "dem.npz"
    np.savez(path, other=other, elevation=_raster())
    _check_flipped(pvrelief.read(path), _raster())
    path = tmp_path / "first.npz"
    np.savez(path, _raster(), other)
    _check_flipped(pvrelief.read(path), _raster())


def test_npz_cell_size_in_metres_or_degrees(tmp_path):
    z = np.arange(12.0).reshape(3, 4)
    np.savez(tmp_path / "metres.npz", elevation=z, dx=2.0, dy=3.0)
    assert pvrelief.read(tmp_path / "metres.npz").spacing[:2] == (2.0, 3.0)
    # matplotlib's layout: 3 arc-second cells at latitude 60, where a degree of longitude is half of one at the equator
    np.savez(tmp_path / "degrees.npz", elevation=z, dx=1 / 1200, dy=1 / 1200, xmin=10.0, xmax=10.003, ymin=60.0,
             ymax=60.002)
    dx, dy, _ = pvrelief.read(tmp_path / "degrees.npz").spacing
    np.testing.assert_allclose([dx, dy], [111412.84 * 0.5 / 1200, 111412.0 / 1200], rtol=2e-3)
    assert pvrelief.read(tmp_path / "degrees.npz", spacing=5.0).spacing[:2] == (5.0, 5.0)


def test_npy_nan_cells_are_missing(tmp_path):
    data = _raster()
    data[1, 2] = np.nan
    path = tmp_path / "holes.npy"
    np.save(path, data)
    grid = pvrelief.read(path)
    valid = grid["relief_valid"].reshape(data.shape)[::-1]
    np.testing.assert_array_equal(valid == 0, np.isnan(data))
    assert np.all(np.isfinite(grid["relief_height"]))


def _write_geotiff(path, data, *, spacing=(2.0, 3.0), nodata=None, **profile):
    import rasterio
    from affine import Affine

    transform = Affine(spacing[0], 0.0, 500000.0, 0.0, -spacing[1], 4000000.0)
    profile = {"crs": "EPSG:32633", "transform": transform, **profile}
    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=data.shape[0], count=1,
                       dtype=data.dtype, nodata=nodata, **profile) as out:
        out.write(data, 1)


def test_geotiff_spacing_and_nodata(tmp_path):
    data = _raster()
    data[2, 3] = -9999.0
    path = tmp_path / "dem.tif"
    _write_geotiff(path, data, nodata=-9999.0)
    grid = pvrelief.read(path)
    assert grid.spacing[:2] == (2.0, 3.0)
    valid = grid["relief_valid"].reshape(data.shape)[::-1]
    np.testing.assert_array_equal(valid == 0, data == -9999.0)
    height = grid["relief_height"].reshape(data.shape)[::-1]
    np.testing.assert_allclose(height[valid == 1], data[data != -9999.0])
    assert np.all(height > 0)  # the hole is filled, never -9999


def test_plain_tiff_needs_a_cell_size(tmp_path):
    path = tmp_path / "plain.tiff"
    tifffile.imwrite(path, _raster())
    with pytest.raises(ValueError, match="plain.tiff.*no georeferencing"):
        pvrelief.read(path)
    _check_flipped(pvrelief.read(path, spacing=1.0), _raster())


def test_png_16_bit(tmp_path):
    data = (np.arange(48, dtype=np.uint16).reshape(6, 8) * 1000 + 17).astype(np.uint16)
    path = tmp_path / "height.png"
    skimage.io.imsave(path, data, check_contrast=False)
    grid = pvrelief.read(path)
    _check_flipped(grid, data.astype(np.float64))
    assert grid["relief_height"].max() == 47 * 1000 + 17  # 16 bits kept, not squeezed to 8


def test_png_grey_as_rgb_and_colour_rejected(tmp_path):
    grey = np.arange(20, dtype=np.uint8).reshape(4, 5)
    path = tmp_path / "grey.png"
    skimage.io.imsave(path, np.dstack([grey] * 3), check_contrast=False)
    _check_flipped(pvrelief.read(path), grey.astype(np.float64))
    colour = np.dstack([grey, grey[::-1], grey])
    path = tmp_path / "colour.png"
    skimage.io.imsave(path, colour, check_contrast=False)
    with pytest.raises(ValueError, match="colour.png"):
        pvrelief.read(path)


def test_saved_height_field_round_trip(tmp_path):
    grid = pvrelief.height_field(_raster(), spacing=0.5, base_scale=1.0)
    path = tmp_path / "grid.vti"
    grid.save(path)
    back = pvrelief.read(path)
    assert isinstance(back, pv.ImageData)
    np.testing.assert_allclose(back["relief_height"], grid["relief_height"])
    np.testing.assert_allclose(back["relief_base_height"], grid["relief_base_height"])


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".stl", ".vtp", ".npy", ".npz", ".tif", ".png"])
def test_empty_file(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    with pytest.raises(ValueError, match="empty"):
        pvrelief.read(path)


@pytest.mark.parametrize("suffix", [".ply", ".stl", ".vtp", ".vtk", ".npy", ".npz", ".tif", ".png"])
def test_corrupt_file(tmp_path, suffix):
    path = tmp_path / f"corrupt{suffix}"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 300, dtype=np.uint8).tobytes())
    with pytest.raises(ValueError, match=f"corrupt{suffix}"), warnings.catch_warnings():
        warnings.simplefilter("error")  # the reader's own complaints go into the error, not out as warnings
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        pvrelief.read(path)


def test_text_obj_without_faces(tmp_path):
    path = tmp_path / "junk.obj"
    path.write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match="junk.obj"):
        pvrelief.read(path)


def test_raster_of_wrong_shape(tmp_path):
    path = tmp_path / "cube.npy"
    np.save(path, np.zeros((3, 4, 5)))
    with pytest.raises(ValueError, match="2D"):
        pvrelief.read(path)
    path = tmp_path / "strings.npy"
    np.save(path, np.array([["a", "b"], ["c", "d"]]))
    with pytest.raises(ValueError, match="real numbers"):
        pvrelief.read(path)


def test_missing_unknown_and_not_a_path(tmp_path):
    with pytest.raises(ValueError, match="nowhere.ply.*no such file"):
        pvrelief.read(tmp_path / "nowhere.ply")
    path = tmp_path / "points.qqq"
    path.write_text("1 2 3\n")
    with pytest.raises(ValueError, match="unknown format"):
        pvrelief.read(path)
    path = path.rename(tmp_path / "points.xyz")  # a point cloud now: one point is too few to mesh
    with pytest.raises(ValueError, match="1 distinct finite point, too few"):
        pvrelief.read(path)
    with pytest.raises(ValueError, match="not a file"):
        pvrelief.read(tmp_path)
    with pytest.raises(TypeError, match="path"):
        pvrelief.read(42)


def test_raster_options_override_the_file(tmp_path):
    data = _raster()
    data[0, 0] = 0.0
    path = tmp_path / "dem.tif"
    _write_geotiff(path, data)
    grid = pvrelief.read(path, spacing=(5.0, 7.0), nodata=0.0, base_scale=10.0, vertical_exaggeration=2.0)
    assert grid.spacing[:2] == (5.0, 7.0)
    assert grid["relief_valid"].sum() == data.size - 1  # nodata=0 is honoured, not taken for "no value"
    expected = pvrelief.height_field(
        data[::-1], spacing=(5.0, 7.0), nodata=0.0, base_scale=10.0, vertical_exaggeration=2.0
    )
    np.testing.assert_allclose(grid["relief_height"], expected["relief_height"])
    np.testing.assert_allclose(grid["relief_base_height"], expected["relief_base_height"])


def test_bad_options_name_the_option(tmp_path):
    path = tmp_path / "dem.npy"
    np.save(path, _raster())
    with pytest.raises(ValueError, match="base_scale"):
        pvrelief.read(path, base_scale=-1.0)
    with pytest.raises(ValueError, match="spacing"):
        pvrelief.read(path, spacing=0.0)
    with pytest.raises(TypeError, match="vertical_exaggeration"):
        pvrelief.read(path, vertical_exaggeration="x")
    mesh_path = tmp_path / "scan.ply"
    _mesh().save(mesh_path)
    with pytest.raises(ValueError, match="base_scale.*is a mesh"):
        pvrelief.read(mesh_path, base_scale=2.0)
    with pytest.raises(ValueError, match="nodata.*is a mesh"):
        pvrelief.read(mesh_path, nodata=0.0)


def test_the_quick_check_for_repeated_points_never_misses_a_copy():
    from pvrelief.io import _may_repeat

    rng = np.random.default_rng(5)
    for dtype in (np.float32, np.float64):
        points = rng.normal(size=(5000, 3)).astype(dtype)
        assert not _may_repeat(points)
        for copy in (0, 1234, 4999):
            assert _may_repeat(np.vstack([points, points[copy:copy + 1]]))
    assert _may_repeat(np.array([[0.0, 1.0, 2.0], [-0.0, 1.0, 2.0]]))  # equal values, different bits


# the last two are deflated in two pieces (over a megabyte), the others in one
@pytest.mark.parametrize("shape", [(1, 1, 3), (7, 5, 4), (700, 900, 3), (640, 480, 4)])
def test_a_picture_written_as_png_reads_back_pixel_for_pixel(tmp_path, shape):
    from PIL import Image

    from pvrelief.shading.picture import save_picture

    rng = np.random.default_rng(7)
    picture = rng.integers(0, 256, shape, dtype=np.uint8)
    picture[: shape[0] // 2] //= 16  # runs that deflate well, and noise that does not
    save_picture(picture, tmp_path / "p.png")
    with Image.open(tmp_path / "p.png") as image:
        assert image.mode == ("RGBA" if shape[2] == 4 else "RGB")
        np.testing.assert_array_equal(np.asarray(image), picture)


def test_a_3d_image_is_refused_and_a_grid_read_as_its_boundary_surface(tmp_path):
    image = pv.ImageData(dimensions=(6, 5, 4))
    image.point_data["relief_height"] = np.zeros(image.n_points)
    image.save(tmp_path / "volume.vti")
    with pytest.raises(ValueError, match="volume.vti' is a 3D image \\(6 x 5 x 4 points\\)"):
        pvrelief.read(tmp_path / "volume.vti")
    image.cast_to_unstructured_grid().save(tmp_path / "volume.vtu")
    surface = pvrelief.read(tmp_path / "volume.vtu")
    assert isinstance(surface, pv.PolyData) and surface.n_cells == 2 * (5 * 4 + 5 * 3 + 4 * 3)  # the box's quads


def test_a_masked_array_s_mask_is_missing_cells():
    heights = np.random.default_rng(0).normal(size=(20, 30)).cumsum(0)
    masked = np.ma.masked_less(heights, 0.0)
    grid = pvrelief.height_field(masked)
    np.testing.assert_array_equal(grid["relief_valid"], (~masked.mask).astype(np.uint8).ravel())
    assert np.isfinite(grid["relief_height"]).all()
    with pytest.raises(ValueError, match="no valid cell"):
        pvrelief.height_field(np.ma.masked_all((4, 4)))


def test_an_archive_of_several_grids_without_elevation_says_which_it_reads(tmp_path):
    np.savez(tmp_path / "two.npz", a=_raster(), b=2 * _raster())
    with pytest.warns(UserWarning, match=r"several 2D arrays \(a, b\) and none named 'elevation': reading 'a'"):
        _check_flipped(pvrelief.read(tmp_path / "two.npz"), _raster())
    np.savez(tmp_path / "vector_first.npz", x=np.arange(3.0), y=_raster())  # the first 2D array, not the first
    _check_flipped(pvrelief.read(tmp_path / "vector_first.npz"), _raster())
