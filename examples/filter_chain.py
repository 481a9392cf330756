"""PyVista filter chain: decompose, analyze, combine and shade a scan, one call each.

    python examples/filter_chain.py [MESH] [--relief-scale L]

With no argument it uses the built-in engraved tablet. A mesh without the point
array ``relief_height`` (a scan) is first split into a smooth base and relief
heights. The script writes ``filter_chain.png`` (the plain Lambertian rendering
next to three illustrative styles) in the current directory.

Set ``PVRELIEF_EXAMPLE_SMALL=1`` for a quick run on a small tablet (the tests do).
"""

import argparse
import os

import pyvista as pv

import pvrelief
from pvrelief.shading import set_camera

SMALL = os.environ.get("PVRELIEF_EXAMPLE_SMALL") == "1"

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("mesh", nargs="?", help="a mesh file (default: the built-in tablet)")
parser.add_argument("--relief-scale", type=float, default=None, help="largest relief feature, in mesh units")
args = parser.parse_args()

if args.mesh:
    mesh = pv.read(args.mesh)
else:
    mesh = pvrelief.datasets.load_tablet(resolution=64 if SMALL else 256)

# 1. Base surface and heights (only for a scan; the tablet already has relief_height).
if "relief_height" not in mesh.point_data:
    mesh = mesh.relief.decompose(scale=args.relief_scale, progress_bar=True)

# 2. Multi-direction, multi-scale cubic fits: the expensive step, done once.
scales = (9, 15, 21) if SMALL else (35, 55, 75)
analysis = mesh.relief.analyze(scales=scales, directions=8, progress_bar=True)

# 3. Combination across directions and scales: cheap, re-run it to change the weights.
relief = analysis.relief.combine(scale_weights=(1.0, 1.0, 0.5))
print("arrays:", ", ".join(sorted(n for n in relief.point_data.keys() if n.startswith("relief_"))))

# 4. Shading: one subplot per style, all from the same combined dataset.
styles = ["plain", "features", "accessibility", "combined"]
plotter = pv.Plotter(shape=(2, 2), off_screen=True, window_size=(600, 300) if SMALL else (1600, 800))
for k, style in enumerate(styles):
    plotter.subplot(k // 2, k % 2)
    plotter.add_text(style, font_size=10)
    actor = pvrelief.add_relief(plotter, relief, style=style)
    set_camera(plotter, actor.relief_surface)  # the camera of `pvrelief render`: the tablet face on
plotter.screenshot("filter_chain.png")
plotter.close()
print("wrote filter_chain.png")
