"""Streaming raster I/O: GDAL rasters and Zarr read lazily, products written band by band or chunk by chunk.

The names of :mod:`pvrelief.tiled.sources` (opening rasters lazily),
:mod:`pvrelief.tiled.writers` (GeoTIFF, COG and Zarr outputs) and
:mod:`pvrelief.tiled.graph` (the files a dask array reads), in one place.
"""

from pvrelief.tiled.graph import source_files
from pvrelief.tiled.sources import RasterInfo, RasterSource, open_raster, open_raster_source
from pvrelief.tiled.writers import write_geotiff, write_zarr

__all__ = ["RasterInfo", "RasterSource", "open_raster", "open_raster_source", "source_files", "write_geotiff",
           "write_zarr"]
