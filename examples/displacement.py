"""Displacement maps: a coarse base mesh with a displacement image, analysed per texel and shaded per pixel.

    python examples/displacement.py [BASE.obj DISPLACEMENT.png|.tif|.exr] [--strength S] [--midlevel M]

With no argument it builds the built-in inscribed column
(``pvrelief.displacement.samples.load_inscribed_column``: a drum of 256
triangles whose displacement map carries the tablet's "SPQR"), saves the map
as an OpenEXR file when the OpenEXR package is there (a float TIFF otherwise)
and reads it back, as a sculpting program's export would be read. It writes

- ``column-relief.png``: the whole base, shaded per pixel through the texture maps;
- ``column-closeup.png``: a close-up of a letter, plain and combined: the picture
  follows the texels, not the 256 triangles of the base;
- ``column-maps/``: the texture maps as PNG images (colours of the style,
  memberships, normal map, visibility, curvature, alpha) and their manifest;
- ``column.glb`` and ``column.obj`` (with ``column.mtl``, ``column-color.png``):
  the base with its colour texture, for three.js, Blender or MeshLab.

Set ``PVRELIEF_EXAMPLE_SMALL=1`` for a quick run on a coarse map (the tests do).
"""

import argparse
import os
import time

import numpy as np
import pyvista as pv

import pvrelief
from pvrelief.displacement import analyze_texels, texel_maps
from pvrelief.displacement.export import save_texture_maps, save_textured_glb, save_textured_obj
from pvrelief.displacement.samples import load_inscribed_column
from pvrelief.io import read_textured_mesh

SMALL = os.environ.get("PVRELIEF_EXAMPLE_SMALL") == "1"

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("files", nargs="*", metavar="FILE", help="a base mesh with texture coordinates and its map")
parser.add_argument("--strength", type=float, default=None, help="Blender's Displace strength (default: 1)")
parser.add_argument("--midlevel", type=float, default=None, help="Blender's Displace midlevel (default: 0.5)")
args = parser.parse_args()

if args.files:
    if len(args.files) != 2:
        parser.error("give a base mesh and its displacement map, or nothing")
    base, displacement = read_textured_mesh(args.files[0]), args.files[1]
    strength = 1.0 if args.strength is None else args.strength
    midlevel = 0.5 if args.midlevel is None else args.midlevel
else:
    base, values = load_inscribed_column(texels_per_cm=2.4 if SMALL else 6.4)
    try:
        import OpenEXR

        displacement = "column.exr"
        with OpenEXR.File({"type": OpenEXR.scanlineimage}, {"Y": values.astype(np.float32)}) as exr:
            exr.write(displacement)
    except ImportError:
        import tifffile

        displacement = "column.tif"
        tifffile.imwrite(displacement, values.astype(np.float32))
    strength, midlevel = 1.0, 0.0  # the map holds the heights themselves, in centimetres

start = time.perf_counter()
relief = analyze_texels(base, displacement, strength=strength, midlevel=midlevel, progress_bar=not SMALL)
rows, cols = (int(v) for v in relief.field_data["relief_texels_shape"])
_, points = (int(v) for v in relief.field_data["relief_texels_lattice"])
print(f"{base.n_cells} base triangles, {cols} x {rows} texels analysed on a dense mesh of {points:,} points "
      f"in {time.perf_counter() - start:.1f} s")

size = (450, 300) if SMALL else (1200, 800)
pvrelief.screenshot(relief, "column-relief.png", window_size=size)
print("wrote column-relief.png")

# A close-up: a parallel camera on the deepest groove, facing it, a quarter of the surface tall.
maps = texel_maps(relief)
concave = maps["membership"][..., 2] * (maps["mask"] == 2)
row, col = np.unravel_index(np.argmax(concave), concave.shape)  # a groove's middle
plotter = pv.Plotter(shape=(1, 2), off_screen=True, window_size=(2 * size[1], size[1]))
for k, style in enumerate(("plain", "combined")):
    plotter.subplot(0, k)
    plotter.add_text(f"{style}, per pixel", font_size=10)
    actor = pvrelief.add_relief(plotter, relief, style=style)
    surface = actor.relief_surface
    uv = np.asarray(surface.point_data["TCoords"])
    target = np.array([(col + 0.5) / cols, 1 - (row + 0.5) / rows])
    focus = np.asarray(surface.points)[np.argmin(np.linalg.norm(uv - target, axis=1))]
    normal = np.asarray(surface.point_data["Normals"])[np.argmin(np.linalg.norm(uv - target, axis=1))]
    plotter.camera.SetParallelProjection(True)
    plotter.camera.focal_point = focus
    plotter.camera.position = focus + surface.length * normal
    plotter.camera.up = (0.0, 1.0, 0.0) if abs(normal[1]) < 0.9 else (0.0, 0.0, 1.0)
    plotter.camera.parallel_scale = 0.12 * surface.length
    plotter.renderer.ResetCameraClippingRange()
plotter.screenshot("column-closeup.png")
plotter.close()
print("wrote column-closeup.png")

for path in save_texture_maps(relief, "column-maps", prefix="column").values():
    print(f"wrote {path}")
save_textured_glb(relief, "column.glb")
print("wrote column.glb")
for path in save_textured_obj(relief, "column.obj").values():
    print(f"wrote {path}")
