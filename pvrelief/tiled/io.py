"""Streaming raster I/O: GeoTIFF and Zarr read lazily, products written chunk by chunk.

Arrays are in file order (row 0 is the first row of the file, the north of a
north-up raster). :func:`pvrelief.tiled.relief_arrays` wants row 0 at the
smallest ``y``: flip with ``array[::-1]`` (lazy) on the way in and out.
Georeferencing travels as the GeoTIFF tags themselves (pixel scale, tie points
or transformation, geo keys), copied verbatim to GeoTIFF outputs and kept as an
attribute of Zarr outputs, so a product lies exactly over its input.
"""

from __future__ import annotations

import logging
import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pvrelief.io import PIXEL_SCALE_TAG, tiff_georeference
from pvrelief.safeio import atomic_output, check_output, commit, discard, partial_path

# GeoTIFF tags that place a raster on the ground (copied to every product)
GEO_TAGS = {
    PIXEL_SCALE_TAG: "ModelPixelScaleTag",
    33922: "ModelTiepointTag",
    34264: "ModelTransformationTag",
    34735: "GeoKeyDirectoryTag",
    34736: "GeoDoubleParamsTag",
    34737: "GeoAsciiParamsTag",
}
_ATTRS_KEY = "pvrelief_raster"


@dataclass
class RasterInfo:
    """Where a raster lies: cell size, missing value and the GeoTIFF tags to copy.

    ``geotags`` holds ``(code, tiff_datatype, count, value)`` tuples as
    ``tifffile.imwrite(extratags=...)`` takes them.
    """

    spacing: tuple = (1.0, 1.0)
    nodata: float | None = None
    geotags: list = field(default_factory=list)

    def to_attrs(self) -> dict:
        tags = [[int(c), int(t), int(n), v if isinstance(v, str) else np.asarray(v).tolist()]
                for c, t, n, v in self.geotags]
        return {"spacing": list(self.spacing), "nodata": self.nodata, "geotags": tags}

    @classmethod
    def from_attrs(cls, attrs) -> RasterInfo:
        data = dict(attrs.get(_ATTRS_KEY, {}))
        nodata = data.get("nodata")
        tags = [(c, t, n, v if isinstance(v, str) else tuple(v)) for c, t, n, v in data.get("geotags", [])]
        return cls(tuple(data.get("spacing", (1.0, 1.0))), None if nodata is None else float(nodata), tags)


class _TiffWindows:
    """Array-like view of a TIFF's first page that reads only the requested window.

    It holds a path, not an open file, so that dask can send it to workers; each
    read opens the file (tifffile parses one page's header, then reads the
    tiles or strips of the window).
    """

    def __init__(self, path):
        import tifffile

        self.path = os.fspath(path)
        with tifffile.TiffFile(self.path) as tif:
            if len(tif.pages) == 0:
                raise ValueError("it holds no image")
            page = tif.pages[0]
            self.shape, self.dtype = tuple(page.shape), page.dtype
        self.ndim = len(self.shape)

    def __getitem__(self, index):
        import tifffile
        import zarr

        with tifffile.imread(self.path, aszarr=True, key=0) as store:
            return np.asarray(zarr.open(store, mode="r")[index])


def open_raster(path, *, chunks=512):
    """Open a GeoTIFF or a Zarr raster lazily.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.tif`` / ``.tiff`` (first page; tiled files read fastest) or a Zarr
        store (``.zarr``): an array, or a group holding ``elevation`` (else its
        first 2D array).
    chunks : int or tuple, default: 512
        Tile size of the returned dask array.

    Returns
    -------
    (dask.array.Array, RasterInfo)
        The 2D raster in file order, and its cell size (from
        ``ModelPixelScaleTag``, else 1), missing value (``GDAL_NODATA``) and
        georeferencing tags.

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
    import dask.array as da

    try:
        path = Path(os.fspath(path))
    except TypeError:
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
    if not path.exists():
        raise ValueError(f"path {str(path)!r}: no such file or store")
    suffix = path.suffix.lower()
    if suffix in (".tif", ".tiff"):
        from dask.base import tokenize

        try:
            with _quiet_tifffile():
                source = _TiffWindows(path)
                info = _tiff_info(path)
        except Exception as error:  # tifffile raises various errors on a damaged file
            raise ValueError(f"{str(path)!r} is not a readable TIFF: {error}") from None
        if len(source.shape) != 2:
            raise ValueError(f"raster {str(path)!r} must hold a 2D single-band image, got shape {source.shape}")
        # the key names the file and its version, so that a rewritten file is read again
        token = tokenize(str(path.resolve()), path.stat().st_mtime_ns, chunks)
        array = da.from_array(source, chunks=chunks, lock=False, asarray=True, meta=np.empty((0, 0), source.dtype),
                              name=f"read-tiff-{token}")
        return array, info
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
        return da.from_zarr(node, chunks=chunks), RasterInfo.from_attrs(attrs)
    raise ValueError(f"path {str(path)!r}: expected a .tif, .tiff or .zarr raster")


@contextmanager
def _quiet_tifffile():
    """Silence tifffile's log while a file is probed: its complaints end up in the one error raised."""
    logger = logging.getLogger("tifffile")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(level)


def _tiff_info(path) -> RasterInfo:
    import tifffile

    with tifffile.TiffFile(path) as tif:
        tags = tif.pages[0].tags
        geotags = []
        for code in GEO_TAGS:
            tag = tags.get(code)
            if tag is not None:
                value = tag.value if isinstance(tag.value, str) else tuple(np.asarray(tag.value).ravel().tolist())
                geotags.append((code, int(tag.dtype), int(tag.count), value))
        spacing, nodata = tiff_georeference(tif.pages[0])
    return RasterInfo((spacing, spacing) if np.isscalar(spacing) else spacing, nodata, geotags)


def write_geotiff(array, path, *, info=None, tile=256, compression="zlib", prefetch=2, progress=None):
    """Write a 2D (or ``(rows, cols, bands)``) array to a tiled GeoTIFF, one band of tiles at a time.

    The array is computed in horizontal bands of ``tile`` rows (a multiple of
    its row chunks when possible), ``prefetch`` bands ahead of the writer on the
    current dask scheduler; only those bands are ever held, never the raster.

    Parameters
    ----------
    array : dask.array.Array or numpy.ndarray
        ``(rows, cols)`` or ``(rows, cols, bands)``, in file order; 3 uint8
        bands are written as RGB.
    path : str or os.PathLike
        The ``.tif`` to write (BigTIFF when over 2 GB): written to a hidden
        temporary name beside it and renamed when complete. It must not be a
        file that ``array`` reads (``ValueError``).
    info : RasterInfo, optional
        Georeferencing to copy (the cell size alone becomes a
        ``ModelPixelScaleTag``); ``info.nodata`` is not copied (products have none).
    tile : int, default: 256
        TIFF tile size, a multiple of 16.
    compression : str or None, default: "zlib"
        Any compression tifffile writes.
    prefetch : int, default: 2
        Bands computed ahead of the one being written.
    progress : callable, optional
        Called with the number of rows written after each band.

    Examples
    --------
    >>> import os, tempfile
    >>> import dask.array as da
    >>> from pvrelief.tiled import write_geotiff
    >>> path = os.path.join(tempfile.mkdtemp(), "out.tif")
    >>> write_geotiff(da.zeros((100, 70), chunks=32, dtype="float32"), path, tile=32)
    >>> import tifffile; tifffile.imread(path).shape
    (100, 70)
    """
    import dask.array as da
    import tifffile

    if not isinstance(array, da.Array):
        array = da.from_array(np.asarray(array), chunks=(tile, -1) + (-1,) * (np.ndim(array) - 2))
    path = check_output(path, source_files(array), name="path")
    if array.ndim not in (2, 3):
        raise ValueError(f"array must be (rows, cols) or (rows, cols, bands), got shape {array.shape}")
    if not isinstance(tile, int) or tile < 16 or tile % 16:
        raise ValueError(f"tile must be a positive multiple of 16, got {tile!r}")
    rows, cols = array.shape[:2]
    # bands of whole row chunks, a multiple of the tile height
    band = max(tile, -(-int(array.chunks[0][0]) // tile) * tile)
    array = array.rechunk({0: band} if array.ndim == 2 else {0: band, 2: -1})
    rgb = array.ndim == 3 and array.shape[2] == 3 and array.dtype == np.uint8
    extratags = list(info.geotags) if info is not None else []
    if info is not None and not any(tag[0] == PIXEL_SCALE_TAG for tag in extratags):  # keep the cell size at least
        extratags.append((PIXEL_SCALE_TAG, 12, 3, (float(info.spacing[0]), float(info.spacing[1]), 0.0)))
    tile_shape = (tile, tile) + array.shape[2:]
    reported = [0]

    def tiles():
        for start, values in _bands(array, band, prefetch):
            for r in range(0, values.shape[0], tile):
                for c in range(0, cols, tile):
                    block = values[r : r + tile, c : c + tile]
                    if block.shape != tile_shape:  # edge tiles are padded, as TIFF stores whole tiles
                        padded = np.zeros(tile_shape, dtype=values.dtype)
                        padded[: block.shape[0], : block.shape[1]] = block
                        block = padded
                    yield block
            if progress is not None:
                reported[0] += values.shape[0]
                progress(values.shape[0])

    nbytes = rows * cols * array.dtype.itemsize * int(np.prod(array.shape[2:], dtype=np.int64))
    with atomic_output(path) as partial:  # an interrupted write leaves no TIFF that looks whole
        tifffile.imwrite(
            os.fspath(partial), tiles(), shape=array.shape, dtype=array.dtype, tile=(tile, tile),
            photometric="rgb" if rgb else "minisblack", planarconfig="contig" if array.ndim == 3 else None,
            compression=compression, extratags=extratags, bigtiff=nbytes > 2**31 - 2**25,
        )  # fmt: skip
    # tifffile stops pulling after the last tile, so the last band is reported here
    if progress is not None and reported[0] < rows:
        progress(rows - reported[0])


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
    >>> open_raster(path)[0].shape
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
        discard(partial)


class _PartialTarget:
    """A Zarr array of a partial store that takes no chunk once the store is discarded.

    After a failed task the scheduler may still run others: without this, their
    writes would bring the removed partial store back.
    """

    def __init__(self, array, store):
        self.array, self.store = array, store
        self.marker = os.path.join(store, "zarr.json")  # the group's metadata: gone once discarded
        self.shape, self.dtype, self.ndim = array.shape, array.dtype, array.ndim

    def __setitem__(self, index, values):
        if os.path.exists(self.marker):
            self.array[index] = values
            if not os.path.exists(self.marker):  # discarded while this chunk was written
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
    >>> [os.path.basename(p) for p in source_files(open_raster(path)[0] * 2)]
    ['dem.zarr']
    """
    import zarr

    found = []
    for array in arrays:
        graph = array.__dask_graph__()
        layers = getattr(graph, "layers", {"original-": graph})
        for name, layer in layers.items():
            if not str(name).startswith("original-"):  # from_array keeps its source in such a layer
                continue
            for value in layer.values():
                value = getattr(value, "value", value)  # a DataNode wraps it in some dask versions
                if isinstance(value, zarr.Array):  # the whole store: writing inside it changes the input
                    root = getattr(value.store, "root", None)
                    if root is not None:
                        found.append(Path(root))
                elif isinstance(getattr(value, "path", None), (str, os.PathLike)):
                    found.append(Path(value.path))
    return found


def _regular(array):
    return all(all(c == chunks[0] for c in chunks[:-1]) and chunks[-1] <= chunks[0] for chunks in array.chunks)
