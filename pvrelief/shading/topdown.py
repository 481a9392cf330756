"""Pictures of height fields seen from straight above, drawn without VTK.

Seen along ``-z`` with ``+y`` up under a parallel projection, a height field's
picture is its grid resampled: heights move nothing sideways, and view space
is world space. Each pixel takes the vertex terms of the shader
(``glsl/relief_vs_impl.glsl``: the weighted memberships, the accessibility and
radiance-scaling factors, the normal) interpolated linearly over the grid's two
triangles per cell, as the rasteriser does, and then the fragment shading of
``glsl/relief_shade.glsl``: the ``vertex_terms`` and ``fragment`` of
:class:`pvrelief.shading.cells.CellShader`, which shades rasters per cell.
The lit-sphere styles never read the scene's lights, so this is VTK's picture
to within rounding, for a fraction of the time of rasterising two triangles
per cell (the Lambertian styles, lit by VTK's lights, stay with VTK).

The vertex terms are made in NumPy for the grid points under the pixels'
cells only (a picture coarser than its grid skips the rest); the pixels are
shaded on OpenCL (``kernels/litsphere_shade.cl``), or in NumPy on every core, its
reference, where OpenCL is missing: the same picture to one level.
"""

from __future__ import annotations

import numpy as np

from pvrelief import params
from pvrelief._sparse import pool, workers
from pvrelief._validate import check_choice
from pvrelief.shading.cells import _MAX_TERMS, CellShader, on_opencl, run_litsphere_kernel, stacked_terms
from pvrelief.shading.styles import LITSPHERE_STYLES
from pvrelief.shading.surface import (
    check_dataset,
    height_field_heights,
    height_field_normals,
    is_height_field,
    shaded_arrays,
)
from pvrelief.shading.surface import support_length as _support_length

# Pixels shaded at once.
_BLOCK_PIXELS = 32768

#: The styles that :func:`top_down_picture` draws: those whose colour comes from lit-spheres.
TOP_DOWN_STYLES = LITSPHERE_STYLES


def top_down_picture(
    dataset,
    *,
    size,
    centre,
    parallel_scale,
    style=params.STYLE,
    lambda_=params.LAMBDA,
    enhancement=params.ENHANCEMENT,
    background=(1.0, 1.0, 1.0),
    transparent_background=False,
    backend=params.BACKEND,
) -> np.ndarray:
    """Draw a combined height field seen from ``+z`` (``+y`` up, parallel projection): an RGB uint8 picture.

    Parameters
    ----------
    dataset : pyvista.ImageData
        A height field of dimensions ``(nx, ny, 1)``, usually with the arrays of
        :func:`pvrelief.combine` (missing ones shade as the base, as in
        :func:`pvrelief.add_relief`).
    size : tuple of int
        Width and height of the picture in pixels.
    centre : tuple of float
        ``(x, y)`` at the centre of the picture.
    parallel_scale : float
        Half the picture's height in world units (VTK's camera parallel scale).
    style : str, default: "combined"
        One of :data:`TOP_DOWN_STYLES`.
    lambda_, enhancement
        As in :func:`pvrelief.add_relief` (with the default lit-spheres).
    background : tuple of float, default: white
        RGB in ``[0, 1]`` where nothing is drawn: beyond the grid, and in the
        holes that cells with ``relief_valid`` 0 leave (VTK drops the triangles
        touching them).
    transparent_background : bool, default: False
        Add an alpha channel, 0 where nothing is drawn.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        Where the pixels are shaded (``kernels/litsphere_shade.cl``, or NumPy on
        every core): the same picture, to a level of rounding.

    Returns
    -------
    numpy.ndarray
        ``(height, width, 3)`` uint8 (4 with ``transparent_background``), row 0 at the top.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> from pvrelief.shading.topdown import top_down_picture
    >>> grid = pvrelief.height_field(np.zeros((16, 16)))
    >>> top_down_picture(grid, size=(40, 30), centre=(7.5, 7.5), parallel_scale=8.0).shape
    (30, 40, 3)
    """
    check_dataset(dataset)
    if not is_height_field(dataset):
        raise TypeError(f"dataset must be a height field (a 2D pyvista.ImageData), got {type(dataset).__name__}")
    check_choice(style, "style", TOP_DOWN_STYLES)
    check_choice(backend, "backend", params.BACKENDS)
    width, height = (int(s) for s in size)

    nx, ny, _ = dataset.dimensions
    # Pixel centres in grid coordinates; VTK maps the view height 2 * parallel_scale onto the picture's rows.
    pixel = 2.0 * float(parallel_scale) / height
    (ox, oy, _), (dx, dy, _) = dataset.origin, dataset.spacing
    cols = (centre[0] + (np.arange(width) + 0.5 - 0.5 * width) * pixel - ox) / dx
    rows = (centre[1] + (0.5 * height - np.arange(height) - 0.5) * pixel - oy) / dy
    inside_col = np.flatnonzero((cols >= 0) & (cols <= nx - 1))
    inside_row = np.flatnonzero((rows >= 0) & (rows <= ny - 1))
    back = np.round(np.clip(np.asarray(background, dtype=np.float64), 0, 1) * 255.0).astype(np.uint8)
    fx, fy = cols[inside_col], rows[inside_row]
    i0 = np.minimum(np.floor(fx).astype(np.int64), nx - 2)
    j0 = np.minimum(np.floor(fy).astype(np.int64), ny - 2)
    t = (fx - i0).astype(np.float32)
    s = (fy - j0).astype(np.float32)
    if len(inside_col) == 0 or len(inside_row) == 0:  # the grid is out of the picture
        picture = np.zeros((height, width, 4 if transparent_background else 3), dtype=np.uint8)
        picture[..., :3] = back
        return picture
    # The grid's columns and rows that the pixels' cells touch (every one, unless the picture is coarser than
    # the grid): only their points' terms are made. A cell's next column and row stay next to it among them.
    used_cols, used_rows = (np.unique(np.concatenate([k, k + 1])) for k in (i0, j0))
    i0, j0 = np.searchsorted(used_cols, i0), np.searchsorted(used_rows, j0)
    points = (used_rows[:, None] * nx + used_cols[None, :]).ravel()
    if len(points) == nx * ny:
        points = slice(None)
    nx = len(used_cols)

    # The vertex terms, as relief_vs_impl.glsl computes them per point (the lit-sphere styles shade with the
    # detail normals, so relief_normal is not read), in float32 as the GPU does.
    heights = height_field_heights(dataset)
    detail = height_field_normals(dataset, heights, rows=points)
    arrays = shaded_arrays(dataset, detail, names=("relief_membership", "relief_alpha", "relief_visibility",
                                                   "relief_curvature"), rows=points)
    (x0, x1, y0, y1, _, _), z = dataset.bounds, (heights.min(), heights.max())
    length = _support_length(dataset, float(np.linalg.norm([x1 - x0, y1 - y0, z[1] - z[0]])))
    shader = CellShader(style=style, support_length=length, lambda_=lambda_, enhancement=enhancement)
    # (used points, channels), row after row of the grid; the channels of the optional terms (-1: none)
    terms, optional = stacked_terms(shader.vertex_terms({**arrays, "relief_detail_normal": detail.astype(np.float32)}))
    holes = "relief_valid" in dataset.point_data and not np.all(dataset.point_data["relief_valid"])
    if holes:  # a pixel is drawn where its triangle's three corners are valid
        valid = np.asarray(dataset.point_data["relief_valid"]).ravel()[points]
        terms = np.concatenate([terms, (valid != 0).astype(np.float32)[:, None]], axis=1)
    optional.append(terms.shape[1] - 1 if holes else -1)
    shader.textures()  # made once, before the threads share the shader
    if on_opencl(backend) and len(shader.textures()) == 1 and terms.shape[1] <= _MAX_TERMS:
        pixel_cells = []
        for inside, count, cell, place in ((inside_col, width, i0, t), (inside_row, height, j0, s)):
            cells, places = np.full(count, -1, np.int32), np.zeros(count, np.float32)  # -1: beyond the grid
            cells[inside], places[inside] = cell, place
            pixel_cells.append((cells, places))
        return _opencl_picture(terms, optional, nx, *pixel_cells, shader.textures()[0], back, transparent_background)
    picture = np.zeros((height, width, 4 if transparent_background else 3), dtype=np.uint8)
    picture[..., :3] = back
    window = picture[inside_row[0] : inside_row[-1] + 1, inside_col[0] : inside_col[-1] + 1]
    # A few rows at a time: the temporaries stay in the cache. The blocks are shaded on every core (NumPy releases
    # the GIL in their passes), each into its own rows.
    block = max(1, _BLOCK_PIXELS // len(i0))
    t = t[None, :]

    def shade(first):
        lower_left = j0[first : first + block, None] * nx + i0[None, :]  # a: the cell's lower left corner
        s_rows = s[first : first + block, None]
        # The cell's triangles (a, b, c) where t >= s and (a, c, d) where t < s, b and d its lower right and
        # upper left corners: either is a + u (p - a) + v (c - p), with p, u, v = b, t, s or d, s, t.
        lower = t >= s_rows
        u, v = np.where(lower, t, s_rows)[..., None], np.where(lower, s_rows, t)[..., None]
        a = terms.take(lower_left, axis=0)
        p = terms.take(np.where(lower, lower_left + 1, lower_left + nx), axis=0)
        c = terms.take(lower_left + (nx + 1), axis=0)
        value = a + u * (p - a) + v * (c - p)
        fragments = {"normals": value[..., 0:3], "weights": value[..., 3:6]}
        for name, channel in zip(("exp_minus_sigma", "access"), optional):
            if channel >= 0:
                fragments[name] = value[..., channel]
        rgb = np.round(shader.fragment(fragments) * 255.0).astype(np.uint8)
        if holes:
            drawn = np.minimum(np.minimum(a[..., -1], p[..., -1]), c[..., -1]) > 0
            rgb[~drawn] = back
        window[first : first + block, :, :3] = rgb
        if transparent_background:
            window[first : first + block, :, 3] = 255 if not holes else np.where(drawn, 255, 0)

    starts = range(0, len(j0), block)
    parts = workers()  # one run of blocks per core: each thread's temporaries reused block after block
    list(pool().map(lambda k: [shade(first) for first in starts[k::parts]], range(parts)))
    return picture


def _opencl_picture(terms, optional, nx, columns, rows, texture, back, alpha) -> np.ndarray:
    """The picture shaded on OpenCL (``kernels/litsphere_shade.cl``): ``(rows, cols, 3 or 4)`` uint8.

    ``terms``: the vertex terms (:func:`~pvrelief.shading.cells.stacked_terms`), then the valid flag if there are
    holes;
    ``optional``: the channels of ``exp_minus_sigma``, ``access`` and the valid flag, -1 for none;
    ``columns`` and ``rows``: each pixel column's (row's) cell, -1 beyond the grid, and place in it.
    """
    (i0, t), (j0, s) = columns, rows
    pixels = np.empty((len(j0), len(i0), 4 if alpha else 3), dtype=np.uint8)
    run_litsphere_kernel("top_down", (len(i0), len(j0)), terms, optional, texture,
                         [np.int32(nx), i0, t, j0, s, *(np.uint8(b) for b in back), np.int32(pixels.shape[2]),
                          np.int32(len(i0)), np.int32(len(j0))], pixels)
    return pixels
