"""The OpenCL analysis (host side): pack the inputs, launch ``kernels/mesh_walk.cl`` and ``grid_fits.cl`` in chunks."""

from __future__ import annotations

import numpy as np

from pvrelief import _opencl as ocl
from pvrelief._progress import progress as reporter
from pvrelief.analysis.grid_taps import abs_normal_dot, sample_taps, support_margin
from pvrelief.analysis.inputs import ReliefGrid, ReliefMesh, grid_normals_by_rows, grid_window
from pvrelief.analysis.topology import max_walk_steps

# Work items per launch: small enough for the progress bar to move and Ctrl-C to land
# within a fraction of a second, large enough to keep both cores busy.
_CHUNK_ITEMS = 1 << 17


def fits_program(grid: bool, scales, directions: int) -> tuple[str, tuple[str, ...]]:
    """The kernel file and build options of the fits of a grid or of a mesh (:func:`pvrelief._opencl.build_program`).

    ``-DRELIEF_D`` and ``-DRELIEF_S`` (combine.cl's names); a grid's also its half-supports ``RELIEF_SCALE_K``
    and their largest (its taps' loops are unrolled for them). The mesh walks take theirs as arguments, so that
    one program serves every scan: a scan's sample counts follow its size, and a build takes seconds.
    """
    options = (f"-DRELIEF_D={directions}", f"-DRELIEF_S={len(scales)}")
    if not grid:
        return "mesh_walk.cl", options
    ks = [(n - 1) // 2 for n in scales]
    return "grid_fits.cl", (*options, f"-DRELIEF_SCALE_K={','.join(map(str, ks))}", f"-DRELIEF_KMAX={ks[-1]}")


def fit_mesh(mesh: ReliefMesh, frame: np.ndarray, scales, directions: int, dt: float, *, progress_bar=False,
             progress=None):
    """Return the ``(n, D, S, 5)`` float32 fits of ``mesh`` computed with OpenCL."""
    n = len(mesh.points)
    walks = MeshWalks(mesh, frame, scales, directions, dt)
    fits = np.empty((n, directions, len(scales), 5), dtype=np.float32)
    block = max(1, _CHUNK_ITEMS * 8 // directions)
    with reporter(n, "relief analysis", bar=progress_bar, callback=progress) as bar:
        for first in range(0, n, block):  # in the walks' order (near vertices together), a block at a time
            vertices = walks.order[first:first + block]
            fits[vertices] = walks.fit(vertices, progress=bar)
    return fits


def _padded4(values, dtype, order=None) -> np.ndarray:
    """``(k, 3)`` values (in ``order``: its rows) as ``(k, 4)`` of ``dtype``, the fourth column 0 (the kernels'
    aligned rows), in blocks of rows."""
    out = np.zeros((len(values), 4), dtype=dtype)
    for first in range(0, len(values), _CHUNK_ITEMS):
        rows = slice(first, first + _CHUNK_ITEMS)
        out[rows, :3] = values[rows] if order is None else values[order[rows]]
    return out


def spatial_order(points: np.ndarray) -> np.ndarray:
    """The points' numbers along a Z-order (Morton) curve through their bounding box: near points, near numbers.

    The walks of nearby vertices cross the same triangles; in this order they
    read the same memory, while a scan's (or a subdivision's) own numbering
    may scatter a neighbourhood over the whole array. A grid of 1024 cells a
    side is fine enough (the order within a cell is the sort's).
    """
    points = np.asarray(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    code = np.zeros(len(points), dtype=np.uint32)
    for axis in range(3):
        cells = np.minimum((points[:, axis] - lo[axis]) / span[axis] * 1024, 1023).astype(np.uint32)
        code |= _spread_bits(cells) << np.uint32(axis)
    return np.argsort(code)


def _spread_bits(x: np.ndarray) -> np.ndarray:
    """The 10 low bits of ``x`` (uint32) spread out to every third bit."""
    x = x & np.uint32(0x3FF)
    for shift, mask in ((16, 0x030000FF), (8, 0x0300F00F), (4, 0x030C30C3), (2, 0x09249249)):
        x = (x | (x << np.uint32(shift))) & np.uint32(mask)
    return x


class MeshWalks:
    """The walks of ``kernels/mesh_walk.cl`` over one mesh: its arrays on the device, fitted vertex set by set.

    :meth:`fit` fits any set of vertices, so that a large mesh can be analysed
    and combined block by block (:mod:`pvrelief.blocks`) with its fits never
    whole in memory. The device holds the mesh renumbered along
    :func:`spatial_order` (vertices, and triangles after their first corner):
    a block of :attr:`order` is a run of neighbouring vertices, whose walks
    share the memory they read. The renumbering keeps every walk's triangles
    and their order around each vertex, so the fits are those of the mesh as
    numbered. The buffers are made once; on a CPU device they are the host
    arrays themselves.
    """

    def __init__(self, mesh: ReliefMesh, frame, scales, directions: int, dt: float, *, consume=False):
        """``consume``: ``mesh`` is given up (its arrays are let go, set to ``None``, as they are copied) and
        ``frame`` is a list holding the frame, emptied: the caller's float64 arrays never all meet the walks'."""
        if consume:
            frame = frame.pop()
        n = len(mesh.valid)
        self.n, self.directions, self.n_scales, self.dt = n, directions, len(scales), float(dt)
        self.program = ocl.build_program(*fits_program(False, scales, directions))
        #: The vertices in the walks' order: ``order[k]`` is the vertex fitted k-th (near vertices together).
        self.order = order = spatial_order(mesh.points).astype(np.int32)
        self._rank = rank = np.empty(n, dtype=np.int32)  # the walks' number of each vertex
        rank[order] = np.arange(n, dtype=np.int32)
        vdata = np.empty((n, 8), dtype=np.float32)
        # relative to the centre: float32 keeps mm-scale edges of georeferenced scans (5e5, 4e6 m)
        lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
        centre = 0.5 * (lo + hi)
        for first in range(0, n, _CHUNK_ITEMS):  # in blocks: no (n, 3) float64 temporary
            rows = order[first:first + _CHUNK_ITEMS]
            block = vdata[first:first + _CHUNK_ITEMS]
            block[:, 0:3] = mesh.points[rows] - centre
            block[:, 3] = mesh.height[rows]
            block[:, 4:7] = mesh.detail_normal[rows]
            block[:, 7] = mesh.valid[rows]
        if consume:
            mesh.points = mesh.height = mesh.detail_normal = None
        base_normal = _padded4(mesh.base_normal, np.float32, order)
        if consume:
            mesh.base_normal = None
        frame = _padded4(frame, np.float32, order)
        triangles, neighbours, ring_start, ring_triangles = _renumbered(mesh.topology, order, rank)
        if consume:
            mesh.topology = None
        theta = np.pi * np.arange(directions) / directions
        self._arrays = [  # kept alive: the buffers may be these very arrays
            vdata, base_normal, frame, triangles, neighbours, ring_start, ring_triangles,
            np.c_[np.cos(theta), np.sin(theta)].astype(np.float32),
            _gains([(s - 1) // 2 for s in scales], dt),
        ]
        ks = np.array([(s - 1) // 2 for s in scales], dtype=np.int32)
        # the half-supports, the largest and the bound on a walk's triangles: arguments, not build options
        self._walk_scales = (ocl.to_device(ks), np.int32(ks[-1]), np.int32(max_walk_steps(int(ks[-1]))))
        self._buffers = [ocl.host_buffer(a, dtype=a.dtype) for a in self._arrays]
        self._kernel = ocl.cl.Kernel(self.program, "mesh_fits")
        self._local_size = ocl.device_variant().mesh_local_size

    def fit(self, vertices, *, progress=None) -> np.ndarray:
        """The ``(len(vertices), D, S, 5)`` float32 fits of ``vertices`` (a ``range`` or indices), in their order.

        ``progress``: an object with ``update(count)`` (a bar), told the vertices fitted chunk by chunk. A
        block of :attr:`order` is fitted as the run it is on the device; any other set, through its list.
        """
        indices = np.arange(vertices.start, vertices.stop, vertices.step) if isinstance(vertices, range) \
            else np.asarray(vertices)
        if indices.size and (indices.min() < 0 or indices.max() >= self.n):
            raise ValueError(f"vertices must be indices within 0..{self.n - 1}")
        walked = self._rank[indices]
        count = len(walked)
        if count and walked[-1] - walked[0] == count - 1 and np.all(np.diff(walked) == 1):
            listed, first = None, int(walked[0])  # a run of the walks' order
        else:
            listed, first = (ocl.to_device(np.ascontiguousarray(walked, dtype=np.int32)) if count else None), 0
        fits = ocl.aligned_empty(max(count, 1) * self.directions * self.n_scales * 5)
        if count:
            out = ocl.host_output(fits)  # the kernel writes the fits in place: no copy back
            local_size = self._local_size
            ocl.launch_chunked(
                self._kernel,
                count,
                lambda start, _: (*self._buffers, listed, np.int32(first + start), np.int32(first + count),
                                  np.int32(first), np.float32(self.dt), *self._walk_scales, out),
                chunk=max(local_size, _CHUNK_ITEMS // self.directions),
                local_size=local_size,
                progress=progress,
            )
            ocl.read_back(out, fits)
            out.release()
        return fits[: count * self.directions * self.n_scales * 5].reshape(count, self.directions, self.n_scales, 5)


def _renumbered(topology, order, rank):
    """The walks' triangles, neighbours and rings: vertices numbered by ``rank`` (``order`` its inverse), the
    triangles sorted by their first corner's new number, each ring kept in its triangles' order. In 32-bit
    indices and in blocks: no temporary of the mesh's size but the triangles' order."""
    import scipy.sparse as sp

    tris = topology.triangles
    m, n = len(tris), len(order)
    # the triangles' order: by their first corner's new number (a counting sort: the transposed incidence)
    by_corner = sp.csr_matrix((np.arange(m, dtype=np.int32), rank[tris[:, 0]], np.arange(m + 1, dtype=np.int32)),
                              shape=(m, n)).tocsc().data
    new_triangle = np.empty(m, dtype=np.int32)
    new_triangle[by_corner] = np.arange(m, dtype=np.int32)
    triangles = np.zeros((m, 4), dtype=np.int32)
    neighbours = np.full((m, 4), -1, dtype=np.int32)
    for first in range(0, m, _CHUNK_ITEMS):
        rows = by_corner[first:first + _CHUNK_ITEMS]
        triangles[first:first + _CHUNK_ITEMS, :3] = rank[tris[rows]]
        old = topology.neighbours[rows]
        across = old >= 0
        neighbours[first:first + _CHUNK_ITEMS, :3] = np.where(
            across, 4 * new_triangle[np.where(across, old, 0) >> 2] + (old & 3), -1)
    del by_corner
    counts = np.diff(topology.ring_start)[order]
    ring_start = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(counts, out=ring_start[1:])
    ring_triangles = np.empty(int(ring_start[-1]), dtype=np.int32)
    for first in range(0, n, _CHUNK_ITEMS):  # each new vertex's ring: its old ring, renumbered
        stop = min(first + _CHUNK_ITEMS, n)
        lo, hi = ring_start[first], ring_start[stop]
        entries = (np.arange(lo, hi, dtype=np.int64) - np.repeat(ring_start[first:stop], counts[first:stop])
                   + np.repeat(topology.ring_start[order[first:stop]], counts[first:stop]))
        ring_triangles[lo:hi] = new_triangle[topology.ring_triangles[entries]]
    return triangles.ravel(), neighbours.ravel(), ring_start, ring_triangles


class _ScaledProgress:
    """Adapt work-item counts to a progress bar counting vertices or pixels."""

    def __init__(self, bar, factor: float):
        self.bar, self.factor = bar, factor

    def update(self, count):
        self.bar.update(round(count * self.factor))


def _ring_taps(offsets, weights, ks, pitch):
    """Merge the taps of each ring of samples per linear offset: (offsets, (sum w k^q)_q, ring ends)."""
    kmax = ks[-1]
    k = np.arange(-kmax, kmax + 1)
    all_off, all_w, ends = [], [], []
    inner = -1
    for kj in ks:
        ring = (np.abs(k) > inner) & (np.abs(k) <= kj)
        linear = (offsets[ring, :, 1] * pitch + offsets[ring, :, 0]).ravel()
        w = weights[ring].ravel()
        kk = np.repeat(k[ring], 4).astype(np.float64)
        used = w > 0
        unique, index = np.unique(linear[used], return_inverse=True)
        merged = np.zeros((len(unique), 4))
        for q in range(4):
            np.add.at(merged[:, q], index, w[used] * kk[used] ** q)
        all_off.append(unique)
        all_w.append(merged)
        ends.append(sum(len(o) for o in all_off))
        inner = kj
    return np.concatenate(all_off).astype(np.int32), np.concatenate(all_w).astype(np.float32), np.array(ends, np.int32)


def _gains(ks, dt):
    """Per scale the pre-inverted normal equations of a complete slice, mapped to world units."""
    gains = []
    for kj in ks:
        k = np.arange(-kj, kj + 1, dtype=np.float64)
        A = np.array([[np.sum(k ** (a + b)) for b in range(4)] for a in range(4)])
        G = np.diag(dt ** -np.arange(4.0)) @ np.linalg.inv(A)
        gains.append([G[0, 0], G[0, 2], G[2, 0], G[2, 2], G[1, 1], G[1, 3], G[3, 1], G[3, 3]])
    return np.asarray(gains, dtype=np.float32)


def fit_grid(grid: ReliefGrid, scales, directions: int, dt: float, *, window=None, progress_bar=False,
             progress=None):
    """Return the ``(cells, D, S, 5)`` float32 fits of a height field computed with OpenCL.

    ``window`` (``(rows, cols)``, two slices of step 1) picks the cells to fit,
    row by row; the others are only sampled (the halo of a tile). Default: all.
    """
    return GridFits(grid, scales, directions, dt).fit(window, progress_bar=progress_bar, progress=progress)


class GridFits:
    """The kernels of ``kernels/grid_fits.cl`` over one height field: its grids on the device, fitted window by window.

    :meth:`fit` fits any window of cells, so that a raster can be analysed and
    combined a band of rows at a time (:func:`pvrelief.blocks.relief_bands`),
    its fits never whole in memory. The padded grids, the normals' terms and
    the taps are made once.
    """

    def __init__(self, grid: ReliefGrid, scales, directions: int, dt: float):
        ny, nx = grid.shape
        self.grid, self.directions, self.dt = grid, directions, float(dt)
        self.ks = ks = [(s - 1) // 2 for s in scales]
        kmax = ks[-1]
        program = ocl.build_program(*fits_program(True, scales, directions))
        self._fast_kernel = ocl.cl.Kernel(program, "grid_fast")
        self._general_kernel = ocl.cl.Kernel(program, "grid_general")
        self._local_size = ocl.device_variant().grid_local_size
        self.reference = reference = float(np.mean(grid.height[grid.valid])) if grid.valid.any() else 0.0

        # padded grids: the largest tap offset around, 8 spare columns for the last vector load of a row
        self.mx, self.my = mx, my = support_margin(directions, kmax, dt, grid.dx, grid.dy)
        self.pitch = pitch = nx + 2 * mx + 8
        padded_shape = (ny + 2 * my, pitch)
        self.grid_size = padded_shape[0] * pitch

        def padded(values):
            out = np.zeros(padded_shape, dtype=np.float32)
            out[my : my + ny, mx : mx + nx] = values
            return out

        # float32 keeps the relief, not the altitude; on a CPU device the buffers are these arrays themselves
        self._h_buf = ocl.host_buffer(padded(grid.height - reference))
        self._valid_buf = ocl.host_buffer(padded(grid.valid))
        thetas = np.pi * np.arange(directions) / directions
        absnq = np.zeros((directions, *padded_shape), dtype=np.float32)
        for rows, normals in grid_normals_by_rows(grid.height, grid.dx, grid.dy, grid.valid):
            for k, theta in enumerate(thetas):
                abs_normal_dot(normals, theta, out=absnq[k, my + rows.start : my + rows.stop, mx : mx + nx])
        self._a_buf = ocl.host_buffer(absnq)
        self._taps = [sample_taps(th, kmax, dt, grid.dx, grid.dy) for th in thetas]
        self._near = None  # cells whose slices may touch nodata: made when first needed
        self._complete = bool(grid.valid.all())
        self._fast_fixed = self._general_fixed = None

    def fit(self, window=None, *, out=None, progress_bar=False, progress=None) -> np.ndarray:
        """The ``(cells, D, S, 5)`` float32 fits of ``window`` (``(rows, cols)``, as :func:`fit_grid`'s), row by row.

        ``out``: a float32 array of at least that size to write them into (its start, reshaped, is returned).
        """
        grid, directions, ks, pitch, mx, my = self.grid, self.directions, self.ks, self.pitch, self.mx, self.my
        (r0, r1), (c0, c1) = grid_window(grid.shape, window)
        wy, wx = r1 - r0, c1 - c0
        queue = ocl.get_queue()
        fast_rows, fast_cols, general = self._kernels_cells(window)
        per_row = (wx + 7) // 8
        padded_general = np.zeros((wy, per_row * 8), dtype=bool)
        padded_general[:, :wx] = general
        general_blocks = np.flatnonzero(padded_general.reshape(wy, per_row, 8).any(axis=2)).astype(np.int32)
        interior_cols, interior_rows = max(0, fast_cols[1] - fast_cols[0]), max(0, fast_rows[1] - fast_rows[0])
        window_args = (np.int32(r0), np.int32(c0), np.int32(wx))

        size = wy * wx * directions * len(ks) * 5
        fits = np.empty(size, dtype=np.float32) if out is None else out.reshape(-1)[:size]
        fits = fits.reshape(wy * wx, directions, len(ks), 5)
        device_out = ocl.host_output(fits)  # the kernels write the fits in place
        total = interior_cols * interior_rows + 8 * len(general_blocks)
        with reporter(total, "relief analysis", bar=progress_bar, callback=progress) as bar:
            if interior_cols and interior_rows:
                if self._fast_fixed is None:
                    ring = [_ring_taps(offsets, weights, ks, pitch) for offsets, weights in self._taps]
                    tap_off = np.concatenate([r[0] for r in ring])
                    tap_w = np.concatenate([r[1] for r in ring])
                    ring_end = np.concatenate([r[2] + sum(len(q[0]) for q in ring[:i]) for i, r in enumerate(ring)])
                    self._fast_fixed = (ocl.to_device(tap_off), ocl.to_device(tap_w),
                                        ocl.to_device(ring_end.astype(np.int32)), ocl.to_device(_gains(ks, self.dt)))
                blocks = (interior_cols + 7) // 8
                rows_per_launch = max(1, (1 << 14) // blocks)
                for row0 in range(fast_rows[0], fast_rows[1], rows_per_launch):
                    rows = min(rows_per_launch, fast_rows[1] - row0)
                    self._fast_kernel(
                        queue, (ocl.round_up(blocks, self._local_size), rows), (self._local_size, 1),
                        self._h_buf, self._a_buf, np.int32(self.grid_size), *self._fast_fixed,
                        np.int32(pitch), np.int32(mx), np.int32(my),
                        np.int32(fast_cols[0]), np.int32(fast_cols[1]), np.int32(row0), np.float32(self.reference),
                        *window_args, device_out,
                    ).wait()  # fmt: skip
                    bar.update(rows * interior_cols)
            if len(general_blocks):
                if self._general_fixed is None:
                    offsets = np.stack([(o[..., 1] * pitch + o[..., 0]) for o, _ in self._taps]).astype(np.int32)
                    weights = np.stack([w for _, w in self._taps]).astype(np.float32)
                    self._general_fixed = (ocl.to_device(offsets.reshape(-1, 4)), ocl.to_device(weights.reshape(-1, 4)))
                ocl.launch_chunked(
                    self._general_kernel, len(general_blocks),
                    lambda start, count: (
                        self._h_buf, self._a_buf, self._valid_buf, np.int32(self.grid_size), *self._general_fixed,
                        ocl.to_device(general_blocks[start : start + count]), np.int32(count),
                        np.int32(pitch), np.int32(mx), np.int32(my), *window_args,
                        np.float32(self.dt), np.float32(self.reference), device_out,
                    ),
                    chunk=max(1, _CHUNK_ITEMS // (8 * directions)), local_size=self._local_size,
                    progress=_ScaledProgress(bar, 8),
                )  # fmt: skip
        ocl.read_back(device_out, fits)
        device_out.release()
        return fits

    def count_valid(self, fits, window=None) -> tuple[int, int]:
        """:func:`pvrelief.analysis.api.valid_fits` of the fits of ``window`` (:meth:`fit`'s): the fast kernel's are
        valid (whole slices on data), so only the other cells are read."""
        general = self._kernels_cells(window)[2].ravel()
        total = fits.size // 5
        return total - int(np.count_nonzero(~np.isfinite(fits[general][..., 4]))), total

    def _kernels_cells(self, window):
        """The rows and columns of ``window`` that the fast kernel fits, and the ``(rows, cols)`` mask of its cells
        that the general kernel fits instead: near the grid's edge, or whose slices touch nodata."""
        grid, mx, my = self.grid, self.mx, self.my
        ny, nx = grid.shape
        (r0, r1), (c0, c1) = grid_window(grid.shape, window)
        fast_rows = (max(r0, my), min(r1, ny - my))
        fast_cols = (max(c0, mx), min(c1, nx - mx))
        general = np.ones((r1 - r0, c1 - c0), dtype=bool)
        if fast_rows[0] < fast_rows[1] and fast_cols[0] < fast_cols[1]:
            general[fast_rows[0] - r0 : fast_rows[1] - r0, fast_cols[0] - c0 : fast_cols[1] - c0] = False
        if not self._complete:
            if self._near is None:
                from scipy import ndimage  # only here: a complete grid does without (and its import time)

                self._near = ndimage.maximum_filter(~grid.valid, size=(2 * my + 1, 2 * mx + 1), mode="constant",
                                                    cval=0)
            general |= self._near[r0:r1, c0:c1]
        return fast_rows, fast_cols, general
