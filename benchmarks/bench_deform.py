"""Time a frame of an animated relief (its base deformed, no re-analysis) against plain shading of the same motion.

Usage::

    python benchmarks/bench_deform.py [MESH_PATH | tablet] [--style combined] [--size 1024x768] [--frames 30]

The mesh (default: the built-in tablet at 512 x 256 points) is decomposed,
analysed and combined once. Then ``--frames`` poses of a twist-and-sway
(each point turned about the vertical axis by an angle that grows with its
height, and the whole leant sideways) are drawn in turn by

- ``relief``: ``ReliefActor.deform(base points)`` (new base normals and frames, the detailed, enhanced and
  base normals carried, the drawn surface rewritten in place) then a render, in ``--style``;
- ``plain``: a PyVista mesh of the detailed surface with smooth shading, its points and ``Normals``
  rewritten in place each frame (area-weighted vertex normals in NumPy, the cheapest honest way to shade a
  moving mesh) then a render;

and, for reference, the same two without any motion (render only). Prints the
median wall and CPU time of a frame of each and the ratio relief / plain, and
the time of ``deform`` alone. The plotters render in turn, frame after frame,
so that a machine shared with other work slows them alike.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pyvista as pv

import pvrelief
from pvrelief._mesh import vertex_normals
from pvrelief.deform import Deformation
from pvrelief.shading import STYLES


def twist(points: np.ndarray, phase: float) -> np.ndarray:
    """The points turned about the vertical (longest) axis by up to 30 degrees, and leant by up to 10."""
    points = np.asarray(points, dtype=np.float64)
    up = int(np.argmax(np.ptp(points, axis=0)))
    a, b = [k for k in range(3) if k != up]
    centre = points.mean(axis=0)
    p = points - centre
    span = float(np.ptp(p[:, up])) or 1.0
    s = (p[:, up] - p[:, up].min()) / span  # 0 at the bottom, 1 at the top
    angle = np.radians(30.0) * np.sin(phase) * s
    c, si = np.cos(angle), np.sin(angle)
    out = p.copy()
    out[:, a], out[:, b] = c * p[:, a] - si * p[:, b], si * p[:, a] + c * p[:, b]
    lean = np.radians(10.0) * np.sin(2 * phase) * s
    out[:, a] += np.sin(lean) * p[:, up]
    out[:, up] = np.cos(lean) * p[:, up]
    return out + centre


def time_frames(steps: dict, frames: int) -> dict:
    """Per name, the median wall and CPU seconds of ``steps[name](k)`` (a frame: update and render)."""
    for step in steps.values():
        step(0)  # warm-up: shader compilation, buffer upload, the deformation's set-up
    wall = {name: [] for name in steps}
    cpu = {name: [] for name in steps}
    for k in range(frames):
        for name, step in steps.items():
            start_wall, start_cpu = time.perf_counter(), time.process_time()
            step(k)
            wall[name].append(time.perf_counter() - start_wall)
            cpu[name].append(time.process_time() - start_cpu)
    return {name: (float(np.median(wall[name])), float(np.median(cpu[name]))) for name in steps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mesh", nargs="?", default="tablet", help="a surface mesh (e.g. igea.ply), or 'tablet'")
    parser.add_argument("--style", default="combined", choices=sorted(STYLES))
    parser.add_argument("--size", default="1024x768", help="window size WIDTHxHEIGHT")
    parser.add_argument("--frames", type=int, default=30)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))

    source = pvrelief.datasets.load_tablet(resolution=512) if args.mesh == "tablet" else pvrelief.read(args.mesh)
    start = time.perf_counter()
    relief = pvrelief.workflow.relief(source, keep_fits=False)
    print(f"{args.mesh}: {relief.n_points:,} points, {relief.n_cells:,} triangles; decompose + analyze + combine "
          f"{time.perf_counter() - start:.1f} s; {width}x{height}, {args.frames} frames, style {args.style!r}")

    phases = np.linspace(0.0, 2 * np.pi, args.frames, endpoint=False)
    bases = [twist(relief.points, phase) for phase in phases]
    deformation = Deformation(relief)  # the detailed surfaces of the plain mesh: b + h n_B on each pose
    detailed = []
    for base in bases:
        frames = deformation.frames(base)
        detailed.append(deformation.detailed_points(frames, deformation.carry(frames)["relief_base_normal"]))
    faces = np.asarray(relief.regular_faces)

    plotters = {}

    def plotter():
        return pv.Plotter(off_screen=True, window_size=[width, height])

    shaded = plotters["relief"] = plotter()
    actor = pvrelief.add_relief(shaded, relief, style=args.style)
    pvrelief.set_camera(shaded, actor.relief_surface)

    plain = plotters["plain"] = plotter()
    mesh = pv.PolyData(detailed[0].copy(), faces=relief.faces)
    mesh.point_data["Normals"] = vertex_normals(detailed[0], faces).astype(np.float32)
    mesh.point_data.active_normals_name = "Normals"
    plain_actor = plain.add_mesh(mesh, smooth_shading=True)
    drawn = plain_actor.mapper.dataset
    plain.camera = shaded.camera.copy()

    still_relief = plotters["relief still"] = plotter()
    pvrelief.add_relief(still_relief, relief, style=args.style)
    still_relief.camera = shaded.camera.copy()
    still_plain = plotters["plain still"] = plotter()
    still_plain.add_mesh(mesh.copy(), smooth_shading=True)
    still_plain.camera = shaded.camera.copy()

    def finish(p):
        p.render_window.Render()
        p.render_window.WaitForCompletion()

    def relief_step(k):
        actor.deform(bases[k])
        finish(shaded)

    def plain_step(k):
        drawn.points[:] = detailed[k]
        drawn.point_data["Normals"][:] = vertex_normals(detailed[k], faces)
        drawn.Modified()
        finish(plain)

    times = time_frames({"relief": relief_step, "plain": plain_step,
                         "relief still": lambda k: finish(still_relief), "plain still": lambda k: finish(still_plain)},
                        args.frames)
    deform_only = []
    for k in range(args.frames):
        start = time.perf_counter()
        actor.deform(bases[k])
        deform_only.append(time.perf_counter() - start)
    for p in plotters.values():
        p.close()

    for name, (wall, cpu) in times.items():
        print(f"{name:>13}: {wall * 1e3:7.1f} ms/frame wall, {cpu * 1e3:7.1f} ms CPU")
    (relief_wall, relief_cpu), (plain_wall, plain_cpu) = times["relief"], times["plain"]
    print(f"animated relief / animated plain: {relief_wall / plain_wall:.2f}x wall, {relief_cpu / plain_cpu:.2f}x CPU")
    still = times["plain still"]
    print(f"animated relief / still plain (render only): {relief_wall / still[0]:.2f}x wall, "
          f"{relief_cpu / still[1]:.2f}x CPU")
    print(f"ReliefActor.deform alone: {np.median(deform_only) * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
