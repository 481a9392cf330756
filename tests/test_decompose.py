"""decompose() and height_field(): analytic bases and reliefs, invariances, missing data, errors."""

import sys
import warnings

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import params

dec = sys.modules["pvrelief.decompose"]  # the module (pvrelief.decompose is the function)


def _sphere(nsub=5):
    sphere = pv.Icosphere(radius=1.0, nsub=nsub)
    return pv.PolyData(np.asarray(sphere.points, dtype=np.float64), faces=sphere.faces)


def _grooved_sphere(depth=0.02, width=0.02):
    """Unit sphere engraved with three latitude grooves of Gaussian profile; returns mesh and true heights.

    A UV sphere fine along the meridians (edge 0.01) so that grooves 0.02 wide are resolved.
    """
    sphere = pv.Sphere(radius=1.0, theta_resolution=48, phi_resolution=300)
    sphere = pv.PolyData(np.asarray(sphere.points, dtype=np.float64), faces=sphere.faces)
    z = sphere.points[:, 2]
    h = np.zeros(sphere.n_points)
    for z0 in (-0.5, 0.0, 0.5):
        h -= depth * np.exp(-(((z - z0) / width) ** 2))
    scan = sphere.copy()
    scan.points = sphere.points * (1.0 + h)[:, None]
    return scan, h, sphere


def _bumpy_plane(n=60, amplitude=0.02, wavelength=0.25):
    """Open square scan [0, 1]^2 with z = relief; returns mesh and true heights."""
    plane = pv.Plane(center=(0.5, 0.5, 0), direction=(0, 0, 1), i_size=1, j_size=1, i_resolution=n, j_resolution=n)
    plane = plane.triangulate()
    x, y = plane.points[:, 0], plane.points[:, 1]
    h = amplitude * np.sin(2 * np.pi * x / wavelength) * np.sin(2 * np.pi * y / wavelength)
    scan = pv.PolyData(np.column_stack([x, y, h]).astype(np.float64), faces=plane.faces)
    return scan, h


def _volume(points, faces):
    a, b, c = (points[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


# --------------------------------------------------------------------------- meshes


def test_grooved_sphere_recovers_depths_and_keeps_volume():
    scan, h_true, sphere = _grooved_sphere()
    relief = pvrelief.decompose(scan, scale=0.12)
    h = relief["relief_height"].astype(np.float64)
    assert np.corrcoef(h, h_true)[0, 1] > 0.95
    # The grooves' depth itself, not just their pattern: slope of the fit of recovered on true heights
    # (below 1 because the base follows the grooves' local mean a little).
    slope = np.polyfit(h_true, h, 1)[0]
    assert 0.8 < slope < 1.05
    faces = relief.regular_faces
    base_volume = _volume(relief.points.astype(np.float64), faces)
    assert abs(base_volume - _volume(scan.points, faces)) / abs(base_volume) < 0.01
    sphere_volume = _volume(sphere.points, faces)
    assert abs(base_volume - sphere_volume) / sphere_volume < 0.01


def test_sphere_shrinks_by_the_documented_filter():
    # b = (I + scale^4 Delta^2)^-1 x; the coordinates are eigenfunctions of Delta with eigenvalue 2 / R^2.
    sphere = _sphere(nsub=4)
    scale = 0.4
    relief = pvrelief.decompose(sphere, scale=scale)
    radius = np.linalg.norm(relief.points, axis=1).mean()
    expected = 1.0 / (1.0 + 4.0 * scale**4)
    assert radius == pytest.approx(expected, rel=5e-3)
    assert radius < 0.99  # the shrink is really there at this large scale
    np.testing.assert_allclose(relief["relief_height"], 1.0 - np.linalg.norm(relief.points, axis=1), atol=1e-3)


@pytest.mark.parametrize("wavelength", [0.15, 0.25, 0.4])
def test_plane_wave_splits_by_the_documented_transfer(wavelength):
    # Relief fraction 1 - 1 / (1 + (scale k)^4) of a sinusoid of wavenumber k; away from the border.
    scan, h_true = _bumpy_plane(n=80, wavelength=wavelength)
    scale = 0.04
    relief = pvrelief.decompose(scan, scale=scale)
    k = 2 * np.pi / wavelength
    base_fraction = 1.0 / (1.0 + (scale * k * np.sqrt(2)) ** 4)  # the product of two sines has |k| = k sqrt(2)
    inner = np.all((scan.points[:, :2] > 0.2) & (scan.points[:, :2] < 0.8), axis=1)
    ratio = np.polyfit(h_true[inner], relief["relief_height"][inner], 1)[0]
    assert ratio == pytest.approx(1.0 - base_fraction, abs=0.05)


def _patched_coarse_from(monkeypatch, value):
    monkeypatch.setattr(dec, "_COARSE_FROM", value)


def test_fine_tessellation_is_solved_on_patches_with_the_same_transfer(monkeypatch):
    # 240 cells across: the scale spans about 10 edges, beyond the vertex solve's range.
    scan, h_true = _bumpy_plane(n=240, wavelength=0.25)
    scale = 0.04
    calls = []
    original = dec._coarse_displacement
    monkeypatch.setattr(dec, "_coarse_displacement", lambda *a: calls.append(1) or original(*a))
    relief = pvrelief.decompose(scan, scale=scale)
    assert calls  # the patch solve ran
    k = 2 * np.pi / 0.25
    base_fraction = 1.0 / (1.0 + (scale * k * np.sqrt(2)) ** 4)
    inner = np.all((scan.points[:, :2] > 0.2) & (scan.points[:, :2] < 0.8), axis=1)
    ratio = np.polyfit(h_true[inner], relief["relief_height"][inner], 1)[0]
    assert ratio == pytest.approx(1.0 - base_fraction, abs=0.05)
    # The same decomposition as the vertex solve, to a fraction of the height spread, away from the border.
    _patched_coarse_from(monkeypatch, np.inf)
    vertex = pvrelief.decompose(scan, scale=scale)
    h, ref = relief["relief_height"].astype(float), vertex["relief_height"].astype(float)
    spread = np.ptp(ref)
    assert np.sqrt(np.mean((h - ref)[inner] ** 2)) < 0.005 * spread
    assert np.abs(h - ref)[inner].max() < 0.02 * spread
    cosine = np.einsum("ij,ij->i", relief["relief_base_normal"], vertex["relief_base_normal"])
    assert cosine[inner].min() > np.cos(np.radians(2.0))
    # Within a scale of the border the two discretisations differ more, but the patch solve is no further from
    # the infinite plane's transfer than the vertex solve.
    edge = np.min(np.minimum(scan.points[:, :2], 1.0 - scan.points[:, :2]), axis=1) < scale
    expected = (1.0 - base_fraction) * h_true
    error = [np.sqrt(np.mean((z - expected)[edge] ** 2)) for z in (h, ref)]
    assert error[0] < 1.1 * error[1]


def test_patch_solve_on_a_fine_sphere_matches_the_vertex_solve_and_is_smooth(monkeypatch):
    # A sphere with bumps, finely tessellated (edge ~0.017) at a scale of ~9 edges.
    sphere = _sphere(nsub=6)
    bumps = 0.01 * np.sin(12 * sphere.points[:, 0]) * np.sin(12 * sphere.points[:, 1])
    scan = sphere.copy()
    scan.points = sphere.points * (1 + bumps)[:, None]
    scale = 0.15
    patches = pvrelief.decompose(scan, scale=scale)
    _patched_coarse_from(monkeypatch, np.inf)
    vertex = pvrelief.decompose(scan, scale=scale)
    h, ref = patches["relief_height"].astype(float), vertex["relief_height"].astype(float)
    # A tightly curved base (radius under 7 scales): the patches' linear fits leave about 1% of the spread.
    assert np.corrcoef(h, ref)[0, 1] > 0.998
    assert np.sqrt(np.mean((h - ref) ** 2)) < 0.015 * np.ptp(ref)
    # The base is smooth: neighbouring base normals differ by no more than the sphere's own turning (no facets).
    edges = patches.extract_all_edges()
    a, b = edges.lines.reshape(-1, 3)[:, 1], edges.lines.reshape(-1, 3)[:, 2]
    normal = patches["relief_base_normal"]
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", normal[a], normal[b]), -1, 1)))
    reference = vertex["relief_base_normal"]
    turn_ref = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", reference[a], reference[b]), -1, 1)))
    assert turn.max() < 2.0 * turn_ref.max() + 0.1


def test_patch_solve_is_invariant_under_translation():
    sphere = _sphere(nsub=6)
    scan = sphere.copy()
    scan.points = sphere.points * (1 + 0.01 * np.sin(12 * sphere.points[:, 2]))[:, None]
    moved = scan.copy()
    moved.points = scan.points + np.array([1.0e3, -2.5e3, 7.0e2])
    ref = pvrelief.decompose(scan, scale=0.15)
    out = pvrelief.decompose(moved, scale=0.15)
    np.testing.assert_allclose(out["relief_height"], ref["relief_height"], atol=1e-6)
    np.testing.assert_allclose(out["relief_base_normal"], ref["relief_base_normal"], atol=1e-5)


def test_patch_basis_is_a_partition_of_unity_that_keeps_planes():
    plane = pv.Plane(i_size=1, j_size=1, i_resolution=60, j_resolution=60).triangulate()
    points = np.asarray(plane.points, dtype=np.float64)
    faces = plane.regular_faces.astype(np.int64)
    table = dec.edge_table(faces, len(points))
    basis, centre = dec._patch_basis(points, table.ends, 0.05)
    assert basis.shape == (len(points), len(centre)) and len(centre) < len(points) / 4
    np.testing.assert_allclose(np.asarray(basis.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    np.testing.assert_allclose(basis @ centre[:, 2], 0.0, atol=1e-15)  # stays in the plane
    # Linear functions are reproduced up to the small ridge: within a few percent of a patch.
    error = np.linalg.norm(basis @ centre - points, axis=1)
    assert np.median(error) < 0.02 * 0.05 and error.max() < 0.5 * 0.05  # largest at the corners


def test_open_scan_has_one_orientation_even_when_input_winding_is_mixed():
    scan, h_true = _bumpy_plane()
    faces = scan.regular_faces.copy()
    rng = np.random.default_rng(1)
    flipped = rng.random(len(faces)) < 0.3  # a minority of triangles wound the wrong way
    faces[flipped] = faces[flipped][:, ::-1]
    mixed = pv.PolyData(scan.points.copy(), faces=np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
    relief = pvrelief.decompose(mixed, scale=0.03)
    base_normal = relief["relief_base_normal"]
    assert np.all(base_normal[:, 2] > 0.9)  # the majority (+z) orientation, everywhere
    detail = relief["relief_detail_normal"]
    assert np.all(np.einsum("ij,ij->i", detail, base_normal) > 0)
    assert np.corrcoef(relief["relief_height"], h_true)[0, 1] > 0.95
    # Every output triangle has positive orientation about +z.
    a, b, c = (relief.points[relief.regular_faces[:, k]] for k in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 2] > 0)


@pytest.mark.parametrize("flip", [False, True])
def test_closed_mesh_gets_outward_normals_whatever_the_winding(flip):
    scan, _, _ = _grooved_sphere()
    if flip:
        faces = scan.regular_faces[:, ::-1]
        scan = pv.PolyData(scan.points.copy(), faces=np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
    relief = pvrelief.decompose(scan, scale=0.12)
    radial = relief.points / np.linalg.norm(relief.points, axis=1)[:, None]
    assert np.all(np.einsum("ij,ij->i", relief["relief_base_normal"], radial) > 0.99)
    assert np.all(np.einsum("ij,ij->i", relief["relief_detail_normal"], radial) > 0.5)
    np.testing.assert_allclose(np.linalg.norm(relief["relief_base_normal"], axis=1), 1.0, atol=1e-5)
    # Engraved grooves are below the base: negative heights at the groove centres.
    on_groove = np.abs(scan.points[:, 2] / np.linalg.norm(scan.points, axis=1)) < 0.005
    assert np.all(relief["relief_height"][on_groove] < 0)


def test_two_spheres_each_outward():
    a, _, _ = _grooved_sphere()
    b = a.copy()
    b.points = b.points + np.array([5.0, 0.0, 0.0])
    faces_b = b.regular_faces[:, ::-1]  # the second one wound inward
    b = pv.PolyData(b.points.copy(), faces=np.hstack([np.full((len(faces_b), 1), 3), faces_b]).ravel())
    both = a.merge(b, merge_points=False)
    relief = pvrelief.decompose(both, scale=0.05)
    centre = np.where(relief.points[:, 0:1] > 2.5, np.array([5.0, 0, 0]), np.zeros(3))
    radial = relief.points - centre
    assert np.all(np.einsum("ij,ij->i", relief["relief_base_normal"], radial) > 0)


def test_open_cap_border_is_not_drawn_in_nor_given_false_relief():
    # A smooth spherical cap (no relief) cut along mesh edges: an open scan of a curved surface.
    sphere = _sphere()
    faces = sphere.regular_faces
    keep = np.all(sphere.points[faces][:, :, 2] > 0.3, axis=1)
    cap = pv.PolyData(sphere.points, faces=np.hstack([np.full((keep.sum(), 1), 3), faces[keep]]).ravel()).clean()
    cap = pv.PolyData(np.asarray(cap.points, dtype=np.float64), faces=cap.faces)
    relief = pvrelief.decompose(cap, scale=0.05)
    shift = np.linalg.norm(relief.points - cap.points, axis=1)
    assert shift.max() < 0.005  # without the boundary flux term the border moves in by about 0.04
    assert np.abs(relief["relief_height"]).max() < 1.5e-3
    radial = cap.points / np.linalg.norm(cap.points, axis=1)[:, None]
    assert np.all(np.einsum("ij,ij->i", relief["relief_base_normal"], radial) > 0.99)


def test_translation_invariance():
    scan, _, _ = _grooved_sphere()
    shift = np.array([1.0e3, -2.5e3, 7.0e2])
    moved = scan.copy()
    moved.points = scan.points + shift
    for scale in (0.05, None):
        ref = pvrelief.decompose(scan, scale=scale)
        out = pvrelief.decompose(moved, scale=scale)
        np.testing.assert_allclose(out["relief_height"], ref["relief_height"], atol=1e-6)
        np.testing.assert_allclose(out.points - shift, ref.points, atol=1e-6)
        np.testing.assert_allclose(out["relief_base_normal"], ref["relief_base_normal"], atol=1e-5)


@pytest.mark.parametrize("factor", [1e-3, 40.0])
def test_heights_scale_with_the_mesh(factor):
    scan, _, _ = _grooved_sphere()
    scaled = scan.copy()
    scaled.points = scan.points * factor
    ref = pvrelief.decompose(scan, scale=0.05)
    out = pvrelief.decompose(scaled, scale=0.05 * factor)
    default_ref = pvrelief.decompose(scan)
    default_out = pvrelief.decompose(scaled)
    peak = np.abs(ref["relief_height"]).max()
    np.testing.assert_allclose(out["relief_height"] / factor, ref["relief_height"], atol=1e-4 * peak)
    np.testing.assert_allclose(default_out["relief_height"] / factor, default_ref["relief_height"], atol=1e-4 * peak)
    np.testing.assert_allclose(out["relief_base_normal"], ref["relief_base_normal"], atol=1e-4)


def test_detailed_surface_is_reproduced_along_the_normal():
    scan, _, _ = _grooved_sphere()
    relief = pvrelief.decompose(scan, scale=0.05)
    rebuilt = relief.points + relief["relief_height"][:, None] * relief["relief_base_normal"]
    error = np.linalg.norm(rebuilt - scan.points, axis=1)
    # Only the smoothing's small tangential drift is left (largest on the groove walls).
    assert np.median(error) < 0.01 * 0.02 and error.max() < 0.25 * 0.02
    along = np.einsum("ij,ij->i", scan.points - rebuilt, relief["relief_base_normal"])
    assert np.abs(along).max() < 1e-6


def test_default_scale_is_a_fraction_of_the_diagonal():
    scan, _, _ = _grooved_sphere()
    diagonal = np.linalg.norm(np.ptp(scan.points, axis=0))
    default = pvrelief.decompose(scan)
    explicit = pvrelief.decompose(scan, scale=params.RELIEF_SCALE_FRACTION * diagonal)
    np.testing.assert_allclose(default["relief_height"], explicit["relief_height"], atol=1e-9)
    different = pvrelief.decompose(scan, scale=3 * params.RELIEF_SCALE_FRACTION * diagonal)
    assert np.abs(different["relief_height"] - default["relief_height"]).max() > 1e-4


def test_input_untouched_same_points_triangulated_and_arrays_carried():
    plane = pv.Plane(i_resolution=20, j_resolution=20)  # quads
    plane.points[:, 2] = 0.01 * np.sin(20 * plane.points[:, 0])
    plane.point_data["colour"] = np.arange(plane.n_points, dtype=np.int32)
    before_points = plane.points.copy()
    before_faces = plane.faces.copy()
    before_arrays = set(plane.point_data.keys())
    relief = plane.relief.decompose(scale=0.05)
    np.testing.assert_array_equal(plane.points, before_points)
    np.testing.assert_array_equal(plane.faces, before_faces)
    assert set(plane.point_data.keys()) == before_arrays
    assert relief is not plane
    assert relief.n_points == plane.n_points
    assert relief.is_all_triangles and relief.n_cells == 2 * plane.n_cells
    np.testing.assert_array_equal(relief["colour"], plane["colour"])
    assert "Normals" not in relief.point_data
    for name in ("relief_height", "relief_base_normal", "relief_detail_normal"):
        assert relief[name].dtype == np.float32
        assert np.all(np.isfinite(relief[name]))
    # The accessor and the function agree.
    np.testing.assert_array_equal(relief["relief_height"], pvrelief.decompose(plane, scale=0.05)["relief_height"])


def test_unused_point_and_progress_bar():
    scan, _ = _bumpy_plane(n=20)
    points = np.vstack([scan.points, [[5.0, 5.0, 5.0]]])
    mesh = pv.PolyData(points, faces=scan.faces)
    relief = pvrelief.decompose(mesh, scale=0.05, progress_bar=True)
    assert relief.n_points == mesh.n_points
    assert relief["relief_height"][-1] == 0.0
    np.testing.assert_allclose(relief.points[-1], [5.0, 5.0, 5.0])
    for name in ("relief_height", "relief_base_normal", "relief_detail_normal"):
        assert np.all(np.isfinite(relief[name]))
    quiet = pvrelief.decompose(mesh, scale=0.05)
    np.testing.assert_array_equal(quiet["relief_height"], relief["relief_height"])


def test_flat_plane_has_zero_relief():
    plane = pv.Plane(i_resolution=10, j_resolution=10).triangulate()
    relief = pvrelief.decompose(plane, scale=0.2)
    np.testing.assert_allclose(relief["relief_height"], 0.0, atol=1e-12)
    np.testing.assert_allclose(relief["relief_base_normal"][:, 2], 1.0)


def _capped_patch(relief, n=40, caps=60, seed=0):
    """A patch of ``n`` x ``n`` points on the height ``relief(x, y)``, ``caps`` of its triangles split at a point
    just off an edge (the cap triangles of meshes made from points): the patch and the (point, a, b) triples."""
    u = np.linspace(0.0, 1.0, n)
    x, y = np.meshgrid(u, u)
    points = list(np.column_stack([x.ravel(), y.ravel(), relief(x, y).ravel()]))
    quads = [(r * n + c, r * n + c + 1, (r + 1) * n + c, (r + 1) * n + c + 1)
             for r in range(n - 1) for c in range(n - 1)]
    faces = [f for a, b, c, d in quads for f in ((a, b, d), (a, d, c))]
    interior = [k for k in range(0, len(faces), 2) if 0 < k // (2 * (n - 1)) < n - 2 and 0 < (k // 2) % (n - 1) < n - 2]
    split = set(np.random.default_rng(seed).choice(interior, caps, replace=False).tolist())
    kept, inserted = [], []
    for k, (a, b, c) in enumerate(faces):
        if k not in split:
            kept.append((a, b, c))
            continue
        middle = 0.5 * (points[a] + points[b])
        point = middle + 1e-4 * (points[c] - middle)  # its corner in the cap (a, b, m) is 179.99 degrees
        point[2] = relief(point[0], point[1])
        points.append(point)
        m = len(points) - 1
        inserted.append((m, a, b))
        kept += [(a, b, m), (b, c, m), (c, a, m)]
    return pv.PolyData.from_regular_faces(np.array(points), np.array(kept)), np.array(inserted)


def test_cap_triangles_neither_stall_the_solve_nor_spike_the_heights():
    # A point on an edge's midpoint has the mean height of the edge's ends, give or take the relief's bend there.
    bumps = lambda x, y: 0.03 * np.sin(9 * x) * np.cos(7 * y) + 0.004 * np.sin(40 * x + 3 * y)  # noqa: E731
    mesh, inserted = _capped_patch(bumps)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the solve converges
        height = np.asarray(pvrelief.decompose(mesh, scale=0.05)["relief_height"], dtype=np.float64)
    m, a, b = inserted.T
    spread = np.percentile(height, 98) - np.percentile(height, 2)
    # 0.31 of the spread when the caps' edges kept their cotangent weight (down to -50); the bend alone, 0.05
    assert np.abs(height[m] - 0.5 * (height[a] + height[b])).max() < 0.1 * spread
    flat, _ = _capped_patch(lambda x, y: 0.0 * x)
    np.testing.assert_allclose(pvrelief.decompose(flat, scale=0.05)["relief_height"], 0.0, atol=1e-9)


@pytest.mark.parametrize(
    ("mesh", "kwargs", "error", "match"),
    [
        (pv.ImageData(dimensions=(3, 3, 1)), {}, TypeError, "mesh"),
        (np.zeros((4, 3)), {}, TypeError, "mesh"),
        (pv.PolyData(np.random.default_rng(0).random((10, 3))), {}, ValueError, "polygons"),
        (pv.Line(), {}, ValueError, "polygons"),
        (pv.PolyData(), {}, ValueError, "no points"),
        (pv.Sphere(), {"scale": 0.0}, ValueError, "scale"),
        (pv.Sphere(), {"scale": -1.0}, ValueError, "scale"),
        (pv.Sphere(), {"scale": float("nan")}, ValueError, "scale"),
        (pv.Sphere(), {"scale": "big"}, TypeError, "scale"),
        (pv.Sphere(), {"method": "gaussian"}, ValueError, "method"),
        (pv.Sphere(), {"progress_bar": 1}, TypeError, "progress_bar"),
    ],
)
def test_bad_input_raises(mesh, kwargs, error, match):
    with pytest.raises(error, match=match):
        pvrelief.decompose(mesh, **kwargs)


def test_nan_points_raise():
    sphere = pv.Sphere()
    sphere.points[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        pvrelief.decompose(sphere)


# --------------------------------------------------------------------------- height fields


def test_height_field_plain_and_exaggerated():
    z = np.random.default_rng(0).normal(size=(30, 40))
    grid = pvrelief.height_field(z, spacing=(0.5, 2.0))
    assert grid.dimensions == (40, 30, 1) and grid.spacing == (0.5, 2.0, 1.0)
    np.testing.assert_array_equal(grid["relief_height"], z.ravel())
    assert "relief_valid" not in grid.point_data and "relief_base_height" not in grid.point_data
    tall = pvrelief.height_field(z, spacing=(0.5, 2.0), vertical_exaggeration=3.0)
    np.testing.assert_allclose(tall["relief_height"], 3.0 * z.ravel())


def test_height_field_base_separates_a_bump_from_a_slope():
    rows, cols = 160, 200
    y, x = np.mgrid[0:rows, 0:cols] * 0.5  # spacing 0.5
    bump = 2.0 * np.exp(-((x - 50.0) ** 2 + (y - 40.0) ** 2) / (2 * 1.0**2))
    z = 100.0 + 0.3 * x - 0.1 * y + bump
    grid = pvrelief.height_field(z, spacing=0.5, base_scale=6.0, vertical_exaggeration=2.0)
    height = grid["relief_height"].reshape(rows, cols)
    base = grid["relief_base_height"].reshape(rows, cols)
    np.testing.assert_allclose(height + base, 2.0 * z)  # the detailed surface is base + relief
    peak = height[80, 100]  # x = 50, y = 40
    assert peak == pytest.approx(2.0 * 2.0, rel=0.1)
    # Away from the bump and more than 3 sigma from the border.
    far = (np.hypot(x - 50.0, y - 40.0) > 15.0) & (x > 20) & (x < 80) & (y > 20) & (y < 60)
    assert np.abs(height[far]).max() < 0.05 * peak  # a linear slope is base, not relief


def test_height_field_base_scale_is_in_world_units():
    z = np.random.default_rng(2).normal(size=(40, 50))
    a = pvrelief.height_field(z, spacing=(1.0, 2.0), base_scale=4.0)
    b = pvrelief.height_field(z, spacing=(0.5, 1.0), base_scale=2.0)  # the same sigma in cells
    np.testing.assert_allclose(a["relief_height"], b["relief_height"])
    c = pvrelief.height_field(z, spacing=(1.0, 1.0), base_scale=4.0)
    assert np.abs(c["relief_height"] - a["relief_height"]).max() > 1e-3


def test_nodata_does_not_bleed_and_never_gives_nan():
    z = np.full((50, 60), 250.0)
    z[10:20, 10:30] = -9999.0
    z[40, 5] = np.nan
    z[0, :] = -9999.0  # a missing border row
    original = z.copy()
    grid = pvrelief.height_field(z, spacing=1.0, base_scale=5.0, nodata=-9999.0)
    np.testing.assert_array_equal(z, original)  # the caller's array is untouched
    valid = grid["relief_valid"].reshape(z.shape)
    assert grid["relief_valid"].dtype == np.uint8
    np.testing.assert_array_equal(valid == 0, (original == -9999.0) | np.isnan(original))
    for name in ("relief_height", "relief_base_height"):
        assert np.all(np.isfinite(grid[name]))
    # A constant field over holes: a plain convolution would drag the base towards -9999.
    np.testing.assert_allclose(grid["relief_base_height"], 250.0)
    np.testing.assert_allclose(grid["relief_height"], 0.0, atol=1e-9)


def test_nodata_without_base_fills_the_nearest_valid_value():
    z = np.array([[1.0, 2.0, 3.0, 4.0], [5.0, -1.0, 7.0, np.nan], [9.0, 10.0, 11.0, 12.0]])
    grid = pvrelief.height_field(z, nodata=-1.0)
    height = grid["relief_height"].reshape(z.shape)
    assert np.all(np.isfinite(height))
    assert height[1, 1] in (2.0, 5.0, 7.0, 10.0)  # one of its four nearest neighbours
    assert height[1, 3] in (4.0, 7.0, 12.0)
    np.testing.assert_array_equal(grid["relief_valid"].reshape(z.shape), np.isfinite(z) & (z != -1.0))


def test_nan_nodata_marks_nan_cells():
    z = np.arange(20.0).reshape(4, 5)
    z[2, 2] = np.nan
    grid = pvrelief.height_field(z, nodata=float("nan"), base_scale=1.0)
    assert grid["relief_valid"].reshape(4, 5)[2, 2] == 0 and grid["relief_valid"].sum() == 19
    assert np.all(np.isfinite(grid["relief_height"]))


@pytest.mark.parametrize(
    ("elevation", "kwargs", "error", "match"),
    [
        (np.full((4, 4), -9999.0), {"nodata": -9999.0}, ValueError, "no valid cell"),
        (np.array([[1.0, np.nan], [1.0, 2.0]]), {}, ValueError, "nodata"),
        (np.ones((4, 4)), {"base_scale": 0.0}, ValueError, "base_scale"),
        (np.ones((4, 4)), {"base_scale": "wide"}, TypeError, "base_scale"),
        (np.ones((4, 4)), {"vertical_exaggeration": -2.0}, ValueError, "vertical_exaggeration"),
        (np.ones((4, 4)), {"nodata": "none"}, TypeError, "nodata"),
        (np.ones((4, 4, 2)), {}, ValueError, "2D"),
        (np.ones((4, 4), dtype=complex), {}, TypeError, "elevation"),
        (np.ones((4, 4)), {"spacing": -1.0}, ValueError, "spacing"),
    ],
)
def test_height_field_bad_input(elevation, kwargs, error, match):
    with pytest.raises(error, match=match):
        pvrelief.height_field(elevation, **kwargs)


def test_threaded_products_equal_scipys(monkeypatch):
    """The row-block products of the solves (pvrelief._sparse) give SciPy's results, on every core."""
    import scipy.sparse as sp

    from pvrelief import _sparse

    monkeypatch.setattr(_sparse, "workers", lambda: 3)  # three blocks, whatever this machine has
    monkeypatch.setattr(_sparse, "_MIN_SPLIT", 0)
    rng = np.random.default_rng(3)
    matrix = sp.random(500, 500, density=0.02, format="csr", random_state=rng)
    split = _sparse.RowSplit(matrix)
    assert len(split._blocks) == 3
    vectors = rng.normal(size=(500, 3))
    np.testing.assert_array_equal(split @ vectors, matrix @ vectors)
    basis = sp.random(500, 40, density=0.1, format="csr", random_state=rng)
    weights = rng.random(500)
    np.testing.assert_allclose(_sparse.galerkin(basis, matrix).toarray(), (basis.T @ matrix @ basis).toarray(),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(_sparse.galerkin(basis, weights).toarray(),
                               (basis.T @ sp.diags(weights) @ basis).toarray(), rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_decompose_in_a_forked_child_of_a_process_that_used_its_threads():
    """The thread pool of the solves is the parent's only: a forked child makes its own (or would hang)."""
    import multiprocessing

    sphere = pv.Sphere(radius=1.0, theta_resolution=30, phi_resolution=30)
    expected = pvrelief.decompose(sphere, scale=0.1)["relief_height"]  # the pool exists now
    with multiprocessing.get_context("fork").Pool(1) as workers:
        heights = workers.apply_async(_heights_of_sphere).get(timeout=120)
    np.testing.assert_array_equal(heights, expected)


def _heights_of_sphere():
    sphere = pv.Sphere(radius=1.0, theta_resolution=30, phi_resolution=30)
    return np.asarray(pvrelief.decompose(sphere, scale=0.1)["relief_height"])


@pytest.mark.parametrize("seed", range(4))
def test_connected_components_are_scipys_numbered_alike(seed):
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as scipys

    from pvrelief._mesh import connected_components

    rng = np.random.default_rng(seed)
    n = 3000
    ends = rng.integers(0, n, (int(rng.integers(0, 4000)), 2))
    ends = np.sort(ends[ends[:, 0] != ends[:, 1]], axis=1).astype(np.int32)
    path = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)[::-1].astype(np.int32)  # one long chain
    for edges in (ends, path, ends[:0]):
        graph = sp.csr_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        count, labels = connected_components(edges, n)
        expected_count, expected = scipys(graph, directed=False)
        assert count == expected_count
        np.testing.assert_array_equal(labels, expected)
