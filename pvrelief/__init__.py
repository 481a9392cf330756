"""pvrelief: surface relief analysis and illustrative shading for PyVista and VTK.

The public API; the ``relief`` dataset accessor (``mesh.relief.analyze()``)
is registered on import and through the ``pyvista.accessors`` entry point.
Rendering (``add_relief``, ``screenshot``) is imported on first use, so that
analysis pipelines never load VTK's rendering modules.
"""

from pvrelief.interrupt import install_for_program as _install_for_program

_install_for_program()  # the pvrelief command: Ctrl-C, during the imports below too, exits cleanly

from importlib import import_module  # noqa: E402

from pvrelief.analysis import analyze  # noqa: E402
from pvrelief.combine import combine  # noqa: E402
from pvrelief.decompose import decompose, height_field  # noqa: E402
from pvrelief.io import read  # noqa: E402
from pvrelief.pipeline import ReliefFilter  # noqa: E402

from pvrelief import _accessor  # noqa: F401, E402  (registers dataset.relief)
from pvrelief import arrays, params, workflow  # noqa: E402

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
