"""Height fields drawn from straight above without VTK: the same pictures as VTK's in the lit-sphere styles."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief._opencl import opencl_available
from pvrelief.shading.picture import picture as render
from pvrelief.shading.topdown import TOP_DOWN_STYLES, top_down_picture


@pytest.fixture(scope="module")
def relief():
    """A combined height field with crests, troughs, pits and noise: every shading term varies."""
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:50, 0:70]
    z = 3.0 * np.sin(x / 5.0) * np.cos(y / 7.0) + rng.normal(0.0, 0.15, x.shape)
    grid = pvrelief.height_field(z, spacing=0.5)
    return pvrelief.combine(pvrelief.analyze(grid, scales=(5, 9), directions=4, backend="numpy"), backend="numpy")


def _vtk_picture(dataset, size, centre, parallel_scale, style, **params):
    camera = pv.Camera()
    camera.position = (centre[0], centre[1], 100.0)
    camera.focal_point = (centre[0], centre[1], 0.0)
    camera.up = (0.0, 1.0, 0.0)
    camera.enable_parallel_projection()
    camera.parallel_scale = parallel_scale
    return pvrelief.screenshot(dataset, style=style, window_size=size, camera=camera, **params)


def _inside(a, b):
    """Both pictures without the grid's outline (VTK anti-aliases it) and the white margin around it."""
    drawn = ~((a == 255).all(-1) & (b == 255).all(-1))
    rows, cols = np.flatnonzero(drawn.any(1)), np.flatnonzero(drawn.any(0))
    window = (slice(rows[0] + 1, rows[-1]), slice(cols[0] + 1, cols[-1]))
    return a[window].astype(int), b[window].astype(int)


@pytest.mark.parametrize("style", TOP_DOWN_STYLES)
@pytest.mark.parametrize("params", [{}, {"lambda_": 3.0, "enhancement": 2.0}])
def test_top_down_picture_is_vtk_picture(relief, style, params):
    size, centre, scale = (180, 130), (17.0, 12.5), 13.5  # the grid spans x 0..34.5, y 0..24.5
    ours = top_down_picture(relief, size=size, centre=centre, parallel_scale=scale, style=style, **params)
    theirs = _vtk_picture(relief, size, centre, scale, style, **params)
    assert ours.shape == theirs.shape == (130, 180, 3)
    a, b = _inside(ours, theirs)
    assert a.size > 0.6 * ours.size  # the grid fills most of the picture, and not a white one
    assert a.std() > 15  # a picture with contrast, so that agreement means something
    difference = np.abs(a - b)  # rounding, and the GPU's 8-bit texture filtering amplified by radiance scaling
    assert difference.mean() < 2.0
    assert np.percentile(difference, 99) <= 20  # a quarter-pixel shift gives a mean of 5, a 99th percentile of 36


@pytest.mark.parametrize("backend", ["numpy", pytest.param("opencl", marks=pytest.mark.skipif(
    not opencl_available(), reason="no OpenCL"))])
def test_a_picture_coarser_than_its_grid_shades_the_nodes_under_its_pixels(relief, backend):
    # pixels of 3 cells, their centres on every third node: each pixel is that node's shading (one column and
    # row in three is touched by no pixel's cell, and their terms are not made)
    from pvrelief.shading.cells import SHADING_INPUTS, shade_cells
    from pvrelief.shading.surface import support_length

    pixel, (width, height) = 1.5, (24, 17)  # the nodes of columns 0, 3, ..., 69 and rows 0, 3, ..., 48
    centre = ((width / 2 - 0.5) * pixel, (height / 2 - 0.5) * pixel)
    ours = top_down_picture(relief, size=(width, height), centre=centre, parallel_scale=height * pixel / 2,
                            backend=backend)
    nodes = (3 * np.arange(height)[::-1, None]) * 70 + 3 * np.arange(width)[None, :]  # picture rows run down
    products = {name: np.asarray(relief.point_data[name])[nodes] for name in SHADING_INPUTS
                if name in relief.point_data}
    x0, x1, y0, y1, _, _ = relief.bounds
    z = np.asarray(relief.point_data["relief_height"])
    length = support_length(relief, float(np.linalg.norm([x1 - x0, y1 - y0, np.ptp(z)])))
    expected = np.round(shade_cells(products, support_length=length) * 255).astype(int)
    assert expected.std() > 15
    difference = np.abs(ours.astype(int) - expected)  # float32 terms against float64 ones
    assert difference.max() <= 2 and difference.mean() < 0.1


def test_a_grid_beyond_the_picture_leaves_only_the_background(relief):
    out = top_down_picture(relief, size=(30, 20), centre=(500.0, 500.0), parallel_scale=5.0,
                           transparent_background=True)
    assert (out[..., :3] == 255).all() and (out[..., 3] == 0).all()


def test_top_down_picture_off_centre_leaves_the_background(relief):
    ours = top_down_picture(relief, size=(100, 100), centre=(34.5, 24.5), parallel_scale=10.0, style="features")
    theirs = _vtk_picture(relief, (100, 100), (34.5, 24.5), 10.0, "features")
    assert (ours[:40, :] == 255).all() and (ours[:, 60:] == 255).all()  # beyond the grid's corner: white
    a, b = _inside(ours, theirs)
    assert np.abs(a - b).mean() < 2.0


def test_the_picture_of_a_height_field_frames_and_shades_as_vtk(relief):
    picture = render(relief, style="combined", size=(200, 120))
    assert picture.shape == (120, 200, 3)
    # Framed tightly: the longer relative side (here the 24.5 high y extent against 120 rows) with a 4% margin.
    scale = 0.5 * 1.04 * max(24.5, 34.5 * 120 / 200)
    theirs = _vtk_picture(relief, (200, 120), (17.25, 12.25), scale, "combined")
    a, b = _inside(picture, theirs)
    assert a.shape == b.shape and a.size > 0.5 * picture.size
    assert np.abs(a - b).mean() < 2.0


def test_holes_of_missing_cells_are_vtk_holes(relief):
    holed = relief.copy()
    valid = np.ones((50, 70), dtype=np.uint8)
    valid[20:30, 30:45] = 0
    holed.point_data["relief_valid"] = valid.ravel()
    size, centre, scale = (180, 130), (17.0, 12.5), 13.5
    ours = top_down_picture(holed, size=size, centre=centre, parallel_scale=scale, transparent_background=True)
    camera = pv.Camera()
    camera.position, camera.focal_point, camera.up = (*centre, 100.0), (*centre, 0.0), (0.0, 1.0, 0.0)
    camera.enable_parallel_projection()
    camera.parallel_scale = scale
    theirs = pvrelief.screenshot(holed, style="combined", window_size=size, camera=camera)
    hole = ours[..., 3] == 0
    assert ours.shape == (130, 180, 4)
    assert hole[65, 90] and not hole[20, 20]  # the hole's centre (x 17, y 12.5), and data outside it
    white = (theirs == 255).all(-1)[10:-10, 10:-10]  # inside the grid's outline
    inner = hole[10:-10, 10:-10]
    assert abs(int(inner.sum()) - int(white.sum())) < 0.1 * white.sum()  # VTK's hole, to its anti-aliased outline
    assert (inner == white).mean() > 0.99
    assert (ours[hole][:, :3] == 255).all()


def test_top_down_picture_rejects_what_it_cannot_draw(relief):
    with pytest.raises(ValueError, match="style"):
        top_down_picture(relief, size=(10, 10), centre=(0, 0), parallel_scale=1.0, style="plain")
    with pytest.raises(TypeError, match="height field"):
        top_down_picture(pv.Sphere(), size=(10, 10), centre=(0, 0), parallel_scale=1.0)


@pytest.mark.skipif(not opencl_available(), reason="no OpenCL")
@pytest.mark.parametrize("style", TOP_DOWN_STYLES)
@pytest.mark.parametrize("params", [{}, {"lambda_": 3.0, "enhancement": 2.0}, {"lambda_": 0.0, "enhancement": 0.0}])
def test_the_opencl_pixels_are_the_numpy_ones(relief, style, params):
    holed = relief.copy()
    valid = np.ones((50, 70), dtype=np.uint8)
    valid[20:30, 30:45] = 0
    holed.point_data["relief_valid"] = valid.ravel()
    for dataset, transparent in ((relief, False), (holed, True)):
        # off-centre: the window of drawn pixels is not the picture, and the background shows
        frame = dict(size=(190, 140), centre=(20.0, 10.0), parallel_scale=15.0, style=style,
                     transparent_background=transparent, **params)
        numpy = top_down_picture(dataset, backend="numpy", **frame)
        device = top_down_picture(dataset, backend="opencl", **frame)
        assert numpy.shape == device.shape == (140, 190, 4 if transparent else 3)
        assert numpy.std() > 15 and (numpy[..., :3] == 255).all(-1).mean() > 0.1  # shaded, and with background
        difference = np.abs(numpy.astype(int) - device.astype(int))
        assert difference.max() <= 1 and (difference > 0).mean() < 1e-3  # float32 against float64 rounding
    with pytest.raises(ValueError, match="backend"):
        top_down_picture(relief, size=(10, 10), centre=(0, 0), parallel_scale=1.0, backend="cuda")
