"""Height fields held in NumPy: the 2D ``pyvista.ImageData`` of the command's pictures of rasters, without VTK.

``pvrelief render dem.tif -o dem.png`` reads a raster, analyses and combines
it band by band (:func:`pvrelief.blocks.relief_bands`) and draws it seen from
above (:mod:`pvrelief.shading.topdown`): NumPy and OpenCL, no VTK. Importing
VTK and PyVista takes 0.3-0.45 s, a quarter of that whole job on a
1000 x 1000 DEM; so the command holds such a raster as a :class:`Grid`: the
attributes of an ``ImageData`` that this path reads (dimensions, origin,
spacing, point and field arrays), run through the same code as an
``ImageData`` would be, for the same picture. The path tells a height field
by :func:`is_image` (either kind), a mesh by :func:`is_polydata`: neither
imports PyVista, since a dataset of PyVista's exists only once it is imported.
"""

from __future__ import annotations

import sys

import numpy as np

__all__ = ["Grid", "is_dataset", "is_image", "is_polydata"]


class Arrays(dict):
    """A grid's point or field arrays by name, as PyVista's ``DataSetAttributes`` are read and written here."""

    def remove(self, name) -> None:
        del self[name]


class Grid:
    """A flat image (``z`` = the origin's) of ``dimensions`` points, its arrays in NumPy; see the module.

    Parameters
    ----------
    dimensions : tuple of int
        ``(nx, ny, nz)`` points, as ``pyvista.ImageData``'s.
    spacing, origin : tuple of float
        As ``pyvista.ImageData``'s.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.grids import Grid, is_image
    >>> grid = Grid(dimensions=(4, 3, 1), spacing=(0.5, 0.5, 1.0))
    >>> grid.point_data["relief_height"] = np.zeros(grid.n_points)
    >>> grid.bounds, is_image(grid), is_image(np.zeros(3))
    ((0.0, 1.5, 0.0, 1.0, 0.0, 0.0), True, False)
    """

    def __init__(self, *, dimensions, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0)):
        self.dimensions = tuple(int(n) for n in dimensions)
        self.spacing = tuple(float(d) for d in spacing)
        self.origin = tuple(float(o) for o in origin)
        self.point_data = Arrays()
        self.field_data = Arrays()

    @property
    def n_points(self) -> int:
        return int(np.prod(self.dimensions))

    @property
    def bounds(self) -> tuple[float, ...]:
        return tuple(v for o, d, n in zip(self.origin, self.spacing, self.dimensions) for v in (o, o + d * (n - 1)))

    def copy(self, deep=True) -> Grid:
        """A new grid with these arrays (copies of them unless ``deep`` is ``False``)."""
        other = Grid(dimensions=self.dimensions, spacing=self.spacing, origin=self.origin)
        for mine, theirs in ((self.point_data, other.point_data), (self.field_data, other.field_data)):
            theirs.update({name: np.array(values) if deep else values for name, values in mine.items()})
        return other

    def to_pyvista(self):
        """The ``pyvista.ImageData`` of this grid, with its arrays (shared): for the paths that need VTK's dataset."""
        import pyvista as pv

        image = pv.ImageData(dimensions=self.dimensions, spacing=self.spacing, origin=self.origin)
        image.point_data.update(self.point_data)
        image.field_data.update(self.field_data)
        return image


def is_dataset(dataset) -> bool:
    """Whether ``dataset`` is a :class:`Grid` or a ``pyvista.DataSet``."""
    return isinstance(dataset, Grid) or _is_pyvista(dataset, "DataSet")


def is_image(dataset) -> bool:
    """Whether ``dataset`` is a :class:`Grid` or a ``pyvista.ImageData``."""
    return isinstance(dataset, Grid) or _is_pyvista(dataset, "ImageData")


def is_polydata(dataset) -> bool:
    """Whether ``dataset`` is a ``pyvista.PolyData``."""
    return _is_pyvista(dataset, "PolyData")


def _is_pyvista(dataset, kind) -> bool:
    pyvista = sys.modules.get("pyvista")  # not imported: no dataset of its can exist
    return pyvista is not None and isinstance(dataset, getattr(pyvista, kind))
