"""Exports other programs open: the PLY read back by pvrelief, MeshLab and CloudCompare."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import pyvista as pv
from conftest import headless_env

import pvrelief
from pvrelief.export import save_ply


def test_ply_export_round_trip_and_header(bust_relief, tmp_path):
    path = tmp_path / "relief.ply"
    save_ply(bust_relief, path, style="combined", view="auto")
    read = pv.read(path)
    assert read.n_points == bust_relief.n_points and read.n_cells == bust_relief.triangulate().n_cells
    # The scan's own surface b + h n, and the colours as VTK's reader names them.
    detail = np.asarray(bust_relief.points) + bust_relief["relief_height"][:, None] * bust_relief["relief_base_normal"]
    np.testing.assert_allclose(read.points, detail, atol=1e-5)
    colors = read["RGB"]
    assert colors.shape == (bust_relief.n_points, 3) and colors.dtype == np.uint8
    # Seen from the face (-y): the face's vertices are lit, the back's face away and are darker.
    face, back = detail[:, 1] < -1.4, detail[:, 1] > 1.4
    assert colors[face].mean() > colors[back].mean() + 20
    # The header names every scalar field as a float vertex property, scalar_ before the array's name
    # (what CloudCompare loads as scalar fields), and the curvature once more as MeshLab's quality;
    # the binary block holds the arrays' values.
    raw = path.read_bytes()
    header, body = raw.split(b"end_header\n", 1)
    lines = header.decode("ascii").splitlines()
    assert lines[:2] == ["ply", "format binary_little_endian 1.0"]
    properties = [line.split()[-1] for line in lines if line.startswith("property float")]
    for name in ("relief_curvature", "relief_visibility", "relief_alpha", "relief_height",
                 "relief_membership_convexity", "relief_membership_concavity", "relief_normal_x", "relief_normal_z"):
        assert f"scalar_{name}" in properties
    assert "quality" in properties and not any(name.startswith("relief_") for name in properties)
    assert "property uchar red" in lines and "property list uchar int vertex_indices" in lines
    kinds = [(line.split()[-1], "<f4" if line.split()[1] == "float" else "u1")
             for line in lines if line.startswith("property ") and "list" not in line]
    vertices = np.frombuffer(body, dtype=kinds, count=bust_relief.n_points)
    np.testing.assert_allclose(vertices["scalar_relief_curvature"], bust_relief["relief_curvature"], rtol=1e-6)
    np.testing.assert_allclose(vertices["quality"], bust_relief["relief_curvature"], rtol=1e-6)
    np.testing.assert_allclose(vertices["scalar_relief_membership_concavity"], bust_relief["relief_membership"][:, 2],
                               rtol=1e-6)
    np.testing.assert_array_equal(np.c_[vertices["red"], vertices["green"], vertices["blue"]], colors)


def test_ply_export_opens_in_meshlab(bust_relief, tmp_path):
    """MeshLab's own reader (PyMeshLab): the geometry, normals, colours and the curvature as its quality."""
    pymeshlab = pytest.importorskip("pymeshlab")
    path = tmp_path / "relief.ply"
    save_ply(bust_relief, path)
    meshes = pymeshlab.MeshSet()
    meshes.load_new_mesh(str(path))
    mesh = meshes.current_mesh()
    assert mesh.vertex_number() == bust_relief.n_points and mesh.face_number() == bust_relief.triangulate().n_cells
    detail = np.asarray(bust_relief.points) + bust_relief["relief_height"][:, None] * bust_relief["relief_base_normal"]
    np.testing.assert_allclose(mesh.vertex_matrix(), detail, atol=1e-5)
    colors = pvrelief.export.vertex_colors(bust_relief)
    assert mesh.has_vertex_color() and np.ptp(colors) > 50
    np.testing.assert_array_equal(np.round(mesh.vertex_color_matrix()[:, :3] * 255), colors)
    assert mesh.has_vertex_scalar()
    np.testing.assert_allclose(mesh.vertex_scalar_array(), bust_relief["relief_curvature"], rtol=1e-6, atol=1e-12)


@pytest.mark.skipif(shutil.which("CloudCompare") is None, reason="CloudCompare is not installed")
def test_ply_export_opens_in_cloudcompare(bust_relief, tmp_path):
    """CloudCompare's command line loads the PLY and lists every relief array as a scalar field."""
    path = tmp_path / "relief.ply"
    save_ply(bust_relief, path)
    env = {**headless_env(), "QT_QPA_PLATFORM": "offscreen"}
    run = subprocess.run(["CloudCompare", "-SILENT", "-NO_TIMESTAMP", "-O", str(path), "-EXTRACT_VERTICES",
                          "-C_EXPORT_FMT", "ASC", "-ADD_HEADER", "-SEP", "SEMICOLON", "-SAVE_CLOUDS"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    (table,) = tmp_path.glob("*.asc")
    header = table.read_text().splitlines()[0].lstrip("/").split(";")
    values = np.loadtxt(table, delimiter=";", skiprows=1)
    assert values.shape[0] == bust_relief.n_points
    # its names: the prefix dropped, underscores as spaces; colours and the arrays' values as written
    column = {name: values[:, k] for k, name in enumerate(header)}
    for name in ("relief curvature", "relief visibility", "relief membership concavity", "relief normal x"):
        assert name in column, header
    detail = np.asarray(bust_relief.points) + bust_relief["relief_height"][:, None] * bust_relief["relief_base_normal"]
    np.testing.assert_allclose(np.c_[column["X"], column["Y"], column["Z"]], detail, atol=1e-5)  # the same order
    np.testing.assert_allclose(column["relief curvature"], bust_relief["relief_curvature"], atol=1e-9)
    np.testing.assert_allclose(column["relief membership concavity"], bust_relief["relief_membership"][:, 2], atol=1e-9)
    colors = pvrelief.export.vertex_colors(bust_relief)
    np.testing.assert_array_equal(np.c_[column["R"], column["G"], column["B"]], colors)

