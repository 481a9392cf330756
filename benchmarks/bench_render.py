"""Time ``pvrelief render`` with its defaults, end to end and per stage, each in a fresh process.

Usage::

    python benchmarks/bench_render.py INPUT [INPUT ...] [--repeat 3] [--size 1200] [--raster]

Per input (a mesh or a height field, e.g. a ``.npy`` DEM or a ``.ply`` scan):

- ``end to end``: the wall time and peak resident memory of
  ``python -m pvrelief render INPUT -o OUT.png -q`` (best of ``--repeat``
  fresh processes, after one untimed run), what a user waits for;
- the stages, timed inside one more fresh process in the order the command
  runs them: ``import`` (``pvrelief`` and its command line), ``read``,
  ``decompose`` (meshes without heights), ``analyze``, the first ``combine``
  (all the command runs: features and combination at once), a second with other
  parameters (which prepares the per-cubic features for a slider), a third (the
  re-combination of a slider), ``render`` (the picture), and the ratio of the
  first combination to the analysis.

With ``--raster`` (rasters: ``.tif``), also ``pvrelief render-raster INPUT -o
OUT.tif -q`` (default scheduler and tiles, so one piece up to 4 tiles of 512;
best of ``--repeat``) in cells per second, the single-piece ``analyze`` + ``combine`` + per-cell shading
(:func:`pvrelief.shading.cells.shade_cells`, the same style) of the stage process, and
the ratio of their costs per cell.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_STAGES = r"""
import json, sys, time
start = time.perf_counter()
import pvrelief
import pvrelief.cli
from pvrelief import params
from pvrelief.shading.camera import DEFAULT_LONG_SIDE
from pvrelief.shading.picture import picture, save_picture
times = {"import": time.perf_counter() - start}
path, out, size = sys.argv[1], sys.argv[2], int(sys.argv[3])

def timed(name, function, *args, **kwargs):
    start = time.perf_counter()
    result = function(*args, **kwargs)
    times[name] = time.perf_counter() - start
    return result

dataset = timed("read", pvrelief.read, path)
if "relief_height" not in dataset.point_data:
    dataset = timed("decompose", pvrelief.decompose, dataset)
analysis = timed("analyze", pvrelief.analyze, dataset, scales=params.SCALES, directions=params.DIRECTIONS)
combined = timed("combine (first)", pvrelief.combine, analysis)
timed("combine (second)", pvrelief.combine, analysis, gamma=2.0, beta=0.3)
timed("combine (slider)", pvrelief.combine, analysis, gamma=1.5, beta=0.6)
long_side = {"size": None} if size == DEFAULT_LONG_SIDE else {"size": (size, size)}
timed("render", lambda: save_picture(picture(combined, style=params.STYLE, **long_side), out))
import pyvista as pv
if isinstance(combined, pv.ImageData):  # the per-cell shading of render-raster, on the single piece
    from pvrelief.shading.surface import support_length
    from pvrelief.shading.cells import SHADING_INPUTS, shade_cells

    products = {name: combined.point_data[name] for name in SHADING_INPUTS}
    length = support_length(combined, combined.length)
    timed("shade cells", shade_cells, products, style=params.STYLE, support_length=length)
print(json.dumps({"points": dataset.n_points, "times": times}))
"""


# The processes keep Python's bytecode caches, as an installed package has them: with PYTHONDONTWRITEBYTECODE
# set (as on some CI machines) every process would compile pvrelief's modules again (about 0.07 s).
_ENV = {name: value for name, value in os.environ.items() if name != "PYTHONDONTWRITEBYTECODE"}


def _run(command: list[str]) -> tuple[float, float, str]:
    """Wall seconds, peak resident MB and standard output of one process."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_ENV)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    out, err = process.stdout.read(), process.stderr.read()
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({process.returncode}):\n{err}")
    return wall, usage.ru_maxrss / 1024.0, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("inputs", nargs="+", type=Path)
    parser.add_argument("--repeat", type=int, default=3, help="fresh processes per end-to-end figure (best taken)")
    parser.add_argument("--size", type=int, default=1200, help="picture size, the longer side in pixels")
    parser.add_argument("--raster", action="store_true", help="rasters: also time render-raster (see above)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        picture = str(Path(folder) / "picture.png")
        for path in args.inputs:
            command = [sys.executable, "-m", "pvrelief", "render", str(path), "-o", picture, "-q"]
            if args.size != 1200:
                command += ["--size", str(args.size), str(args.size)]
            _run(command)  # not timed: writes the bytecode caches and reads the input into the file cache
            runs = [_run(command)[:2] for _ in range(max(1, args.repeat))]
            wall, rss = min(r[0] for r in runs), min(r[1] for r in runs)
            stages = json.loads(_run([sys.executable, "-c", _STAGES, str(path), picture, str(args.size)])[2])
            times = stages["times"]
            print(f"{path.name}: {stages['points']:,} points")
            print(f"  {'end to end':<18} {wall:7.2f} s   peak RSS {rss:7.0f} MB   (best of {len(runs)})")
            for name, seconds in times.items():
                print(f"  {name:<18} {seconds:7.2f} s")
            print(f"  {'combine / analyze':<18} {times['combine (first)'] / times['analyze']:7.2f}")
            if args.raster and path.suffix.lower() in (".tif", ".tiff"):
                tiled = [sys.executable, "-m", "pvrelief", "render-raster", str(path), "-o",
                         str(Path(folder) / "raster.tif"), "-q"]
                runs = [_run(tiled)[:2] for _ in range(max(1, args.repeat))]
                wall, rss = min(r[0] for r in runs), min(r[1] for r in runs)
                cells = stages["points"]
                single = times["analyze"] + times["combine (first)"] + times["shade cells"]
                print(f"  {'render-raster':<18} {wall:7.2f} s   peak RSS {rss:7.0f} MB   {cells / wall:10,.0f} cells/s")
                print(f"  {'single piece':<18} {single:7.2f} s   (analyze + combine + shade cells)"
                      f"   {cells / single:10,.0f} cells/s")
                print(f"  {'tiled / single':<18} {wall / single:7.2f}   per cell")


if __name__ == "__main__":
    main()
