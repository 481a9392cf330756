"""Time one frame of relief shading against plain PyVista shading of the same mesh.

Usage::

    python benchmarks/bench_shading.py MESH_PATH [--style combined] [--size 1024x768] [--frames 30] [--analyze]

Without ``--analyze`` the mesh is drawn as it is (``relief_height`` 0) with
combined arrays fabricated from PyVista's mean curvature (plausible values: the
cost of a frame does not depend on them); with ``--analyze`` they come from
``pvrelief.decompose``, ``pvrelief.analyze`` and ``pvrelief.combine``. Prints the median frame time of
each renderer and their ratio, after a warm-up frame that compiles the shaders.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pyvista as pv

import pvrelief
from pvrelief.shading import STYLES


def fabricate_relief(mesh: pv.PolyData, seed: int = 0) -> pv.PolyData:
    """Add plausible combined arrays derived from the mesh's own mean curvature."""
    out = mesh.copy()
    n = out.n_points
    normals = out.point_normals
    curvature = np.asarray(out.curvature("mean"), dtype=np.float64)
    scale = np.percentile(np.abs(curvature), 95) or 1.0
    c = np.clip(curvature / scale, -1.0, 1.0)  # > 0 on convexities for an outward mesh
    rng = np.random.default_rng(seed)
    out.point_data["relief_height"] = np.zeros(n)
    out.point_data["relief_base_normal"] = normals
    out.point_data["relief_detail_normal"] = normals
    out.point_data["relief_membership"] = np.stack([np.clip(c, 0, 1), 1 - np.abs(c), np.clip(-c, 0, 1)], 1)
    out.point_data["relief_alpha"] = rng.uniform(0.6, 1.0, n)
    out.point_data["relief_visibility"] = 1.0 - 0.6 * np.clip(-c, 0, 1)
    edge = float(np.mean(out.extract_all_edges().compute_cell_sizes(area=False, volume=False)["Length"]))
    out.point_data["relief_curvature"] = -c / (20.0 * edge)
    out.point_data["relief_normal"] = normals
    out.field_data["relief_scales"] = np.array([35, 55, 75], np.int32)
    out.field_data["relief_spacing"] = np.array([edge / 2])
    return out


def time_frames(plotters: dict, frames: int) -> dict:
    """Per plotter, the median wall and CPU seconds of one frame.

    The plotters render in turn, frame after frame, so that a machine shared
    with other work slows them alike; CPU time (all threads of this process,
    llvmpipe's included) is the cost that such sharing does not inflate.
    """
    for plotter in plotters.values():
        plotter.render()  # warm-up: shader compilation and buffer upload
        plotter.render_window.WaitForCompletion()
    wall = {name: [] for name in plotters}
    cpu = {name: [] for name in plotters}
    for _ in range(frames):
        for name, plotter in plotters.items():
            plotter.camera.azimuth += 360.0 / frames
            start_wall, start_cpu = time.perf_counter(), time.process_time()
            plotter.render_window.Render()
            plotter.render_window.WaitForCompletion()
            wall[name].append(time.perf_counter() - start_wall)
            cpu[name].append(time.process_time() - start_cpu)
    return {name: (float(np.median(wall[name])), float(np.median(cpu[name]))) for name in plotters}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mesh", help="path of a surface mesh (e.g. igea.ply)")
    parser.add_argument("--style", default="combined", choices=sorted(STYLES))
    parser.add_argument("--size", default="1024x768", help="window size WIDTHxHEIGHT")
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--analyze", action="store_true", help="run analyze and combine instead of fabricating")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))

    mesh = pv.read(args.mesh).extract_surface(algorithm="dataset_surface").triangulate().clean()
    if args.analyze:
        start = time.perf_counter()
        relief = pvrelief.combine(pvrelief.analyze(pvrelief.decompose(mesh)))
        print(f"decompose + analyze + combine: {time.perf_counter() - start:.2f} s")
    else:
        relief = fabricate_relief(mesh)
    print(f"{args.mesh}: {mesh.n_points} points, {mesh.n_cells} triangles, {width}x{height}, {args.frames} frames")

    plain = pv.Plotter(off_screen=True, window_size=[width, height])
    plain.add_mesh(mesh, smooth_shading=True)
    shaded = pv.Plotter(off_screen=True, window_size=[width, height])
    pvrelief.add_relief(shaded, relief, style=args.style)
    times = time_frames({"plain": plain, "relief": shaded}, args.frames)
    plain.close()
    shaded.close()

    (plain_wall, plain_cpu), (relief_wall, relief_cpu) = times["plain"], times["relief"]
    print(f"plain PyVista (smooth shading): {plain_wall * 1e3:7.1f} ms/frame wall, {plain_cpu * 1e3:7.1f} ms CPU")
    print(f"pvrelief style={args.style!r}: {relief_wall * 1e3:7.1f} ms/frame wall, {relief_cpu * 1e3:7.1f} ms CPU")
    print(f"ratio: {relief_wall / plain_wall:.2f}x wall, {relief_cpu / plain_cpu:.2f}x CPU")

if __name__ == "__main__":
    main()
