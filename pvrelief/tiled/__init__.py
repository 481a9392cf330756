"""Relief analysis and shading of rasters larger than memory, on Dask.

Needs the optional dependencies of ``pip install "pvrelief[tiled]"`` (dask, distributed, zarr).
"""

from pvrelief.tiled.analysis import PRODUCTS, ReliefArrays, halo, relief_arrays

__all__ = ["PRODUCTS", "ReliefArrays", "halo", "relief_arrays"]
