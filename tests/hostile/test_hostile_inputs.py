"""Hostile input files (issue 26): each refused in one line naming the file, never a crash or a wrong result."""

from __future__ import annotations

import io
import struct
import subprocess
import sys
import zipfile
import zlib

import numpy as np
import pytest
import pyvista as pv
from hostile_helpers import run
from numpy.lib import format as npformat

import pvrelief

FAST = ["--scales", "7", "11", "--directions", "4", "-q"]
SQUARE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)


def one_line_error(capsys, path, tmp_path, needle, command="render"):
    """The CLI on ``path``: exit 2, one line ``pvrelief: error: ...`` naming the file and holding ``needle``."""
    output = tmp_path / ("o.vtp" if command == "analyze" else "o.png")
    code, out, err = run(capsys, command, path, "-o", output, *FAST)
    assert code == 2 and out == "", err
    assert err.count("\n") == 1 and err.startswith("pvrelief: error: "), err
    assert str(path) in err and needle in err, err
    assert not output.exists()
    return err


# -- 5: cells of an unstructured grid pointing outside its points ---------------------------------------


def legacy_grid(path, last_cell):
    path.write_text("# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n"
                    "0 0 0\n1 0 0\n0 1 0\n1 1 0\nCELLS 2 8\n3 0 1 2\n" + last_cell + "\nCELL_TYPES 2\n5\n5\n")
    return path


def test_a_cell_index_too_large_in_a_vtk_grid_is_refused_without_a_crash(tmp_path):
    path = legacy_grid(tmp_path / "big.vtk", "3 0 1 99999999")
    result = subprocess.run([sys.executable, "-m", "pvrelief", "analyze", str(path), "-o", str(tmp_path / "o.vtp"),
                             "-q"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert result.stderr.count("\n") == 1 and "refers to point 99999999" in result.stderr
    assert str(path) in result.stderr


@pytest.mark.parametrize("index", [-3, 7])
def test_a_bad_cell_index_in_a_vtu_is_refused_before_vtk_reads_past_the_points(tmp_path, index):
    path = tmp_path / "bad.vtu"
    pv.UnstructuredGrid(np.array([3, 0, 1, 2, 3, 0, 1, index]), np.array([5, 5], np.uint8), SQUARE).save(path)
    with pytest.raises(ValueError, match=f"bad.vtu.*refers to point {index}, but there are 4 points"):
        pvrelief.read(path)


def test_a_negative_cell_index_in_a_vtk_grid_is_one_line(capsys, tmp_path):
    path = legacy_grid(tmp_path / "neg.vtk", "3 0 1 -5")
    one_line_error(capsys, path, tmp_path, "refers to point -5", command="analyze")


# -- 7: headers claiming more than the file holds ------------------------------------------------------


def npy_bytes(shape, descr="<f8", body=1000):
    stream = io.BytesIO()
    npformat.write_array_header_1_0(stream, {"descr": descr, "fortran_order": False, "shape": shape})
    return stream.getvalue() + b"\0" * body


def png_chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def test_a_small_npy_claiming_a_huge_array_is_refused_before_allocating(capsys, tmp_path):
    path = tmp_path / "huge.npy"
    path.write_bytes(npy_bytes((200000, 200000)))
    with pytest.raises(ValueError, match=r"huge.npy.*200000 x 200000 float64.*more than the file's data can hold"):
        pvrelief.read(path)
    one_line_error(capsys, path, tmp_path, "200000 x 200000")


def test_a_small_npz_claiming_a_huge_array_is_refused_before_allocating(tmp_path):
    path = tmp_path / "huge.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("elevation.npy", npy_bytes((200000, 200000)))
    with pytest.raises(ValueError, match=r"huge.npz.*member 'elevation' claims a 200000 x 200000"):
        pvrelief.read(path)


def test_a_png_declaring_a_huge_image_is_refused_in_one_line(capsys, tmp_path):
    path = tmp_path / "bomb.png"
    header = struct.pack(">IIBBBBB", 60000, 60000, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", header) + png_chunk(b"IDAT", zlib.compress(b"\0" * 999))
                     + png_chunk(b"IEND", b""))
    with pytest.raises(ValueError, match=r"bomb.png.*60000 x 60000 image"):
        pvrelief.read(path)
    one_line_error(capsys, path, tmp_path, "60000 x 60000")


@pytest.mark.parametrize("content", [b"II*\x00" + b"\x00" * 200, b"hello, not an array " * 20])
def test_a_file_named_npy_that_is_not_one_is_called_so(tmp_path, content):
    path = tmp_path / "dem.npy"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=r"dem.npy.*not a NumPy .npy array") as caught:
        pvrelief.read(path)
    assert "pickle" not in str(caught.value)


def test_real_npy_and_npz_still_read(tmp_path):
    elevation = np.arange(20.0).reshape(4, 5)
    np.save(tmp_path / "a.npy", elevation)
    np.savez_compressed(tmp_path / "a.npz", elevation=elevation, dx=2.0, dy=2.0)
    assert pvrelief.read(tmp_path / "a.npy").dimensions == (5, 4, 1)
    assert pvrelief.read(tmp_path / "a.npz").spacing[:2] == (2.0, 2.0)


# -- 16: silent wrong results -------------------------------------------------------------------------------


def geotiff(path, values, dtype="float32"):
    import rasterio
    from affine import Affine

    with rasterio.open(path, "w", driver="GTiff", width=values.shape[1], height=values.shape[0], count=1,
                       dtype=dtype, crs="EPSG:32633", transform=Affine(10, 0, 500000, 0, -10, 4000030)) as f:
        f.write(values.astype(dtype), 1)
    return path


def test_a_complex_geotiff_is_refused_not_cut_to_its_real_part(tmp_path):
    values = np.ones((8, 8)) + 1j * np.arange(64).reshape(8, 8)
    path = geotiff(tmp_path / "c.tif", values, "complex64")
    with pytest.raises(ValueError, match=r"c.tif.*complex"):
        pvrelief.read(path)


ASC_HEADER = "ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\n"


def test_a_malformed_number_in_an_asc_is_named(tmp_path):
    path = tmp_path / "bad.asc"
    path.write_text(ASC_HEADER + "1 2 3\n4 1x1.555 6\n7 8 9\n")
    with pytest.raises(ValueError, match=r"bad.asc.*'1x1.555' on line 7 is not a number"):
        pvrelief.read(path)


@pytest.mark.parametrize("token", ["1.2.3", "1-2", "1e", "--1", "e5", "1e.5"])
def test_numbers_of_a_wrong_form_in_an_asc_are_named(tmp_path, token):
    path = tmp_path / "bad.asc"
    path.write_text(ASC_HEADER + f"1 2 3\n4 5 6\n7 8 {token}\n")
    with pytest.raises(ValueError, match=f"'{token}' on line 8 is not a number"):
        pvrelief.read(path)


def test_good_asc_numbers_of_every_form_read(tmp_path):
    path = tmp_path / "good.asc"
    path.write_text(ASC_HEADER + "NODATA_value -9999\n1 2.5 -3\n+4 .5 6.\r\n1e2 -9999 7.5E-1\n")
    grid = pvrelief.read(path)
    assert np.asarray(grid["relief_valid"]).sum() == 8
    assert 100.0 in np.asarray(grid["relief_height"])


def test_the_transparent_holes_of_a_grey_alpha_png_are_missing(tmp_path):
    import skimage.io

    image = np.zeros((8, 8, 2), np.uint8)
    image[..., 0], image[..., 1] = np.arange(64).reshape(8, 8), 255
    image[2:4, 2:4, 1] = 0
    skimage.io.imsave(tmp_path / "la.png", image, check_contrast=False)
    assert np.asarray(pvrelief.read(tmp_path / "la.png")["relief_valid"]).sum() == 60


PLY_HEAD = ("ply\nformat ascii 1.0\n{comment}element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 2\nproperty list uchar {index} vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n")


def ply(path, faces, n=4, index="int", comment=""):
    path.write_text(PLY_HEAD.format(n=n, index=index, comment=comment) + faces)
    return path


def test_float_face_indices_of_a_ply_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"f.ply.*list of float32; expected integer"):
        pvrelief.read(ply(tmp_path / "f.ply", "3 0 1 2\n3 1 3 2\n", index="float"))
    with pytest.raises(ValueError, match=r"i.ply.*vertex 2.7, not a whole number"):
        pvrelief.read(ply(tmp_path / "i.ply", "3 0 1 2.7\n3 1 3 2\n"))


def test_a_vti_without_any_valid_cell_is_refused(tmp_path):
    elevation = np.random.default_rng(0).random((16, 16))
    grid = pvrelief.height_field(elevation, spacing=1.0, nodata=-1.0)
    grid.point_data["relief_valid"] = np.zeros(grid.n_points, np.uint8)
    grid.save(tmp_path / "blank.vti")
    with pytest.raises(ValueError, match=r"blank.vti.*relief_valid is 0 at every point"):
        pvrelief.read(tmp_path / "blank.vti")


def test_duplicate_faces_are_removed_with_a_warning_that_says_so(tmp_path):
    sphere = pv.Sphere(theta_resolution=16, phi_resolution=16).triangulate()
    faces = sphere.regular_faces
    doubled = pv.PolyData(sphere.points, faces=np.c_[np.full(len(faces) + 5, 3),
                                                      np.vstack([faces, faces[:5, ::-1]])].ravel())
    doubled.save(tmp_path / "dup.vtp")
    with pytest.warns(UserWarning, match="5 duplicate faces"):
        mesh = pvrelief.read(tmp_path / "dup.vtp")
    assert mesh.n_cells == len(faces) and mesh.n_points == sphere.n_points


def test_unused_vertices_are_dropped_so_that_they_do_not_widen_the_frame(tmp_path):
    sphere = pv.Sphere(theta_resolution=16, phi_resolution=16).triangulate()
    stray = np.random.default_rng(1).random((200, 3)) * 100
    mesh = pv.PolyData(np.vstack([sphere.points, stray]), faces=sphere.faces)
    mesh.point_data["tag"] = np.arange(mesh.n_points)
    mesh.save(tmp_path / "stray.vtp")
    back = pvrelief.read(tmp_path / "stray.vtp")
    assert back.n_points == sphere.n_points and back.n_cells == sphere.n_cells
    np.testing.assert_allclose(back.bounds, sphere.bounds, atol=1e-6)
    np.testing.assert_array_equal(back["tag"], np.arange(sphere.n_points))


# -- 18: one line that names the file and the defect --------------------------------------------------------


def test_vtk_reader_errors_reach_stderr_only_as_pvrelief_s_line(tmp_path):
    """PyVista logs VTK's errors on the root logger, which Python prints when nothing is configured (as in the
    CLI's process, not under pytest's log capture)."""
    path = tmp_path / "zero.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    result = subprocess.run([sys.executable, "-m", "pvrelief", "render", str(path), "-o", str(tmp_path / "o.png"),
                             "-q"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("pvrelief: error: "), result.stderr
    assert str(path) in result.stderr and "corrupt" in result.stderr


def test_a_corrupt_stl_is_one_line(capsys, tmp_path):
    stl = tmp_path / "bad.stl"
    stl.write_bytes(b"solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 0\nendsolid\n")
    one_line_error(capsys, stl, tmp_path, "corrupt")


def test_an_infinite_point_is_one_line_naming_the_file(capsys, tmp_path):
    sphere = pv.Sphere().triangulate()
    points = sphere.points.copy()
    points[3] = np.inf
    path = tmp_path / "inf.vtp"
    pv.PolyData(points, faces=sphere.faces).save(path)
    one_line_error(capsys, path, tmp_path, "infinite point coordinates")


def test_a_truncated_binary_stl_is_named(tmp_path):
    path = tmp_path / "cut.stl"
    path.write_bytes(b"\0" * 80 + (1000).to_bytes(4, "little") + b"\1" * 100)
    with pytest.raises(ValueError, match=r"cut.stl.*counts 1,000 triangles"):
        pvrelief.read(path)


def vrt(path, source):
    path.write_text('<VRTDataset rasterXSize="8" rasterYSize="8"><GeoTransform>500000,10,0,4000030,0,-10'
                    '</GeoTransform><VRTRasterBand dataType="Float32" band="1"><SimpleSource><SourceFilename '
                    f'relativeToVRT="1">{source}</SourceFilename><SourceBand>1</SourceBand></SimpleSource>'
                    '</VRTRasterBand></VRTDataset>')
    return path


@pytest.mark.parametrize("case, needle", [("missing", "nothere.tif: No such file"), ("self", "Recursion"),
                                          ("short", "holds 6 cells, fewer than its header's 3 x 3")])
def test_a_failed_gdal_read_says_why(tmp_path, case, needle):
    if case == "short":
        path = tmp_path / "short.asc"
        path.write_text(ASC_HEADER + "1 2 3\n4 5 6\n")
    else:
        path = vrt(tmp_path / f"{case}.vrt", "nothere.tif" if case == "missing" else f"{case}.vrt")
    with pytest.raises(ValueError, match=needle) as caught:
        pvrelief.read(path)
    assert str(path) in str(caught.value) and "previous exception" not in str(caught.value)


def test_a_las_with_its_header_only_is_named(tmp_path):
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales, header.offsets = [0.01] * 3, [0.0] * 3
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.arange(10.0), np.arange(10.0), np.arange(10.0)
    las.write(tmp_path / "ten.las")
    data = (tmp_path / "ten.las").read_bytes()
    (tmp_path / "head.las").write_bytes(data[:int.from_bytes(data[96:100], "little")])
    with pytest.raises(ValueError, match=r"head.las.*holds 0 point records, fewer than its header's 10"):
        pvrelief.read(tmp_path / "head.las")


@pytest.mark.parametrize("case, needle", [
    ("count", "header line 3: element count '1e3' is not a whole number"),
    ("nan", "list length nan, not a whole number"),
])
def test_ply_header_and_list_defects_are_named(tmp_path, case, needle):
    if case == "count":
        path = ply(tmp_path / "c.ply", "3 0 1 2\n3 1 3 2\n", n="1e3")
    else:
        path = ply(tmp_path / "c.ply", "nan 0 1 2\n3 1 3 2\n")
    with pytest.raises(ValueError, match=needle) as caught:
        pvrelief.read(path)
    assert str(path) in str(caught.value)


def test_a_negative_list_length_in_a_binary_ply_is_named(tmp_path):
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list char int vertex_indices\nend_header\n")
    path = tmp_path / "neg.ply"
    path.write_bytes(head.encode() + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<b3i", -3, 0, 1, 2))
    with pytest.raises(ValueError, match=r"neg.ply.*list of length -3"):
        pvrelief.read(path)


def test_end_header_inside_a_comment_is_no_end_of_the_header(tmp_path):
    path = ply(tmp_path / "c.ply", "3 0 1 2\n3 1 3 2\n", comment="comment the end_header line follows\n")
    assert pvrelief.read(path).n_cells == 2


def test_a_vti_transform_of_the_wrong_length_is_named(tmp_path):
    grid = pvrelief.height_field(np.arange(64.0).reshape(8, 8), spacing=1.0)
    grid.field_data["relief_transform"] = np.array([1.0, 2.0])
    grid.save(tmp_path / "aff.vti")
    with pytest.raises(ValueError, match=r"aff.vti.*relief_transform must hold GDAL's 6"):
        pvrelief.read(tmp_path / "aff.vti")


def test_nan_heights_in_a_vti_are_named(tmp_path):
    grid = pv.ImageData(dimensions=(8, 8, 1))
    grid["relief_height"] = np.full(64, np.nan)
    grid.save(tmp_path / "nan.vti")
    with pytest.raises(ValueError, match=r"nan.vti.*finite"):
        pvrelief.read(tmp_path / "nan.vti")
