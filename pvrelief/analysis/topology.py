"""Compact adjacency for walking a triangle mesh, built once on the host with NumPy.

Edge slot ``s`` of a triangle ``(v0, v1, v2)`` is the edge ``(v_s, v_{s+1})``.
``neighbours[t, s]`` is ``4 * u + r`` when triangle ``u`` shares that edge in its
slot ``r``, and ``-1`` on a boundary or a non-manifold edge (shared by more than two
triangles), which end a walk. Triangles with a repeated vertex are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvrelief._mesh import edge_table


@dataclass
class MeshTopology:
    triangles: np.ndarray  # (m, 3) int32, non-degenerate
    neighbours: np.ndarray  # (m, 3) int32, 4 * triangle + slot, or -1
    ring_start: np.ndarray  # (n + 1,) int32, CSR offsets into ring_triangles
    ring_triangles: np.ndarray  # triangles around each vertex
    consistent: bool  # every manifold edge is walked in opposite directions by its two triangles
    closed: bool  # no boundary or non-manifold edge

    def flipped(self) -> MeshTopology:
        """The same mesh with every triangle's orientation reversed: (v0, v1, v2) -> (v0, v2, v1)."""
        # slot s of the flipped triangle is slot (2 - s) of the original, on both sides of an edge
        nbr = self.neighbours[:, ::-1]
        nbr = np.where(nbr >= 0, (nbr & ~3) | (2 - (nbr & 3)), -1).astype(np.int32)
        return MeshTopology(
            triangles=np.ascontiguousarray(self.triangles[:, [0, 2, 1]]),
            neighbours=np.ascontiguousarray(nbr),
            ring_start=self.ring_start,
            ring_triangles=self.ring_triangles,
            consistent=self.consistent,
            closed=self.closed,
        )


def max_walk_steps(kmax: int) -> int:
    """Bound on the triangles one walk of ``kmax`` samples may visit (dt is half an edge, so ~kmax/2 are typical)."""
    return 8 * kmax + 64


def build_topology(triangles: np.ndarray, n_points: int) -> MeshTopology:
    """Return the adjacency of ``triangles`` (an ``(m, 3)`` integer array).

    In 32-bit indices and in blocks of half-edges, without sorting them: the
    edges are :func:`pvrelief._mesh.edge_table`'s, the partner of a half-edge
    on a manifold edge is the other half-edge of its edge (their numbers'
    sum less its own), and the triangles around each vertex come from the
    transposed incidence matrix (a counting sort), in increasing order.
    """
    import scipy.sparse as sp

    tris = np.asarray(triangles).reshape(-1, 3)
    distinct = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 2] != tris[:, 0])
    tris = np.ascontiguousarray(tris if distinct.all() else tris[distinct], dtype=np.int32)
    m = len(tris)
    if m == 0:  # no triangle: no walk starts anywhere
        return MeshTopology(triangles=tris, neighbours=np.zeros((0, 3), dtype=np.int32),
                            ring_start=np.zeros(n_points + 1, dtype=np.int32),
                            ring_triangles=np.zeros(0, dtype=np.int32), consistent=True, closed=False)
    table = edge_table(tris, n_points)  # half-edge k = s * m + t is slot s of triangle t
    n_half = 3 * m
    # per edge, the sum of its half-edges' numbers (exact in float64)
    total = np.bincount(table.edge, np.arange(n_half, dtype=np.float64), minlength=len(table.count))
    neighbours = np.full((m, 3), -1, dtype=np.int32)
    consistent = True
    for first in range(0, n_half, _BLOCK):
        half = np.arange(first, min(first + _BLOCK, n_half))
        edge = table.edge[half]
        half = half[table.count[edge] == 2]  # manifold interior edges only
        partner = total[table.edge[half]].astype(np.int64) - half
        neighbours[half % m, half // m] = 4 * (partner % m) + partner // m
        consistent &= bool(np.all(table.half[half, 0] == table.half[partner, 1]))  # walked in opposite directions
    closed = bool(np.all(table.count == 2)) and m > 0
    del table, total
    incidence = sp.csr_matrix((np.ones(n_half, dtype=np.int8), tris.ravel(), np.arange(0, n_half + 1, 3)),
                              shape=(m, n_points))
    around = incidence.tocsc()  # column v: the triangles at vertex v, increasing
    return MeshTopology(
        triangles=tris,
        neighbours=neighbours,
        ring_start=around.indptr.astype(np.int32),
        ring_triangles=around.indices.astype(np.int32),
        consistent=consistent,
        closed=closed,
    )


# Half-edges per block of build_topology (bounds its temporaries).
_BLOCK = 1 << 21
