"""One picture of a relief dataset, drawn the cheapest way that gives it: per cell, by VTK alone, or by a plotter.

:func:`picture` is the one entry of ``pvrelief render``, ``demo`` and
:func:`pvrelief.screenshot`; it chooses

- the per-cell shading (:mod:`pvrelief.shading.topdown`) for a height field
  seen from straight above in a lit-sphere style: the same picture, without
  rasterising two triangles per cell;
- VTK alone (:mod:`pvrelief.shading.offscreen`) for every other shaded
  picture: pixel for pixel a ``pyvista.Plotter``'s, without importing PyVista's
  plotting and Matplotlib;
- a ``pyvista.Plotter`` for a colour map of an array (``color_by``), which
  needs its scalar bar.

The camera and the light are :mod:`pvrelief.shading.camera`'s everywhere. A
height field with missing cells is drawn without them on a transparent
background, so that cells without data are transparent, not invented.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pvrelief import params
from pvrelief.safeio import atomic_output
from pvrelief.shading.camera import frame, picture_size, set_camera, set_light, view_vectors
from pvrelief.shading.styles import check_style
from pvrelief.shading.surface import check_dataset, ensure_combined, is_height_field, relief_surface
from pvrelief.shading.texels import is_textured
from pvrelief.shading.topdown import TOP_DOWN_STYLES, top_down_picture

__all__ = ["color_by_values", "drawn_top_down", "picture", "save_picture"]


def picture(dataset, *, style=params.STYLE, size=None, view="auto", light=None, background="white", color_by=None,
            **shader_params) -> np.ndarray:
    """The picture of a relief dataset, framed tightly: ``(rows, cols, 3)`` uint8, RGBA where it has holes.

    Parameters
    ----------
    dataset : pyvista.PolyData or pyvista.ImageData
        A relief dataset (combined first if it is not: see :func:`pvrelief.add_relief`).
    style : str, default: "combined"
        One of :data:`pvrelief.shading.styles.STYLES`.
    size : tuple of int, optional
        ``(width, height)`` in pixels; default: the long side
        :data:`pvrelief.shading.camera.DEFAULT_LONG_SIDE`, the other after the object.
    view : str, default: "auto"
        One of :data:`pvrelief.shading.camera.VIEWS`.
    light : tuple of float, optional
        ``(azimuth, altitude)`` of one light fixed to the camera; default VTK's light kit.
    background : color, default: "white"
    color_by : str, optional
        A point array, ``NAME`` or ``NAME:COMPONENT``, drawn colour-mapped with a
        titled scalar bar instead of the shading.
    **shader_params
        The shading parameters of :func:`pvrelief.add_relief`.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> from pvrelief.shading.picture import picture
    >>> y, x = np.mgrid[0:32, 0:48] * 0.1
    >>> grid = pvrelief.height_field(0.05 * np.sin(3 * x), spacing=0.1)
    >>> picture(grid, style="plain", size=(120, 80)).shape
    (80, 120, 3)
    """
    check_dataset(dataset)
    check_style(style)
    if size is not None:
        size = params.check_picture_size(size)
    if style != "plain":
        dataset = ensure_combined(dataset)
    grid = is_height_field(dataset)
    # cells without data are transparent, not invented
    holes = grid and "relief_valid" in dataset.point_data and not np.all(dataset.point_data["relief_valid"])
    if color_by is not None and is_textured(dataset):
        raise ValueError("color_by: a textured relief holds its arrays as texture maps, not point arrays; write them "
                         "as images with pvrelief.displacement.save_texture_maps")
    if color_by is not None:
        return _color_mapped(dataset, color_by, size=size, style=style, view=view, light=light,
                             background=background, grid=grid, holes=holes, **shader_params)
    if grid and drawn_top_down(style=style, view=view, background=background) and \
            set(shader_params) <= {"lambda_", "enhancement"}:
        return _top_down(dataset, style=style, size=size, holes=holes, **shader_params)
    from pvrelief.shading.offscreen import relief_picture  # VTK's rendering modules, loaded to draw

    rgb = (1.0, 1.0, 1.0) if background == "white" else _rgb(background)
    return relief_picture(dataset, size=size, style=style, view=view, light=light, background=rgb,
                          transparent=bool(holes), grid=grid, **shader_params)


def drawn_top_down(*, style, view, background="white", color_by=None) -> bool:
    """Whether :func:`picture` draws a height field per pixel (:mod:`pvrelief.shading.topdown`), without VTK:
    seen from above in a lit-sphere style (which ignores the light), on white (other backgrounds take VTK's
    path), not colour-mapped."""
    return color_by is None and view in ("auto", "+z") and style in TOP_DOWN_STYLES and background == "white"


#: The picture files that :func:`save_picture` writes.
PICTURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


def check_picture_path(path, name="path") -> None:
    """Refuse a picture path whose suffix is not one of :data:`PICTURE_SUFFIXES` (before anything is drawn)."""
    if Path(path).suffix.lower() not in PICTURE_SUFFIXES:
        raise ValueError(f"{name}: the picture must be a .png, .jpg, .tif or .bmp file, got {str(path)!r}")


def save_picture(picture, path) -> None:
    """Write an RGB or RGBA uint8 picture (row 0 at the top) to ``path``, whole or not at all."""
    check_picture_path(path)
    suffix = Path(path).suffix.lower()
    picture = np.asarray(picture)
    if suffix in (".jpg", ".jpeg", ".bmp"):
        picture = picture[..., :3]  # no alpha in these formats: holes show the background
    with atomic_output(path) as partial:  # no truncated picture if interrupted
        if suffix == ".png" and picture.dtype == np.uint8 and picture.ndim == 3 and picture.shape[2] in (3, 4):
            _write_png(picture, partial)
        else:
            from PIL import Image

            Image.fromarray(picture).save(str(partial), compress_level=1)  # (a PNG) fast, a little larger


def _write_png(picture: np.ndarray, path) -> None:
    """Write the PNG file of an RGB or RGBA uint8 picture: every row but the first filtered by its difference to
    the one above ("Up"), deflated at level 1 (:func:`_deflate`). Twice as fast as Pillow's adaptive filters at its
    level 1 (a tenth of a second for 1200 x 1200 pixels on one core), and 1-3% larger."""
    import struct
    import zlib

    height, width, channels = picture.shape
    rows = np.ascontiguousarray(picture).reshape(height, width * channels)
    filtered = np.empty((height, width * channels + 1), dtype=np.uint8)
    filtered[:, 0] = 2  # Up
    filtered[0, 0] = 0  # (None: no row above)
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # modulo 256, as PNG's filters are

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 6 if channels == 4 else 2, 0, 0, 0)  # 8 bits, RGB(A)
    with open(path, "wb") as stream:
        stream.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", _deflate(filtered.data))
                     + chunk(b"IEND", b""))


# Data above this many bytes is deflated in two pieces at once.
_TWO_PIECES = 1 << 20


def _deflate(data) -> bytes:
    """The zlib stream of ``data`` (bytes-like) at level 1; above a megabyte its two halves are deflated on two
    threads (zlib releases the GIL), each a run of raw deflate blocks, the first ended by a sync flush (byte-aligned,
    not final) so that the second follows it in one stream (the second cannot refer back into the first: a few bytes
    more)."""
    import struct
    import zlib

    from pvrelief._sparse import pool, workers

    data = memoryview(data).cast("B")
    if len(data) <= _TWO_PIECES or workers() < 2:
        return zlib.compress(data, 1)

    def raw(piece, last):
        deflater = zlib.compressobj(1, zlib.DEFLATED, -15)  # -15: raw deflate, no header of its own
        return deflater.compress(piece) + deflater.flush(zlib.Z_FINISH if last else zlib.Z_SYNC_FLUSH)

    half = len(data) // 2
    first = pool().submit(raw, data[:half], False)
    second = raw(data[half:], True)
    # zlib's header for level 1 (deflate, 32 KB window, "fastest"), then the Adler-32 of the whole data
    return b"\x78\x01" + first.result() + second + struct.pack(">I", zlib.adler32(data) & 0xFFFFFFFF)


def color_by_values(dataset, entry) -> np.ndarray:
    """The values of ``entry`` (``NAME`` or ``NAME:COMPONENT``), a point array of ``dataset``, one per point."""
    name, _, component = entry.partition(":")
    if name not in dataset.point_data:
        arrays = ", ".join(sorted(dataset.point_data.keys()))
        raise ValueError(f"color_by: {name!r} is not a point array of the dataset (it has {arrays})")
    values = np.asarray(dataset.point_data[name], dtype=np.float64).reshape(dataset.n_points, -1)
    if component:
        if not component.isdigit() or int(component) >= values.shape[1]:
            raise ValueError(f"color_by: {name} has components 0 to {values.shape[1] - 1}, got {component!r}")
        return values[:, int(component)]
    if values.shape[1] != 1:
        raise ValueError(f"color_by: {name} has {values.shape[1]} components: name one, as {name}:0")
    return values[:, 0]


def _rgb(color) -> tuple[float, float, float]:
    import pyvista as pv  # its colour names

    return tuple(pv.Color(color).float_rgb)


def _top_down(dataset, *, style, size, holes, **shader_params) -> np.ndarray:
    """A height field seen from +z (+y up), framed as VTK's camera would be, shaded per cell."""
    # seen along z, the heights change neither the framing nor the picture's size
    x0, x1, y0, y1, _, _ = dataset.bounds
    corners = np.array(np.meshgrid([x0, x1], [y0, y1], [0.0])).reshape(3, -1).T
    side, up = view_vectors("+z", None, True)
    camera, size = frame(corners, side, up, size)
    return top_down_picture(
        dataset, size=size, centre=camera["focal_point"][:2], parallel_scale=camera["parallel_scale"], style=style,
        transparent_background=bool(holes), **shader_params,
    )


def _color_mapped(dataset, entry, *, size, style, view, light, background, grid, holes, **shader_params):
    """The picture of a ``pyvista.Plotter`` drawing ``entry``'s values colour-mapped, with a titled scalar bar."""
    import pyvista as pv  # PyVista's plotting and VTK's rendering: loaded only for a colour map

    from pvrelief.shading._actor import ReliefActor
    from pvrelief.shading.colormap import array_title, color_map

    values = color_by_values(dataset, entry)
    surface = relief_surface(dataset)
    if size is None:
        size = picture_size(surface.points, *view_vectors(view, surface, grid))
    plotter = pv.Plotter(off_screen=True, window_size=list(size))
    try:
        plotter.background_color = background
        actor = ReliefActor(dataset, style=style, **shader_params)
        plotter.add_actor(actor, reset_camera=False)
        set_camera(plotter, actor.relief_surface, view, grid=grid)
        set_light(plotter, light)
        drawn = actor.relief_surface
        mesh = pv.PolyData(drawn.points, faces=drawn.faces)
        mesh.point_data["Normals"] = drawn.point_data["Normals"]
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
        return plotter.screenshot(None, transparent_background=bool(holes), return_img=True)
    finally:
        plotter.close()
