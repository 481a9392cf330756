"""Elevation rasters held in a Zarr store (``.zarr``), opened without reading their chunks."""

from __future__ import annotations

import numpy as np

from pvrelief.raster.georeference import ATTRS_KEY, RasterInfo


def open_zarr_cells(path, *, spacing=None):
    """Open a Zarr store's elevation array: ``(zarr.Array, RasterInfo, (False, False))``.

    The store is an array, or a group holding ``elevation`` (else its first 2D
    array); its cell size comes from ``spacing`` or from the
    :class:`~pvrelief.raster.georeference.RasterInfo` in its attributes. The
    lazy reader of :mod:`pvrelief.formats`.
    """
    import zarr

    node = zarr.open(str(path), mode="r")
    attrs = dict(node.attrs)
    if isinstance(node, zarr.Group):
        names = [n for n, a in node.arrays() if a.ndim == 2]
        if not names:
            raise ValueError(f"Zarr store {str(path)!r} holds no 2D array")
        name = "elevation" if "elevation" in names else sorted(names)[0]
        node = node[name]
        attrs = {**attrs, **dict(node.attrs)}
    if node.ndim != 2:
        raise ValueError(f"Zarr array {str(path)!r} must be 2D, got shape {node.shape}")
    info = RasterInfo.from_attrs(attrs)
    if spacing is not None:
        info.spacing = tuple(np.broadcast_to(np.asarray(spacing, dtype=float), (2,)).tolist())
    elif "spacing" not in attrs.get(ATTRS_KEY, {}):  # as a GDAL raster without georeferencing
        raise ValueError(f"Zarr store {str(path)!r} has no cell size (no '{ATTRS_KEY}' spacing attribute); "
                         f"pass spacing= (the CLI's --cell-size) to take it as a plain grid")
    return node, info, (False, False)
