"""Scans that arrive as point clouds: meshed (Open3D), read from PLY without faces, XYZ and E57, bad clouds refused."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import cli
from pvrelief.points import MIN_POINTS, mesh_from_points, sample_surface, values_at

pytest.importorskip("open3d", reason="the points extra (pip install 'pvrelief[points]') is not installed")

ANALYSIS = {"relief_scale": 0.1, "scales": (9, 15, 21)}


def bumpy_sphere(nsub=5):
    """The analytic mesh: a unit icosphere with relief bumps along its normals."""
    sphere = pv.Icosphere(radius=1.0, nsub=nsub)
    u = sphere.points / np.linalg.norm(sphere.points, axis=1, keepdims=True)
    h = 0.03 * np.sin(12 * u[:, 0]) * np.sin(12 * u[:, 1] + 1) * np.cos(9 * u[:, 2])
    sphere.points = u * (1 + h)[:, None]
    return sphere


@pytest.fixture(scope="module")
def sphere():
    scan = bumpy_sphere()
    reference = pvrelief.workflow.relief(scan, **ANALYSIS)
    cloud, normals = sample_surface(scan, scan.n_points, reference["relief_detail_normal"], seed=1)
    return scan, reference, cloud, normals


@pytest.mark.parametrize(("method", "with_normals"), [("ball-pivoting", True), ("ball-pivoting", False),
                                                      ("poisson", False)])
def test_a_meshed_cloud_has_the_memberships_of_the_mesh(sphere, method, with_normals):
    scan, reference, cloud, normals = sphere
    mesh = mesh_from_points(cloud, normals if with_normals else None, method=method)
    assert isinstance(mesh, pv.PolyData) and mesh.is_all_triangles
    assert abs(mesh.area - scan.area) < 0.02 * scan.area  # the whole surface, and no more
    spacing = float(reference.field_data["relief_spacing"][0])  # the same lengths: the same features
    relief = pvrelief.workflow.relief(mesh, spacing=spacing, **ANALYSIS)
    found = values_at(relief, np.asarray(scan.points), "relief_membership")
    expected = reference["relief_membership"]
    assert np.abs(found - expected).mean() < 0.1
    # what the comparison tells apart: the relief found is not the flat answer everywhere
    assert np.abs(expected - (0.0, 1.0, 0.0)).mean() > 0.15


def test_poisson_gives_the_same_mesh_at_every_run(sphere):
    """The same cloud, the same surface (Open3D's threads would each time give another): reproducible pictures."""
    _, _, cloud, _ = sphere
    first, second = mesh_from_points(cloud), mesh_from_points(cloud)
    np.testing.assert_array_equal(first.points, second.points)
    np.testing.assert_array_equal(first.regular_faces, second.regular_faces)


def test_estimated_normals_face_outward_on_a_closed_cloud(sphere):
    scan, _, cloud, _ = sphere
    mesh = mesh_from_points(cloud)
    # the reconstructed triangles wind outward: VTK's normals point away from the centre
    normals = mesh.compute_normals(cell_normals=True, point_normals=False, auto_orient_normals=False,
                                   consistent_normals=False)["Normals"]
    centres = mesh.cell_centers().points
    assert np.mean(np.einsum("ij,ij->i", normals, centres) > 0) > 0.99


def test_poisson_invents_no_surface_where_no_point_was_measured():
    # a hemisphere of points: Poisson alone would close it into a ball; the trimmed mesh stays a hemisphere
    rng = np.random.default_rng(0)
    u = rng.normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    cloud = u[u[:, 2] > 0]
    for method in ("poisson", "ball-pivoting"):
        mesh = mesh_from_points(cloud, cloud, method=method)
        assert mesh.points[:, 2].min() > -0.05, method
        assert abs(mesh.area - 2 * np.pi) < 0.1 * 2 * np.pi, method


def write_ply(path, points, normals=None):
    names = "xyz" if normals is None else ("x", "y", "z", "nx", "ny", "nz")
    values = points if normals is None else np.hstack([points, normals])
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(points)}"]
    header += [f"property float {name}" for name in names] + ["end_header"]
    with open(path, "wb") as stream:
        stream.write(("\n".join(header) + "\n").encode())
        stream.write(values.astype("<f4").tobytes())


@pytest.mark.parametrize("with_normals", [True, False])
def test_read_meshes_a_ply_without_faces(tmp_path, sphere, with_normals):
    scan, _, cloud, normals = sphere
    path = tmp_path / "cloud.ply"
    write_ply(path, cloud, normals if with_normals else None)
    mesh = pvrelief.read(path)
    assert isinstance(mesh, pv.PolyData) and mesh.n_cells > 1.9 * len(cloud)
    assert abs(mesh.area - scan.area) < 0.02 * scan.area
    assert "relief_height" in pvrelief.decompose(mesh).point_data  # and goes on as a scan


def test_read_meshes_an_xyz_file_with_normals(tmp_path, sphere):
    scan, _, cloud, normals = sphere
    path = tmp_path / "cloud.xyz"
    np.savetxt(path, np.hstack([cloud, normals]), header="x y z nx ny nz")
    mesh = pvrelief.read(path, mesh_from_points="poisson")
    assert abs(mesh.area - scan.area) < 0.02 * scan.area
    plain = tmp_path / "plain.xyz"  # three columns, commas: normals estimated
    np.savetxt(plain, cloud, delimiter=",")
    assert abs(pvrelief.read(plain).area - scan.area) < 0.02 * scan.area


def panel(n=70, seed=0):
    """A rock-art panel as points: a bumpy open square, 4 x 4, about z = 0."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-2, 2, size=(n * n, 2))
    z = 0.05 * np.sin(3 * xy[:, 0]) * np.cos(4 * xy[:, 1])
    return np.c_[xy, z]


def test_read_meshes_every_scan_of_an_e57_in_the_world_frame(tmp_path):
    pye57 = pytest.importorskip("pye57")
    local = panel()
    path = tmp_path / "panel.e57"
    writer = pye57.E57(str(path), mode="w")
    half = len(local) // 2
    # two scans of the panel from a scanner 5 above it, each placed in the world by its pose (a quarter turn
    # about z and a shift of 100 along x)
    quarter = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    for part in (local[:half], local[half:]):
        writer.write_scan_raw({f"cartesian{a}": part[:, k] - (0, 0, 5)[k] for k, a in enumerate("XYZ")},
                              name="scan", rotation=quarter, translation=np.array([100.0, 0.0, 5.0]))
    writer.close()
    mesh = pvrelief.read(path)
    world = local[:, [1, 0, 2]] * (-1, 1, 1) + (100.0, 0.0, 0.0)
    np.testing.assert_allclose(mesh.bounds, pv.PolyData(world).bounds, atol=0.05)
    assert abs(mesh.area - 16.0) < 0.5
    # the estimated normals faced the scanner (above the panel): the triangles wind upwards
    normals = mesh.compute_normals(cell_normals=True, point_normals=False, auto_orient_normals=False,
                                   consistent_normals=False)["Normals"]
    assert np.mean(normals[:, 2] > 0) > 0.99


def test_the_cli_renders_a_cloud(tmp_path, capsys):
    path = tmp_path / "panel.xyz"
    np.savetxt(path, panel(50))
    out = tmp_path / "panel.png"
    code = cli.main(["render", str(path), "-o", str(out), "--size", "64", "48", "--scales", "5", "7",
                     "--directions", "4", "--mesh-from-points", "poisson", "-q"])
    assert code == 0, capsys.readouterr().err
    assert out.stat().st_size > 0
    code = cli.main(["render", str(path), "--mesh-from-points", "delaunay", "-q"])
    assert code == 2 and "--mesh-from-points" in capsys.readouterr().err


def one_line_error(call, *args, **kwargs):
    with pytest.raises(ValueError) as caught:
        call(*args, **kwargs)
    message = str(caught.value)
    assert "\n" not in message
    return message


def test_bad_clouds_get_one_clear_line(tmp_path):
    rng = np.random.default_rng(0)
    few = rng.normal(size=(MIN_POINTS - 1, 3))
    assert "too few to mesh" in one_line_error(mesh_from_points, few)
    line = np.c_[np.linspace(0, 1, 5000), 2 * np.linspace(0, 1, 5000), np.zeros(5000)]
    assert "lie on a line" in one_line_error(mesh_from_points, line)
    ball = rng.normal(size=(4000, 3))
    ball /= np.linalg.norm(ball, axis=1, keepdims=True)
    message = one_line_error(mesh_from_points, np.vstack([ball, ball + (5.0, 0, 0)]))
    assert "2 disjoint pieces" in message and "4,000" in message
    normals = ball.copy()
    normals[7] = 0.0
    assert "zero length" in one_line_error(mesh_from_points, ball, normals)
    assert "shape" in one_line_error(mesh_from_points, ball, normals[:-1])
    assert "method" in one_line_error(mesh_from_points, ball, method="delaunay")
    # through pvrelief.read, naming the file
    path = tmp_path / "few.ply"
    write_ply(path, few)
    assert "'" + str(path) + "'" in one_line_error(pvrelief.read, path)
    grid = tmp_path / "dem.npy"
    np.save(grid, np.zeros((4, 4)))
    assert "height field" in one_line_error(pvrelief.read, grid, mesh_from_points="poisson")
    with pytest.raises(TypeError, match="real numbers"):
        mesh_from_points(np.full((2000, 3), "a"))


def test_stray_points_are_dropped(sphere):
    scan, _, cloud, normals = sphere
    strays = np.array([[3.0, 0, 0], [0, 3.0, 0], [0, 0, -3.0]])
    mesh = mesh_from_points(np.vstack([cloud, strays]))
    assert np.abs(mesh.points).max() < 1.1


def test_without_open3d_the_message_says_what_to_install(monkeypatch, sphere):
    monkeypatch.setitem(sys.modules, "open3d", None)  # import open3d fails
    message = one_line_error(mesh_from_points, sphere[2])
    assert "Open3D" in message and "pvrelief[points]" in message
