"""Triangle-mesh helpers shared by the decomposition and the analysis: normals, orientation."""

from __future__ import annotations

import numpy as np
import pyvista as pv
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components


def face_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per triangle ``(b - a) x (c - a)``: twice the area times the unit normal."""
    a, b, c = (points[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def vertex_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of consistently wound triangles; (0, 0, 1) where undefined."""
    cross = face_normals(points, faces)
    corners = faces.ravel()
    normals = np.stack(
        [np.bincount(corners, weights=np.repeat(cross[:, axis], 3), minlength=len(points)) for axis in range(3)], axis=1
    )
    length = np.linalg.norm(normals, axis=1)
    bad = length <= 0
    normals[bad] = (0.0, 0.0, 1.0)
    length[bad] = 1.0
    return normals / length[:, None]


def cell_array(faces: np.ndarray) -> np.ndarray:
    """VTK's flat cell array ``[3, a, b, c, 3, ...]`` of ``(m, 3)`` triangles."""
    return np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()


def half_edges(faces: np.ndarray) -> np.ndarray:
    """The directed edges ``(v_s, v_s+1)`` of ``(m, 3)`` triangles, slot by slot: row ``s * m + t`` is slot ``s`` of ``t``."""
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def edge_keys(a: np.ndarray, b: np.ndarray, n_points: int) -> np.ndarray:
    """One integer per undirected edge ``{a, b}``: the two half-edges of an edge share it."""
    return np.minimum(a, b) * n_points + np.maximum(a, b)


def edge_use(keys: np.ndarray) -> np.ndarray:
    """For each half-edge, how many half-edges lie on its edge (1 on a boundary, 2 inside, more if non-manifold)."""
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    return counts[inverse]


def orient_triangles(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Wind the triangles consistently; closed components outward, open ones by majority."""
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

    n = len(points)
    edges = half_edges(oriented)
    open_face = np.zeros(len(faces), dtype=bool)
    boundary = edge_use(edge_keys(edges[:, 0], edges[:, 1], n)) == 1
    np.logical_or.at(open_face, np.tile(np.arange(len(faces)), 3), boundary)

    graph = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    component = labels[oriented[:, 0]]
    n_comp = labels.max() + 1
    is_open = np.bincount(component, open_face, minlength=n_comp) > 0
    centred = points - points.mean(axis=0)
    cross = face_normals(centred, oriented)
    volume = np.bincount(component, np.einsum("ij,ij->i", centred[oriented[:, 0]], cross), minlength=n_comp)
    area = np.linalg.norm(cross, axis=1)
    kept_area = np.bincount(component, area * kept, minlength=n_comp)
    total_area = np.bincount(component, area, minlength=n_comp)
    flip = np.where(is_open, kept_area < 0.5 * total_area, volume < 0)
    oriented[flip[component]] = oriented[flip[component]][:, [0, 2, 1]]
    return oriented
