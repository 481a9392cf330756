"""One tool: the same defaults, camera and colour maps in every entry point."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pyvista as pv

import pvrelief
from pvrelief import cli
from pvrelief.export import save_ply
from pvrelief.pipeline import ReliefFilter
from pvrelief.shading import api
from pvrelief.shading._actor import ReliefActor
from pvrelief.shading.camera import set_camera
from pvrelief.shading.colormap import color_map
from pvrelief.shading.picture import picture, save_picture

ROOT = Path(__file__).resolve().parent.parent


def _default(function, name):
    return inspect.signature(function).parameters[name].default


def test_style_and_shader_defaults_are_one_set():
    from pvrelief.viewer.session import ReliefSession

    styles = {
        "add_relief": _default(api.add_relief, "style"),
        "screenshot": _default(api.screenshot, "style"),
        "plot": _default(api.plot, "style"),
        "ReliefActor": _default(ReliefActor.__init__, "style"),
        "picture": _default(picture, "style"),
        "pvrelief render": cli.build_parser().parse_args(["render", "x.ply"]).style,
        "pvrelief demo": cli.build_parser().parse_args(["demo"]).style,
        "pvrelief analyze (.ply colours)": cli.build_parser().parse_args(["analyze", "x", "-o", "y.ply"]).style,
        "pvrelief render-raster": cli.build_parser().parse_args(["render-raster", "x.tif", "-o", "y.tif"]).style,
        "save_ply": _default(save_ply, "style"),
    }
    assert set(styles.values()) == {"combined"}, styles
    session = ReliefSession(pv.Sphere())
    assert session.params["style"] == "combined"
    args = cli.build_parser().parse_args(["render", "x.ply"])
    actor_defaults = ReliefActor(pvrelief.height_field(np.zeros((4, 4))), style="plain").relief_params
    for name, value in (("lambda_", pvrelief.params.LAMBDA), ("enhancement", pvrelief.params.ENHANCEMENT)):
        assert session.params[name] == getattr(args, name) == actor_defaults[name] == value
    # The combination's defaults: the CLI's and the filter's are combine's own.
    combine = inspect.signature(pvrelief.combine).parameters
    args = cli.build_parser().parse_args(["render", "x.ply"])
    relief_filter = ReliefFilter()
    for name in ("gamma", "beta"):
        assert getattr(args, name) == combine[name].default == getattr(relief_filter, name)
    assert args.scales is None and relief_filter.scales is None and args.scale_lengths == "auto"
    assert relief_filter.scale_lengths == session.analysis_parameters.scale_lengths == "auto"
    # The camera: every picture-making entry point starts from the same named view.
    assert _default(api.screenshot, "camera") == _default(api.plot, "cpos") == "auto"
    assert cli.build_parser().parse_args(["render", "x.ply"]).view == "auto"


def _object_share(image, background=255):
    """The object's bounding box as a share of the picture's width and height."""
    mask = np.any(np.abs(image.astype(int) - background) > 8, axis=-1)
    rows, cols = np.nonzero(mask)
    return (np.ptp(cols) + 1) / image.shape[1], (np.ptp(rows) + 1) / image.shape[0]


def test_screenshot_uses_the_render_camera_and_frames_the_object(bust_relief, tmp_path):
    size = (240, 320)
    shot = pvrelief.screenshot(bust_relief, window_size=size)
    # The command's picture of the same dataset at the same size: the same pixels.
    save_picture(picture(bust_relief, size=size), tmp_path / "render.png")
    import skimage.io

    rendered = skimage.io.imread(tmp_path / "render.png")[..., :3]
    assert np.abs(shot.astype(int) - rendered.astype(int)).max() <= 1
    # The bust fills the picture along its tall side (the margin is 4 %) and is seen from its face
    # (-y): its height (6) across the picture's height, its width (2) across the width.
    width, height = _object_share(shot)
    assert height > 0.9 and 0.4 < width < 0.75
    # PyVista's own camera (looking down an iso diagonal, bounding sphere) leaves it much smaller.
    pyvista_view = pvrelief.screenshot(bust_relief, window_size=size, camera=None)
    assert max(_object_share(pyvista_view)) < 0.8 * height


def test_set_camera_frames_each_subplot():
    plane = pv.Plane(i_size=4, j_size=1, direction=(0, 0, 1)).triangulate()
    plotter = pv.Plotter(off_screen=True, shape=(1, 2), window_size=(400, 100))
    for k in range(2):
        plotter.subplot(0, k)
        plotter.add_mesh(plane, color="black")
        set_camera(plotter, plane)
    image = plotter.screenshot(return_img=True)
    plotter.close()
    for half in (image[:, :200], image[:, 200:]):
        width, height = _object_share(half)
        assert width > 0.9  # the long side across each subplot (not the whole window)


def test_signed_arrays_get_a_centred_diverging_map():
    cmap, (low, high) = color_map(np.r_[np.linspace(-0.2, 0, 50), np.linspace(0, 1.0, 50)])
    assert cmap == "RdBu_r" and low == -high and high >= 0.95
    cmap, (low, high) = color_map(np.linspace(0.2, 1.0, 100))
    assert cmap == "viridis" and 0.2 <= low < high <= 1.0

