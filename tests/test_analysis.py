"""The relief analysis: analytic surfaces with known fits, backend agreement, contract."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv
from conftest import fits_of, normalised, planar_mesh

import pvrelief
import pvrelief._opencl

# a bivariate cubic: every straight slice of it is a cubic in arc length
CUBIC = {(0, 0): 0.3, (1, 0): 0.2, (0, 1): -0.1, (2, 0): 0.15, (1, 1): -0.2, (0, 2): 0.1,
         (3, 0): 0.05, (2, 1): -0.04, (1, 2): 0.03, (0, 3): -0.06}  # fmt: skip


def cubic_height(x, y):
    return sum(c * x**a * y**b for (a, b), c in CUBIC.items())


def exact_slice_cubics(x0, y0, theta):
    """Coefficients (u0..u3) of t -> P(x0 + t cos, y0 + t sin), exactly, for arrays of points."""
    ts = np.array([-1.0, 0.0, 1.0, 2.0])
    V = np.vander(ts, 4, increasing=True)
    values = np.stack([cubic_height(x0 + t * np.cos(theta), y0 + t * np.sin(theta)) for t in ts], axis=-1)
    return np.linalg.solve(V, values.T).T


def cubic_grid(n=41, dx=0.05):
    y, x = np.mgrid[0:n, 0:n] * dx - 1.0
    grid = pvrelief.height_field(cubic_height(x, y), spacing=dx)
    return grid, x.ravel(), y.ravel()


SCALES = (5, 9, 15)


def test_cubic_height_field_fitted_exactly_along_grid_axes(backend):
    grid, x, y = cubic_grid()
    dx = 0.05
    result = pvrelief.analyze(grid, scales=SCALES, directions=4, vertical_scale=1.0, relief_scale=0.0, backend=backend)
    fits = normalised(fits_of(result), SCALES, dx)
    rows, cols = np.divmod(np.arange(len(x)), 41)
    for i, across in ((0, cols), (2, rows)):  # theta = 0 and pi / 2: samples fall on grid nodes
        exact = exact_slice_cubics(x, y, np.pi * i / 4)
        for j in range(len(SCALES)):
            expected = normalised(np.c_[exact, np.zeros(len(x))][:, None, None], SCALES, dx)[:, 0, j, :4]
            valid = ~np.isnan(fits[:, i, j, 0])
            # a slice truncated by the border is fitted (exactly) while its nearer side reaches
            # at least half as far as the other; a lopsided one would be extrapolated
            half = (SCALES[j] - 1) // 2
            near, far = np.minimum(across, 40 - across), np.minimum(np.maximum(across, 40 - across), half)
            np.testing.assert_array_equal(valid, (near >= 1) & (2 * np.minimum(near, half) >= far))
            np.testing.assert_allclose(fits[valid, i, j, :4], expected[valid], atol=2e-5)


def test_cubic_height_field_within_interpolation_error_on_diagonals(backend):
    grid, x, y = cubic_grid()
    dx = 0.05
    result = pvrelief.analyze(grid, scales=SCALES, directions=4, vertical_scale=1.0, relief_scale=0.0, backend=backend)
    fits = normalised(fits_of(result), SCALES, dx)
    # bilinear interpolation of a cubic errs by at most dx^2 / 8 (|P_xx| + |P_yy|) ~ 6e-4 here;
    # pixels whose slices are whole (the truncated ones near the border extrapolate more)
    bound = dx**2 / 8 * 2.0
    rows, cols = np.divmod(np.arange(len(x)), 41)
    whole = (rows >= 7) & (rows <= 33) & (cols >= 7) & (cols <= 33)
    for i in (1, 3):
        exact = exact_slice_cubics(x, y, np.pi * i / 4)
        for j in range(len(SCALES)):
            expected = normalised(np.c_[exact, np.zeros(len(x))][:, None, None], SCALES, dx)[:, 0, j, :4]
            err = np.abs(fits[whole, i, j, :4] - expected[whole])
            assert err.max() < 4 * bound
            assert err.max() > 0  # truly interpolated: off-node samples


def test_linear_relief_exact_on_irregular_mesh_with_holes(backend):
    mesh = planar_mesh(25, holes=[(0.5, 0.5, 0.15)])
    slope = np.array([0.4, -0.25])
    mesh.point_data["relief_height"] = 0.1 + mesh.points[:, :2] @ slope
    result = pvrelief.analyze(mesh, scales=(5, 9), directions=6, vertical_scale=1.0, backend=backend)
    fits = fits_of(result)
    dt = result.field_data["relief_spacing"][0]
    e1 = result.point_data["relief_frame"]
    nb = result.point_data["relief_base_normal"]
    np.testing.assert_allclose(nb, np.tile([0, 0, 1], (mesh.n_points, 1)), atol=1e-6)
    e2 = np.cross(nb, e1)
    valid = ~np.isnan(fits[..., 0])
    assert valid.mean() > 0.7  # most fits exist; those near the hole/boundary may not
    for i in range(6):
        th = np.pi * i / 6
        t = np.cos(th) * e1 + np.sin(th) * e2
        slope_t = t[:, :2] @ slope
        for j, scale in enumerate((5, 9)):
            ok = valid[:, i, j]
            half = (scale - 1) / 2 * dt
            np.testing.assert_allclose(fits[ok, i, j, 0], mesh["relief_height"][ok], atol=1e-5)
            np.testing.assert_allclose(fits[ok, i, j, 1] * half, slope_t[ok] * half, atol=1e-5)
            np.testing.assert_allclose(fits[ok, i, j, 2] * half**2, 0, atol=1e-5)
            np.testing.assert_allclose(fits[ok, i, j, 3] * half**3, 0, atol=1e-5)


def wavy_relief(mesh):
    x, y, z = mesh.points.T
    return 0.03 * np.sin(9 * x) * np.cos(7 * y) + 0.01 * np.sin(5 * z + 1)


@pytest.mark.skipif(not pvrelief._opencl.opencl_available(), reason="no OpenCL")
@pytest.mark.parametrize("kind", ["plane_with_holes", "sphere"])
def test_opencl_matches_numpy_on_meshes(kind):
    if kind == "sphere":
        mesh = pv.Sphere(radius=0.5, theta_resolution=40, phi_resolution=30)
        mesh.points += np.random.default_rng(2).normal(scale=2e-3, size=mesh.points.shape)
    else:
        mesh = planar_mesh(30, holes=[(0.3, 0.4, 0.12), (0.7, 0.7, 0.08)], seed=3)
    mesh.point_data["relief_height"] = wavy_relief(mesh)
    scales = (5, 11, 21)
    a = pvrelief.analyze(mesh, scales=scales, directions=8, vertical_scale=1.0, backend="numpy")
    b = pvrelief.analyze(mesh, scales=scales, directions=8, vertical_scale=1.0, backend="opencl")
    dt = a.field_data["relief_spacing"][0]
    fa, fb = normalised(fits_of(a), scales, dt), normalised(fits_of(b), scales, dt)
    invalid_a, invalid_b = np.isnan(fa), np.isnan(fb)
    # the same fits are invalid (near boundaries and holes), whole rows at a time
    assert np.mean(invalid_a != invalid_b) < 1e-3
    assert (invalid_a.all(axis=-1) == invalid_a.any(axis=-1)).all()
    if kind == "plane_with_holes":
        assert invalid_a.any()
    both = ~invalid_a & ~invalid_b
    np.testing.assert_allclose(fa[both], fb[both], atol=2e-5)


def test_opencl_matches_numpy_on_grid_with_nodata():
    if not pvrelief._opencl.opencl_available():
        pytest.skip("no OpenCL")
    rng = np.random.default_rng(4)
    y, x = np.mgrid[0:48, 0:64] * 0.5
    z = 0.3 * np.sin(0.4 * x) * np.cos(0.3 * y) + 0.01 * x * y + 250.0  # an altitude far from 0
    grid = pvrelief.height_field(z, spacing=0.5)
    valid = np.ones(z.size, dtype=np.uint8)
    valid[rng.integers(0, z.size, 12)] = 0
    grid.point_data["relief_valid"] = valid
    scales = (5, 9, 15)
    a = fits_of(pvrelief.analyze(grid, scales=scales, directions=8, vertical_scale=1.0, backend="numpy"))
    b = fits_of(pvrelief.analyze(grid, scales=scales, directions=8, vertical_scale=1.0, backend="opencl"))
    assert (np.isnan(a) == np.isnan(b)).all()
    assert np.isnan(a[valid == 0]).all()
    both = ~np.isnan(a)
    np.testing.assert_allclose(normalised(a, scales, 0.5)[both], normalised(b, scales, 0.5)[both], atol=1e-4)


def grid_triangulation(grid):
    """The grid's points (same order) and two triangles per cell, carrying its point data."""
    nx, ny, _ = grid.dimensions
    corner = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    quads = np.c_[corner, corner + 1, corner + nx + 1, corner + nx]
    triangles = np.r_[quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]
    mesh = pv.PolyData.from_regular_faces(np.array(grid.points), triangles)
    mesh.point_data.update(grid.point_data)
    return mesh


def test_grid_and_its_triangulation_agree(backend):
    n, dx = 40, 0.05
    y, x = np.mgrid[0:n, 0:n] * dx
    z = 0.05 * np.sin(3 * x + 1) * np.cos(2 * y)
    grid = pvrelief.height_field(z, spacing=dx)
    mesh = grid_triangulation(grid)
    scales = (7, 13)
    options = dict(scales=scales, directions=8, vertical_scale=1.0, backend=backend)
    a = normalised(fits_of(pvrelief.analyze(grid, relief_scale=0.0, **options)), scales, dx)
    b = normalised(fits_of(pvrelief.analyze(mesh, spacing=dx, **options)), scales, dx)
    rows, cols = np.divmod(np.arange(n * n), n)
    inner = (rows >= 7) & (rows < n - 7) & (cols >= 7) & (cols < n - 7)
    assert not np.isnan(a[inner]).any() and not np.isnan(b[inner]).any()
    # heights and slopes agree to the interpolation error (dx^2 / 8 |h''| ~ 3e-4), eta to 1e-2
    np.testing.assert_allclose(a[inner][..., :2], b[inner][..., :2], atol=1e-3)
    np.testing.assert_allclose(a[inner][..., 2:4], b[inner][..., 2:4], atol=2e-3)
    np.testing.assert_allclose(a[inner][..., 4], b[inner][..., 4], atol=1e-2)


def test_scales_are_independent_of_each_other(backend):
    """Fitting all scales at once (incrementally) gives each scale's fit alone."""
    mesh = planar_mesh(24, seed=5)
    mesh.point_data["relief_height"] = wavy_relief(mesh)
    together = fits_of(pvrelief.analyze(mesh, scales=(5, 9, 13), directions=4, vertical_scale=1.0, backend=backend))
    alone = fits_of(pvrelief.analyze(mesh, scales=(9,), directions=4, vertical_scale=1.0, backend=backend))
    np.testing.assert_allclose(together[:, :, 1], alone[:, :, 0], rtol=1e-5, atol=1e-6)


def test_eta_is_zero_on_flat_relief_and_grows_with_cross_slope(backend):
    y, x = np.mgrid[0:30, 0:30] * 0.1
    etas = []
    for slope in (0.0, 0.2, 0.6):
        grid = pvrelief.height_field(slope * y, spacing=0.1)
        fits = fits_of(pvrelief.analyze(grid, scales=(5,), directions=4, vertical_scale=1.0, relief_scale=0.0,
                                        backend=backend))
        along_x, along_y = fits[:, 0, 0, 4], fits[:, 2, 0, 4]
        along_x, along_y = along_x[~np.isnan(along_x)], along_y[~np.isnan(along_y)]
        np.testing.assert_allclose(along_y, 0.0, atol=1e-6)  # slope along the slice: normal in its plane
        np.testing.assert_allclose(along_x, slope / np.sqrt(1 + slope**2), atol=1e-5)
        etas.append(along_x.mean())
    assert etas[0] == pytest.approx(0.0, abs=1e-7) and etas[0] < etas[1] < etas[2]


@pytest.mark.parametrize("holes", ["none", "many", "one"])
def test_grid_normals_by_rows_are_the_whole_grids(monkeypatch, holes):
    """Blocks of rows, each read with a row more on either side, give the normals of the whole grid bit for bit
    (at its edges, at the blocks' seams, next to missing cells; a block without any takes the arithmetic of the
    incomplete grid it is part of)."""
    from pvrelief.analysis import inputs

    monkeypatch.setattr(inputs, "_ROWS", 1000)  # blocks of 17 rows, the last of 5
    rng = np.random.default_rng(5)
    height = rng.normal(size=(56, 57)).cumsum(axis=0)
    valid = {"none": None, "many": rng.random(height.shape) > 0.2, "one": np.arange(height.size) != 30}[holes]
    valid = valid if valid is None else valid.reshape(height.shape)
    whole = inputs.grid_normals(height, 0.7, 1.3, valid)
    parts = np.full_like(whole, np.nan)
    blocks = 0
    for rows, normals in inputs.grid_normals_by_rows(height, 0.7, 1.3, valid):
        parts[rows] = normals
        blocks += 1
    assert blocks == 4
    np.testing.assert_array_equal(parts, whole)


def test_abs_normal_dot_written_into_a_padded_float32_window_is_the_grids():
    """GridFits writes the kernels' ``|n . q|`` grids straight into the windows of their padded float32 arrays."""
    from pvrelief.analysis import grid_taps

    normals = np.random.default_rng(3).normal(size=(50, 40, 3))
    for theta in np.pi * np.arange(4) / 4:
        padded = np.zeros((len(normals) + 4, 46), dtype=np.float32)
        grid_taps.abs_normal_dot(normals, theta, out=padded[2:-2, 3:-3])
        np.testing.assert_array_equal(padded[2:-2, 3:-3], grid_taps.abs_normal_dot(normals, theta).astype(np.float32))
        assert not padded[:2].any() and not padded[:, :3].any()  # nothing written beyond the window


@pytest.mark.parametrize("suffix", [".vtp", ".vti"])
def test_save_and_read_round_trip(tmp_path, suffix):
    if suffix == ".vti":
        dataset = pvrelief.height_field(np.random.default_rng(0).normal(size=(20, 24)) * 0.1, spacing=0.2)
    else:
        dataset = planar_mesh(15)
        dataset.point_data["relief_height"] = wavy_relief(dataset)
    result = pvrelief.analyze(dataset, scales=(5, 7), directions=3, backend="numpy")
    path = tmp_path / f"relief{suffix}"
    result.save(path)
    back = pv.read(path)
    for name in ("relief_fits", "relief_frame", "relief_base_normal", "relief_detail_normal"):
        np.testing.assert_array_equal(back.point_data[name], result.point_data[name])
    for name in ("relief_scales", "relief_directions", "relief_spacing"):
        np.testing.assert_array_equal(back.field_data[name], result.field_data[name])


def test_accessor_matches_function_and_input_is_untouched():
    mesh = planar_mesh(12)
    mesh.point_data["relief_height"] = wavy_relief(mesh)
    before = {k: np.array(v) for k, v in mesh.point_data.items()}
    points = np.array(mesh.points)
    a = mesh.relief.analyze(scales=(5,), directions=2, backend="numpy")
    b = pvrelief.analyze(mesh, scales=(5,), directions=2, backend="numpy")
    np.testing.assert_array_equal(a.point_data["relief_fits"], b.point_data["relief_fits"])
    assert set(mesh.point_data.keys()) == set(before)
    np.testing.assert_array_equal(mesh.points, points)
    assert a is not mesh


def test_polygons_are_triangulated():
    quads = pv.Plane(i_resolution=10, j_resolution=10)
    quads.point_data["relief_height"] = 0.1 * quads.points[:, 0]
    result = pvrelief.analyze(quads, scales=(5,), directions=2, backend="numpy")
    assert result.is_all_triangles and result.n_points == quads.n_points
    assert not quads.is_all_triangles
    np.testing.assert_allclose(np.nanmax(fits_of(result)[:, 0, 0, 1]), 0.1, rtol=1e-5)


def _mesh_with(**arrays):
    mesh = planar_mesh(8)
    mesh.point_data["relief_height"] = np.zeros(mesh.n_points)
    for name, value in arrays.items():
        mesh.point_data[name] = value(mesh.n_points) if callable(value) else value
    return mesh


BAD_INPUTS = [
    (lambda: pv.PolyData(np.random.rand(10, 3)), {}, ValueError, "faces"),
    (lambda: pv.Line().extract_surface(algorithm="dataset_surface"), {}, ValueError, "faces"),
    (lambda: pv.ImageData(dimensions=(4, 4, 4)), {}, ValueError, r"\(nx, ny, 1\)"),
    (lambda: pv.ImageData(dimensions=(4, 4, 4)).cast_to_unstructured_grid(), {}, TypeError, "PolyData"),
    (lambda: np.zeros((4, 4)), {}, TypeError, "PolyData"),
    (lambda: planar_mesh(8), {}, ValueError, "relief_height"),
    (lambda: _mesh_with(relief_height=lambda n: np.r_[np.nan, np.zeros(n - 1)]), {}, ValueError, "relief_height"),
    (lambda: _mesh_with(relief_height=lambda n: np.r_[np.inf, np.zeros(n - 1)]), {}, ValueError, "relief_height"),
    (lambda: _mesh_with(relief_base_normal=lambda n: np.zeros((n, 3))), {}, ValueError, "relief_base_normal"),
    (lambda: _mesh_with(relief_detail_normal=lambda n: np.ones((n, 2))), {}, ValueError, "relief_detail_normal"),
    (lambda: _mesh_with(), {"scales": (4,)}, ValueError, "scales"),
    (lambda: _mesh_with(), {"scales": (3,)}, ValueError, "scales"),
    (lambda: _mesh_with(), {"scales": ()}, ValueError, "scales"),
    (lambda: _mesh_with(), {"scales": (5.0,)}, TypeError, "scales"),
    (lambda: _mesh_with(), {"scales": "35"}, TypeError, "scales"),
    (lambda: _mesh_with(), {"directions": 0}, ValueError, "directions"),
    (lambda: _mesh_with(), {"directions": 2.5}, TypeError, "directions"),
    (lambda: _mesh_with(), {"spacing": -1.0}, ValueError, "spacing"),
    (lambda: _mesh_with(), {"spacing": float("nan")}, ValueError, "spacing"),
    (lambda: _mesh_with(), {"backend": "cuda"}, ValueError, "backend"),
]


@pytest.mark.parametrize(("make", "options", "error", "message"), BAD_INPUTS)
def test_bad_input_raises_clear_error_and_leaves_input_untouched(make, options, error, message):
    dataset = make()
    snapshot = dataset.copy(deep=True) if isinstance(dataset, pv.DataSet) else None
    with pytest.raises(error, match=message):
        pvrelief.analyze(dataset, **{"backend": "numpy", **options})
    if snapshot is not None:
        assert dataset == snapshot


def test_height_field_orientation_and_spacing():
    z = np.arange(12.0).reshape(3, 4)  # row 0 at the smallest y
    grid = pvrelief.height_field(z, spacing=(0.5, 2.0))
    assert grid.dimensions == (4, 3, 1)
    assert grid.spacing == (0.5, 2.0, 1.0)
    point = grid.find_closest_point((1.5, 4.0, 0.0))  # col 3, row 2
    assert grid.point_data["relief_height"][point] == z[2, 3]
    with pytest.raises(ValueError, match="elevation"):
        pvrelief.height_field(np.zeros(5), spacing=1.0)
    with pytest.raises(ValueError, match="spacing"):
        pvrelief.height_field(np.zeros((3, 3)), spacing=(1.0, 0.0))


def test_mixed_winding_is_analysed_as_the_majority_winding():
    # the orientation rule of decompose (pvrelief._mesh.orient_triangles) winds an inconsistent mesh
    plane = pv.Plane(i_resolution=16, j_resolution=16).triangulate()
    height = 0.05 * np.sin(6 * plane.points[:, 0])
    faces = np.asarray(plane.regular_faces).copy()
    flipped = np.random.default_rng(4).random(len(faces)) < 0.3
    faces[flipped] = faces[flipped][:, ::-1]
    mixed = pv.PolyData(plane.points, faces=np.c_[np.full(len(faces), 3), faces].ravel())
    plane.point_data["relief_height"] = mixed.point_data["relief_height"] = height
    expected = pvrelief.analyze(plane, scales=(5, 9), directions=4, backend="numpy")
    result = pvrelief.analyze(mixed, scales=(5, 9), directions=4, backend="numpy")
    assert np.all(result["relief_base_normal"][:, 2] > 0.99)
    np.testing.assert_allclose(result["relief_fits"], expected["relief_fits"], atol=1e-6)


def test_the_vertical_scale_of_a_mesh_loads_scipys_tree_alone_and_scipy_spatial_still_imports():
    import subprocess
    import sys

    script = (
        "import sys, numpy as np, pyvista as pv, pvrelief\n"
        "sphere = pv.Sphere(theta_resolution=40, phi_resolution=40)\n"
        "sphere.point_data['relief_height'] = 0.01 * np.sin(9 * sphere.points[:, 0])\n"
        "pvrelief.analyze(sphere, scales=(5, 9), directions=4, vertical_scale='auto')\n"
        "print('scipy.spatial' in sys.modules)\n"
        "import scipy.spatial\n"
        "from pvrelief.analysis.vertical import kd_tree\n"
        "print(kd_tree() is scipy.spatial.cKDTree, scipy.spatial.cKDTree(np.eye(3)).query([1, 0, 0])[1])\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True", "0"]
