"""The built-in samples: the engraved tablet and matplotlib's Jacksboro DEM."""

import numpy as np
import pytest
import pyvista as pv
from scipy import ndimage

import pvrelief
from pvrelief import datasets

NX, NY = 128, 64  # small: the tests need a tablet, not the demo's detail


@pytest.fixture(scope="module")
def tablet():
    return datasets.load_tablet(resolution=(NX, NY))


def grid(mesh, name):
    return np.asarray(mesh[name]).reshape(NY, NX)


def test_tablet_is_deterministic(tablet):
    again = datasets.load_tablet(resolution=(NX, NY))
    np.testing.assert_array_equal(again.points, tablet.points)
    np.testing.assert_array_equal(again.faces, tablet.faces)
    for name in ("relief_height", "relief_base_normal", "inscription"):
        np.testing.assert_array_equal(again[name], tablet[name])
    other = datasets.load_tablet(resolution=(NX, NY), seed=7)
    assert not np.allclose(other["relief_height"], tablet["relief_height"])


def test_tablet_is_a_relief_dataset(tablet):
    assert isinstance(tablet, pv.PolyData)
    assert tablet.n_points == NX * NY
    assert tablet.n_cells == 2 * (NX - 1) * (NY - 1) and tablet.is_all_triangles
    heights = tablet["relief_height"]
    assert heights.shape == (NX * NY,) and np.all(np.isfinite(heights))
    normals = tablet["relief_base_normal"]
    assert normals.shape == (NX * NY, 3) and normals.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-6)
    # The stored normals are the base mesh's own, pointing out of the face (+z).
    geometric = tablet.compute_normals(point_normals=True, cell_normals=False, auto_orient_normals=False)
    assert np.min(np.sum(geometric["Normals"] * normals, axis=1)) > 0.999
    assert np.all(normals[:, 2] > 0.98)
    # A gently curved slab: 60 x 30 cm, bent by a few centimetres.
    xmin, xmax, ymin, ymax, zmin, zmax = tablet.bounds
    assert 55 < xmax - xmin < 60 and ymax - ymin == pytest.approx(30.0)
    assert 1.0 < zmax - zmin < 5.0


def test_detailed_tablet_is_the_displaced_base(tablet):
    detailed = datasets.load_tablet(resolution=(NX, NY), detailed=True)
    assert not [name for name in detailed.point_data.keys() if name.startswith("relief_")]
    expected = tablet.points + tablet["relief_height"][:, None] * tablet["relief_base_normal"]
    np.testing.assert_allclose(detailed.points, expected, atol=1e-5)
    np.testing.assert_array_equal(detailed.faces, tablet.faces)
    np.testing.assert_array_equal(detailed["inscription"], tablet["inscription"])


def test_the_inscription_is_cut_into_the_stone(tablet):
    heights, cut = grid(tablet, "relief_height"), grid(tablet, "inscription").astype(bool)
    assert 0.03 < cut.mean() < 0.3  # letters cover part of the face, not all of it
    # Compared with the stone just around the letters, the cuts lie deeper by
    # about the groove depth (more than the weathering, less than the cap).
    ring = ndimage.binary_dilation(cut, iterations=3) & ~cut
    contrast = heights[ring].mean() - heights[cut].mean()
    assert 0.15 < contrast < datasets.GROOVE_MAX_DEPTH


def test_the_inscription_follows_the_text():
    # Two lines, the second one shorter, both inside the face.
    two_lines = datasets.load_tablet(resolution=(NX, NY), text="VENI VIDI\nVICI")
    cut = grid(two_lines, "inscription").astype(bool)
    rows = np.flatnonzero(cut.any(axis=1))
    top, bottom = cut[NY // 2 :], cut[: NY // 2]  # row 0 is the smallest y
    width = lambda part: np.ptp(np.flatnonzero(part.any(axis=0)))  # noqa: E731
    assert top.any() and bottom.any() and width(bottom) < 0.7 * width(top)
    assert rows.min() > 0 and rows.max() < NY - 1


def test_letter_holes_stay_stone():
    # An "O": cut ring, uncut centre (the outlines are filled even-odd).
    o = datasets.load_tablet(resolution=(NX, NY), text="O")
    cut = grid(o, "inscription").astype(bool)
    assert not cut[NY // 2, NX // 2]
    labels, n = ndimage.label(~cut)
    assert n == 2  # the stone outside and the counter inside
    assert grid(o, "relief_height")[NY // 2, NX // 2] > grid(o, "relief_height")[cut].mean() + 0.15


def test_tablet_does_not_depend_on_the_resolution():
    # The noise lives on lattices fixed on the stone: a finer mesh samples the same tablet.
    coarse = datasets.load_tablet(resolution=(65, 33))["relief_height"].reshape(33, 65)
    fine = datasets.load_tablet(resolution=(129, 65))["relief_height"].reshape(65, 129)[::2, ::2]
    assert np.corrcoef(coarse.ravel(), fine.ravel())[0, 1] > 0.95


def test_tablet_resolution_forms():
    assert datasets.load_tablet(resolution=41).n_points == 41 * 21
    assert datasets.load_tablet(resolution=(40, 30)).n_points == 1200


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"resolution": 8}, ValueError),
        ({"resolution": (64, 2)}, ValueError),
        ({"resolution": (64.0, 32)}, TypeError),
        ({"resolution": "high"}, TypeError),
        ({"text": ""}, ValueError),
        ({"text": 42}, TypeError),
        ({"seed": 1.5}, TypeError),
    ],
)
def test_tablet_bad_arguments(kwargs, error):
    with pytest.raises(error, match=next(iter(kwargs))):
        datasets.load_tablet(**kwargs)


def test_jacksboro():
    from matplotlib import cbook

    dem = datasets.load_jacksboro()
    assert isinstance(dem, pv.ImageData)
    assert dem.dimensions == (403, 344, 1)
    dx, dy, _ = dem.spacing
    # 3 arc-seconds at 36.6 degrees north: about 74.5 m east-west, 92.5 m north-south.
    assert dx == pytest.approx(74.5, rel=0.01) and dy == pytest.approx(92.5, rel=0.01)
    heights = dem["relief_height"].reshape(344, 403)
    assert heights.min() == 236 and heights.max() == 1076
    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as data:
        elevation = data["elevation"]
    # The file's first row is the northern edge: it is the last row, the largest y.
    np.testing.assert_array_equal(heights[-1], elevation[0])
    np.testing.assert_array_equal(heights, elevation[::-1])


def test_datasets_are_exported():
    assert pvrelief.datasets.load_tablet is datasets.load_tablet
