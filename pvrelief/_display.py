"""Offscreen rendering, chosen once, when there is no display to draw on."""

from __future__ import annotations

import os
import sys


def has_display() -> bool:
    """Whether a window can be opened: not Linux, or an X or Wayland display is set."""
    return not sys.platform.startswith("linux") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def offscreen_without_display() -> None:
    """Without a display, render offscreen through EGL (VTK would try X first and warn)."""
    if has_display():
        return
    # Read by VTK when it makes a render window; set before any exists.
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    if "pyvista" in sys.modules:
        sys.modules["pyvista"].OFF_SCREEN = True
    else:  # read by PyVista when it is imported, if a job needs it (a raster's picture does not: pvrelief.grids)
        os.environ["PYVISTA_OFF_SCREEN"] = "true"
