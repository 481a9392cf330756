"""The analysis-side vertical scale: the factor applied to the relief before it is fitted.

The features of a cubic (its curvature extrema, and so the memberships, the
feature curvature and the filter) depend on the unit of height: with gentle
slopes the extrema leave the support (docs/math.md section 7). The analysis
therefore fits ``s * relief_height`` (and measures ``eta`` on the normals of that
relief), with ``s`` chosen from the relief itself so that its typical bend at
the analysis scales is a fixed dimensionless number:

``s = TARGET_BEND / median |h(p + H e) - 2 h(p) + h(p - H e)| / (2 H)``

(the median of the values above ``1e-6`` of the largest) over a regular sample of points ``p``, two tangent directions ``e`` and the
half supports ``H`` of the scales (for a parabola ``u2 t^2`` the quantity is
``|u2| H``, the normalised coefficient ``|b2|`` of docs/math.md). It is
homogeneous of degree -1 in the heights, so multiplying ``relief_height`` by any
``k`` gives the same rescaled relief and the same features. The drawn geometry
and the shading normals are never rescaled.
"""

from __future__ import annotations

import numpy as np

#: The median bend ``|u2| H`` of the rescaled relief at the analysis scales.
TARGET_BEND = 0.3
#: Sample points per axis of a height field (at most this squared are used).
_GRID_SAMPLES = 256
#: Sample vertices of a mesh (at most).
_MESH_SAMPLES = 4096
#: Bounds of an automatic scale (a flat or broken relief gets 1).
_LIMITS = (1e-6, 1e6)


def _scale_from_bends(bends) -> float:
    bends = np.concatenate([np.asarray(b, dtype=np.float64).ravel() for b in bends]) if bends else np.empty(0)
    # flat ground (exact zeros, quantised heights, or a smooth function's round-off tails far from its
    # features) carries no scale: the median of the bends above 1e-6 of the largest keeps s homogeneous
    bends = bends[np.isfinite(bends)]
    bends = bends[bends > 1e-6 * bends.max(initial=0.0)]
    if not len(bends):
        return 1.0  # flat: nothing to scale
    median = float(np.median(bends))
    return float(np.clip(TARGET_BEND / median, *_LIMITS))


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
    lazy = [array[rows][:, cols] for _, sets in lattices for rows, cols in sets
            for array in (height, valid) if array is not None]
    if any(hasattr(v, "dask") for v in lazy):
        import dask

        lazy = dask.compute(*lazy)
    values = iter(lazy)
    bends = []
    for H, _ in lattices:
        samples = []
        for _ in range(3):
            h = np.asarray(next(values), dtype=np.float64)
            ok = np.isfinite(h) & (np.asarray(next(values)).astype(bool) if valid is not None else True)
            samples.append((np.where(ok, h, 0.0), ok))
        (h_minus, a), (h0, b), (h_plus, c) = samples
        bends.append(np.where(a & b & c, np.abs(h_plus - 2 * h0 + h_minus) / (2 * H), np.nan))
    return _scale_from_bends(bends)


def mesh_vertical_scale(points, base_normal, frame, height, valid, scales, spacing) -> float:
    """The automatic vertical scale of a relief mesh (base points, unit base normals and tangents ``e1``).

    Each sample vertex ``b`` is compared with the vertices nearest to
    ``b +- H e`` (``e`` = ``e1`` and ``n_B x e1``), whose tangential offsets must
    reach at least ``H / 2`` on both sides (a border or hole drops the sample).
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    step = max(1, len(points) // _MESH_SAMPLES)
    sample = np.arange(step // 2, len(points), step)
    sample = sample[valid[sample]]
    if not len(sample):
        return 1.0
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)  # built for a few thousand queries
    b, h0 = points[sample], height[sample]
    bends = []
    for e in (frame[sample], np.cross(base_normal[sample], frame[sample])):
        for H in _half_supports(scales, spacing):
            # a vertex within 1.5 times the nearest one's distance is as good a sample (and much quicker)
            _, plus = tree.query(b + H * e, eps=0.5)
            _, minus = tree.query(b - H * e, eps=0.5)
            t_plus = np.einsum("ij,ij->i", points[plus] - b, e)
            t_minus = np.einsum("ij,ij->i", points[minus] - b, e)
            ok = (t_plus >= H / 2) & (t_minus <= -H / 2) & valid[plus] & valid[minus]
            t_plus, t_minus = np.where(ok, t_plus, 1.0), np.where(ok, t_minus, -1.0)
            u2 = ((height[plus] - h0) / t_plus - (height[minus] - h0) / t_minus) / (t_plus - t_minus)
            bends.append(np.where(ok, np.abs(u2) * H, np.nan))
    return _scale_from_bends(bends)


def rescaled_normals(normals, base_normal, scale) -> np.ndarray:
    """Detailed normals of the relief rescaled by ``scale``: the tangential part times ``scale``, renormalised.

    For ``n ~ n_B - grad h`` this is the normal of ``scale * h``.
    """
    along = np.einsum("ij,ij->i", normals, base_normal)[:, None]
    out = along * base_normal + scale * (normals - along * base_normal)
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(length > 0, out / np.where(length > 0, length, 1.0), base_normal)
