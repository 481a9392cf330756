"""Sample offsets and bilinear weights of the grid analysis, shared by both backends.

On a regular grid, sample ``k`` of direction ``theta`` lies at the same offset
``k dt (cos theta / dx, sin theta / dy)`` (in cells) from every pixel, so its four
bilinear taps and weights depend on ``k`` alone: the analysis is a set of linear
filters over the grid.
"""

from __future__ import annotations

import numpy as np

# Bilinear weights below this are dropped, so that samples on grid nodes use one tap.
_NEGLIGIBLE = 1e-9
# Cells per block of rows of abs_normal_dot's ``out``.
_BLOCK_CELLS = 1 << 16


def sample_taps(theta: float, kmax: int, dt: float, dx: float, dy: float):
    """Taps of samples ``k = -kmax..kmax``: integer offsets ``(2K+1, 4, 2)`` (col, row), weights ``(2K+1, 4)``.

    A dropped tap has weight 0 and offset (0, 0), so it never leaves the grid.
    """
    k = np.arange(-kmax, kmax + 1, dtype=np.float64)
    cx = k * dt * np.cos(theta) / dx
    cy = k * dt * np.sin(theta) / dy
    # snap round-off (cos(pi/2) is 6e-17, not 0) so that samples on nodes stay on nodes
    cx = np.where(np.abs(cx - np.round(cx)) < 1e-9, np.round(cx), cx)
    cy = np.where(np.abs(cy - np.round(cy)) < 1e-9, np.round(cy), cy)
    i0, j0 = np.floor(cx), np.floor(cy)
    fx, fy = cx - i0, cy - j0
    offsets = np.stack(
        [np.stack([i0, j0], -1), np.stack([i0 + 1, j0], -1), np.stack([i0, j0 + 1], -1),
         np.stack([i0 + 1, j0 + 1], -1)],
        axis=1,
    ).astype(np.int64)
    weights = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=1)
    dropped = weights < _NEGLIGIBLE
    weights[dropped] = 0.0
    offsets[dropped] = 0
    return offsets, weights


def support_margin(directions: int, kmax: int, dt: float, dx: float, dy: float) -> tuple[int, int]:
    """Largest tap offset (cols, rows) over all directions: pixels this far from the edge see whole slices."""
    reach_x = reach_y = 0
    for i in range(directions):
        offsets, _ = sample_taps(np.pi * i / directions, kmax, dt, dx, dy)
        reach_x = max(reach_x, int(np.abs(offsets[..., 0]).max()))
        reach_y = max(reach_y, int(np.abs(offsets[..., 1]).max()))
    return reach_x, reach_y


def abs_normal_dot(normals: np.ndarray, theta: float, out: np.ndarray | None = None) -> np.ndarray:
    """``|n . q|`` per pixel for the slice normal ``q = t x z = (sin theta, -cos theta, 0)``.

    The grid analysis interpolates this per-pixel value (rather than taking the
    absolute value of an interpolated dot product), which keeps eta a linear filter.
    ``out`` (of the grid's shape, any float type) is written a block of rows at a
    time, without temporaries the size of the grid (fresh memory, slow to fault in).
    """
    sin, cos = np.sin(theta), np.cos(theta)
    if out is None:
        return np.abs(normals[..., 0] * sin - normals[..., 1] * cos)
    rows = max(1, _BLOCK_CELLS // max(1, out[0].size))
    for first in range(0, len(out), rows):
        block = normals[first : first + rows]
        np.abs(block[..., 0] * sin - block[..., 1] * cos, out=out[first : first + rows])
    return out
