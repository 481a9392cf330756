"""Rasters as GIS people have them, through GDAL (rasterio): georeferenced reading and writing.

- :mod:`~pvrelief.raster.georeference`: where a raster lies (:class:`Georeference`: CRS, transform, nodata,
  heights' unit, kept in a height field's field arrays :data:`GEOREFERENCE_ARRAYS`) and its cells' ground size;
- :mod:`~pvrelief.raster.reading`: any single-band raster GDAL opens, whole (:func:`read_raster`, behind
  :func:`pvrelief.read`) or window by window; :mod:`~pvrelief.raster.zarrstore`: a Zarr store's;
- :mod:`~pvrelief.raster.writing`: the analysis products as one float32 GeoTIFF (:func:`write_products`), a
  picture as a Cloud-Optimised GeoTIFF (:func:`write_cog`), every file complete or none;
- :mod:`~pvrelief.raster.picture`: a height field's shaded picture as a COG over the input (:func:`write_picture`).
"""

import lazy_loader as lazy

from pvrelief.raster.ascii_grid import check_ascii_grid
from pvrelief.raster.georeference import GEOREFERENCE_ARRAYS, Georeference, RasterInfo, degree_lengths
from pvrelief.raster.reading import describe, gdal_reason, is_gdal_raster, open_gdal, read_band, read_raster
from pvrelief.raster.writing import (COG_OPTIONS, DEFAULT_PRODUCTS, STAGED_IN_MEMORY, product_bands, rgba,
                                     write_cog, write_geotiff_rows, write_products)

# Imported on first use: the shading the picture needs stays out of the readers and writers.
__getattr__, __dir__, _ = lazy.attach(__name__, submod_attrs={"picture": ["shade_height_field", "write_picture"]})

__all__ = ["COG_OPTIONS", "DEFAULT_PRODUCTS", "GEOREFERENCE_ARRAYS", "STAGED_IN_MEMORY", "Georeference",
           "RasterInfo", "check_ascii_grid", "degree_lengths", "describe", "gdal_reason", "is_gdal_raster",
           "open_gdal", "product_bands", "read_band", "read_raster", "rgba", "shade_height_field",
           "write_cog", "write_geotiff_rows", "write_picture", "write_products"]
