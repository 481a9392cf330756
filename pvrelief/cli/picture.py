"""The pictures of ``render`` and ``demo``: the first-look camera and the offscreen render."""

from __future__ import annotations

import warnings

import numpy as np

from pvrelief import params

VIEWS = ("auto", "+x", "-x", "+y", "-y", "+z", "-z", "iso")
# The longer side of a picture when --size is not given; the other follows the object.
DEFAULT_LONG_SIDE = 1200
# A mesh whose thinnest extent is below this fraction of the middle one is a
# slab (a tablet, a terrain patch) and is seen face on.
FLAT_RATIO = 0.35


def auto_view(surface, grid: bool):
    """(camera side, up axis) as unit vectors for a first look at ``surface``.

    A height field, or a mesh much thinner along one axis than the others, is
    seen face on, from the side its normals point to, with the longer side
    across the picture. A bulky mesh (a bust) stands on its longest axis and is
    seen along the middle one, from the side its surface centroid leans to:
    the front of a bust (face, ears, ornaments) carries more surface than its
    back, which is often smooth or cut flat.
    """
    if grid:
        return np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    lo, hi = np.array(surface.bounds).reshape(3, 2).T
    extent = hi - lo
    thin, middle, longest = np.argsort(extent, kind="stable")
    axes = np.eye(3)
    cells = surface.compute_cell_sizes(length=False, volume=False)
    area = np.abs(np.asarray(cells["Area"]))
    centres = np.asarray(surface.cell_centers().points)
    if extent[thin] < FLAT_RATIO * extent[middle]:
        normals = np.asarray(surface.cell_normals)
        side = np.sign((area[:, None] * normals).sum(axis=0)[thin]) or 1.0
        return side * axes[thin], axes[middle]
    centroid = (area[:, None] * centres).sum(axis=0) / max(area.sum(), 1e-300)
    offset = centroid[middle] - 0.5 * (lo[middle] + hi[middle])
    side = np.sign(offset) or 1.0
    return side * axes[middle], axes[longest]


def view_vectors(view, surface, grid):
    if view == "auto":
        return auto_view(surface, grid)
    if view == "iso":
        return np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0), np.array([0.0, 0.0, 1.0])
    axis = "xyz".index(view[1])
    side = np.zeros(3)
    side[axis] = 1.0 if view[0] == "+" else -1.0
    # Up: z when looking sideways, y when looking along z (the conventions of scans and maps).
    return side, np.eye(3)[2 if axis != 2 else 1]


def frame(points, side, up, size):
    """Parallel camera fitting ``points`` seen from ``side``; the picture size if ``size`` is None."""
    right = np.cross(up, side)
    right /= np.linalg.norm(right)
    up = np.cross(side, right)
    u, v, w = points @ right, points @ up, points @ side
    width, height = np.ptp(u), np.ptp(v)
    ratio = max(width, height) / max(min(width, height), 1e-300)
    if ratio > 20:
        warnings.warn(f"the surface is {ratio:,.0f} times longer than wide: the picture shows a thin strip "
                      "(try --view or --size)", stacklevel=2)
    if size is None:
        aspect = float(np.clip(width / max(height, 1e-300), 0.5, 2.0))
        size = (DEFAULT_LONG_SIDE, round(DEFAULT_LONG_SIDE / aspect)) if aspect >= 1 else (
            round(DEFAULT_LONG_SIDE * aspect), DEFAULT_LONG_SIDE)
    centre = (
        0.5 * (u.min() + u.max()) * right + 0.5 * (v.min() + v.max()) * up + 0.5 * (w.min() + w.max()) * side
    )
    depth = max(np.ptp(w), width, height, 1e-12)
    margin = 1.04
    scale = 0.5 * margin * max(height, width * size[1] / size[0])
    camera = {
        "position": centre + 2.0 * depth * side,
        "focal_point": centre,
        "up": up,
        "parallel_scale": scale,
    }
    return camera, tuple(int(s) for s in size)


def render_picture(dataset, path, *, style=params.STYLE, size=None, view="auto", **shader_params):
    """Render a combined relief dataset offscreen, framed tightly, into ``path``; return the size.

    ``shader_params`` are shading parameters of :func:`pvrelief.add_relief`. A height
    field with missing cells is drawn without them on a transparent background
    (in a .png), so that cells without data are transparent, not invented. A
    height field seen from straight above in a lit-sphere style is drawn per
    pixel without VTK (:mod:`pvrelief.shading.topdown`: the same picture,
    without rasterising two triangles per cell); everything else by VTK.
    """
    from pvrelief.shading.surface import is_height_field
    from pvrelief.shading.topdown import TOP_DOWN_STYLES

    if is_height_field(dataset) and view in ("auto", "+z") and style in TOP_DOWN_STYLES and set(shader_params) <= {
        "lambda_", "enhancement"}:
        return _render_top_down(dataset, path, style=style, size=size, **shader_params)

    import pyvista as pv

    from pvrelief.safeio import atomic_output
    from pvrelief.shading import add_relief
    from pvrelief.shading.surface import relief_surface

    surface = relief_surface(dataset)
    side, up = view_vectors(view, surface, isinstance(dataset, pv.ImageData))
    camera, size = frame(np.asarray(surface.points, dtype=np.float64), side, up, size)
    plotter = pv.Plotter(off_screen=True, window_size=list(size))
    try:
        plotter.background_color = "white"
        add_relief(plotter, dataset, style=style, reset_camera=False, **shader_params)
        plotter.enable_parallel_projection()
        plotter.camera.position = camera["position"]
        plotter.camera.focal_point = camera["focal_point"]
        plotter.camera.up = camera["up"]
        plotter.camera.parallel_scale = camera["parallel_scale"]
        plotter.reset_camera_clipping_range()
        holes = isinstance(dataset, pv.ImageData) and "relief_valid" in dataset.point_data and \
            not np.all(dataset.point_data["relief_valid"])
        with atomic_output(path) as partial:  # no truncated picture if interrupted
            plotter.screenshot(str(partial), transparent_background=bool(holes))
    finally:
        plotter.close()
    return size


def _render_top_down(dataset, path, *, style, size, **shader_params):
    """``render_picture`` of a height field seen from +z (+y up), framed as VTK's camera would be."""
    from pathlib import Path

    from PIL import Image

    from pvrelief.safeio import atomic_output
    from pvrelief.shading.surface import height_field_surface
    from pvrelief.shading.topdown import top_down_picture

    points, _ = height_field_surface(dataset)
    corners = np.array(np.meshgrid(*zip(points.min(axis=0), points.max(axis=0)))).reshape(3, -1).T
    side, up = view_vectors("+z", None, True)
    camera, size = frame(corners, side, up, size)
    holes = "relief_valid" in dataset.point_data and not np.all(dataset.point_data["relief_valid"])
    picture = top_down_picture(
        dataset, size=size, centre=camera["focal_point"][:2], parallel_scale=camera["parallel_scale"], style=style,
        transparent_background=bool(holes), **shader_params,
    )
    if Path(path).suffix.lower() in (".jpg", ".jpeg", ".bmp"):
        picture = picture[..., :3]  # no alpha in these formats: holes show the white background
    with atomic_output(path) as partial:  # no truncated picture if interrupted
        Image.fromarray(picture).save(str(partial), compress_level=1)  # (for a PNG) fast, a little larger
    return size
