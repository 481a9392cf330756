"""Where a raster lies: its CRS, affine transform, nodata value and heights' unit, and its cells' size on the ground.

Cell sizes and heights must share a unit for the analysis: a projected CRS's
unit is converted to the heights' unit (the band's unit, metres when the file
names none); a geographic CRS's degrees become metres at the raster's mean
latitude.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

#: The field arrays that carry a height field's georeferencing (absent ones are unknown).
GEOREFERENCE_ARRAYS = ("relief_crs", "relief_transform", "relief_nodata", "relief_height_unit")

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


#: The Zarr attribute that holds a :class:`RasterInfo` (:meth:`RasterInfo.to_attrs`).
ATTRS_KEY = "pvrelief_raster"


@dataclass
class RasterInfo:
    """Where a raster lies: cell size (in the heights' unit), missing value, georeferencing.

    ``georeference`` is ``None`` for a raster that carries none (a Zarr store
    without it, an array): writers then use :meth:`Georeference.grid`.
    """

    spacing: tuple = (1.0, 1.0)
    nodata: float | None = None
    georeference: Georeference | None = None

    def georeference_or_grid(self, rows) -> Georeference:
        if self.georeference is not None:
            return self.georeference
        return Georeference.grid(*self.spacing, rows, self.nodata)

    def to_attrs(self) -> dict:
        geo = self.georeference
        attrs = {"spacing": list(self.spacing), "nodata": self.nodata}
        if geo is not None:
            attrs.update(crs=geo.crs, transform=list(geo.transform), height_unit=geo.height_unit)
        return attrs

    @classmethod
    def from_attrs(cls, attrs) -> RasterInfo:
        data = dict(attrs.get(ATTRS_KEY, {}))
        nodata = data.get("nodata")
        nodata = None if nodata is None else float(nodata)
        geo = None
        if data.get("transform") is not None:
            geo = Georeference(data.get("crs"), tuple(float(v) for v in data["transform"]), nodata,
                               data.get("height_unit"))
        return cls(tuple(data.get("spacing", (1.0, 1.0))), nodata, geo)


def ground_spacing(name, dx, dy, crs, mid_y, unit):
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
