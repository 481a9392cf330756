"""LiDAR point clouds (LAS, and LAZ through lazrs) gridded to a height field.

The gridding is the usual one of DEM production from classified point clouds:

1. the ground points are kept: ASPRS class 2 when the file has any, else every
   point (``classes`` chooses otherwise);
2. the cell size is the one given, else ``sqrt(2 / density)`` rounded to two
   significant digits, with the density the points per unit area of the
   points' bounding box: about two points per cell;
3. each cell takes the **mean height of its points** (the cells are aligned
   to multiples of the cell size, as tiles of a national grid are);
4. empty cells in holes at most ``max_hole`` cells across are filled by
   **harmonic (Laplace) interpolation** from the cells around them (exact on
   planes, smooth elsewhere); larger holes (water, buildings removed from the
   ground class, the area outside the survey) stay nodata.

The file's CRS (its WKT or GeoTIFF-keys VLR) is kept. Heights are taken in the
unit of the coordinates, as LAS files store them.

Files of more than :data:`STREAM_POINTS` points, folders of tiles and lists
of files (one mosaic) are gridded the same way without holding their points
(:mod:`pvrelief.lidar_stream`).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from pvrelief._validate import check_allocation
from pvrelief.raster.georeference import Georeference, RasterInfo

#: ASPRS class of ground points.
GROUND = 2
#: Default largest hole (cells across) filled by interpolation.
MAX_HOLE = 4
_CHUNK = 2_000_000  # points read at a time
# The gridding's arrays per cell: counts, sums and means (8 bytes each), the hole labels and masks.
_BYTES_PER_CELL = 40


def _check_classes(classes):
    if classes is None or (isinstance(classes, str) and classes in ("auto", "all")):
        return "auto" if classes is None else classes
    if isinstance(classes, numbers.Integral) and not isinstance(classes, bool):
        classes = (classes,)
    try:
        values = tuple(int(c) for c in classes)
    except (TypeError, ValueError):
        raise TypeError(f"classes must be 'auto', 'all' or a sequence of ASPRS class numbers, got {classes!r}") \
            from None
    if not values or any(c < 0 or c > 255 for c in values):
        raise ValueError(f"classes must be ASPRS class numbers 0-255, got {classes!r}")
    return values


def read_points(path, *, classes="auto"):
    """Read the points of a LAS/LAZ file: ``(x, y, z, crs_wkt_or_None, description)``.

    ``classes``: ``"auto"`` (ground, class 2, when any point has it, else all),
    ``"all"``, or a sequence of ASPRS class numbers. ``description`` says which
    points were kept, for messages.
    """
    import laspy

    classes = _check_classes(classes)
    name = str(path)
    try:
        reader = laspy.open(path)
    except (laspy.LaspyException, OSError, ValueError) as error:
        raise ValueError(f"could not read point cloud {name!r}: {error}") from None
    with reader:
        header = reader.header
        if header.point_count == 0:
            raise ValueError(f"point cloud {name!r} holds no points")
        try:
            crs = header.parse_crs()
        except Exception as error:  # pyproj's and laspy's errors on a bad CRS record vary
            raise ValueError(f"point cloud {name!r}: unknown CRS ({' '.join(str(error).split())})") from None
        xs, ys, zs, cs = [], [], [], []
        try:
            for chunk in reader.chunk_iterator(_CHUNK):
                xs.append(np.asarray(chunk.x, dtype=np.float64))
                ys.append(np.asarray(chunk.y, dtype=np.float64))
                zs.append(np.asarray(chunk.z, dtype=np.float64))
                cs.append(np.asarray(chunk.classification, dtype=np.uint8))
        except (laspy.LaspyException, OSError, ValueError, RuntimeError) as error:
            raise ValueError(f"could not read point cloud {name!r}: {error} (truncated or corrupt point "
                             "records)") from None
    read = sum(len(a) for a in xs)
    if read < header.point_count:  # laspy stops at the end of the file
        raise ValueError(f"point cloud {name!r} holds {read:,} point records, fewer than its header's "
                         f"{header.point_count:,} (truncated file)")
    x, y, z, cls = (np.concatenate(a) for a in (xs, ys, zs, cs))
    if classes == "auto":
        ground = cls == GROUND
        if ground.any():
            keep, what = ground, f"{int(ground.sum()):,} ground points (class 2) of {len(x):,}"
        else:
            keep, what = None, f"all {len(x):,} points (none classified ground)"
    elif classes == "all":
        keep, what = None, f"all {len(x):,} points"
    else:
        keep = np.isin(cls, classes)
        what = f"{int(keep.sum()):,} points of class {', '.join(map(str, classes))} of {len(x):,}"
        if not keep.any():
            raise ValueError(f"point cloud {name!r} has no point of class {', '.join(map(str, classes))}")
    if keep is not None:
        x, y, z = x[keep], y[keep], z[keep]
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
        raise ValueError(f"point cloud {name!r} has non-finite coordinates")
    if crs is not None and crs.is_geographic:
        raise ValueError(f"point cloud {name!r} is in degrees ({crs.name}); reproject it to a projected CRS "
                         "(metres or feet) first")
    return x, y, z, (None if crs is None else crs.to_wkt()), what


def default_cell_size(x, y) -> float:
    """``sqrt(2 / density)`` to two significant digits: about two points per cell."""
    return density_cell_size(len(x), float(x.min()), float(x.max()), float(y.min()), float(y.max()))


def density_cell_size(n, xmin, xmax, ymin, ymax) -> float:
    """:func:`default_cell_size` of ``n`` points within these bounds."""
    area = float(xmax - xmin) * float(ymax - ymin)
    if not area > 0:
        raise ValueError("the points lie on a line or a point: no area to grid")
    cell = np.sqrt(2.0 * area / n)
    return float(f"{cell:.2g}")


def grid_points(x, y, z, *, cell_size=None, max_hole=MAX_HOLE):
    """Grid points to north-up elevations: mean per cell, small holes filled (see the module docstring).

    Returns
    -------
    elevation : numpy.ndarray
        ``(rows, cols)`` float64, row 0 the north, NaN on the cells left without data.
    transform : tuple of float
        GDAL's affine ``(cell, 0, west, 0, -cell, north)``.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.lidar import grid_points
    >>> rng = np.random.default_rng(0)
    >>> x, y = rng.uniform(0, 10, 2000), rng.uniform(0, 10, 2000)
    >>> elevation, transform = grid_points(x, y, 0.5 * x + 2.0, cell_size=0.5)
    >>> elevation.shape, transform
    ((20, 20), (0.5, 0.0, 0.0, 0.0, -0.5, 10.0))
    """
    max_hole = check_max_hole(max_hole)
    if cell_size is None:
        cell_size = default_cell_size(x, y)
    frame = grid_frame(float(x.min()), float(x.max()), float(y.min()), float(y.max()), cell_size)
    check_allocation(frame.rows * frame.cols * _BYTES_PER_CELL,
                     f"cell_size {frame.cell:g}: gridding {frame.cols} x {frame.rows} cells")
    row, col = frame.indices(x, y)
    index = row * frame.cols + col
    count = np.bincount(index, minlength=frame.rows * frame.cols)
    total = np.bincount(index, weights=z, minlength=frame.rows * frame.cols)
    with np.errstate(invalid="ignore", divide="ignore"):
        elevation = (total / count).reshape(frame.rows, frame.cols)
    return fill_holes(elevation, max_hole), frame.transform


def check_max_hole(max_hole) -> int:
    """``max_hole`` as an ``int`` >= 0, else ``ValueError``."""
    if isinstance(max_hole, bool) or not isinstance(max_hole, numbers.Integral) or max_hole < 0:
        raise ValueError(f"max_hole must be an integer >= 0, got {max_hole!r}")
    return int(max_hole)


#: The most cells a grid held in memory may have.
MAX_CELLS = 2**31


@dataclass(frozen=True)
class GridFrame:
    """Where the cells of a gridding lie: square cells of ``cell``, aligned to its multiples, row 0 the north.

    The cell of a point is given by :meth:`indices`, the one formula of every gridding (in memory and by
    tiles), so that a point falls in the same cell whichever way the grid is made.
    """

    cell: float
    west: float
    north: float
    rows: int
    cols: int

    @property
    def transform(self) -> tuple:
        """GDAL's affine ``(cell, 0, west, 0, -cell, north)``."""
        return (self.cell, 0.0, self.west, 0.0, -self.cell, self.north)

    def indices(self, x, y):
        """``(row, col)`` (int64 arrays) of the cells of the points ``(x, y)``."""
        col = np.clip(((x - self.west) / self.cell).astype(np.int64), 0, self.cols - 1)
        row = np.clip(((self.north - y) / self.cell).astype(np.int64), 0, self.rows - 1)
        return row, col


def grid_frame(xmin, xmax, ymin, ymax, cell_size, *, max_cells=MAX_CELLS) -> GridFrame:
    """The :class:`GridFrame` of points within these bounds, with cells of ``cell_size``; checked.

    Examples
    --------
    >>> from pvrelief.lidar import grid_frame
    >>> grid_frame(0.2, 9.9, 0.1, 9.7, 0.5)
    GridFrame(cell=0.5, west=0.0, north=10.0, rows=20, cols=20)
    """
    cell = float(cell_size)
    if not (np.isfinite(cell) and cell > 0):
        raise ValueError(f"cell_size must be positive and finite, got {cell_size!r}")
    west = float(np.floor(xmin / cell) * cell)
    north = float((np.floor(ymax / cell) + 1) * cell)
    cols = int(np.floor((xmax - west) / cell)) + 1
    rows = int(np.floor((north - ymin) / cell)) + 1
    if rows < 2 or cols < 2:
        raise ValueError(f"cell_size {cell:g} leaves fewer than 2 x 2 cells; choose a smaller one")
    if rows * cols > max_cells:
        raise ValueError(f"cell_size {cell:g} gives {rows} x {cols} cells; choose a larger one")
    return GridFrame(cell, west, north, rows, cols)


def hole_reach(max_hole) -> int:
    """How far (cells) a cell of a small hole may lie from data: a hole is wider than ``max_hole`` beyond it."""
    return int(np.ceil(max_hole / 2))


def far_cells(empty, max_hole):
    """The empty cells farther than :func:`hole_reach` from data (beyond the grid counts as empty)."""
    from scipy import ndimage

    return ndimage.binary_erosion(empty, structure=np.ones((3, 3), bool), iterations=hole_reach(max_hole),
                                  border_value=1)


def fill_holes(elevation, max_hole=MAX_HOLE):
    """``elevation`` (NaN on empty cells) with its holes of at most ``max_hole`` cells across filled.

    A hole is a 4-connected set of empty cells; it is wider than ``max_hole``
    (and stays NaN) where some cell of it lies more than ``max_hole / 2``
    cells from data. The others are filled by harmonic interpolation.
    """
    from scipy import ndimage

    empty = np.isnan(elevation)
    if not empty.any() or max_hole == 0:
        return elevation
    labels, n = ndimage.label(empty)
    far = far_cells(empty, max_hole)
    large = np.zeros(n + 1, dtype=bool)
    large[np.unique(labels[far])] = True
    small = empty & ~large[labels]
    if small.any():
        elevation = _harmonic_fill(elevation, small)
    return elevation


def _harmonic_fill(values, unknown):
    """Fill ``unknown`` cells with the discrete harmonic interpolant of the known ones (grid edges free)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    rows, cols = values.shape
    where = np.flatnonzero(unknown.ravel())
    number = np.full(values.size, -1, dtype=np.int64)
    number[where] = np.arange(len(where))
    r, c = np.divmod(where, cols)
    diag = np.zeros(len(where))
    rhs = np.zeros(len(where))
    i_s, j_s = [], []
    flat = values.ravel()
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        rr, cc = r + dr, c + dc
        inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        neighbour = np.where(inside, rr * cols + cc, 0)
        diag += inside
        other = number[neighbour]
        link = inside & (other >= 0)
        i_s.append(np.flatnonzero(link))
        j_s.append(other[link])
        known = inside & (other < 0)
        rhs[known] += flat[neighbour[known]]
    i, j = np.concatenate(i_s), np.concatenate(j_s)
    filled = flat.copy()
    # a cell with no unknown neighbour (most holes of a sparse cloud are single cells) is the mean of its
    # neighbours: its equation alone; the others are solved together
    linked = np.zeros(len(where), dtype=bool)
    linked[i] = True
    filled[where[~linked]] = rhs[~linked] / diag[~linked]
    if linked.any():
        sub = np.flatnonzero(linked)
        renumber = np.full(len(where), -1, dtype=np.int64)
        renumber[sub] = np.arange(len(sub))
        i, j, n = renumber[i], renumber[j], len(sub)
        matrix = sp.csr_matrix((np.concatenate([diag[sub], -np.ones(len(i))]),
                                (np.concatenate([np.arange(n), i]), np.concatenate([np.arange(n), j]))), shape=(n, n))
        filled[where[sub]] = spsolve(matrix, rhs[sub])
    return filled.reshape(rows, cols)


#: Files of more points than this are gridded by streaming (:mod:`pvrelief.lidar_stream`), not held in memory.
STREAM_POINTS = 4_000_000


def read_lidar(path, *, cell_size=None, classes="auto", max_hole=MAX_HOLE):
    """Grid a LAS/LAZ file: ``(elevation north up with NaN holes, (cell, cell), Georeference, description)``.

    ``path`` may also be a folder of tiles or a list of files, gridded as one
    mosaic (:func:`pvrelief.lidar_stream.grid_to_array`), as is a file of more
    than :data:`STREAM_POINTS` points: their points are streamed into the
    grid, never held in memory.
    """
    from pvrelief import lidar_stream

    if lidar_stream.is_mosaic(path) or _point_count(path) > STREAM_POINTS:
        check_cell_size(cell_size)
        elevation, gridded = lidar_stream.grid_to_array(path, cell_size=cell_size, classes=classes,
                                                        max_hole=max_hole, run=lidar_stream.run_on_threads())
        cell = gridded.frame.cell
        return (elevation, (cell, cell), Georeference(gridded.crs, gridded.frame.transform, None, None),
                gridded.description)
    x, y, z, crs, what = read_points(path, classes=classes)
    try:
        elevation, transform = grid_points(x, y, z, cell_size=cell_size, max_hole=max_hole)
    except ValueError as error:
        raise ValueError(f"point cloud {str(path)!r}: {error}") from None
    cell = transform[0]
    description = f"{what} gridded to {elevation.shape[1]} x {elevation.shape[0]} cells of {cell:g}"
    return elevation, (cell, cell), Georeference(crs, transform, None, None), description


def check_cell_size(cell_size):
    """``cell_size`` (``None``: from the density) checked: positive and finite, else ``ValueError``."""
    if cell_size is None:
        return None
    try:
        cell = float(cell_size)
    except (TypeError, ValueError):
        raise ValueError(f"cell_size must be positive and finite, got {cell_size!r}") from None
    if not (np.isfinite(cell) and cell > 0):
        raise ValueError(f"cell_size must be positive and finite, got {cell_size!r}")
    return cell


def _point_count(path) -> int:
    """The points a LAS/LAZ header counts (0 if it cannot be read: :func:`read_points` says why)."""
    import laspy

    try:
        with laspy.open(path) as reader:
            return int(reader.header.point_count)
    except Exception:  # noqa: BLE001 - read_points reports the file's trouble in its own words
        return 0


def read_lidar_grid(path, *, spacing=None, classes="auto", max_hole=None):
    """Grid a LAS/LAZ file as :func:`pvrelief.read` does: ``(elevation, (cell, cell), nodata, Georeference)``.

    ``spacing``, if given, is the cell size: one value, or two equal ones
    (the grid's cells are square); ``nodata`` is NaN where holes stay.
    """
    if spacing is not None:
        pair = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (2,))
        if pair[0] != pair[1]:
            raise ValueError(f"spacing: a point cloud is gridded to square cells, got {spacing!r}")
        spacing = float(pair[0])
    elevation, cell, georeference, _ = read_lidar(
        path, cell_size=spacing, classes=classes, max_hole=MAX_HOLE if max_hole is None else max_hole)
    return elevation, cell, float("nan") if np.isnan(elevation).any() else None, georeference


def open_lidar_cells(path, *, spacing=None, **options):
    """Grid a LAS/LAZ file in memory for :func:`pvrelief.tiled.open_raster_source`: ``(cells, RasterInfo, flips)``.

    ``spacing``: the cell size (its first value); ``options``: ``classes``,
    ``max_hole`` of :func:`read_lidar`.
    """
    cell = None if spacing is None else float(np.ravel(spacing)[0])
    elevation, cell, geo, _ = read_lidar(path, cell_size=cell, **options)
    nodata = float("nan") if np.isnan(elevation).any() else None
    return elevation, RasterInfo(cell, nodata, geo), (False, False)
