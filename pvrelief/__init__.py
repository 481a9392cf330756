"""pvrelief: surface relief analysis and illustrative shading for PyVista and VTK.

The public API; the ``relief`` dataset accessor (``mesh.relief.analyze()``)
is registered on import and through the ``pyvista.accessors`` entry point.
Rendering (``add_relief``, ``screenshot``) is imported on first use, so that
analysis pipelines never load VTK's rendering modules.
"""

from importlib import import_module

from pvrelief.analysis import analyze
from pvrelief.combine import combine
from pvrelief.decompose import decompose, height_field
from pvrelief.io import read
from pvrelief.pipeline import ReliefFilter

from pvrelief import _accessor  # noqa: F401  (registers dataset.relief)
from pvrelief import arrays, params, workflow

_LAZY = {
    "add_relief": "pvrelief.shading",
    "screenshot": "pvrelief.shading",
    "set_relief_params": "pvrelief.shading",
    "datasets": "pvrelief.datasets",
    "show": "pvrelief.viewer.app",
}

__all__ = [
    "ReliefFilter",
    "add_relief",
    "analyze",
    "arrays",
    "combine",
    "datasets",
    "decompose",
    "height_field",
    "params",
    "read",
    "screenshot",
    "set_relief_params",
    "show",
    "workflow",
]
__version__ = "0.1.0"


def __getattr__(name):
    if name in _LAZY:
        module = import_module(_LAZY[name])
        return module if name == "datasets" else getattr(module, name)
    raise AttributeError(f"module 'pvrelief' has no attribute {name!r}")
