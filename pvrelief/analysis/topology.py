"""Compact adjacency for walking a triangle mesh, built once on the host with NumPy.

Edge slot ``s`` of a triangle ``(v0, v1, v2)`` is the edge ``(v_s, v_{s+1})``.
``neighbours[t, s]`` is ``4 * u + r`` when triangle ``u`` shares that edge in its
slot ``r``, and ``-1`` on a boundary or a non-manifold edge (shared by more than two
triangles), which end a walk. Triangles with a repeated vertex are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvrelief._mesh import edge_keys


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
    """Return the adjacency of ``triangles`` (an ``(m, 3)`` integer array)."""
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    distinct = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 2] != tris[:, 0])
    tris = tris[distinct]
    m = len(tris)

    # every half-edge: its triangle, slot and the undirected edge key
    a = tris.ravel()
    b = np.roll(tris, -1, axis=1).ravel()
    key = edge_keys(a, b, n_points)
    half = np.arange(3 * m)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    starts = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
    counts = np.diff(np.r_[starts, len(sorted_key)])
    pairs = starts[counts == 2]  # manifold interior edges only
    first, second = order[pairs], order[pairs + 1]
    consistent = bool(np.all(a[first] == b[second]))
    neighbours = np.full(3 * m, -1, dtype=np.int64)
    neighbours[first] = 4 * (half[second] // 3) + half[second] % 3
    neighbours[second] = 4 * (half[first] // 3) + half[first] % 3

    corner_vertex = tris.ravel()
    ring_order = np.argsort(corner_vertex, kind="stable")
    ring_start = np.zeros(n_points + 1, dtype=np.int64)
    np.cumsum(np.bincount(corner_vertex, minlength=n_points), out=ring_start[1:])
    return MeshTopology(
        triangles=tris.astype(np.int32),
        neighbours=neighbours.reshape(m, 3).astype(np.int32),
        ring_start=ring_start.astype(np.int32),
        ring_triangles=(ring_order // 3).astype(np.int32),
        consistent=consistent,
        closed=bool(np.all(counts == 2)) and m > 0,
    )
