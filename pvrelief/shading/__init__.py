"""Illustrative shading of relief datasets through VTK shader replacements (paper section 5).

``add_relief`` draws a dataset in an ordinary ``pyvista.Plotter``; ``screenshot``
renders one offscreen. The GLSL lives in the repository's ``glsl/`` folder.
"""

import lazy_loader as lazy

from pvrelief.shading.litspheres import default_litspheres, litsphere, load_litsphere
from pvrelief.shading.styles import STYLES

# Imported on first use: the rendering modules of VTK load only for drawing.
__getattr__, __dir__, _ = lazy.attach(
    __name__,
    submod_attrs={"_actor": ["ReliefActor"], "api": ["add_relief", "plot", "screenshot", "set_relief_params"]},
)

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
