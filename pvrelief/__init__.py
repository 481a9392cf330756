"""pvrelief: surface relief analysis and illustrative shading for PyVista and VTK.

The public API; the ``relief`` dataset accessor (``mesh.relief.analyze()``)
is registered on import and through the ``pyvista.accessors`` entry point.
"""

from pvrelief.analysis import analyze
from pvrelief.decompose import height_field
from pvrelief import datasets
from pvrelief.pipeline import ReliefFilter

from pvrelief import _accessor  # noqa: F401  (registers dataset.relief)

__all__ = ["analyze", "height_field"]
__version__ = "0.1.0"
