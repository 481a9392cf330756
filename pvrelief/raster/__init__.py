"""Rasters as GIS people have them, through GDAL (rasterio): georeferenced reading and writing.

- :mod:`~pvrelief.raster.georeference`: where a raster lies (:class:`Georeference`: CRS, transform, nodata,
  heights' unit, kept in a height field's field arrays :data:`GEOREFERENCE_ARRAYS`) and its cells' ground size;
- :mod:`~pvrelief.raster.reading`: any single-band raster GDAL opens, whole (:func:`read_raster`, behind
  :func:`pvrelief.read`) or window by window; :mod:`~pvrelief.raster.zarrstore`: a Zarr store's;
- :mod:`~pvrelief.raster.writing`: the analysis products as one float32 GeoTIFF (:func:`write_products`), a
  picture as a Cloud-Optimised GeoTIFF (:func:`write_cog`), every file complete or none.

A height field's shaded picture as a COG over the input is :func:`pvrelief.shading.georeferenced.write_picture`'s.
"""

from pvrelief.raster.ascii_grid import check_ascii_grid
from pvrelief.raster.georeference import GEOREFERENCE_ARRAYS, Georeference, RasterInfo, degree_lengths
from pvrelief.raster.reading import describe, gdal_reason, is_gdal_raster, open_gdal, read_band, read_raster
from pvrelief.raster.writing import (
                                     COG_OPTIONS,
                                     DEFAULT_PRODUCTS,
                                     STAGED_IN_MEMORY,
                                     bands_of,
                                     product_bands,
                                     rgba,
                                     write_cog,
                                     write_geotiff_rows,
                                     write_products,
)

__all__ = ["COG_OPTIONS", "DEFAULT_PRODUCTS", "GEOREFERENCE_ARRAYS", "STAGED_IN_MEMORY", "Georeference",
           "RasterInfo", "check_ascii_grid", "degree_lengths", "describe", "gdal_reason", "is_gdal_raster",
           "open_gdal", "bands_of", "product_bands", "read_band", "read_raster", "rgba", "write_cog",
           "write_geotiff_rows", "write_products"]
