"""Damaged and awkward files: no crash, no silent wrong result (issue 13's file cases, made here)."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
import pyvista as pv
from conftest import BACKENDS

import pvrelief
from pvrelief import cli
from pvrelief.ply import read_ply

FAST = ["--scales", "7", "11", "--directions", "4", "-q"]


def run(capsys, *argv):
    code = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def bumpy_sphere():
    sphere = pv.Sphere(radius=1.0, theta_resolution=40, phi_resolution=40)
    sphere.points = sphere.points * (1 + 0.03 * np.sin(12 * sphere.points[:, 0]))[:, None]
    return sphere.triangulate().clean()


def valid_share(result):
    return float(np.isfinite(np.asarray(result["relief_fits"])).mean())


@pytest.fixture(scope="module")
def good_ply(tmp_path_factory):
    path = tmp_path_factory.mktemp("ply") / "good.ply"
    mesh = bumpy_sphere()
    mesh["RGB"] = (np.abs(mesh.points) * 200).astype(np.uint8)
    mesh.save(path, binary=True, texture="RGB")
    return path


# -- PLY --------------------------------------------------------------------------------------


def test_our_ply_reader_equals_vtks_on_good_files(good_ply, tmp_path):
    ascii_path = tmp_path / "ascii.ply"
    pv.read(good_ply).save(ascii_path, binary=False, texture="RGB")
    for path in (good_ply, ascii_path):
        ours, vtks = read_ply(path), pv.read(path)
        np.testing.assert_array_equal(ours.points, vtks.points)
        np.testing.assert_array_equal(ours.faces, vtks.faces)
        for name in ("Normals", "RGB"):
            np.testing.assert_array_equal(ours[name], vtks[name])


def corrupted(good, tmp_path):
    """Named damaged copies of a binary PLY."""
    raw = good.read_bytes()
    body = raw.index(b"end_header\n") + len(b"end_header\n")
    n_points, n_faces = pv.read(good).n_points, pv.read(good).n_cells
    garbage = bytearray(raw)
    rng = np.random.default_rng(1)
    for i in rng.integers(body + n_points * 15, len(raw), 300):  # list lengths and indices hit
        garbage[i] = 0xFF
    out_of_range = bytearray(raw)  # the last face's last index: a vertex that does not exist
    out_of_range[-4:] = np.array([n_points + 5], "<i4").tobytes()
    files = {
        "truncated": raw[: len(raw) // 2],
        "header only": raw[:body],
        "no end_header": raw[:100],
        "more faces claimed": raw.replace(b"element face %d" % n_faces, b"element face %d" % (3 * n_faces)),
        "garbage faces": bytes(garbage),
        "index out of range": bytes(out_of_range),
        "1e9 vertices, binary": raw.replace(b"element vertex %d" % n_points, b"element vertex 1000000000"),
        # the header names an element that the data does not hold: every record after it is misread
        "undescribed element": raw.replace(b"element vertex", b"element junk 5\nproperty float q\nelement vertex", 1),
        "1e9 vertices, ascii": b"ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\n"
        b"property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
        b"end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        "ascii not numbers": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        b"property float z\nend_header\n0 0 0\n1 x 0\n0 1 0\n",
    }
    paths = {}
    for name, data in files.items():
        paths[name] = tmp_path / (name.replace(" ", "_").replace(",", "") + ".ply")
        paths[name].write_bytes(data)
    return paths


@pytest.mark.parametrize("case, needle", [
    ("truncated", "can hold"),
    ("header only", "can hold"),
    ("no end_header", "end_header"),
    ("more faces claimed", "truncated or corrupt"),
    ("garbage faces", "truncated or corrupt|refers to vertex"),
    ("index out of range", "refers to vertex"),
    ("1e9 vertices, binary", "1,000,000,000 vertex records"),
    ("1e9 vertices, ascii", "1,000,000,000 vertex records"),
    ("ascii not numbers", "not a number"),
    ("undescribed element", "after the records its header describes|refers to vertex"),
])
def test_damaged_ply_raises_a_clear_value_error(good_ply, tmp_path, case, needle):
    path = corrupted(good_ply, tmp_path)[case]
    with pytest.raises(ValueError, match=needle) as info:
        pvrelief.read(path)
    assert path.name in str(info.value)


def test_randomly_damaged_ply_never_crashes_the_reader(good_ply):
    """Cuts and flipped bytes anywhere: a mesh whose cells are all valid, or a ValueError."""
    raw = good_ply.read_bytes()
    rng = np.random.default_rng(7)
    for _ in range(150):
        data = bytearray(raw[: rng.integers(50, len(raw) + 1)])
        for i in rng.integers(0, len(data), rng.integers(0, 20)):
            data[i] = int(rng.integers(0, 256))
        path = good_ply.with_name("fuzz.ply")
        path.write_bytes(bytes(data))
        try:
            mesh = read_ply(path)
        except ValueError:
            continue
        faces = mesh.faces
        assert mesh.n_cells == 0 or (faces.size and faces.max() < max(mesh.n_points, 1))


def test_render_of_a_truncated_ply_exits_2_in_a_process_of_its_own(good_ply, tmp_path):
    """The program itself: VTK's PLY reader crashed (SIGSEGV, double free) on this file."""
    path = corrupted(good_ply, tmp_path)["truncated"]
    result = subprocess.run([sys.executable, "-m", "pvrelief", "render", str(path), "-o", str(tmp_path / "o.png"),
                             *FAST], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "pvrelief: error: PLY file" in result.stderr
    assert not (tmp_path / "o.png").exists()


# -- OBJ and VTP --------------------------------------------------------------------------------


def write_obj(path, mesh, *, textured, extra_face=None):
    """An OBJ; textured: every face corner has a texture coordinate of its own (an atlas)."""
    points, faces = np.asarray(mesh.points), np.asarray(mesh.regular_faces)
    with open(path, "w") as stream:
        stream.writelines("v %.9g %.9g %.9g\n" % tuple(p) for p in points)
        if textured:
            stream.writelines("vt %.6f %.6f\n" % (points[c, 0], points[c, 1]) for face in faces for c in face)
            for k, (a, b, c) in enumerate(faces + 1):
                stream.write(f"f {a}/{3 * k + 1} {b}/{3 * k + 2} {c}/{3 * k + 3}\n")
        else:
            stream.writelines("f %d %d %d\n" % tuple(face) for face in faces + 1)
        if extra_face:
            stream.write(extra_face)


def test_textured_obj_is_merged_and_analysed_like_the_plain_one(tmp_path):
    mesh = bumpy_sphere()
    write_obj(tmp_path / "plain.obj", mesh, textured=False)
    write_obj(tmp_path / "textured.obj", mesh, textured=True)
    assert pv.read(tmp_path / "textured.obj").n_points == 3 * mesh.n_cells  # VTK's reader splits every corner
    plain, textured = pvrelief.read(tmp_path / "plain.obj"), pvrelief.read(tmp_path / "textured.obj")
    assert textured.n_points == plain.n_points == mesh.n_points
    shares = [valid_share(pvrelief.analyze(pvrelief.decompose(m), scales=(7, 11), directions=4, backend="numpy"))
              for m in (plain, textured)]
    assert shares[0] > 0.9 and shares[1] == pytest.approx(shares[0], abs=0.01)


def test_most_fits_invalid_is_said_with_the_reason(tmp_path):
    mesh = bumpy_sphere()
    islands = pv.PolyData.from_regular_faces(mesh.points[mesh.regular_faces.ravel()],
                                             np.arange(3 * mesh.n_cells).reshape(-1, 3))
    with pytest.warns(UserWarning, match=r"only 0\.0% of the fits are valid: the surface may be split into islands"):
        pvrelief.analyze(pvrelief.decompose(islands), scales=(7, 11), directions=4, backend="numpy")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a good mesh: no word
        pvrelief.analyze(pvrelief.decompose(mesh), scales=(7, 11), directions=4, backend="numpy")


@pytest.mark.parametrize("suffix", [".obj", ".vtp"])
def test_a_face_index_out_of_range_is_one_line(capsys, tmp_path, suffix):
    mesh = pv.Plane(i_resolution=4, j_resolution=4).triangulate()
    path = tmp_path / f"bad{suffix}"
    if suffix == ".obj":
        write_obj(path, mesh, textured=False, extra_face="f 1 2 99\n")
    else:
        pv.PolyData(np.asarray(mesh.points), faces=np.r_[mesh.faces, [3, 0, 1, 99]]).save(path)
    code, out, err = run(capsys, "render", path, "-o", tmp_path / "o.png", *FAST)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "refers to point 9" in err and "Traceback" not in err
    with pytest.raises(ValueError, match="refers to point 99"):  # the API too, for a mesh made in memory
        pvrelief.decompose(pv.PolyData(np.asarray(mesh.points), faces=np.r_[mesh.faces, [3, 0, 1, 99]]))


def test_vtk_log_lines_never_reach_stderr(tmp_path):
    """VTK logs "bad X server connection" (then renders through EGL) when DISPLAY names no server."""
    env = {**os.environ, "DISPLAY": ":987"}
    result = subprocess.run([sys.executable, "-m", "pvrelief", "demo", "--resolution", "64", "-q", "-o",
                             str(tmp_path / "d.png")], capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


# -- coordinates and heights ----------------------------------------------------------------------


def georeferenced_patch(offset):
    """A mm-scale bumpy patch (60 x 60 points, 1 mm apart) placed at ``offset`` metres."""
    y, x = np.mgrid[0:60, 0:60] * 1e-3
    z = 2e-4 * np.sin(x / 3e-3) * np.cos(y / 4e-3)
    patch = pv.StructuredGrid(x, y, z).extract_surface(algorithm="dataset_surface").triangulate()
    patch.points = np.asarray(patch.points, dtype=np.float64) + offset
    patch.point_data["relief_height"] = z.ravel(order="F").copy()
    return patch


@pytest.mark.parametrize("backend", BACKENDS)
def test_georeferenced_mesh_gives_the_fits_it_gives_at_the_origin(backend):
    near = pvrelief.analyze(georeferenced_patch([0.0, 0.0, 0.0]), scales=(7, 11), directions=4, backend=backend)
    far = pvrelief.analyze(georeferenced_patch([5e5, 4e6, 100.0]), scales=(7, 11), directions=4, backend=backend)
    assert valid_share(near) > 0.85
    assert valid_share(far) == pytest.approx(valid_share(near), abs=0.005)
    a, b = np.asarray(near["relief_fits"]), np.asarray(far["relief_fits"])
    both = np.isfinite(a) & np.isfinite(b)
    eta = np.s_[4::5]  # the fit quality: scale-free, compares across positions directly
    assert np.quantile(np.abs(a[:, eta] - b[:, eta])[both[:, eta]], 0.99) < 1e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_heights_beyond_float32_are_refused_and_below_agree(backend):
    y, x = np.mgrid[0:48, 0:48]
    z = np.sin(x / 4.0) + 0.3 * np.cos(y / 5.0)
    with pytest.raises(ValueError, match="rescale the heights"):
        pvrelief.analyze(pvrelief.height_field(z * 1e36), scales=(7, 11), directions=4, backend=backend)
    small = pvrelief.analyze(pvrelief.height_field(z), scales=(7, 11), directions=4, backend=backend)
    large = pvrelief.analyze(pvrelief.height_field(z * 1e29), scales=(7, 11), directions=4, backend=backend)
    np.testing.assert_array_equal(np.isfinite(small["relief_fits"]), np.isfinite(large["relief_fits"]))


# -- pictures that would show nothing -------------------------------------------------------------


@pytest.mark.parametrize("case, needle", [
    ("one pixel", "only 1 of 4,096 points hold data"),
    ("two rows", "the height field is 2 x 64 cells"),
    ("sliver", "times longer than wide"),
])
def test_a_picture_with_little_to_show_says_why(capsys, tmp_path, case, needle):
    z = np.sin(np.arange(64) / 4.0)[None, :] * np.ones((64, 1))
    if case == "one pixel":
        z = np.full((64, 64), -9999.0)
        z[30, 30] = 5.0
        path = tmp_path / "one.tif"
        import tifffile

        tifffile.imwrite(path, z.astype(np.float32), extratags=[(42113, 2, 0, "-9999", False)])
    elif case == "two rows":
        path = tmp_path / "two.npy"
        np.save(path, z[:2])
    else:
        sliver = pv.Plane(i_size=1.0, j_size=1e-4, i_resolution=200, j_resolution=1).triangulate()
        sliver.points[:, 2] += 1e-5 * np.sin(np.asarray(sliver.points)[:, 0] * 50)
        path = tmp_path / "sliver.ply"
        sliver.save(path)
    cell = ["--cell-size", 1] if path.suffix == ".tif" else []  # a TIFF without georeferencing
    code, out, err = run(capsys, "render", path, "-o", tmp_path / "o.png", "--size", 200, 100, *cell, *FAST)
    assert "pvrelief: warning: " in err and needle in err
    if case == "one pixel":  # then nothing can be drawn: refused, after the warning that says why
        assert code == 2 and err.strip().splitlines()[-1].startswith("pvrelief: error: nothing to draw"), err
    else:
        assert code == 0, err


def mixed_ply(path, faces, *, flags=False):
    """A binary PLY of a 4 x 4 grid of points and ``faces`` (lists of any length), each face with a flag byte
    before and after its list when ``flags``."""
    points = np.array([(i, j, 0.0) for j in range(4) for i in range(4)], "<f4")
    face_props = ("property uchar before\nproperty list uchar int vertex_indices\nproperty uchar after\n"
                  if flags else "property list uchar int vertex_indices\n")
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex 16\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {len(faces)}\n{face_props}end_header\n")
    body = bytearray(points.tobytes())
    for k, face in enumerate(faces):
        record = bytes([len(face)]) + np.asarray(face, "<i4").tobytes()
        body += bytes([k % 251]) + record + bytes([7]) if flags else record
    path.write_bytes(head.encode() + bytes(body))
    return path


@pytest.mark.parametrize("flags", [False, True])
def test_faces_of_several_lengths_are_read_in_runs_as_vtk_reads_them(tmp_path, flags):
    """Runs of triangles and quads (a cut scan), lone ones between, and a line that is not a face."""
    quad, tri = [0, 1, 5, 4], [1, 2, 6]
    faces = [tri] * 300 + [quad] * 2 + [tri] + [quad] + [[2, 3]] + [tri] * 700 + [[5, 6, 10, 9, 4]] + [quad] * 40
    path = mixed_ply(tmp_path / "mixed.ply", faces, flags=flags)
    ours = read_ply(path)
    expected = [x for face in faces if len(face) >= 3 for x in (len(face), *face)]
    np.testing.assert_array_equal(ours.faces, expected)
    if not flags:  # VTK's reader (which keeps the line as a polygon) agrees on the faces
        faces = [face for face in faces if len(face) >= 3]
        np.testing.assert_array_equal(read_ply(mixed_ply(path, faces)).faces, pv.read(path).faces)


def test_faces_in_runs_out_of_range_or_cut_short_are_named(tmp_path):
    faces = [[0, 1, 5]] * 10 + [[0, 1, 5, 99]] + [[0, 1, 5]] * 10
    with pytest.raises(ValueError, match="refers to vertex 99"):
        read_ply(mixed_ply(tmp_path / "range.ply", faces))
    path = mixed_ply(tmp_path / "short.ply", [[0, 1, 5]] * 10 + [[0, 1, 5, 4]] * 10)
    path.write_bytes(path.read_bytes()[:-6])
    with pytest.raises(ValueError, match="short.ply.*truncated or corrupt"):
        read_ply(path)


def test_faces_of_fewer_than_three_vertices_are_skipped_with_a_warning(tmp_path):
    path = tmp_path / "short.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 3\nproperty list uchar int vertex_indices\nend_header\n"
                    "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n2 0 3\n")
    with pytest.warns(RuntimeWarning, match="1 face records of fewer than 3 vertices skipped"):
        mesh = read_ply(path)
    assert mesh.n_cells == 2
