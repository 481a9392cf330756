"""A height field's shaded picture, one pixel per cell, written as a georeferenced Cloud-Optimised GeoTIFF.

The cells are shaded by :mod:`pvrelief.shading.cells` (the VTK shader's
formulas, seen from above) and written by :func:`pvrelief.raster.writing.write_cog`.
"""

from __future__ import annotations

import numpy as np

from pvrelief import params
from pvrelief.raster.georeference import Georeference
from pvrelief.raster.writing import check_height_field, missing_cells, north_up, rgba, write_cog
from pvrelief.shading.cells import SHADING_INPUTS, shade_cells
from pvrelief.shading.surface import support_length


def shade_height_field(dataset, *, style=params.STYLE, light=params.LIGHT, **shader_params) -> np.ndarray:
    """A combined height field shaded cell by cell, seen from above: RGBA ``uint8``, north up, alpha 0 on missing cells.

    ``shader_params`` are the shading parameters of :func:`pvrelief.shading.cells.shade_cells`
    (``lambda_``, ``enhancement``, ...); the formulas are those of the VTK shader.
    """
    check_height_field(dataset)
    lacking = [name for name in SHADING_INPUTS if name not in dataset.point_data]
    if lacking:
        raise ValueError(f"dataset lacks {', '.join(lacking)}: pass the result of pvrelief.combine()")
    products = {name: north_up(np.asarray(dataset.point_data[name], dtype=np.float64), dataset)
                for name in SHADING_INPUTS}
    length = support_length(dataset, dataset.length)
    picture = shade_cells(products, style=style, support_length=length, light=light, **shader_params)
    return rgba(picture, missing_cells(dataset))


def write_picture(dataset, path, *, style=params.STYLE, light=params.LIGHT, **shader_params) -> None:
    """Write a combined height field's shaded picture as a georeferenced COG (see :func:`shade_height_field`).

    One pixel per cell, with the CRS and transform of the raster it was read
    from; cells without data are transparent (alpha 0).

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np, rasterio, pvrelief
    >>> from pvrelief.shading.georeferenced import write_picture
    >>> z = np.add.outer(np.sin(np.arange(40) / 3), np.cos(np.arange(50) / 4))
    >>> relief = pvrelief.combine(pvrelief.analyze(pvrelief.height_field(z), scales=(5, 9), directions=4))
    >>> path = os.path.join(tempfile.mkdtemp(), "picture.tif")
    >>> write_picture(relief, path, style="features")
    >>> with rasterio.open(path) as f:
    ...     f.count, f.shape, f.profile["tiled"]
    (4, (40, 50), True)
    """
    write_cog(shade_height_field(dataset, style=style, light=light, **shader_params), path,
              georeference=Georeference.of(dataset))
