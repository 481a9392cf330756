"""Terrain: illustrative shading of an elevation raster next to a plain hillshade.

    python examples/dem.py [RASTER.tif|.npy|.npz]

With no argument it uses the Jacksboro fault DEM that ships with matplotlib
(``pvrelief.datasets.load_jacksboro``: 3 arc-second cells converted to metres).
Any raster ``pvrelief.read`` accepts works too; give it its cell size with
``--spacing`` when the file does not carry one. The script writes ``dem.png``.

Set ``PVRELIEF_EXAMPLE_SMALL=1`` for a quick run on a cropped DEM (the tests do).
"""

import argparse
import os

import pyvista as pv

import pvrelief
from pvrelief.shading import set_camera

SMALL = os.environ.get("PVRELIEF_EXAMPLE_SMALL") == "1"

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("raster", nargs="?", help="an elevation raster (default: the Jacksboro DEM)")
parser.add_argument("--spacing", type=float, default=None, help="cell size, in the heights' unit")
args = parser.parse_args()

if args.raster:
    dem = pvrelief.read(args.raster, spacing=args.spacing)
else:
    dem = pvrelief.datasets.load_jacksboro()
if SMALL:  # a 96 x 96 corner
    nx, ny, _ = dem.dimensions
    heights = dem["relief_height"].reshape(ny, nx)[:96, :96]
    dem = pvrelief.height_field(heights, spacing=dem.spacing[:2])

# Scales in samples of one cell: 9 to 35 cells across (valleys, spurs, the fault scarp).
analysis = pvrelief.analyze(dem, scales=(9, 21, 35), directions=8, progress_bar=True)
relief = pvrelief.combine(analysis)

size = (300, 300) if SMALL else (800, 800)
plotter = pv.Plotter(shape=(1, 2), off_screen=True, window_size=(2 * size[0], size[1]))
for k, style in enumerate(["plain", "features"]):
    plotter.subplot(0, k)
    plotter.add_text({"plain": "hillshade", "features": "relief features"}[style], font_size=10)
    actor = pvrelief.add_relief(plotter, relief, style=style)
    set_camera(plotter, actor.relief_surface, grid=True)  # the camera of `pvrelief render`: north up
plotter.screenshot("dem.png")
plotter.close()
print("wrote dem.png")
