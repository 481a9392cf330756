"""Georeferenced GeoTIFFs and Cloud-Optimised GeoTIFFs written through GDAL (rasterio), never left half written.

:func:`write_products` writes the analysis products (``relief_visibility``,
``relief_curvature``, the memberships, ...) as one float32 GeoTIFF, one band
per product named by its band description, NaN (declared as nodata) where the
raster had no data; :func:`write_cog` a picture as an RGBA COG;
:func:`write_geotiff_rows` streams any north-up raster given as row bands.
"""

from __future__ import annotations

import ctypes
import logging
import os
import shutil
from contextlib import contextmanager

import numpy as np

from pvrelief import arrays as _arrays
from pvrelief.raster.georeference import Georeference
from pvrelief.safeio import atomic_output, discard, partial_path

#: Products written by default: ``(array, component labels or None)`` (:data:`pvrelief.arrays.PRODUCTS`).
DEFAULT_PRODUCTS = tuple((a.name, a.labels) for a in _arrays.PRODUCTS)


def north_up(values, grid):
    """``(rows, cols, ...)`` north up from a height field's point array (row 0 at the smallest y)."""
    nx, ny, _ = grid.dimensions
    return values.reshape((ny, nx) + values.shape[1:])[::-1]


def missing_cells(grid) -> np.ndarray:
    """North-up mask of the cells without data."""
    if "relief_valid" not in grid.point_data:
        return np.zeros(grid.dimensions[1::-1], dtype=bool)
    return north_up(np.asarray(grid.point_data["relief_valid"]) == 0, grid)


def check_height_field(dataset, name="dataset"):
    """Raise ``TypeError`` unless ``dataset`` is a height field (a 2D ``pyvista.ImageData``)."""
    import pyvista as pv

    if not isinstance(dataset, pv.ImageData) or dataset.dimensions[2] != 1:
        raise TypeError(f"{name} must be a height field (a 2D pyvista.ImageData from pvrelief.read or "
                        f"pvrelief.height_field), got {type(dataset).__name__}")


def product_bands(dataset, arrays=None):
    """``(name, north-up float32 band)`` of each product of a combined height field, NaN where data is missing.

    ``arrays`` names point arrays (default: :data:`DEFAULT_PRODUCTS` that the
    dataset has); a multi-component array gives one band per component,
    named by :func:`pvrelief.arrays.component_names` (``relief_membership_convexity``).
    """
    check_height_field(dataset)
    if arrays is None:
        arrays = [name for name, _ in DEFAULT_PRODUCTS if name in dataset.point_data]
        if not arrays:
            raise ValueError("dataset has no relief products: pass the result of pvrelief.combine()")
    elif isinstance(arrays, str):
        arrays = [arrays]
    for name in arrays:
        if name not in dataset.point_data:
            raise ValueError(f"arrays: dataset has no point array {name!r}")
    values = {name: north_up(np.asarray(dataset.point_data[name], dtype=np.float32), dataset) for name in arrays}
    return bands_of(values, missing_cells(dataset))


def bands_of(products, missing) -> list:
    """``(name, band)`` of each array of ``products`` (``(rows, cols)`` or ``(rows, cols, c)``), NaN on ``missing``.

    A multi-component array gives one band per component. NumPy or dask
    arrays alike (the tiles' products): nothing is computed here.
    """
    bands = []
    for name, values in products.items():
        if values.ndim == 2:
            bands.append((name, np.where(missing, np.float32(np.nan), values)))
            continue
        for k, band in enumerate(_arrays.component_names(name, values.shape[2])):
            bands.append((band, np.where(missing, np.float32(np.nan), values[..., k])))
    return bands


def write_products(dataset, path, *, arrays=None):
    """Write the analysis products of a combined height field to one float32 GeoTIFF.

    Parameters
    ----------
    dataset : pyvista.ImageData
        A height field after :func:`pvrelief.combine` (from :func:`pvrelief.read`
        to keep the input's georeferencing).
    path : str or os.PathLike
        The ``.tif`` to write.
    arrays : sequence of str, optional
        The point arrays to write; default: those of :data:`DEFAULT_PRODUCTS`
        the dataset has.

    Notes
    -----
    One band per product (per component for memberships), named by its band
    description (``relief_visibility``, ``relief_membership_convexity``, ...),
    north up, tiled, deflate-compressed, with the input's CRS and transform;
    NaN, declared as the nodata value, where the input had no data.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np, rasterio, pvrelief
    >>> from pvrelief.raster import write_products
    >>> z = np.add.outer(np.sin(np.arange(40) / 3), np.cos(np.arange(50) / 4))
    >>> relief = pvrelief.combine(pvrelief.analyze(pvrelief.height_field(z), scales=(5, 9), directions=4))
    >>> path = os.path.join(tempfile.mkdtemp(), "products.tif")
    >>> write_products(relief, path, arrays=["relief_visibility", "relief_membership"])
    >>> with rasterio.open(path) as f:
    ...     f.count, f.descriptions[:2], f.dtypes[0]
    (4, ('relief_visibility', 'relief_membership_convexity'), 'float32')
    """
    bands = product_bands(dataset, arrays)
    stack = np.stack([values for _, values in bands], axis=-1)
    write_geotiff_rows(path, [(0, stack)], shape=stack.shape, dtype="float32", georeference=Georeference.of(dataset),
                       nodata=float("nan"), descriptions=[name for name, _ in bands])


def rgba(rgb, missing):
    """RGBA ``uint8`` from an RGB picture in ``[0, 1]`` (float) or ``uint8``: alpha 0 on ``missing``.

    NumPy or dask arrays alike (a dask picture stays lazy).
    """
    if not hasattr(rgb, "dtype"):
        rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8:
        rgb = np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)
    return np.concatenate([np.where(missing[..., None], np.uint8(0), rgb),
                           np.where(missing, np.uint8(0), np.uint8(255))[..., None]], axis=2)


COG_OPTIONS = {"compress": "deflate", "overview_resampling": "average", "blocksize": 512, "BIGTIFF": "IF_SAFER"}
#: Uncompressed size (bytes) up to which a COG is staged in memory rather than in a deflated file beside it.
STAGED_IN_MEMORY = 256 * 2**20


def write_geotiff_rows(path, row_bands, *, shape, dtype, georeference, nodata=None, descriptions=None, cog=False,
                       tile=256):
    """Write a north-up raster ``(rows, cols, bands)`` given as row bands, never held whole, to a tiled GeoTIFF.

    ``row_bands`` yields ``(first_row, values (n, cols, bands))`` in any order.
    Three or four ``uint8`` bands are RGB(A) (the fourth is alpha). With
    ``cog``, GDAL's COG driver then lays the file out as a Cloud-Optimised
    GeoTIFF (512-pixel tiles, internal overviews) from a staging file next to
    ``path``, removed afterwards. The file appears only once complete and read
    back whole (:func:`pvrelief.safeio.atomic_output`); a failure (a full disk)
    raises one ``OSError`` naming ``path`` and leaves an earlier file there as it was.
    """
    import rasterio
    import rasterio.shutil
    from affine import Affine
    from rasterio.crs import CRS
    from rasterio.enums import ColorInterp
    from rasterio.io import MemoryFile
    from rasterio.windows import Window

    rows, cols, count = shape
    picture = np.dtype(dtype) == np.uint8 and count in (3, 4)
    profile = {
        "driver": "GTiff", "width": cols, "height": rows, "count": count, "dtype": dtype, "nodata": nodata,
        "crs": None if georeference.crs is None else CRS.from_wkt(georeference.crs),
        "transform": Affine(*georeference.transform), "tiled": True, "blockxsize": tile, "blockysize": tile,
        "compress": "deflate", "BIGTIFF": "IF_SAFER",
    }  # fmt: skip
    if picture:
        profile.update(photometric="RGB", alpha="YES" if count == 4 else "NO")
    elif np.dtype(dtype).kind == "f":
        profile["predictor"] = 3
    # A COG is copied from a staging file. A small one is staged in memory, uncompressed: no deflate to undo.
    in_memory = cog and rows * cols * count * np.dtype(dtype).itemsize <= STAGED_IN_MEMORY
    if in_memory:
        del profile["compress"]
        profile.pop("predictor", None)
    # written under a hidden name, renamed when complete: an interrupted write leaves no file that looks whole
    target = partial_path(path)
    _quiet_libtiff()
    try:
        with rasterio.Env(CPL_LOG="/dev/null"), _gdal_quiet(), MemoryFile() as memory:
            if in_memory:
                target = memory.name
            with _write_failures(path):
                with rasterio.open(target, "w", **profile) as out:
                    if picture:
                        out.colorinterp = (ColorInterp.red, ColorInterp.green, ColorInterp.blue,
                                           ColorInterp.alpha)[:count]
                    for k, name in enumerate(descriptions or (), start=1):
                        out.set_band_description(k, name)
                    for first, values in row_bands:
                        values = np.asarray(values, dtype=dtype)
                        window = Window(0, first, cols, values.shape[0])
                        out.write(np.moveaxis(values.reshape(values.shape[:2] + (count,)), 2, 0), window=window)
            # the failure is told while the partial files still take their space (a full disk is seen as one)
            with atomic_output(path) as partial, _write_failures(path):
                if cog:
                    rasterio.shutil.copy(target, partial, driver="COG", **COG_OPTIONS)
                else:
                    os.replace(target, partial)
                _check_written(partial, path, shape, dtype)
    finally:
        if not in_memory:
            discard(target)


# Rows read at once (bytes) when a written GeoTIFF is read back.
_READ_BACK = 32 * 2**20


def _check_written(partial, path, shape, dtype) -> None:
    """Read the written GeoTIFF ``partial`` back, every level: a write that failed unnoticed raises ``OSError``.

    GDAL may report a write error late or not at all (a full disk leaves a
    truncated file behind a successful call): only a file read back whole is complete.
    """
    import rasterio
    from rasterio.windows import Window

    rows, cols, count = shape
    with rasterio.open(partial) as written:
        if (written.height, written.width, written.count) != (rows, cols, count) or \
                written.dtypes[0] != np.dtype(dtype).name:
            raise OSError(f"cannot write {str(path)!r}: the file written does not read back as written")
        levels = len(written.overviews(1))
    for level in range(-1, levels):
        with rasterio.open(partial, **({} if level < 0 else {"overview_level": level})) as written:
            block = written.block_shapes[0][0]
            step = max(block, _READ_BACK // max(1, written.width * count * np.dtype(dtype).itemsize) // block * block)
            for first in range(0, written.height, step):
                written.read(window=Window(0, first, written.width, min(step, written.height - first)))


# Free space (bytes) under which a failed write is put down to a full disk.
_NEARLY_FULL = 2**20


@contextmanager
def _write_failures(path):
    """GDAL's failures while writing ``path`` (and its partial files): one ``OSError`` naming ``path``."""
    from rasterio._err import CPLE_BaseError
    from rasterio.errors import RasterioError

    try:
        yield
    except (RasterioError, CPLE_BaseError, OSError) as error:
        text = " ".join(str(error).split()) or type(error).__name__
        if text.startswith(f"cannot write {str(path)!r}"):
            raise
        try:
            free = shutil.disk_usage(os.path.dirname(os.path.abspath(path))).free
        except OSError:
            free = None
        full = getattr(error, "errno", None) == 28 or "no space" in text.lower() or "disk space" in text.lower()
        if full or (free is not None and free < _NEARLY_FULL):
            text = "no space left on device"
        raise OSError(f"cannot write {str(path)!r}: {text}") from None


@contextmanager
def _gdal_quiet():
    """GDAL's warnings while writing (rasterio logs them, e.g. after a failed write) kept off stderr."""
    logger = logging.getLogger("rasterio._env")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


_libtiff_quiet = False


def _quiet_libtiff() -> None:
    """Silence libtiff's own messages (Linux): its default handlers print lines such as
    ``_tiffWriteProc: No space left on device.`` to stderr, past the one-line errors.

    GDAL hears of the failures through its per-file handlers, unchanged.
    """
    global _libtiff_quiet
    if _libtiff_quiet:
        return
    _libtiff_quiet = True
    try:
        with open("/proc/self/maps") as maps:
            libraries = {line.split()[-1] for line in maps if "libtiff" in line.rsplit("/", 1)[-1]}
        for library in libraries:
            tiff = ctypes.CDLL(library)
            tiff.TIFFSetErrorHandler(None)
            tiff.TIFFSetWarningHandler(None)
    except (OSError, AttributeError, IndexError):  # not Linux, or another libtiff: its messages stay
        pass


def write_cog(picture, path, *, georeference) -> None:
    """Write a north-up RGBA ``uint8`` picture ``(rows, cols, 4)`` as a Cloud-Optimised GeoTIFF."""
    picture = np.asarray(picture)
    if picture.ndim != 3 or picture.shape[2] != 4 or picture.dtype != np.uint8:
        raise ValueError(f"picture must be RGBA uint8 (rows, cols, 4), got {picture.dtype} {picture.shape}")
    write_geotiff_rows(path, [(0, picture)], shape=picture.shape, dtype="uint8", georeference=georeference, cog=True)
