"""Displacement maps: a base mesh with texture coordinates and a displacement image, analysed per texel.

The relief of the displaced surface is analysed on the surface (slices walk on
it across the atlas' seams, lengths measured on it) and stored per texel as
texture maps over the base: :func:`analyze_texels`. The result draws per pixel
in VTK (:func:`pvrelief.add_relief`, :func:`pvrelief.screenshot`, ``pvrelief
render base.obj --displacement disp.png``) and is written as images and as
textured glTF and OBJ files (:mod:`pvrelief.displacement.export`).
"""

from pvrelief.displacement.analysis import analyze_texels, displaced_surface, texel_maps
from pvrelief.displacement.images import read_displacement

__all__ = ["analyze_texels", "displaced_surface", "read_displacement", "texel_maps"]
