"""The relief actor: a ``pyvista.Actor`` with the relief shading (:mod:`pvrelief.shading.shader`)."""

from __future__ import annotations

import pyvista as pv

from pvrelief.shading.shader import ReliefShading


class ReliefActor(ReliefShading, pv.Actor):
    """A ``pyvista.Actor`` drawing a relief dataset with illustrative shading.

    Made by :func:`pvrelief.add_relief`. Change its style or parameters with
    :meth:`set_relief_params`; read them from :attr:`relief_params`.
    """
