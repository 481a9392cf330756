"""Relief analysis and shading of rasters larger than memory, on Dask.

Needs the optional dependencies of ``pip install "pvrelief[dask]"`` (dask, distributed, zarr).
"""

from pvrelief.tiled.analysis import PRODUCTS, ReliefArrays, halo, relief_arrays
from pvrelief.tiled.io import RasterInfo, open_raster, write_geotiff, write_zarr
from pvrelief.tiled.shading import STYLES, shade, shade_cells

__all__ = [
    "PRODUCTS",
    "STYLES",
    "RasterInfo",
    "ReliefArrays",
    "halo",
    "open_raster",
    "relief_arrays",
    "shade",
    "shade_cells",
    "write_geotiff",
    "write_zarr",
]
