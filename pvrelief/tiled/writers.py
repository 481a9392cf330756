"""Products written band by band to a tiled GeoTIFF or COG, or chunk by chunk to a Zarr store, never half written.

The georeferencing of the input (:class:`pvrelief.raster.georeference.RasterInfo`:
CRS, transform, nodata, heights' unit) is copied to GeoTIFF outputs and kept
as an attribute of Zarr outputs, so a product lies exactly over its input.
A Zarr store is written to a hidden partial store beside its path, renamed
when complete; chunks that tasks still write after a failure are kept out of
it.
"""

from __future__ import annotations

import contextlib
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from pvrelief.raster.georeference import ATTRS_KEY, RasterInfo
from pvrelief.raster.writing import write_geotiff_rows
from pvrelief.safeio import check_output, commit, discard, partial_path
from pvrelief.tiled.graph import is_dask, source_files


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
    lazy = is_dask(array)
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


def _bands(array, band, prefetch):
    """Yield ``(start, values)`` of consecutive row bands, computing up to ``prefetch`` ahead.

    On the threaded scheduler the bands share one pool of its threads: each
    calling thread would get a pool of its own, running ``prefetch`` times as
    many tiles at once as there are cores, with their memory.
    """
    starts = list(range(0, array.shape[0], band))
    with _one_pool(), ThreadPoolExecutor(max(1, prefetch)) as pool:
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


@contextlib.contextmanager
def _one_pool():
    """On the threaded scheduler, one pool of its threads for every computation started here."""
    import dask
    import dask.threaded
    from dask.base import get_scheduler
    from dask.system import CPU_COUNT

    if get_scheduler() is not dask.threaded.get or dask.config.get("pool", None) is not None:
        yield
        return
    with ThreadPoolExecutor(dask.config.get("num_workers", None) or CPU_COUNT) as shared, \
            dask.config.set(pool=shared):
        yield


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
    import dask
    import dask.array as da
    import zarr

    if isinstance(arrays, da.Array):
        arrays = {"image": arrays}
    arrays = {name: array if isinstance(array, da.Array) else da.from_array(np.asarray(array))
              for name, array in arrays.items()}
    path = check_output(path, source_files(*arrays.values()), name="path")
    partial = partial_path(path)  # renamed onto path once every chunk is written
    try:
        group = zarr.open_group(os.fspath(partial), mode="w")
        if info is not None:
            group.attrs[ATTRS_KEY] = info.to_attrs()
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


def _regular(array):
    return all(all(c == chunks[0] for c in chunks[:-1]) and chunks[-1] <= chunks[0] for chunks in array.chunks)
