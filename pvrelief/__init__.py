"""pvrelief: surface relief analysis and illustrative shading for PyVista and VTK.

The public API; the ``relief`` dataset accessor (``mesh.relief.analyze()``)
is registered on import and through the ``pyvista.accessors`` entry point.
Rendering (``add_relief``, ``screenshot``) is imported on first use, so that
analysis pipelines never load VTK's rendering modules. The ``pvrelief``
command imports its API on first use too: its picture of a raster seen from
above loads neither PyVista nor VTK (:mod:`pvrelief.grids`).
"""

import sys

from pvrelief.interrupt import install_for_program as _install_for_program

_program = _install_for_program()  # the pvrelief command: Ctrl-C, during the imports below too, exits cleanly

import lazy_loader as lazy  # noqa: E402

if "paraview" in sys.modules:
    # PyVista, on import, puts its own output window in place of VTK's. In ParaView that
    # window is where Python's print and VTK's messages go: keep ParaView's.
    from vtkmodules.vtkCommonCore import vtkOutputWindow

    _window = vtkOutputWindow.GetInstance()
    import pyvista  # noqa: F401

    vtkOutputWindow.SetInstance(_window)

if not _program:  # a library user's import: PyVista now, so that offscreen is set on it, not in the environment
    import pyvista  # noqa: F401, E402

from pvrelief._display import offscreen_without_display  # noqa: E402

offscreen_without_display()  # before anything opens a render window: no "bad X server connection"

from pvrelief import arrays, params  # noqa: E402

# Imported on first use (lazy_loader, as scikit-image does): analysis pipelines never load VTK's rendering.
__getattr__, __dir__, _ = lazy.attach(
    __name__,
    submodules=["datasets", "displacement", "workflow"],
    submod_attrs={
        "analysis": ["analyze"], "combine": ["combine"], "decompose": ["decompose"], "deform": ["deform"],
        "height_fields": ["height_field"], "io": ["read"], "pipeline": ["ReliefDeformFilter", "ReliefFilter"],
        "shading": ["add_relief", "screenshot", "set_camera", "set_relief_params"], "viewer.app": ["show"],
    },
)

if not _program or "pyvista" in sys.modules:
    # A library user's import: the API at once, and the accessor registered. (Importing the module
    # pvrelief.combine binds the package's name "combine" to it; the function, imported after it, takes the
    # name back.) The command imports what its job needs.
    from pvrelief import _accessor, workflow  # noqa: F401, E402  (_accessor registers dataset.relief)
    from pvrelief.analysis import analyze  # noqa: E402
    from pvrelief.combine import combine  # noqa: E402
    from pvrelief.decompose import decompose  # noqa: E402
    from pvrelief.deform import deform  # noqa: E402
    from pvrelief.height_fields import height_field  # noqa: E402
    from pvrelief.io import read  # noqa: E402
    from pvrelief.pipeline import ReliefDeformFilter, ReliefFilter  # noqa: E402

__all__ = [
    "ReliefDeformFilter",
    "ReliefFilter",
    "add_relief",
    "analyze",
    "arrays",
    "combine",
    "datasets",
    "decompose",
    "deform",
    "displacement",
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

