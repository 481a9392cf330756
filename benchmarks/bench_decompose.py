"""Time pvrelief.decompose on meshes given as paths; optionally render the relief it finds.

Usage::

    python benchmarks/bench_decompose.py MESH [MESH ...] [--scale S] [--subdivide K ...] [--render DIR]

Prints, per mesh, the vertex count, the default (or given) scale, the time of
``decompose`` (best of ``--repeat`` runs), its cost per million vertices and
the spread of the heights. ``--subdivide 0 1 2`` also times each mesh after
``K`` linear subdivisions (each about four times the vertices, the same shape
and default scale): the cost per vertex should not grow with ``K``. With
``--render DIR``, writes ``DIR/<name>_relief.png``: the detailed (input) mesh
coloured by ``relief_height`` (blue below the base, red above) seen along +x, -y and +z, offscreen.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import pvrelief
from pvrelief.params import RELIEF_SCALE_FRACTION


def render(mesh, relief, out: Path) -> None:
    import pyvista as pv

    shown = mesh.copy()
    shown.point_data["relief_height"] = relief["relief_height"]
    limit = float(np.percentile(np.abs(relief["relief_height"]), 98))
    plotter = pv.Plotter(off_screen=True, shape=(1, 3), window_size=(1500, 600))
    for column, view in enumerate([(1, 0, 0), (0, -1, 0), (0, 0, 1)]):
        plotter.subplot(0, column)
        plotter.add_mesh(
            shown.copy(),
            scalars="relief_height",
            cmap="coolwarm",
            clim=(-limit, limit),
            smooth_shading=True,
            show_scalar_bar=column == 2,
            scalar_bar_args={"fmt": "%.2g", "n_labels": 3},
        )
        plotter.add_text(f"view {view}", font_size=8)
        plotter.view_vector(view)
        plotter.camera.zoom(1.3)
    plotter.screenshot(str(out))
    plotter.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", type=Path)
    parser.add_argument("--scale", type=float, default=None, help="scale in mesh units (default: the mesh's)")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--render", type=Path, default=None, metavar="DIR")
    parser.add_argument("--subdivide", type=int, nargs="+", default=[0], metavar="K", help="linear subdivisions")
    args = parser.parse_args()
    print(f"{'mesh':<24} {'vertices':>9} {'scale':>10} {'seconds':>8} {'s/Mvert':>8} {'h p2':>10} {'h p98':>10}")
    for path, times in [(p, k) for p in args.paths for k in args.subdivide]:
        mesh = pvrelief.read(path)
        if times:
            mesh = mesh.triangulate().subdivide(times, "linear")
        name = path.name + (f" /{times}" if times else "")
        if args.scale is None:
            scale = RELIEF_SCALE_FRACTION * float(np.linalg.norm(np.ptp(np.asarray(mesh.points), axis=0)))
        else:
            scale = args.scale
        best = np.inf
        for _ in range(max(1, args.repeat)):
            start = time.perf_counter()
            relief = pvrelief.decompose(mesh, scale=args.scale)
            best = min(best, time.perf_counter() - start)
        p2, p98 = np.percentile(relief["relief_height"], [2, 98])
        per_million = best / mesh.n_points * 1e6
        print(f"{name:<24} {mesh.n_points:>9} {scale:>10.4g} {best:>8.2f} {per_million:>8.2f} {p2:>10.3g} {p98:>10.3g}")
        if args.render is not None:
            args.render.mkdir(parents=True, exist_ok=True)
            render(mesh, relief, args.render / f"{path.stem}{'_sub%d' % times if times else ''}_relief.png")


if __name__ == "__main__":
    main()
