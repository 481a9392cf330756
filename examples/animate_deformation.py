"""A base that moves: analyse a relief once, then bend it and write an animation, with no re-analysis.

    python examples/animate_deformation.py [MESH] [--frames 24] [--style combined] [-o deformation.gif]

With no argument the built-in engraved tablet is rolled up, frame by frame,
from flat onto half a cylinder and back (a scroll). With a mesh (a scan such
as a bust), the scan is decomposed and analysed once, then turns its head:
each point twists about the vertical axis by an angle growing with its height.
Each frame moves the base points of the plotted relief in place
(``actor.deform(points)``: new base normals and frames, the relief's normals
carried into them) and renders. The script writes the GIF and, with
``--png-folder``, every frame as a PNG.

Set ``PVRELIEF_EXAMPLE_SMALL=1`` for a quick run on a small tablet (the tests do).
"""

import argparse
import os
from pathlib import Path

import numpy as np
import pyvista as pv
from PIL import Image

import pvrelief

SMALL = os.environ.get("PVRELIEF_EXAMPLE_SMALL") == "1"

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("mesh", nargs="?", help="a mesh file (default: the built-in tablet)")
parser.add_argument("--frames", type=int, default=8 if SMALL else 24, help="frames of the animation")
parser.add_argument("--style", default="combined", help="pvrelief shading style (default: combined)")
parser.add_argument("-o", "--output", default="deformation.gif", help="the GIF to write")
parser.add_argument("--png-folder", default=None, help="also write every frame as a PNG in this folder")
args = parser.parse_args()


def roll(points, amount):
    """The tablet's face (x across, z out of it) rolled onto a cylinder about y: ``amount`` 1 is half a turn."""
    x, y, z = np.asarray(points, dtype=np.float64).T
    if amount < 1e-6:
        return np.c_[x, y, z]
    width = np.ptp(x)
    radius = width / (np.pi * amount)
    theta = (x - x.mean()) / radius
    return np.c_[x.mean() + (radius + z) * np.sin(theta), y, (radius + z) * np.cos(theta) - radius]


def turn_head(points, amount):
    """Each point turned about the vertical (longest) axis by up to 35 degrees times ``amount``, more higher up."""
    points = np.asarray(points, dtype=np.float64)
    up = int(np.argmax(np.ptp(points, axis=0)))
    a, b = [k for k in range(3) if k != up]
    centre = points.mean(axis=0)
    p = points - centre
    s = np.clip((p[:, up] - p[:, up].min()) / np.ptp(p[:, up]), 0, 1) ** 2
    angle = np.radians(35.0) * amount * s
    out = p.copy()
    out[:, a] = np.cos(angle) * p[:, a] - np.sin(angle) * p[:, b]
    out[:, b] = np.sin(angle) * p[:, a] + np.cos(angle) * p[:, b]
    return out + centre


if args.mesh:
    scan = pvrelief.read(args.mesh)
    pose = turn_head
else:
    scan = pvrelief.datasets.load_tablet(resolution=96 if SMALL else 384)
    pose = roll

# The analysis, once: decompose (a scan), analyse and combine.
quick = {"scales": (9, 15, 21)} if SMALL else {}  # the defaults otherwise
relief = pvrelief.workflow.relief(scan, progress_bar=not SMALL, keep_fits=False, **quick)

size = (320, 240) if SMALL else (800, 600)
plotter = pv.Plotter(off_screen=True, window_size=size)
plotter.background_color = "white"
actor = pvrelief.add_relief(plotter, relief, style=args.style)
pvrelief.set_camera(plotter, actor.relief_surface)
plotter.camera.zoom(0.9)  # room for the poses

amounts = np.sin(np.linspace(0.0, np.pi, args.frames)) ** 2  # 0 -> 1 -> 0
pictures = []
for amount in amounts:
    actor.deform(pose(relief.points, amount))  # no analysis: the base moves, the relief goes with it
    plotter.render()
    pictures.append(plotter.screenshot(return_img=True))
plotter.close()

frames = [Image.fromarray(picture) for picture in pictures]
frames[0].save(args.output, save_all=True, append_images=frames[1:], duration=80, loop=0)
print(f"wrote {args.output}: {len(frames)} frames of {size[0]} x {size[1]}")
if args.png_folder:
    folder = Path(args.png_folder)
    folder.mkdir(parents=True, exist_ok=True)
    for k, frame in enumerate(frames):
        frame.save(folder / f"frame-{k:03d}.png")
    print(f"wrote {len(frames)} PNG frames in {folder}")
