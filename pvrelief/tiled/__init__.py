"""Relief analysis and shading of rasters larger than memory, tile by tile, on Dask.

Needs the optional dependencies of ``pip install "pvrelief[dask]"`` (dask, distributed, zarr, xarray).

A height field held as a ``dask.array`` (or an ``xarray.DataArray`` backed by
one) is analysed and combined tile by tile with ``dask.array.map_overlap``:
each tile is extended by a halo of half the largest support plus one cell
(:func:`halo`) and its core analysed with the single-piece code (the halo's
cells are samples only: only the core is fitted and combined).
The result equals ``pvrelief.combine(pvrelief.analyze(pvrelief.height_field(...)))``
to float32 precision whatever the tiles, including tiles smaller than the
support: there are no seams. Everything is lazy and runs on any dask
scheduler: threads, or a ``dask.distributed`` cluster.

A height field held in memory can be analysed whole by the same code, without
Dask: ``relief_job(height, ...).run(height)`` (NumPy products; :func:`shade`
shades them at once). ``pvrelief render-raster`` does so for rasters of at most
four tiles.

Shading needs no VTK: :func:`shade` evaluates the formulas of the shader
(lit-sphere features, accessibility, radiance scaling, ...) on each cell,
seen from above with one fixed light, into an RGB ``uint8`` raster.

Rasters are read lazily from anything GDAL reads (window by window) or Zarr
(:func:`open_raster`; a LAS/LAZ is gridded in memory first, its points
streamed; :func:`pvrelief.tiled.render.render_raster` grids point clouds of
any size and mosaics of tiles tile by tile, :mod:`pvrelief.lidar_stream`) and written band
by band to a tiled GeoTIFF or Cloud-Optimised GeoTIFF (:func:`write_geotiff`,
with the input's CRS and transform) or chunk by chunk to Zarr
(:func:`write_zarr`): the raster is never held whole, so a worker's memory is
bounded by a few tiles.

Examples
--------
From Python, on a LocalCluster of two workers::

    from dask.distributed import Client, LocalCluster
    import pvrelief.tiled

    client = Client(LocalCluster(n_workers=2, threads_per_worker=1, memory_limit="2GB"))
    dem, info = pvrelief.tiled.open_raster("dem.tif", chunks=512)  # north up, lazy
    relief = pvrelief.tiled.relief_arrays(dem[::-1], spacing=info.spacing, nodata=info.nodata,
                                          scales=(9, 17, 25), directions=8)
    picture = pvrelief.tiled.shade(relief, style="combined", light=(315, 45))
    pvrelief.tiled.write_geotiff(picture[::-1], "dem-relief.tif", info=info, cog=True)  # north up again

From the command line (``pvrelief render-raster --help`` lists the options)::

    pvrelief render-raster dem.tif -o dem-relief.tif --style features
    pvrelief render-raster big.tif -o big-relief.tif --scheduler local --workers 2 --memory-limit 1GB
    pvrelief render-raster big.zarr -o big-relief.zarr --products --scheduler tcp://10.0.0.5:8786

Memory: a worker holds a few extended tiles at once; with ``--chunk 512`` and
the default products this is a few hundred MB per worker thread, whatever
the raster's size (``benchmarks/bench_tiled.py`` measures it).
"""

from pvrelief.shading.cells import CellShader, shade_cells
from pvrelief.shading.styles import STYLES
from pvrelief.tiled.analysis import PRODUCTS, ReliefArrays, ReliefJob, halo, relief_arrays, relief_job
from pvrelief.tiled.shading import shade
from pvrelief.tiled.sources import RasterInfo, open_raster
from pvrelief.tiled.writers import write_geotiff, write_zarr

__all__ = [
    "CellShader",
    "PRODUCTS",
    "STYLES",
    "RasterInfo",
    "ReliefArrays",
    "ReliefJob",
    "halo",
    "open_raster",
    "relief_arrays",
    "relief_job",
    "shade",
    "shade_cells",
    "write_geotiff",
    "write_zarr",
]
