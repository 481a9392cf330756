"""Relief datasets of meshes: a smooth base surface plus signed heights.

:func:`decompose` splits a detailed triangle mesh (a raw scan) into a smooth
base surface and the height of the scan above it. Height fields (rasters) are
:mod:`pvrelief.height_fields`'s.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyvista as pv

from pvrelief import params
from pvrelief._memory import release
from pvrelief._mesh import (
    EdgeTable,
    connected_components,
    cross,
    edge_table,
    face_normals,
    orient_triangles,
    orientation_summary,
    vertex_normals_of,
)
from pvrelief._progress import check_progress
from pvrelief._progress import progress as reporter
from pvrelief._sparse import SymmetricSplit, galerkin, pool
from pvrelief._validate import check_cells, check_choice, check_positive_float

# SciPy is imported where it is used: `import pvrelief` stays light.

METHODS = ("bilaplacian",)

# Cotangent weights are clamped so that sliver triangles cannot dominate the operator.
_MAX_COT = 100.0
# An edge weighing less than this (a corner across it within about 3 degrees of flat, a cap triangle, as meshes
# made from points have them) makes the operator indefinite enough that the solve stalls, or leaves a spike of
# height at its ends: it weighs nothing. The cotangent of a corner so close to flat means nothing anyway.
_MIN_EDGE_WEIGHT = -10.0
# Relative residual at which the iterative solve stops: on igea the heights then differ from those of a solve to
# 1e-4 (a third more iterations) by 0.03% of their spread (RMS), 0.2% at most; nefertiti 0.08%.
_TOLERANCE = 1e-3
_MAX_ITERATIONS = 1000
# Scale, in mean edge lengths, above which the base is solved on patches (see _coarse_displacement) rather than
# on the vertices: the vertex solve needs about 27 scale / edge iterations, the patch solve about 40 on a number
# of patches set by the area in scale^2, whatever the vertex count.
_COARSE_FROM = 4.0
# The patches' width and the reach of a patch centre's weight, in scales.
_PATCH = 0.5
_REACH = 0.75
# Ridge (in patch widths squared) on the moving least squares' linear terms: it keeps the fit defined about a
# lone centre, where the centres are collinear and across the surface, and is small against their spread along it.
_RIDGE = 1e-2
# Conjugate gradient steps of the vertex problem after the patch solve: they take out most of the edge-scale
# roughness that the patches' overlapping weights leave (on a fine sphere, neighbouring base normals then turn at
# most about 1.4 times as much as in the vertex solve; 1.6 times after 8 damped Jacobi sweeps, which cost twice
# as much).
_SMOOTHING = 4
# The progress steps of a decomposition: the operator, the winding, the solve's (the patches, the solve on them,
# one per smoothing step) and the normals.
_STEPS = 5 + _SMOOTHING
# Triangles per block of their geometry's sums.
_BLOCK = 1 << 16
# Vertices per block of the patch basis' fits (a dozen arrays of their candidates each, on each core).
_FIT_BLOCK = 1 << 14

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
        94% stays in the base. Default: ``pvrelief.params.RELIEF_SCALE_FRACTION`` (0.75%) of the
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
        bi-Laplacian solution) by Jacobi-preconditioned conjugate-orthogonal
        conjugate gradients in single precision (relative residual 1e-4):
        memory ``O(n)``. When ``scale`` spans few edges (up to 4: the default
        on a scan) it is solved on the vertices, in about ``27 scale / mean
        edge`` iterations of one sparse product each per coordinate. When it
        spans more (a finer tessellation of the same surface), the base, smooth
        at that scale by construction, is sought on patches half a scale wide:
        ``b = P c``, with ``P`` a moving-least-squares interpolation from the
        patches' centres (smooth, reproducing planes) and ``c`` the Galerkin
        solution of the same problem in that space, followed by a few
        conjugate gradient steps on the vertices, so that the cost grows linearly with
        the vertex count (on a head scan the heights are within 0.3% RMS of
        the height spread of the vertex solution; more where the base curves
        within a few scales).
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
    import pyvista as pv

    points, faces = _check_mesh(mesh)
    check_choice(method, "method", METHODS)
    check_progress(progress, progress_bar)
    used = np.zeros(len(points), dtype=bool)
    used[faces] = True
    corners = points if used.all() else points[used]
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    del corners  # (a copy of the used points: not kept through the solve)
    diagonal = float(np.linalg.norm(hi - lo))
    if not _has_area(points, faces):  # no area for the operator's mass to hold
        raise ValueError("mesh has zero area: all its polygons are degenerate (their points collinear or coincident)")
    if scale is None:
        scale = params.RELIEF_SCALE_FRACTION * diagonal
        if scale <= 0:
            raise ValueError("mesh has zero extent: all its polygon points coincide")
    else:
        scale = check_positive_float(scale, "scale")
        if scale > diagonal:  # a feature larger than the whole object: the base collapses, all is "relief"
            raise ValueError(f"scale must be at most the mesh's size (its bounding-box diagonal, {diagonal:.4g}), "
                             f"got {scale:g}")

    with reporter(_STEPS, "decompose", bar=progress_bar, callback=progress) as bar:
        bar.set_description("operator")
        # One edge table of the input's triangles for the border flux, the operator, the winding and the
        # patches: none of them depends on the winding, which orient_triangles changes. Each step keeps only what
        # the next ones need: of the table, its edges (the patches') and a summary (the winding's).
        table = edge_table(faces, len(points))
        flux = _boundary_flux(points, faces, table)
        summary = orientation_summary(table)
        table = EdgeTable(half=None, edge=table.edge, ends=table.ends, count=table.count)  # not needed again
        weight, mass, edge = _cotangent_weights(points, faces, table)
        ends = table.ends
        del table
        stiffness = _stiffness(ends, weight, len(points))
        del weight
        bar.update()
        # The winding, needed by the normals at the end (one step after another: their temporaries never meet).
        bar.set_description("orient")
        faces = orient_triangles(points, faces, summary=summary)
        del summary
        bar.update()
        bar.set_description("solve")
        # The solve takes the only references to these, and lets each go once done with it.
        system = _System(points=points, stiffness=stiffness, mass=mass, flux=flux, ends=ends,
                         source=lambda: np.asarray(mesh.points, dtype=np.float64), bar=bar)
        del points, stiffness, mass, flux, ends
        displacement = _bilaplacian_displacement(system, used, scale, edge)
        if bar.done < _STEPS - 1:  # the solve's steps it did not report (the vertex solve reports none)
            bar.update(_STEPS - 1 - bar.done)
        bar.set_description("normals")
        points = np.asarray(mesh.points, dtype=np.float64)  # the scan again: the solve let its copy go
        base = points + displacement
        base_normal, detail_normal = vertex_normals_of([base, points], faces)
        del points
        height = -np.einsum("ij,ij->i", displacement, base_normal)
        del displacement
        bar.update()

    out = pv.PolyData.from_regular_faces(base.astype(mesh.points.dtype, copy=False), faces)  # no legacy cell array
    for name in mesh.point_data.keys():
        if name != "Normals" and not name.startswith("relief_"):
            out.point_data[name] = np.array(mesh.point_data[name], copy=True)
    out.point_data["relief_height"] = height.astype(np.float32)
    out.point_data["relief_base_normal"] = base_normal.astype(np.float32)
    out.point_data["relief_detail_normal"] = detail_normal.astype(np.float32)
    return out


def _has_area(points, faces) -> bool:
    """Whether a triangle has an area (block by block: the first block almost always answers)."""
    for first in range(0, len(faces), _BLOCK):
        if np.any(face_normals(points, faces[first:first + _BLOCK])):
            return True
    return False


def _check_mesh(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Return float64 points and an (m, 3) triangle array (int32 below 2**31 points) of a PolyData's polygons."""
    import pyvista as pv
    from vtkmodules.util.numpy_support import vtk_to_numpy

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
    index = np.int32 if mesh.n_points < 2**31 else np.int64  # every (m, 3) array of indices is 4m bytes less
    polys = mesh.GetPolys()
    if mesh.GetNumberOfStrips() == 0 and polys.IsHomogeneous() == 3:  # triangles already: no copy through VTK
        faces = vtk_to_numpy(polys.GetConnectivityArray()).reshape(-1, 3).astype(index)
    else:
        surface = pv.PolyData(mesh.points.copy())
        surface.faces = mesh.faces.copy()
        if mesh.GetNumberOfStrips():
            surface.strips = mesh.strips.copy()
        tri = surface.triangulate()
        faces = np.asarray(tri.regular_faces).reshape(-1, 3).astype(index)
        if tri.n_points != mesh.n_points:
            raise ValueError("mesh could not be triangulated without changing its points")
    # Drop degenerate triangles that repeat a vertex: they carry no area and no orientation.
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    if not keep.all():
        faces = faces[keep]
    if len(faces) == 0:
        raise ValueError("mesh has no non-degenerate triangle")
    return points, faces


def _cotangent_weights(points: np.ndarray, faces: np.ndarray, table: EdgeTable):
    """The cotangent weight of each edge of ``table`` (half the sum of the opposite corners' cotangents, clamped;
    0 below :data:`_MIN_EDGE_WEIGHT`),
    the lumped mass ``M`` and the mean edge length: the stiffness matrix ``L`` (positive semi-definite) is
    :func:`_stiffness` of the weights. ``table`` is the :func:`~pvrelief._mesh.edge_table` of these
    ``faces``."""

    n, m = len(points), len(faces)
    # Per triangle, in blocks (small temporaries that stay in the cache): twice its area (into the mass), and per
    # half-edge slot s half the cotangent of the opposite corner, and the length (into the mean edge).
    half_cot = np.empty((3, m))
    double_area = np.empty(m)
    length_sum = 0.0
    use = table.use.reshape(3, m)
    for first in range(0, m, _BLOCK):
        block = slice(first, min(first + _BLOCK, m))
        double_area[block], half_cot[:, block], length = _triangle_geometry(points, faces[block])
        length_sum += float(np.sum(np.asarray(length) / use[:, block]))  # each edge once: over its half-edges
    mass = np.bincount(faces.ravel(), np.repeat(double_area / 6.0, 3), minlength=n)  # (one pass: O(m))
    del double_area
    half_cot = half_cot.ravel()  # slot by slot, as the table's half-edges
    np.clip(half_cot, -0.5 * _MAX_COT, 0.5 * _MAX_COT, out=half_cot)
    weight = np.bincount(table.edge, half_cot, minlength=len(table.count))  # per undirected edge
    weight[weight < _MIN_EDGE_WEIGHT] = 0.0
    return weight, mass, length_sum / len(table.count)


def _stiffness(ends, weight, n) -> SymmetricSplit:
    """The cotangent stiffness matrix ``L`` of the edges ``ends`` (``(low, high)`` in ascending order, as in
    :class:`~pvrelief._mesh.EdgeTable`) and their weights: ``-weight`` off the diagonal, the rows' sums of the
    weights on it. Held as its strict upper triangle (the edges as they stand are its CSR matrix) and its
    diagonal: half the memory of the whole matrix (:class:`~pvrelief._sparse.SymmetricSplit`). ``weight``
    is negated in place.
    """
    import scipy.sparse as sp

    low, high = ends[:, 0], ends[:, 1]
    diagonal = np.bincount(low, weight, minlength=n) + np.bincount(high, weight, minlength=n)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(low, minlength=n), out=indptr[1:])
    # (a copy of the columns: SciPy would keep the strided view, and leaving out the zeros would write into ends)
    upper = sp.csr_matrix((np.negative(weight, out=weight), np.ascontiguousarray(high), indptr), shape=(n, n))
    upper.eliminate_zeros()
    return SymmetricSplit(upper, diagonal)


def _triangle_geometry(points: np.ndarray, faces: np.ndarray):
    """Twice the area of each triangle, and per half-edge slot half the opposite cotangent and the length.

    Edge vectors e_s = x_(s+1) - x_s; half-edge slot s is opposite the corner s + 2, whose cotangent is
    u.v / |u x v| with u = e_(s+2), v = -e_(s+1).
    """
    corners = [np.take(points, faces[:, s], axis=0) for s in range(3)]
    edges = [corners[(s + 1) % 3] - corners[s] for s in range(3)]
    double_area = np.linalg.norm(cross(edges[0], edges[1]), axis=1)
    scale = -0.5 / np.maximum(double_area, 1e-300)
    half_cot = [np.einsum("ij,ij->i", edges[(s + 2) % 3], edges[(s + 1) % 3]) * scale for s in range(3)]
    length = [np.sqrt(np.einsum("ij,ij->i", e, e)) for e in edges]
    return double_area, half_cot, length


def _boundary_flux(points: np.ndarray, faces: np.ndarray, table: EdgeTable) -> tuple:
    """The boundary term of ``L x``: per boundary vertex, half its boundary edges' length times their conormal.

    For the cotangent Laplacian, ``(L x)_i`` is ``-(Delta x)_i`` integrated over
    the vertex's cell plus, on a boundary, the flux ``integral phi_i nu ds`` of
    the outward conormal ``nu``. Taking that flux out of the right-hand side
    keeps the boundary of an open scan from being drawn inwards (a flat patch
    is then kept exactly, border included). ``table`` is the
    :func:`~pvrelief._mesh.edge_table` of ``faces`` (any winding). Returned
    sparse, as the boundary vertices and their ``(k, 3)`` values (none on a
    closed surface): :func:`_minus_flux` applies it.
    """
    boundary = table.use == 1
    if not boundary.any():
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    third = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    a, b, c = table.half[boundary, 0], table.half[boundary, 1], third[boundary]
    edge = points[b] - points[a]
    normal = cross(edge, points[c] - points[a])
    length = np.linalg.norm(normal, axis=1)
    normal /= np.where(length > 0, length, 1.0)[:, None]
    conormal = cross(edge, normal)  # |edge| long, in the face's plane, perpendicular to the edge
    side = np.einsum("ij,ij->i", conormal, points[c] - points[a])
    conormal[side > 0] *= -1.0  # pointing away from the triangle
    rows = np.unique(np.concatenate([a, b]))
    flux = np.zeros((len(rows), 3))
    ia, ib = np.searchsorted(rows, a), np.searchsorted(rows, b)
    for axis in range(3):
        flux[:, axis] = 0.5 * (
            np.bincount(ia, conormal[:, axis], minlength=len(rows))
            + np.bincount(ib, conormal[:, axis], minlength=len(rows))
        )
    return rows, flux


def _minus_flux(values: np.ndarray, flux) -> np.ndarray:
    """``f - values`` in place of ``values`` (``(n, 3)``), for the sparse boundary flux ``f`` of
    :func:`_boundary_flux`."""
    np.negative(values, out=values)
    rows, flux_values = flux
    values[rows] += flux_values
    return values


def _restricted_flux(flux, where) -> tuple:
    """The sparse flux on the used points only, ``where`` their new numbers (-1: unused)."""
    rows, values = flux
    return where[rows], values


@dataclass
class _System:
    """The vertex problem of the decomposition, handed to the solve, which drops each part once done with it."""

    points: np.ndarray | None  # x, float64
    stiffness: SymmetricSplit | None  # L
    mass: np.ndarray | None  # M
    flux: tuple | None  # the border flux, sparse (_boundary_flux)
    ends: np.ndarray | None  # the edges (low, high), in ascending order (EdgeTable.ends)
    source: object = None  # source() gives x again (the scan's points, float64), when x was let go
    bar: object = None  # the progress: bar.update() as the solve's steps end (_SOLVE_STEPS of them)


def _bilaplacian_displacement(system: _System, used, scale, edge) -> np.ndarray:
    """``b - x`` for ``b = (M + scale^4 L M^-1 L)^-1 M x``, via one complex shifted solve (``edge``: the mean edge).

    With ``B = M^-1 L``, ``Re (I + i s B)^-1 = (I + s^2 B^2)^-1``. On the
    vertices the unknown is the displacement, so that the right-hand side
    ``-i s L x`` is free of the absolute position and translating the mesh
    changes nothing. When the scale spans many edges the base is solved on
    patches instead (:func:`_coarse_displacement`). ``system`` holds ``x``,
    ``L``, ``M``, the border flux and the edges; it is emptied.
    """
    import scipy.sparse as sp

    points, stiffness, mass, flux, ends = system.points, system.stiffness, system.mass, system.flux, system.ends
    source, bar = system.source, system.bar
    system.points = system.stiffness = system.mass = system.flux = system.ends = system.source = None
    n = len(points)
    # Unused points: displacement 0. Everything below works on the used ones (all of them, almost always).
    index = slice(None) if used.all() else np.flatnonzero(used)
    if not isinstance(index, slice):
        where = np.full(n, -1, dtype=ends.dtype)
        where[index] = np.arange(len(index))
        ends = where[ends]  # (no edge has an unused end)
        stiffness = stiffness.restricted(index)
        points, mass, flux = points[index], mass[index], _restricted_flux(flux, where)
    # Relative to the centroid: the patch solve's sums of positions then lose nothing to a far-away origin.
    mean = points.mean(axis=0)
    points = points - mean
    # A floor keeps zero-area fans solvable.
    mass = np.maximum(mass, 1e-12 * mass.mean())
    if scale > _COARSE_FROM * edge:
        again = None if source is None else (lambda: source()[index] - mean)  # the same x, made again
        coarse = _System(points, stiffness, mass, flux, ends, again, bar)
        del points, stiffness, mass, flux, ends  # the coarse solve lets each go once done with it
        moved = _coarse_displacement(coarse, scale)
    else:
        del ends
        s = scale * scale
        # Single precision: the solve stops at a relative residual of 1e-4, far above its rounding, and moves
        # half the bytes. Made unit-free first (the displacement in units of scale), so that it cannot overflow.
        unit = float(mass.mean())
        stiffness = stiffness.full()
        rhs = (1j * s / (unit * scale) * _minus_flux(stiffness @ points, flux)).astype(np.complex64)
        del points, flux
        system = ((sp.diags(mass) + 1j * s * stiffness) / unit).astype(np.complex64)
        del stiffness
        moved = scale * _cocg(system, rhs, 1.0 / system.diagonal()).real
    if isinstance(index, slice):
        return moved
    displacement = np.zeros((n, 3))
    displacement[index] = moved
    return displacement


def _coarse_displacement(system: _System, scale) -> np.ndarray:
    """``b - x`` with the base sought in a smooth space of functions on patches half a scale wide.

    The base is smooth at the scale by construction (its filter passes 1% of a
    wave one scale long), so it is solved at a resolution set by the scale, not
    by the vertex count: ``b = P c``, with ``P`` the moving-least-squares
    interpolation (:func:`_patch_basis`) from the patches' centres to the
    vertices, and ``c`` the Galerkin solution ``P^T (M + i s L) P c = P^T (M x + i s f)``
    of the vertex problem restricted to that space (``f`` the border flux).
    The restriction ``P^T`` averages the scan over each patch, so that relief
    finer than a patch does not alias into the base. ``c`` is sought as the
    patches' mean positions plus a displacement, which keeps the single
    precision solve about the relief, not the positions. A few conjugate
    gradient steps of the vertex problem then smooth what is left at the edge scale.
    Each part of ``system`` (emptied) is let go once done with, and ``x`` made
    again (``system.source``) when it is needed again, so that the vertex
    arrays held at once stay few.
    """
    points, stiffness, mass, flux, again = system.points, system.stiffness, system.mass, system.flux, system.source
    bar = system.bar if system.bar is not None else _NoBar()
    bar.set_description("solve: patches")
    basis, centre = _patch_basis(points, system.ends, _PATCH * scale)
    system.points = system.stiffness = system.mass = system.flux = system.ends = system.source = None
    release()  # what the fits' threads freed
    bar.update()
    bar.set_description("solve: on the patches")
    s = scale * scale
    laplacian = stiffness  # its products with (n, 3) arrays, on every core
    start = basis @ centre
    # P^T (M x + i s f) - P^T (M + i s L) P centre, real and imaginary parts (P^T: the transpose's CSC view).
    if again is None:
        rhs_real = basis.T @ (mass[:, None] * (points - start))
    else:  # x is made again below: its memory holds M (x - P centre) meanwhile
        points -= start
        points *= mass[:, None]
        rhs_real = basis.T @ points
        del points
    rhs_imag = _minus_flux(laplacian @ start, flux)
    del start
    rhs_imag *= s
    rhs_imag = basis.T @ rhs_imag
    coarse_mass, coarse_stiffness = galerkin(basis, mass), stiffness.galerkin(basis)
    release()  # the products' blocks
    unit = float(coarse_mass.diagonal().mean())
    coarse = ((coarse_mass + 1j * s * coarse_stiffness).tocsr() / unit).astype(np.complex64)
    del coarse_mass, coarse_stiffness
    rhs = ((rhs_real + 1j * rhs_imag) / (unit * scale)).astype(np.complex64)
    delta = scale * _cocg(coarse, rhs, 1.0 / coarse.diagonal()).real
    del coarse, rhs
    bar.update()
    bar.set_description("solve: smoothing")
    displacement = basis @ delta
    displacement += basis @ centre
    del basis
    if again is not None:
        points = again()
    displacement -= points
    # A few Jacobi-preconditioned conjugate gradient steps of the vertex problem in its real form,
    # A d = (M + s^2 L M^-1 L) d = s^2 L M^-1 (f - L x) for d = b - x (symmetric positive definite), started from
    # the patch solution: they take out the error components of large eigenvalue first, i.e. the edge-scale
    # roughness that the patches' overlapping weights leave, and do so faster than damped Jacobi sweeps.
    inverse_mass = 1.0 / mass
    diagonal = (mass + s * s * stiffness.squared_product(inverse_mass))[:, None]
    scratch = np.empty_like(displacement)

    def bilaplacian(v, out):  # A v into out, through scratch: no fresh (n, 3) memory to fault in
        laplacian.product(v, out=scratch)
        np.multiply(scratch, inverse_mass[:, None], out=scratch)
        laplacian.product(scratch, out=out)
        out *= s * s
        out += np.multiply(v, mass[:, None], out=scratch)
        return out

    # The residual target - A d is s^2 L M^-1 (f - L b) - M d, with b = x + d the base so far.
    np.add(points, displacement, out=scratch)
    del points
    residual = _minus_flux(laplacian @ scratch, flux)
    del flux
    np.multiply(residual, inverse_mass[:, None], out=scratch)
    laplacian.product(scratch, out=residual)
    residual *= s * s
    residual -= np.multiply(displacement, mass[:, None], out=scratch)
    direction = residual / diagonal
    rz = np.einsum("ij,ij->j", residual, direction)  # one conjugate gradient per coordinate, side by side
    q = np.empty_like(displacement)
    for _ in range(_SMOOTHING):
        bar.update()
        bilaplacian(direction, q)
        alpha = _ratio(rz, np.einsum("ij,ij->j", direction, q))
        displacement += np.multiply(direction, alpha, out=scratch)
        residual -= np.multiply(q, alpha, out=q)
        z = np.divide(residual, diagonal, out=scratch)
        rz, previous = np.einsum("ij,ij->j", residual, z), rz
        direction *= _ratio(rz, previous)
        direction += z
    return displacement


class _NoBar:
    def update(self, n=1):
        pass

    def set_description(self, text):
        pass


def _ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a / b``, 0 where ``b`` is 0 (a coordinate with nothing left to solve, e.g. across a plane)."""
    return np.divide(a, b, out=np.zeros_like(a), where=b != 0)


def _patch_basis(points: np.ndarray, ends: np.ndarray, size: float):
    """Patches about ``size`` wide and a smooth interpolation ``P`` from their centres to the vertices.

    The patches are the mesh's connected pieces within grid cells of side
    ``size`` (so that the two sides of a thin part stay apart). Vertex ``i``
    gets weights from the centres ``c_j`` of its own patch and of those
    sharing an edge with it, ``w_ij = (1 - |x_i - c_j|^2 / r^2)^2`` (``r``
    1.5 ``size``), corrected by a moving least squares fit so that ``P``
    reproduces constants exactly and linear functions nearly so (up to a small
    ridge): ``P c`` is then a smooth surface near the centres, with no
    facets and no flat spots around them. ``ends`` are the mesh's edges
    (:attr:`~pvrelief._mesh.EdgeTable.ends`). Returns ``P`` (CSR, ``n`` by the
    number of patches) and the centres (the patches' mean positions).
    """
    import scipy.sparse as sp

    n = len(points)
    key = np.zeros(n, dtype=np.int64)
    for axis in range(3):  # the grid cell's number, a coordinate at a time
        cell = np.floor((points[:, axis] - points[:, axis].min()) / size).astype(np.int64)
        key *= cell.max() + 1
        key += cell
    del cell
    low, high = ends[:, 0], ends[:, 1]
    inside = key[low] == key[high]
    count, label = connected_components(ends[inside], n)
    members = np.bincount(label, minlength=count)
    centre = np.stack([np.bincount(label, points[:, a], minlength=count) for a in range(3)], axis=1) / members[:, None]

    # Patches sharing an edge, and each patch itself.
    across = ~inside
    pairs = np.concatenate([label[low[across]], label[high[across]], np.arange(count)])
    partners = np.concatenate([label[high[across]], label[low[across]], np.arange(count)])
    near = sp.csr_matrix((np.ones(len(pairs), dtype=np.int8), (pairs, partners)), shape=(count, count))
    near.sum_duplicates()
    # Each vertex's candidates: the row of its patch, laid out vertex by vertex (CSR order).
    length = np.diff(near.indptr)[label]
    indptr = np.concatenate([[0], np.cumsum(length)])
    value = np.empty(indptr[-1])
    col = np.empty(indptr[-1], dtype=near.indices.dtype)
    # In blocks of vertices: the dozens of passes over the (vertex, candidate) entries then stay in the cache;
    # NumPy releases the GIL in them, so the blocks are fitted on every core.
    def fit(first):
        block = slice(first, min(first + _FIT_BLOCK, n))
        entries = slice(indptr[block.start], indptr[block.stop])
        col[entries], value[entries] = _fit_block(points[block], label[block], length[block], near, centre, size)

    list(pool().map(fit, range(0, n, _FIT_BLOCK)))
    basis = sp.csr_matrix((value, col, indptr), shape=(n, count))
    basis.eliminate_zeros()  # centres beyond reach: about one entry in eight, and a quarter of the Galerkin products
    return basis, centre


def _fit_block(points, label, length, near, centre, size):
    """The columns and values of ``P``'s rows for ``points`` (in patches ``label``, with ``length`` candidates).

    Everything per (vertex, candidate) entry is a contiguous 1D array, one per coordinate, and per-vertex values
    are spread to the entries by ``np.repeat``: these passes set the cost.
    """
    indptr = np.concatenate([[0], np.cumsum(length)])
    starts = indptr[:-1]
    col = near.indices[np.arange(indptr[-1]) - np.repeat(starts - near.indptr[label], length)]
    offset = [(np.take(centre[:, a], col) - np.repeat(points[:, a], length)) / size for a in range(3)]
    weight = np.maximum(1.0 - (offset[0] ** 2 + offset[1] ** 2 + offset[2] ** 2) / (_REACH / _PATCH) ** 2, 0.0) ** 2
    total = np.add.reduceat(weight, starts)
    lonely = total == 0
    if lonely.any():  # no centre within reach (a far corner of an odd patch): its own patch's value
        weight[np.repeat(lonely, length) & (col == np.repeat(label, length))] = 1.0
        total = np.add.reduceat(weight, starts)
    # Moving least squares fit of a + b.offset, in offsets about their weighted mean m: its value at the vertex
    # (offset 0) is sum_j f_j (w_j / W) (1 - (o_j - m).g), with g = (C + ridge)^-1 m and C the weighted covariance
    # of the offsets. The ridge keeps out the direction normal to the surface, along which the centres hardly spread.
    weighted = [weight * o for o in offset]
    mean = np.stack([np.add.reduceat(w, starts) for w in weighted], axis=1) / total[:, None]
    cov = {}
    for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        cov[a, b] = np.add.reduceat(weighted[a] * offset[b], starts) / total - mean[:, a] * mean[:, b]
    for a in range(3):
        cov[a, a] = cov[a, a] + _RIDGE
    g = _solve_symmetric3(cov, mean)
    fit = np.repeat(1.0 + np.einsum("ij,ij->i", g, mean), length)
    for a in range(3):
        fit -= offset[a] * np.repeat(g[:, a], length)
    fit *= weight
    fit /= np.repeat(total, length)
    return col, fit


def _solve_symmetric3(m: dict, rhs: np.ndarray) -> np.ndarray:
    """Solve ``m x = rhs`` for a stack of symmetric positive definite 3 x 3 ``m`` (entries ``m[a, b]``, a <= b)."""
    a, b, c, d, e, f = m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]
    adjugate = np.stack([d * f - e * e, c * e - b * f, b * e - c * d, a * f - c * c, b * c - a * e, a * d - b * b])
    det = a * adjugate[0] + b * adjugate[1] + c * adjugate[2]
    x0, x1, x2 = rhs[:, 0], rhs[:, 1], rhs[:, 2]
    return np.stack([
        adjugate[0] * x0 + adjugate[1] * x1 + adjugate[2] * x2,
        adjugate[1] * x0 + adjugate[3] * x1 + adjugate[4] * x2,
        adjugate[2] * x0 + adjugate[4] * x1 + adjugate[5] * x2,
    ], axis=1) / det[:, None]


def _cocg(system, rhs: np.ndarray, preconditioner: np.ndarray) -> np.ndarray:
    """COCG for a complex symmetric system, a thread per column; ``preconditioner`` is the inverse diagonal.

    Contiguous 1D columns are several times faster than the ``(n, 3)`` block,
    and SciPy's products release the GIL: the columns' solves run side by side
    on the cores (:mod:`pvrelief._sparse`). The inner products use ``einsum``
    (the unconjugated bilinear form that COCG needs) rather than BLAS, whose
    threads slow down badly on a busy machine.
    """
    solved = list(pool().map(lambda column: _cocg_column(system, rhs[:, column], preconditioner), range(rhs.shape[1])))
    if not all(converged for _, converged in solved):
        warnings.warn(
            f"decompose: the smoothing solve did not converge in {_MAX_ITERATIONS} iterations; "
            "the base may be under-smoothed (is the mesh badly shaped?)",
            RuntimeWarning,
            stacklevel=4,
        )
    return np.stack([x for x, _ in solved], axis=1)


def _cocg_column(system, rhs: np.ndarray, preconditioner: np.ndarray):
    """:func:`_cocg` of one right-hand side: the solution, and whether it converged.

    In place where it can be: a column is a few hundred kilobytes, so each
    temporary costs about as much as the arithmetic on it.
    """
    b = np.ascontiguousarray(rhs)  # a copy: the caller's column is strided
    norm = _norm(b)
    if norm == 0:
        return b, True  # e.g. a coordinate that is constant over a plane: nothing to smooth
    b /= norm  # a unit right-hand side: nothing under- or overflows in single precision
    x = np.zeros_like(b)
    r = b
    z = r * preconditioner
    p = z.copy()
    step = np.empty_like(b)
    rz = np.einsum("i,i", r, z)
    for _ in range(_MAX_ITERATIONS):
        q = system @ p
        alpha = rz / np.einsum("i,i", p, q)
        x += np.multiply(p, alpha, out=step)
        r -= np.multiply(q, alpha, out=q)
        if _norm(r) < _TOLERANCE:
            break
        np.multiply(r, preconditioner, out=z)
        rz_new = np.einsum("i,i", r, z)
        p *= rz_new / rz
        p += z
        rz = rz_new
    else:
        return norm * x, False
    x *= norm
    return x, True


def _norm(v: np.ndarray) -> float:
    return float(np.sqrt(np.einsum("i,i", v.real, v.real) + np.einsum("i,i", v.imag, v.imag)))
