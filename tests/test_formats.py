"""The format table: a format registered in it alone is read by pvrelief.read, the tiled reader and the CLI."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import cli, formats
from pvrelief.raster.georeference import RasterInfo


def read_toy(path, *, spacing=None):
    """A toy raster: heights as text, cells of 2."""
    return np.loadtxt(path, ndmin=2), 2.0, None, None


def open_toy(path, *, spacing=None):
    return np.loadtxt(path, ndmin=2), RasterInfo((2.0, 2.0)), (False, False)


TOY = formats.Format("toy heights", (".toy",), formats.RASTER, read_toy, open_toy)


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """A 24 x 20 ``.toy`` file (a ridge along y), its format registered in the table and nowhere else."""
    monkeypatch.setattr(formats, "FORMATS", formats.FORMATS + (TOY,))
    heights = np.tile(np.maximum(0.0, 4.0 - np.abs(np.arange(20.0) - 10.0)), (24, 1))
    path = tmp_path / "inputs" / "ridge.toy"
    path.parent.mkdir()
    np.savetxt(path, heights)
    return path, heights


def test_read_takes_a_format_of_the_table(toy):
    path, heights = toy
    grid = pvrelief.read(path)
    assert isinstance(grid, pv.ImageData)
    assert grid.dimensions == (20, 24, 1) and grid.spacing[:2] == (2.0, 2.0)
    # north up: the file's first row lies at the largest y
    np.testing.assert_array_equal(np.asarray(grid["relief_height"]).reshape(24, 20), heights[::-1])


def test_the_tiled_reader_takes_a_format_of_the_table(toy):
    from pvrelief.tiled.io import open_raster_source

    path, heights = toy
    source = open_raster_source(path)
    assert source.shape == heights.shape and source.info.spacing == (2.0, 2.0)
    np.testing.assert_array_equal(source.read(), heights)
    np.testing.assert_array_equal(source.lazy(8).compute(), heights)


def test_the_cli_renders_a_folder_holding_a_format_of_the_table(toy, tmp_path, capsys):
    path, _ = toy
    out = tmp_path / "pictures"
    out.mkdir()
    code = cli.main(["render", str(path.parent), "-o", str(out), "--size", "32", "32", "--scales", "5", "7",
                     "--directions", "4", "--backend", "numpy", "-q"])
    assert code == 0, capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["ridge-relief.png"]


def test_the_cli_knows_a_format_of_the_table_as_a_raster(toy, tmp_path, capsys):
    path, _ = toy
    code = cli.main(["analyze", str(path), "-o", str(tmp_path / "ridge.vtp"), "-q"])
    assert code == 2
    assert "is a raster" in capsys.readouterr().err


def test_each_suffix_is_registered_once():
    for wanted in ("read", "open"):
        rows = [f for f in formats.FORMATS if getattr(f, wanted) is not None]
        suffixes = [s for f in rows for s in f.suffixes]
        assert len(suffixes) == len(set(suffixes)), wanted
