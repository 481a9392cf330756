"""Elevation rasters read through GDAL (rasterio): whole (:func:`read_raster`) or by windows (:class:`GdalWindows`).

Any single-band raster GDAL opens (GeoTIFF, COG, ESRI ASCII ``.asc``, Erdas
``.img``, ``.vrt``, ...) is read north up with its georeferencing
(:class:`pvrelief.raster.georeference.Georeference`). Rotated or sheared cells
are refused (warp the raster north up first).
"""

from __future__ import annotations

import os
import warnings

import numpy as np

from pvrelief._validate import check_allocation
from pvrelief.raster.ascii_grid import check_ascii_grid
from pvrelief.raster.georeference import Georeference, RasterInfo, ground_spacing


def is_gdal_raster(path) -> bool:
    """Whether GDAL opens ``path`` as a raster (quietly: no warning, no error)."""
    import rasterio

    try:
        with warnings.catch_warnings(), rasterio.Env(CPL_LOG="/dev/null"):
            warnings.simplefilter("ignore")
            with rasterio.open(path) as source:
                return source.count > 0
    except Exception:  # GDAL's errors for a file it cannot read take many forms
        return False


def read_raster(path, *, spacing=None):
    """Read a single-band raster through GDAL: elevations north up, cell size, georeferencing.

    Parameters
    ----------
    path : str or os.PathLike
        Any raster GDAL opens.
    spacing : float or tuple of float, optional
        The cell size ``(dx, dy)`` in the heights' unit. Required for a raster
        without georeferencing; given, it replaces the one of the transform.

    Returns
    -------
    elevation : numpy.ndarray
        ``(rows, cols)`` float64, row 0 the north; NaN where the file has no
        data (its nodata value or its mask).
    spacing : tuple of float
        ``(dx, dy)`` in the heights' unit.
    georeference : Georeference

    Raises
    ------
    ValueError
        Naming the path: GDAL cannot read it, it has several bands, no
        georeferencing (and no ``spacing``), rotated or sheared cells, or a CRS
        whose unit is unknown.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np, rasterio
    >>> from affine import Affine
    >>> from pvrelief.raster import read_raster
    >>> path = os.path.join(tempfile.mkdtemp(), "dem.tif")
    >>> with rasterio.open(path, "w", driver="GTiff", width=4, height=3, count=1, dtype="float32",
    ...                    crs="EPSG:32633", transform=Affine(10, 0, 500000, 0, -10, 4000030), nodata=-9999) as f:
    ...     f.write(np.arange(12, dtype="float32").reshape(3, 4), 1)
    >>> elevation, spacing, geo = read_raster(path)
    >>> elevation.shape, spacing, geo.transform[2], geo.nodata
    ((3, 4), (10.0, 10.0), 500000.0, -9999.0)
    """
    with open_gdal(path) as source:
        spacing, georeference, flip_rows, flip_cols = describe(source, str(path), spacing)
        # the band, its float64 copy and its mask, before GDAL allocates them (a header may claim any size)
        check_allocation(source.width * source.height * (np.dtype(source.dtypes[0]).itemsize + 9),
                         f"raster {str(path)!r}: reading its {source.width:,} x {source.height:,} cells whole "
                         f"(pvrelief render-raster and pvrelief.tiled work tile by tile)")
        values = read_band(source, str(path))
        values = values.astype(np.float64)
        values[read_band(source, str(path), masks=True) == 0] = np.nan
    if flip_rows:
        values = values[::-1]
    if flip_cols:
        values = values[:, ::-1]
    return np.ascontiguousarray(values), spacing, georeference


def read_raster_grid(path, *, spacing=None):
    """:func:`read_raster` as :mod:`pvrelief.formats` asks of a raster reader: ``(elevation, spacing, nodata,
    Georeference)``."""
    elevation, spacing, georeference = read_raster(path, spacing=spacing)
    return elevation, spacing, georeference.nodata, georeference


def read_band(source, name, *, masks=False, **options) -> np.ndarray:
    """Band 1 (or its mask) of an open rasterio dataset; GDAL's failure as a ``ValueError`` that says what failed.

    rasterio's own message on a failed read ("Read failed. See previous
    exception for details.") leaves the reason in the exception chained to it.
    """
    from rasterio.errors import RasterioError

    try:
        return source.read_masks(1, **options) if masks else source.read(1, **options)
    except RasterioError as error:
        raise ValueError(f"could not read raster {name!r}: {gdal_reason(error)}") from None


def gdal_reason(error) -> str:
    """The message of GDAL's error behind a rasterio exception, on one line (rasterio's own when none)."""
    reason = error.__cause__ or error.__context__ or error
    return " ".join(str(reason).split())


class open_gdal:
    """``with open_gdal(path) as source``: a rasterio dataset, GDAL's complaints turned into one ``ValueError``."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        import rasterio
        from rasterio.errors import NotGeoreferencedWarning

        self._warnings = warnings.catch_warnings()
        self._warnings.__enter__()
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        self._env = rasterio.Env(CPL_LOG="/dev/null")
        self._env.__enter__()
        try:
            self.source = rasterio.open(self.path)
        except rasterio.errors.RasterioError as error:
            self.__exit__(None, None, None)
            raise ValueError(f"could not read raster {str(self.path)!r}: {gdal_reason(error)}") from None
        return self.source

    def __exit__(self, *exc):
        if getattr(self, "source", None) is not None:
            self.source.close()
        self._env.__exit__(*exc)
        self._warnings.__exit__(*exc)


def describe(source, name, spacing=None):
    """Check an open rasterio dataset as an elevation raster: ``(spacing, Georeference, flip_rows, flip_cols)``.

    The flips turn the file's rows and columns north up and west to east; the
    georeference is that of the flipped raster. Raises the ``ValueError`` of
    :func:`read_raster`.
    """
    if source.count != 1:
        raise ValueError(f"raster {name!r} has {source.count} bands (a picture?); an elevation raster has one band")
    if np.issubdtype(np.dtype(source.dtypes[0]), np.complexfloating):
        raise ValueError(f"raster {name!r} holds complex numbers ({source.dtypes[0]}); an elevation raster holds "
                         "real ones")
    if source.driver == "AAIGrid":
        check_ascii_grid(source.files[0] if source.files else name, name)
    transform, crs, gcps = source.transform, source.crs, source.gcps[0]
    georeferenced = crs is not None or not transform.is_identity
    if not georeferenced and gcps:
        raise ValueError(f"raster {name!r} is placed by ground control points only; warp it to a north-up "
                         "grid first (gdalwarp)")
    if not georeferenced and spacing is None:
        raise ValueError(f"raster {name!r} has no georeferencing (no CRS, no geotransform); pass spacing= "
                         "(the CLI's --cell-size) to take it as a plain grid")
    if not transform.is_rectilinear:
        raise ValueError(f"raster {name!r} has rotated or sheared cells (geotransform {tuple(transform)[:6]}); "
                         "warp it north up first (gdalwarp)")
    rows, cols = source.height, source.width
    if georeferenced:
        a, _, c, _, e, f = tuple(transform)[:6]
    else:  # pixel coordinates, row 0 at the top: north up, with the given cells
        a, e = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (2,)) * (1, -1)
        c, f = 0.0, -e * rows
    flip_cols, flip_rows = a < 0, e > 0
    if flip_cols:  # east to west
        c, a = c + a * cols, -a
    if flip_rows:  # south up
        f, e = f + e * rows, -e
    unit = source.units[0] or None
    if spacing is None:
        spacing = ground_spacing(name, a, -e, crs, f + 0.5 * e * rows, unit)
    crs_wkt = None if crs is None else crs.to_wkt()
    geo = Georeference(crs_wkt, tuple(float(v) for v in (a, 0.0, c, 0.0, e, f)), source.nodata, unit)
    return spacing, geo, bool(flip_rows), bool(flip_cols)



class GdalWindows:
    """Array-like view of a raster's first band that reads only the requested window (through rasterio).

    It holds a path, not an open file, so that dask can send it to workers (and
    writers can tell that it reads ``path``); each read opens the file.
    """

    def __init__(self, path, shape, dtype):
        self.path, self.shape, self.dtype, self.ndim = os.fspath(path), tuple(shape), np.dtype(dtype), len(shape)

    def __getitem__(self, index):
        from rasterio.windows import Window

        index = index if isinstance(index, tuple) else (index,)
        index = index + (slice(None),) * (2 - len(index))
        # the cells asked for along each axis (dask asks for blocks, at times for single cells)
        wanted = [np.arange(n)[k] for k, n in zip(index, self.shape)]
        spans = [(int(w.min()), int(w.max()) + 1) if w.size else (0, 0) for w in map(np.atleast_1d, wanted)]
        with open_gdal(self.path) as source:
            window = read_band(source, self.path, window=Window(spans[1][0], spans[0][0],
                                                                spans[1][1] - spans[1][0], spans[0][1] - spans[0][0]))
        if all(isinstance(k, slice) and k.step in (None, 1) for k in index):
            return window
        rows, cols = (np.atleast_1d(w) - lo for w, (lo, _) in zip(wanted, spans))
        picked = window[np.ix_(rows, cols)]
        return picked[tuple(0 if np.ndim(w) == 0 else slice(None) for w in wanted)]


def open_gdal_cells(path, *, spacing=None):
    """Open a GDAL raster without reading its cells: ``(GdalWindows, RasterInfo, (flip_rows, flip_cols))``.

    The lazy reader of :mod:`pvrelief.formats`; the flips turn the file's
    cells north up (see :func:`describe`).
    """
    with open_gdal(path) as source:
        spacing, geo, flip_rows, flip_cols = describe(source, str(path), spacing)
        windows = GdalWindows(path, (source.height, source.width), source.dtypes[0])
    spacing = tuple(float(v) for v in np.broadcast_to(np.asarray(spacing, dtype=np.float64), (2,)))
    return windows, RasterInfo(spacing, geo.nodata, geo), (flip_rows, flip_cols)

