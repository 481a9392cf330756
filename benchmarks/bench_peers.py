"""``pvrelief render`` end to end against what a user would run instead, each in fresh processes, in pairs.

Usage::

    python benchmarks/bench_peers.py --dem TM1_564_146.npy --mesh igea.ply [--pairs 5]

- a DEM (``.npy``, 1 m cells): ``python -m pvrelief render DEM -o OUT.png -q``
  against RVT's sky-view factor of the same DEM written as a PNG
  (``rvt.vis.sky_view_factor`` with its defaults, 16 directions and a radius
  of 10 cells, byte-scaled from 0.6375 to 1 as RVT's guide advises, PIL);
- a scan (``.ply``): ``python -m pvrelief render MESH -o OUT.png -q`` against
  PyVista's mean-curvature picture (``pyvista.read``, ``curvature("mean")``,
  colour-mapped between its 2nd and 98th percentiles, an off-screen
  ``Plotter.screenshot`` of the size of pvrelief's picture).

Each pair runs the two commands one after the other, the order alternating
from pair to pair, after one untimed run of each (the file cache and Python's
bytecode caches, as an installed package has them). Printed: every pair's wall
times and peak resident memory, and the median of the pairs' ratios
(pvrelief / peer), what the load of a shared machine disturbs least.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RVT = r"""
import sys
import numpy as np
import rvt.vis
from PIL import Image

dem = np.load(sys.argv[1]).astype(np.float32)
svf = rvt.vis.sky_view_factor(dem=dem, resolution=1.0, compute_svf=True)["svf"]
Image.fromarray(rvt.vis.byte_scale(svf, c_min=0.6375, c_max=1.0)).save(sys.argv[2])
"""

PYVISTA = r"""
import sys
import numpy as np
import pyvista as pv

mesh = pv.read(sys.argv[1])
curvature = mesh.curvature("mean")
plotter = pv.Plotter(off_screen=True, window_size=[int(sys.argv[3]), int(sys.argv[4])])
plotter.add_mesh(mesh, scalars=curvature, cmap="coolwarm", clim=np.percentile(curvature, [2, 98]),
                 show_scalar_bar=False)
plotter.screenshot(sys.argv[2])
"""

# Python's bytecode caches are kept, as an installed package has them (see bench_render.py).
_ENV = {name: value for name, value in os.environ.items() if name != "PYTHONDONTWRITEBYTECODE"}


def run(command: list[str]) -> tuple[float, float]:
    """Wall seconds and peak resident MB of one process."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_ENV)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    error = process.stderr.read().decode(errors="replace")
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{error}")
    return wall, usage.ru_maxrss / 1024.0


def pairs(label: str, ours: list[str], peer: list[str], count: int) -> float:
    run(ours), run(peer)  # untimed: caches
    ratios = []
    print(f"{label}:")
    for k in range(count):
        order = (ours, peer) if k % 2 == 0 else (peer, ours)
        timed = {id(command): run(command) for command in order}
        (t_ours, m_ours), (t_peer, m_peer) = timed[id(ours)], timed[id(peer)]
        ratios.append(t_ours / t_peer)
        print(f"  pair {k + 1}: pvrelief {t_ours:6.2f} s ({m_ours:5.0f} MB)   peer {t_peer:6.2f} s ({m_peer:5.0f} MB)"
              f"   ratio {ratios[-1]:.2f}   ({'pvrelief' if order[0] is ours else 'peer'} first)")
    median = float(np.median(ratios))
    print(f"  median ratio {median:.2f} (min {min(ratios):.2f}, max {max(ratios):.2f}) over {count} pairs")
    return median


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dem", type=Path, help="a DEM as .npy (1 m cells), against RVT's sky-view factor")
    parser.add_argument("--mesh", type=Path, help="a scan (.ply), against PyVista's mean curvature")
    parser.add_argument("--pairs", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        ours_png, peer_png = str(Path(folder) / "ours.png"), str(Path(folder) / "peer.png")
        pvrelief = [sys.executable, "-m", "pvrelief", "render"]
        if args.dem is not None:
            pairs(f"{args.dem.name}: pvrelief render vs RVT sky-view factor",
                  [*pvrelief, str(args.dem), "-o", ours_png, "-q"],
                  [sys.executable, "-c", RVT, str(args.dem), peer_png], args.pairs)
        if args.mesh is not None:
            ours = [*pvrelief, str(args.mesh), "-o", ours_png, "-q"]
            run(ours)
            from PIL import Image

            width, height = Image.open(ours_png).size  # the peer's picture is as large
            pairs(f"{args.mesh.name}: pvrelief render vs PyVista mean curvature ({width} x {height} pixels)", ours,
                  [sys.executable, "-c", PYVISTA, str(args.mesh), peer_png, str(width), str(height)], args.pairs)


if __name__ == "__main__":
    main()
