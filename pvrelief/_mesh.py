"""Triangle-mesh helpers shared by the decomposition and the analysis: normals, orientation."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np


def face_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per triangle ``(b - a) x (c - a)``: twice the area times the unit normal."""
    out = np.empty((len(faces), 3), dtype=np.result_type(points.dtype, np.float32))
    for first in range(0, len(faces), _BLOCK):  # in blocks: the temporaries stay in the cache
        block = faces[first:first + _BLOCK]
        a, b, c = (np.take(points, block[:, s], axis=0) for s in range(3))
        b -= a
        c -= a
        cross(b, c, out=out[first:first + _BLOCK], scratch=a if a.dtype == out.dtype else None)
    return out


# Triangles per block of face_normals.
_BLOCK = 1 << 16
# Vertices per block of the vertex sums (their rings' triangles: about six times as many; the block's dozen
# (entries, 3) temporaries then stay in the cache, and faster).
_VERTEX_BLOCK = 1 << 13


def cross(u: np.ndarray, v: np.ndarray, *, out=None, scratch=None) -> np.ndarray:
    """Row-wise cross product of two ``(m, 3)`` arrays (several times faster than ``np.cross`` on large arrays).

    ``out`` receives it and ``scratch``, an ``(m, 3)`` array free to overwrite, holds the second products
    (neither may be ``u`` or ``v``): no temporaries.
    """
    if out is None:
        out = np.empty(np.broadcast_shapes(u.shape, v.shape), dtype=np.result_type(u, v))
    if scratch is None:
        scratch = np.empty_like(out)
    for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(u[:, i], v[:, j], out=out[:, k])
        np.multiply(u[:, j], v[:, i], out=scratch[:, k])
    out -= scratch
    return out


def vertex_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of consistently wound triangles; (0, 0, 1) where undefined."""
    return vertex_normals_of([points], faces)[0]


def vertex_sums(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per vertex, the sum of its triangles' ``(b - a) x (c - a)`` (twice the area times the unit normal)."""
    return _vertex_sums([points], faces)[0]


def vertex_normals_of(point_sets, faces: np.ndarray) -> list:
    """:func:`vertex_normals` of several positions of the same points on the same triangles, in one pass.

    Each vertex sums the normals of its triangles in their order, a block of
    vertices at a time (the triangles around each from the transposed
    incidence matrix), so that no per-triangle array is held whole.
    """
    out = _vertex_sums(point_sets, faces)
    for normals in out:
        length = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        bad = length <= 0
        normals[bad] = (0.0, 0.0, 1.0)
        length[bad] = 1.0
        normals /= length[:, None]
    return out


def _vertex_sums(point_sets, faces: np.ndarray) -> list:
    """:func:`vertex_sums` of several positions of the same points, a block of vertices at a time."""
    import scipy.sparse as sp

    m, n = len(faces), len(point_sets[0])
    incidence = sp.csr_matrix((np.ones(3 * m, dtype=np.int8), faces.ravel(), np.arange(0, 3 * m + 1, 3)),
                              shape=(m, n))
    around = incidence.tocsc()  # column v: the triangles at vertex v, increasing
    del incidence
    out = [np.zeros((n, 3), dtype=np.result_type(points.dtype, np.float32)) for points in point_sets]
    ring_start, ring = around.indptr, around.indices
    for first in range(0, n, _VERTEX_BLOCK):
        stop = min(first + _VERTEX_BLOCK, n)
        lo, hi = ring_start[first], ring_start[stop]
        if hi == lo:
            continue
        triangles = faces[ring[lo:hi]]
        starts = np.minimum(ring_start[first:stop] - lo, hi - lo - 1)
        empty = ring_start[first + 1:stop + 1] == ring_start[first:stop]
        for points, normals in zip(point_sets, out):
            summed = np.add.reduceat(face_normals(points, triangles), starts, axis=0)
            summed[empty] = 0.0
            normals[first:stop] = summed
    return out


def cell_array(faces: np.ndarray) -> np.ndarray:
    """VTK's flat cell array ``[3, a, b, c, 3, ...]`` of ``(m, 3)`` triangles."""
    return np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()


def half_edges(faces: np.ndarray, dtype=None) -> np.ndarray:
    """The directed edges ``(v_s, v_s+1)`` of ``(m, 3)`` triangles, slot by slot.

    Row ``s * m + t`` is slot ``s`` of triangle ``t``; ``dtype`` defaults to that of ``faces``.
    """
    m = len(faces)
    out = np.empty((3 * m, 2), dtype=dtype or faces.dtype)
    for slot in range(3):
        out[slot * m:(slot + 1) * m, 0] = faces[:, slot]
        out[slot * m:(slot + 1) * m, 1] = faces[:, (slot + 1) % 3]
    return out


def edge_keys(a: np.ndarray, b: np.ndarray, n_points: int) -> np.ndarray:
    """One integer per undirected edge ``{a, b}``: the two half-edges of an edge share it."""
    return np.minimum(a, b) * n_points + np.maximum(a, b)


@dataclass(frozen=True)
class EdgeTable:
    """The edges of ``(m, 3)`` triangles, built once for everything that needs them.

    ``half`` is :func:`half_edges` of the triangles, ``edge[k]`` the undirected
    edge of half-edge ``k``, ``ends`` the undirected edges ``(low, high)`` in
    ascending order and ``count`` how many half-edges lie on each (1 on a
    boundary, 2 inside, more if non-manifold).
    """

    half: np.ndarray
    edge: np.ndarray
    ends: np.ndarray
    count: np.ndarray

    @functools.cached_property
    def use(self) -> np.ndarray:
        """Per half-edge, the ``count`` of its edge."""
        return self.count[self.edge]

    @property
    def consistent(self) -> bool:
        """Manifold, and every interior edge walked in opposite directions by its two triangles."""
        if np.any(self.count > 2):
            return False
        # per edge, how many of its half-edges run from its low end to its high one
        forward = np.bincount(self.edge[self.half[:, 0] < self.half[:, 1]], minlength=len(self.count))
        return bool(np.all(forward[self.count == 2] == 1))


def edge_table(faces: np.ndarray, n_points: int) -> EdgeTable:
    """The :class:`EdgeTable` of ``(m, 3)`` triangles on ``n_points`` points."""
    import scipy.sparse as sp

    # 32-bit indices where they fit: every (3m,) index array here is fresh memory, whose faulting in costs as
    # much as the arithmetic.
    index = np.int32 if max(n_points, 3 * len(faces)) < 2**31 else np.int64
    half = half_edges(faces, index)
    low, high = np.minimum(half[:, 0], half[:, 1]), np.maximum(half[:, 0], half[:, 1])
    # The edges are the pattern of the (upper) adjacency matrix: SciPy's COO to CSR conversion is a counting sort
    # by the lower end plus a sort of each short row, several times faster than sorting 3m packed keys.
    adjacency = sp.csr_array((np.ones(len(low), dtype=index), (low, high)), shape=(n_points, n_points))
    count = adjacency.data
    adjacency.data = np.arange(adjacency.nnz, dtype=index)
    edge = adjacency[low, high]  # each half-edge's position in the pattern
    ends = np.empty((adjacency.nnz, 2), dtype=index)
    ends[:, 0] = np.repeat(np.arange(n_points, dtype=index), np.diff(adjacency.indptr))
    ends[:, 1] = adjacency.indices
    return EdgeTable(half=half, edge=edge, ends=ends, count=count)


def connected_components(ends: np.ndarray, n_points: int) -> tuple[int, np.ndarray]:
    """The connected components of the graph of edges ``ends`` (pairs of points) on ``n_points`` points: their
    count and each point's, numbered as ``scipy.sparse.csgraph.connected_components`` numbers them (by their
    smallest point).

    Each round hooks the root of every edge's larger end under the smaller root, then points every point at
    its root: a root either joins a smaller one or takes in its neighbours', so that the roots halve round
    after round. In NumPy: importing SciPy's graphs (and, with them, its linear algebra) takes longer.
    """
    parent = np.arange(n_points, dtype=np.int64 if n_points >= 2**31 else np.int32)
    low_end, high_end = ends[:, 0], ends[:, 1]
    while len(low_end):
        a, b = parent[low_end], parent[high_end]
        low, high = np.minimum(a, b), np.maximum(a, b)
        apart = low != high
        if not apart.any():
            break
        np.minimum.at(parent, high[apart], low[apart])
        while True:  # every point at its root (each root is the smallest point of its tree)
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
        low_end, high_end = low_end[apart], high_end[apart]  # the others are joined for good
    root = parent == np.arange(n_points)
    number = np.cumsum(root) - 1  # roots in increasing order, as SciPy's search from point 0 finds them
    return int(root.sum()), number[parent].astype(np.int32)


def orient_triangles(points: np.ndarray, faces: np.ndarray, table: EdgeTable | None = None, *,
                     summary: tuple | None = None) -> np.ndarray:
    """Wind the triangles consistently; closed components outward, open ones by majority.

    ``table`` is the :func:`edge_table` of ``faces`` when the caller has it already; or instead its
    ``summary``, :func:`orientation_summary` of it, all that is needed of it.
    """
    n = len(points)
    if summary is None:
        summary = orientation_summary(edge_table(faces, n) if table is None else table)
    ends, open_face, consistent = summary
    if consistent:
        oriented, kept = faces.copy(), np.ones(len(faces), dtype=bool)  # only whole components may turn
    else:
        oriented, kept = _propagate_winding(points, faces)
    # (Rewinding a triangle keeps its sides: the input's edge use holds for the oriented triangles.)
    _, labels = connected_components(ends, n)
    component = labels[oriented[:, 0]]
    n_comp = labels.max() + 1
    is_open = np.bincount(component, open_face, minlength=n_comp) > 0
    centred = points - points.mean(axis=0)
    volume, kept_area, total_area = np.zeros(n_comp), np.zeros(n_comp), np.zeros(n_comp)
    for first in range(0, len(oriented), _BLOCK):  # per component, in blocks of triangles
        block = slice(first, first + _BLOCK)
        doubled = face_normals(centred, oriented[block])
        apex = np.take(centred, oriented[block, 0], axis=0)
        volume += np.bincount(component[block], np.einsum("ij,ij->i", apex, doubled), minlength=n_comp)
        area = np.sqrt(np.einsum("ij,ij->i", doubled, doubled))
        kept_area += np.bincount(component[block], area * kept[block], minlength=n_comp)
        total_area += np.bincount(component[block], area, minlength=n_comp)
    flip = np.where(is_open, kept_area < 0.5 * total_area, volume < 0)
    oriented[flip[component]] = oriented[flip[component]][:, [0, 2, 1]]
    return oriented


def orientation_summary(table: EdgeTable) -> tuple:
    """What :func:`orient_triangles` needs of an edge table: its edges, which triangles touch a border, and
    whether the winding is consistent (a few bytes a triangle, against the table's dozens)."""
    return table.ends, (table.use == 1).reshape(3, -1).any(axis=0), table.consistent


def _propagate_winding(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """VTK's consistent winding of ``faces``, and whether each triangle kept its input winding."""
    import pyvista as pv
    from vtkmodules.vtkFiltersCore import vtkPolyDataNormals

    poly = pv.PolyData(points, faces=cell_array(faces))
    normals = vtkPolyDataNormals()
    normals.SetInputData(poly)
    normals.SplittingOff()
    normals.ConsistencyOn()
    normals.AutoOrientNormalsOff()
    normals.NonManifoldTraversalOn()
    normals.ComputeCellNormalsOff()
    normals.Update()
    out = pv.wrap(normals.GetOutput())
    oriented = np.asarray(out.regular_faces, dtype=np.int64).reshape(-1, 3)
    if oriented.shape != faces.shape or out.n_points != len(points):
        oriented = faces.copy()  # VTK gave up (should not happen); keep the input winding

    # Does each triangle keep its input winding? (oriented row is a rotation of the input row)
    position = np.argmax(faces == oriented[:, :1], axis=1)
    kept = oriented[:, 1] == faces[np.arange(len(faces)), (position + 1) % 3]
    return oriented, kept
