"""What dask arrays read: the files and Zarr stores behind their graphs, so that writers never overwrite them."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def is_dask(array) -> bool:
    """Whether ``array`` is a dask array (without importing dask)."""
    # without importing dask: an array of it implies dask.array is loaded
    da = sys.modules.get("dask.array")
    return da is not None and isinstance(array, da.Array)


def source_files(*arrays) -> list:
    """The files and Zarr stores that dask ``arrays`` read (their graphs' data sources).

    Writers check against them that they do not overwrite what they read.

    Examples
    --------
    >>> import os, tempfile
    >>> import dask.array as da
    >>> from pvrelief.tiled import write_zarr, open_raster
    >>> from pvrelief.tiled.graph import source_files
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
