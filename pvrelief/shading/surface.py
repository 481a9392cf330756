"""The surface that shading draws: the detailed surface with the relief arrays as float32.

A mesh is drawn as its detailed surface ``b + h n_B``, a height field as the
grid warped by its heights (plus ``relief_base_height`` when present), without
the triangles that touch a missing cell (``relief_valid`` 0): holes stay holes. The
caller's dataset is never modified: a new ``PolyData`` holds what the GPU needs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyvista as pv

from pvrelief import arrays, workflow
from pvrelief._validate import check_point_array
from pvrelief.analysis.inputs import grid_normals
from pvrelief.combine.inputs import support_length as mean_support
from pvrelief.grids import is_image, is_polydata
from pvrelief.shading.normals import enhanced_shading_normal
from pvrelief.shading.texels import is_textured

# The arrays that ``pvrelief.combine`` adds and the shader reads, with their component counts.
COMBINED_ARRAYS = {array.name: array.components for array in arrays.SHADED}


def is_height_field(dataset) -> bool:
    """Whether ``dataset`` is a 2D ``ImageData`` (or :class:`pvrelief.grids.Grid`) of dimensions ``(nx, ny, 1)``."""
    return is_image(dataset) and dataset.dimensions[2] == 1


def check_dataset(dataset) -> None:
    """Raise unless ``dataset`` is a triangle-able ``PolyData`` or a 2D height field."""
    if is_height_field(dataset):
        nx, ny, _ = dataset.dimensions
        if nx < 2 or ny < 2:
            raise ValueError(f"dataset: a height field needs at least 2 x 2 points, "
                             f"got dimensions {dataset.dimensions}")
        return
    if is_image(dataset):
        raise ValueError(f"dataset: an ImageData must be a height field of dimensions (nx, ny, 1), "
                         f"got {dataset.dimensions}")
    if not is_polydata(dataset):
        raise TypeError(f"dataset must be a pyvista.PolyData or a 2D pyvista.ImageData, got {type(dataset).__name__}")
    if dataset.GetNumberOfPolys() + dataset.GetNumberOfStrips() == 0:
        raise ValueError("dataset has no faces: a surface (polygons or strips) is needed for shading")


def missing_combined(dataset) -> list[str]:
    """Names of the combined arrays that ``dataset`` lacks."""
    return [name for name in COMBINED_ARRAYS if name not in dataset.point_data]


def ensure_combined(dataset):
    """Return ``dataset`` with the combined arrays, analysing and combining with defaults if needed.

    A textured relief (:mod:`pvrelief.shading.textured`) holds them as texture maps: it is returned as it is.
    """
    check_dataset(dataset)
    if not missing_combined(dataset) or is_textured(dataset):
        return dataset
    return workflow.relief(dataset)


def support_length(dataset, surface_length: float) -> float:
    """Mean support ``mean((N_j - 1) dt)``, or a twentieth of the size when the analysis is absent."""
    field = dataset.field_data
    if "relief_scales" in field and "relief_spacing" in field:
        length = mean_support(np.asarray(field["relief_scales"]).ravel(),
                              np.asarray(field["relief_spacing"], dtype=np.float64).ravel()[0])
        if np.isfinite(length) and length > 0:
            return length
    return max(surface_length, 1e-12) / 20.0


def relief_surface(dataset, *, triangles=None, length=None) -> pv.PolyData:
    """Build the triangles to draw, with normals and every relief array the shader reads.

    Arrays the dataset lacks take the fall-back values of the combination
    (memberships ``(0, 1, 0)``, alpha 0, visibility 1, curvature 0, the
    enhanced normal equal to the detailed one): they shade as the base. The
    drawn ``relief_normal`` is the enhanced style's shading normal
    (:func:`pvrelief.shading.normals.enhanced_shading_normal`).
    The field array ``relief_support_length`` holds the length of radiance scaling.

    ``triangles``, a mesh only (one that holds ``relief_detail_normal`` and,
    with ``relief_height``, ``relief_base_normal``): a slice of its
    triangles, drawn alone with the points they use, every value as in the
    whole surface's (:func:`piece_ranges`); ``length``: the diagonal of the whole
    detailed surface's bounds, whose twentieth is the length of radiance
    scaling when the dataset has no analysis (default: this surface's).
    """
    import pyvista as pv

    check_dataset(dataset)
    n = dataset.n_points
    data = dataset.point_data
    if is_height_field(dataset):
        if triangles is not None:
            raise ValueError("triangles: a height field is drawn whole")
        points, detail = height_field_surface(dataset)
        faces = _grid_faces(dataset, _optional(data, "relief_valid", n, 1, 1.0) != 0)
        base_normal = np.array([0.0, 0.0, 1.0])  # the relief's heights are along z
        surface = pv.PolyData(points, faces=faces)
        rows = slice(None)
    else:
        mesh = dataset if dataset.is_all_triangles else dataset.triangulate()
        rows, cells = slice(None), mesh.GetPolys()
        if triangles is not None:
            if "relief_detail_normal" not in data or ("relief_height" in data and "relief_base_normal" not in data):
                raise ValueError("triangles: a piece is drawn from the dataset's own normals, which it lacks")
            rows, local = _piece(np.asarray(mesh.regular_faces)[triangles], n)
            cells = _triangle_cells(local)
        height = _optional(data, "relief_height", n, 1, 0.0, rows)
        base_points = np.asarray(dataset.points, dtype=np.float64)[rows]
        base_normal = _optional(data, "relief_base_normal", n, 3, None, rows)
        if base_normal is None:
            base_normal = _with_cells(base_points, cells).point_normals
        points = base_points + height[:, None] * base_normal
        detail = _optional(data, "relief_detail_normal", n, 3, None, rows)
        surface = _with_cells(points, cells)
        if detail is None:
            detail = surface.point_normals
        detail = _unit(detail)

    surface.point_data["Normals"] = detail.astype(np.float32)
    surface.point_data.active_normals_name = "Normals"
    for name, values in shaded_arrays(dataset, detail, base_normal, rows=rows).items():
        surface.point_data[name] = values
    whole = surface.length if length is None else float(length)
    surface.field_data["relief_support_length"] = np.array([support_length(dataset, whole)])
    return surface


def drawn_arrays(dataset, rows) -> dict:
    """What :func:`relief_surface` draws at the points ``rows`` (indices) of a dataset: its ``Normals`` and shading
    arrays, float32, the same values, without the geometry. ``None`` when the dataset lacks the normals it would
    compute from the whole surface (``relief_detail_normal``; on a mesh with heights, ``relief_base_normal``)."""
    data, n = dataset.point_data, dataset.n_points
    if is_height_field(dataset):
        if "relief_detail_normal" not in data:
            return None
        detail, base_normal = _unit(_optional(data, "relief_detail_normal", n, 3, None, rows)), np.array([0.0, 0, 1])
    else:
        if "relief_detail_normal" not in data or ("relief_height" in data and "relief_base_normal" not in data):
            return None
        detail = _unit(_optional(data, "relief_detail_normal", n, 3, None, rows))
        base_normal = _optional(data, "relief_base_normal", n, 3, (0.0, 0.0, 1.0), rows)
    out = {"Normals": detail.astype(np.float32)}
    out.update(shaded_arrays(dataset, detail, base_normal, rows=rows))
    return out


def detailed_outline(dataset) -> pv.PolyData:
    """The detailed surface of a mesh, its points and triangles only (sharing the dataset's cells): what the
    camera frames, without the shading arrays."""
    mesh = dataset if dataset.is_all_triangles else dataset.triangulate()
    n = dataset.n_points
    points = np.array(dataset.points, dtype=np.float64)
    if "relief_height" in dataset.point_data:
        height = _optional(dataset.point_data, "relief_height", n, 1, 0.0)
        base_normal = _optional(dataset.point_data, "relief_base_normal", n, 3, None)
        points += height[:, None] * base_normal
    return _with_cells(points, mesh.GetPolys())


#: A mesh of more triangles than this is drawn by :func:`pvrelief.shading.offscreen.relief_picture` in pieces of
#: :data:`PIECE_TRIANGLES` (:func:`piece_ranges`) into one picture: a software renderer (llvmpipe) holds about
#: 200 bytes a triangle of what it draws at once, besides the buffers of its points.
PIECE_FROM = 1 << 20
PIECE_TRIANGLES = 1 << 18


def piece_ranges(dataset, size=None) -> list | None:
    """The slices of a large mesh's triangles drawn one after another, or ``None`` (draw it whole).

    A mesh of more than :data:`PIECE_FROM` triangles that holds its own normals
    (``relief_detail_normal``, and ``relief_base_normal`` with heights)
    is cut into consecutive runs of at most ``size`` (default :data:`PIECE_TRIANGLES`) triangles.
    """
    import pyvista as pv

    size = PIECE_TRIANGLES if size is None else size
    if is_height_field(dataset) or not isinstance(dataset, pv.PolyData):
        return None
    data = dataset.point_data
    if "relief_detail_normal" not in data or ("relief_height" in data and "relief_base_normal" not in data):
        return None
    if dataset.n_lines or dataset.n_verts or dataset.n_strips or not dataset.is_all_triangles:
        return None
    m = dataset.n_cells
    if m <= max(size, PIECE_FROM):
        return None
    count = -(-m // size)
    cuts = np.linspace(0, m, count + 1).astype(np.int64)
    return [slice(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:])]


def shared_pieces(surface, size) -> list:
    """A drawn surface cut into consecutive runs of at most ``size`` of its triangles, each sharing its arrays.

    Every piece holds the points, point arrays and field arrays of ``surface``
    (the same VTK arrays, not copies) and its own run of triangles. VTK keeps
    one vertex buffer per array for all the mappers of a render window, so the
    pieces of one surface hold its buffers once, and an array they all draw is
    uploaded once, by the first that renders. Drawn one after another over the
    same picture, with the whole surface's depth range, they give its picture
    pixel for pixel (``tests/test_viewer.py``). Write new values into the
    arrays of ``surface`` in place: the pieces draw them.
    """
    import pyvista as pv

    faces = np.asarray(surface.regular_faces)
    cuts = np.linspace(0, len(faces), -(-len(faces) // size) + 1).astype(np.int64)
    pieces = []
    for first, end in zip(cuts[:-1], cuts[1:]):
        piece = pv.PolyData()
        piece.SetPoints(surface.GetPoints())
        piece.GetPointData().ShallowCopy(surface.GetPointData())
        piece.GetFieldData().ShallowCopy(surface.GetFieldData())
        piece.SetPolys(_triangle_cells(faces[first:end]))
        pieces.append(piece)
    return pieces


def _piece(tris, n):
    """The points ``tris`` uses (sorted) and ``tris`` in their numbering."""
    used = np.zeros(n, dtype=bool)
    used[tris] = True
    rows = np.flatnonzero(used)
    number = np.cumsum(used, dtype=np.int64) - 1
    return rows, number[tris]


def _triangle_cells(tris):
    """A VTK cell array of ``(m, 3)`` triangles, without the legacy padded copy; 32-bit when the indices fit (half the
    memory of VTK's 64-bit ids)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import VTK_ID_TYPE, VTK_INT
    from vtkmodules.vtkCommonDataModel import vtkCellArray

    small = 3 * len(tris) < 2**31 and (len(tris) == 0 or int(np.max(tris)) < 2**31)
    dtype, kind = (np.int32, VTK_INT) if small else (np.int64, VTK_ID_TYPE)
    cells = vtkCellArray()
    offsets = np.arange(0, 3 * len(tris) + 1, 3, dtype=dtype)
    cells.SetData(numpy_to_vtk(offsets, deep=True, array_type=kind),
                  numpy_to_vtk(np.ascontiguousarray(tris, dtype=dtype).ravel(), deep=True, array_type=kind))
    return cells


def _with_cells(points, cells) -> pv.PolyData:
    """A PolyData of ``points`` and the triangles of the VTK cell array ``cells`` (shared, not copied)."""
    import pyvista as pv

    surface = pv.PolyData()
    surface.points = points
    surface.SetPolys(cells)
    return surface


def height_field_surface(dataset) -> tuple[np.ndarray, np.ndarray]:
    """The detailed surface of a height field: its points ``(n, 3)`` and unit detail normals ``(n, 3)``.

    The grid's points are raised by ``relief_height`` plus ``relief_base_height``
    (each 0 when absent): :func:`height_field_heights`; the normals are
    :func:`height_field_normals`.
    """
    heights = height_field_heights(dataset)
    points = np.array(dataset.points, dtype=np.float64)
    points[:, 2] = heights
    return points, height_field_normals(dataset, heights)


def height_field_heights(dataset) -> np.ndarray:
    """The ``z`` of a height field's detailed surface per point: the grid's plus ``relief_height`` and
    ``relief_base_height``."""
    n = dataset.n_points
    data = dataset.point_data
    return dataset.origin[2] + (_optional(data, "relief_height", n, 1, 0.0)
                                + _optional(data, "relief_base_height", n, 1, 0.0))


def height_field_normals(dataset, heights, rows=slice(None)) -> np.ndarray:
    """Unit detail normals ``(n, 3)`` of a height field: ``relief_detail_normal``, or else the gradient normals
    of ``heights``; ``rows``: of these points only (all, or indices)."""
    detail = _optional(dataset.point_data, "relief_detail_normal", dataset.n_points, 3, None, rows)
    if detail is None:
        nx, ny, _ = dataset.dimensions
        dx, dy, _ = dataset.spacing
        detail = grid_normals(np.asarray(heights).reshape(ny, nx), dx, dy).reshape(-1, 3)[rows]
    return _unit(detail)


def shaded_arrays(dataset, detail, base_normal=(0.0, 0.0, 1.0), names=None, rows=slice(None)) -> dict:
    """The combined arrays the shader reads, float32 per point, with their fall-backs (see :func:`relief_surface`).

    ``detail`` holds the unit detail normals, the fall-back of the normal arrays;
    ``relief_normal`` becomes the enhanced style's shading normal
    (:func:`pvrelief.shading.normals.enhanced_shading_normal`, with ``base_normal``).
    ``names``: only these arrays (default: all of :data:`pvrelief.arrays.SHADED`); ``rows``: of these
    points only (``detail`` and ``base_normal`` are theirs).
    """
    n = dataset.n_points
    out = {}
    for array in arrays.SHADED:
        if names is not None and array.name not in names:
            continue
        values = _optional(dataset.point_data, array.name, n, array.components, array.fallback, rows)
        if array.name == "relief_normal":  # what the enhanced_normals style shades with
            values = detail if values is None else enhanced_shading_normal(detail, _unit(values), base_normal)
        elif array.fallback is None:  # a normal: the detailed one where absent
            values = detail if values is None else _unit(values)
        out[array.name] = np.ascontiguousarray(values, dtype=np.float32)
    return out


def _optional(data, name, n, components, default, rows=slice(None)):
    """A point array's values at ``rows`` (all, or indices; float64, checked), its fall-back ``default`` where
    it is absent."""
    whole = isinstance(rows, slice)
    if name in data:
        values = data[name]
        if whole or len(values) != n:  # (the wrong length raises)
            return check_point_array(values, name, n, components)[rows]
        return check_point_array(np.asarray(values)[rows], name, len(rows), components)
    if default is None:
        return None
    count = n if whole else len(rows)
    shape = (count,) if components == 1 else (count, components)
    return np.broadcast_to(np.asarray(default, dtype=np.float64), shape).copy()


def _unit(vectors):
    """``vectors`` (n, 3) over their lengths, ``+z`` where they have none; float64. The length's sum is
    ``np.linalg.norm``'s, ((x^2 + y^2) + z^2), without its (n, 3) temporaries."""
    norm = vectors[:, 0] * vectors[:, 0]
    norm += vectors[:, 1] * vectors[:, 1]
    norm += vectors[:, 2] * vectors[:, 2]
    np.sqrt(norm, out=norm)
    good = norm > 0
    out = (vectors / np.where(good, norm, 1.0)[:, None]).astype(np.float64, copy=False)
    out[~good] = (0.0, 0.0, 1.0)
    return out


def _grid_faces(grid, valid):
    """Triangles of a height field; triangles touching a missing cell are left out (holes)."""
    nx, ny, _ = grid.dimensions
    index = np.arange(nx * ny).reshape(ny, nx)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])  # counter-clockwise from +z
    if not valid.all():
        tris = tris[valid[tris].all(axis=1)]
    return np.hstack([np.full((len(tris), 1), 3), tris]).ravel()
