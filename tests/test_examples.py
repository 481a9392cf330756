"""The scripts and the notebook in examples/ run headless on small inputs and make what they promise."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture
def small(monkeypatch, tmp_path):
    """Run in an empty folder, with the examples' small-input switch on."""
    monkeypatch.setenv("PVRELIEF_EXAMPLE_SMALL", "1")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_script(name, monkeypatch, *args):
    path = EXAMPLES / name
    monkeypatch.setattr(sys, "argv", [str(path), *args])
    return runpy.run_path(str(path), run_name="__main__")


def read_png(path):
    import skimage.io

    return skimage.io.imread(path)[..., :3]


def test_filter_chain(small, monkeypatch):
    run_script("filter_chain.py", monkeypatch)
    image = read_png(small / "filter_chain.png")
    assert image.shape == (300, 600, 3)
    # Four subplots, each with the tablet in it: none is blank.
    for quarter in (image[:150, :300], image[:150, 300:], image[150:, :300], image[150:, 300:]):
        assert quarter.std() > 10


def test_vtk_pipeline(small, monkeypatch, capsys):
    run_script("vtk_pipeline.py", monkeypatch)
    out = capsys.readouterr().out
    assert "combination only" in out
    saved = pv.read(small / "tablet_relief.vtp")
    membership = saved["relief_membership"]
    np.testing.assert_allclose(membership.sum(axis=1), 1.0, atol=1e-4)
    # The letters are grooves: more concave than the rest of the tablet.
    letters = saved["inscription"] == 1
    assert membership[letters, 2].mean() > membership[~letters, 2].mean() + 0.1


def test_vtk_pipeline_reads_a_file(small, monkeypatch):
    import pvrelief

    pvrelief.datasets.load_tablet(resolution=48).save(small / "in.vtp")
    run_script("vtk_pipeline.py", monkeypatch, str(small / "in.vtp"))
    assert "relief_fits" in pv.read(small / "in_relief.vtp").point_data


def test_dem(small, monkeypatch):
    run_script("dem.py", monkeypatch)
    image = read_png(small / "dem.png")
    assert image.shape == (300, 600, 3)
    assert image[:, :300].std() > 10 and image[:, 300:].std() > 10


def test_notebook_is_nbformat4_and_kept_without_outputs():
    """The notebook's format; tests/test_jupyter.py runs it in a kernel."""
    notebook = json.loads((EXAMPLES / "relief_tablet.ipynb").read_text())
    assert notebook["nbformat"] == 4 and isinstance(notebook["cells"], list)
    for cell in notebook["cells"]:
        assert cell["cell_type"] in ("markdown", "code") and isinstance(cell["source"], list)
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and "execution_count" in cell


def test_animate_deformation(small, monkeypatch):
    from PIL import Image

    run_script("animate_deformation.py", monkeypatch, "--frames", "5", "--png-folder", "frames")
    with Image.open(small / "deformation.gif") as gif:
        assert gif.n_frames == 5
    frames = [read_png(small / "frames" / f"frame-{k:03d}.png").astype(np.int16) for k in range(5)]
    assert frames[0].shape == (240, 320, 3) and frames[0].std() > 10
    # flat, rolled up half a turn, flat again: the last frame is the first, the middle one is not
    assert np.abs(frames[4] - frames[0]).max(axis=2).mean() < 0.5
    assert np.abs(frames[2] - frames[0]).max(axis=2).mean() > 10


def test_displacement(small, monkeypatch, capsys):
    """The inscribed column: a coarse base and its displacement map, analysed per texel, pictures and files."""
    run_script("displacement.py", monkeypatch)
    out = capsys.readouterr().out
    assert "base triangles" in out
    whole, closeup = read_png(small / "column-relief.png"), read_png(small / "column-closeup.png")
    assert whole.shape == (300, 450, 3) and whole.std() > 20
    assert closeup.shape == (300, 600, 3) and closeup[:, 300:].std() > 10
    maps = json.loads((small / "column-maps" / "column-textures.json").read_text())
    assert set(maps["maps"]) >= {"color", "membership", "normal", "visibility", "curvature"}
    assert (small / "column.glb").read_bytes()[:4] == b"glTF"
    assert "map_Kd column-color.png" in (small / "column.mtl").read_text()


def test_point_cloud(small, monkeypatch, capsys):
    """The tablet sampled as points without normals, meshed on reading: its picture and memberships are the mesh's."""
    pytest.importorskip("open3d", reason="the points extra (pip install 'pvrelief[points]') is not installed")
    run_script("point_cloud.py", monkeypatch)
    out = capsys.readouterr().out
    difference = float(out.split("memberships ")[1].split()[0])
    assert difference < 0.1  # issue 25's bound for scans sampled as points
    assert (small / "tablet-points.xyz").stat().st_size > 0
    image = read_png(small / "point_cloud.png").astype(np.float64)
    assert image.shape == (300, 800, 3)
    mesh, points = image[:, :400], image[:, 400:]
    assert mesh.std() > 10 and points.std() > 10
    # the same tablet, framed alike: the two pictures differ far less than either differs from a blank one
    assert np.abs(mesh - points).mean() < 0.5 * np.abs(mesh - 255).mean()
