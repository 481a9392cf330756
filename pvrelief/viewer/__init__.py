"""The relief explorer: a trame application with server-side VTK rendering.

``serve(dataset)`` runs it as a web page (the ``pvrelief view`` command);
``show(dataset)`` displays it in a Jupyter notebook. Needs the ``viewer``
extra: ``pip install "pvrelief[viewer]"`` (trame, trame-vtk, trame-vuetify).
"""

from pvrelief.viewer.app import ReliefViewer, ViewerWidget, serve, show
from pvrelief.viewer.session import COMBINE_PARAMS, LITSPHERE_SETS, SHADER_PARAMS, ReliefSession

__all__ = [
    "COMBINE_PARAMS",
    "LITSPHERE_SETS",
    "SHADER_PARAMS",
    "ReliefSession",
    "ReliefViewer",
    "ViewerWidget",
    "serve",
    "show",
]
