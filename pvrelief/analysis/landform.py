"""The landform of a height field: its heights smoothed over the relief scale, taken out before the fits.

A height field's heights are the relief over a flat base; a DEM's also carry
the hills and valleys, whose bends colour whole slopes at the fits' scales.
As :func:`pvrelief.decompose` splits a scan into a smooth base and the relief
on it, the landform here is the heights filtered by a Gaussian whose transfer
is one half where decompose's is (a wave of wavelength ``2 pi scale``); the
fits see the heights less the landform (docs/math.md 6.6).

The filter is a normalised convolution (cells without data weigh nothing,
and the grid's outside is no data), so a tile extended by :func:`reach` cells
gets the landform of the whole raster on its core.
"""

from __future__ import annotations

import numpy as np

from pvrelief._sparse import pool

#: The Gaussian's sigma, in relief scales: exp(-(sigma k)^2 / 2) = 1/2 at k = 1 / scale, where
#: decompose's filter 1 / (1 + (scale k)^4) is one half.
SIGMA_PER_SCALE = float(np.sqrt(2.0 * np.log(2.0)))
#: The kernel's reach, in sigmas (the weight left beyond it is 3e-4 of the peak's).
_TRUNCATE = 4.0
# A residual this small against the largest height is float64 round-off.
_ROUND_OFF = 1e-12
# Cells per block of the plane solve.
_BLOCK_CELLS = 1 << 15


def reach(scale: float, dx: float, dy: float) -> tuple[int, int]:
    """How far, in cells ``(rows, cols)``, the landform at ``scale`` reads around a cell: a tile extends so far."""
    sigma = SIGMA_PER_SCALE * scale
    return int(np.ceil(_TRUNCATE * sigma / dy)), int(np.ceil(_TRUNCATE * sigma / dx))


def fitted_heights(height, valid, dx, dy, *, landform_scale: float) -> np.ndarray:
    """The heights the fits see: ``height`` less its landform at ``landform_scale`` (0: as they are)."""
    if landform_scale > 0:
        relief = height - landform(height, valid, dx, dy, landform_scale)
        # what is left of a flat or a planar raster is the transforms' round-off, no relief (whose bends, ranked
        # among themselves, would be magnified into features)
        magnitude = float(np.max(np.abs(np.where(valid, height, 0.0)), initial=0.0))
        relief[np.abs(relief) <= _ROUND_OFF * magnitude] = 0.0
        return relief
    return height


def landform(height: np.ndarray, valid: np.ndarray, dx: float, dy: float, scale: float) -> np.ndarray:
    """The landform ``(ny, nx)`` of ``height`` at the relief ``scale`` (a length; see the module).

    At each cell, the value at that cell of the plane fitted to the heights
    around it with the Gaussian's weights (a first-order normalised
    convolution): inside the data it is the Gaussian mean of the heights; at a
    border or a hole it follows the slope instead of bending towards the
    side that has data, so the relief has no rim there. ``valid`` marks the
    cells with data; where the cells in reach hold too little to fit a plane,
    the weighted mean; where they hold none, the heights.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.analysis.landform import landform
    >>> x = np.arange(400.0)
    >>> hills = np.tile(np.sin(2 * np.pi * x / 400), (8, 1))  # 400 cells long: landform at scale 10
    >>> ripples = np.tile(0.1 * np.sin(2 * np.pi * x / 8), (8, 1))  # 8 cells: relief
    >>> base = landform(hills + ripples, np.ones(hills.shape, bool), 1.0, 1.0, 10.0)
    >>> bool(np.abs(base - hills).max() < 0.03)
    True
    """
    if not height.size:  # (Dask's trial call)
        return np.empty(height.shape)
    # NumPy's FFT, not SciPy's: importing scipy.fft (it loads scipy.special) takes longer than these transforms
    # No offset beyond the grid's size is ever read: a landform far wider than the grid is its weighted plane.
    ry, rx = (min(r, max(n - 1, 0)) for r, n in zip(reach(scale, dx, dy), height.shape))
    sigma = SIGMA_PER_SCALE * scale
    # offsets q - p of the kernel's cells, in units of sigma (well scaled moments); the kernel is separable:
    # k(q - p) (q - p)^a = gx(ox) ox^ax gy(oy) oy^ay
    oy = np.arange(-ry, ry + 1) * dy / sigma
    ox = np.arange(-rx, rx + 1) * dx / sigma
    gy, gx = np.exp(-0.5 * oy**2), np.exp(-0.5 * ox**2)
    z = np.where(valid, height, 0.0).astype(np.float64)
    # correlation with k(q - p) (q - p)^a: convolution with the flipped kernel, i.e. the odd moments' sign turned
    shape = [n + 2 * r for n, r in zip(height.shape, (ry, rx))]
    size = [_fast_length(n) for n in shape]
    ny, nx = height.shape

    def spectrum(ay, ax):  # of the flipped kernel: the outer product of its factors' (no 2D transform)
        return np.outer(np.fft.fft((gy * oy**ay)[::-1], size[0]), np.fft.rfft((gx * ox**ax)[::-1], size[1]))

    def correlate(data_spectrum, ay, ax):
        full = np.fft.irfft2(data_spectrum * spectrum(ay, ax), size)
        return full[ry : ry + ny, rx : rx + nx]

    complete = bool(np.all(valid))
    if complete:  # the weights' moments are products of their rows' and columns' (the outside has none)
        def along(g, o, n, r, a):
            return np.convolve(np.ones(n), (g * o**a)[::-1])[r : r + n]

        wy = [along(gy, oy, ny, ry, a) for a in range(3)]
        wx = [along(gx, ox, nx, rx, a) for a in range(3)]
    # the transforms side by side on the cores (NumPy's FFT releases the GIL): the same values, sooner
    heights = pool().submit(np.fft.rfft2, z, size)

    def correlations(data_spectrum, moments):
        return list(pool().map(lambda a: correlate(data_spectrum, *a), moments))

    if not complete:
        moments = correlations(np.fft.rfft2(valid.astype(np.float64), size),
                               ((0, 0), (0, 1), (1, 0), (0, 2), (1, 1), (2, 0)))
    z0, zx, zy = correlations(heights.result(), ((0, 0), (0, 1), (1, 0)))
    del heights
    floor = 1e-6 * (gy.sum() * gx.sum())
    out = np.empty((ny, nx))
    # A few rows at a time: the dozen temporaries of the solve stay in the cache, never whole (ny, nx) arrays.
    step = max(1, _BLOCK_CELLS // nx)
    for first in range(0, ny, step):
        rows = slice(first, first + step)
        if complete:
            m00, m10, m01 = np.outer(wy[0][rows], wx[0]), np.outer(wy[0][rows], wx[1]), np.outer(wy[1][rows], wx[0])
            m20, m11, m02 = np.outer(wy[0][rows], wx[2]), np.outer(wy[1][rows], wx[1]), np.outer(wy[2][rows], wx[0])
        else:
            m00, m10, m01, m20, m11, m02 = (m[rows] for m in moments)
        z0r, zxr, zyr = z0[rows], zx[rows], zy[rows]
        # the plane's value at p: Cramer's rule on the 3 x 3 weighted normal equations
        det = m00 * (m20 * m02 - m11 * m11) - m10 * (m10 * m02 - m11 * m01) + m01 * (m10 * m11 - m20 * m01)
        numerator = z0r * (m20 * m02 - m11 * m11) - m10 * (zxr * m02 - m11 * zyr) + m01 * (zxr * m11 - m20 * zyr)
        held = m00 > floor
        mean = np.where(held, z0r / np.where(held, m00, 1.0), height[rows])
        # a plane needs spread in both directions: the determinant against its value on a full disc of the same
        # weight
        planar = held & (det > 1e-3 * m00 * np.maximum(m20 * m02, 1e-300))
        out[rows] = np.where(planar, numerator / np.where(planar, det, 1.0), mean)
    return out


def _fast_length(n: int) -> int:
    """The least length ``>= n`` whose only prime factors are 2, 3 and 5 (``scipy.fft.next_fast_len(n, real=True)``)."""
    if n <= 1:  # (no loop on 0)
        return max(n, 1)
    while True:
        m = n
        for p in (2, 3, 5):
            while m % p == 0:
                m //= p
        if m == 1:
            return n
        n += 1
