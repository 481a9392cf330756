"""pvrelief: surface relief analysis and illustrative shading for PyVista and VTK.

The public API; the ``relief`` dataset accessor (``mesh.relief.analyze()``)
is registered on import and through the ``pyvista.accessors`` entry point.
"""

from pvrelief.analysis import analyze
from pvrelief.combine import combine
from pvrelief.decompose import decompose, height_field
from pvrelief.io import read

from pvrelief import _accessor  # noqa: F401  (registers dataset.relief)

__all__ = ["analyze", "combine", "decompose", "height_field", "read"]
__version__ = "0.1.0"
