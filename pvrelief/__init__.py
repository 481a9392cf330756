"""pvrelief: surface relief analysis and illustrative shading for PyVista and VTK.

The public API; the ``relief`` dataset accessor (``mesh.relief.analyze()``)
is registered on import and through the ``pyvista.accessors`` entry point.
"""

from pvrelief.analysis import analyze
from pvrelief.decompose import height_field
from pvrelief.shading import add_relief, screenshot, set_relief_params

from pvrelief import _accessor  # noqa: F401  (registers dataset.relief)

__all__ = ["add_relief", "analyze", "height_field", "screenshot", "set_relief_params"]
__version__ = "0.1.0"
