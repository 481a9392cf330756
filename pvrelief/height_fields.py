"""Height-field relief datasets: a 2D array of elevations as an ``ImageData``, with an optional smooth base.

The raster counterpart of :func:`pvrelief.decompose`: the relief is the
elevation, or the elevation minus a Gaussian base (the landform), per cell.
"""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyvista as pv

from pvrelief._validate import check_positive_float
from pvrelief.grids import Grid

__all__ = ["check_spacing_pair", "fill_nearest", "height_field", "height_grid"]


def check_spacing_pair(spacing) -> tuple[float, float]:
    """Return the cell size ``spacing`` (one number or ``(dx, dy)``) as a pair of positive floats."""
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


def height_field(
    elevation, *, spacing=1.0, base_scale=None, vertical_exaggeration=1.0, nodata=None
) -> pv.ImageData:
    """Build a height-field relief dataset from a 2D array of elevations.

    Parameters
    ----------
    elevation : array_like
        2D array ``(rows, cols)`` of heights. ``elevation[row, col]`` is the
        height at ``x = col * dx``, ``y = row * dy``: row 0 lies at the smallest
        ``y``. Flip a north-up raster with ``elevation[::-1]``. Must be finite
        unless ``nodata`` is given. The masked cells of a
        ``numpy.ma.MaskedArray`` are missing, as nodata cells are.
    spacing : float or tuple of float, default: 1.0
        The cell size, or ``(dx, dy)``, in the unit of the heights.
    base_scale : float, optional
        Separate the relief from a smooth base: the base is the elevation
        smoothed by a Gaussian of standard deviation ``base_scale`` (a length
        in the unit of ``spacing``, converted to cells per axis), computed as a
        normalised convolution so that missing cells and the grid's border do
        not pull it down. Terrain features narrower than about ``base_scale``
        go into the relief, broader ones into the base. Default: no base (the
        plane of the grid).
    vertical_exaggeration : float, default: 1.0
        Factor (> 0) applied to every height (relief and base).
    nodata : float, optional
        The value marking missing cells (NaN allowed). When given, cells equal
        to it and non-finite cells are missing: ``relief_valid`` is 0 there and
        their heights are filled with finite values (see Returns), so nothing
        downstream ever sees a NaN.

    Returns
    -------
    pyvista.ImageData
        A flat grid (``z = 0``) of dimensions ``(cols, rows, 1)`` with the point
        arrays (float64 heights)

        - ``relief_height``: without ``base_scale``, the elevation times
          ``vertical_exaggeration``; with it, the elevation minus the base,
          times ``vertical_exaggeration``. Missing cells get the elevation of
          the nearest valid cell (without a base) or 0, i.e. lie on the base
          (with one).
        - ``relief_base_height`` (only with ``base_scale``): the base elevation
          times ``vertical_exaggeration``; the detailed surface is
          ``z = relief_base_height + relief_height``.
        - ``relief_valid`` (uint8, only with ``nodata`` or a mask): 0 marks a missing cell.

    Raises
    ------
    TypeError
        If ``elevation`` is not real-valued or an option has the wrong type.
    ValueError
        If ``elevation`` is not 2D, smaller than 2 x 2, not finite (without
        ``nodata``) or entirely missing, or an option is out of range.

    Examples
    --------
    >>> import numpy as np
    >>> import pvrelief
    >>> z = np.random.default_rng(0).normal(size=(40, 60))
    >>> grid = pvrelief.height_field(z, spacing=0.5)
    >>> grid.dimensions
    (60, 40, 1)

    A DEM with a hole, split into a base and a relief:

    >>> z[10:14, 20:25] = -9999.0
    >>> grid = pvrelief.height_field(z, spacing=0.5, base_scale=3.0, nodata=-9999.0)
    >>> int(grid["relief_valid"].sum()), bool(np.isfinite(grid["relief_height"]).all())
    (2380, True)
    """
    import pyvista as pv

    return height_grid(elevation, spacing=spacing, base_scale=base_scale, vertical_exaggeration=vertical_exaggeration,
                       nodata=nodata, kind=pv.ImageData)


def height_grid(elevation, *, spacing=1.0, base_scale=None, vertical_exaggeration=1.0, nodata=None, kind=Grid):
    """:func:`height_field` as a ``kind`` of grid: a :class:`pvrelief.grids.Grid` (no VTK), or ``pyvista.ImageData``."""
    masked = np.ma.getmaskarray(elevation) if np.ma.isMaskedArray(elevation) else None
    values = np.asarray(np.ma.getdata(elevation))
    if values.ndim != 2:
        raise ValueError(f"elevation must be a 2D array, got shape {values.shape}")
    if not np.issubdtype(values.dtype, np.number) or np.issubdtype(values.dtype, np.complexfloating):
        raise TypeError(f"elevation must be real numbers, got dtype {values.dtype}")
    if min(values.shape) < 2:
        raise ValueError(f"elevation must have at least 2 rows and 2 columns, got shape {values.shape}")
    values = values.astype(np.float64)  # always a copy: the caller's array is never touched
    dx, dy = check_spacing_pair(spacing)
    exaggeration = check_positive_float(vertical_exaggeration, "vertical_exaggeration")

    missing = None if masked is None or not masked.any() else masked  # a masked array's mask: missing cells
    if nodata is None:
        if not np.all(np.isfinite(values) | (False if missing is None else missing)):
            raise ValueError("elevation contains NaN or infinite values (pass nodata= to mark missing cells)")
    else:
        if isinstance(nodata, bool) or not isinstance(nodata, numbers.Real):
            raise TypeError(f"nodata must be a real number (NaN allowed) or None, got {nodata!r}")
        missing = ~np.isfinite(values) | (values == float(nodata)) | (False if missing is None else missing)
    if missing is not None:
        if missing.all():
            raise ValueError(f"elevation has no valid cell: every value is masked, nodata ({nodata}) or not finite")
        values = fill_nearest(values, missing)

    grid = kind(dimensions=(values.shape[1], values.shape[0], 1), spacing=(dx, dy, 1.0))
    if base_scale is None:
        grid.point_data["relief_height"] = (values * exaggeration).ravel()
    else:
        sigma = check_positive_float(base_scale, "base_scale")
        base = _gaussian_base(values, missing, (sigma / dy, sigma / dx))
        height = values - base
        if missing is not None:
            height[missing] = 0.0
        grid.point_data["relief_height"] = (height * exaggeration).ravel()
        grid.point_data["relief_base_height"] = (base * exaggeration).ravel()
    if missing is not None:
        grid.point_data["relief_valid"] = (~missing).astype(np.uint8).ravel()
    return grid


def fill_nearest(values: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """``values`` with its ``missing`` cells (a boolean mask) set to the value of the nearest valid cell."""
    import scipy.ndimage as ndi

    if not missing.any():
        return values
    index = ndi.distance_transform_edt(missing, return_distances=False, return_indices=True)
    return values[tuple(index)]


def _gaussian_base(values: np.ndarray, missing, sigma_cells) -> np.ndarray:
    """Gaussian smoothing as a normalised convolution over the valid cells."""
    import scipy.ndimage as ndi

    weight = np.ones_like(values) if missing is None else (~missing).astype(np.float64)
    numerator = ndi.gaussian_filter(values * weight, sigma_cells, mode="constant")
    denominator = ndi.gaussian_filter(weight, sigma_cells, mode="constant")
    reached = denominator > 1e-8
    base = np.where(reached, numerator / np.where(reached, denominator, 1.0), 0.0)
    # Cells beyond the kernel's reach of any valid cell (huge holes) take the nearest base value.
    return fill_nearest(base, ~reached)
