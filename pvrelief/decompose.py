"""Build relief datasets: height fields from arrays (and, later, base/relief decomposition)."""

from __future__ import annotations

import numbers

import numpy as np
import pyvista as pv


def _check_spacing_pair(spacing) -> tuple[float, float]:
    if isinstance(spacing, numbers.Real) and not isinstance(spacing, bool):
        pair = (float(spacing), float(spacing))
    else:
        try:
            pair = tuple(float(s) for s in spacing)
        except TypeError:
            raise TypeError(f"spacing must be a number or a pair (dx, dy), got {spacing!r}") from None
        if len(pair) != 2:
            raise ValueError(f"spacing must be a number or a pair (dx, dy), got {spacing!r}")
    if not all(np.isfinite(s) and s > 0 for s in pair):
        raise ValueError(f"spacing must be positive and finite, got {spacing!r}")
    return pair


def height_field(elevation, *, spacing=1.0) -> pv.ImageData:
    """Build a height-field relief dataset from a 2D array of elevations.

    Parameters
    ----------
    elevation : array_like
        2D array ``(rows, cols)`` of finite heights. ``elevation[row, col]`` is the
        height at ``x = col * dx``, ``y = row * dy``: row 0 lies at the smallest
        ``y``. Flip a north-up raster with ``elevation[::-1]``.
    spacing : float or tuple of float, default: 1.0
        The cell size, or ``(dx, dy)``, in the unit of the heights.

    Returns
    -------
    pyvista.ImageData
        A flat grid of dimensions ``(cols, rows, 1)`` with the point array
        ``relief_height`` (float64).

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> z = np.random.default_rng(0).normal(size=(40, 60))
    >>> grid = pvrelief.height_field(z, spacing=0.5)
    >>> grid.dimensions
    (60, 40, 1)
    """
    values = np.asarray(elevation)
    if values.ndim != 2:
        raise ValueError(f"elevation must be a 2D array, got shape {values.shape}")
    if not np.issubdtype(values.dtype, np.number):
        raise TypeError(f"elevation must be numeric, got dtype {values.dtype}")
    if min(values.shape) < 2:
        raise ValueError(f"elevation must have at least 2 rows and 2 columns, got shape {values.shape}")
    values = values.astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise ValueError("elevation contains NaN or infinite values")
    dx, dy = _check_spacing_pair(spacing)
    rows, cols = values.shape
    grid = pv.ImageData(dimensions=(cols, rows, 1), spacing=(dx, dy, 1.0))
    grid.point_data["relief_height"] = values.ravel()
    return grid
