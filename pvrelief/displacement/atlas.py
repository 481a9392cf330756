"""A base mesh and its texture atlas: the surface seen from the texture and the texture seen from the surface.

:func:`atlas_of` splits a textured base mesh two ways: the *drawn* mesh (a
point per position and texture coordinate: points are duplicated along the
atlas' seams, as a GPU needs them) and the *surface* (a point per position:
the seams closed, so that slices walk across them). :func:`texel_map`
rasterises the atlas: for each texel centre, the triangle that holds it and
its barycentric coordinates there, and for the texels around the charts (the
gutter) the nearest point of the nearest chart, so that a filtered lookup at a
chart's border reads the surface on both sides of its seam alike.
:func:`sample_bilinear` reads an image at texture coordinates, as a GPU's
linear filter does, repeating beyond ``[0, 1]`` (Blender's default extension).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv

from pvrelief._mesh import face_normals, orient_triangles, vertex_normals
from pvrelief.analysis.topology import build_topology

#: The names under which readers store texture coordinates, when none is marked active.
TCOORD_NAMES = ("TCoords", "TextureCoordinates", "Texture Coordinates", "TEXCOORD_0", "UV", "uv", "st")
#: Texture coordinates may stray this far outside ``[0, 1]`` (rounding of the files' decimals).
UV_TOLERANCE = 1e-4
#: Texels strictly inside two triangles (farther than this in barycentric terms from their edges) are an overlap.
_OVERLAP_MARGIN = 1e-3
#: A share of the covered texels inside two triangles at once beyond which the charts overlap (mirrored UVs).
OVERLAP_SHARE = 0.005
#: Texel-triangle pairs tested at once by the rasteriser.
_PAIRS = 1 << 22


@dataclass
class Atlas:
    """A triangulated base mesh with texture coordinates, split both ways (see the module's notes).

    Attributes
    ----------
    points : (n, 3) float64
        The drawn mesh's points: one per distinct (position, texture coordinate).
    uv : (n, 2) float64
        Their texture coordinates, ``v`` upwards.
    triangles : (m, 3) int64
        The drawn triangles (indices into ``points``), in the input's winding.
    surface_id : (n,) int64
        The surface point of each drawn point.
    surface_points : (p, 3) float64
        The surface: one point per distinct position.
    normals : (p, 3) float64
        Unit area-weighted normals of the surface, consistently oriented (outwards when it is closed).
    """

    points: np.ndarray
    uv: np.ndarray
    triangles: np.ndarray
    surface_id: np.ndarray
    surface_points: np.ndarray
    normals: np.ndarray

    @property
    def surface_triangles(self) -> np.ndarray:
        """The drawn triangles on the surface's points (the same winding)."""
        return self.surface_id[self.triangles]

    def drawn_mesh(self) -> pv.PolyData:
        """The drawn mesh: ``TCoords`` (active texture coordinates) and the surface's ``Normals``."""
        mesh = pv.PolyData.from_regular_faces(self.points, self.triangles)
        mesh.point_data["TCoords"] = self.uv.astype(np.float32)
        mesh.point_data.active_texture_coordinates_name = "TCoords"
        mesh.point_data["Normals"] = self.normals[self.surface_id].astype(np.float32)
        mesh.point_data.active_normals_name = "Normals"
        return mesh


def texture_coordinates(mesh, name: str = "base") -> np.ndarray:
    """The ``(n, 2)`` texture coordinates of ``mesh``: its active ones, or a point array of a usual name."""
    coords = mesh.point_data.active_texture_coordinates
    if coords is None:
        for key in TCOORD_NAMES:
            if key in mesh.point_data and np.asarray(mesh.point_data[key]).ndim == 2:
                coords = mesh.point_data[key]
                break
    if coords is None:
        raise ValueError(f"{name} has no texture coordinates (UVs): a displacement map needs a base mesh unwrapped "
                         f"into a texture atlas (in Blender: UV > Unwrap; exported as the vt lines of an OBJ)")
    coords = np.asarray(coords, dtype=np.float64)
    if coords.ndim != 2 or coords.shape[1] < 2 or len(coords) != mesh.n_points:
        raise ValueError(f"{name}: its texture coordinates must be (n_points, 2), got {coords.shape}")
    coords = coords[:, :2]
    if not np.all(np.isfinite(coords)):
        raise ValueError(f"{name}: its texture coordinates hold NaN or infinite values")
    low, high = coords.min(axis=0), coords.max(axis=0)
    if low.min() < -UV_TOLERANCE or high.max() > 1 + UV_TOLERANCE:
        raise ValueError(f"{name}: texture coordinates must lie in [0, 1] (one texel, one place of the surface), got "
                         f"u in [{low[0]:.3g}, {high[0]:.3g}], v in [{low[1]:.3g}, {high[1]:.3g}]; tiled (UDIM) or "
                         f"repeated textures are not supported")
    return np.clip(coords, 0.0, 1.0)


def atlas_of(mesh, name: str = "base") -> Atlas:
    """The :class:`Atlas` of a textured base mesh (``pyvista.PolyData``); ``ValueError`` naming ``name`` if not one."""
    if not isinstance(mesh, pv.PolyData):
        raise TypeError(f"{name} must be a pyvista.PolyData surface with texture coordinates, got "
                        f"{type(mesh).__name__}")
    if mesh.n_points == 0 or mesh.GetNumberOfPolys() + mesh.GetNumberOfStrips() == 0:
        raise ValueError(f"{name} must be a surface with polygonal faces; it has none")
    uv = texture_coordinates(mesh, name)
    points = np.asarray(mesh.points, dtype=np.float64)
    if not np.all(np.isfinite(points)):
        raise ValueError(f"{name}: its points hold NaN or infinite coordinates")
    surface = mesh if mesh.is_all_triangles and not (mesh.n_lines or mesh.n_verts) else mesh.triangulate()
    if surface.n_points != mesh.n_points:  # (triangulate keeps the points, in their order)
        raise ValueError(f"{name}: triangulating its faces changed its points")
    faces = pv.PolyData(surface.points, faces=surface.faces) if surface is not mesh else surface  # no lines
    triangles = np.asarray(faces.regular_faces, dtype=np.int64).reshape(-1, 3)
    # one drawn point per (position, uv); one surface point per position
    key = np.hstack([points, uv])
    _, drawn_first, drawn_of = np.unique(key, axis=0, return_index=True, return_inverse=True)
    _, surface_first, surface_of = np.unique(points, axis=0, return_index=True, return_inverse=True)
    drawn_of, surface_of = drawn_of.ravel(), surface_of.ravel()
    tris = drawn_of[triangles]
    distinct = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 2] != tris[:, 0])
    corners = surface_of[triangles]
    distinct &= (corners[:, 0] != corners[:, 1]) & (corners[:, 1] != corners[:, 2]) & (corners[:, 2] != corners[:, 0])
    tris = tris[distinct]
    if not len(tris):
        raise ValueError(f"{name} has no triangle of three distinct points")
    surface_points = points[surface_first]
    surface_id = surface_of[drawn_first]
    tris = wound_consistently(surface_points, surface_id, tris)
    normals = vertex_normals(surface_points, surface_id[tris])
    return Atlas(points=points[drawn_first], uv=uv[drawn_first], triangles=tris, surface_id=surface_id,
                 surface_points=surface_points, normals=normals)


def wound_consistently(surface_points, surface_id, triangles) -> np.ndarray:
    """The drawn ``triangles`` rewound so that the surface's triangles agree (outwards where it is closed)."""
    corners = surface_id[triangles]
    topology = build_topology(corners, len(surface_points))
    if topology.consistent and not topology.closed:
        return triangles
    oriented = orient_triangles(surface_points, corners.astype(np.int64))
    # a row turned over (not a rotation of the input): swap two corners of the drawn triangle too
    position = np.argmax(corners == oriented[:, :1], axis=1)
    kept = oriented[:, 1] == corners[np.arange(len(corners)), (position + 1) % 3]
    out = triangles.copy()
    out[~kept] = out[~kept][:, [0, 2, 1]]
    return out


# ----------------------------------------------------------------------------- the texels


@dataclass
class TexelMap:
    """Where each texel of a ``(rows, cols)`` texture lies on the surface.

    ``triangle[r, c]`` is the drawn triangle of texel ``(r, c)`` (row 0 at the
    top, ``v = 1``), -1 for none; ``bary[r, c]`` its barycentric coordinates
    there (clamped into the triangle for a gutter texel); ``inside`` marks the
    texels whose centre lies in a triangle (the others with a triangle are the
    gutter).
    """

    triangle: np.ndarray
    bary: np.ndarray
    inside: np.ndarray

    @property
    def shape(self):
        return self.triangle.shape

    @property
    def mask(self) -> np.ndarray:
        """2 inside a chart, 1 in the gutter, 0 elsewhere (uint8)."""
        return np.where(self.inside, 2, np.where(self.triangle >= 0, 1, 0)).astype(np.uint8)


def texel_coordinates(uv, shape) -> np.ndarray:
    """``(col, row)`` of texture coordinates in texels: texel centres are the integers, row 0 at the top."""
    rows, cols = shape
    return np.stack([uv[..., 0] * cols - 0.5, (1.0 - uv[..., 1]) * rows - 0.5], axis=-1)


def texel_map(atlas: Atlas, shape, *, padding: int = 8, name: str = "base") -> TexelMap:
    """Rasterise ``atlas`` on a texture of ``shape`` (rows, cols): see :class:`TexelMap`.

    A texel whose centre lies in no triangle takes the nearest covered texel's
    triangle within ``padding`` texels, at its own position clamped into that
    triangle (the gutter). ``ValueError`` if the charts overlap (texels inside
    two triangles that share no edge there: mirrored or stacked UVs), since a
    texel would then stand for two places of the surface.
    """
    rows, cols = shape
    corners = texel_coordinates(atlas.uv[atlas.triangles], shape)  # (m, 3, 2)
    best = np.full(rows * cols, -np.inf)  # the best smallest barycentric of a triangle holding each texel
    triangle = np.full(rows * cols, -1, dtype=np.int64)
    bary = np.zeros((rows * cols, 3))
    overlap = np.zeros(rows * cols, dtype=np.int32)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    usable = np.abs(det) > 1e-12  # triangles of no area in the texture hold no texel
    low = np.clip(np.ceil(corners.min(axis=1) - 1e-9), 0, [cols - 1, rows - 1]).astype(np.int64)
    high = np.clip(np.floor(corners.max(axis=1) + 1e-9), 0, [cols - 1, rows - 1]).astype(np.int64)
    span = np.where(usable[:, None], high - low + 1, 0)
    span = np.where((corners.max(axis=1) < -0.5) | (corners.min(axis=1) > [cols - 0.5, rows - 0.5]), 0, span)
    counts = span[:, 0] * span[:, 1]
    ids = np.flatnonzero(counts > 0)
    start = 0
    while start < len(ids):
        cumulative = np.cumsum(counts[ids[start:]])
        stop = start + max(1, int(np.searchsorted(cumulative, _PAIRS)))
        chunk = ids[start:stop]
        start = stop
        n = counts[chunk]
        tri = np.repeat(chunk, n)
        local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        width = span[tri, 0]
        col = low[tri, 0] + local % width
        row = low[tri, 1] + local // width
        dx, dy = col - a[tri, 0], row - a[tri, 1]
        l1 = (dx * e2[tri, 1] - dy * e2[tri, 0]) / det[tri]
        l2 = (e1[tri, 0] * dy - e1[tri, 1] * dx) / det[tri]
        l0 = 1.0 - l1 - l2
        smallest = np.minimum(np.minimum(l0, l1), l2)
        hit = smallest >= -1e-9
        pixel = row * cols + col
        strict = hit & (smallest > _OVERLAP_MARGIN)
        np.add.at(overlap, pixel[strict], 1)
        pixel, tri, smallest = pixel[hit], tri[hit], smallest[hit]
        l0, l1, l2 = l0[hit], l1[hit], l2[hit]
        order = np.lexsort((-smallest, pixel))  # per texel, the triangle that holds it most firmly first
        first = order[np.r_[True, pixel[order][1:] != pixel[order][:-1]]]
        better = smallest[first] > best[pixel[first]]
        take = first[better]
        best[pixel[take]] = smallest[take]
        triangle[pixel[take]] = tri[take]
        bary[pixel[take]] = np.stack([l0[take], l1[take], l2[take]], axis=1)
    inside = triangle >= 0
    if not inside.any():
        raise ValueError(f"{name}: its texture coordinates cover no texel of the {cols} x {rows} texture (every "
                         f"triangle of the atlas has no area in it)")
    overlapping = int(np.count_nonzero(overlap > 1))
    if overlapping > OVERLAP_SHARE * int(inside.sum()):
        raise ValueError(f"{name}: its UV charts overlap ({overlapping:,} texels lie inside two triangles: mirrored "
                         f"or stacked UVs, or seams merged as pvrelief.read merges them: read the base with "
                         f"pvrelief.io.read_textured_mesh); per-texel results need each texel at one place of the "
                         f"surface")
    if padding > 0 and not inside.all():
        _fill_gutter(triangle, bary, inside, corners, (rows, cols), padding, atlas)
    return TexelMap(triangle=triangle.reshape(rows, cols), bary=bary.reshape(rows, cols, 3),
                    inside=inside.reshape(rows, cols))


def _fill_gutter(triangle, bary, inside, corners, shape, padding, atlas) -> None:
    """Give each texel within ``padding`` of a chart a place on the surface: beyond its chart's edge, across the seam.

    The texel takes the triangle of the nearest covered texel; its position,
    extended beyond that triangle's edge, is unfolded into the triangle on the
    other side of the edge on the surface (the neighbouring chart's): so the
    gutter holds the surface as it goes on past the seam, and a filtered
    lookup at the border of either chart reads the same values. Where there is
    no triangle beyond (the surface's own border) or the texel lies beyond
    that one too, the position is clamped into the triangle.
    """
    from scipy.ndimage import distance_transform_edt

    rows, cols = shape
    distance, (near_row, near_col) = distance_transform_edt(~inside.reshape(rows, cols), return_indices=True)
    gutter = np.flatnonzero((distance.ravel() > 0) & (distance.ravel() <= padding))
    if not len(gutter):
        return
    source = near_row.ravel()[gutter] * cols + near_col.ravel()[gutter]
    tri = triangle[source]
    point = np.stack([gutter % cols, gutter // cols], axis=1).astype(np.float64)
    own = _barycentric_2d(point, corners[tri])
    # the edge it lies beyond (opposite the most negative coordinate) and the triangle across it on the surface
    corner = np.argmin(own, axis=1)
    across = _neighbours(atlas)[tri, corner]
    done = np.zeros(len(gutter), dtype=bool)
    has = np.flatnonzero(across >= 0)
    if len(has):
        unfolded = _unfold(atlas, tri[has], corner[has], own[has], across[has])
        fits = unfolded.min(axis=1) >= -0.25  # within a quarter of the far triangle beyond it: clamp there
        take = has[fits]
        triangle[gutter[take]] = across[take]
        bary[gutter[take]] = _clamp(unfolded[fits])
        done[take] = True
    rest = ~done
    triangle[gutter[rest]] = tri[rest]
    bary[gutter[rest]] = clamped_barycentric(point[rest], corners[tri[rest]])


def _barycentric_2d(point, corners):
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    d = point - a
    safe = np.where(np.abs(det) > 1e-30, det, 1.0)
    l1 = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / safe
    l2 = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / safe
    return np.stack([1 - l1 - l2, l1, l2], axis=1)


def _clamp(bary):
    """Barycentric coordinates pulled into their triangle (negative ones to 0, the rest rescaled)."""
    clipped = np.maximum(bary, 0.0)
    return clipped / np.maximum(clipped.sum(axis=1, keepdims=True), 1e-30)


def _neighbours(atlas) -> np.ndarray:
    """``(m, 3)``: the drawn triangle across the surface edge opposite each corner (-1 on a border or where more
    than two triangles share the edge)."""
    corners = atlas.surface_triangles
    m, n = len(corners), len(atlas.surface_points)
    a = np.concatenate([corners[:, 1], corners[:, 2], corners[:, 0]])  # the edge opposite corner 0, 1, 2
    b = np.concatenate([corners[:, 2], corners[:, 0], corners[:, 1]])
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    same = sorted_key[1:] == sorted_key[:-1]
    pair = np.flatnonzero(same & np.r_[True, ~same[:-1]] & np.r_[~same[1:], True])  # exactly two share it
    out = np.full(3 * m, -1, dtype=np.int64)
    first, second = order[pair], order[pair + 1]
    out[first] = second % m
    out[second] = first % m
    return out.reshape(3, m).T


def _unfold(atlas, tri, corner, bary, across):
    """Barycentric coordinates in triangle ``across`` of points at ``bary`` (beyond the edge opposite ``corner``)
    of triangle ``tri``, the two triangles unfolded flat about their shared edge."""
    points = atlas.points[atlas.triangles]  # (m, 3, 3) in 3D
    rows = np.arange(len(tri))
    own = points[tri]
    p = np.einsum("tc,tcd->td", bary, own)
    i, j = (corner + 1) % 3, (corner + 2) % 3
    a, b, c = own[rows, i], own[rows, j], own[rows, corner]
    edge = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", edge, edge), 1e-30)
    s = np.einsum("ij,ij->i", p - a, edge) / length2
    foot = a + s[:, None] * edge
    inward = c - (a + (np.einsum("ij,ij->i", c - a, edge) / length2)[:, None] * edge)  # towards c, in tri's plane
    inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-30)
    depth = np.einsum("ij,ij->i", p - foot, -inward)  # how far beyond the edge
    other = points[across]
    surface_other = atlas.surface_id[atlas.triangles[across]]
    far = np.argmax((surface_other != atlas.surface_id[atlas.triangles[tri, i]][:, None])
                    & (surface_other != atlas.surface_id[atlas.triangles[tri, j]][:, None]), axis=1)
    d = other[rows, far]
    into = d - (a + (np.einsum("ij,ij->i", d - a, edge) / length2)[:, None] * edge)
    into /= np.maximum(np.linalg.norm(into, axis=1, keepdims=True), 1e-30)
    q = foot + depth[:, None] * into
    # barycentric coordinates of q in the other triangle (it lies in its plane)
    o0, o1, o2 = other[:, 0], other[:, 1], other[:, 2]
    v0, v1, v2 = o1 - o0, o2 - o0, q - o0
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    det = np.where(np.abs(d00 * d11 - d01 * d01) > 1e-30, d00 * d11 - d01 * d01, 1.0)
    l1 = (d11 * d20 - d01 * d21) / det
    l2 = (d00 * d21 - d01 * d20) / det
    return np.stack([1 - l1 - l2, l1, l2], axis=1)


def clamped_barycentric(point, corners) -> np.ndarray:
    """Barycentric coordinates ``(k, 3)`` of the nearest point of each triangle ``corners[k]`` (``(k, 3, 2)``) to
    ``point[k]``."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    candidates, distances = [], []
    for (p, q, i, j) in ((a, b, 0, 1), (b, c, 1, 2), (c, a, 2, 0)):
        edge = q - p
        t = np.clip(np.einsum("ij,ij->i", point - p, edge) / np.maximum(np.einsum("ij,ij->i", edge, edge), 1e-30),
                    0.0, 1.0)
        nearest = p + t[:, None] * edge
        weights = np.zeros((len(point), 3))
        weights[:, i] = 1.0 - t
        weights[:, j] = t
        candidates.append(weights)
        distances.append(np.linalg.norm(point - nearest, axis=1))
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    d = point - a
    safe = np.where(np.abs(det) > 1e-30, det, 1.0)
    l1 = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / safe
    l2 = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / safe
    inside = np.stack([1 - l1 - l2, l1, l2], axis=1)
    choice = np.argmin(np.stack(distances, axis=1), axis=1)
    out = np.stack(candidates, axis=1)[np.arange(len(point)), choice]
    holds = inside.min(axis=1) >= 0
    out[holds] = inside[holds]
    return out


def sample_bilinear(image, uv) -> np.ndarray:
    """``image`` (rows, cols[, c]; row 0 at ``v = 1``) at texture coordinates ``uv`` (..., 2), filtered linearly
    between texel centres and repeated beyond ``[0, 1]`` (as a GPU's ``GL_REPEAT`` and Blender's *Repeat*)."""
    rows, cols = image.shape[:2]
    xy = texel_coordinates(np.asarray(uv, np.float64), (rows, cols))
    x0, y0 = np.floor(xy[..., 0]), np.floor(xy[..., 1])
    fx, fy = xy[..., 0] - x0, xy[..., 1] - y0
    c0, r0 = x0.astype(np.int64) % cols, y0.astype(np.int64) % rows
    c1, r1 = (c0 + 1) % cols, (r0 + 1) % rows
    if image.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    top = image[r0, c0] * (1 - fx) + image[r0, c1] * fx
    bottom = image[r1, c0] * (1 - fx) + image[r1, c1] * fx
    return top * (1 - fy) + bottom * fy


def triangle_areas(points, triangles) -> np.ndarray:
    """Areas of triangles in 3D."""
    return 0.5 * np.linalg.norm(face_normals(np.asarray(points, np.float64), triangles), axis=1)
