"""Illustrative shading of relief datasets through VTK shader replacements (paper section 5).

``add_relief`` draws a dataset in an ordinary ``pyvista.Plotter``; ``screenshot``
renders one offscreen. The GLSL lives in the repository's ``glsl/`` folder.
"""

from importlib import import_module

from pvrelief.shading.styles import STYLES
from pvrelief.shading.litspheres import default_litspheres, litsphere, load_litsphere

# Imported on first use: the rendering modules of VTK load only for drawing.
_LAZY = {
    "ReliefActor": "pvrelief.shading._actor",
    "add_relief": "pvrelief.shading.api",
    "plot": "pvrelief.shading.api",
    "screenshot": "pvrelief.shading.api",
    "set_relief_params": "pvrelief.shading.api",
}

__all__ = [
    "STYLES",
    "ReliefActor",
    "add_relief",
    "default_litspheres",
    "litsphere",
    "load_litsphere",
    "plot",
    "screenshot",
    "set_relief_params",
]


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pvrelief.shading' has no attribute {name!r}")
