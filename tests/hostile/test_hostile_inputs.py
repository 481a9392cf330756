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
from numpy.lib import format as npformat

import pvrelief
from pvrelief import cli

FAST = ["--scales", "7", "11", "--directions", "4", "-q"]
SQUARE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)


def run(capsys, *argv):
    code = cli.main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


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
