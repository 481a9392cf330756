"""Rasters as GIS people have them, through GDAL (rasterio): georeferenced reading and writing.

Reading (:func:`read_raster`, behind :func:`pvrelief.read`) takes any single-band
raster GDAL opens (GeoTIFF, COG, ESRI ASCII ``.asc``, Erdas ``.img``, ``.vrt``,
...) and keeps where it lies: the CRS, the affine transform, the nodata value
and the heights' unit travel with the height field as field arrays
(:data:`GEOREFERENCE_ARRAYS`), and every writer here puts them back.

Writing gives files QGIS opens as they are:

- :func:`write_products`: the analysis products (``relief_visibility``,
  ``relief_curvature``, the memberships, ...) as one float32 GeoTIFF, one band
  per product named by its band description, NaN (declared as nodata) where
  the raster had no data;
- :func:`write_picture`: a shaded picture of the height field, one pixel per
  cell, as a Cloud-Optimised GeoTIFF (RGBA, alpha 0 where there is no data,
  internal overviews) over the input's CRS and transform.

Cell sizes and heights must share a unit for the analysis: a projected CRS's
unit is converted to the heights' unit (the band's unit, metres when the file
names none); a geographic CRS's degrees become metres at the raster's mean
latitude. Rotated or sheared cells are refused (warp the raster north up first).
"""

from __future__ import annotations

import ctypes
import logging
import os
import re
import shutil
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvrelief import arrays as _arrays
from pvrelief import params
from pvrelief._validate import check_allocation

#: The field arrays that carry a height field's georeferencing (absent ones are unknown).
GEOREFERENCE_ARRAYS = ("relief_crs", "relief_transform", "relief_nodata", "relief_height_unit")

#: Products written by default: ``(array, component labels or None)`` (:data:`pvrelief.arrays.PRODUCTS`).
DEFAULT_PRODUCTS = tuple((a.name, a.labels) for a in _arrays.PRODUCTS)

# Metres per unit of the heights, for the names GDAL files give a band's unit.
_HEIGHT_UNITS = {
    "m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
    "cm": 0.01, "centimetre": 0.01, "centimeter": 0.01, "mm": 0.001,
    "ft": 0.3048, "foot": 0.3048, "feet": 0.3048, "international foot": 0.3048,
    "us-ft": 1200 / 3937, "us survey foot": 1200 / 3937, "ftus": 1200 / 3937,
}  # fmt: skip


@dataclass(frozen=True)
class Georeference:
    """Where a north-up raster lies.

    Attributes
    ----------
    crs : str or None
        The CRS as WKT, ``None`` when the file names none.
    transform : tuple of float
        GDAL's affine transform ``(a, b, c, d, e, f)`` in rasterio's order: the
        cell ``(col, row)`` corner lies at ``x = a col + b row + c``,
        ``y = d col + e row + f``; ``b = d = 0`` and ``e < 0`` (north up).
    nodata : float or None
        The file's missing value (written back to products of the same type).
    height_unit : str or None
        The heights' unit as the file names it (``"m"``, ``"ft"``, ...).
    """

    crs: str | None
    transform: tuple
    nodata: float | None = None
    height_unit: str | None = None

    def attach(self, dataset) -> None:
        """Store this georeferencing in ``dataset.field_data`` (it survives ``.vti`` files)."""
        field = dataset.field_data
        for name in GEOREFERENCE_ARRAYS:
            if name in field:
                field.remove(name)
        if self.crs is not None:
            field["relief_crs"] = np.frombuffer(self.crs.encode("utf-8"), dtype=np.uint8)
        field["relief_transform"] = np.asarray(self.transform, dtype=np.float64)
        if self.nodata is not None:
            field["relief_nodata"] = np.asarray([self.nodata], dtype=np.float64)
        if self.height_unit is not None:
            field["relief_height_unit"] = np.frombuffer(self.height_unit.encode("utf-8"), dtype=np.uint8)

    @classmethod
    def of(cls, dataset) -> Georeference:
        """The georeferencing of a height field: the stored one, else its grid (no CRS, y up from 0)."""
        field = dataset.field_data

        def text(name):
            return bytes(np.asarray(field[name], dtype=np.uint8)).decode("utf-8") if name in field else None

        if "relief_transform" in field:
            transform = tuple(float(v) for v in np.asarray(field["relief_transform"]).ravel())
        else:
            dx, dy, _ = dataset.spacing
            transform = cls.grid(dx, dy, dataset.dimensions[1]).transform
        nodata = float(np.asarray(field["relief_nodata"]).ravel()[0]) if "relief_nodata" in field else None
        return cls(text("relief_crs"), transform, nodata, text("relief_height_unit"))

    @classmethod
    def grid(cls, dx, dy, rows, nodata=None) -> Georeference:
        """A plain grid's: no CRS, north up, the centre of the south-west cell at the origin (as the height field)."""
        return cls(None, (float(dx), 0.0, -0.5 * dx, 0.0, -float(dy), (rows - 0.5) * dy), nodata)


def degree_lengths(latitude_degrees: float) -> tuple[float, float]:
    """Metres on the ground of one degree of longitude and of latitude (WGS84) at a latitude."""
    lat = np.radians(latitude_degrees)
    metres_lon = 111412.84 * np.cos(lat) - 93.5 * np.cos(3 * lat) + 0.118 * np.cos(5 * lat)
    metres_lat = 111132.954 - 559.822 * np.cos(2 * lat) + 1.175 * np.cos(4 * lat)
    return float(metres_lon), float(metres_lat)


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
        spacing = _ground_spacing(name, a, -e, crs, f + 0.5 * e * rows, unit)
    crs_wkt = None if crs is None else crs.to_wkt()
    geo = Georeference(crs_wkt, tuple(float(v) for v in (a, 0.0, c, 0.0, e, f)), source.nodata, unit)
    return spacing, geo, bool(flip_rows), bool(flip_cols)


# The keywords of an ESRI ASCII grid's header lines.
_ASCII_GRID_KEYS = {b"ncols", b"nrows", b"xllcorner", b"yllcorner", b"xllcenter", b"yllcenter", b"cellsize", b"dx",
                    b"dy", b"nodata_value", b"nodata"}
# A token that is not wholly a number: GDAL's ASCII grid reader takes "1x1.555" as 1 and "1,5" as 1.
_NOT_A_NUMBER = re.compile(rb"(?<!\S)(?!(?:[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|(?i:[+-]?(?:nan|inf)))(?!\S))\S+")
_CHUNK = 1 << 22  # bytes of a text raster scanned at a time
_SPACE, _DIGITS = b" \t\r\n\v\f", b"0123456789"


def _plain_numbers(text: bytes) -> int | None:
    """How many whitespace-separated tokens ``text`` holds, only if each is a decimal number (``[+-]d[.d][e[+-]d]``).

    A vectorised proof, many times quicker than the regular expression: None
    (a character or a token of another form) leaves the verdict to it.
    """
    if text.translate(None, _SPACE + _DIGITS + b"+-.eE"):
        return None  # letters (nan, inf: the expression decides), commas, ...
    c = np.frombuffer(b" " + text + b"  ", dtype=np.uint8)  # spaces around: every shift below stays inside
    kind = _KINDS[c]
    space, digit, sign, dot, exp = (kind == k for k in range(5))
    starts = np.flatnonzero(~space[1:] & space[:-1]) + 1
    if not len(starts):
        return 0
    if np.any(sign[1:] & ~(space[:-1] | exp[:-1])):
        return None  # a sign inside a mantissa or an exponent
    # the exponent's digits: right after the e, or after its sign
    if np.any(exp[:-2] & ~(digit[1:-1] | (sign[1:-1] & digit[2:]))):
        return None
    # the mantissa's first character is a digit, or a dot before one (after an optional sign)
    first = starts + sign[starts]
    if not np.all(digit[first] | (dot[first] & digit[first + 1])):
        return None
    # at most one dot and one e per token, the dot before the e
    n = len(starts)
    dots, exps = np.flatnonzero(dot), np.flatnonzero(exp)
    dot_token, exp_token = np.searchsorted(starts, dots, "right") - 1, np.searchsorted(starts, exps, "right") - 1
    if np.any(np.bincount(dot_token, minlength=n) > 1) or np.any(np.bincount(exp_token, minlength=n) > 1):
        return None
    exp_at = np.full(n, len(c))
    exp_at[exp_token] = exps
    plain = not np.any(exp_at[dot_token] < dots)
    return n if plain else None


# Each byte's kind for _plain_numbers: 0 space, 1 digit, 2 sign, 3 dot, 4 exponent, 5 anything else.
_KINDS = np.full(256, 5, dtype=np.uint8)
_KINDS[list(_SPACE)], _KINDS[list(_DIGITS)], _KINDS[list(b"+-")], _KINDS[ord(".")], _KINDS[list(b"eE")] = 0, 1, 2, 3, 4


def check_ascii_grid(path, name) -> None:
    """Raise ``ValueError`` naming the first cell of an ESRI ASCII grid (``.asc``) that is not a number, or the
    cells missing from a short one."""
    with open(path, "rb") as stream:
        line, carry, header, count = 1, b"", {}, 0
        while True:  # the header: keyword lines
            start = stream.tell()
            text = stream.readline()
            words = text.split()
            if not (words and words[0].lower() in _ASCII_GRID_KEYS):
                stream.seek(start)
                break
            header[words[0].lower()] = words[1:]
            line += 1
        while True:
            chunk = stream.read(_CHUNK)
            data = carry + chunk
            # a token cut by the chunk's end waits for the next chunk
            cut = len(data) if not chunk else max(data.rfind(b" "), data.rfind(b"\n"), data.rfind(b"\t")) + 1
            body, carry = data[:cut], data[cut:]
            tokens = _plain_numbers(body)
            found = None if tokens is not None else _NOT_A_NUMBER.search(body)
            if found:
                where = line + body.count(b"\n", 0, found.start())
                token = found.group().decode("ascii", "replace")
                raise ValueError(f"raster {name!r}: {token!r} on line {where} is not a number")
            line += body.count(b"\n")
            count += len(body.split()) if tokens is None else tokens
            if not chunk:
                break
    try:
        cells = int(header[b"ncols"][0]) * int(header[b"nrows"][0])
    except (KeyError, IndexError, ValueError):
        return  # a header GDAL opened all the same
    if count < cells:
        raise ValueError(f"raster {name!r} holds {count:,} cells, fewer than its header's "
                         f"{int(header[b'ncols'][0])} x {int(header[b'nrows'][0])} (truncated file)")


def _ground_spacing(name, dx, dy, crs, mid_y, unit):
    """Cell size in the heights' unit from the transform's and the CRS's units."""
    metres_per_height = _height_unit_metres(unit)
    if crs is None:  # cells in the unit of the heights, as nothing says otherwise
        return (dx, dy)
    if crs.is_geographic:
        metres_lon, metres_lat = degree_lengths(mid_y)
        return (dx * metres_lon / metres_per_height, dy * metres_lat / metres_per_height)
    unit_name, factor = crs.units_factor
    # GDAL reads a GeoTIFF's undefined CRS as a local one named "unknown", in metres by default only
    undefined = not crs.is_projected and _crs_name(crs) == "unknown"
    if undefined or not unit_name or unit_name.lower() == "unknown" or not factor > 0:
        raise ValueError(f"raster {name!r}: unknown CRS ({crs.to_string() or 'without a name'}, unit "
                         f"{unit_name or 'unknown'}): the cell size cannot be related to the heights; pass "
                         "spacing= (the CLI's --cell-size)")
    return (dx * factor / metres_per_height, dy * factor / metres_per_height)


def _crs_name(crs) -> str:
    from pyproj import CRS

    try:
        return CRS.from_wkt(crs.to_wkt()).name.strip().lower()
    except Exception:  # pyproj cannot parse it: as good as unknown
        return "unknown"


def _height_unit_metres(unit) -> float:
    if unit is None:
        return 1.0  # elevation rasters without a unit are in metres, as a rule
    key = unit.strip().lower()
    if key not in _HEIGHT_UNITS:
        warnings.warn(f"unknown height unit {unit!r}: taken as the unit of the cell size", stacklevel=4)
        return 1.0
    return _HEIGHT_UNITS[key]


def _north_up(values, grid):
    """``(rows, cols, ...)`` north up from a height field's point array (row 0 at the smallest y)."""
    nx, ny, _ = grid.dimensions
    return values.reshape((ny, nx) + values.shape[1:])[::-1]


def _missing(grid) -> np.ndarray:
    """North-up mask of the cells without data."""
    if "relief_valid" not in grid.point_data:
        return np.zeros(grid.dimensions[1::-1], dtype=bool)
    return _north_up(np.asarray(grid.point_data["relief_valid"]) == 0, grid)


def _check_height_field(dataset, name="dataset"):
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
    _check_height_field(dataset)
    if arrays is None:
        arrays = [name for name, _ in DEFAULT_PRODUCTS if name in dataset.point_data]
        if not arrays:
            raise ValueError("dataset has no relief products: pass the result of pvrelief.combine()")
    elif isinstance(arrays, str):
        arrays = [arrays]
    missing = _missing(dataset)
    bands = []
    for name in arrays:
        if name not in dataset.point_data:
            raise ValueError(f"arrays: dataset has no point array {name!r}")
        values = _north_up(np.asarray(dataset.point_data[name], dtype=np.float32), dataset)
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


def rgba(rgb, missing) -> np.ndarray:
    """RGBA ``uint8`` from an RGB picture in ``[0, 1]`` (float) or ``uint8``: alpha 0 on ``missing``."""
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8:
        rgb = np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)
    out = np.empty(rgb.shape[:2] + (4,), dtype=np.uint8)
    out[..., :3] = np.where(missing[..., None], 0, rgb)
    out[..., 3] = np.where(missing, 0, 255)
    return out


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
    from pvrelief.safeio import atomic_output, discard, partial_path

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


def shade_height_field(dataset, *, style=params.STYLE, light=params.LIGHT, **shader_params) -> np.ndarray:
    """A combined height field shaded cell by cell, seen from above: RGBA ``uint8``, north up, alpha 0 on missing cells.

    ``shader_params`` are the shading parameters of :func:`pvrelief.shading.cells.shade_cells`
    (``lambda_``, ``enhancement``, ...); the formulas are those of the VTK shader.
    """
    from pvrelief.shading.surface import support_length
    from pvrelief.shading.cells import SHADING_INPUTS, shade_cells

    _check_height_field(dataset)
    lacking = [name for name in SHADING_INPUTS if name not in dataset.point_data]
    if lacking:
        raise ValueError(f"dataset lacks {', '.join(lacking)}: pass the result of pvrelief.combine()")
    products = {name: _north_up(np.asarray(dataset.point_data[name], dtype=np.float64), dataset)
                for name in SHADING_INPUTS}
    length = support_length(dataset, dataset.length)
    picture = shade_cells(products, style=style, support_length=length, light=light, **shader_params)
    return rgba(picture, _missing(dataset))


def write_picture(dataset, path, *, style=params.STYLE, light=params.LIGHT, **shader_params) -> None:
    """Write a combined height field's shaded picture as a georeferenced COG (see :func:`shade_height_field`).

    One pixel per cell, with the CRS and transform of the raster it was read
    from; cells without data are transparent (alpha 0).

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np, rasterio, pvrelief
    >>> from pvrelief.raster import write_picture
    >>> z = np.add.outer(np.sin(np.arange(40) / 3), np.cos(np.arange(50) / 4))
    >>> relief = pvrelief.combine(pvrelief.analyze(pvrelief.height_field(z), scales=(5, 9), directions=4))
    >>> path = os.path.join(tempfile.mkdtemp(), "picture.tif")
    >>> write_picture(relief, path, style="features")
    >>> with rasterio.open(path) as f:
    ...     f.count, f.shape, f.profile["tiled"]
    (4, (40, 50), True)
    """
    write_cog(shade_height_field(dataset, style=style, light=light, **shader_params), path,
              georeference=Georeference.of(dataset))
