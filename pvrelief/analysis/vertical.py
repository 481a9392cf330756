"""The analysis-side vertical scale: the factor applied to the relief before it is fitted.

The features of a cubic (its curvature extrema, and so the memberships, the
feature curvature and the filter) depend on the unit of height: with gentle
slopes the extrema leave the support (docs/math.md 6.1). The analysis
therefore fits ``s * relief_height`` (and measures ``eta`` on the normals of that
relief), with ``s`` chosen from the relief itself so that its typical bend at
the analysis scales is a fixed dimensionless number:

``s = TARGET_BEND / median |u2| H``

(the median of the values above ``1e-6`` of the largest) over a regular sample
of points ``p``, two tangent directions ``e`` and the half supports ``H`` of the
scales, ``u2`` the coefficient of the least-squares parabola of the heights at
``p + t e``, seven values of ``t`` spread over ``[-H, H]`` (``|u2| H`` is the normalised
coefficient ``|b2|`` of docs/math.md). It is
homogeneous of degree -1 in the heights, so multiplying ``relief_height`` by any
``k`` gives the same rescaled relief and the same features. The drawn geometry
and the shading normals are never rescaled.
"""

from __future__ import annotations

import threading
import warnings

import numpy as np

from pvrelief import params
from pvrelief._sparse import workers

#: The median bend ``|u2| H`` of the rescaled relief at the analysis scales.
TARGET_BEND = 0.3
#: Sample points per axis of a height field (at most this squared are used).
_GRID_SAMPLES = 256
#: Sample vertices of a mesh (at most).
_MESH_SAMPLES = 1024
#: Samples on each side of a slice: the bend is that of their least-squares parabola (three points, the
#: second difference, weighed the finest detail, which a resampling changes, most).
_SLICE_HALF = 3  # 2: igea against igea subdivided 0.0203 apart, 3 and 4: 0.0193
#: Vertices around each sample of a mesh's slice, whose plane gives the height there.
_END_NEIGHBOURS = 8
#: Bounds of an automatic scale (a flat or broken relief gets 1): those of a given one, so that heights in
#: any unit within them (mm on km cells) give the same analysis.
_LIMITS = params.VERTICAL_SCALE_RANGE


def _scale_from_bends(bends) -> float:
    bends = np.concatenate([np.asarray(b, dtype=np.float64).ravel() for b in bends]) if bends else np.empty(0)
    # flat ground (exact zeros, quantised heights, or a smooth function's round-off tails far from its
    # features) carries no scale: the median of the bends above 1e-6 of the largest keeps s homogeneous
    bends = bends[np.isfinite(bends)]
    bends = bends[(bends > 0) & (bends > 1e-6 * bends.max(initial=0.0))]
    if not len(bends):
        return 1.0  # flat: nothing to scale
    scale = TARGET_BEND / float(np.median(bends))
    if not _LIMITS[0] <= scale <= _LIMITS[1]:
        warnings.warn(f"the heights would need a vertical scale of {scale:.3g}, beyond the automatic range "
                      f"[{_LIMITS[0]:g}, {_LIMITS[1]:g}]: analysed at its bound, where the relief is too "
                      f"{'faint' if scale > 1 else 'steep'} to hold features (give the heights in another unit)",
                      RuntimeWarning, stacklevel=2)
    return float(np.clip(scale, *_LIMITS))


def _parabola_bend(heights, t, level):
    """``|u2|`` of the least-squares parabola ``u0 + u1 t + u2 t^2`` of ``heights[..., k]`` at the offsets ``t[k]``:
    ``|heights @ _parabola_weights(t)|``, :func:`_without_round_off`."""
    return _without_round_off(np.abs(heights @ _parabola_weights(t)), t, level)


def _parabola_weights(t):
    """``u2 = sum_k w_k h_k``, ``w_k = (t_k^2 - mean t^2) / sum_j (t_j^2 - mean t^2)^2``, for offsets ``t``
    symmetric about 0 (a line adds nothing)."""
    q = t**2 - np.mean(t**2)
    return q / np.sum(q * q)


def _without_round_off(u2, t, level):
    """``u2``, 0 where it is round-off: below 1e-6 of the heights' ``level`` over ``max t^2`` (float32 data, a
    tilted plane has no bend)."""
    return np.where(u2 > 1e-6 * level / np.max(t**2), u2, 0.0)


def _level(heights) -> float:
    heights = np.asarray(heights, dtype=np.float64)
    heights = heights[np.isfinite(heights)]
    return float(np.abs(heights - np.mean(heights)).max()) if heights.size else 0.0


def _half_supports(scales, spacing):
    return [(int(n) - 1) // 2 * float(spacing) for n in scales]


def grid_vertical_scale(height, valid, dx, dy, scales, spacing) -> float:
    """The automatic vertical scale of a height field (``height[row, col]``, numpy or dask arrays).

    The same lattice of sample points is used whatever the array type, so a
    tiled (dask) raster gets exactly the value of the single-piece analysis
    (its samples are read in one pass). ``valid`` is a boolean array of the
    same shape (or ``None``); NaN heights count as missing.
    """
    ny, nx = height.shape
    lattices = []  # per (scale, axis): the offsets t along the axis and their (rows, cols) index sets p + t e
    for H in _half_supports(scales, spacing):
        for axis, cell, length in ((1, dx, nx), (0, dy, ny)):
            o = max(1, int(round(H / cell)))
            if length <= 2 * o:
                continue
            shifts = np.unique(np.round(np.linspace(-o, o, 2 * _SLICE_HALF + 1)).astype(int))
            centres = np.arange(o, length - o, max(1, (length - 2 * o) // _GRID_SAMPLES))
            other = np.arange(0, (ny, nx)[1 - axis], max(1, (ny, nx)[1 - axis] // _GRID_SAMPLES))
            sets = [(other, centres + shift) if axis == 1 else (centres + shift, other) for shift in shifts]
            lattices.append((shifts * cell, o * cell, sets))
    lazy = any(hasattr(array, "dask") for array in (height, valid))
    if lazy:  # every sample at once: the rows and the columns any lattice touches (one pass over the tiles)
        import dask

        index_sets = [index for *_, sets in lattices for pair in sets for index in pair]
        rows, cols = (np.unique(np.concatenate(index_sets[k::2])) if index_sets else np.empty(0, int) for k in (0, 1))
        grids = [np.asarray(grid) for grid in dask.compute(*[array[rows][:, cols] for array in (height, valid)
                                                              if array is not None])]
    bends, low, high = [], np.inf, -np.inf  # the lattices' parabola bends, and the range of their centres' heights
    for t, H, sets in lattices:
        weights = _parabola_weights(t)  # u2 summed set by set: no stacked copies of the sets
        u2, ok = 0.0, True
        for k, (weight, (r, c)) in enumerate(zip(weights, sets)):
            if not lazy:  # NumPy arrays are read in place, each set (two progressions of indices) a strided view
                values = [array[_as_slice(r), _as_slice(c)] for array in (height, valid) if array is not None]
            else:
                values = [grid[np.ix_(np.searchsorted(rows, r), np.searchsorted(cols, c))] for grid in grids]
            h = np.asarray(values[0], dtype=np.float64)
            good = np.isfinite(h) & (values[1].astype(bool) if valid is not None else True)
            if k == len(t) // 2:  # the lattice's centres (t = 0): the heights' range, for the round-off bound
                low = min(low, float(h.min(where=good, initial=np.inf)))
                high = max(high, float(h.max(where=good, initial=-np.inf)))
            with np.errstate(invalid="ignore", over="ignore"):  # a missing sample drops the whole slice (ok) below
                u2 = u2 + weight * h
            ok = ok & good
        bends.append((np.abs(u2), t, H, ok))
    level = 0.5 * (high - low) if high >= low else 0.0  # of the heights' scale: the round-off bound
    return _scale_from_bends([np.where(ok, _without_round_off(u2, t, level) * H, np.nan) for u2, t, H, ok in bends])


def _as_slice(index) -> slice:
    """The slice of an increasing progression of indices (``np.arange``'s)."""
    step = int(index[1] - index[0]) if len(index) > 1 else 1
    return slice(int(index[0]), int(index[-1]) + 1, step)


def mesh_vertical_scale(points, base_normal, frame, height, detail_normal, valid, scales, spacing) -> float:
    """The automatic vertical scale of a relief mesh (base points, unit base normals, tangents ``e1``).

    Each sample vertex ``b`` is the centre of slices along ``e`` = ``e1`` and
    ``n_B x e1``, sampled at ``2 * _SLICE_HALF + 1`` points ``b + t e``, ``|t| <= H``,
    each height read from the plane of the vertices around it (:func:`_height_at`;
    a border or hole drops the slice). ``detail_normal`` is not used: the
    samples sit on the slice whatever the mesh's resolution.
    """
    points = np.asarray(points, dtype=np.float64)
    step = max(1, len(points) // _MESH_SAMPLES)
    sample = np.arange(step // 2, len(points), step)
    sample = sample[valid[sample]]
    if not len(sample) or len(points) < 3:  # no plane through fewer points
        return 1.0
    tree = kd_tree()(points, balanced_tree=False, compact_nodes=False)  # built for a few thousand queries
    b, h0, nb = points[sample], height[sample], base_normal[sample]
    level = _level(height[valid])
    # every slice's points at once: (direction, scale, offset, sample), t = 0 being the sample itself
    halves = np.asarray(_half_supports(scales, spacing))
    unit_t = np.linspace(-1.0, 1.0, 2 * _SLICE_HALF + 1)[np.arange(2 * _SLICE_HALF + 1) != _SLICE_HALF]
    tangents = np.stack([frame[sample], np.cross(nb, frame[sample])])
    offsets = halves[:, None] * unit_t  # (scale, offset)
    targets = b + offsets[None, :, :, None, None] * tangents[:, None, None]
    across = np.broadcast_to(np.cross(nb, tangents)[:, None, None], targets.shape)
    read, ok = _height_at(tree, points, height, valid, targets.reshape(-1, 3),
                          np.broadcast_to(tangents[:, None, None], targets.shape).reshape(-1, 3),
                          across.reshape(-1, 3))
    read, ok = read.reshape(targets.shape[:-1]), ok.reshape(targets.shape[:-1])
    heights = np.insert(read, _SLICE_HALF, h0, axis=2)  # (direction, scale, 2 _SLICE_HALF + 1, sample)
    ok = ok.all(axis=2)
    bends = [np.where(ok[d, j], _parabola_bend(heights[d, j].T, np.insert(offsets[j], _SLICE_HALF, 0.0), level)
                      * halves[j], np.nan) for d in range(2) for j in range(len(halves))]
    return _scale_from_bends(bends)


def _height_at(tree, points, height, valid, targets, e, across):
    """The relief height at ``targets`` (near the surface): the plane through the nearest vertices, at the target.

    A plane of :data:`_END_NEIGHBOURS` vertices, in the tangent coordinates
    ``e``, ``across`` of the sample, so that the slice's points sit on it
    whatever the sampling (the nearest vertex alone is up to an edge off).
    ``ok`` is False where the neighbours do not surround the target (a border
    or hole) or one is not valid.
    """
    # the queries on every core: they are most of the vertical scale's time (0.1 s of igea's)
    distance, index = tree.query(targets, k=min(_END_NEIGHBOURS, len(points)), workers=workers())
    offsets = points[index] - targets[:, None, :]
    unit = np.maximum(distance.mean(1, keepdims=True), 1e-300)  # coordinates in the neighbours' spread
    x, y = np.einsum("ikj,ij->ik", offsets, e) / unit, np.einsum("ikj,ij->ik", offsets, across) / unit
    design = np.stack([np.ones_like(x), x, y], axis=-1)
    normal_matrix = np.einsum("ikp,ikq->ipq", design, design)
    rhs = np.einsum("ikp,ik->ip", design, height[index])
    ok = np.linalg.det(normal_matrix) > 1e-6 * index.shape[1] ** 3
    ok &= valid[index].all(1)
    ok &= np.hypot(x.mean(1), y.mean(1)) <= 0.5  # surrounded: their centroid near the target
    normal_matrix[~ok] = np.eye(3)
    return np.linalg.solve(normal_matrix, rhs[..., None])[:, 0, 0], ok


def rescaled_normals(normals, base_normal, scale) -> np.ndarray:
    """Detailed normals of the relief rescaled by ``scale``: the tangential part times ``scale``, renormalised.

    For ``n ~ n_B - grad h`` this is the normal of ``scale * h``.
    """
    result = np.empty(np.broadcast_shapes(np.shape(normals), np.shape(base_normal)))
    for first in range(0, len(result), _ROWS):  # in blocks: small temporaries
        rows = slice(first, first + _ROWS)
        n, b = normals[rows], base_normal[rows]
        along = np.einsum("ij,ij->i", n, b)[:, None]
        out = along * b + scale * (n - along * b)
        length = np.linalg.norm(out, axis=1, keepdims=True)
        result[rows] = np.where(length > 0, out / np.where(length > 0, length, 1.0), b)
    return result


# Points per block of rescaled_normals.
_ROWS = 1 << 16


_KD_TREE_MODULE = "scipy.spatial._ckdtree"
_KD_TREE_LOCK = threading.Lock()


def kd_tree():
    """SciPy's ``cKDTree`` class, without importing all of ``scipy.spatial`` where that can be avoided.

    The tree is the one part of ``scipy.spatial`` the vertical scale needs;
    importing the package takes 0.1-0.15 s more (its distance functions load
    ``scipy.special``, its rotations ``scipy.constants``), 3-4% of a scan's
    ``pvrelief render``. So SciPy's compiled tree module is loaded by itself,
    under its own name (a later ``import scipy.spatial`` uses it); if that fails
    in any way, the package is imported as usual.
    """
    import sys

    with _KD_TREE_LOCK:  # two threads' first calls must not load it twice (a compiled module loads once)
        module = sys.modules.get(_KD_TREE_MODULE)
        if module is None and "scipy.spatial" not in sys.modules:
            try:
                module = _load_alone(_KD_TREE_MODULE)
            except Exception:  # another SciPy layout: the usual import below
                sys.modules.pop(_KD_TREE_MODULE, None)
                module = None
    if module is None or not hasattr(module, "cKDTree"):
        from scipy.spatial import cKDTree

        return cKDTree
    return module.cKDTree


def _load_alone(name: str):
    """Load the compiled submodule ``name`` of an imported package's subpackage without importing the subpackage."""
    import importlib.machinery
    import importlib.util
    import os
    import sys

    package, subpackage, leaf = name.split(".")
    folder = os.path.join(os.path.dirname(importlib.import_module(package).__file__), subpackage)
    finder = importlib.machinery.FileFinder(
        folder, (importlib.machinery.ExtensionFileLoader, importlib.machinery.EXTENSION_SUFFIXES))
    spec = finder.find_spec(name)
    if spec is None:
        raise ImportError(f"no compiled {name}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
