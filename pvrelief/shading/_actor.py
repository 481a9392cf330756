"""The relief actor: a ``pyvista.Actor`` with the relief shading (:mod:`pvrelief.shading.shader`)."""

from __future__ import annotations

import pyvista as pv

from pvrelief.shading.shader import ReliefShading
from pvrelief.shading.textured import TexturedShading


class ReliefActor(ReliefShading, pv.Actor):
    """A ``pyvista.Actor`` drawing a relief dataset with illustrative shading.

    Made by :func:`pvrelief.add_relief`. Change its style or parameters with
    :meth:`set_relief_params`; read them from :attr:`relief_params`.
    """


class TexturedReliefActor(TexturedShading, pv.Actor):
    """A ``pyvista.Actor`` drawing a textured relief (:mod:`pvrelief.shading.textured`) shaded per pixel.

    Made by :func:`pvrelief.add_relief` for a dataset of
    :func:`pvrelief.displacement.analyze_texels`; the interface of :class:`ReliefActor`.
    """


def relief_actor(dataset, **relief_params):
    """The actor of ``dataset``: a :class:`TexturedReliefActor` for a textured relief, else a :class:`ReliefActor`."""
    from pvrelief.shading.texels import is_textured

    return (TexturedReliefActor if is_textured(dataset) else ReliefActor)(dataset, **relief_params)
