"""Each triangle of a surface cut into ``k x k`` triangles by a lattice whose points its neighbours share.

Lattice point ``(i, j)`` of triangle ``(c0, c1, c2)``, ``i + j <= k``, has the
barycentric coordinates ``((k - i - j) / k, i / k, j / k)``. Points on an
edge (and the corners) are made once and shared by the triangles on both
sides, so the fine mesh is one surface wherever the coarse one is: slices walk
across its edges, the atlas' seams included.

Examples
--------
>>> import numpy as np
>>> from pvrelief.displacement.lattice import Lattice
>>> lattice = Lattice(np.array([[0, 1, 2], [2, 1, 3]]), 4, k=3)
>>> lattice.n_points, len(lattice.triangles)   # 4 corners, 5 edges of 2 points, 2 interior points
(16, 18)
"""

from __future__ import annotations

import numpy as np

from pvrelief._mesh import edge_keys


def lattice_points(k: int) -> np.ndarray:
    """The ``(i, j)`` of the lattice points of one triangle, ``((k + 1) (k + 2) / 2, 2)``, row by row (``j`` outer)."""
    rows = [np.stack([np.arange(k + 1 - j), np.full(k + 1 - j, j)], axis=1) for j in range(k + 1)]
    return np.concatenate(rows).astype(np.int64)


def lattice_index(i, j, k: int):
    """The position of lattice point ``(i, j)`` in :func:`lattice_points`."""
    return j * (k + 1) - j * (j - 1) // 2 + i


class Lattice:
    """The lattice of ``triangles`` ``(m, 3)`` on ``n_points`` points, ``k`` steps a side.

    Attributes
    ----------
    k : int
    ij : ((k+1)(k+2)/2, 2) int64
        The lattice points of a triangle (:func:`lattice_points`).
    index : (m, (k+1)(k+2)/2) int64
        The fine point of each lattice point of each triangle.
    n_points : int
        Fine points: the corners (the surface's points), then ``k - 1`` per edge, then the interiors.
    triangles : (m k^2, 3) int64
        The fine triangles, wound as their coarse triangle.
    """

    def __init__(self, triangles, n_points: int, *, k: int):
        triangles = np.asarray(triangles, dtype=np.int64)
        m = len(triangles)
        self.k = k
        self.ij = lattice_points(k)
        i, j = self.ij[:, 0], self.ij[:, 1]
        index = np.empty((m, len(self.ij)), dtype=np.int64)
        c0, c1, c2 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
        # the corners
        for (ci, cj), corner in (((0, 0), c0), ((k, 0), c1), ((0, k), c2)):
            index[:, lattice_index(ci, cj, k)] = corner
        # the edges: k - 1 points each, numbered from the edge's lower point
        a = np.concatenate([c0, c0, c1])
        b = np.concatenate([c1, c2, c2])
        keys = edge_keys(np.minimum(a, b), np.maximum(a, b), n_points)
        unique, edge_of = np.unique(keys, return_inverse=True)
        edge_of = edge_of.reshape(3, m)
        first_edge_point = n_points
        steps = np.arange(1, k)
        for side, (u, v, where) in enumerate(((c0, c1, (steps, 0 * steps)), (c0, c2, (0 * steps, steps)),
                                              (c1, c2, (k - steps, steps)))):
            forward = u < v  # from the edge's lower point
            along = np.where(forward[:, None], steps[None, :] - 1, k - 1 - steps[None, :])
            index[:, lattice_index(*where, k)] = first_edge_point + edge_of[side][:, None] * (k - 1) + along
        first_interior = first_edge_point + len(unique) * (k - 1)
        interior = np.flatnonzero((i > 0) & (j > 0) & (i + j < k))
        index[:, interior] = first_interior + np.arange(m)[:, None] * len(interior) + np.arange(len(interior))
        self.index = index
        self.n_points = int(first_interior + m * len(interior))
        # the fine triangles: up (i, j), (i+1, j), (i, j+1); down (i+1, j), (i+1, j+1), (i, j+1)
        up = self.ij[i + j <= k - 1]
        down = self.ij[i + j <= k - 2]
        local = np.concatenate([
            np.stack([lattice_index(up[:, 0], up[:, 1], k), lattice_index(up[:, 0] + 1, up[:, 1], k),
                      lattice_index(up[:, 0], up[:, 1] + 1, k)], axis=1),
            np.stack([lattice_index(down[:, 0] + 1, down[:, 1], k), lattice_index(down[:, 0] + 1, down[:, 1] + 1, k),
                      lattice_index(down[:, 0], down[:, 1] + 1, k)], axis=1),
        ])
        self.triangles = index[:, local].reshape(-1, 3)

    def barycentric(self) -> np.ndarray:
        """Barycentric coordinates ``((k+1)(k+2)/2, 3)`` of the lattice points."""
        i, j = self.ij[:, 0] / self.k, self.ij[:, 1] / self.k
        return np.stack([1.0 - i - j, i, j], axis=1)

    def first_slots(self) -> np.ndarray:
        """For each fine point, one ``(triangle, lattice point)`` slot of :attr:`index` that holds it (flat)."""
        slot = np.empty(self.n_points, dtype=np.int64)
        flat = self.index.ravel()
        slot[flat[::-1]] = np.arange(len(flat))[::-1]
        return slot

    def locate(self, triangle, bary):
        """The fine points ``(t, 3)`` and weights ``(t, 3)`` of points at ``bary`` ``(t, 3)`` in coarse ``triangle``."""
        k = self.k
        x, y = bary[:, 1] * k, bary[:, 2] * k
        i = np.clip(np.floor(x), 0, k - 1).astype(np.int64)
        j = np.clip(np.floor(y), 0, k - 1).astype(np.int64)
        over = i + j > k - 1  # on the far edge: into the last cell
        i = np.where(over, np.maximum(k - 1 - j, 0), i)
        fx, fy = x - i, y - j
        down = (fx + fy > 1.0) & (i + j <= k - 2)
        rows = triangle[:, None]
        up_points = np.stack([lattice_index(i, j, k), lattice_index(i + 1, j, k), lattice_index(i, j + 1, k)], axis=1)
        down_points = np.stack([lattice_index(i + 1, j, k), lattice_index(i + 1, j + 1, k),
                                lattice_index(i, j + 1, k)], axis=1)
        up_weights = np.stack([1.0 - fx - fy, fx, fy], axis=1)
        down_weights = np.stack([1.0 - fy, fx + fy - 1.0, 1.0 - fx], axis=1)
        local = np.where(down[:, None], down_points, up_points)
        weights = np.where(down[:, None], down_weights, up_weights)
        return self.index[rows, local], weights
