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
    """``|n . q|`` per pixel for the slice normal ``q = t x z = (sin theta, -cos theta, 0)``, into ``out`` if given
    (of the grid's shape, any float type: a window of a padded float32 grid).

    The grid analysis interpolates this per-pixel value (rather than taking the
    absolute value of an interpolated dot product), which keeps eta a linear filter.
    """
    return np.abs(normals[..., 0] * np.sin(theta) - normals[..., 1] * np.cos(theta), out=out)
