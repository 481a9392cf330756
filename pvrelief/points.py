"""Scans that arrive as point clouds, made surfaces: XYZ and E57 readers, and the meshing (through Open3D).

A terrestrial laser scan or a photogrammetric cloud of a statue or a rock-art
panel (a PLY without faces, an E57, an XYZ file, with or without normals)
becomes a triangle mesh here, which :func:`pvrelief.read` returns as it
returns a scanned mesh: then it is decomposed and analysed as any scan.
(LAS/LAZ terrain stays a height field: :mod:`pvrelief.lidar`.)

:func:`mesh_from_points` meshes a cloud with Open3D (``pip install
"pvrelief[points]"``, imported when first needed):

- the cloud is checked: enough points (:data:`MIN_POINTS`), not on a line,
  one piece (points whose gaps to the rest exceed :data:`GAP` spacings are
  another piece; strays of under :data:`STRAY` of the points are dropped);
- normals: the file's, or estimated from each point's :data:`NEIGHBOURS`
  nearest neighbours (a plane fit), oriented consistently over the cloud
  (Open3D's tangent-plane propagation) and then towards the scanner where the
  file knows where it stood (an E57 scan's pose), else away from the centroid;
- ``"poisson"`` (the default): screened Poisson reconstruction (Kazhdan and
  Hoppe 2013), at the octree depth whose cells are about the point spacing,
  then trimmed to the surface that points support: vertices farther than
  :data:`POISSON_REACH` spacings from every point go, with their triangles
  (no closing of an open scan, no blobs where nothing was measured), and so do
  those over :data:`POISSON_EDGE` spacings from every point whose nearest
  points lie on one side of them (their centroid over :data:`POISSON_OFFSET`
  spacings away along the surface: past the border of an open scan); holes
  within :data:`HOLE_RADIUS` spacings are closed.
- ``"ball-pivoting"``: Bernardini et al.'s ball pivoting with balls of 1.5, 3
  and 6 times the mean point spacing, its gaps within :data:`HOLE_RADIUS`
  spacings closed. Its vertices are the measured points and its triangles
  join neighbouring points only; 3 to 5 times faster, but it leaves holes and
  folds where small features (eyes, lips) are sampled by few points.

The README gives the measurements this choice rests on.
The mesh keeps its largest connected pieces (triangle islands of under
:data:`STRAY` of the vertices are dropped).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyvista as pv

#: The meshing methods, the default first.
METHODS = ("poisson", "ball-pivoting")
#: The default method.
METHOD = METHODS[0]
#: The fewest points a cloud may have to be meshed.
MIN_POINTS = 1000
#: Neighbours of a point's plane fit (the normal estimation) and of the orientation's graph.
NEIGHBOURS = 16
#: A gap wider than this many mean point spacings separates two pieces of a cloud.
GAP = 6.0
#: Pieces of the cloud (and islands of the mesh) with fewer than this share of the points are strays, dropped.
STRAY = 0.02
#: The radii of ball pivoting, in mean point spacings.
BALL_RADII = (1.5, 3.0, 6.0)
#: Holes of the mesh within a circle of this many mean point spacings in radius are closed.
HOLE_RADIUS = 4.0
#: Poisson: vertices farther than this many mean point spacings from every point are trimmed.
POISSON_REACH = 4.0
#: Poisson: ... and those farther than ``POISSON_EDGE`` spacings from every point whose nearest points (as many
#: as this) have their centroid over ``POISSON_OFFSET`` spacings away: beyond the border of an open scan.
POISSON_NEIGHBOURS = 10
POISSON_EDGE = 2.0
POISSON_OFFSET = 2.0


@dataclass
class Cloud:
    """A point cloud as read: points ``(n, 3)``, normals ``(n, 3)`` or ``None``, and where the scanner stood.

    ``viewpoints`` is ``None`` or ``(n, 3)``: per point, the scanner position it was measured from (the
    estimated normals face it).
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    viewpoints: np.ndarray | None = None


def mesh_from_points(points, normals=None, *, method=METHOD, viewpoints=None, name="points") -> pv.PolyData:
    """Mesh a point cloud: the surface the points measure, and nothing where none was measured.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        The cloud; rows with NaN or infinite coordinates are dropped, repeated points merged.
    normals : array_like, shape (n, 3), optional
        Normals per point (any length but 0, any consistent orientation).
        Default: estimated from each point's neighbours.
    method : {"poisson", "ball-pivoting"}, default: "poisson"
        The reconstruction (see :mod:`pvrelief.points`).
    viewpoints : array_like, shape (n, 3), optional
        Per point, where the scanner stood: estimated normals are turned to face it.
    name : str, default: "points"
        What the error messages call the cloud (a file's path).

    Returns
    -------
    pyvista.PolyData
        A triangle mesh, ready for :func:`pvrelief.decompose`.

    Raises
    ------
    TypeError
        If ``points`` or ``normals`` are not numbers.
    ValueError
        In one line naming ``name``: too few points, points on a line (no normals can be estimated), a cloud
        of several disjoint pieces, normals of the wrong shape or of zero length, an unknown method, or Open3D
        missing.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.points import mesh_from_points
    >>> rng = np.random.default_rng(0)
    >>> sphere = rng.normal(size=(4000, 3))
    >>> sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    >>> mesh = mesh_from_points(sphere)
    >>> bool(abs(mesh.area - 4 * np.pi) < 0.2), mesh.n_open_edges
    (True, 0)
    """
    from pvrelief._validate import check_choice

    check_choice(method, "method", METHODS)
    points, normals, viewpoints = _check_cloud(points, normals, viewpoints, name)
    o3d = _open3d(name)
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    distance, neighbour = tree.query(points, k=min(9, len(points)))
    spacing = float(np.mean(distance[:, 1]))
    keep = _one_piece(distance, neighbour, spacing, name)
    if not keep.all():
        points = points[keep]
        normals = None if normals is None else normals[keep]
        viewpoints = None if viewpoints is None else viewpoints[keep]
        tree = cKDTree(points)
        neighbour = tree.query(points, k=min(9, len(points)))[1]
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.normals = o3d.utility.Vector3dVector(
        normals if normals is not None else _estimate_normals(o3d, cloud, points, viewpoints, neighbour, name))
    if method == "poisson":
        vertices, triangles = _poisson(o3d, cloud, tree, points, spacing)
    else:
        radii = o3d.utility.DoubleVector([r * spacing for r in BALL_RADII])
        mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(cloud, radii)
        vertices, triangles = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    if len(triangles) == 0:
        raise ValueError(f"point cloud {name}: no surface could be meshed through its {len(points):,} points")
    mesh = _largest_pieces(vertices, triangles, name)
    # the gaps the balls fell through, or the trimming opened, with measured points all round
    mesh = mesh.fill_holes(HOLE_RADIUS * spacing).triangulate().clean()
    return mesh


def _check_cloud(points, normals, viewpoints, name):
    points = _numbers(points, "points", name)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"point cloud {name}: points must have shape (n, 3), got {points.shape}")
    finite = np.isfinite(points).all(axis=1)
    extra = [(v, label) for v, label in ((normals, "normals"), (viewpoints, "viewpoints")) if v is not None]
    checked = {}
    for values, label in extra:
        values = _numbers(values, label, name)
        if values.shape != points.shape:
            raise ValueError(f"point cloud {name}: {label} must have the points' shape {points.shape}, "
                             f"got {values.shape}")
        checked[label] = values
    points = points[finite]
    checked = {label: values[finite] for label, values in checked.items()}
    # repeated points (a scan's overlaps, a file written twice): once each
    points, first = np.unique(points, axis=0, return_index=True)
    checked = {label: values[first] for label, values in checked.items()}
    if len(points) < MIN_POINTS:
        raise ValueError(f"point cloud {name}: {len(points):,} distinct finite point{'s' * (len(points) != 1)}, "
                         f"too few to mesh "
                         f"(at least {MIN_POINTS:,})")
    centred = points - points.mean(axis=0)
    spread = np.linalg.svd(centred[:: max(1, len(centred) // 100000)], compute_uv=False)
    if not spread[1] > 1e-6 * spread[0]:
        raise ValueError(f"point cloud {name}: its points lie on a line, so no surface and no normals can be "
                         "estimated from them")
    normals = checked.get("normals")
    if normals is not None:
        length = np.linalg.norm(normals, axis=1)
        bad = ~(np.isfinite(length) & (length > 0))
        if bad.any():
            raise ValueError(f"point cloud {name}: {int(bad.sum()):,} normals are of zero length or not finite "
                             "(give valid normals, or none to have them estimated)")
        normals = normals / length[:, None]
    viewpoints = checked.get("viewpoints")
    if viewpoints is not None and not np.isfinite(viewpoints).all():
        raise ValueError(f"point cloud {name}: viewpoints must be finite")
    return points, normals, viewpoints


def _numbers(values, label, name) -> np.ndarray:
    values = np.asarray(values)
    if not np.issubdtype(values.dtype, np.number) or np.issubdtype(values.dtype, np.complexfloating):
        raise TypeError(f"point cloud {name}: {label} must be real numbers, got dtype {values.dtype}")
    return values.astype(np.float64, copy=False)


def _open3d(name):
    try:
        import open3d
    except ImportError as error:
        raise ValueError(f"point cloud {name}: meshing it needs Open3D ({error}): pip install "
                         "\"pvrelief[points]\"") from None
    open3d.utility.set_verbosity_level(open3d.utility.VerbosityLevel.Error)
    return open3d


def _one_piece(distance, neighbour, spacing, name) -> np.ndarray:
    """Which points belong to the cloud's one piece (strays dropped); ``ValueError`` if it has several."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    n, k = neighbour.shape
    near = distance[:, 1:] <= GAP * spacing
    rows = np.repeat(np.arange(n), k - 1)[near.ravel()]
    graph = sp.csr_matrix((np.ones(len(rows), np.int8), (rows, neighbour[:, 1:].ravel()[near.ravel()])),
                          shape=(n, n))
    count, label = connected_components(graph, directed=False)
    sizes = np.bincount(label, minlength=count)
    pieces = np.flatnonzero(sizes >= STRAY * n)
    if len(pieces) > 1:
        listed = ", ".join(f"{s:,}" for s in sorted(sizes[pieces], reverse=True)[:4])
        raise ValueError(f"point cloud {name}: {len(pieces)} disjoint pieces ({listed} points), more than "
                         f"{GAP:g} point spacings ({GAP * spacing:.3g}) apart; mesh one object at a time")
    if len(pieces) == 0:
        raise ValueError(f"point cloud {name}: no piece holds {100 * STRAY:g}% of its points: the points are "
                         f"scattered, not a surface")
    return label == pieces[0]


def _estimate_normals(o3d, cloud, points, viewpoints, neighbour, name) -> np.ndarray:
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(NEIGHBOURS))
    normals = np.array(cloud.normals)
    length = np.linalg.norm(normals, axis=1) if len(normals) == len(points) else np.zeros(0)
    if len(length) != len(points) or not np.all(np.isfinite(length) & (length > 0.5)):
        raise ValueError(f"point cloud {name}: no normals could be estimated from its points' neighbourhoods")
    if viewpoints is not None:  # each point's normal faces its scanner
        flip = np.einsum("ij,ij->i", normals, viewpoints - points) < 0
    else:  # one orientation over the cloud, then away from the centroid (outward on a closed object)
        flip = _consistent_flips(normals, neighbour)
        outward = np.einsum("ij,ij->i", normals, points - points.mean(axis=0))
        if np.mean(np.where(flip, -outward, outward)) < 0:
            flip = ~flip
    normals[flip] *= -1.0
    return normals


def _consistent_flips(normals, neighbour) -> np.ndarray:
    """Which normals to flip for one orientation: propagated along the minimum spanning tree of the
    neighbours' graph weighted by ``1 - |n_i . n_j|`` (Hoppe et al. 1992), from one root per connected part."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree

    n, k = neighbour.shape
    rows = np.repeat(np.arange(n), k - 1)
    cols = neighbour[:, 1:].ravel()
    inside = cols < n  # (a query may pad missing neighbours with n)
    rows, cols = rows[inside], cols[inside]
    agreement = np.abs(np.einsum("ij,ij->i", normals[rows], normals[cols]))
    graph = sp.csr_matrix((1.0 + 1e-6 - agreement, (rows, cols)), shape=(n, n))
    tree = minimum_spanning_tree(graph.maximum(graph.T))
    tree = tree.maximum(tree.T)
    flip = np.zeros(n, bool)
    _, label = connected_components(tree, directed=False)
    roots = np.unique(label, return_index=True)[1]
    for root in roots:
        order, parent = breadth_first_order(tree, root, directed=False)
        child, above = order[1:], parent[order[1:]]
        opposed = np.einsum("ij,ij->i", normals[child], normals[above]) < 0
        # a node's flip is its parent's, changed where the two disagree: along the BFS order, parents come first
        for node, up, against in zip(child.tolist(), above.tolist(), opposed.tolist()):
            flip[node] = flip[up] ^ against
    return flip


def _poisson(o3d, cloud, tree, points, spacing):
    extent = float(np.max(np.ptp(points, axis=0)))
    depth = int(np.clip(np.round(np.log2(1.1 * extent / spacing)), 5, 12))  # cells about a point spacing
    # one thread: Open3D's threads give another surface at each run; one gives the same surface every time
    mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=depth, scale=1.1, n_threads=1)
    vertices, triangles = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    reach, near = tree.query(vertices, k=POISSON_NEIGHBOURS, distance_upper_bound=POISSON_REACH * spacing)
    # supported: a point within reach (no blob far from the points), and the nearest points all round it, not on
    # one side (no fringe past an open scan's border: there their centroid lies inwards)
    found = np.isfinite(reach)
    count = found.sum(axis=1)
    padded = np.vstack([points, np.zeros((1, 3))])[np.where(found, near, len(points))]
    centroid = padded.sum(axis=1) / np.maximum(count, 1)[:, None]
    mesh.compute_vertex_normals()
    normal = np.asarray(mesh.vertex_normals)
    offset = centroid - vertices  # along the surface only: in a crease the points of both sides pull across it
    offset -= np.einsum("ij,ij->i", offset, normal)[:, None] * normal
    offset = np.linalg.norm(offset, axis=1)
    supported = (count > 0) & ((reach[:, 0] <= POISSON_EDGE * spacing) | (offset <= POISSON_OFFSET * spacing))
    return vertices, triangles[supported[triangles].all(axis=1)]


def _largest_pieces(vertices, triangles, name) -> pv.PolyData:
    """The mesh of ``triangles`` without its islands of fewer than :data:`STRAY` of the vertices."""
    import pyvista as pv
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    triangles = np.asarray(triangles, dtype=np.int64)
    n = len(vertices)
    rows, cols = triangles.ravel(), np.roll(triangles, 1, axis=1).ravel()
    _, label = connected_components(sp.csr_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(n, n)),
                                    directed=False)
    used = np.zeros(n, bool)
    used[triangles] = True
    sizes = np.bincount(label[used], minlength=label.max() + 1)
    big = sizes >= STRAY * used.sum()
    triangles = triangles[big[label[triangles[:, 0]]]]
    used = np.zeros(n, bool)
    used[triangles] = True
    index = np.cumsum(used) - 1
    return pv.PolyData.from_regular_faces(np.asarray(vertices, dtype=np.float64)[used], index[triangles])


# --------------------------------------------------------------------------- readers


def read_xyz(path) -> Cloud:
    """An XYZ text file: a point per line, ``x y z`` or ``x y z nx ny nz`` (spaces, tabs or commas).

    Lines starting with ``#`` or ``//`` are comments. Columns after the third are
    taken as normals when there are at least six and columns 4 to 6 are unit
    vectors (as Open3D's ``.xyzn`` and CloudCompare write them); other columns
    (colours, intensity) are ignored.
    """
    path = Path(os.fspath(path))
    with open(path, "rb") as stream:
        text = stream.read().decode("utf-8", "replace")
    lines = [line for line in text.replace(",", " ").replace(";", " ").splitlines()
             if line.strip() and not line.lstrip().startswith(("#", "//"))]
    if not lines:
        raise ValueError(f"point cloud {str(path)!r} holds no points")
    width = len(lines[0].split())
    try:
        values = np.loadtxt(lines, dtype=np.float64, ndmin=2, usecols=range(min(width, 6)))
    except ValueError as error:
        raise ValueError(f"could not read point cloud {str(path)!r}: {error}") from None
    if values.shape[1] < 3:
        raise ValueError(f"point cloud {str(path)!r}: expected x y z [nx ny nz] per line, got {values.shape[1]} "
                         "columns")
    normals = None
    if values.shape[1] >= 6:
        length = np.linalg.norm(values[:, 3:6], axis=1)
        if np.mean(np.abs(length - 1.0) < 1e-2) > 0.99:
            normals = values[:, 3:6]
    return Cloud(values[:, :3], normals)


def read_e57(path) -> Cloud:
    """Every scan of an E57 file (through pye57), in the file's world frame, with normals where it has them.

    Points flagged invalid are left out; spherical coordinates are converted;
    each point keeps its scan's position as its viewpoint, so that estimated
    normals face the scanner.
    """
    path = Path(os.fspath(path))
    try:
        import pye57
    except ImportError as error:
        raise ValueError(f"point cloud {str(path)!r}: reading E57 needs pye57 ({error}): pip install "
                         "\"pvrelief[points]\"") from None
    try:
        e57 = pye57.E57(str(path))
    except Exception as error:  # libE57's exceptions
        raise ValueError(f"could not read E57 file {str(path)!r}: {error}") from None
    pieces = []
    for scan in range(e57.scan_count):
        try:
            header = e57.get_header(scan)
            raw = e57.read_scan_raw(scan)
        except Exception as error:
            raise ValueError(f"could not read scan {scan} of E57 file {str(path)!r}: {error}") from None
        pieces.append(_e57_scan(raw, header, path, scan))
    if not pieces:
        raise ValueError(f"E57 file {str(path)!r} holds no scan")
    points = np.concatenate([p[0] for p in pieces])
    with_normals = all(p[1] is not None for p in pieces)
    normals = np.concatenate([p[1] for p in pieces]) if with_normals else None
    viewpoints = np.concatenate([p[2] for p in pieces])
    return Cloud(points, normals, viewpoints)


def _e57_scan(raw, header, path, scan):
    if all(f"cartesian{axis}" in raw for axis in "XYZ"):
        local = np.column_stack([np.asarray(raw[f"cartesian{axis}"], np.float64) for axis in "XYZ"])
        invalid = np.asarray(raw.get("cartesianInvalidState", np.zeros(len(local))))
    elif all(f"spherical{part}" in raw for part in ("Range", "Azimuth", "Elevation")):
        r, azimuth, elevation = (np.asarray(raw[f"spherical{part}"], np.float64)
                                 for part in ("Range", "Azimuth", "Elevation"))
        local = np.column_stack([r * np.cos(elevation) * np.cos(azimuth), r * np.cos(elevation) * np.sin(azimuth),
                                 r * np.sin(elevation)])
        invalid = np.asarray(raw.get("sphericalInvalidState", np.zeros(len(local))))
    else:
        raise ValueError(f"E57 file {str(path)!r}: scan {scan} has neither cartesian nor spherical coordinates")
    valid = invalid == 0
    rotation = np.asarray(header.rotation_matrix, np.float64)
    translation = np.asarray(header.translation, np.float64)
    points = local[valid] @ rotation.T + translation
    normals = None
    if all(f"nor:normal{axis}" in raw for axis in "XYZ"):
        normals = np.column_stack([np.asarray(raw[f"nor:normal{axis}"], np.float64) for axis in "XYZ"])[valid]
        normals = normals @ rotation.T
    return points, normals, np.broadcast_to(translation, points.shape)


def sample_surface(mesh, n, normals, *, seed=0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points drawn uniformly over the area of a triangle ``mesh``, with ``normals`` (per vertex)
    interpolated there and made unit: a scanner's cloud of a known surface (tests, benchmarks).

    Examples
    --------
    >>> import numpy as np, pyvista as pv
    >>> from pvrelief.points import sample_surface
    >>> sphere = pv.Icosphere(nsub=3)
    >>> cloud, normals = sample_surface(sphere, 500, np.asarray(sphere.points))
    >>> bool(np.allclose(np.linalg.norm(cloud, axis=1), 1.0, atol=0.02))
    True
    """
    rng = np.random.default_rng(seed)
    points, faces = np.asarray(mesh.points, np.float64), np.asarray(mesh.regular_faces)
    normals = np.asarray(normals, np.float64)
    a, b, c = (points[faces[:, k]] for k in range(3))
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    f = rng.choice(len(faces), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.c_[1 - s, s * (1 - r2), s * r2]  # uniform over each triangle
    cloud = w[:, :1] * a[f] + w[:, 1:2] * b[f] + w[:, 2:] * c[f]
    normal = sum(w[:, k:k + 1] * normals[faces[f, k]] for k in range(3))
    return cloud, normal / np.linalg.norm(normal, axis=1, keepdims=True)


def values_at(dataset, points, name) -> np.ndarray:
    """The point array ``name`` of a triangle mesh interpolated (barycentric) at its closest points to ``points``:
    how a mesh made from a cloud is compared with the mesh the cloud came from."""
    cell, closest = dataset.find_closest_cell(points, return_closest_point=True)
    corners = np.asarray(dataset.regular_faces)[cell]
    a, b, c = (np.asarray(dataset.points)[corners[:, k]] for k in range(3))
    v0, v1, v2 = b - a, c - a, closest - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = d00 * d11 - d01 * d01
    v, w = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
    values = np.asarray(dataset[name])
    u = 1 - v - w
    if values.ndim == 2:
        u, v, w = u[:, None], v[:, None], w[:, None]
    return u * values[corners[:, 0]] + v * values[corners[:, 1]] + w * values[corners[:, 2]]
