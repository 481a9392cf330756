"""Read the files people have: scanned meshes and elevation rasters.

``read`` returns a ``pyvista.PolyData`` for a mesh (to pass to
:func:`pvrelief.decompose`) and a height-field ``pyvista.ImageData`` (built by
:func:`pvrelief.height_field`) for a raster.
"""

from __future__ import annotations

import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pyvista as pv

from pvrelief._validate import check_cells
from pvrelief.decompose import height_field
from pvrelief.ply import read_ply

RASTER_SUFFIXES = (".npy", ".npz", ".tif", ".tiff", ".png")

_PIXEL_SCALE_TAG = 33550  # GeoTIFF ModelPixelScaleTag: (sx, sy, sz)
_NODATA_TAG = 42113  # GDAL_NODATA: the nodata value as ASCII text


def read(
    path, *, spacing=None, nodata=None, base_scale=None, vertical_exaggeration=1.0
) -> pv.PolyData | pv.ImageData:
    """Read a mesh or an elevation raster.

    Parameters
    ----------
    path : str or os.PathLike
        The file. The format follows its suffix (case-insensitive):

        - rasters: ``.npy``; ``.npz`` (the array named ``elevation`` if present,
          else the first; cell size from ``dx``/``dy``, converted from degrees to
          metres when ``xmin``/``xmax``/``ymin``/``ymax`` are longitudes and
          latitudes, as in matplotlib's sample DEM); ``.tif`` / ``.tiff`` (first page, through tifffile;
          GeoTIFF cell size from ``ModelPixelScaleTag`` and missing value from
          ``GDAL_NODATA`` when present); ``.png`` (8- or 16-bit grey, through
          scikit-image);
        - meshes: every other format :func:`pyvista.read` knows, for instance
          ``.obj``, ``.stl``, ``.vtp``, ``.vtk``, and ``.ply`` (through
          :func:`pvrelief.ply.read_ply`, which checks the file against its
          header first). Points with the same coordinates are merged
          (:func:`merge_coincident_points`: textured OBJ files split them) and
          cells referring to missing points are refused. A ``.vti`` holding a
          2D grid (a saved height field) is returned as it is.
    spacing : float or tuple of float, optional
        Raster only: the cell size ``(dx, dy)``, overriding the file's
        (GeoTIFF ``ModelPixelScaleTag``, ``.npz`` ``dx``/``dy``; 1 for other rasters).
    nodata : float, optional
        Raster only: the missing value, overriding the file's (GeoTIFF
        ``GDAL_NODATA``). Non-finite cells are always missing.
    base_scale, vertical_exaggeration
        Raster only: passed to :func:`pvrelief.height_field`.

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
        format, or holds no surface or no 2D raster; if an option is out of
        range, or a raster option is given for a mesh.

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
    try:
        path = Path(os.fspath(path))
    except TypeError:
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
    if not path.exists():
        raise ValueError(f"path {str(path)!r}: no such file")
    if not path.is_file():
        raise ValueError(f"path {str(path)!r} is not a file")
    if path.stat().st_size == 0:
        raise ValueError(f"path {str(path)!r} is an empty file")
    options = {"base_scale": base_scale, "vertical_exaggeration": vertical_exaggeration}
    suffix = path.suffix.lower()
    if suffix in RASTER_SUFFIXES:
        # Check the options first, with height_field's own messages, before blaming the file.
        probe = np.array([[0.0, 1.0], [0.0, 1.0]])  # two values: one of them is not nodata
        height_field(probe, spacing=1.0 if spacing is None else spacing, nodata=nodata, **options)
        return _read_raster(path, suffix, spacing, nodata, options)
    given = [name for name, value in [("spacing", spacing), ("nodata", nodata), ("base_scale", base_scale)]
             if value is not None]
    if vertical_exaggeration != 1.0:
        given.append("vertical_exaggeration")
    if given:
        names = ", ".join(given)
        raise ValueError(f"{names}: raster options, but {str(path)!r} is a mesh (see decompose(mesh, scale=...))")
    return _read_mesh(path, suffix)


def _degree_lengths(latitude_degrees: float) -> tuple[float, float]:
    """Metres on the ground of one degree of longitude and of latitude (WGS84) at a latitude."""
    lat = np.radians(latitude_degrees)
    metres_lon = 111412.84 * np.cos(lat) - 93.5 * np.cos(3 * lat) + 0.118 * np.cos(5 * lat)
    metres_lat = 111132.954 - 559.822 * np.cos(2 * lat) + 1.175 * np.cos(4 * lat)
    return float(metres_lon), float(metres_lat)


def _npz_spacing(archive):
    """Cell size of an archive in matplotlib's DEM layout (``dx``, ``dy``, bounds), else 1.

    Bounds that are longitudes and latitudes make ``dx``/``dy`` degrees: they are
    turned into metres at the mean latitude, so that heights in metres keep their
    true proportion to the ground.
    """
    if not {"dx", "dy"} <= set(archive.files):
        return 1.0
    dx, dy = abs(float(archive["dx"])), abs(float(archive["dy"]))
    bounds = {key: float(archive[key]) for key in ("xmin", "xmax", "ymin", "ymax") if key in archive.files}
    if len(bounds) == 4 and max(abs(bounds["xmin"]), abs(bounds["xmax"])) <= 180 \
            and max(abs(bounds["ymin"]), abs(bounds["ymax"])) <= 90 and max(dx, dy) < 0.1:
        metres_lon, metres_lat = _degree_lengths(0.5 * (bounds["ymin"] + bounds["ymax"]))
        dx, dy = dx * metres_lon, dy * metres_lat
    return (dx, dy)


def _read_raster(path: Path, suffix: str, spacing, nodata, options) -> pv.ImageData:
    file_spacing, file_nodata = 1.0, None
    try:
        if suffix == ".npy":
            elevation = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(path, allow_pickle=False) as archive:
                if not archive.files:
                    raise ValueError("the archive holds no array")
                name = "elevation" if "elevation" in archive.files else archive.files[0]
                elevation = archive[name]
                file_spacing = _npz_spacing(archive)
        elif suffix in (".tif", ".tiff"):
            elevation, file_spacing, file_nodata = _read_tiff(path)
        else:
            elevation = _read_png(path)
    except (OSError, EOFError, ValueError, zipfile.BadZipFile, KeyError, RuntimeError) as exc:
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
    try:
        return height_field(elevation[::-1], spacing=spacing, nodata=nodata, **options)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"raster {str(path)!r}: {exc}") from exc


def _read_tiff(path: Path):
    import tifffile

    with tifffile.TiffFile(path) as tif:
        if not tif.pages:
            raise ValueError("the TIFF has no image")
        page = tif.pages[0]
        spacing, nodata = _tiff_georeference(page)
        return page.asarray(), spacing, nodata


def _tiff_georeference(page):
    """Cell size ``(dx, dy)`` (GeoTIFF ``ModelPixelScaleTag``, else 1) and nodata value (``GDAL_NODATA``, else None)."""
    spacing, nodata = 1.0, None
    scale_tag = page.tags.get(_PIXEL_SCALE_TAG)
    if scale_tag is not None:
        sx, sy = (abs(float(v)) for v in scale_tag.value[:2])
        if sx > 0 and sy > 0:
            spacing = (sx, sy)
    nodata_tag = page.tags.get(_NODATA_TAG)
    if nodata_tag is not None:
        text = str(nodata_tag.value).strip().strip("\x00")
        nodata = float(text) if text else None
    return spacing, nodata


def _read_png(path: Path) -> np.ndarray:
    import skimage.io

    with open(path, "rb") as stream:
        if stream.read(8) != b"\x89PNG\r\n\x1a\n":
            raise ValueError("not a PNG file (bad signature)")
    image = skimage.io.imread(path)
    if image.ndim == 3:
        # Grey stored as RGB(A): equal colour channels carry one height.
        colour = image[..., :3] if image.shape[2] >= 3 else image[..., :1]
        if not np.all(colour == colour[..., :1]):
            raise ValueError("it is a colour image, not a grey heightmap")
        image = colour[..., 0]
    return image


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
    if len(np.unique(points, axis=0)) == len(points):
        return mesh
    merged = mesh.clean(tolerance=0.0, lines_to_points=False, polys_to_lines=False, strips_to_polys=False,
                        progress_bar=False)
    return merged


def _read_mesh(path: Path, suffix: str) -> pv.PolyData | pv.ImageData:
    from pyvista.core.utilities.reader import CLASS_READERS

    if suffix not in CLASS_READERS and not path.name.lower().endswith(".nii.gz"):
        raster = ", ".join(RASTER_SUFFIXES)
        raise ValueError(
            f"path {str(path)!r}: unknown format {suffix or '(no suffix)'!r}; expected a raster ({raster}) "
            "or a mesh format pyvista.read knows (.ply, .obj, .stl, .vtp, .vtk, ...)"
        )
    # VTK readers report a corrupt file as a warning and return an empty dataset:
    # hold the warnings back, to put them in the error or let them out on success.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # VTK's PLY reader crashes on damaged files: ours checks them first
            data = read_ply(path) if suffix == ".ply" else pv.read(path)
        except ValueError:
            raise
        except Exception as exc:  # VTK and meshio readers raise many kinds of error
            raise ValueError(f"could not read mesh {str(path)!r}: {exc}") from exc
    complaint = f": {str(caught[0].message).splitlines()[0]}" if caught else ""
    if isinstance(data, pv.MultiBlock):
        data = data.combine()
    if data is None or data.n_points == 0:
        raise ValueError(f"mesh {str(path)!r} holds no points (empty or corrupt file){complaint}")
    if isinstance(data, pv.ImageData) and data.dimensions[2] == 1:
        return data
    if not isinstance(data, pv.PolyData):
        from vtkmodules.vtkFiltersGeometry import vtkDataSetSurfaceFilter

        surface = vtkDataSetSurfaceFilter()
        surface.SetInputData(data)
        surface.Update()
        data = pv.wrap(surface.GetOutput())
    if data.n_cells == 0:
        raise ValueError(f"mesh {str(path)!r} holds no cells (empty or corrupt file){complaint}")
    check_cells(data, f"mesh {str(path)!r}")
    data = merge_coincident_points(data)
    for warning in caught:
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    return data
