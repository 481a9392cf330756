"""A base that moves: an analysed relief re-expressed on deformed base points, without a new analysis.

The paper (section 7): "for dynamic scenes, there is no need to update the
analysis during animation since in most cases, only the base surface is
deformed". What the analysis found is intrinsic to the relief: the heights,
the fits along slices in the tangent frame, the memberships, curvatures and
visibility. What depends on where the base lies is a handful of vectors per
point: the base normal, the tangent frame ``e1`` and the normals of the
detailed surface (``relief_detail_normal``, the enhanced ``relief_normal``).

:func:`deform` takes new base points (the same points and triangles, moved),
recomputes the base's area-weighted vertex normals (as
:func:`pvrelief.decompose` makes them) and carries every vector of a point
into its new tangent frame: the frame ``(t, n x t, n)`` at a point before and
after, with ``n`` the base normal and ``t`` the image of the tangent under the
triangles' linear maps (their deformation gradients, area-weighted over the
point's triangles and projected onto the new tangent plane), so that a vector
keeps its coordinates in the frame. A rigid motion turns every vector by the
motion's rotation exactly; a bend turns each point's vectors with its own
piece of the surface; the detailed surface is ``b' + h n_B'``. Stretching
does not change the normals' coordinates (the slopes of the relief stay those
analysed), and the fits stay valid in the carried frame, so combining the
deformed dataset again gives the carried ``relief_normal``.

:class:`Deformation` holds what does not depend on the new points (the
triangles, the linear map from points to tangents, each vector's coordinates
in the old frame), so that an animation pays only the new normals and frames
per step: :meth:`pvrelief.shading.ReliefActor.deform` updates a plotted relief
in place this way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv

from pvrelief._mesh import cross, edge_table, face_normals, orient_triangles

_UP = np.array([0.0, 0.0, 1.0])  # the normal where a point has none (no triangle with area)

#: The point arrays of vectors that a deformation turns with the surface (those a dataset holds).
VECTORS = ("relief_base_normal", "relief_frame", "relief_detail_normal", "relief_normal", "Normals")


@dataclass(frozen=True)
class Frames:
    """Unit tangent ``t``, bitangent ``b = n x t`` and base normal ``n`` per point, each ``(n, 3)`` float64,
    of the base on ``points``."""

    t: np.ndarray
    b: np.ndarray
    n: np.ndarray
    points: np.ndarray

    def carry(self, coordinates: np.ndarray, out=None) -> np.ndarray:
        """The vectors of frame ``coordinates`` ``(n, 3)`` (along ``t``, ``b``, ``n``) in world space.

        ``out``: an ``(n, 3)`` array (float32, say) to write them to, rounded once from float64.
        """
        total = np.multiply(coordinates[:, 0:1], self.t)
        scratch = np.multiply(coordinates[:, 1:2], self.b)
        total += scratch
        np.multiply(coordinates[:, 2:3], self.n, out=scratch)
        if out is None:
            total += scratch
            return total
        return np.add(total, scratch, out=out)

    def coordinates(self, vectors) -> np.ndarray:
        """The coordinates ``(n, 3)`` of world ``vectors`` ``(n, 3)`` in this frame."""
        v = np.asarray(vectors, dtype=np.float64)
        return np.stack([np.einsum("ij,ij->i", v, self.t), np.einsum("ij,ij->i", v, self.b),
                         np.einsum("ij,ij->i", v, self.n)], axis=1)


class Deformation:
    """What re-expressing ``dataset``'s relief on moved base points needs, computed once.

    Parameters
    ----------
    dataset : pyvista.PolyData
        A relief mesh: the base surface with ``relief_height`` (from
        :func:`pvrelief.decompose`, :func:`pvrelief.analyze` or
        :func:`pvrelief.combine`). It is not modified, and later changes to it
        are not seen.
    vectors : dict, optional
        More vectors to carry, by name, each ``(n_points, 3)`` (for instance
        the normals of a drawn surface); they are carried by :meth:`carry`
        under their names.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> from pvrelief.deform import Deformation
    >>> tablet = pvrelief.datasets.load_tablet(resolution=64)
    >>> motion = Deformation(tablet)
    >>> turned = tablet.points @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # a quarter turn about z
    >>> frames = motion.frames(turned)
    >>> normals = motion.carry(frames)["relief_base_normal"]
    >>> bool(np.allclose(normals, tablet["relief_base_normal"] @ [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-5))
    True
    """

    def __init__(self, dataset, *, vectors=None):
        faces, n = _check_dataset(dataset)
        points = np.asarray(dataset.points, dtype=np.float64)
        table = edge_table(faces, n)
        if not table.consistent:  # the normals need one winding (as decompose and analyze wind them)
            faces = orient_triangles(points, faces, table)
        self.faces = faces
        self.n_points = n
        self._incidence = _incidence(faces, n)
        self.height = _check_array(dataset.point_data, "relief_height", n, 1)
        normal = self._normals(points)
        given = dataset.point_data
        if "relief_frame" in given:
            tangent = _check_array(given, "relief_frame", n, 3)
        elif "relief_base_normal" in given:
            tangent = _tangent_frame(_unit(_check_array(given, "relief_base_normal", n, 3), normal))
        else:
            tangent = _tangent_frame(normal)
        tangent = _tangent(tangent, normal, normal)
        self._gradient = _tangent_operator(points, faces, tangent)
        # The reference frame is the one frames() finds for the points as they are: the same points give back the
        # same vectors, to rounding.
        reference = self._frames(points, normal, fallback=tangent)
        self._coordinates = {}
        # Unit coordinates in an orthonormal frame: the carried vectors are unit too.
        for name in VECTORS:
            if name in given and given[name].ndim == 2 and given[name].shape[1] == 3:
                self._coordinates[name] = _unit(reference.coordinates(_check_array(given, name, n, 3)), _UP)
        for name, values in (vectors or {}).items():
            self._coordinates[name] = _unit(reference.coordinates(_check_vectors(values, name, n)), _UP)
        if "relief_base_normal" not in self._coordinates:
            self._coordinates["relief_base_normal"] = reference.coordinates(normal)
        # The vectors that are the base's own normals to float32 rounding (decompose's): the new ones, uncarried.
        self._normal = {name for name, c in self._coordinates.items() if np.all(c[:, 2] > 1.0 - 1e-6)}
        self._fallback = reference.t

    @property
    def names(self) -> tuple[str, ...]:
        """The vectors :meth:`carry` gives, by name."""
        return tuple(self._coordinates)

    def frames(self, points) -> Frames:
        """The tangent frames of the base on ``points`` (the dataset's points, moved: ``(n, 3)``)."""
        points = _check_points(points, self.n_points)
        return self._frames(points, self._normals(points), fallback=self._fallback)

    def detailed_points(self, frames: Frames, base_normal=None, out=None) -> np.ndarray:
        """The detailed surface ``b + h n_B`` on the base of ``frames`` (``base_normal`` default: ``frames.n``);
        written to ``out`` if given."""
        points = frames.points
        if out is not None and np.may_share_memory(out, points):
            points = points.copy()  # read before out is written
        out = np.multiply(self.height[:, None], frames.n if base_normal is None else base_normal, out=out)
        out += points
        return out

    def carry(self, frames: Frames, names=None) -> dict:
        """The vectors, by name (default: all of :attr:`names`), carried into ``frames``; ``(n, 3)`` float64 each."""
        names = self.names if names is None else names
        return {name: self.vector(frames, name) for name in names}

    def vector(self, frames: Frames, name: str, out=None) -> np.ndarray:
        """The vector ``name`` carried into ``frames``: ``(n, 3)`` float64, or written to ``out`` (rounded once)."""
        if name not in self._normal:
            return frames.carry(self._coordinates[name], out=out)
        if out is None:
            return frames.n
        out[:] = frames.n
        return out

    def apply(self, dataset, points) -> pv.PolyData:
        """A copy of ``dataset`` (the one this was made from) on base ``points``, with its vectors carried."""
        frames = self.frames(points)
        carried = self.carry(frames)
        out = dataset.copy(deep=True)
        out.points = frames.points.astype(out.points.dtype, copy=False)
        for name, values in carried.items():
            dtype = out.point_data[name].dtype if name in out.point_data else np.float32
            out.point_data[name] = values.astype(dtype)
        return out

    # -- helpers

    def _normals(self, points) -> np.ndarray:
        return _unit(self._incidence @ face_normals(points, self.faces), _UP, overwrite=True)

    def _frames(self, points, normal, *, fallback) -> Frames:
        tangent = _tangent(self._gradient @ points, normal, fallback, overwrite=True)
        return Frames(tangent, cross(normal, tangent), normal, points)


def deform(dataset, points) -> pv.PolyData:
    """Re-express an analysed relief on moved base points, without a new analysis.

    The base normals are recomputed from the new points (area-weighted, as
    :func:`pvrelief.decompose` makes them) and every vector of a point (the
    base normal, the tangent frame, the detailed and the enhanced normals)
    is carried into the point's new tangent frame, keeping its coordinates
    there (see :mod:`pvrelief.deform`). The heights, the fits and every
    combined array but ``relief_normal`` are the relief's own and do not
    change: the detailed surface drawn is ``points + relief_height *
    relief_base_normal``. For many steps of an animation, make a
    :class:`Deformation` once, or update a plotted relief in place with
    :meth:`pvrelief.shading.ReliefActor.deform`.

    Parameters
    ----------
    dataset : pyvista.PolyData
        A relief mesh with ``relief_height`` (decomposed, analysed or combined);
        it is not modified.
    points : array_like, shape (n_points, 3)
        The new positions of its base points (the same points, moved: the
        triangles are the dataset's).

    Returns
    -------
    pyvista.PolyData
        A copy of ``dataset`` on ``points``, with ``relief_base_normal``,
        ``relief_frame``, ``relief_detail_normal``, ``relief_normal`` (and
        ``Normals``) carried, those the dataset holds; ``relief_base_normal``
        is added when it had none.

    Raises
    ------
    TypeError
        If ``dataset`` is not a PolyData, or ``points`` not numeric.
    ValueError
        If ``dataset`` has no triangles or no ``relief_height``, or ``points``
        is not ``(n_points, 3)`` of finite numbers.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> tablet = pvrelief.datasets.load_tablet(resolution=64)
    >>> x, y, z = tablet.points.T
    >>> radius = 40.0                                    # roll the tablet onto a cylinder about the y axis
    >>> rolled = np.c_[(radius + z) * np.sin(x / radius), y, (radius + z) * np.cos(x / radius) - radius]
    >>> moved = pvrelief.deform(tablet, rolled)
    >>> bool(np.allclose(moved["relief_height"], tablet["relief_height"]))
    True
    >>> edge = np.argmax(x)                              # the right edge faces sideways now
    >>> bool(moved["relief_base_normal"][edge, 0] > 0.5)
    True
    """
    return Deformation(dataset).apply(dataset, points)


def _check_dataset(dataset) -> tuple[np.ndarray, int]:
    """The ``(m, 3)`` triangles and the point count of a relief mesh."""
    if isinstance(dataset, pv.ImageData):
        raise TypeError("dataset must be a pyvista.PolyData relief mesh; a height field (ImageData) has a fixed "
                        "plane as its base: make it a mesh first (height_field.extract_surface(), with its "
                        "relief_* arrays)")
    if not isinstance(dataset, pv.PolyData):
        raise TypeError(f"dataset must be a pyvista.PolyData relief mesh, got {type(dataset).__name__}")
    if dataset.n_points == 0 or dataset.GetNumberOfPolys() + dataset.GetNumberOfStrips() == 0:
        raise ValueError("dataset has no polygons: deform needs the triangles of a base surface")
    if "relief_height" not in dataset.point_data:
        raise ValueError("dataset has no point array 'relief_height': deform takes a relief mesh "
                         "(from pvrelief.decompose, analyze or combine)")
    from pvrelief._validate import check_cells

    check_cells(dataset, "dataset")
    surface = dataset if dataset.is_all_triangles else dataset.triangulate()
    if surface.n_points != dataset.n_points:
        raise ValueError("dataset could not be triangulated without changing its points")
    faces = np.asarray(surface.regular_faces, dtype=np.int64).reshape(-1, 3)
    return faces, dataset.n_points


def _check_array(data, name, n, components):
    from pvrelief._validate import check_point_array

    return check_point_array(data[name], name, n, components)


def _check_vectors(values, name, n):
    from pvrelief._validate import check_point_array

    return check_point_array(values, f"vectors[{name!r}]", n, 3)


def _check_points(points, n) -> np.ndarray:
    if isinstance(points, pv.DataSet):
        points = points.points
    values = np.asarray(points)
    if not np.issubdtype(values.dtype, np.number) or np.issubdtype(values.dtype, np.complexfloating):
        raise TypeError(f"points must be an array of real numbers, got dtype {values.dtype}")
    if values.shape != (n, 3):
        raise ValueError(f"points must have shape ({n}, 3): the dataset's points, moved; got {values.shape}")
    values = values.astype(np.float64, copy=False)
    if not np.all(np.isfinite(values)):
        raise ValueError("points contain NaN or infinite coordinates")
    return values


def _incidence(faces, n):
    """The ``(n, m)`` sparse matrix summing each point's triangles."""
    import scipy.sparse as sp

    m = len(faces)
    return sp.csr_matrix((np.ones(3 * m), (faces.T.ravel(), np.tile(np.arange(m), 3))), shape=(n, m))


def _tangent_operator(points, faces, tangent):
    """The sparse ``(n, n)`` map ``G`` whose product with moved points gives each point's moved tangent.

    Point ``v``'s tangent, in each of its triangles ``(a, b, c)``, is projected
    onto the triangle's plane and written ``alpha (x_b - x_a) + beta (x_c - x_a)``;
    the triangle's linear map takes it to ``alpha (x'_b - x'_a) + beta (x'_c - x'_a)``,
    summed over the point's triangles with their areas as weights: linear in the moved points ``x'``.
    """
    import scipy.sparse as sp

    a, b, c = (points[faces[:, k]] for k in range(3))
    u, w = b - a, c - a
    uu, uw, ww = (np.einsum("ij,ij->i", p, q) for p, q in ((u, u), (u, w), (w, w)))
    det = uu * ww - uw * uw
    area = 0.5 * np.sqrt(np.maximum(det, 0.0))
    keep = det > 1e-24 * np.maximum(uu * ww, 1e-300)  # degenerate triangles map no tangent
    rows, cols, values = [], [], []
    for corner in range(3):
        v = faces[:, corner]
        t = tangent[v]
        tu, tw = np.einsum("ij,ij->i", t, u), np.einsum("ij,ij->i", t, w)
        safe = np.where(keep, det, 1.0)
        alpha = np.where(keep, (ww * tu - uw * tw) / safe, 0.0) * area
        beta = np.where(keep, (uu * tw - uw * tu) / safe, 0.0) * area
        for column, value in ((faces[:, 1], alpha), (faces[:, 2], beta), (faces[:, 0], -(alpha + beta))):
            rows.append(v)
            cols.append(column)
            values.append(value)
    n = len(points)
    return sp.csr_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


def _tangent(vectors, normal, fallback, *, overwrite=False) -> np.ndarray:
    """``vectors`` projected onto the planes of unit ``normal`` and made unit; ``fallback`` projected where none.

    ``overwrite``: ``vectors`` (a temporary) holds the result.
    """
    along = np.einsum("ij,ij->i", vectors, normal)
    t = vectors if overwrite else vectors.copy()
    t -= along[:, None] * normal
    length = np.einsum("ij,ij->i", t, t)
    # Too short against the vector (|v|^2 = along^2 + |t|^2), compared in squares: no square root of |v|.
    bad = ~(length > 1e-18 * (along * along + length))
    np.sqrt(length, out=length)
    if bad.any():
        f = fallback[bad] - np.einsum("ij,ij->i", fallback[bad], normal[bad])[:, None] * normal[bad]
        f_length = np.linalg.norm(f, axis=1)
        still = ~(f_length > 1e-9)
        if still.any():
            f[still] = _tangent_frame(normal[bad][still])
            f_length[still] = 1.0
        t[bad] = f
        length[bad] = f_length
    t /= length[:, None]
    return t


def _tangent_frame(normals) -> np.ndarray:
    """Unit tangents orthogonal to unit ``normals``: the world axis least aligned with each, projected (as the
    analysis chooses ``e1``)."""
    axis = np.zeros_like(normals)
    axis[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    e1 = axis - np.einsum("ij,ij->i", axis, normals)[:, None] * normals
    return e1 / np.linalg.norm(e1, axis=1, keepdims=True)


def _unit(vectors, fallback, *, overwrite=False) -> np.ndarray:
    """Rows of ``vectors`` made unit; ``fallback`` (a vector, or rows) where a row has no length.

    A new array unless ``overwrite`` (``vectors`` is a temporary: it holds the result).
    """
    length = np.sqrt(np.einsum("ij,ij->i", vectors, vectors))
    bad = ~(length > 0)
    any_bad = bad.any()
    if any_bad:
        length[bad] = 1.0
    out = np.divide(vectors, length[:, None], out=vectors if overwrite else None)
    if any_bad:
        out[bad] = np.broadcast_to(fallback, vectors.shape)[bad]
    return out
