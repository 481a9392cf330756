"""Turn a user's dataset into the arrays the analysis needs, checking the input contract.

Two kinds of relief dataset are accepted (see the README): a triangle mesh
(``pv.PolyData``, the base surface) carrying ``relief_height``, and a flat
height field (``pv.ImageData`` of dimensions ``(nx, ny, 1)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyvista as pv

from pvrelief._mesh import orient_triangles, vertex_normals
from pvrelief._validate import check_cells, check_point_array
from pvrelief.analysis.topology import MeshTopology, build_topology
from pvrelief.grids import is_image, is_polydata


@dataclass
class ReliefMesh:
    """A triangulated base surface with per-vertex relief (float64 arrays)."""

    surface: pv.PolyData  # the input, or its triangulated copy (read only)
    points: np.ndarray  # (n, 3) base positions b
    topology: MeshTopology  # non-degenerate triangles, consistently oriented, and their adjacency
    height: np.ndarray  # (n,)
    base_normal: np.ndarray  # (n, 3) unit
    detail_normal: np.ndarray  # (n, 3) unit
    valid: np.ndarray  # (n,) bool

    @property
    def triangles(self) -> np.ndarray:
        return self.topology.triangles

    mean_edge_length: float  # over the input's edges of non-zero length (0 when there are none)


@dataclass
class ReliefGrid:
    """A height field on a regular grid; arrays are (ny, nx), row 0 at the smallest y."""

    height: np.ndarray  # (ny, nx)
    valid: np.ndarray  # (ny, nx) bool
    dx: float
    dy: float

    @property
    def shape(self):
        return self.height.shape


def grid_window(shape, window=None) -> tuple[tuple[int, int], tuple[int, int]]:
    """``((first_row, end_row), (first_col, end_col))`` of a window ``(rows, cols)`` (slices of step 1) of a grid."""
    if window is None:
        return (0, shape[0]), (0, shape[1])
    bounds = []
    for part, length in zip(window, shape):
        start, stop, step = part.indices(length)
        if step != 1 or stop <= start:
            raise ValueError(f"window must be two non-empty slices of step 1 within {shape}, got {window!r}")
        bounds.append((start, stop))
    return tuple(bounds)


def grid_normals(height: np.ndarray, dx: float, dy: float, valid: np.ndarray | None = None, *,
                 complete: bool | None = None) -> np.ndarray:
    """Unit normals ``(ny, nx, 3)`` of a height field ``(ny, nx)`` of cell size ``(dx, dy)``.

    Central differences; one-sided ones at the grid's edge and next to a missing
    cell (``valid`` False), whose height is a fill, not data; 0 along an axis
    where neither neighbour is there. ``complete``: whether the whole grid has
    data, when ``height`` is a part of it (default: whether ``valid`` is all
    True), so that a part gets the whole grid's arithmetic.
    """
    if complete is None:
        complete = valid is None or bool(valid.all())
    if complete:
        gy, gx = np.gradient(height, dy, dx)
    else:
        gx, gy = _slope(height, valid, 1, dx), _slope(height, valid, 0, dy)
    # (-gx, -gy, 1) / |(-gx, -gy, 1)|, written into the result: no (ny, nx, 3) temporaries (the same sums and quotients)
    length = gx * gx
    length += gy * gy
    length += 1.0
    np.sqrt(length, out=length)
    normals = np.empty((*gx.shape, 3), dtype=gx.dtype)
    np.divide(gx, length, out=normals[..., 0])
    np.divide(gy, length, out=normals[..., 1])
    normals[..., :2] *= -1.0
    np.divide(1.0, length, out=normals[..., 2])
    return normals


def grid_normals_by_rows(height: np.ndarray, dx: float, dy: float, valid: np.ndarray | None = None):
    """:func:`grid_normals` a block of rows at a time: ``(rows, normals of those rows)`` pairs, the same values,
    without the arrays of the whole grid (each block read with a row more on either side)."""
    ny, nx = height.shape
    complete = valid is None or bool(valid.all())
    step = max(1, _ROWS // max(1, nx))
    for first in range(0, ny, step):
        last = min(first + step, ny)
        low, high = max(first - 1, 0), min(last + 1, ny)
        normals = grid_normals(height[low:high], dx, dy, None if valid is None else valid[low:high],
                               complete=complete)
        yield slice(first, last), normals[first - low : last - low]


def _slope(height, valid, axis, step):
    """Derivative along ``axis`` from the neighbours that are present (see :func:`grid_normals`)."""
    h, ok = np.moveaxis(height, axis, 0), np.moveaxis(valid, axis, 0)
    forward = np.zeros_like(h)
    forward[:-1] = (h[1:] - h[:-1]) / step
    has_forward = np.zeros_like(ok)
    has_forward[:-1] = ok[1:] & ok[:-1]
    backward = np.zeros_like(h)
    backward[1:] = forward[:-1]
    has_backward = np.zeros_like(ok)
    has_backward[1:] = has_forward[:-1]
    both = has_forward & has_backward
    slope = np.where(both, 0.5 * (forward + backward),
                     np.where(has_forward, forward, np.where(has_backward, backward, 0.0)))
    return np.moveaxis(slope, 0, axis)


def tangent_frame(normals: np.ndarray) -> np.ndarray:
    """Unit tangents ``e1`` orthogonal to ``normals``: the world axis least aligned with n, projected."""
    out = np.empty_like(normals)
    for first in range(0, len(normals), _ROWS):  # in blocks: small temporaries
        n = normals[first:first + _ROWS]
        axis = np.argmin(np.abs(n), axis=1)
        a = np.zeros_like(n)
        a[np.arange(len(n)), axis] = 1.0
        e1 = a - np.sum(a * n, axis=1, keepdims=True) * n
        out[first:first + _ROWS] = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
    return out


# Points per block of the per-point computations.
_ROWS = 1 << 16


def _oriented_topology(surface: pv.PolyData) -> MeshTopology:
    """Adjacency of the triangles, reoriented so that neighbouring faces agree.

    A consistently wound surface keeps its winding, turned outward when it is
    closed (positive volume). Any other is wound by :func:`pvrelief._mesh.orient_triangles`,
    as :func:`pvrelief.decompose` winds it: closed components outward, open ones
    as most of their area was.
    """
    points = surface.points  # read in blocks below, as float64
    triangles = np.asarray(surface.regular_faces).reshape(-1, 3)
    topology = build_topology(triangles, len(points))
    del triangles
    if not topology.consistent:
        oriented = orient_triangles(np.asarray(points, dtype=np.float64), topology.triangles.astype(np.int64))
        return build_topology(oriented, len(points))
    if topology.closed and _signed_volume(points, topology.triangles) < 0:
        topology = topology.flipped()
    return topology


# Triangles per block of the sums over triangles (their temporaries stay small).
_BLOCK = 1 << 16


def relief_per_edge(mesh) -> float:
    """The RMS of a relief mesh's ``relief_height`` about its mean, in mean edge lengths (``inf`` without edges):
    how much relief it has at its tessellation (:data:`pvrelief.params.SMOOTH_RELIEF_PER_EDGE`)."""
    surface = mesh if mesh.is_all_triangles else mesh.triangulate()
    triangles = np.asarray(surface.regular_faces).reshape(-1, 3)
    # a threshold's check: the mean edge of an even sample of at most _BLOCK triangles is close enough
    edge = _mean_edge_length(np.asarray(surface.points), triangles[:: max(1, len(triangles) // _BLOCK)])
    height = np.asarray(mesh.point_data["relief_height"], dtype=np.float64)
    spread = float(np.sqrt(np.mean((height - height.mean()) ** 2))) if height.size else 0.0
    return spread / edge if edge > 0 else float("inf")


def _mean_edge_length(points, triangles) -> float:
    total, count = 0.0, 0
    for first in range(0, len(triangles), _BLOCK):
        block = triangles[first:first + _BLOCK]
        for a, b in ((0, 1), (1, 2), (2, 0)):
            edge = np.take(points, block[:, a], axis=0).astype(np.float64) - np.take(points, block[:, b], axis=0)
            length = np.sqrt(np.einsum("ij,ij->i", edge, edge))
            length = length[length > 0]
            total, count = total + float(length.sum()), count + len(length)
    return total / count if count else 0.0


def _signed_volume(points, triangles):
    total = 0.0
    for first in range(0, len(triangles), _BLOCK):
        p0, p1, p2 = (np.take(points, triangles[first:first + _BLOCK, k], axis=0).astype(np.float64)
                      for k in range(3))
        total += float(np.sum(p0 * np.cross(p1, p2)))
    return total / 6.0


def _get_valid(dataset, n_points: int) -> np.ndarray:
    if "relief_valid" not in dataset.point_data:
        return np.ones(n_points, dtype=bool)
    return check_point_array(dataset.point_data["relief_valid"], "relief_valid", n_points) != 0


def prepare(dataset) -> ReliefMesh | ReliefGrid:
    """Check ``dataset`` against the input contract and extract its relief."""
    check_dataset_type(dataset)
    return _prepare_grid(dataset) if is_image(dataset) else _prepare_mesh(dataset)


def check_dataset_type(dataset) -> None:
    """Refuse (``TypeError``) anything but a ``pyvista.PolyData`` or ``pyvista.ImageData``."""
    if is_image(dataset) or is_polydata(dataset):  # (a Grid: pvrelief.grids)
        return
    import pyvista as pv

    if isinstance(dataset, pv.DataSet):
        raise TypeError(
            f"dataset must be a pyvista.PolyData surface or a 2D pyvista.ImageData height field, "
            f"got {type(dataset).__name__} (use dataset.extract_surface() for a volume's boundary)"
        )
    raise TypeError(f"dataset must be a pyvista.PolyData or pyvista.ImageData, got {type(dataset).__name__}")


# Largest relief height (about the grid's mean) the analysis takes: the float32 kernels' sums of
# h k^3 over a slice stay finite well below float32's 3.4e38, and both backends agree (1e34 tested).
MAX_HEIGHT = 1e30


def _require_height(dataset, n_points: int) -> np.ndarray:
    if "relief_height" not in dataset.point_data:
        raise ValueError(
            "dataset has no point array 'relief_height'; build one with pvrelief.height_field() "
            "or pvrelief.decompose()"
        )
    return check_point_array(dataset.point_data["relief_height"], "relief_height", n_points)


def _check_height_range(height: np.ndarray, valid: np.ndarray) -> None:
    """Refuse heights the float32 analysis cannot hold, the same for both backends."""
    values = height if valid.all() or not valid.any() else height[valid]
    reference = float(np.mean(values)) if values.size else 0.0
    # max |v - reference| is at the largest or the smallest value (the subtraction is monotonic): no temporary
    spread = float(np.max([np.max(values) - reference, reference - np.min(values)])) if values.size else 0.0
    if not spread <= MAX_HEIGHT:
        raise ValueError(f"point array 'relief_height' spans {spread:.3g} about its mean, beyond the "
                         f"{MAX_HEIGHT:.0e} the analysis holds (float32): rescale the heights")


def _prepare_grid(grid: pv.ImageData) -> ReliefGrid:
    nx, ny, nz = grid.dimensions
    if nz != 1 or nx < 2 or ny < 2:
        raise ValueError(f"dataset: an ImageData height field must have dimensions (nx, ny, 1), got {grid.dimensions}")
    height = _require_height(grid, grid.n_points).reshape(ny, nx)
    valid = _get_valid(grid, grid.n_points).reshape(ny, nx)
    _check_height_range(height, valid)
    dx, dy, _ = grid.spacing
    if dx <= 0 or dy <= 0:
        raise ValueError(f"dataset: grid spacing must be positive, got {grid.spacing}")
    return ReliefGrid(height=height, valid=valid, dx=float(dx), dy=float(dy))


def _prepare_mesh(mesh: pv.PolyData) -> ReliefMesh:
    import pyvista as pv

    if mesh.n_points == 0 or mesh.GetNumberOfPolys() + mesh.GetNumberOfStrips() == 0:
        raise ValueError("dataset must be a surface with polygonal faces; it has none (points or lines only?)")
    check_cells(mesh, "dataset")
    height = _require_height(mesh, mesh.n_points)
    valid = _get_valid(mesh, mesh.n_points)
    _check_height_range(height, valid)
    if not np.all(np.isfinite(mesh.points)):
        raise ValueError("dataset points contain NaN or infinite coordinates")
    surface = mesh  # read only: never touched
    if mesh.n_lines or mesh.n_verts or not mesh.is_all_triangles:
        copy = mesh.copy(deep=True)  # never touch the caller's mesh
        copy.clear_data()
        triangulated = copy.triangulate()
        surface = pv.PolyData(triangulated.points, faces=triangulated.faces)  # drop lines and vertices
    topology = _oriented_topology(surface)  # first: its temporaries meet none of the float64 arrays below
    mean_edge = _mean_edge_length(surface.points, np.asarray(surface.regular_faces).reshape(-1, 3))
    points = np.asarray(mesh.points, dtype=np.float64)
    triangles = topology.triangles
    if "relief_base_normal" in mesh.point_data:
        base_normal = check_point_array(mesh.point_data["relief_base_normal"], "relief_base_normal", mesh.n_points, 3)
        base_normal = _unit(base_normal, "relief_base_normal")
    else:
        base_normal = vertex_normals(points, triangles)
    if "relief_detail_normal" in mesh.point_data:
        detail = check_point_array(mesh.point_data["relief_detail_normal"], "relief_detail_normal", mesh.n_points, 3)
        detail_normal = _unit(detail, "relief_detail_normal")
    else:
        detail_normal = detail_normals(points, triangles, height, base_normal)
    return ReliefMesh(
        surface=surface,
        points=points,
        topology=topology,
        mean_edge_length=mean_edge,
        height=height,
        base_normal=base_normal,
        detail_normal=detail_normal,
        valid=valid,
    )


def detail_normals(points, triangles, height, base_normal) -> np.ndarray:
    """Vertex normals of the detailed surface ``b + h n_B``, on the side of the base normals."""
    normals = vertex_normals(points + height[:, None] * base_normal, triangles)
    if np.sum(np.einsum("ij,ij->i", normals, base_normal)) < 0:
        normals = -normals
    return normals


def _unit(vectors: np.ndarray, name: str) -> np.ndarray:
    norms = np.linalg.norm(vectors, axis=1)
    if np.any(norms < 1e-12):
        raise ValueError(f"point array {name!r} contains zero-length vectors")
    return vectors / norms[:, None]
