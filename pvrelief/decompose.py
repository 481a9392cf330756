"""Build relief datasets: a smooth base surface plus signed heights.

:func:`decompose` splits a detailed triangle mesh (a raw scan) into a smooth
base surface and the height of the scan above it; :func:`height_field` turns
a 2D array of elevations into a height-field grid, optionally over a
Gaussian-smoothed base.
"""

from __future__ import annotations

import functools
import numbers
import warnings

import numpy as np
import pyvista as pv

from pvrelief import params
from pvrelief._mesh import (
    cell_array, cross, edge_keys, edge_use, face_normals, half_edges, orient_triangles, vertex_normals,
)
from pvrelief._progress import check_progress
from pvrelief._progress import progress as reporter
from pvrelief._validate import check_cells, check_choice, check_positive_float

# SciPy is imported where it is used: `import pvrelief` stays light, and height fields need no sparse solver.

METHODS = ("bilaplacian",)

# Cotangent weights are clamped so that sliver triangles cannot dominate the operator.
_MAX_COT = 100.0
# Relative residual at which the iterative solve stops (about 1e-3 relative error on the heights).
_TOLERANCE = 1e-4
_MAX_ITERATIONS = 1000
# Unknowns at which the multigrid hierarchy stops and the coarsest system is factorised.
_COARSEST = 2000
# Expected Jacobi iterations above which the multigrid preconditioner is cheaper (see _bilaplacian_displacement).
_MULTIGRID_FROM = 160


# --------------------------------------------------------------------------- meshes


def decompose(mesh, *, scale=None, method="bilaplacian", progress_bar=False, progress=None) -> pv.PolyData:
    """Split a detailed triangle mesh into a smooth base surface and relief heights.

    The base ``b`` is a low-pass filtered copy of the vertex positions ``x`` on
    the same triangles; the relief height of a vertex is its signed offset from
    the base along the base normal, ``h = (x - b) . n_B``, so that
    ``b + h n_B`` reproduces the scan exactly along the normal. What is left
    is the smoothing's tangential drift, largest on steep relief walls (99% of
    the vertices of a marble head scan are within 0.3 mean edge lengths). The
    base is kept rather than moved to the foot points ``x - h n_B``, which
    would fold triangles under overhangs.

    Parameters
    ----------
    mesh : pyvista.PolyData
        A surface with polygons (triangulated here); it is not modified.
        Points used by no polygon keep their position and get a height of 0.
    scale : float, optional
        How large a feature may be and still count as relief, as a length in
        the mesh's units. It acts like the sigma of a Gaussian: a sinusoidal
        bump pattern of wavelength ``2 pi scale`` goes half into the base and
        half into the relief; at half that wavelength (features about
        ``1.6 scale`` wide) 94% goes into the relief, at twice that wavelength
        94% stays in the base. Default: ``pvrelief.params.RELIEF_SCALE_FRACTION`` (1%) of the
        bounding-box diagonal, which separates the hair locks of a marble head
        or the ornaments of a crown from the shape they sit on.
    method : str, default: "bilaplacian"
        The smoothing (the only one at present). ``"bilaplacian"``: the base solves the screened
        bi-Laplacian problem ``(M + scale^4 L M^-1 L) b = M x``, with ``L`` the
        cotangent Laplacian and ``M`` the lumped (barycentric) mass matrix,
        i.e. ``b = (I + scale^4 Delta^2)^-1 x``, the filter
        ``1 / (1 + (scale k)^4)`` on a wave of wavenumber ``k``. It keeps
        planes exactly, does not shrink curved shapes much larger than
        ``scale`` (a sphere of radius ``R`` shrinks by the factor
        ``1 / (1 + 4 (scale / R)^4)``: 0.04% in radius for ``R = 10 scale``),
        and it is independent of the tessellation. On an open scan the
        border's conormal flux is taken out of ``L x``, so that the border is
        not drawn inwards and gets no false relief. It is solved as the complex
        shifted system ``(M + i scale^2 L) z = M x`` (whose real part is the
        bi-Laplacian solution) by preconditioned conjugate-orthogonal
        conjugate gradients in single precision (relative residual 1e-4):
        memory ``O(n)``. When ``scale`` spans few edges (the default on a
        scan) the preconditioner is Jacobi, about ``27 scale / mean edge``
        iterations of one sparse product each per coordinate; when it spans
        more (a finer tessellation of the same surface) it is a multigrid
        cycle, about 20 iterations at any resolution, so that the cost grows
        linearly with the vertex count.
    progress_bar : bool, default: False
        Show a progress bar.
    progress : callable, optional
        Called as ``progress(done, total)`` as the steps complete.

    Returns
    -------
    pyvista.PolyData
        The base surface: the same points and triangles as the input
        (polygons triangulated, wound consistently; triangles that repeat a
        vertex dropped), with the input's point arrays (except
        ``Normals``) and the point arrays

        - ``relief_height`` (float32): the signed height, positive outward;
        - ``relief_base_normal`` (float32, ``(n, 3)``): unit normal of the base;
        - ``relief_detail_normal`` (float32, ``(n, 3)``): unit normal of the
          input mesh, with the same orientation as the base normals.

        Closed components get outward normals; open components (scans) keep
        one consistent orientation, that of the majority of their input
        triangles.

    Raises
    ------
    TypeError
        If ``mesh`` is not a PolyData or ``scale`` not a number.
    ValueError
        If ``mesh`` has no polygons or non-finite points, if ``scale`` is not
        positive, or ``method`` unknown.

    Examples
    --------
    >>> import numpy as np
    >>> import pyvista as pv
    >>> import pvrelief
    >>> sphere = pv.Sphere(radius=1.0, theta_resolution=60, phi_resolution=60)
    >>> bumps = 0.02 * np.sin(20 * sphere.points[:, 0])
    >>> scan = sphere.copy()
    >>> scan.points = sphere.points * (1 + bumps)[:, None]
    >>> relief = pvrelief.decompose(scan, scale=0.08)
    >>> sorted(a for a in relief.point_data.keys() if a.startswith("relief_"))
    ['relief_base_normal', 'relief_detail_normal', 'relief_height']
    >>> bool(np.corrcoef(relief["relief_height"], bumps)[0, 1] > 0.95)
    True
    """
    points, faces = _check_mesh(mesh)
    check_choice(method, "method", METHODS)
    check_progress(progress, progress_bar)
    used = np.zeros(len(points), dtype=bool)
    used[faces] = True
    if scale is None:
        lo, hi = points[used].min(axis=0), points[used].max(axis=0)
        scale = params.RELIEF_SCALE_FRACTION * float(np.linalg.norm(hi - lo))
        if scale <= 0:
            raise ValueError("mesh has zero extent: all its polygon points coincide")
    else:
        scale = check_positive_float(scale, "scale")

    with reporter(4, "decompose", bar=progress_bar, callback=progress) as bar:
        bar.set_description("orient")
        edges = half_edges(faces)
        use = edge_use(edge_keys(edges[:, 0], edges[:, 1], len(points)))  # one edge table for both
        flux = _boundary_flux(points, faces, use)
        faces = orient_triangles(points, faces, use)
        bar.update()
        bar.set_description("operator")
        stiffness, mass = _cotangent_operator(points, faces)
        bar.update()
        bar.set_description("solve")
        displacement = _bilaplacian_displacement(points, stiffness, mass, used, scale, flux)
        bar.update()
        bar.set_description("normals")
        base = points + displacement
        base_normal = vertex_normals(base, faces)
        detail_normal = vertex_normals(points, faces)
        height = -np.einsum("ij,ij->i", displacement, base_normal)
        bar.update()

    out = pv.PolyData(base.astype(mesh.points.dtype, copy=False), faces=cell_array(faces))
    for name in mesh.point_data.keys():
        if name != "Normals" and not name.startswith("relief_"):
            out.point_data[name] = np.array(mesh.point_data[name], copy=True)
    out.point_data["relief_height"] = height.astype(np.float32)
    out.point_data["relief_base_normal"] = base_normal.astype(np.float32)
    out.point_data["relief_detail_normal"] = detail_normal.astype(np.float32)
    return out


def _check_mesh(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Return float64 points and an (m, 3) int64 triangle array of a PolyData's polygons."""
    if not isinstance(mesh, pv.PolyData):
        hint = " (for a height field, pass base_scale to height_field)" if isinstance(mesh, pv.ImageData) else ""
        raise TypeError(f"mesh must be a pyvista.PolyData surface, got {type(mesh).__name__}{hint}")
    if mesh.n_points == 0:
        raise ValueError("mesh has no points")
    points = np.asarray(mesh.points, dtype=np.float64)
    if not np.all(np.isfinite(points)):
        raise ValueError("mesh has NaN or infinite point coordinates")
    if mesh.GetNumberOfPolys() == 0 and mesh.GetNumberOfStrips() == 0:
        raise ValueError("mesh has no polygons (points or lines only): decompose needs a surface")
    check_cells(mesh, "mesh")
    cells = np.asarray(mesh.faces)
    if mesh.GetNumberOfStrips() == 0 and len(cells) == 4 * mesh.GetNumberOfPolys() and np.all(cells[::4] == 3):
        faces = cells.reshape(-1, 4)[:, 1:].astype(np.int64)  # triangles already: no copy through VTK
    else:
        surface = pv.PolyData(mesh.points.copy())
        surface.faces = mesh.faces.copy()
        if mesh.GetNumberOfStrips():
            surface.strips = mesh.strips.copy()
        tri = surface.triangulate()
        faces = np.asarray(tri.regular_faces, dtype=np.int64).reshape(-1, 3)
        if tri.n_points != mesh.n_points:
            raise ValueError("mesh could not be triangulated without changing its points")
    # Drop degenerate triangles that repeat a vertex: they carry no area and no orientation.
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    faces = faces[keep]
    if len(faces) == 0:
        raise ValueError("mesh has no non-degenerate triangle")
    return points, faces


def _cotangent_operator(points: np.ndarray, faces: np.ndarray):
    """Cotangent stiffness matrix ``L`` (CSR, positive semi-definite) and lumped mass ``M``."""
    import scipy.sparse as sp

    n = len(points)
    double_area = np.linalg.norm(face_normals(points, faces), axis=1)
    scale = 0.5 / np.maximum(double_area, 1e-300)
    rows, cols, weights = [], [], []
    for k in range(3):
        # The angle at corner k is opposite the edge (k+1, k+2); cot = u.v / |u x v|.
        u = points[faces[:, (k + 1) % 3]] - points[faces[:, k]]
        v = points[faces[:, (k + 2) % 3]] - points[faces[:, k]]
        half_cot = np.einsum("ij,ij->i", u, v) * scale
        rows.append(faces[:, (k + 1) % 3])
        cols.append(faces[:, (k + 2) % 3])
        weights.append(np.clip(half_cot, -0.5 * _MAX_COT, 0.5 * _MAX_COT))
    rows, cols, weights = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    diagonal = np.bincount(rows, weights, minlength=n) + np.bincount(cols, weights, minlength=n)
    # One assembly (duplicates summed): the symmetric off-diagonal entries and the diagonal.
    everything = np.arange(n)
    stiffness = sp.csr_matrix(
        (np.concatenate([-weights, -weights, diagonal]),
         (np.concatenate([rows, cols, everything]), np.concatenate([cols, rows, everything]))),
        shape=(n, n),
    )
    mass = np.bincount(faces.ravel(), np.repeat(double_area / 6.0, 3), minlength=n)
    return stiffness, mass


def _boundary_flux(points: np.ndarray, faces: np.ndarray, use: np.ndarray) -> np.ndarray:
    """The boundary term of ``L x``: per boundary vertex, half its boundary edges' length times their conormal.

    For the cotangent Laplacian, ``(L x)_i`` is ``-(Delta x)_i`` integrated over
    the vertex's cell plus, on a boundary, the flux ``integral phi_i nu ds`` of
    the outward conormal ``nu``. Taking that flux out of the right-hand side
    keeps the boundary of an open scan from being drawn inwards (a flat patch
    is then kept exactly, border included). ``use`` is
    :func:`~pvrelief._mesh.edge_use` of the :func:`~pvrelief._mesh.half_edges` of ``faces`` (any winding).
    """
    n = len(points)
    flux = np.zeros_like(points)
    boundary = use == 1
    if not boundary.any():
        return flux
    edges = half_edges(faces)
    third = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    a, b, c = edges[boundary, 0], edges[boundary, 1], third[boundary]
    edge = points[b] - points[a]
    normal = cross(edge, points[c] - points[a])
    length = np.linalg.norm(normal, axis=1)
    normal /= np.where(length > 0, length, 1.0)[:, None]
    conormal = cross(edge, normal)  # |edge| long, in the face's plane, perpendicular to the edge
    side = np.einsum("ij,ij->i", conormal, points[c] - points[a])
    conormal[side > 0] *= -1.0  # pointing away from the triangle
    for axis in range(3):
        flux[:, axis] = 0.5 * (
            np.bincount(a, conormal[:, axis], minlength=n) + np.bincount(b, conormal[:, axis], minlength=n)
        )
    return flux


def _bilaplacian_displacement(points, stiffness, mass, used, scale, flux) -> np.ndarray:
    """``b - x`` for ``b = (M + scale^4 L M^-1 L)^-1 M x``, via one complex shifted solve.

    With ``B = M^-1 L``, ``Re (I + i s B)^-1 = (I + s^2 B^2)^-1``; solving for the
    displacement keeps the right-hand side ``-i s L x`` free of the absolute
    position, so translating the mesh changes nothing.
    """
    import scipy.sparse as sp

    s = scale * scale
    # Unused points: identity rows with a zero right-hand side; a floor keeps zero-area fans solvable.
    mass = np.where(used, np.maximum(mass, 1e-12 * mass[used].mean()), 1.0)
    system = (sp.diags(mass) + 1j * s * stiffness).tocsr()
    # L x as sum_j L_ij (x_j - x_i) (rows of L sum to zero): exact under translation.
    coo = stiffness.tocoo()
    off = coo.row != coo.col
    row, col, weight = coo.row[off], coo.col[off], coo.data[off]
    lap = np.stack(
        [np.bincount(row, weight * (points[col, a] - points[row, a]), minlength=len(points)) for a in range(3)],
        axis=1,
    )
    # Single precision: the solve stops at a relative residual of 1e-4, far above its rounding, and moves half
    # the bytes. Made unit-free first (the displacement in units of scale), so that it cannot overflow.
    unit = float(mass[used].mean())
    system = (system / unit).astype(np.complex64)
    rhs = (-1j * s / (unit * scale) * (lap - flux)).astype(np.complex64)
    # Unused points are identity rows with a zero right-hand side: their displacement is 0.
    index = np.flatnonzero(used)
    if len(index) < len(points):
        system, rhs = system[index][:, index], rhs[index]
    # Jacobi needs about 27 scale / edge iterations of one product; a multigrid cycle costs about seven
    # products and its set-up some twenty-five, but it needs about 20 cycles at any resolution.
    edge = float(np.linalg.norm(points[row] - points[col], axis=1).mean())
    if 27.0 * scale / edge > _MULTIGRID_FROM:
        preconditioner = _Multigrid(system, points[index])
    else:
        preconditioner = functools.partial(np.multiply, 1.0 / system.diagonal())
    solution = np.zeros(points.shape)
    solution[index] = scale * _cocg(system, rhs, preconditioner).real
    return solution


class _Multigrid:
    """A smoothed-aggregation V-cycle for the complex symmetric ``A = M + i s L``, used as a preconditioner.

    Jacobi alone needs about ``scale / edge`` iterations (the slow components are
    the smooth ones), so the cost grew as ``n^1.5`` under refinement. The
    coarse levels take those components out: vertices are grouped into
    connected patches about two edges wide (grid cells of the positions, split
    into the mesh's connected pieces), the piecewise-constant prolongation is
    smoothed by one damped Jacobi step, the coarse operators are Galerkin
    products ``P^T A P``, the coarsest one is factorised. One damped Jacobi step
    before and after the coarse correction keeps the cycle complex symmetric,
    as COCG needs; the iteration count then hardly depends on the resolution.
    """

    def __init__(self, system, positions):
        import scipy.sparse.linalg as spla

        self.levels = []  # (A, omega / diag(A), P, P^T) per level above the coarsest
        matrix = system.tocsr()
        while matrix.shape[0] > _COARSEST:
            prolongation, positions = _aggregation(matrix, positions)
            if prolongation.shape[1] > 0.7 * matrix.shape[0]:
                break  # coarsening stalled (e.g. many disconnected pieces): factorise this level
            # Complex copies: a real sparse matrix times a complex vector is upcast anew at every product.
            prolongation = prolongation.astype(matrix.dtype)
            restriction = prolongation.T.tocsr()
            self.levels.append((matrix, _omega(matrix) / matrix.diagonal(), prolongation, restriction))
            matrix = (restriction @ matrix @ prolongation).tocsr()
        self.coarsest = spla.splu(matrix.tocsc())

    def __call__(self, residual: np.ndarray) -> np.ndarray:
        return self._cycle(0, residual)

    def _cycle(self, level: int, residual: np.ndarray) -> np.ndarray:
        if level == len(self.levels):
            return self.coarsest.solve(residual)
        matrix, dinv, prolongation, restriction = self.levels[level]
        x = dinv * residual
        x += prolongation @ self._cycle(level + 1, restriction @ (residual - matrix @ x))
        x += dinv * (residual - matrix @ x)
        return x


def _omega(matrix) -> float:
    """Damping ``4 / (3 rho)`` of a Jacobi step, ``rho`` the spectral radius of ``D^-1 A`` (power iteration)."""
    dinv = 1.0 / matrix.diagonal()
    vector = np.random.default_rng(0).standard_normal(matrix.shape[0]).astype(matrix.dtype)
    radius = 1.0
    for _ in range(10):
        vector = dinv * (matrix @ vector)
        radius = float(np.linalg.norm(vector))
        vector /= radius
    return 4.0 / (3.0 * radius)


def _aggregation(matrix, positions):
    """Smoothed prolongation onto patches about two edges wide, and the patches' mean positions."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    n = matrix.shape[0]
    coo = matrix.tocoo()
    off = coo.row != coo.col
    row, col = coo.row[off], coo.col[off]
    size = 2.0 * float(np.linalg.norm(positions[row] - positions[col], axis=1).mean())
    cell = np.floor((positions - positions.min(axis=0)) / max(size, 1e-300)).astype(np.int64)
    span = cell.max(axis=0) + 1
    key = (cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
    inside = key[row] == key[col]
    graph = sp.csr_matrix((np.ones(int(inside.sum())), (row[inside], col[inside])), shape=(n, n))
    count, label = connected_components(graph, directed=False)
    tentative = sp.csr_matrix((np.ones(n), (np.arange(n), label)), shape=(n, count))
    # Smooth with the real operator M + s L (the sum of A's real and imaginary parts).
    real = (matrix.real + matrix.imag).tocsr()
    prolongation = (tentative - sp.diags(_omega(real) / real.diagonal()) @ (real @ tentative)).tocsr()
    centres = (tentative.T @ positions) / np.bincount(label, minlength=count)[:, None]
    return prolongation, centres


def _cocg(system, rhs: np.ndarray, preconditioner) -> np.ndarray:
    """Preconditioned COCG for a complex symmetric system, one column at a time.

    Contiguous 1D columns are several times faster than the ``(n, 3)`` block.
    The products use ``einsum`` (the unconjugated bilinear form that COCG
    needs) rather than BLAS, whose threads slow down badly on a busy machine.
    """
    solution = np.zeros_like(rhs)
    for column in range(rhs.shape[1]):
        b = np.ascontiguousarray(rhs[:, column])
        norm = _norm(b)
        if norm == 0:
            continue  # e.g. a coordinate that is constant over a plane: nothing to smooth
        b /= norm  # a unit right-hand side: nothing under- or overflows in single precision
        x = np.zeros_like(b)
        r = b.copy()
        z = preconditioner(r)
        p = z.copy()
        rz = np.einsum("i,i", r, z)
        for _ in range(_MAX_ITERATIONS):
            q = system @ p
            alpha = rz / np.einsum("i,i", p, q)
            x += alpha * p
            r -= alpha * q
            if _norm(r) < _TOLERANCE:
                break
            z = preconditioner(r)
            rz_new = np.einsum("i,i", r, z)
            p *= rz_new / rz
            p += z
            rz = rz_new
        else:
            warnings.warn(
                f"decompose: the smoothing solve did not converge in {_MAX_ITERATIONS} iterations; "
                "the base may be under-smoothed (is the mesh badly shaped?)",
                RuntimeWarning,
                stacklevel=4,
            )
        solution[:, column] = norm * x
    return solution


def _norm(v: np.ndarray) -> float:
    return float(np.sqrt(np.einsum("i,i", v.real, v.real) + np.einsum("i,i", v.imag, v.imag)))


# --------------------------------------------------------------------------- height fields


def check_spacing_pair(spacing) -> tuple[float, float]:
    """Return the cell size ``spacing`` (one number or ``(dx, dy)``) as a pair of positive floats."""
    if isinstance(spacing, numbers.Real) and not isinstance(spacing, bool):
        pair = (float(spacing), float(spacing))
    else:
        try:
            pair = tuple(float(s) for s in spacing)
        except TypeError:
            raise TypeError(f"spacing must be a number or a pair (dx, dy), got {spacing!r}") from None
        if len(pair) != 2:
            raise ValueError(f"spacing must be a number or a pair (dx, dy), got {spacing!r}")
    if not all(np.isfinite(s) and s > 0 for s in pair):
        raise ValueError(f"spacing must be positive and finite, got {spacing!r}")
    return pair




def height_field(
    elevation, *, spacing=1.0, base_scale=None, vertical_exaggeration=1.0, nodata=None
) -> pv.ImageData:
    """Build a height-field relief dataset from a 2D array of elevations.

    Parameters
    ----------
    elevation : array_like
        2D array ``(rows, cols)`` of heights. ``elevation[row, col]`` is the
        height at ``x = col * dx``, ``y = row * dy``: row 0 lies at the smallest
        ``y``. Flip a north-up raster with ``elevation[::-1]``. Must be finite
        unless ``nodata`` is given.
    spacing : float or tuple of float, default: 1.0
        The cell size, or ``(dx, dy)``, in the unit of the heights.
    base_scale : float, optional
        Separate the relief from a smooth base: the base is the elevation
        smoothed by a Gaussian of standard deviation ``base_scale`` (a length
        in the unit of ``spacing``, converted to cells per axis), computed as a
        normalised convolution so that missing cells and the grid's border do
        not pull it down. Terrain features narrower than about ``base_scale``
        go into the relief, broader ones into the base. Default: no base (the
        plane of the grid).
    vertical_exaggeration : float, default: 1.0
        Factor (> 0) applied to every height (relief and base).
    nodata : float, optional
        The value marking missing cells (NaN allowed). When given, cells equal
        to it and non-finite cells are missing: ``relief_valid`` is 0 there and
        their heights are filled with finite values (see Returns), so nothing
        downstream ever sees a NaN.

    Returns
    -------
    pyvista.ImageData
        A flat grid (``z = 0``) of dimensions ``(cols, rows, 1)`` with the point
        arrays (float64 heights)

        - ``relief_height``: without ``base_scale``, the elevation times
          ``vertical_exaggeration``; with it, the elevation minus the base,
          times ``vertical_exaggeration``. Missing cells get the elevation of
          the nearest valid cell (without a base) or 0, i.e. lie on the base
          (with one).
        - ``relief_base_height`` (only with ``base_scale``): the base elevation
          times ``vertical_exaggeration``; the detailed surface is
          ``z = relief_base_height + relief_height``.
        - ``relief_valid`` (uint8, only with ``nodata``): 0 marks a missing cell.

    Raises
    ------
    TypeError
        If ``elevation`` is not real-valued or an option has the wrong type.
    ValueError
        If ``elevation`` is not 2D, smaller than 2 x 2, not finite (without
        ``nodata``) or entirely missing, or an option is out of range.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> z = np.random.default_rng(0).normal(size=(40, 60))
    >>> grid = pvrelief.height_field(z, spacing=0.5)
    >>> grid.dimensions
    (60, 40, 1)

    A DEM with a hole, split into a base and a relief:

    >>> z[10:14, 20:25] = -9999.0
    >>> grid = pvrelief.height_field(z, spacing=0.5, base_scale=3.0, nodata=-9999.0)
    >>> int(grid["relief_valid"].sum()), bool(np.isfinite(grid["relief_height"]).all())
    (2380, True)
    """
    values = np.asarray(elevation)
    if values.ndim != 2:
        raise ValueError(f"elevation must be a 2D array, got shape {values.shape}")
    if not np.issubdtype(values.dtype, np.number) or np.issubdtype(values.dtype, np.complexfloating):
        raise TypeError(f"elevation must be real numbers, got dtype {values.dtype}")
    if min(values.shape) < 2:
        raise ValueError(f"elevation must have at least 2 rows and 2 columns, got shape {values.shape}")
    values = values.astype(np.float64)  # always a copy: the caller's array is never touched
    dx, dy = check_spacing_pair(spacing)
    exaggeration = check_positive_float(vertical_exaggeration, "vertical_exaggeration")

    missing = None
    if nodata is None:
        if not np.all(np.isfinite(values)):
            raise ValueError("elevation contains NaN or infinite values (pass nodata= to mark missing cells)")
    else:
        if isinstance(nodata, bool) or not isinstance(nodata, numbers.Real):
            raise TypeError(f"nodata must be a real number (NaN allowed) or None, got {nodata!r}")
        missing = ~np.isfinite(values) | (values == float(nodata))
        if missing.all():
            raise ValueError(f"elevation has no valid cell: every value is nodata ({nodata}) or not finite")
        values = fill_nearest(values, missing)

    grid = pv.ImageData(dimensions=(values.shape[1], values.shape[0], 1), spacing=(dx, dy, 1.0))
    if base_scale is None:
        grid.point_data["relief_height"] = (values * exaggeration).ravel()
    else:
        sigma = check_positive_float(base_scale, "base_scale")
        base = _gaussian_base(values, missing, (sigma / dy, sigma / dx))
        height = values - base
        if missing is not None:
            height[missing] = 0.0
        grid.point_data["relief_height"] = (height * exaggeration).ravel()
        grid.point_data["relief_base_height"] = (base * exaggeration).ravel()
    if missing is not None:
        grid.point_data["relief_valid"] = (~missing).astype(np.uint8).ravel()
    return grid


def fill_nearest(values: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """``values`` with its ``missing`` cells (a boolean mask) set to the value of the nearest valid cell."""
    import scipy.ndimage as ndi

    if not missing.any():
        return values
    index = ndi.distance_transform_edt(missing, return_distances=False, return_indices=True)
    return values[tuple(index)]


def _gaussian_base(values: np.ndarray, missing, sigma_cells) -> np.ndarray:
    """Gaussian smoothing as a normalised convolution over the valid cells."""
    import scipy.ndimage as ndi

    weight = np.ones_like(values) if missing is None else (~missing).astype(np.float64)
    numerator = ndi.gaussian_filter(values * weight, sigma_cells, mode="constant")
    denominator = ndi.gaussian_filter(weight, sigma_cells, mode="constant")
    reached = denominator > 1e-8
    base = np.where(reached, numerator / np.where(reached, denominator, 1.0), 0.0)
    # Cells beyond the kernel's reach of any valid cell (huge holes) take the nearest base value.
    return fill_nearest(base, ~reached)
