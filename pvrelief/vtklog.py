"""VTK's messages routed away from the terminal: into Python warnings, or nowhere.

VTK prints its warnings and errors through ``vtkOutputWindow`` and its log
(``vtkLogger``, e.g. "bad X server connection" before falling back to EGL)
straight to stderr, past ``-q`` and past the one-line error messages of the
``pvrelief`` command. :func:`route_vtk_messages` silences both streams;
readers' complaints still reach the caller, since PyVista turns the errors of
its readers and filters into Python warnings and exceptions through observers.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import logging
import sys

__all__ = ["route_vtk_messages"]

_window = None


def route_vtk_messages() -> None:
    """Keep VTK's output window and log off stderr for the rest of the process (idempotent).

    The messages are kept in a ``vtkStringOutputWindow`` (``PVRELIEF_DEBUG=1``
    leaves VTK's defaults in place, to see them). Before VTK is imported, this
    is done as soon as it is (a job that never needs VTK never loads it).

    Examples
    --------
    >>> from pvrelief.vtklog import route_vtk_messages
    >>> route_vtk_messages()
    """
    import os

    if _window is not None or os.environ.get("PVRELIEF_DEBUG"):
        return
    if "vtkmodules" in sys.modules:
        _route()
    elif not any(isinstance(finder, _RouteOnImport) for finder in sys.meta_path):
        sys.meta_path.insert(0, _RouteOnImport())


class _RouteOnImport(importlib.abc.MetaPathFinder):
    """Routes VTK's messages right after the package ``vtkmodules`` is first imported, then leaves.

    (The package, not ``vtkCommonCore``: the package puts a finder of its own first, which finds its modules.)
    """

    def find_spec(self, name, path, target=None):
        if name != "vtkmodules":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)  # by the other finders
        if spec is not None and spec.loader is not None:
            load = spec.loader.exec_module

            def exec_module(module):
                load(module)
                _route()

            spec.loader.exec_module = exec_module
        return spec


def _route() -> None:
    global _window
    from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow, vtkStringOutputWindow

    _window = vtkStringOutputWindow()
    vtkOutputWindow.SetInstance(_window)
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    # PyVista's observers log each VTK error on the root logger too, which Python prints when nothing is
    # configured; the same errors come back as PyVista's warnings and exceptions.
    logging.getLogger().addFilter(_not_pyvista)


def _not_pyvista(record) -> bool:
    return "pyvista" not in record.pathname
