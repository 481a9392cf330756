"""LiDAR beyond memory: point clouds of any size, and mosaics of tiles, streamed into the grid tile by tile.

The gridding of :mod:`pvrelief.lidar` (the same ground selection, cell size,
mean per cell and hole filling) for a LAS/LAZ file larger than memory (a COPC
file is a LAZ 1.4 and is read as one), a folder of tiles or a list of them,
gridded as one mosaic of all their points: a cell on the border of two tiles
takes the mean of the points of both, so there is no seam. Memory is bounded
by the chunk of points read at a time and by the grid's tiles, not by the
number of points:

1. **survey**: every file's header (points, bounds, CRS: one CRS for all),
   before any point is read;
2. **sort**, the one pass over the points (laspy's chunked reading, in parts
   of at most :data:`POINTS_PER_PART` points): each part keeps the points of
   the classes that may be gridded, as their integer coordinates, sorted by
   spatial block into one scratch file, and counts them and their bounds per
   class (ground, or not);
3. **grid**: the cell size and the grid's corner follow from those counts and
   bounds as in :func:`pvrelief.lidar.grid_points`; each tile of the grid
   reads the blocks over it and takes the mean height of its cells' points,
   every point placed by the one formula of :meth:`pvrelief.lidar.GridFrame.indices`;
4. **holes**: the empty cells of each tile are labelled (4-connected) and the
   labels joined across tile edges, so that a hole is small or large as a
   whole, as on the whole grid; a tile's small holes are filled by the
   harmonic interpolant over the tile and a halo of :func:`fill_halo` cells
   (across a hole at most ``max_hole`` cells wide, the pull of cells beyond
   the halo is below float64 rounding).

The steps run as tasks: in this process (:func:`grid_to_array`, the grid held
in memory, for ``pvrelief.read``, ``render`` and ``analyze``), or on threads
or the current Dask scheduler (:func:`grid_to_zarr`, the DEM written tile by
tile to a Zarr store, for ``render-raster``): on a ``dask.distributed``
cluster each worker sorts its parts and grids its own tiles. The scratch files
(12 bytes per point, and 12 bytes per cell) lie in a temporary folder, beside
the DEM for :func:`grid_to_zarr` (the workers must see it), and are removed at
the end.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvrelief import lidar

__all__ = ["POINTS_PER_PART", "Survey", "fill_halo", "grid_to_array", "grid_to_zarr", "point_cloud_files",
           "survey"]

#: Suffixes of the point clouds of a mosaic.
SUFFIXES = (".las", ".laz")
#: Points read and sorted by one task at most (a part of a file).
POINTS_PER_PART = 4_000_000
#: Points read at a time (laspy's chunks).
CHUNK_POINTS = 1_000_000
#: Tile size of the grid held in memory (:func:`grid_to_array`).
MEMORY_TILE = 1024
# The blocks the points are sorted into: about an eighth of a tile's side (a tile reads about 1.3 times its points).
_BLOCKS_PER_TILE = 8
_MAX_BLOCKS = 1 << 22
# A point's integer coordinates, as the file stores them: X, Y, Z, int32.
_POINT_BYTES = 12
# The groups of classes the points are sorted into, by the ``classes`` asked for.
_STREAMS = {"auto": ("ground", "other"), "all": ("all",)}
# The most cells of a grid written to disk.
MAX_FILE_CELLS = 2**40


def fill_halo(max_hole) -> int:
    """Cells around a tile whose holes are filled with the tile's: ``12 (max_hole + 1)``.

    A small hole is at most ``max_hole`` cells across; along it, the harmonic
    interpolant forgets what lies ``d`` cells away about as ``0.55**d`` (4
    cells across; slower for wider holes, whence the factor): beyond the halo
    its pull is below float64 rounding.
    """
    return 12 * (int(max_hole) + 1)


# -- the files --------------------------------------------------------------------------------


def _is_zarr_store(path: Path) -> bool:
    return path.suffix.lower() == ".zarr" or any((path / name).exists() for name in ("zarr.json", ".zgroup",
                                                                                      ".zarray"))


def is_mosaic(inputs) -> bool:
    """Whether ``inputs`` name several point clouds: a list or tuple of paths, or a folder that is no Zarr store."""
    if isinstance(inputs, (list, tuple)):
        return True
    try:
        path = Path(os.fspath(inputs))
    except TypeError:
        return False
    return path.is_dir() and not _is_zarr_store(path)


def point_cloud_files(inputs) -> list[Path]:
    """The point clouds that ``inputs`` name: a path, a folder of ``.las``/``.laz`` tiles, or a list of either.

    A folder's ``.las`` and ``.laz`` files are taken (sorted; hidden files and
    files of suffixes pvrelief does not read, such as ``.lax`` indexes or
    ``.prj`` and ``.txt`` notes, are left alone). ``ValueError`` for a missing
    path, an empty list, a folder without point clouds or holding other inputs
    (rasters, meshes), a file that is not ``.las``/``.laz``, or a file named twice.

    Examples
    --------
    >>> import os, tempfile
    >>> from pvrelief.lidar_stream import point_cloud_files
    >>> folder = tempfile.mkdtemp()
    >>> for name in ("b.laz", "a.las", "a.lax", "notes.txt"):
    ...     open(os.path.join(folder, name), "wb").close()
    >>> [p.name for p in point_cloud_files(folder)]
    ['a.las', 'b.laz']
    """
    from pvrelief.io import readable_suffixes

    items = list(inputs) if isinstance(inputs, (list, tuple)) else [inputs]
    if not items:
        raise ValueError("no point cloud given: expected .las/.laz files or folders of them")
    files = []
    for item in items:
        try:
            path = Path(os.fspath(item))
        except TypeError:
            raise TypeError(f"point clouds must be paths (str or os.PathLike), got {type(item).__name__}") from None
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.is_file() and not p.name.startswith("."))
            clouds = [p for p in found if p.suffix.lower() in SUFFIXES]
            others = [p.name for p in found if p.suffix.lower() not in SUFFIXES
                      and p.suffix.lower() in readable_suffixes()]
            if not clouds:
                held = f"it holds {_names(p.name for p in found)}" if found else "it is empty"
                raise ValueError(f"folder {str(path)!r} holds no .las/.laz point cloud ({held})")
            if others:
                raise ValueError(f"folder {str(path)!r} holds other inputs than point clouds ({_names(others)}): "
                                 "a mosaic is made of .las/.laz tiles only")
            files += clouds
        elif not path.exists():
            raise ValueError(f"point cloud {str(path)!r}: no such file or folder")
        elif path.suffix.lower() not in SUFFIXES:
            raise ValueError(f"{str(path)!r} is not a .las/.laz point cloud: a mosaic is made of .las/.laz tiles "
                             "only")
        else:
            files.append(path)
    seen = {}
    for path in files:
        key = path.resolve()
        if key in seen:
            raise ValueError(f"point cloud {str(path)!r} is given twice (as {str(seen[key])!r}): its points would "
                             "count twice")
        seen[key] = path
    return files


def _names(names, most=4) -> str:
    names = list(names)
    shown = ", ".join(names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")


@dataclass(frozen=True)
class CloudFile:
    """What the header of a point cloud says: its points, bounds, scales and offsets."""

    path: str
    points: int
    mins: tuple
    maxs: tuple
    scales: tuple
    offsets: tuple


@dataclass(frozen=True)
class Survey:
    """The point clouds of a gridding, their headers read (:func:`survey`).

    Attributes
    ----------
    files : tuple of CloudFile
        The files holding points, in order.
    crs : str or None
        Their CRS, as WKT (one for all).
    classes : "auto", "all" or tuple of int
        The classes asked for (checked).
    name : str
        What messages call them: the path, or ``"N point clouds (first, ...)"``.
    """

    files: tuple
    crs: str | None
    classes: object
    name: str

    @property
    def points(self) -> int:
        """The points of every file, as their headers count them."""
        return sum(f.points for f in self.files)

    @property
    def streams(self) -> tuple:
        return _STREAMS.get(self.classes, ("kept",)) if isinstance(self.classes, str) else ("kept",)


def survey(inputs, *, classes="auto") -> Survey:
    """Read the headers of the point clouds ``inputs`` names (:func:`point_cloud_files`); check them.

    ``ValueError`` naming the file for a file laspy cannot open, a single
    file without points, a CRS that is unknown, geographic (degrees) or not
    that of the other files (a mosaic is in one CRS). A file of a mosaic
    without points is left out with a warning.

    Examples
    --------
    >>> import os, tempfile
    >>> import laspy, numpy as np
    >>> from pvrelief.lidar_stream import survey
    >>> path = os.path.join(tempfile.mkdtemp(), "tile.las")
    >>> cloud = laspy.LasData(laspy.LasHeader(point_format=6, version="1.4"))
    >>> cloud.x, cloud.y, cloud.z = np.arange(10.0), np.arange(10.0), np.zeros(10)
    >>> cloud.write(path)
    >>> found = survey(path)
    >>> found.points, found.crs is None, found.streams
    (10, True, ('ground', 'other'))
    """
    import laspy

    classes = lidar._check_classes(classes)
    paths = point_cloud_files(inputs)
    mosaic = is_mosaic(inputs) or len(paths) > 1
    files, crs_of = [], []
    for path in paths:
        name = str(path)
        try:
            with laspy.open(path) as reader:
                header = reader.header
        except (laspy.LaspyException, OSError, ValueError, RuntimeError) as error:
            raise ValueError(f"could not read point cloud {name!r}: {' '.join(str(error).split())}") from None
        if header.point_count == 0:
            if not mosaic:
                raise ValueError(f"point cloud {name!r} holds no points")
            warnings.warn(f"point cloud {name!r} holds no points: left out of the mosaic", stacklevel=2)
            continue
        try:
            crs = header.parse_crs()
        except Exception as error:  # pyproj's and laspy's errors on a bad CRS record vary
            raise ValueError(f"point cloud {name!r}: unknown CRS ({' '.join(str(error).split())})") from None
        if crs is not None and crs.is_geographic:
            raise ValueError(f"point cloud {name!r} is in degrees ({crs.name}); reproject it to a projected CRS "
                             "(metres or feet) first")
        numbers = np.concatenate([header.scales, header.offsets])
        if not np.all(np.isfinite(numbers)) or not np.all(np.asarray(header.scales) != 0):
            raise ValueError(f"point cloud {name!r} has non-finite coordinates (scales {list(header.scales)}, "
                             f"offsets {list(header.offsets)})")
        files.append(CloudFile(name, int(header.point_count), tuple(map(float, header.mins)),
                               tuple(map(float, header.maxs)), tuple(header.scales), tuple(header.offsets)))
        crs_of.append((name, crs))
    if not files:
        raise ValueError(f"the point clouds {_names(str(p) for p in paths)} hold no points")
    first_name, first = crs_of[0]
    for name, crs in crs_of[1:]:
        same = (crs is None) == (first is None) and (crs is None or crs.equals(first, ignore_axis_order=True))
        if not same:
            raise ValueError(f"mixed CRS: {first_name!r} is in {_crs_name(first)}, {name!r} in {_crs_name(crs)}; "
                             "the tiles of a mosaic share one CRS (reproject them first)")
    label = files[0].path if len(paths) == 1 else f"{len(files)} point clouds ({_names([files[0].path], 1)}, ...)"
    return Survey(tuple(files), None if first is None else first.to_wkt(), classes, label)


def _crs_name(crs) -> str:
    if crs is None:
        return "no CRS"
    epsg = crs.to_epsg()
    return f"{crs.name} (EPSG:{epsg})" if epsg else crs.name


# -- the blocks the points are sorted into ------------------------------------------------------


@dataclass(frozen=True)
class Blocks:
    """Square blocks of ``side`` from ``(x0, y0)``, ``nx`` by ``ny`` (points beyond go to the edge blocks)."""

    x0: float
    y0: float
    side: float
    nx: int
    ny: int

    @property
    def count(self) -> int:
        return self.nx * self.ny

    def of(self, x, y):
        """The block number of each point."""
        bx, by = self.columns_rows(x, y)
        return by * self.nx + bx

    def columns_rows(self, x, y):
        """The block column and row of each point (int32)."""
        bx = np.clip(np.floor((x - self.x0) / self.side), 0, self.nx - 1).astype(np.int32)
        by = np.clip(np.floor((y - self.y0) / self.side), 0, self.ny - 1).astype(np.int32)
        return bx, by

    def span(self, lo, hi, origin, n, first, last):
        """The block numbers ``(i0, i1)`` along an axis over ``[lo, hi]`` (to the grid's end on its edges)."""
        slack = 1e-12 * (abs(lo) + abs(hi)) + 1e-9 * self.side  # the rounding of a point's coordinates
        i0 = 0 if first else int(np.clip(np.floor((lo - slack - origin) / self.side), 0, n - 1))
        i1 = n - 1 if last else int(np.clip(np.floor((hi + slack - origin) / self.side), 0, n - 1))
        return i0, i1


def _blocks(found: Survey, cell_size, tile) -> Blocks:
    mins = np.min([f.mins[:2] for f in found.files], axis=0)
    maxs = np.max([f.maxs[:2] for f in found.files], axis=0)
    extent = max(float(np.max(maxs - mins)), 1e-9)
    if cell_size is None:  # the smallest the cell may be: every point kept (the headers' bounds)
        area = sum(max(f.maxs[0] - f.mins[0], 0.0) * max(f.maxs[1] - f.mins[1], 0.0) for f in found.files)
        cell_size = math.sqrt(2.0 * area / found.points) if area > 0 else extent / 64
    side = max(float(cell_size) * tile / _BLOCKS_PER_TILE, extent / 4096, 1e-9)
    nx, ny = (max(1, math.ceil(float(maxs[k] - mins[k]) / side)) for k in (0, 1))
    while nx * ny > _MAX_BLOCKS:
        side *= 2
        nx, ny = (max(1, math.ceil(float(maxs[k] - mins[k]) / side)) for k in (0, 1))
    return Blocks(float(mins[0]), float(mins[1]), side, nx, ny)


# -- step 2: the points sorted by block, one part of a file per task ---------------------------------


@dataclass(frozen=True)
class _PartJob:
    path: str
    start: int
    count: int
    out: str
    classes: object
    streams: tuple
    blocks: Blocks
    local: tuple  # (bx0, bx1, by0, by1): the blocks under the file's header bounds


@dataclass
class _Part:
    """A sorted part: its scratch file, the runs of each key (stream, block), and per stream the points' bounds."""

    out: str
    scales: np.ndarray
    offsets: np.ndarray
    keys: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    stats: np.ndarray  # (streams, 5): count, xmin, xmax, ymin, ymax


def _raw_xyz(record) -> np.ndarray:
    """The ``(n, 3)`` int32 coordinates X, Y, Z as stored (the first 12 bytes of every LAS point record), a view."""
    fields = record.dtype.fields
    if [fields[axis][1] for axis in "XYZ"] != [0, 4, 8] or not record.flags.c_contiguous:
        return np.stack([record[axis] for axis in "XYZ"], axis=1).astype("<i4")
    return np.ndarray((len(record), 3), dtype="<i4", buffer=record, strides=(record.itemsize, 4))


def _bounds(x, y):
    return (len(x), x.min(), x.max(), y.min(), y.max()) if len(x) else (0, np.inf, -np.inf, np.inf, -np.inf)


def _merge(stats, new):
    n, x0, x1, y0, y1 = new
    stats += (n, 0, 0, 0, 0)
    stats[1:] = min(stats[1], x0), max(stats[2], x1), min(stats[3], y0), max(stats[4], y1)


def _sort_part(job: _PartJob) -> _Part:
    import laspy

    name, blocks = job.path, job.blocks
    stats = np.zeros((len(job.streams), 5))
    stats[:, 1::2], stats[:, 2::2] = np.inf, -np.inf
    keys = _Keys(blocks, job.local)
    read = 0
    try:
        # LAZ 1.4 (point formats 6 to 10, COPC's) is decompressed layer by layer: only the layers used here
        selection = laspy.DecompressionSelection
        with laspy.open(job.path, decompression_selection=selection.xy_returns_channel() | selection.Z
                        | selection.CLASSIFICATION) as reader:
            scales, offsets = np.asarray(reader.header.scales), np.asarray(reader.header.offsets)
            if job.start:
                reader.seek(job.start)
            while read < job.count:
                chunk = reader.read_points(min(CHUNK_POINTS, job.count - read))
                if len(chunk) == 0:
                    break
                read += len(chunk)
                raw = _raw_xyz(chunk.array)
                cls = np.asarray(chunk.classification, dtype=np.uint8)
                if job.streams == ("kept",):
                    keep = np.isin(cls, job.classes)
                    raw = raw[keep]
                # x, y as laspy scales them (chunk.x): (X * scale) + offset
                x = (raw[:, 0] * scales[0]) + offsets[0]
                y = (raw[:, 1] * scales[1]) + offsets[1]
                if not (np.isfinite(x).all() and np.isfinite(y).all()):
                    raise ValueError(f"point cloud {name!r} has non-finite coordinates")
                bx, by = blocks.columns_rows(x, y)
                stream = None
                if job.streams == ("ground", "other"):
                    ground = cls == lidar.GROUND
                    _merge(stats[0], _bounds(x[ground], y[ground]))
                    # the others count; their bounds are those of all the points (they are used only when no
                    # file holds ground points, and then the others are all the points)
                    _merge(stats[1], _bounds(x, y))
                    stats[1, 0] -= np.count_nonzero(ground)
                    stream = (~ground).astype(np.int32)
                else:
                    _merge(stats[0], _bounds(x, y))
                keys.add(stream, bx, by, raw)  # (raw may be a view of the chunk's records: sorted into a copy)
                del x, y, cls, raw, chunk
    except (laspy.LaspyException, OSError, RuntimeError) as error:
        raise ValueError(f"could not read point cloud {name!r}: {' '.join(str(error).split())} (truncated or "
                         "corrupt point records)") from None
    if read < job.count:
        raise ValueError(f"point cloud {name!r} holds fewer point records than its header's "
                         f"{job.start + job.count:,} (truncated file: {job.start + read:,} read)")
    run_keys, starts, counts = keys.write(job.out)
    return _Part(job.out, scales, offsets, run_keys, starts, counts, stats)


class _Keys:
    """The points of a part sorted by key (stream, block), chunk by chunk, and written block after block.

    Each chunk is sorted on its own (a stable sort: within a block, the
    file's order) and kept as runs of keys; :meth:`write` writes, key after
    key, that key's run of every chunk: the part's points sorted by key,
    never gathered in one array. Short keys (16 bits) number the blocks
    under the file's header bounds: a radix sort orders them six times
    quicker than 32-bit keys. A point beyond those bounds (a header that
    understates them) turns the part to keys over every block (the same
    order: both follow stream, block row, block column).
    """

    def __init__(self, blocks: Blocks, local):
        self.blocks = blocks
        self.bx0, self.bx1, self.by0, self.by1 = local
        self.width = self.bx1 - self.bx0 + 1
        self.cells = self.width * (self.by1 - self.by0 + 1)
        self.short = 2 * self.cells <= 1 << 16
        self.chunks = []  # (keys of the runs, starts, counts, points sorted)

    def add(self, stream, bx, by, points):
        """Sort the chunk of ``points`` by key (``stream``: None for one stream) and keep it."""
        if self.short and len(bx) and not (bx.min() >= self.bx0 and bx.max() <= self.bx1 and by.min() >= self.by0
                                           and by.max() <= self.by1):
            self.chunks = [(self.global_keys(k), s, c, p) for k, s, c, p in self.chunks]
            self.short = False
        if self.short:
            key = ((by - self.by0) * self.width + (bx - self.bx0)).astype(np.uint16)
            if stream is not None:
                key += (stream * self.cells).astype(np.uint16)
        else:
            key = by.astype(np.int64) * self.blocks.nx + bx
            if stream is not None:
                key += stream.astype(np.int64) * self.blocks.count
        order = np.argsort(key, kind="stable")
        key = key[order]
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if len(key) else np.zeros(0, np.int64)
        counts = np.diff(np.r_[starts, len(key)])
        self.chunks.append((key[starts].astype(np.int64), starts, counts, np.take(points, order, axis=0)))

    def write(self, path):
        """Write the points sorted by key to ``path``: the keys, the runs' starts and counts (in points)."""
        if not self.chunks:
            open(path, "wb").close()
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
        keys = np.unique(np.concatenate([k for k, _, _, _ in self.chunks]))
        per_chunk = []
        for k, s, c, _ in self.chunks:
            at = np.searchsorted(keys, k)
            starts, counts = np.zeros(len(keys), np.int64), np.zeros(len(keys), np.int64)
            starts[at], counts[at] = s, c
            per_chunk.append((starts, counts))
        totals = sum(counts for _, counts in per_chunk)
        runs = [points[starts[i] : starts[i] + counts[i]] for i in range(len(keys))
                for (starts, counts), (_, _, _, points) in zip(per_chunk, self.chunks) if counts[i]]
        self.chunks = []
        (np.concatenate(runs) if runs else np.zeros((0, 3), "<i4")).tofile(path)
        del runs
        starts = np.r_[0, np.cumsum(totals)[:-1]]
        return self.global_keys(keys), starts.astype(np.int64), totals.astype(np.int64)

    def global_keys(self, key):
        """The keys over every block (int64) of keys of this part."""
        key = np.asarray(key, dtype=np.int64)
        if not self.short:
            return key
        stream, local = np.divmod(key, self.cells)
        row, col = np.divmod(local, self.width)
        return stream * self.blocks.count + (row + self.by0) * self.blocks.nx + (col + self.bx0)


def _parts(found: Survey, scratch: Path, blocks: Blocks) -> list[_PartJob]:
    jobs = []
    for f in found.files:
        n_parts = max(1, math.ceil(f.points / POINTS_PER_PART))
        bounds = np.linspace(0, f.points, n_parts + 1).round().astype(np.int64)
        corners = blocks.of(np.array([f.mins[0], f.maxs[0]]), np.array([f.mins[1], f.maxs[1]]))
        (by0, by1), (bx0, bx1) = np.divmod(corners, blocks.nx)
        for start, stop in zip(bounds[:-1], bounds[1:]):
            out = scratch / f"part{len(jobs):05d}.xyz"
            jobs.append(_PartJob(f.path, int(start), int(stop - start), str(out), found.classes, found.streams,
                                 blocks, (int(bx0), int(bx1), int(by0), int(by1))))
    return jobs


# -- step 3: the frame, and the mean per cell of each tile -------------------------------------------


def _selection(found: Survey, parts, cell_size):
    """The streams gridded, the :class:`~pvrelief.lidar.GridFrame` and what was kept (for messages)."""
    stats = np.stack([p.stats for p in parts])  # (parts, streams, 5)
    counts = stats[:, :, 0].sum(axis=0).astype(np.int64)
    total = int(counts.sum())
    in_files = f" in {len(found.files)} files" if len(found.files) > 1 else ""
    if found.classes == "auto":
        if counts[0] > 0:
            chosen, what = [0], f"{counts[0]:,} ground points (class 2) of {total:,}{in_files}"
        else:
            chosen, what = [1], f"all {total:,} points{in_files} (none classified ground)"
    elif found.classes == "all":
        chosen, what = [0], f"all {total:,} points{in_files}"
    else:
        listed = ", ".join(map(str, found.classes))
        if counts[0] == 0:
            raise ValueError(f"point cloud {found.name!r} has no point of class {listed}")
        chosen = [0]
        read = sum(f.points for f in found.files)
        what = f"{counts[0]:,} points of class {listed} of {read:,}{in_files}"
    kept = stats[:, chosen]
    n = int(kept[:, :, 0].sum())
    live = kept[kept[:, :, 0] > 0]
    xmin, xmax = float(live[:, 1].min()), float(live[:, 2].max())
    ymin, ymax = float(live[:, 3].min()), float(live[:, 4].max())
    try:
        cell = lidar.density_cell_size(n, xmin, xmax, ymin, ymax) if cell_size is None else cell_size
        frame = lidar.grid_frame(xmin, xmax, ymin, ymax, cell, max_cells=MAX_FILE_CELLS)
    except ValueError as error:
        raise ValueError(f"point cloud {found.name!r}: {error}") from None
    return chosen, frame, what


@dataclass(frozen=True)
class _Window:
    """A tile of the grid: rows ``r0:r1`` (from the north), columns ``c0:c1``."""

    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def shape(self):
        return (self.r1 - self.r0, self.c1 - self.c0)

    def grown(self, depth, rows, cols) -> _Window:
        return _Window(max(0, self.r0 - depth), min(rows, self.r1 + depth), max(0, self.c0 - depth),
                       min(cols, self.c1 + depth))

    def within(self, outer: _Window):
        """This window's slices in the array of ``outer``."""
        return (slice(self.r0 - outer.r0, self.r1 - outer.r0), slice(self.c0 - outer.c0, self.c1 - outer.c0))


def _windows(frame, tile):
    return [[_Window(r, min(r + tile, frame.rows), c, min(c + tile, frame.cols))
             for c in range(0, frame.cols, tile)] for r in range(0, frame.rows, tile)]


@dataclass(frozen=True)
class _TileJob:
    frame: lidar.GridFrame
    window: _Window
    runs: tuple  # (file, scales, offsets, ((start, count), ...)) of each part
    out: object  # where the tile is written (a _Tiles, a _ZarrTiles), or None: it is returned


def _tile_runs(parts, chosen, blocks: Blocks, frame, window: _Window):
    """The runs of sorted points of each part that may fall in the tile ``window``."""
    x_lo, x_hi = frame.west + window.c0 * frame.cell, frame.west + window.c1 * frame.cell
    y_lo, y_hi = frame.north - window.r1 * frame.cell, frame.north - window.r0 * frame.cell
    bx0, bx1 = blocks.span(x_lo, x_hi, blocks.x0, blocks.nx, window.c0 == 0, window.c1 == frame.cols)
    by0, by1 = blocks.span(y_lo, y_hi, blocks.y0, blocks.ny, window.r1 == frame.rows, window.r0 == 0)
    lows = np.array([s * blocks.count + by * blocks.nx + bx0 for s in chosen for by in range(by0, by1 + 1)])
    highs = lows + (bx1 - bx0)
    runs = []
    for part in parts:
        i0 = np.searchsorted(part.keys, lows, "left")
        i1 = np.searchsorted(part.keys, highs, "right")
        some = i1 > i0
        if not some.any():
            continue
        starts = part.starts[i0[some]]
        stops = part.starts[i1[some] - 1] + part.counts[i1[some] - 1]
        runs.append((part.out, tuple(part.scales), tuple(part.offsets),
                     tuple(zip(starts.tolist(), (stops - starts).tolist()))))
    return tuple(runs)


def _grid_tile(job: _TileJob):
    frame, window = job.frame, job.window
    height, width = window.shape
    sums = np.zeros(height * width)
    counts = np.zeros(height * width, np.int64)
    for xyz, scales, offsets in _batches(job.runs):
        x = (xyz[:, 0] * np.float64(scales[0])) + np.float64(offsets[0])
        y = (xyz[:, 1] * np.float64(scales[1])) + np.float64(offsets[1])
        row, col = frame.indices(x, y)
        del x, y
        inside = (row >= window.r0) & (row < window.r1) & (col >= window.c0) & (col < window.c1)
        z = (xyz[inside, 2] * np.float64(scales[2])) + np.float64(offsets[2])
        local = (row[inside] - window.r0) * width + (col[inside] - window.c0)
        sums += np.bincount(local, weights=z, minlength=height * width)
        counts += np.bincount(local, minlength=height * width)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (sums / counts).reshape(height, width)
    if job.out is None:
        return mean
    job.out.write(window, mean)
    return bool(np.isnan(mean).any())


def _batches(runs):
    """The points of the runs ``(file, scales, offsets, ((start, count), ...))``, in batches of one file's scales.

    A batch gathers runs up to :data:`CHUNK_POINTS` points (a run is split if longer): few large arrays, so that
    NumPy works outside the interpreter's lock and threads run side by side.
    """
    pending, n, key = [], 0, None
    for path, scales, offsets, spans in runs:
        if key is not None and key != (scales, offsets) and pending:
            yield np.concatenate(pending), *key
            pending, n = [], 0
        key = (scales, offsets)
        with open(path, "rb") as f:
            for start, count in spans:
                for at in range(start, start + count, CHUNK_POINTS):
                    m = min(CHUNK_POINTS, start + count - at)
                    f.seek(at * _POINT_BYTES)
                    pending.append(np.fromfile(f, dtype="<i4", count=3 * m).reshape(m, 3))
                    n += m
                    if n >= CHUNK_POINTS:
                        yield np.concatenate(pending), *key
                        pending, n = [], 0
    if pending:
        yield np.concatenate(pending), *key


# -- step 4: the holes, tile by tile ------------------------------------------------------------------


@dataclass(frozen=True)
class _LabelJob:
    mean: _Tiles
    labels: _Tiles
    window: _Window
    rows: int
    cols: int
    max_hole: int


def _label_tile(job: _LabelJob):
    """Label the tile's empty cells (negative: a hole with a cell far from data); return its edges' labels."""
    from scipy import ndimage

    outer = job.window.grown(lidar.hole_reach(job.max_hole), job.rows, job.cols)
    o = outer
    empty = np.isnan(job.mean.read(o))
    core = job.window.within(outer)
    # beyond the grid counts as empty (border_value 1), as on the whole grid; a tile's own edges lie
    # hole_reach cells inside the outer window, so that the erosion sees all it needs
    far = lidar.far_cells(empty, job.max_hole)[core]
    labels, n = ndimage.label(empty[core])
    has_far = np.zeros(n + 1, dtype=bool)
    has_far[labels[far]] = True
    signed = np.where(has_far[labels], -labels, labels).astype(np.int32)
    job.labels.write(job.window, signed)
    edges = (signed[0].copy(), signed[-1].copy(), signed[:, 0].copy(), signed[:, -1].copy())
    return edges, bool(has_far.any())


def _large_labels(edges):
    """Per tile, its positive labels on edges whose hole (joined across tiles) has a cell far from data.

    ``edges[i][j]`` = (top, bottom, left, right) labels of tile ``(i, j)``.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    n_rows, n_cols = len(edges), len(edges[0])
    uniques, bases, total = {}, {}, 0
    far_nodes = []
    for i in range(n_rows):
        for j in range(n_cols):
            values = np.concatenate(edges[i][j])
            values = values[values != 0]
            u = np.unique(np.abs(values))
            uniques[i, j], bases[i, j] = u, total
            far = np.unique(-values[values < 0])
            far_nodes.append(total + np.searchsorted(u, far))
            total += len(u)
    if total == 0:
        return {key: np.zeros(0, np.int32) for key in uniques}

    def nodes(key, labels):
        return bases[key] + np.searchsorted(uniques[key], np.abs(labels))

    a_s, b_s = [], []
    for i in range(n_rows):
        for j in range(n_cols):
            for di, dj, mine, theirs in ((0, 1, 3, 2), (1, 0, 1, 0)):  # right with left, bottom with top
                if i + di >= n_rows or j + dj >= n_cols:
                    continue
                a, b = edges[i][j][mine], edges[i + di][j + dj][theirs]
                both = (a != 0) & (b != 0)
                a_s.append(nodes((i, j), a[both]))
                b_s.append(nodes((i + di, j + dj), b[both]))
    a = np.concatenate(a_s) if a_s else np.zeros(0, np.int64)
    b = np.concatenate(b_s) if b_s else np.zeros(0, np.int64)
    graph = sp.coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(total, total)).tocsr()
    _, component = connected_components(graph, directed=False)
    far = np.concatenate(far_nodes)
    large_component = np.zeros(component.max() + 1, dtype=bool)
    large_component[component[far]] = True
    large = large_component[component]
    return {key: u[large[bases[key] : bases[key] + len(u)]].astype(np.int32) for key, u in uniques.items()}


@dataclass(frozen=True)
class _FillJob:
    mean: _Tiles
    labels: _Tiles
    window: _Window
    rows: int
    cols: int
    tile: int
    halo: int
    large: dict  # (i, j) -> the tile's large positive labels, for the tiles the halo reaches
    out: object  # where the tile is written (a _ZarrTiles), or None: it is returned


def _fill_tile(job: _FillJob):
    """The tile's elevations, its small holes filled from the tile and its halo; written to ``out`` or returned."""
    from scipy import ndimage

    outer = job.window.grown(job.halo, job.rows, job.cols)
    o = outer
    values = job.mean.read(o)
    labels = job.labels.read(o)
    small = np.zeros(labels.shape, dtype=bool)
    for i in range(o.r0 // job.tile, (o.r1 - 1) // job.tile + 1):
        for j in range(o.c0 // job.tile, (o.c1 - 1) // job.tile + 1):
            part = _Window(i * job.tile, min((i + 1) * job.tile, job.rows), j * job.tile,
                           min((j + 1) * job.tile, job.cols))
            overlap = _Window(max(part.r0, o.r0), min(part.r1, o.r1), max(part.c0, o.c0), min(part.c1, o.c1))
            where = overlap.within(outer)
            piece = labels[where]
            large = np.zeros(max(int(piece.max(initial=0)), int(job.large[i, j].max(initial=0))) + 1, dtype=bool)
            large[job.large[i, j]] = True
            small[where] = (piece > 0) & ~large[np.maximum(piece, 0)]
    core = job.window.within(outer)
    if small[core].any():
        # only the pieces of small holes that reach the tile are solved (each has data beside it, within the halo)
        pieces, n = ndimage.label(small)
        reaching = np.bincount(pieces[core].ravel(), minlength=n + 1) > 0
        reaching[0] = False
        unknown = reaching[pieces]
        values = lidar._harmonic_fill(values, unknown)
    result = np.ascontiguousarray(values[core])
    if job.out is None:
        return result
    job.out.write(job.window, result)
    return None


# -- running the tasks -------------------------------------------------------------------------------


def run_sequentially(function, jobs) -> list:
    """Run ``function`` on each job here, one after the other."""
    return [function(job) for job in jobs]


def run_on_threads(threads=None):
    """A runner of the jobs on ``threads`` threads of this process (default: the CPU count)."""

    def run(function, jobs):
        jobs = list(jobs)
        if len(jobs) <= 1:
            return run_sequentially(function, jobs)
        with ThreadPoolExecutor(threads or os.cpu_count() or 1) as pool:
            return list(pool.map(function, jobs))

    return run


def run_on_dask(function, jobs) -> list:
    """Run ``function`` on each job as a task of the current Dask scheduler (a cluster's workers, threads, ...)."""
    import dask

    return list(dask.compute(*[dask.delayed(function, pure=False)(job) for job in jobs]))


@dataclass(frozen=True)
class _Tiles:
    """A scratch raster of ``tile`` x ``tile`` tiles, a ``.npy`` file each; windows are read through memory maps."""

    folder: str
    name: str
    tile: int
    rows: int
    cols: int
    dtype: str
    fill: float

    def _path(self, i, j):
        return os.path.join(self.folder, f"{self.name}-{i}-{j}.npy")

    def write(self, window: _Window, values):
        np.save(self._path(window.r0 // self.tile, window.c0 // self.tile), values)

    def read(self, window: _Window):
        out = np.full(window.shape, self.fill, dtype=self.dtype)
        t = self.tile
        for i in range(window.r0 // t, (window.r1 - 1) // t + 1):
            for j in range(window.c0 // t, (window.c1 - 1) // t + 1):
                path = self._path(i, j)
                if not os.path.exists(path):
                    continue
                part = _Window(max(i * t, window.r0), min((i + 1) * t, window.r1), max(j * t, window.c0),
                               min((j + 1) * t, window.c1))
                values = np.load(path, mmap_mode="r")
                out[part.within(window)] = values[part.within(_Window(i * t, i * t + values.shape[0], j * t,
                                                                      j * t + values.shape[1]))]
                del values
        return out


@dataclass(frozen=True)
class _ZarrTiles:
    """The 2D array ``path`` of a Zarr store, written tile by tile."""

    path: str

    def write(self, window: _Window, values):
        import zarr

        zarr.open_array(self.path, mode="r+")[window.r0 : window.r1, window.c0 : window.c1] = values


def _check_room(folder, nbytes, what):
    free = shutil.disk_usage(folder).free
    if nbytes > free:
        raise ValueError(f"{what} needs about {nbytes / 2**30:,.2f} GiB of scratch space in {folder}, which has "
                         f"{free / 2**30:,.2f} GiB free")


@dataclass
class Gridded:
    """The result of a gridding: where it lies, and what was gridded."""

    frame: lidar.GridFrame
    crs: str | None
    nodata: float | None
    description: str
    points: int


def _sorted_parts(found, scratch, cell_size, tile, run):
    _check_room(scratch, found.points * _POINT_BYTES, f"gridding {found.points:,} points")
    blocks = _blocks(found, cell_size, tile)
    parts = run(_sort_part, _parts(found, scratch, blocks))
    return blocks, parts


def _describe(frame, what):
    return f"{what} gridded to {frame.cols} x {frame.rows} cells of {frame.cell:g}"


def grid_to_array(inputs, *, cell_size=None, classes="auto", max_hole=lidar.MAX_HOLE, scratch=None,
                  run=run_sequentially, found=None):
    """Grid point clouds of any number of points (a file, a folder of tiles, a list) to a grid held in memory.

    The same grid as :func:`pvrelief.lidar.grid_points` of all their points
    (the means to float64 rounding: their points are summed in another order),
    without holding the points: they are sorted into scratch files in
    ``scratch`` (default: a temporary folder of the system's), 12 bytes a point.

    Returns
    -------
    elevation : numpy.ndarray
        ``(rows, cols)`` float64, row 0 the north, NaN on the cells left without data.
    gridded : Gridded
        Its frame (``gridded.frame.transform``), CRS, nodata and description.

    Examples
    --------
    >>> import os, tempfile
    >>> import laspy, numpy as np
    >>> from pvrelief.lidar_stream import grid_to_array
    >>> folder = tempfile.mkdtemp()
    >>> rng = np.random.default_rng(0)
    >>> for k in range(2):  # two tiles side by side
    ...     cloud = laspy.LasData(laspy.LasHeader(point_format=6, version="1.4"))
    ...     x, y = rng.uniform(10 * k + 0.1, 10 * k + 9.9, 2000), rng.uniform(0.1, 9.9, 2000)
    ...     cloud.x, cloud.y, cloud.z = x, y, 0.5 * x
    ...     cloud.write(os.path.join(folder, f"tile{k}.las"))
    >>> elevation, gridded = grid_to_array(folder, cell_size=0.5)
    >>> elevation.shape, gridded.frame.transform
    ((20, 40), (0.5, 0.0, 0.0, 0.0, -0.5, 10.0))
    """
    max_hole = lidar.check_max_hole(max_hole)
    found = found or survey(inputs, classes=classes)
    with _scratch_folder(scratch) as folder:
        blocks, parts = _sorted_parts(found, folder, cell_size, MEMORY_TILE, run)
        chosen, frame, what = _selection(found, parts, cell_size)
        lidar.check_allocation(frame.rows * frame.cols * lidar._BYTES_PER_CELL,
                               f"gridding {frame.cols} x {frame.rows} cells of {frame.cell:g}")
        windows = [w for row in _windows(frame, MEMORY_TILE) for w in row]
        tiles = run(_grid_tile, [_TileJob(frame, w, _tile_runs(parts, chosen, blocks, frame, w), None)
                                 for w in windows])
    elevation = np.empty((frame.rows, frame.cols))
    for window, tile in zip(windows, tiles):
        elevation[window.r0 : window.r1, window.c0 : window.c1] = tile
    del tiles
    elevation = lidar.fill_holes(elevation, max_hole)
    nodata = float("nan") if np.isnan(elevation).any() else None
    return elevation, Gridded(frame, found.crs, nodata, _describe(frame, what), found.points)


def grid_to_zarr(inputs, path, *, cell_size=None, classes="auto", max_hole=lidar.MAX_HOLE, chunk=512,
                 scratch=None, run=None, found=None, log=None, compress=True):
    """Grid point clouds of any number of points to a DEM in the Zarr store ``path``, tile by tile.

    The store is a group holding ``elevation`` (float64, north up, chunks of
    ``chunk`` cells, NaN where holes stay) and the
    :class:`~pvrelief.raster.georeference.RasterInfo` in its attributes, as
    :func:`pvrelief.tiled.open_raster` reads it. It is written to a hidden
    partial store and renamed when complete. The tasks run with ``run``
    (default: on the current Dask scheduler, :func:`run_on_dask`); the scratch
    files lie in a temporary folder of ``scratch`` (default: beside ``path``).
    ``compress=False`` stores the DEM uncompressed (quicker, for a DEM of a
    run's own); ``log`` is a step log (``log.step(message)``, ``log.done(start, message)``).

    Returns
    -------
    Gridded

    Examples
    --------
    >>> import os, tempfile
    >>> import laspy, numpy as np
    >>> from pvrelief.lidar_stream import grid_to_zarr
    >>> from pvrelief.tiled import open_raster
    >>> folder = tempfile.mkdtemp()
    >>> cloud = laspy.LasData(laspy.LasHeader(point_format=6, version="1.4"))
    >>> x, y = np.random.default_rng(0).uniform(0.1, 39.9, (2, 20000))
    >>> cloud.x, cloud.y, cloud.z = x, y, 0.5 * x
    >>> cloud.write(os.path.join(folder, "tile.las"))
    >>> gridded = grid_to_zarr(os.path.join(folder, "tile.las"), os.path.join(folder, "dem.zarr"), chunk=32)
    >>> dem, info = open_raster(os.path.join(folder, "dem.zarr"))
    >>> dem.shape, info.spacing
    ((100, 100), (0.4, 0.4))
    """
    import zarr

    from pvrelief.raster.georeference import ATTRS_KEY, Georeference, RasterInfo
    from pvrelief.safeio import commit, discard, partial_path

    max_hole = lidar.check_max_hole(max_hole)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 16:
        raise ValueError(f"chunk must be an integer >= 16, got {chunk!r}")
    run = run or run_on_dask
    found = found or survey(inputs, classes=classes)
    path = Path(path)
    step = log.step if log is not None else (lambda message=None: None)
    done = log.done if log is not None else (lambda start, message: None)
    partial = partial_path(path)
    with _scratch_folder(scratch or path.resolve().parent, hidden=True) as folder:
        start = step(f"grid: sort {found.points:,} points of {found.name} by place")
        blocks, parts = _sorted_parts(found, folder, cell_size, chunk, run)
        chosen, frame, what = _selection(found, parts, cell_size)
        done(start, f"grid: {found.points:,} points sorted")
        _check_room(folder, frame.rows * frame.cols * 20, f"gridding {frame.cols} x {frame.rows} cells")
        shape, chunks = (frame.rows, frame.cols), (chunk, chunk)
        start = step(f"grid: mean height per cell, {frame.cols} x {frame.rows} cells of {frame.cell:g}")
        discard(partial)
        try:
            group = zarr.open_group(str(partial), mode="w")
            group.create_array("elevation", shape=shape, chunks=chunks, dtype="f8", fill_value=np.nan,
                               **({} if compress else {"compressors": None}))
            elevation = _ZarrTiles(str(partial / "elevation"))
            mean = elevation if max_hole == 0 else _Tiles(str(folder), "mean", chunk, *shape, "f8", np.nan)
            windows = _windows(frame, chunk)
            flat = [w for row in windows for w in row]
            empty = run(_grid_tile, [_TileJob(frame, w, _tile_runs(parts, chosen, blocks, frame, w), mean)
                                     for w in flat])
            done(start, f"grid: {len(flat)} tiles of {chunk} cells")
            nodata = float("nan") if any(empty) else None
            if max_hole and any(empty):
                start = step(f"grid: holes up to {max_hole} cells across filled")
                labels = _Tiles(str(folder), "labels", chunk, *shape, "i4", 0)
                labelled = run(_label_tile, [_LabelJob(mean, labels, w, frame.rows, frame.cols, max_hole)
                                             for w in flat])
                n_cols = len(windows[0])
                large = _large_labels([[labelled[i * n_cols + j][0] for j in range(n_cols)]
                                       for i in range(len(windows))])
                nodata = float("nan") if any(far for _, far in labelled) else None
                halo = fill_halo(max_hole)
                reach = -(-halo // chunk)
                jobs = []
                for i, row in enumerate(windows):
                    for j, w in enumerate(row):
                        near = {(a, b): large[a, b]
                                for a in range(max(0, i - reach), min(len(windows), i + reach + 1))
                                for b in range(max(0, j - reach), min(n_cols, j + reach + 1))}
                        jobs.append(_FillJob(mean, labels, w, frame.rows, frame.cols, chunk, halo, near, elevation))
                run(_fill_tile, jobs)
                done(start, "grid: holes filled")
            elif max_hole:  # no hole: the means are the DEM
                for w in flat:
                    elevation.write(w, mean.read(w))
            info = RasterInfo((frame.cell, frame.cell), nodata, Georeference(found.crs, frame.transform, None, None))
            group.attrs[ATTRS_KEY] = info.to_attrs()
            commit(partial, path)
        finally:
            discard(partial)
    return Gridded(frame, found.crs, nodata, _describe(frame, what), found.points)


class _scratch_folder:
    """A temporary folder in ``parent`` (the system's by default), removed with what it holds."""

    def __init__(self, parent=None, *, hidden=False):
        self.parent, self.hidden = parent, hidden

    def __enter__(self) -> Path:
        if self.parent is not None:
            Path(self.parent).mkdir(parents=True, exist_ok=True)
        self.path = Path(tempfile.mkdtemp(prefix=".pvrelief-grid-" if self.hidden else "pvrelief-grid-",
                                          dir=self.parent))
        return self.path

    def __exit__(self, *exc):
        shutil.rmtree(self.path, ignore_errors=True)
