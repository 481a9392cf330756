"""The styles, defined once: the GLSL shader and the per-cell NumPy shading give the same pixels."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import pvrelief
from pvrelief import params
from pvrelief.shading.styles import STYLES, effects

cell_shading = pytest.importorskip("pvrelief.shading.cells")

BLOCK = 8  # cells per block: the arrays are constant over each block
PX = 10  # pixels per cell
LIGHT = (300.0, 50.0)  # azimuth, altitude of the one directional light


def blocks():
    """Per-block values of every shaded array: memberships, alpha, visibility, curvature, tilted enhanced normals."""
    rng = np.random.default_rng(12)
    n = 7
    membership = rng.dirichlet(np.ones(3), n)
    alpha = np.linspace(0.0, 1.0, n)
    visibility = np.linspace(0.8, 1.0, n)[::-1]
    curvature = np.linspace(-0.6, 0.6, n)
    tilt = np.c_[rng.uniform(-0.5, 0.5, (n, 2)), np.ones(n)]
    normal = tilt / np.linalg.norm(tilt, axis=1, keepdims=True)
    return {"relief_membership": membership, "relief_alpha": alpha, "relief_visibility": visibility,
            "relief_curvature": curvature, "relief_normal": normal}


def flat_relief(values):
    """A flat height field of blocks along x, each carrying one block's values."""
    n = len(values["relief_alpha"])
    nx, ny = n * BLOCK + 1, BLOCK + 1
    grid = pvrelief.height_field(np.zeros((ny, nx)))
    block = np.minimum(np.arange(nx) // BLOCK, n - 1)[None, :].repeat(ny, 0).ravel()
    for name, per_block in values.items():
        grid.point_data[name] = np.asarray(per_block, np.float32)[block]
    grid.field_data["relief_scales"] = np.array([9], np.int32)
    grid.field_data["relief_spacing"] = np.array([0.5])  # support length (9 - 1) * 0.5 = 4
    return grid, n


def render_blocks(grid, n, style):
    width, height = n * BLOCK * PX, BLOCK * PX
    plotter = pv.Plotter(off_screen=True, window_size=(width, height), lighting="none")
    az, alt = np.radians(LIGHT)
    towards = (np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt))
    plotter.add_light(pv.Light(position=towards, focal_point=(0, 0, 0), light_type="scene light"))
    try:
        pvrelief.add_relief(plotter, grid, style=style)
        plotter.enable_parallel_projection()
        centre = (n * BLOCK / 2, BLOCK / 2, 0.0)
        plotter.camera.focal_point = centre
        plotter.camera.position = (centre[0], centre[1], 100.0)
        plotter.camera.up = (0.0, 1.0, 0.0)
        plotter.camera.parallel_scale = BLOCK / 2
        plotter.reset_camera_clipping_range()
        plotter.render()
        image = plotter.screenshot(return_img=True).astype(float)
    finally:
        plotter.close()
    # the centre pixel of each block (its triangles' corners all carry the block's values)
    row, cols = height // 2, (np.arange(n) * BLOCK + BLOCK // 2) * PX
    return image[row, cols]


@pytest.mark.parametrize("style", list(STYLES))
def test_glsl_and_numpy_shading_give_the_same_pixels(style):
    values = blocks()
    grid, n = flat_relief(values)
    shader = render_blocks(grid, n, style)
    cells = {**values, "relief_detail_normal": np.tile([0.0, 0.0, 1.0], (n, 1))}
    numpy = cell_shading.shade_cells(cells, style=style, support_length=4.0, light=LIGHT) * 255.0
    # 8-bit pictures and textures: a level or two apart at most
    np.testing.assert_allclose(shader, numpy, atol=3.0, err_msg=style)
    # and the blocks differ where the style reads a varying array: the test can fail
    if style != "plain":
        assert np.ptp(numpy, axis=0).max() > 20


def test_effects_follow_the_style_table():
    for name, style in STYLES.items():
        on = effects(name)
        assert on["litsphere"] == (style.reflectance == "litsphere")
        assert on["accessibility"] == style.accessibility and on["radiance"] == style.radiance
        assert on["lambda_"] == (params.LAMBDA if style.accessibility else 0.0)
    assert not effects("combined", lambda_=0.0)["accessibility"]
    assert effects("plain", normals="enhanced")["normals"] == "enhanced"


def one_cell():
    return {"relief_membership": np.array([[0.2, 0.6, 0.2]]), "relief_alpha": np.array([0.5]),
            "relief_visibility": np.array([0.9]), "relief_curvature": np.array([0.1]),
            "relief_normal": np.array([[0.0, 0.0, 1.0]]), "relief_detail_normal": np.array([[0.0, 0.0, 1.0]])}


def test_one_colour_check_for_the_vtk_and_the_per_cell_pictures():
    # a colour name, as add_relief takes it, is taken by the per-cell shading too (render-raster, the PLY export)
    tan = cell_shading.shade_cells(one_cell(), style="plain", support_length=1.0, base_color="tan", light=(0, 90))
    rgb = cell_shading.shade_cells(one_cell(), style="plain", support_length=1.0, base_color=(210, 180, 140),
                                   light=(0, 90))
    np.testing.assert_allclose(tan, rgb)
    np.testing.assert_allclose(tan[0], np.array([210, 180, 140]) / 255, atol=1e-6)  # overhead light on a flat cell
    grid = pvrelief.height_field(np.zeros((8, 8)))
    for shade in (lambda color: cell_shading.CellShader(style="plain", support_length=1.0, base_color=color),
                  lambda color: pvrelief.add_relief(pv.Plotter(off_screen=True), grid, style="plain",
                                                    base_color=color)):
        with pytest.raises(ValueError, match="base_color must be a colour"):
            shade("no such colour")
        with pytest.raises(ValueError, match="base_color must be a colour"):
            shade((1.5, 0, 0))


def test_one_style_check_for_every_picture():
    grid = pvrelief.height_field(np.zeros((8, 8)))
    for shade in (lambda: cell_shading.shade_cells(one_cell(), style="comic", support_length=1.0),
                  lambda: pvrelief.add_relief(pv.Plotter(off_screen=True), grid, style="comic")):
        with pytest.raises(ValueError, match="style must be one of 'combined', 'features'"):
            shade()
