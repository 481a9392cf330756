"""pvrelief: surface relief analysis and illustrative shading for PyVista and VTK.

The public API; the ``relief`` dataset accessor (``mesh.relief.analyze()``)
is registered on import and through the ``pyvista.accessors`` entry point.
Rendering (``add_relief``, ``screenshot``) is imported on first use, so that
analysis pipelines never load VTK's rendering modules.
"""

import sys
from importlib import import_module

if "paraview" in sys.modules:
    # PyVista, on import, puts its own output window in place of VTK's. In ParaView that
    # window is where Python's print and VTK's messages go: keep ParaView's.
    from vtkmodules.vtkCommonCore import vtkOutputWindow

    _window = vtkOutputWindow.GetInstance()
    import pyvista  # noqa: F401

    vtkOutputWindow.SetInstance(_window)

from pvrelief._display import offscreen_without_display

offscreen_without_display()  # before anything opens a render window: no "bad X server connection"

from pvrelief.analysis import analyze  # noqa: E402
from pvrelief.combine import combine  # noqa: E402
from pvrelief.decompose import decompose, height_field  # noqa: E402
from pvrelief.io import read  # noqa: E402
from pvrelief.pipeline import ReliefFilter  # noqa: E402

from pvrelief import _accessor  # noqa: E402, F401  (registers dataset.relief)
from pvrelief import arrays, params, workflow  # noqa: E402

_LAZY = {
    "add_relief": "pvrelief.shading",
    "screenshot": "pvrelief.shading",
    "set_camera": "pvrelief.shading",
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
    "set_camera",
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
