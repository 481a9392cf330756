"""Read the files people have: scanned meshes, elevation rasters and LiDAR point clouds.

``read`` returns a ``pyvista.PolyData`` for a mesh (to pass to
:func:`pvrelief.decompose`) and a height-field ``pyvista.ImageData`` (built by
:func:`pvrelief.height_field`) for a raster or a point cloud. Georeferenced
inputs (GDAL rasters, LAS/LAZ) keep their CRS, transform and nodata value in
the height field's field arrays (:mod:`pvrelief.raster`).
"""

from __future__ import annotations

import os
import warnings
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyvista as pv

from pvrelief import formats, points
from pvrelief._validate import check_cells, check_choice
from pvrelief.grids import Grid
from pvrelief.height_fields import height_grid
from pvrelief.meshfiles import mesh_suffixes

#: Rasters GDAL reads, known by their suffix (any other file GDAL opens is read too).
GDAL_SUFFIXES = formats.GDAL.suffixes
#: LiDAR point clouds.
POINT_CLOUD_SUFFIXES = formats.suffixes(formats.POINT_CLOUD)
#: Every input read as a height field (:data:`pvrelief.formats.FORMATS` when this module was loaded).
RASTER_SUFFIXES = formats.suffixes(formats.RASTER, formats.POINT_CLOUD)


def read(
    path, *, spacing=None, nodata=None, base_scale=None, vertical_exaggeration=1.0, classes="auto",
    max_hole=None, mesh_from_points=None,
) -> pv.PolyData | pv.ImageData:
    """Read a mesh or an elevation raster.

    Parameters
    ----------
    path : str, os.PathLike, or list of them
        The file (a folder or a list: point-cloud tiles). The format follows its suffix (case-insensitive):

        - rasters: ``.npy``; ``.npz`` (the array named ``elevation`` if present,
          else its first 2D array; cell size from ``dx``/``dy``, converted from degrees to
          metres when ``xmin``/``xmax``/``ymin``/``ymax`` are longitudes and
          latitudes, as in matplotlib's sample DEM); ``.png`` (8- or 16-bit grey,
          through scikit-image; transparent pixels are missing cells); every single-band raster GDAL reads (GeoTIFF,
          COG, ``.asc``, ``.img``, ``.vrt``, ...; see
          :func:`pvrelief.raster.read_raster`), with its CRS, transform, nodata
          value or mask, and heights' unit;
        - LiDAR point clouds: ``.las``, ``.laz`` (COPC included), gridded as
          :mod:`pvrelief.lidar` documents (ground points, mean per cell, small
          holes interpolated), with their CRS; a folder of ``.las``/``.laz``
          tiles, or a list of such files, is gridded as one mosaic of all
          their points (:mod:`pvrelief.lidar_stream`: no seam at the tiles'
          borders, and the points streamed, never held in memory, as are
          those of a file of more than
          :data:`pvrelief.lidar.STREAM_POINTS` points);
        - scans as points: ``.e57`` (every scan, in the file's world frame,
          through pye57), ``.xyz`` / ``.xyzn`` (``x y z`` or ``x y z nx ny nz``
          per line), and any mesh file with points but no faces (a ``.ply``
          without faces, with its ``nx ny nz`` when it has them, a Leica
          ``.pts``), meshed by :func:`pvrelief.points.mesh_from_points` (the
          surface the points support, nothing more) and returned as a mesh;
        - meshes: every other format :func:`pyvista.read` knows, for instance
          ``.obj``, ``.stl``, ``.vtp``, ``.vtk``, and ``.ply`` (through
          :func:`pvrelief.ply.read_ply`, which checks the file against its
          header first). Points with the same coordinates are merged
          (:func:`merge_coincident_points`: textured OBJ files split them) and
          cells referring to missing points are refused; faces repeating
          another's points are removed (with a warning), and points no cell
          uses are dropped. A ``.vti`` holding a
          2D grid (a saved height field) is returned as it is; a 3D image
          is refused (a volume of voxels); an unstructured or structured
          grid (``.vtu``, ``.vts``) is read as its boundary surface.
    spacing : float or tuple of float, optional
        Raster and point cloud only: the cell size ``(dx, dy)`` in the heights'
        unit, overriding the file's (``.npz`` ``dx``/``dy``, a GDAL raster's
        transform; 1 for ``.npy``/``.png``; a point cloud's from its density).
        Needed for a GDAL raster without georeferencing.
    nodata : float, optional
        Raster only: the missing value, overriding the file's. Non-finite cells
        and the cells masked by a GDAL raster's nodata or mask are always missing.
    base_scale, vertical_exaggeration
        Raster and point cloud only: passed to :func:`pvrelief.height_field`.
    classes : "auto", "all" or sequence of int, default: "auto"
        Point cloud only: the ASPRS classes gridded; ``auto``: ground (2) when
        the file has any, else all points.
    max_hole : int, optional
        Point cloud only: the widest hole, in cells, filled by interpolation
        (default :data:`pvrelief.lidar.MAX_HOLE`).
    mesh_from_points : {"poisson", "ball-pivoting"}, optional
        Scans as points only: how they are meshed (default
        :data:`pvrelief.points.METHOD`; see :mod:`pvrelief.points`). Not
        used for a file that holds faces; refused for a raster or a LAS/LAZ file.

    Returns
    -------
    pyvista.PolyData or pyvista.ImageData
        A mesh as ``PolyData`` (a volume or multi-block file gives its
        boundary surface), or for a raster the height field of
        :func:`pvrelief.height_field`. Rasters are taken as images, north up:
        their rows are flipped so that row 0 of the file (the top) lies at the
        largest ``y``. Cells equal to the nodata value, and non-finite cells,
        are missing (``relief_valid`` is 0 there).

    Raises
    ------
    TypeError
        If ``path`` is not a path, or an option has the wrong type.
    ValueError
        Naming the path, if the file is missing, empty, corrupt, of an unknown
        format, or holds no surface, no single-band 2D raster or no point; if a
        GDAL raster has no georeferencing (and no ``spacing``), rotated cells or
        a CRS of unknown unit; if an option is out of range, or a raster option
        is given for a mesh.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> import pvrelief
    >>> path = os.path.join(tempfile.mkdtemp(), "dem.npy")
    >>> np.save(path, np.arange(12.0).reshape(3, 4))
    >>> grid = pvrelief.read(path)
    >>> grid.dimensions, float(grid["relief_height"][0])
    ((4, 3, 1), 8.0)
    >>> pvrelief.read(path, spacing=(30.0, 20.0)).spacing
    (30.0, 20.0, 1.0)
    """
    return _read(path, grid=None, spacing=spacing, nodata=nodata, base_scale=base_scale,
                 vertical_exaggeration=vertical_exaggeration, classes=classes, max_hole=max_hole,
                 mesh_from_points=mesh_from_points)


def read_grid(path, **options) -> Grid:
    """:func:`read` of a raster file or a point cloud, as a :class:`pvrelief.grids.Grid`: the same arrays,
    without VTK. The options are :func:`read`'s; ``path`` must be read as a height field
    (:func:`pvrelief.formats.reads_height_field`)."""
    return _read(path, grid=Grid, **options)


def _read(path, *, grid, spacing=None, nodata=None, base_scale=None, vertical_exaggeration=1.0, classes="auto",
          max_hole=None, mesh_from_points=None):
    """:func:`read`, a height field made as ``grid`` (``None``: ``pyvista.ImageData``)."""
    if grid is None:
        import pyvista as pv

        grid = pv.ImageData
    mosaic = (spacing, nodata, classes, max_hole, base_scale, vertical_exaggeration, mesh_from_points)
    if isinstance(path, (list, tuple)):
        return _read_mosaic(path, *mosaic, grid)
    try:
        path = Path(os.fspath(path))
    except TypeError:
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
    if not path.exists():
        raise ValueError(f"path {str(path)!r}: no such file")
    if path.is_dir() and _holds_point_clouds(path):
        return _read_mosaic(path, *mosaic, grid)
    if not path.is_file():
        raise ValueError(f"path {str(path)!r} is not a file (nor a folder of .las/.laz tiles)")
    if path.stat().st_size == 0:
        raise ValueError(f"path {str(path)!r} is an empty file")
    options = {"base_scale": base_scale, "vertical_exaggeration": vertical_exaggeration, "kind": grid}
    if mesh_from_points is not None:
        check_choice(mesh_from_points, "mesh_from_points", points.METHODS)
    method = points.METHOD if mesh_from_points is None else mesh_from_points
    found = formats.format_of(path)
    cloud = found is not None and found.kind == formats.POINT_CLOUD
    if not cloud:
        given = [name for name, value in [("classes", classes != "auto"), ("max_hole", max_hole is not None)]
                 if value]
        if given:
            raise ValueError(f"{', '.join(given)}: point-cloud options, but {str(path)!r} is not a .las/.laz file")
    if found is not None and found.kind == formats.POINTS:
        _refuse_options(path, spacing=spacing, nodata=nodata, base_scale=base_scale,
                        vertical_exaggeration=vertical_exaggeration, what="a point cloud meshed as a surface")
        return _read_points(path, found, method)
    if found is not None and found.kind != formats.MESH:
        if mesh_from_points is not None:
            raise ValueError(f"mesh_from_points: an option for scans as points (a PLY without faces, .e57, .xyz), "
                             f"but {str(path)!r} is read as a height field")
        # Check the options first, with height_field's own messages, before blaming the file.
        probe = np.array([[0.0, 1.0], [0.0, 1.0]])  # two values: one of them is not nodata
        height_grid(probe, spacing=1.0 if spacing is None else spacing, nodata=nodata, **{**options, "kind": Grid})
        if cloud:
            if nodata is not None:
                raise ValueError(f"nodata: a raster option, but {str(path)!r} is a point cloud")
            return _read_point_cloud(path, found, spacing, classes, max_hole, options)
        return _read_raster(path, found, spacing, nodata, options)
    saved = path.suffix.lower() in (".vti", ".vtk", ".vtr", ".vts")  # (may hold a saved height field)
    _refuse_options(path, spacing=spacing, nodata=nodata, base_scale=base_scale,
                    vertical_exaggeration=vertical_exaggeration,
                    what="a VTK dataset, read as it was saved (a height field keeps its own cells and heights)"
                    if saved else "a mesh (see decompose(mesh, scale=...))")
    return _read_mesh(path, found, method)


def _refuse_options(path, *, spacing, nodata, base_scale, vertical_exaggeration, what) -> None:
    """Raise ``ValueError`` naming the raster options given for a file that is not a raster."""
    given = [name for name, value in [("spacing", spacing), ("nodata", nodata), ("base_scale", base_scale)]
             if value is not None]
    if vertical_exaggeration != 1.0:
        given.append("vertical_exaggeration")
    if given:
        raise ValueError(f"{', '.join(given)}: raster options, but {str(path)!r} is {what}")


def _read_points(path: Path, found: formats.Format, method) -> pv.PolyData:
    """A scan given as points (:data:`pvrelief.formats.POINTS`), meshed."""
    try:
        cloud = found.read(path)
    except ValueError:
        raise
    except (OSError, UnicodeError) as exc:
        raise ValueError(f"could not read point cloud {str(path)!r}: {exc}") from exc
    return _mesh_cloud(path, cloud, method)


def _mesh_cloud(path: Path, cloud, method) -> pv.PolyData:
    return points.mesh_from_points(cloud.points, cloud.normals, viewpoints=cloud.viewpoints, method=method,
                                   name=repr(str(path)))


def readable_suffixes() -> set[str]:
    """The file suffixes that :func:`read` takes: those of :data:`pvrelief.formats.FORMATS` and the meshes VTK reads."""
    return set(formats.suffixes(formats.RASTER, formats.POINT_CLOUD, formats.MESH)) | {
        suffix.lower() for suffix in mesh_suffixes()}


def _read_raster(path: Path, found: formats.Format, spacing, nodata, options) -> pv.ImageData:
    try:
        elevation, file_spacing, file_nodata, georeference = found.read(path, spacing=spacing)
    except (OSError, EOFError, zipfile.BadZipFile, KeyError, RuntimeError) as exc:
        raise ValueError(f"could not read raster {str(path)!r}: {exc}") from exc
    except ValueError as exc:
        if str(path) in str(exc):
            raise
        raise ValueError(f"could not read raster {str(path)!r}: {exc}") from exc

    elevation = np.asarray(elevation)
    if elevation.ndim > 2:
        elevation = elevation.squeeze()
    if elevation.ndim != 2 or min(elevation.shape) < 2:
        raise ValueError(f"raster {str(path)!r} must hold a 2D array of at least 2 x 2, got shape {elevation.shape}")
    if not np.issubdtype(elevation.dtype, np.number) or np.issubdtype(elevation.dtype, np.complexfloating):
        raise ValueError(f"raster {str(path)!r} must hold real numbers, got dtype {elevation.dtype}")
    spacing = file_spacing if spacing is None else spacing
    nodata = file_nodata if nodata is None else nodata
    if nodata is None and not np.all(np.isfinite(elevation)):
        nodata = float("nan")  # NaN cells of a float raster are its holes
    return _height_field(path, elevation, spacing, nodata, georeference, options)


def _height_field(path, elevation, spacing, nodata, georeference, options) -> pv.ImageData:
    try:
        grid = height_grid(elevation[::-1], spacing=spacing, nodata=nodata, **options)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"raster {str(path)!r}: {exc}") from exc
    if georeference is not None:
        georeference.attach(grid)
    return grid


def _holds_point_clouds(folder: Path) -> bool:
    from pvrelief import lidar_stream

    return lidar_stream.is_mosaic(folder) and any(
        p.suffix.lower() in POINT_CLOUD_SUFFIXES for p in folder.iterdir() if not p.name.startswith("."))


def _read_mosaic(paths, spacing, nodata, classes, max_hole, base_scale, vertical_exaggeration,
                 mesh_from_points, grid) -> pv.ImageData:
    """Point clouds (a folder of tiles, a list of files) gridded as one mosaic (:mod:`pvrelief.lidar_stream`)."""
    from pvrelief import lidar_stream

    if mesh_from_points is not None:
        raise ValueError("mesh_from_points: an option for scans as points (a PLY without faces, .e57, .xyz), but "
                         "the inputs are LiDAR tiles, read as a height field")
    options = {"base_scale": base_scale, "vertical_exaggeration": vertical_exaggeration}
    height_grid(np.array([[0.0, 1.0], [0.0, 1.0]]), spacing=1.0 if spacing is None else spacing, **options)
    options["kind"] = grid
    if nodata is not None:
        raise ValueError("nodata: a raster option, but the inputs are point clouds")
    files = lidar_stream.point_cloud_files(paths)
    found = formats.format_of(files[0])
    name = str(paths) if isinstance(paths, (str, os.PathLike)) else f"{len(files)} point clouds"
    return _read_point_cloud(paths if not isinstance(paths, tuple) else list(paths), found, spacing, classes,
                             max_hole, options, name=name)


def _read_point_cloud(path, found: formats.Format, spacing, classes, max_hole, options, *,
                      name=None) -> pv.ImageData:
    elevation, cell, nodata, georeference = found.read(path, spacing=spacing, classes=classes, max_hole=max_hole)
    return _height_field(path if name is None else name, elevation, cell, nodata, georeference, options)


def merge_coincident_points(mesh: pv.PolyData) -> pv.PolyData:
    """``mesh`` with the points that share exact coordinates merged into one (``mesh`` itself if none do).

    Readers split a vertex wherever its faces disagree on an attribute: VTK's
    OBJ reader gives every face corner with its own texture coordinate a point
    of its own, so each triangle of a textured scan is an island and no slice
    can cross from one to the next. A merged point keeps the attributes of the
    first of its copies (a texture seam keeps one side's coordinates).

    Examples
    --------
    >>> import numpy as np
    >>> import pyvista as pv
    >>> from pvrelief.io import merge_coincident_points
    >>> points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> split = pv.PolyData.from_regular_faces(points, [[0, 1, 2], [3, 4, 5]])
    >>> merge_coincident_points(split).n_points
    4
    """
    points = np.asarray(mesh.points)
    if not _may_repeat(points):
        return mesh
    # copies lie next to each other once sorted (lexsort: ten times faster than np.unique(axis=0)'s row sort)
    ordered = points[np.lexsort(points.T[::-1])]
    if not np.any(np.all(ordered[1:] == ordered[:-1], axis=1)):
        return mesh
    merged = mesh.clean(tolerance=0.0, lines_to_points=False, polys_to_lines=False, strips_to_polys=False,
                        progress_bar=False)
    return merged


def _may_repeat(points: np.ndarray) -> bool:
    """False only if no two rows of ``points`` are equal: a hash of their bits, sorted (15x quicker than lexsort).

    Equal rows have equal hashes (``-0.0`` is made ``+0.0`` first), so distinct hashes prove the rows distinct;
    a repeated hash (a copy, or rarely a collision) leaves it to the exact comparison.
    """
    values = np.ascontiguousarray(points) + 0.0  # -0.0 + 0.0 is +0.0: the same bits for equal values
    bits = values.view(np.uint64 if values.dtype.itemsize == 8 else np.uint32).reshape(len(values), -1)
    hashed = np.zeros(len(values), dtype=np.uint64)
    for column, factor in zip(bits.T, (0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9)):
        hashed ^= column.astype(np.uint64) * np.uint64(factor)
    hashed.sort()
    return bool(np.any(hashed[1:] == hashed[:-1]))


def _check_connectivity(data, name: str) -> None:
    """Raise ``ValueError`` unless every cell array of ``data`` (each block of a multi-block) is well formed.

    Well formed: offsets from 0, never decreasing, ending at the connectivity's
    length, and every point index in ``[0, n_points)``. VTK checks none of it.
    """
    import pyvista as pv
    from vtkmodules.util.numpy_support import vtk_to_numpy

    if isinstance(data, pv.MultiBlock):
        for block in data:
            if block is not None:
                _check_connectivity(block, name)
        return
    if isinstance(data, pv.PolyData):
        arrays = [("vertex", data.GetVerts()), ("line", data.GetLines()), ("polygon", data.GetPolys()),
                  ("strip", data.GetStrips())]
    elif isinstance(data, pv.UnstructuredGrid):
        faces = data.GetPolyhedronFaces() if hasattr(data, "GetPolyhedronFaces") else None
        arrays = [("cell", data.GetCells()), ("polyhedron face", faces)]
    else:  # grids: implicit cells
        return
    n = data.n_points
    for kind, cells in arrays:
        if cells is None:
            continue
        offsets = vtk_to_numpy(cells.GetOffsetsArray())
        index = vtk_to_numpy(cells.GetConnectivityArray())
        if len(offsets) and (offsets[0] != 0 or offsets[-1] != len(index) or np.any(np.diff(offsets) < 0)):
            raise ValueError(f"{name}: its {kind} offsets do not describe its {len(index):,} point indices "
                             "(corrupt cells)")
        if index.size and (index.min() < 0 or index.max() >= n):
            bad = int(index[(index < 0) | (index >= n)][0])
            raise ValueError(f"{name}: a {kind} refers to point {bad}, but there are {n:,} points (corrupt cells)")


def _check_height_field(grid: pv.ImageData, name: str) -> None:
    """Refuse a saved height field without a valid cell, or with a georeferencing that cannot be one."""
    valid = np.asarray(grid.point_data["relief_valid"]) != 0 if "relief_valid" in grid.point_data else True
    if not np.any(valid):
        raise ValueError(f"{name} holds no data: relief_valid is 0 at every point")
    if "relief_height" in grid.point_data:
        heights = np.asarray(grid.point_data["relief_height"])
        if not np.issubdtype(heights.dtype, np.number) or not np.all(np.isfinite(heights[valid])):
            raise ValueError(f"{name}: relief_height must hold finite numbers where relief_valid is 1")
    if "relief_transform" in grid.field_data:
        transform = np.asarray(grid.field_data["relief_transform"]).ravel()
        if transform.size != 6 or not np.issubdtype(transform.dtype, np.number) \
                or not np.all(np.isfinite(transform)):
            raise ValueError(f"{name}: relief_transform must hold GDAL's 6 finite affine coefficients, got "
                             f"{transform.size} values")


def _repeated_rows(corners: np.ndarray, n_points: int) -> np.ndarray:
    """The rows of ``corners`` (point indices, sorted per row) equal to an earlier row."""
    bits = max(int(n_points - 1).bit_length(), 1)
    if corners.shape[1] * bits <= 64:  # a row packed in one exact integer key (a triangle of up to 2M points)
        key = np.zeros(len(corners), dtype=np.uint64)
        for column in corners.T:
            key = (key << np.uint64(bits)) | column.astype(np.uint64)
        order = np.argsort(key, kind="stable")  # stable: the first of equal rows comes first
        same = key[order[1:]] == key[order[:-1]]
        return order[1:][same]
    # a hash of each row: rows whose hash no other row has are repeats of none (almost all of them)
    hashed = _row_hash(corners)
    hashed.sort()
    shared = hashed[1:][hashed[1:] == hashed[:-1]]
    if not len(shared):
        return np.zeros(0, dtype=np.int64)
    candidates = np.flatnonzero(np.isin(_row_hash(corners), shared))
    subset = corners[candidates]
    order = np.lexsort(subset.T[::-1])  # (stable: equal rows in their order)
    same = np.all(subset[order[1:]] == subset[order[:-1]], axis=1)
    return np.sort(candidates[order[1:][same]])


def _row_hash(rows: np.ndarray) -> np.ndarray:
    """A 64-bit hash of each row of an integer array: equal rows, equal hashes."""
    hashed = np.zeros(len(rows), dtype=np.uint64)
    for column, factor in zip(rows.T, (0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9, 0x27D4EB2F165667C5)):
        hashed ^= column.astype(np.uint64) * np.uint64(factor)
        hashed = (hashed << np.uint64(29)) | (hashed >> np.uint64(35))  # rotated: the columns' order counts
    return hashed


def _without_stray_cells(mesh: pv.PolyData, name: str) -> pv.PolyData:
    """``mesh`` without the polygons that repeat an earlier one's points (warned), nor the points no cell uses.

    A repeated face counts twice in every sum over faces (normals, areas);
    unused points widen the bounds that frame the picture.
    """
    import pyvista as pv
    from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
    from vtkmodules.vtkCommonCore import VTK_ID_TYPE
    from vtkmodules.vtkCommonDataModel import vtkCellArray

    if not (mesh.GetNumberOfVerts() or mesh.GetNumberOfLines() or mesh.GetNumberOfStrips()) \
            and mesh.GetPolys().IsHomogeneous() > 0:  # faces of one size (triangles): checked in place
        corners = np.asarray(mesh.regular_faces)
        used = np.zeros(mesh.n_points, dtype=bool)
        used[corners] = True
        if used.all() and not _may_repeat_rows(corners, mesh.n_points):
            return mesh
        del used
    arrays = [mesh.GetVerts(), mesh.GetLines(), mesh.GetPolys(), mesh.GetStrips()]
    offsets = [vtk_to_numpy(a.GetOffsetsArray()).astype(np.int64) for a in arrays]
    index = [vtk_to_numpy(a.GetConnectivityArray()).astype(np.int64) for a in arrays]
    sizes = np.diff(offsets[2]) if len(offsets[2]) else np.zeros(0, np.int64)
    keep = np.ones(len(sizes), dtype=bool)
    for k in np.unique(sizes):
        rows = np.flatnonzero(sizes == k)
        corners = np.sort(index[2][offsets[2][rows][:, None] + np.arange(k)], axis=1)
        keep[rows[_repeated_rows(corners, mesh.n_points)]] = False
    used = np.zeros(mesh.n_points, dtype=bool)
    for position, (start, flat) in enumerate(zip(offsets, index)):
        if position == 2 and not keep.all():
            flat = np.concatenate([flat[a:b] for a, b in zip(start[:-1][keep], start[1:][keep])] or [flat[:0]])
            index[2], offsets[2] = flat, np.r_[0, np.cumsum(sizes[keep])]
        used[flat] = True
    if keep.all() and used.all():
        return mesh
    if not keep.all():
        warnings.warn(f"{name}: {int((~keep).sum()):,} duplicate faces (the points of an earlier face) removed",
                      stacklevel=4)
    number = np.cumsum(used) - 1  # each kept point's new index
    out = pv.PolyData()  # not PolyData(points): that gives each point a vertex cell
    out.points = np.asarray(mesh.points)[used]
    for setter, start, flat in zip((out.SetVerts, out.SetLines, out.SetPolys, out.SetStrips), offsets, index):
        if len(flat):
            cells = vtkCellArray()
            cells.SetData(numpy_to_vtk(start, deep=True, array_type=VTK_ID_TYPE),
                          numpy_to_vtk(number[flat], deep=True, array_type=VTK_ID_TYPE))
            setter(cells)
    for key in mesh.point_data.keys():
        out.point_data[key] = np.asarray(mesh.point_data[key])[used]
    counts = [max(len(o) - 1, 0) for o in offsets]
    kept = np.concatenate([np.ones(counts[0] + counts[1], bool), keep, np.ones(counts[3], bool)])
    for key in mesh.cell_data.keys():
        out.cell_data[key] = np.asarray(mesh.cell_data[key])[kept]
    for key in mesh.field_data.keys():
        out.field_data[key] = mesh.field_data[key]
    return out


def read_textured_mesh(path) -> pv.PolyData:
    """Read a mesh file as :func:`read` does, keeping its points split where texture coordinates differ.

    :func:`read` merges the points that share a position (a texture seam
    keeps one side's coordinates); a base mesh for a displacement map
    (:func:`pvrelief.displacement.analyze_texels`) needs both sides, so its
    points stay as the reader gives them (every face corner its own point with
    VTK's OBJ reader). ``ValueError`` as :func:`read`, and for a raster.
    """
    import pyvista as pv

    try:
        path = Path(os.fspath(path))
    except TypeError:
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
    if not path.is_file():
        raise ValueError(f"path {str(path)!r}: no such file")
    found = formats.format_of(path)
    if found is not None and found.kind != formats.MESH:
        raise ValueError(f"path {str(path)!r} is a {found.name}, not a mesh with texture coordinates")
    data = _read_mesh(path, found, merge=False)
    if not isinstance(data, pv.PolyData):
        raise ValueError(f"path {str(path)!r} holds a grid, not a mesh with texture coordinates")
    return data


def _may_repeat_rows(corners: np.ndarray, n_points: int) -> bool:
    """False only if no two rows of ``corners`` hold the same points in any order: an order-free hash of each
    row, sorted (no row is sorted first); a repeated hash (a repeat, or rarely a collision) is checked exactly."""
    hashed = np.zeros(len(corners), dtype=np.uint64)
    for column in corners.T:  # a sum of mixed indices: the same for the same points in any order
        mixed = column.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
        mixed ^= mixed >> np.uint64(31)
        mixed *= np.uint64(0xBF58476D1CE4E5B9)
        hashed += mixed
    ordered = np.sort(hashed)
    shared = ordered[1:][ordered[1:] == ordered[:-1]]
    if not len(shared):
        return False
    candidates = corners[np.isin(hashed, shared)]
    return bool(len(_repeated_rows(np.sort(candidates, axis=1), n_points)))


def _read_mesh(path: Path, found: formats.Format | None, method=None, *, merge=True) -> pv.PolyData | pv.ImageData:
    import pyvista as pv

    if found is None:
        suffix = path.suffix.lower()
        raster = ", ".join((".npy", ".npz", ".png") + GDAL_SUFFIXES[:6])
        raise ValueError(
            f"path {str(path)!r}: unknown format {suffix or '(no suffix)'!r}; expected a raster ({raster}, "
            "or any other GDAL reads), a point cloud (.las, .laz, .e57, .xyz) "
            "or a mesh format pyvista.read knows (.ply, .obj, .stl, .vtp, .vtk, ...)"
        )
    if path.suffix.lower() in (".glb", ".gltf"):
        from pvrelief.gltf import DRACO, QUANTIZATION, required_extensions

        unreadable = [name for name in required_extensions(path) if name in (QUANTIZATION, DRACO)]
        if unreadable:
            raise ValueError(f"mesh {str(path)!r} requires the glTF extension {unreadable[0]}, which VTK's glTF "
                             f"reader cannot read (pvrelief writes it for web viewers); to read a mesh back, export "
                             f"it with --encoding float, or keep the .vtp")
    # VTK readers report a corrupt file as a warning and return an empty dataset:
    # hold the warnings back, to put them in the error or let them out on success.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            data = found.read(path)
        except ValueError:
            raise
        except Exception as exc:  # VTK and meshio readers raise many kinds of error
            raise ValueError(f"could not read mesh {str(path)!r}: {exc}") from exc
    complaint = f": {str(caught[0].message).splitlines()[0]}" if caught else ""
    # VTK's filters (combine, the surface filter) trust the cells: a bad index crashes them or reads garbage
    _check_connectivity(data, f"mesh {str(path)!r}")
    if isinstance(data, pv.MultiBlock):
        data = data.combine()
    if data is None or data.n_points == 0:
        raise ValueError(f"mesh {str(path)!r} holds no points (empty or corrupt file){complaint}")
    if isinstance(data, pv.ImageData) and data.dimensions[2] == 1:
        _check_height_field(data, f"height field {str(path)!r}")
        return data
    if isinstance(data, pv.ImageData):  # a volume of voxels: its boundary is a box, not the object's surface
        nx, ny, nz = data.dimensions
        raise ValueError(f"{str(path)!r} is a 3D image ({nx} x {ny} x {nz} points), neither a surface nor a height "
                         f"field: extract the object's surface first (for instance image.contour([level]))")
    if not isinstance(data, pv.PolyData):  # an unstructured or structured grid: its boundary surface
        from vtkmodules.vtkFiltersGeometry import vtkDataSetSurfaceFilter

        surface = vtkDataSetSurfaceFilter()
        surface.SetInputData(data)
        surface.Update()
        data = pv.wrap(surface.GetOutput())
    if isinstance(data, pv.PolyData) and not (data.GetNumberOfPolys() or data.GetNumberOfStrips()
                                              or data.GetNumberOfLines()):
        # points and no faces: a scan as points
        if not np.all(np.isfinite(data.points)):
            raise ValueError(f"point cloud {str(path)!r} has NaN or infinite point coordinates")
        normals = data.point_data["Normals"] if "Normals" in data.point_data else None
        return _mesh_cloud(path, points.Cloud(np.asarray(data.points), normals), method or points.METHOD)
    if data.n_cells == 0:
        raise ValueError(f"mesh {str(path)!r} holds no cells (empty or corrupt file){complaint}")
    check_cells(data, f"mesh {str(path)!r}")
    if not np.all(np.isfinite(data.points)):
        raise ValueError(f"mesh {str(path)!r} has NaN or infinite point coordinates")
    if merge:
        data = merge_coincident_points(data)
        if data.n_cells == 0:  # every face had a repeated corner once its coincident points were one
            raise ValueError(f"mesh {str(path)!r} has no face of three distinct points: all are degenerate")
    data = _without_stray_cells(data, f"mesh {str(path)!r}")
    for warning in caught:
        if "InformationKey" in str(warning.message):
            continue  # VTK's XML reader on an array's stored range (a NaN or a huge value): no defect of the data
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    return data
