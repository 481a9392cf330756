"""The relief analysis of a displacement map, per texel.

The displaced surface is ``b(x) + d(x) n(x)``: ``b`` the base mesh (its flat
triangles), ``n`` its normals interpolated over them, ``d`` the displacement
map read at the point's texture coordinates (Blender's Displace modifier along
the normal: ``d = (value - midlevel) * strength``). It is analysed as a dense
mesh at the texture's resolution (:func:`displaced_surface`): each base
triangle cut into ``k x k`` triangles (:class:`~pvrelief.displacement.lattice.Lattice`),
``k`` chosen so that a fine edge spans at most a texel of the texture, and
that mesh is one surface across the atlas' seams (its points are made from the
base's positions, not from its texture coordinates). The slices of
:func:`pvrelief.analyze` walk on it, so that lengths are measured on the
surface, and its results are read back at every texel centre
(:func:`pvrelief.displacement.atlas.texel_map`): texture maps of the
memberships, curvatures, visibility and normals, which
:func:`pvrelief.add_relief` shades per pixel through the base's texture
coordinates.
"""

from __future__ import annotations

import warnings

import numpy as np
import pyvista as pv

from pvrelief import params, workflow
from pvrelief._mesh import vertex_normals_of
from pvrelief._progress import check_progress
from pvrelief.displacement.atlas import Atlas, atlas_of, sample_bilinear, texel_coordinates, texel_map
from pvrelief.displacement.images import check_midlevel, check_strength, displacement_heights, read_displacement
from pvrelief.displacement.lattice import Lattice
from pvrelief.shading.texels import TEXELS_MASK, TEXELS_SHAPE, texel_field_name

#: The most points of the dense mesh the analysis makes; beyond it, fewer points than texels (with a warning).
MAX_FINE_POINTS = 6_000_000
#: The texels of the gutter around each chart (as a baker's margin): filtered and mipmapped lookups at a chart's
#: border read the surface there, not the background.
PADDING = 8
#: Arrays of the analysis that are no texture (the fits are dropped; a tangent frame means nothing per texel).
_NOT_TEXTURES = ("relief_fits", "relief_frame")


def displaced_surface(base, displacement, *, strength=1.0, midlevel=0.5, oversampling=1.0, name="base"):
    """The displaced surface as a dense relief mesh, and what makes it: ``(mesh, atlas, lattice, values)``.

    ``mesh`` is a ``pyvista.PolyData`` of the base cut into ``k x k`` triangles per
    base triangle, with ``relief_height`` (the displacement, read bilinearly at
    each point's texture coordinates and averaged over the sides of a seam) and
    ``relief_base_normal`` (the base's vertex normals interpolated): what
    :func:`pvrelief.analyze` takes. See :func:`analyze_texels` for the arguments.
    """
    values, normalized = read_displacement(displacement)
    strength = check_strength(strength)
    midlevel = check_midlevel(midlevel, normalized)
    oversampling = params.check_non_negative(oversampling, "oversampling")
    if not oversampling > 0:
        raise ValueError(f"oversampling must be > 0, got {oversampling}")
    heights = displacement_heights(values, strength=strength, midlevel=midlevel)
    atlas = atlas_of(base, name)
    k = _lattice_steps(atlas, values.shape, oversampling)
    lattice = Lattice(atlas.surface_triangles, len(atlas.surface_points), k=k)
    bary = lattice.barycentric()  # (L, 3)
    surface_tris = atlas.surface_triangles
    slot = lattice.first_slots()
    t, local = np.divmod(slot, len(bary))
    weights = bary[local]
    points = np.einsum("ic,icd->id", weights, atlas.surface_points[surface_tris[t]])
    normals = np.einsum("ic,icd->id", weights, atlas.normals[surface_tris[t]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    # the height of a point: the map at its texture coordinates, the mean over the sides of a seam
    total = np.zeros(lattice.n_points)
    count = np.zeros(lattice.n_points)
    step = max(1, 1_000_000 // len(bary))
    for first in range(0, len(surface_tris), step):
        rows = slice(first, first + step)
        uv = np.einsum("lc,tcd->tld", bary, atlas.uv[atlas.triangles[rows]])
        total += np.bincount(lattice.index[rows].ravel(), sample_bilinear(heights, uv).ravel(),
                             minlength=lattice.n_points)
        count += np.bincount(lattice.index[rows].ravel(), minlength=lattice.n_points)
    height = total / np.maximum(count, 1)
    mesh = pv.PolyData.from_regular_faces(points, lattice.triangles)
    mesh.point_data["relief_height"] = height
    mesh.point_data["relief_base_normal"] = normals
    mesh.point_data["relief_detail_normal"] = smooth_detail_normals(points, lattice.triangles, height, normals)
    return mesh, atlas, lattice, values


def analyze_texels(base, displacement, *, strength=1.0, midlevel=0.5, analysis=None, combination=None,
                   backend=params.BACKEND, oversampling=1.0, padding=PADDING, progress_bar=False, progress=None,
                   **parameters):
    """Analyse a base mesh with a displacement map per texel: the relief as texture maps over the base.

    Parameters
    ----------
    base : pyvista.PolyData
        The base mesh with texture coordinates (its active ones, or a point
        array ``TCoords``, ``TEXCOORD_0``, ...) in ``[0, 1]``, the charts not
        overlapping; points split along the atlas' seams (as VTK's OBJ reader
        gives them, or :func:`pvrelief.io.read_textured_mesh`) or not.
        Polygons are triangulated.
    displacement : str, os.PathLike or numpy.ndarray
        The displacement image: an 8- or 16-bit ``.png``, a ``.tif`` or an
        OpenEXR ``.exr`` file, grey, row 0 at the top (``v = 1``), or its
        values as an array (:func:`pvrelief.displacement.read_displacement`).
    strength : float, default: 1.0
        Blender's Displace *Strength*: the displacement is
        ``(value - midlevel) * strength`` along the base normal, in the mesh's
        unit (values in ``[0, 1]`` for an integer image).
    midlevel : float, default: 0.5
        Blender's *Midlevel*: the value of no displacement (0 for a float
        EXR or TIFF baked around zero); in ``[0, 1]`` for an integer image.
    analysis, combination, **parameters
        The parameters of :func:`pvrelief.workflow.relief` (``scale_lengths``,
        ``directions``, ``vertical_scale``, ``scale_weights``,
        ``feature_filter``, ...): lengths on the surface, in the mesh's unit;
        ``"auto"`` gives a mesh's (fractions of its bounding-box diagonal).
        ``relief_scale`` does not apply (the map's heights are the relief).
    backend : {"auto", "opencl", "numpy"}, default: "auto"
    oversampling : float, default: 1.0
        Points of the dense mesh per texel along a line: 1 gives about one
        point per texel.
    padding : int, default: 8
        Texels of gutter filled around each chart.
    progress_bar, progress
        As :func:`pvrelief.workflow.relief`.

    Returns
    -------
    pyvista.PolyData
        The base mesh as drawn (a point per position and texture coordinate),
        with ``TCoords``, its ``Normals``, and the texture maps as field
        arrays ``relief_texels_<name>`` (``relief_texels_membership``,
        ``relief_texels_visibility``, ``relief_texels_curvature``,
        ``relief_texels_detail_normal``, ...: every point array of
        :func:`pvrelief.combine`, one row per texel, row by row from the top of
        the picture), ``relief_texels_shape`` (rows, cols),
        ``relief_texels_mask`` (2 in a chart, 1 in its gutter, 0 elsewhere)
        and the analysis' field arrays. :func:`texel_maps` gives the maps as
        images; :func:`pvrelief.add_relief`, :func:`pvrelief.screenshot` and
        ``pvrelief render`` shade it per pixel.

    Examples
    --------
    >>> import numpy as np, pyvista as pv
    >>> from pvrelief.displacement import analyze_texels, texel_maps
    >>> plane = pv.Plane(i_resolution=2, j_resolution=2).triangulate()
    >>> y, x = np.mgrid[0:48, 0:48] / 48
    >>> bumps = 0.5 + 0.5 * np.sin(12 * x) * np.sin(12 * y)
    >>> relief = analyze_texels(plane, bumps, strength=0.02, directions=4, backend="numpy")
    >>> texel_maps(relief)["membership"].shape
    (48, 48, 3)
    """
    check_progress(progress, progress_bar)
    analysis, combination = params.parameters(analysis, combination, **parameters)
    if analysis.relief_scale is not None:
        raise ValueError(f"relief_scale {analysis.relief_scale:g}: a displacement map's heights are the relief "
                         f"already (there is no base to split off)")
    padding = int(params.check_non_negative(padding, "padding"))
    mesh, atlas, lattice, values = displaced_surface(base, displacement, strength=strength, midlevel=midlevel,
                                                     oversampling=oversampling)
    tmap = texel_map(atlas, values.shape, padding=padding)
    relief = workflow.relief(mesh, analysis=analysis, combination=combination, backend=backend,
                             progress_bar=progress_bar, progress=progress, keep_fits=False)
    out = atlas.drawn_mesh()
    rows, cols = values.shape
    held = np.flatnonzero(tmap.triangle.ravel() >= 0)
    fine, weights = lattice.locate(tmap.triangle.ravel()[held], tmap.bary.reshape(-1, 3)[held])
    for name in relief.point_data.keys():
        if not name.startswith("relief_") or name in _NOT_TEXTURES:
            continue
        point_values = np.asarray(relief.point_data[name], np.float64).reshape(relief.n_points, -1)
        texels = np.zeros((rows * cols, point_values.shape[1]), np.float32)
        sampled = np.einsum("tc,tcd->td", weights, point_values[fine])
        if name.endswith("_normal"):
            sampled /= np.maximum(np.linalg.norm(sampled, axis=1, keepdims=True), 1e-30)
        texels[held] = sampled
        out.field_data[texel_field_name(name)] = texels
    out.field_data[TEXELS_SHAPE] = np.array([rows, cols], np.int64)
    out.field_data[TEXELS_MASK] = tmap.mask.ravel()
    for name in relief.field_data.keys():
        out.field_data[name] = relief.field_data[name]
    out.field_data["relief_displacement"] = np.array([check_strength(strength), float(midlevel)])
    out.field_data["relief_texels_lattice"] = np.array([lattice.k, lattice.n_points], np.int64)
    return out


def smooth_detail_normals(points, triangles, height, base_normal) -> np.ndarray:
    """The detail normals of ``points + height * base_normal`` over the smooth base, not over its flat triangles.

    The relief's own turn of the normal (the detailed surface's vertex normal
    less the flat base's, on the same triangles) added to the interpolated base
    normal, ``normalize(n_B + n(b + h n_B) - n(b))``, as a baker's tangent-space
    normals are: the base's facets leave no crease in the shading.
    """
    detail, flat = vertex_normals_of([points + height[:, None] * base_normal, points], triangles)
    return _unit(base_normal + detail - flat)


def _unit(vectors):
    return vectors / np.maximum(np.linalg.norm(vectors, axis=1, keepdims=True), 1e-30)


def texel_maps(textured) -> dict:
    """The texture maps of :func:`analyze_texels` as images ``(rows, cols[, c])``, row 0 at the top, by name.

    The names drop the ``relief_`` prefix (``membership``, ``visibility``,
    ``curvature``, ``detail_normal``, ...); ``mask`` is 2 in a chart, 1 in its
    gutter, 0 elsewhere.
    """
    if TEXELS_SHAPE not in textured.field_data:
        raise ValueError("textured: no texture maps (relief_texels_shape): made by "
                         "pvrelief.displacement.analyze_texels")
    rows, cols = (int(v) for v in np.ravel(textured.field_data[TEXELS_SHAPE]))
    maps = {}
    prefix = texel_field_name("relief_")
    for key in textured.field_data.keys():
        if key.startswith(prefix) and key not in (TEXELS_SHAPE, "relief_texels_lattice"):
            values = np.asarray(textured.field_data[key])
            if values.shape[0] != rows * cols:
                continue
            image = values.reshape(rows, cols, -1)
            maps[key[len(prefix):]] = image[:, :, 0] if image.shape[2] == 1 else image
    return maps


def _lattice_steps(atlas: Atlas, shape, oversampling) -> int:
    """Steps ``k`` a side of each base triangle so that a fine edge spans at most ``1 / oversampling`` texels."""
    corners = texel_coordinates(atlas.uv[atlas.triangles], shape)
    longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    k = max(1, int(np.ceil(float(longest.max()) * oversampling - 1e-9)))
    most = max(1, int(np.sqrt(2.0 * MAX_FINE_POINTS / len(atlas.triangles))))  # about k^2 / 2 points a triangle
    if k > most:
        warnings.warn(f"the dense mesh of the displacement is limited to {MAX_FINE_POINTS:,} points: {most} steps a "
                      f"side of each base triangle where {k} would give a point per texel", stacklevel=3)
        k = most
    return k


__all__ = ["analyze_texels", "displaced_surface", "texel_maps"]
