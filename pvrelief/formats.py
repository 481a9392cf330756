"""The input formats, each registered once: its suffixes, its reader and, for a raster, its lazy reader.

:func:`pvrelief.read`, :func:`pvrelief.io.readable_suffixes` (the CLI's
folders of inputs) and :func:`pvrelief.tiled.open_raster_source` find a
file's format here (:func:`format_of`, :func:`lazy_format_of`); nothing else
chooses a reader by a suffix. A new format is a reader module and one row of
:data:`FORMATS`.

A format's ``kind`` says what its ``read`` returns:

- :data:`RASTER`, :data:`POINT_CLOUD`: ``read(path, *, spacing=None, **options)``
  returns ``(elevation, spacing, nodata, georeference)``: the ``(rows, cols)``
  heights in file order (row 0 the north), the file's cell size (1 when it
  has none; ``spacing`` given for the rasters that need it), its nodata value
  or ``None`` and its :class:`~pvrelief.raster.georeference.Georeference` or
  ``None``; :func:`pvrelief.read` makes the height field. A point cloud's
  ``options`` are ``classes`` and ``max_hole``.
- :data:`MESH`: ``read(path)`` returns the dataset as read;
  :func:`pvrelief.read` checks and cleans it (one with points but no faces,
  a PLY without faces for instance, is a point cloud: meshed as ``POINTS``).
- :data:`POINTS`: a scan as points: ``read(path)`` returns a
  :class:`pvrelief.points.Cloud`; :func:`pvrelief.read` meshes it
  (:func:`pvrelief.points.mesh_from_points`).

A raster's ``open(path, *, spacing=None, **options)`` opens it without
reading its cells: ``(cells, RasterInfo, (flip_rows, flip_cols))``, with
``cells`` a NumPy array, a Zarr array or an array-like that reads the windows
asked for (:class:`~pvrelief.raster.reading.GdalWindows`); the flips turn
the cells north up.

Examples
--------
>>> from pathlib import Path
>>> from pvrelief import formats
>>> formats.format_of(Path("dem.tif")).name, formats.lazy_format_of(Path("scan.laz")).name
('GDAL raster', 'LAS/LAZ point cloud')
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pvrelief import gridfiles, lidar, meshfiles, points
from pvrelief.ply import read_ply
from pvrelief.raster.reading import is_gdal_raster, open_gdal_cells, read_raster_grid
from pvrelief.raster.zarrstore import open_zarr_cells

#: The kinds of input: a raster and a (LiDAR) point cloud are read as height fields, a mesh as a mesh, the
#: points of a scan as the mesh made of them.
RASTER, POINT_CLOUD, MESH, POINTS = "raster", "point cloud", "mesh", "scan points"


@dataclass(frozen=True)
class Format:
    """One input format.

    Attributes
    ----------
    name : str
        What the format is called.
    suffixes : tuple of str
        Its file suffixes, lower case with the dot.
    kind : str
        :data:`RASTER`, :data:`POINT_CLOUD`, :data:`MESH` or :data:`POINTS` (what ``read`` returns).
    read : callable or None
        Its reader for :func:`pvrelief.read` (see the module); ``None``: the
        format is opened lazily only.
    open : callable or None
        Its lazy reader for :func:`pvrelief.tiled.open_raster_source` (see
        the module); ``None``: the format is not a raster opened lazily.
    """

    name: str
    suffixes: tuple
    kind: str
    read: Callable | None = None
    open: Callable | None = None


#: Rasters GDAL reads, known by their suffix (any other file GDAL opens is read too).
GDAL = Format("GDAL raster", (".tif", ".tiff", ".asc", ".img", ".vrt", ".bil", ".hgt", ".dem", ".dt0", ".dt1",
                              ".dt2", ".flt", ".sdat", ".grd", ".nc", ".jp2", ".ers", ".rst", ".kea", ".gpkg"),
              RASTER, read_raster_grid, open_gdal_cells)
#: A Zarr store (a folder): opened lazily only.
ZARR = Format("Zarr store", (".zarr",), RASTER, None, open_zarr_cells)
#: Every mesh format pyvista reads (:func:`pvrelief.meshfiles.mesh_suffixes`, looked up when asked).
VTK_MESH = Format("mesh", (), MESH, meshfiles.read_vtk)

#: The input formats, looked up by suffix in this order.
FORMATS = (
    Format("NumPy array", (".npy",), RASTER, gridfiles.read_npy),
    Format("NumPy archive", (".npz",), RASTER, gridfiles.read_npz),
    Format("PNG heightmap", (".png",), RASTER, gridfiles.read_png),
    GDAL,
    Format("LAS/LAZ point cloud", (".las", ".laz"), POINT_CLOUD, lidar.read_lidar_grid, lidar.open_lidar_cells),
    ZARR,
    # VTK's PLY reader crashes on damaged files: ours checks them against their header first
    Format("PLY mesh", (".ply",), MESH, read_ply),
    Format("STL mesh", (".stl",), MESH, meshfiles.read_stl),
    Format("XYZ point cloud", (".xyz", ".xyzn"), POINTS, points.read_xyz),
    Format("E57 point cloud", (".e57",), POINTS, points.read_e57),
)


def _by_suffix(path: Path, wanted: str) -> Format | None:
    """The first format of :data:`FORMATS` with ``path``'s suffix and a reader ``wanted`` (``"read"``, ``"open"``)."""
    suffix = path.suffix.lower()
    return next((f for f in FORMATS if suffix in f.suffixes and getattr(f, wanted) is not None), None)


def format_of(path: Path) -> Format | None:
    """The format :func:`pvrelief.read` reads ``path`` in; ``None`` if none.

    By suffix (:data:`FORMATS`, then the meshes pyvista reads); a file of
    another suffix is a GDAL raster if GDAL opens it, else a NIfTI
    ``.nii.gz`` volume is read as a mesh.
    """
    found = _by_suffix(path, "read")
    if found is not None:
        return found
    if path.suffix.lower() in meshfiles.mesh_suffixes():
        return VTK_MESH
    if is_gdal_raster(path):
        return GDAL
    if path.name.lower().endswith(".nii.gz"):
        return VTK_MESH
    return None


def lazy_format_of(path: Path) -> Format:
    """The format :func:`pvrelief.tiled.open_raster_source` opens ``path`` in: by suffix, else a folder is a
    Zarr store and a file a GDAL raster (GDAL says if it is not)."""
    found = _by_suffix(path, "open")
    if found is not None:
        return found
    return ZARR if path.is_dir() else GDAL


def suffixes(*kinds) -> tuple:
    """The suffixes of the formats :func:`pvrelief.read` reads of the given kinds, in the table's order."""
    return tuple(s for f in FORMATS if f.read is not None and f.kind in kinds for s in f.suffixes)


def reads_height_field(path) -> bool:
    """Whether :func:`pvrelief.read` makes a height field of ``path``, known by its suffix alone."""
    return Path(path).suffix.lower() in suffixes(RASTER, POINT_CLOUD)
