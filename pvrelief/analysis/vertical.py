"""The analysis-side vertical scale: the factor applied to the relief before it is fitted.

The features of a cubic (its curvature extrema, and so the memberships, the
feature curvature and the filter) depend on the unit of height: with gentle
slopes the extrema leave the support (docs/math.md 6.1). The analysis
therefore fits ``s * relief_height`` (and measures ``eta`` on the normals of that
relief), with ``s`` chosen from the relief itself so that its typical bend at
the analysis scales is a fixed dimensionless number:

``s = TARGET_BEND / median |h(p + H e) - 2 h(p) + h(p - H e)| / (2 H)``

(the median of the values above ``1e-6`` of the largest) over a regular sample
of points ``p``, two tangent directions ``e`` and the
half supports ``H`` of the scales (for a parabola ``u2 t^2`` the quantity is
``|u2| H``, the normalised coefficient ``|b2|`` of docs/math.md). It is
homogeneous of degree -1 in the heights, so multiplying ``relief_height`` by any
``k`` gives the same rescaled relief and the same features. The drawn geometry
and the shading normals are never rescaled.
"""

from __future__ import annotations

import threading

import numpy as np

#: The median bend ``|u2| H`` of the rescaled relief at the analysis scales.
TARGET_BEND = 0.3
#: Sample points per axis of a height field (at most this squared are used).
_GRID_SAMPLES = 256
#: Sample vertices of a mesh (at most).
_MESH_SAMPLES = 1024
#: Bounds of an automatic scale (a flat or broken relief gets 1).
_LIMITS = (1e-6, 1e6)


def _scale_from_bends(bends) -> float:
    bends = np.concatenate([np.asarray(b, dtype=np.float64).ravel() for b in bends]) if bends else np.empty(0)
    # flat ground (exact zeros, quantised heights, or a smooth function's round-off tails far from its
    # features) carries no scale: the median of the bends above 1e-6 of the largest keeps s homogeneous
    bends = bends[np.isfinite(bends)]
    bends = bends[(bends > 0) & (bends > 1e-6 * bends.max(initial=0.0))]
    if not len(bends):
        return 1.0  # flat: nothing to scale
    median = float(np.median(bends))
    return float(np.clip(TARGET_BEND / median, *_LIMITS))


def _bend(rise_plus, rise_minus, t_plus, t_minus):
    """``|u2|`` of the parabola through ``(-t_minus, rise_minus)``, ``(0, 0)``, ``(t_plus, rise_plus)``:
    ``|rise_plus / t_plus + rise_minus / t_minus| / (t_plus + t_minus)``.

    0 where it is round-off (below 1e-6 of the rises, float32 data): a tilted plane has no bend.
    """
    second = rise_plus / t_plus + rise_minus / t_minus
    first = np.maximum(np.abs(rise_plus / t_plus), np.abs(rise_minus / t_minus))
    return np.where(np.abs(second) > 1e-6 * first, np.abs(second) / (t_plus + t_minus), 0.0)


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
    lattices = []  # per (scale, axis): the three (rows, cols) index sets p - H e, p, p + H e
    for H in _half_supports(scales, spacing):
        for axis, cell, length in ((1, dx, nx), (0, dy, ny)):
            o = max(1, int(round(H / cell)))
            if length <= 2 * o:
                continue
            centres = np.arange(o, length - o, max(1, (length - 2 * o) // _GRID_SAMPLES))
            other = np.arange(0, (ny, nx)[1 - axis], max(1, (ny, nx)[1 - axis] // _GRID_SAMPLES))
            sets = [(other, centres + shift) if axis == 1 else (centres + shift, other) for shift in (-o, 0, o)]
            lattices.append((o * cell, sets))
    # every sample at once: the rows and the columns any lattice touches (one pass over a dask array's tiles)
    index_sets = [index for _, sets in lattices for pair in sets for index in pair]
    rows, cols = (np.unique(np.concatenate(index_sets[k::2])) if index_sets else np.empty(0, int) for k in (0, 1))
    grids = [array[rows][:, cols] for array in (height, valid) if array is not None]
    if any(hasattr(v, "dask") for v in grids):
        import dask

        grids = dask.compute(*grids)
    grids = [np.asarray(grid) for grid in grids]
    values = iter([grid[np.ix_(np.searchsorted(rows, r), np.searchsorted(cols, c))]
                   for _, sets in lattices for r, c in sets for grid in grids])
    bends = []
    for H, _ in lattices:
        samples = []
        for _ in range(3):
            h = np.asarray(next(values), dtype=np.float64)
            ok = np.isfinite(h) & (np.asarray(next(values)).astype(bool) if valid is not None else True)
            samples.append((np.where(ok, h, 0.0), ok))
        (h_minus, a), (h0, b), (h_plus, c) = samples
        bends.append(np.where(a & b & c, _bend(h_plus - h0, h_minus - h0, H, H) * H, np.nan))
    return _scale_from_bends(bends)


def mesh_vertical_scale(points, base_normal, frame, height, detail_normal, valid, scales, spacing) -> float:
    """The automatic vertical scale of a relief mesh (base points, unit base normals, tangents ``e1``).

    Each sample vertex ``b`` is compared with the vertices near ``b +- H e``
    (``e`` = ``e1`` and ``n_B x e1``), whose offsets along ``e`` must reach at
    least ``H / 2`` on both sides (a border or hole drops the sample). Their
    offsets across ``e`` are taken out with the slope of the detailed normal at
    ``b``, so that a tilted plane has no bend: ``u2 = mean((r - g . d) / t^2)``
    over both sides, ``r`` the rise, ``d`` the offset, ``t`` its part along ``e``.
    """
    points = np.asarray(points, dtype=np.float64)
    step = max(1, len(points) // _MESH_SAMPLES)
    sample = np.arange(step // 2, len(points), step)
    sample = sample[valid[sample]]
    if not len(sample):
        return 1.0
    tree = kd_tree()(points, balanced_tree=False, compact_nodes=False)  # built for a few thousand queries
    b, h0, nb = points[sample], height[sample], base_normal[sample]
    n = detail_normal[sample]
    along = np.einsum("ij,ij->i", n, nb)[:, None]
    slope = -(n - along * nb) / np.where(np.abs(along) > 1e-6, along, 1e-6)  # grad h, tangential
    bends = []
    for e in (frame[sample], np.cross(nb, frame[sample])):
        for H in _half_supports(scales, spacing):
            # a vertex within 1.5 times the nearest one's distance is as good a sample (and much quicker)
            ends = [tree.query(b + side * H * e, eps=0.5)[1] for side in (1.0, -1.0)]
            offsets = [points[i] - b for i in ends]
            t = [np.einsum("ij,ij->i", d, e) for d in offsets]
            ok = (t[0] >= H / 2) & (t[1] <= -H / 2) & valid[ends[0]] & valid[ends[1]]
            rises = [height[i] - h0 for i in ends]
            curved = [r - np.einsum("ij,ij->i", slope, d) for r, d in zip(rises, offsets)]
            safe = [np.where(ok, tt * tt, 1.0) for tt in t]
            u2 = 0.5 * (curved[0] / safe[0] + curved[1] / safe[1])
            scale_of_rises = np.maximum(np.abs(rises[0]), np.abs(rises[1])) / H**2
            u2 = np.where(np.abs(u2) > 1e-6 * scale_of_rises, np.abs(u2), 0.0)  # round-off: no bend
            bends.append(np.where(ok, u2 * H, np.nan))
    return _scale_from_bends(bends)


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
