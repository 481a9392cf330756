"""Elevation rasters opened lazily, as the format table says: any GDAL raster, a Zarr store, a LAS/LAZ point cloud.

Arrays are in file order (row 0 is the first row of the file, the north of a
north-up raster). :func:`pvrelief.tiled.relief_arrays` wants row 0 at the
smallest ``y``: flip with ``array[::-1]`` (lazy) on the way in and out.
GDAL rasters are read window by window through rasterio; their
georeferencing (:class:`RasterInfo`) travels with the cells.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pvrelief import formats
from pvrelief.raster.georeference import RasterInfo
from pvrelief.raster.reading import GdalWindows

__all__ = ["RasterInfo", "RasterSource", "open_raster", "open_raster_source"]


def open_raster(path, *, chunks=512, spacing=None, **point_cloud_options):
    """Open an elevation raster lazily: any GDAL raster, a Zarr store, or a LAS/LAZ point cloud.

    Parameters
    ----------
    path : str or os.PathLike
        A single-band raster GDAL reads (GeoTIFF, COG, ``.asc``, ``.img``,
        ``.vrt``, ...; tiled files read fastest), a Zarr store (``.zarr``): an
        array, or a group holding ``elevation`` (else its first 2D array), or a
        ``.las``/``.laz`` (gridded in memory by :mod:`pvrelief.lidar`).
    chunks : int or tuple, default: 512
        Tile size of the returned dask array.
    spacing : float or tuple, optional
        Cell size in the heights' unit, overriding the file's (needed for a
        raster without georeferencing).
    **point_cloud_options
        ``classes``, ``max_hole`` of :func:`pvrelief.lidar.read_lidar`.

    Returns
    -------
    (dask.array.Array, RasterInfo)
        The 2D raster in file order (north up, as the georeference says), and
        its cell size, missing value and georeferencing.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from pvrelief.tiled import open_raster, write_geotiff, RasterInfo
    >>> path = os.path.join(tempfile.mkdtemp(), "dem.tif")
    >>> write_geotiff(np.ones((40, 50), np.float32), path, info=RasterInfo(spacing=(2.0, 2.0)), tile=16)
    >>> dem, info = open_raster(path, chunks=32)
    >>> dem.shape, dem.chunksize, info.spacing
    ((40, 50), (32, 32), (2.0, 2.0))
    """
    source = open_raster_source(path, spacing=spacing, **point_cloud_options)
    return source.lazy(chunks), source.info


def open_raster_source(path, *, spacing=None, **point_cloud_options) -> RasterSource:
    """Open an elevation raster as :func:`open_raster` does, without reading its cells.

    They are read later, lazily (:meth:`RasterSource.lazy`: a dask array) or
    whole (:meth:`RasterSource.read`: a NumPy array, without Dask), so that a
    caller can choose by the raster's size. A LAS/LAZ is gridded here.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from pvrelief.tiled import write_geotiff, RasterInfo
    >>> from pvrelief.tiled.io import open_raster_source
    >>> path = os.path.join(tempfile.mkdtemp(), "dem.tif")
    >>> write_geotiff(np.ones((40, 50), np.float32), path, info=RasterInfo(spacing=(2.0, 2.0)), tile=16)
    >>> source = open_raster_source(path)
    >>> source.shape, source.read().dtype.name, source.lazy(32).chunksize
    ((40, 50), 'float32', (32, 32))
    """
    try:
        path = Path(os.fspath(path))
    except TypeError:
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
    if not path.exists():
        raise ValueError(f"path {str(path)!r}: no such file or store")
    opened = formats.lazy_format_of(path)
    options = point_cloud_options if opened.kind == formats.POINT_CLOUD else {}
    cells, info, flips = opened.open(path, spacing=spacing, **options)
    return RasterSource(cells, info, flips=flips)


class RasterSource:
    """The cells of a raster opened by :func:`open_raster_source`, not read yet.

    Attributes
    ----------
    shape : tuple of int
        ``(rows, cols)``.
    info : RasterInfo
    """

    def __init__(self, cells, info, *, flips=(False, False)):
        self._cells, self.info, self._flips = cells, info, tuple(flips)
        self.shape = tuple(cells.shape)

    def _north_up(self, array):
        flip_rows, flip_cols = self._flips
        if flip_rows:
            array = array[::-1]
        if flip_cols:
            array = array[:, ::-1]
        return array

    def read(self) -> np.ndarray:
        """Every cell at once, north up, in the file's type."""
        return self._north_up(np.asarray(self._cells[:, :]))

    def lazy(self, chunks=512):
        """The cells as a dask array of ``chunks`` tiles, north up, read tile by tile when computed."""
        import dask.array as da

        cells = self._cells
        if isinstance(cells, np.ndarray):
            return da.from_array(cells, chunks=chunks)
        if not isinstance(cells, GdalWindows):
            return da.from_zarr(cells, chunks=chunks)
        from dask.base import tokenize

        # the key names the file and its version, so that a rewritten file is read again
        path = Path(cells.path)
        token = tokenize(str(path.resolve()), path.stat().st_mtime_ns, chunks)
        array = da.from_array(cells, chunks=chunks, lock=False, asarray=True, meta=np.empty((0, 0), cells.dtype),
                              name=f"read-raster-{token}")
        return self._north_up(array)
