"""Streaming raster I/O: GDAL rasters and Zarr read lazily, products written band by band or chunk by chunk.

Arrays are in file order (row 0 is the first row of the file, the north of a
north-up raster). :func:`pvrelief.tiled.relief_arrays` wants row 0 at the
smallest ``y``: flip with ``array[::-1]`` (lazy) on the way in and out.
GDAL rasters are read window by window through rasterio (any raster GDAL
reads); their georeferencing (:class:`pvrelief.raster.Georeference`: CRS,
transform, nodata, heights' unit) is copied to GeoTIFF outputs and kept as an
attribute of Zarr outputs, so a product lies exactly over its input.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvrelief.raster import Georeference, describe, open_gdal, read_band, write_geotiff_rows
from pvrelief.safeio import check_output, commit, discard, partial_path

_ATTRS_KEY = "pvrelief_raster"


@dataclass
class RasterInfo:
    """Where a raster lies: cell size (in the heights' unit), missing value, georeferencing.

    ``georeference`` is ``None`` for a raster that carries none (a Zarr store
    without it, an array): writers then use :meth:`pvrelief.raster.Georeference.grid`.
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
        data = dict(attrs.get(_ATTRS_KEY, {}))
        nodata = data.get("nodata")
        nodata = None if nodata is None else float(nodata)
        geo = None
        if data.get("transform") is not None:
            geo = Georeference(data.get("crs"), tuple(float(v) for v in data["transform"]), nodata,
                               data.get("height_unit"))
        return cls(tuple(data.get("spacing", (1.0, 1.0))), nodata, geo)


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
    suffix = path.suffix.lower()
    if suffix in (".las", ".laz"):
        from pvrelief.lidar import read_lidar

        cell = None if spacing is None else float(np.ravel(spacing)[0])
        elevation, cell, geo, _ = read_lidar(path, cell_size=cell, **point_cloud_options)
        nodata = float("nan") if np.isnan(elevation).any() else None
        return RasterSource(elevation, RasterInfo(cell, nodata, geo))
    if suffix == ".zarr" or path.is_dir():
        import zarr

        node = zarr.open(str(path), mode="r")
        attrs = dict(node.attrs)
        if isinstance(node, zarr.Group):
            names = [n for n, a in node.arrays() if a.ndim == 2]
            if not names:
                raise ValueError(f"Zarr store {str(path)!r} holds no 2D array")
            name = "elevation" if "elevation" in names else sorted(names)[0]
            node = node[name]
            attrs = {**attrs, **dict(node.attrs)}
        if node.ndim != 2:
            raise ValueError(f"Zarr array {str(path)!r} must be 2D, got shape {node.shape}")
        info = RasterInfo.from_attrs(attrs)
        if spacing is not None:
            info.spacing = tuple(np.broadcast_to(np.asarray(spacing, dtype=float), (2,)).tolist())
        elif "spacing" not in attrs.get(_ATTRS_KEY, {}):  # as a GDAL raster without georeferencing
            raise ValueError(f"Zarr store {str(path)!r} has no cell size (no '{_ATTRS_KEY}' spacing attribute); "
                             f"pass spacing= (the CLI's --cell-size) to take it as a plain grid")
        return RasterSource(node, info)
    with open_gdal(path) as source:
        spacing, geo, flip_rows, flip_cols = describe(source, str(path), spacing)
        windows = _GdalWindows(path, (source.height, source.width), source.dtypes[0])
    spacing = tuple(float(v) for v in np.broadcast_to(np.asarray(spacing, dtype=np.float64), (2,)))
    return RasterSource(windows, RasterInfo(spacing, geo.nodata, geo), flips=(flip_rows, flip_cols))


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
        if not isinstance(cells, _GdalWindows):
            return da.from_zarr(cells, chunks=chunks)
        from dask.base import tokenize

        # the key names the file and its version, so that a rewritten file is read again
        path = Path(cells.path)
        token = tokenize(str(path.resolve()), path.stat().st_mtime_ns, chunks)
        array = da.from_array(cells, chunks=chunks, lock=False, asarray=True, meta=np.empty((0, 0), cells.dtype),
                              name=f"read-raster-{token}")
        return self._north_up(array)


class _GdalWindows:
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


def write_geotiff(array, path, *, info=None, tile=256, prefetch=2, progress=None, descriptions=None, nodata=None,
                  cog=False):
    """Write a 2D (or ``(rows, cols, bands)``) array to a tiled GeoTIFF, one band of tiles at a time.

    The array is computed in horizontal bands of ``tile`` rows (a multiple of
    its row chunks when possible), ``prefetch`` bands ahead of the writer on the
    current dask scheduler; only those bands are ever held, never the raster.

    Parameters
    ----------
    array : dask.array.Array or numpy.ndarray
        ``(rows, cols)`` or ``(rows, cols, bands)``, north up; 3 or 4 uint8
        bands are written as RGB or RGBA (alpha).
    path : str or os.PathLike
        The ``.tif`` to write (BigTIFF when needed): written to a hidden
        temporary name beside it and renamed when complete. It must not be a
        file that ``array`` reads (``ValueError``).
    info : RasterInfo, optional
        Georeferencing to copy (CRS and transform; without any, the cell size).
    tile : int, default: 256
        TIFF tile size, a multiple of 16.
    prefetch : int, default: 2
        Bands computed ahead of the one being written.
    progress : callable, optional
        Called with the number of rows written after each band.
    descriptions : sequence of str, optional
        Band descriptions (names shown by QGIS).
    nodata : float, optional
        The nodata value declared (NaN for float products).
    cog : bool, default: False
        Lay the file out as a Cloud-Optimised GeoTIFF (internal overviews) with GDAL's COG driver.

    Examples
    --------
    >>> import os, tempfile
    >>> import dask.array as da, rasterio
    >>> from pvrelief.tiled import write_geotiff
    >>> path = os.path.join(tempfile.mkdtemp(), "out.tif")
    >>> write_geotiff(da.zeros((100, 70), chunks=32, dtype="float32"), path, tile=32)
    >>> rasterio.open(path).shape
    (100, 70)
    """
    lazy = _is_dask(array)
    if not lazy:
        array = np.asarray(array)
    path = check_output(path, source_files(array) if lazy else [], name="path")
    if array.ndim not in (2, 3):
        raise ValueError(f"array must be (rows, cols) or (rows, cols, bands), got shape {array.shape}")
    if not isinstance(tile, int) or tile < 16 or tile % 16:
        raise ValueError(f"tile must be a positive multiple of 16, got {tile!r}")
    rows, cols = array.shape[:2]
    count = 1 if array.ndim == 2 else array.shape[2]
    if lazy:  # bands of whole row chunks, a multiple of the tile height
        import dask

        band = max(tile, -(-int(array.chunks[0][0]) // tile) * tile)
        array = array.rechunk({0: band} if array.ndim == 2 else {0: band, 2: -1})
        bands = _bands(array, band, prefetch)
    else:  # in memory already: no Dask
        bands = ((start, array[start : start + tile]) for start in range(0, rows, tile))
    info = info if info is not None else RasterInfo()

    def row_bands():
        for start, values in bands:
            yield start, values.reshape(values.shape[:2] + (count,))
            if progress is not None:
                progress(values.shape[0])

    # Each band is a computation of its own, without low-level fusion: that fused the tasks neighbouring bands
    # share (the split of a tile across two bands) differently in each band's graph, giving one key two tasks,
    # which a distributed scheduler warns of ("different run_spec") and may deadlock on.
    with dask.config.set({"optimization.fuse.active": False}) if lazy else contextlib.nullcontext():
        write_geotiff_rows(path, row_bands(), shape=(rows, cols, count), dtype=array.dtype,
                           georeference=info.georeference_or_grid(rows), nodata=nodata, descriptions=descriptions,
                           cog=cog, tile=tile)


def _is_dask(array) -> bool:
    # without importing dask: an array of it implies dask.array is loaded
    da = sys.modules.get("dask.array")
    return da is not None and isinstance(array, da.Array)


def _bands(array, band, prefetch):
    """Yield ``(start, values)`` of consecutive row bands, computing up to ``prefetch`` ahead."""
    starts = list(range(0, array.shape[0], band))
    with ThreadPoolExecutor(max(1, prefetch)) as pool:
        pending = [(s, pool.submit(_compute, array[s : s + band])) for s in starts[: prefetch + 1]]
        following = iter(starts[prefetch + 1 :])
        while pending:
            start, future = pending.pop(0)
            values = future.result()
            nxt = next(following, None)
            if nxt is not None:
                pending.append((nxt, pool.submit(_compute, array[nxt : nxt + band])))
            yield start, values


def _compute(array):
    return np.asarray(array.compute())


def write_zarr(arrays, path, *, info=None, compute=True):
    """Write one dask array or a dict of them to a Zarr group, chunk by chunk, in parallel.

    Each chunk is written by the worker that computed it: nothing is gathered.
    The arrays are computed together, so tiles shared by several products
    (all the ``relief_*`` arrays come from one analysis per tile) are computed once.

    Parameters
    ----------
    arrays : dask.array.Array or dict of dask.array.Array
        A single array is stored as ``image``.
    path : str or os.PathLike
        The Zarr store (a folder), replaced when complete (it is written to a
        hidden temporary store beside it first). It must not be, hold or lie
        inside a store that ``arrays`` read (``ValueError``).
    info : RasterInfo, optional
        Georeferencing, kept in the group's attributes (``pvrelief_raster``).
    compute : bool, default: True
        ``False`` returns the ``dask.delayed`` write instead (computing it
        writes and renames the store; if that computation fails, the hidden
        partial store beside ``path`` is left for the caller to remove).

    Examples
    --------
    >>> import os, tempfile
    >>> import dask.array as da
    >>> from pvrelief.tiled import write_zarr, open_raster
    >>> path = os.path.join(tempfile.mkdtemp(), "out.zarr")
    >>> write_zarr({"elevation": da.ones((64, 48), chunks=16)}, path)
    >>> open_raster(path, spacing=1.0)[0].shape  # no RasterInfo written: the cell size is given
    (64, 48)
    """
    import dask.array as da
    import zarr

    import dask

    if isinstance(arrays, da.Array):
        arrays = {"image": arrays}
    arrays = {name: array if isinstance(array, da.Array) else da.from_array(np.asarray(array))
              for name, array in arrays.items()}
    path = check_output(path, source_files(*arrays.values()), name="path")
    partial = partial_path(path)  # renamed onto path once every chunk is written
    try:
        group = zarr.open_group(os.fspath(partial), mode="w")
        if info is not None:
            group.attrs[_ATTRS_KEY] = info.to_attrs()
        sources, targets = [], []
        for name, array in arrays.items():
            if not _regular(array):  # Zarr needs regular chunks
                array = array.rechunk(tuple(c[0] for c in array.chunks))
            chunks = tuple(c[0] for c in array.chunks)
            sources.append(array)
            target = group.create_array(name, shape=array.shape, dtype=array.dtype, chunks=chunks)
            targets.append(_PartialTarget(target, os.fspath(partial)))
        # one store call: one graph, so the tiles that several products share are computed once
        stored = da.store(sources, targets, lock=False, compute=False)
    except BaseException:
        discard(partial)
        raise
    if not compute:
        return dask.delayed(_finish_store, pure=False)(stored, str(partial), str(path))
    try:
        dask.compute(stored)
        commit(partial, path)
    finally:
        _close_and_discard(os.fspath(partial))


# Chunks being written by this process's threads, per partial store, and the stores closed to new chunks.
_writes = threading.Condition()
_in_flight: dict = {}
_closed: set = set()


def _close_and_discard(store):
    """Take no more chunk into the partial ``store``, wait for those being written, then remove it.

    When one task fails, the threaded scheduler raises at once while other
    tasks still run: a chunk written after the store's removal would bring it
    back, after :func:`write_zarr` has returned.
    """
    with _writes:
        _closed.add(store)
        _writes.wait_for(lambda: not _in_flight.get(store))
    discard(store)


class _PartialTarget:
    """A Zarr array of a partial store that takes no chunk once the store is closed or discarded.

    After a failed task the scheduler may still run others: without this, their
    writes would bring the removed partial store back. In a worker process
    (which does not see :func:`_close_and_discard`), the store's metadata gone
    says it was discarded.
    """

    def __init__(self, array, store):
        self.array, self.store = array, store
        self.marker = os.path.join(store, "zarr.json")  # the group's metadata: gone once discarded
        self.shape, self.dtype, self.ndim = array.shape, array.dtype, array.ndim

    def __setitem__(self, index, values):
        with _writes:
            if self.store in _closed or not os.path.exists(self.marker):
                return
            _in_flight[self.store] = _in_flight.get(self.store, 0) + 1
        try:
            self.array[index] = values
        finally:
            with _writes:
                _in_flight[self.store] -= 1
                _writes.notify_all()
        if not os.path.exists(self.marker):  # discarded by another process while this chunk was written
            discard(self.store)


def _finish_store(_, partial, path):
    """The last step of a delayed :func:`write_zarr`: the written store replaces ``path``."""
    try:
        commit(partial, path)
    finally:
        discard(partial)


def source_files(*arrays) -> list:
    """The files and Zarr stores that dask ``arrays`` read (their graphs' data sources).

    Writers check against them that they do not overwrite what they read.

    Examples
    --------
    >>> import os, tempfile
    >>> import dask.array as da
    >>> from pvrelief.tiled import write_zarr, open_raster
    >>> from pvrelief.tiled.io import source_files
    >>> path = os.path.join(tempfile.mkdtemp(), "dem.zarr")
    >>> write_zarr({"elevation": da.ones((64, 48), chunks=16)}, path)
    >>> [os.path.basename(p) for p in source_files(open_raster(path, spacing=1.0)[0] * 2)]
    ['dem.zarr']
    """
    zarr = sys.modules.get("zarr")  # a graph holds a Zarr array only if zarr is imported
    found = []
    for array in arrays:
        graph = array.__dask_graph__()
        layers = getattr(graph, "layers", {"original-": graph})
        for name, layer in layers.items():
            if not str(name).startswith("original-"):  # from_array keeps its source in such a layer
                continue
            for value in layer.values():
                value = getattr(value, "value", value)  # a DataNode wraps it in some dask versions
                if zarr is not None and isinstance(value, zarr.Array):  # the whole store: writing in it alters it
                    root = getattr(value.store, "root", None)
                    if root is not None:
                        found.append(Path(root))
                elif isinstance(getattr(value, "path", None), (str, os.PathLike)):
                    found.append(Path(value.path))
    return found


def _regular(array):
    return all(all(c == chunks[0] for c in chunks[:-1]) and chunks[-1] <= chunks[0] for chunks in array.chunks)
