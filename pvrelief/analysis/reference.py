"""The NumPy reference analysis: the same walks and fits as the OpenCL kernels, in float64.

Used when OpenCL is unavailable and by the tests to check the kernels. It is
vectorised over all walks (meshes) or all pixels (grids) but is far slower than
the kernels; keep it for small inputs.
"""

from __future__ import annotations

import numpy as np

from pvrelief._progress import progress as reporter
from pvrelief.analysis.grid_taps import abs_normal_dot, sample_taps
from pvrelief.analysis.inputs import ReliefGrid, ReliefMesh, grid_normals, grid_window
from pvrelief.analysis.topology import max_walk_steps


def solve_fits(mk, rk, eta_sum, a, b, h0, dt):
    """Vectorised counterpart of ``write_fit`` (kernels/relief_fit.h).

    ``mk`` (w, 7) and ``rk`` (w, 4) are moments in units of k, ``a``/``b`` the
    furthest samples on the negative/positive side. Returns (w, 5) with NaN rows
    for invalid fits.
    """
    w = len(mk)
    out = np.full((w, 5), np.nan)
    ok = (a >= 1) & (b >= 1) & (2 * np.minimum(a, b) >= np.maximum(a, b)) & (mk[:, 0] >= 3.5)
    kn = np.maximum(np.maximum(a, b), 1).astype(np.float64)
    powers = kn[:, None] ** -np.arange(7)
    m = mk * powers
    r = rk * powers[:, :4]
    A = m[:, np.add.outer(np.arange(4), np.arange(4))]  # (w, 4, 4) Hankel
    # same singularity rule as the kernel's Cholesky: a pivot below 1e-6 of its diagonal
    ok &= _cholesky_ok(A)
    c = np.zeros((w, 4))
    if ok.any():
        c[ok] = np.linalg.solve(A[ok], r[ok][..., None])[..., 0]
    length = (kn * dt)[:, None] ** -np.arange(4)
    out[ok, :4] = c[ok] * length[ok]
    out[ok, 0] += h0[ok]
    out[ok, 4] = eta_sum[ok] / mk[ok, 0]
    return out


def _cholesky_ok(A):
    L = np.zeros_like(A)
    ok = np.ones(len(A), dtype=bool)
    for i in range(4):
        for j in range(i + 1):
            s = A[:, i, j] - np.sum(L[:, i, :j] * L[:, j, :j], axis=1)
            if i == j:
                good = s > 1e-6 * A[:, i, i]
                ok &= good
                L[:, i, i] = np.sqrt(np.where(good, s, 1.0))
            else:
                L[:, i, j] = s / L[:, j, j]
    return ok


def contiguous_moments(a, b):
    """``sum_k k^p``, p = 0..6, over k = -a..b."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    m = np.zeros((len(a), 7))
    for p in range(7):
        ks = np.arange(0, int(max(a.max(initial=0), b.max(initial=0))) + 1, dtype=np.float64) ** p
        cum = np.cumsum(ks) - (1.0 if p == 0 else 0.0)  # S_p(n) = sum_{k=1..n} k^p
        sb, sa = cum[b.astype(int)], cum[a.astype(int)]
        m[:, p] = sb + (-sa if p % 2 else sa)
    m[:, 0] += 1.0
    return m


# ----------------------------------------------------------------------------- meshes


class _Ends:
    """One end of the edge a walk crosses, for many walks at once."""

    def __init__(self, ids, vertex_data, b, q):
        self.set(ids, vertex_data, b, q)

    def set(self, ids, vertex_data, b, q):
        pos, height, normal = vertex_data
        self.id = ids
        self.p = pos[ids]
        self.h = height[ids]
        self.nq = np.einsum("ij,ij->i", normal[ids], q)
        self.d = np.einsum("ij,ij->i", q, self.p - b)

    def take(self, other, mask):
        for name in ("id", "p", "h", "nq", "d"):
            getattr(self, name)[mask] = getattr(other, name)[mask]

    def copy(self):
        clone = object.__new__(_Ends)
        for name in ("id", "p", "h", "nq", "d"):
            setattr(clone, name, getattr(self, name).copy())
        return clone


def _start_exits(topo, points, valid, centres, directions, q, t):
    """For every walk (vertex of ``centres``, direction): start triangle and slot of each side, -1 when none."""
    n_walks = len(centres) * directions
    start_tri = np.full((n_walks, 2), -1, dtype=np.int64)
    start_slot = np.zeros((n_walks, 2), dtype=np.int64)
    ring_len = np.diff(topo.ring_start)[centres]
    ring_position = np.repeat(np.arange(len(centres)), ring_len)  # the walks' vertex, by its place in centres
    ring_vertex = centres[ring_position]
    ring = (np.arange(int(ring_len.sum())) - np.repeat(np.cumsum(ring_len) - ring_len, ring_len)
            + np.repeat(topo.ring_start[centres], ring_len))  # the ring entries of the centres, in ring order
    ring_triangles = topo.ring_triangles[ring]
    tv = topo.triangles[ring_triangles].astype(np.int64)
    corner = np.argmax(tv == ring_vertex[:, None], axis=1)
    slot = (corner + 1) % 3
    rows = np.arange(len(tv))
    ia, ic = tv[rows, slot], tv[rows, (slot + 1) % 3]
    for i in range(directions):
        w = ring_position * directions + i
        b = points[ring_vertex]
        da = np.einsum("ij,ij->i", q[w], points[ia] - b)
        dc = np.einsum("ij,ij->i", q[w], points[ic] - b)
        crosses = ((da >= 0) != (dc >= 0)) & valid[ia] & valid[ic] & valid[ring_vertex]
        s = np.where(crosses, da / np.where(crosses, da - dc, 1.0), 0.0)
        x = points[ia] + s[:, None] * (points[ic] - points[ia])
        along = np.einsum("ij,ij->i", x - b, t[w])
        side = np.where(along > 0, 0, 1)
        score = np.abs(along)
        keep = np.flatnonzero(crosses & (score > 0))
        # the kernel keeps the first strictly largest score in ring order
        order = keep[np.lexsort((-keep, score[keep]))]
        start_tri[w[order], side[order]] = ring_triangles[order]
        start_slot[w[order], side[order]] = slot[order]
    return start_tri, start_slot


def fit_mesh(mesh: ReliefMesh, frame: np.ndarray, scales, directions: int, dt: float, *, vertices=None,
             progress_bar=False, progress=None):
    """Return the ``(n, D, S, 5)`` fits of ``mesh`` (float64), mirroring ``kernels/mesh_walk.cl``.

    ``vertices``: the vertices to fit (a ``range`` or indices), in this order; default all.
    """
    centres = np.arange(len(mesh.points)) if vertices is None else np.asarray(vertices, dtype=np.int64).ravel()
    n = len(centres)
    ks = np.array([(s - 1) // 2 for s in scales])
    kmax = int(ks[-1])
    n_scales = len(ks)
    topo = mesh.topology
    points, height, normal = mesh.points, mesh.height, mesh.detail_normal
    vertex_data = (points, height, normal)
    vertex = np.repeat(centres, directions)
    theta = np.pi * np.tile(np.arange(directions), n) / directions
    nb, e1 = mesh.base_normal[vertex], frame[vertex]
    e2 = np.cross(nb, e1)
    t = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2
    q = np.cross(t, nb)
    b = points[vertex]
    h0 = height[vertex]
    nq0 = np.einsum("ij,ij->i", normal[vertex], q)
    n_walks = len(vertex)
    start_tri, start_slot = _start_exits(topo, points, mesh.valid, centres, directions, q, t)

    acc = np.zeros((n_walks, n_scales, 5))
    acc[:, :, 4] = np.abs(nq0)[:, None]
    reach = np.zeros((n_walks, 2), dtype=np.int64)
    tri_v = topo.triangles.astype(np.int64)
    if not len(tri_v):  # every triangle degenerate: no walk can start
        tri_v = np.zeros((1, 3), dtype=np.int64)
    with reporter(2 * max_walk_steps(kmax), "relief analysis (NumPy)", bar=progress_bar, callback=progress) as bar:
        for side, sign in ((0, 1.0), (1, -1.0)):
            R = np.zeros((n_walks, 5))
            k = np.ones(n_walks, dtype=np.int64)
            j = np.zeros(n_walks, dtype=np.int64)
            tri = start_tri[:, side].copy()
            slot = start_slot[:, side].copy()
            active = tri >= 0
            safe_tri = np.where(active, tri, 0)
            ia = tri_v[safe_tri, slot]
            ic = tri_v[safe_tri, (slot + 1) % 3]
            A, C = _Ends(ia, vertex_data, b, q), _Ends(ic, vertex_data, b, q)
            P, hP, nqP, tP = b.copy(), h0.copy(), nq0.copy(), np.zeros(n_walks)
            for _ in range(max_walk_steps(kmax)):
                bar.update(1)
                if not active.any():
                    break
                s = A.d / np.where(active, A.d - C.d, 1.0)
                X = A.p + s[:, None] * (C.p - A.p)
                hX = A.h + s * (C.h - A.h)
                nqX = A.nq + s * (C.nq - A.nq)
                L = np.linalg.norm(X - P, axis=1)
                while True:
                    emit = np.flatnonzero(active & (k <= kmax) & (k * dt <= tP + L))
                    if not len(emit):
                        break
                    Le = L[emit]
                    f = np.where(Le > 0, (k[emit] * dt - tP[emit]) / np.where(Le > 0, Le, 1.0), 1.0)
                    hk = hP[emit] + f * (hX[emit] - hP[emit]) - h0[emit]
                    kk = sign * k[emit]
                    R[emit, 0] += hk
                    R[emit, 1] += hk * kk
                    R[emit, 2] += hk * kk**2
                    R[emit, 3] += hk * kk**3
                    R[emit, 4] += np.abs(nqP[emit] + f * (nqX[emit] - nqP[emit]))
                    closing = emit[k[emit] == ks[np.minimum(j[emit], n_scales - 1)]]
                    closing = closing[j[closing] < n_scales]
                    acc[closing, j[closing]] += R[closing]
                    j[closing] += 1
                    k[emit] += 1
                active &= k <= kmax
                tP, P, hP, nqP = tP + L, X, hX, nqX
                nbr = topo.neighbours[np.where(active, tri, 0), np.where(active, slot, 0)].astype(np.int64)
                active &= nbr >= 0
                tri = np.where(active, nbr >> 2, tri)
                ns = np.where(active, nbr & 3, 0)
                tv = tri_v[np.where(active, tri, 0)]
                rows = np.arange(n_walks)
                first = tv[rows, ns]
                ie = tv[rows, (ns + 2) % 3]
                swap = active & (first != A.id)
                A_old = A.copy()
                A.take(C, swap)
                C.take(A_old, swap)
                E = _Ends(ie, vertex_data, b, q)
                active &= mesh.valid[ie]
                same = (E.d >= 0) == (A.d >= 0)
                via_c = active & same  # leaves through (C, E)
                via_a = active & ~same  # leaves through (E, A)
                A_old = A.copy()
                A.take(C, via_c)
                C.take(E, via_c)
                C.take(A_old, via_a)
                A.take(E, via_a)
                slot = np.where(via_c, (ns + 1) % 3, np.where(via_a, (ns + 2) % 3, slot))
            for jj in range(n_scales):
                still = j <= jj
                acc[still, jj] += R[still]
            reach[:, side] = k - 1

    fits = np.empty((n_walks, n_scales, 5))
    for jj, kj in enumerate(ks):
        a = np.minimum(reach[:, 1], kj)
        bb = np.minimum(reach[:, 0], kj)
        fits[:, jj] = solve_fits(contiguous_moments(a, bb), acc[:, jj, :4], acc[:, jj, 4], a, bb, h0, dt)
    return fits.reshape(n, directions, n_scales, 5)


class MeshWalks:
    """:class:`pvrelief.analysis.opencl.MeshWalks` in NumPy: the fits of a mesh, vertex set by set (float64)."""

    def __init__(self, mesh: ReliefMesh, frame: np.ndarray, scales, directions: int, dt: float):
        self.mesh, self.frame, self.scales, self.directions, self.dt = mesh, frame, scales, directions, dt
        self.order = np.arange(len(mesh.points))  # the mesh's own: the vectorised walks care for no order

    def fit(self, vertices, *, progress=None) -> np.ndarray:
        """The ``(len(vertices), D, S, 5)`` fits of ``vertices`` (a ``range`` or indices)."""
        indices = np.asarray(vertices if not isinstance(vertices, range) else np.arange(vertices.start, vertices.stop))
        if indices.size and (indices.min() < 0 or indices.max() >= len(self.mesh.points)):
            raise ValueError(f"vertices must be indices within 0..{len(self.mesh.points) - 1}")
        fits = fit_mesh(self.mesh, self.frame, self.scales, self.directions, self.dt, vertices=indices)
        if progress is not None:
            progress.update(len(fits))
        return fits


# ----------------------------------------------------------------------------- grids


def fit_grid(grid: ReliefGrid, scales, directions: int, dt: float, *, window=None, progress_bar=False,
             progress=None):
    """Return the ``(cells, D, S, 5)`` fits of a height field (float64), mirroring ``kernels/grid_fits.cl``.

    ``window`` as in :func:`pvrelief.analysis.opencl.fit_grid` (here every cell is fitted, then the window cut).
    """
    ny, nx = grid.shape
    (r0, r1), (c0, c1) = grid_window(grid.shape, window)
    ks = [(s - 1) // 2 for s in scales]
    kmax = ks[-1]
    normals = grid_normals(grid.height, grid.dx, grid.dy, grid.valid)
    fits = np.empty((ny * nx, directions, len(ks), 5))
    h0 = grid.height.ravel()
    with reporter(directions, "relief analysis (NumPy)", bar=progress_bar, callback=progress) as bar:
        for i in range(directions):
            theta = np.pi * i / directions
            offsets, weights = sample_taps(theta, kmax, dt, grid.dx, grid.dy)
            a_grid = abs_normal_dot(normals, theta)
            mk = np.zeros((ny * nx, 7))
            rk = np.zeros((ny * nx, 4))
            eta = np.zeros(ny * nx)
            far = np.zeros((ny * nx, 2), dtype=np.int64)  # furthest sample present, t > 0 and t < 0
            j = 0
            for step in range(kmax + 1):
                for k in ((0,) if step == 0 else (step, -step)):
                    present, hk, ak = _grid_sample(grid, a_grid, offsets[k + kmax], weights[k + kmax])
                    hk = np.where(present, hk - grid.height, 0.0).ravel()
                    pr = present.ravel().astype(np.float64)
                    mk += pr[:, None] * float(k) ** np.arange(7)
                    rk += hk[:, None] * float(k) ** np.arange(4)
                    eta += np.where(present, ak, 0.0).ravel()
                    if k > 0:
                        far[pr > 0, 0] = k
                    elif k < 0:
                        far[pr > 0, 1] = -k
                if step == ks[j]:
                    fits[:, i, j] = solve_fits(mk, rk, eta, far[:, 1], far[:, 0], h0, dt)
                    j += 1
            bar.update(1)
    fits[~grid.valid.ravel()] = np.nan
    if (r0, r1, c0, c1) == (0, ny, 0, nx):
        return fits
    return fits.reshape(ny, nx, *fits.shape[1:])[r0:r1, c0:c1].reshape(-1, *fits.shape[1:])


def _grid_sample(grid: ReliefGrid, a_grid, offsets, weights):
    """Bilinear sample at the same offset from every pixel: (present, h, |n.q|), each (ny, nx)."""
    ny, nx = grid.shape
    rows, cols = np.mgrid[0:ny, 0:nx]
    present = np.ones((ny, nx), dtype=bool)
    h = np.zeros((ny, nx))
    a = np.zeros((ny, nx))
    for (oc, orow), w in zip(offsets, weights):
        if w == 0.0:
            continue
        c, r = cols + oc, rows + orow
        inside = (c >= 0) & (c < nx) & (r >= 0) & (r < ny)
        cc, rr = np.clip(c, 0, nx - 1), np.clip(r, 0, ny - 1)
        present &= inside & grid.valid[rr, cc]
        h += w * grid.height[rr, cc]
        a += w * a_grid[rr, cc]
    return present, h, a
