"""Illustrative shading of relief datasets through VTK shader replacements (paper section 5).

``add_relief`` draws a dataset in an ordinary ``pyvista.Plotter``; ``screenshot``
renders one offscreen. The GLSL lives in the repository's ``glsl/`` folder.
"""

from pvrelief.shading._actor import STYLES, ReliefActor
from pvrelief.shading.api import add_relief, plot, screenshot, set_relief_params
from pvrelief.shading.litspheres import default_litspheres, litsphere, load_litsphere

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
