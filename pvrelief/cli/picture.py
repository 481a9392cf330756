"""The pictures of ``render`` and ``demo``: the offscreen render with the one camera of every picture.

The camera and the light are :mod:`pvrelief.shading.camera`'s, as in
:func:`pvrelief.screenshot`, :func:`pvrelief.shading.api.plot` and the viewer.
"""

from __future__ import annotations


import numpy as np

from pvrelief import params
from pvrelief.cli.options import UsageError
from pvrelief.shading.camera import DEFAULT_LONG_SIDE, VIEWS, frame, view_vectors  # noqa: F401  (the CLI's choices)


def render_picture(dataset, path, *, style=params.STYLE, size=None, view="auto", light=None, background="white",
                   color_by=None, **shader_params):
    """Render a combined relief dataset offscreen, framed tightly, into ``path``; return the size.

    ``shader_params`` are shading parameters of :func:`pvrelief.add_relief`; ``light``
    (azimuth, altitude) the one directional light (:func:`pvrelief.shading.camera.set_light`);
    ``color_by`` a point array (``NAME`` or ``NAME:COMPONENT``) drawn colour-mapped
    with a titled scalar bar instead of the shading. A height
    field with missing cells is drawn without them on a transparent background
    (in a .png), so that cells without data are transparent, not invented. A
    height field seen from straight above in a lit-sphere style is drawn per
    pixel without VTK (:mod:`pvrelief.shading.topdown`: the same picture,
    without rasterising two triangles per cell); everything else by VTK.
    """
    import numpy as np
    from pvrelief.shading.surface import is_height_field
    from pvrelief.shading.topdown import TOP_DOWN_STYLES

    # (the lit-sphere styles ignore the light; a colour map and other backgrounds take VTK's path)
    if is_height_field(dataset) and view in ("auto", "+z") and style in TOP_DOWN_STYLES and set(shader_params) <= {
            "lambda_", "enhancement"} and color_by is None and background == "white":
        return _render_top_down(dataset, path, style=style, size=size, **shader_params)

    import pyvista as pv

    grid = isinstance(dataset, pv.ImageData)
    # cells without data are transparent, not invented
    holes = grid and "relief_valid" in dataset.point_data and not np.all(dataset.point_data["relief_valid"])
    if color_by is None:
        from pvrelief.shading.offscreen import relief_picture

        rgb = (1.0, 1.0, 1.0) if background == "white" else tuple(pv.Color(background).float_rgb)
        picture = relief_picture(dataset, size=size, style=style, view=view, light=light, background=rgb,
                                 transparent=bool(holes), grid=grid, **shader_params)
        save_picture(picture, path)
        return picture.shape[1], picture.shape[0]

    from pvrelief.shading import add_relief
    from pvrelief.shading.surface import relief_surface
    from pvrelief.shading.camera import picture_size, set_camera, set_light

    surface = relief_surface(dataset)
    if size is None:
        size = picture_size(surface.points, *view_vectors(view, surface, grid))
    values = color_by_values(dataset, color_by)
    plotter = pv.Plotter(off_screen=True, window_size=list(size))
    try:
        plotter.background_color = background
        actor = add_relief(plotter, dataset, style=style, reset_camera=False, **shader_params)
        set_camera(plotter, actor.relief_surface, view, grid=grid)
        set_light(plotter, light)
        _add_color_map(plotter, actor, values, color_by, background)
        picture = plotter.screenshot(None, transparent_background=bool(holes), return_img=True)
    finally:
        plotter.close()
    save_picture(picture, path)
    return size


def save_picture(picture, path) -> None:
    """Write an RGB or RGBA uint8 picture (row 0 at the top) to ``path``, whole or not at all."""
    from pathlib import Path

    from PIL import Image

    from pvrelief.safeio import atomic_output

    if Path(path).suffix.lower() in (".jpg", ".jpeg", ".bmp"):
        picture = picture[..., :3]  # no alpha in these formats: holes show the background
    with atomic_output(path) as partial:  # no truncated picture if interrupted
        Image.fromarray(np.asarray(picture)).save(str(partial), compress_level=1)  # (a PNG) fast, a little larger


def color_by_values(dataset, entry):
    """The values of ``entry`` (``NAME`` or ``NAME:COMPONENT``), a point array of ``dataset``, one per point."""
    import numpy as np

    name, _, component = entry.partition(":")
    if name not in dataset.point_data:
        arrays = ", ".join(sorted(dataset.point_data.keys()))
        raise UsageError(f"--color-by: {name!r} is not a point array of the dataset (it has {arrays})")
    values = np.asarray(dataset.point_data[name], dtype=np.float64).reshape(dataset.n_points, -1)
    if component:
        if not component.isdigit() or int(component) >= values.shape[1]:
            raise UsageError(f"--color-by: {name} has components 0 to {values.shape[1] - 1}, got {component!r}")
        return values[:, int(component)]
    if values.shape[1] != 1:
        raise UsageError(f"--color-by: {name} has {values.shape[1]} components: name one, as {name}:0")
    return values[:, 0]


def _add_color_map(plotter, actor, values, entry, background):
    import pyvista as pv

    from pvrelief.shading.colormap import array_title, color_map

    surface = actor.relief_surface
    mesh = pv.PolyData(surface.points, faces=surface.faces)
    mesh.point_data["Normals"] = surface.point_data["Normals"]
    mesh.point_data.active_normals_name = "Normals"
    mesh.point_data["value"] = values
    name, _, component = entry.partition(":")
    title = array_title(f"{name} [{component}]" if component else name)
    cmap, clim = color_map(values)
    text = "black" if sum(pv.Color(background).float_rgb) > 1.5 else "white"
    plotter.add_mesh(mesh, scalars="value", cmap=cmap, clim=clim, reset_camera=False, nan_color="grey",
                     scalar_bar_args={"title": title, "vertical": True, "position_x": 0.86, "position_y": 0.15,
                                      "height": 0.7, "width": 0.06, "color": text, "fmt": "%.3g",
                                      "title_font_size": 16, "label_font_size": 13})
    actor.visibility = False


def _render_top_down(dataset, path, *, style, size, **shader_params):
    """``render_picture`` of a height field seen from +z (+y up), framed as VTK's camera would be."""
    from pvrelief.shading.topdown import top_down_picture

    # seen along z, the heights change neither the framing nor the picture's size
    x0, x1, y0, y1, _, _ = dataset.bounds
    corners = np.array(np.meshgrid([x0, x1], [y0, y1], [0.0])).reshape(3, -1).T
    side, up = view_vectors("+z", None, True)
    camera, size = frame(corners, side, up, size)
    holes = "relief_valid" in dataset.point_data and not np.all(dataset.point_data["relief_valid"])
    picture = top_down_picture(
        dataset, size=size, centre=camera["focal_point"][:2], parallel_scale=camera["parallel_scale"], style=style,
        transparent_background=bool(holes), **shader_params,
    )
    save_picture(picture, path)
    return size
