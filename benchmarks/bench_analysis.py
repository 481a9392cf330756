"""Time the relief analysis on a mesh and on a height field given by path.

Usage::

    python benchmarks/bench_analysis.py --mesh igea.ply --grid TM1_564_146.npy [--numpy-size 20000]

Prints, for 8 directions and scales {35}, {75} and {35, 55, 75}: the analysis time
(best of ``--repeat`` runs, after one warm-up that also builds the kernels), vertices
per second and samples per second (walks x samples per walk), then the NumPy
reference on a subset of the input for the OpenCL/NumPy ratio. A height field is also
timed with voids (5% of its cells in square holes of nodata, 5-20 cells wide, seeded),
whose cells near a void take the slower general kernel.
A mesh without ``relief_height`` is decomposed first (not timed). Run the mesh and
the grid in separate processes to read each one's peak memory.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import pyvista as pv

import pvrelief

SCALE_SETS = [(35,), (75,), (35, 55, 75)]


def load_mesh(path):
    mesh = pv.read(path).triangulate().clean()
    if "relief_height" not in mesh.point_data:
        mesh = pvrelief.decompose(mesh)
    return mesh


def load_grid(path):
    values = np.load(path)
    if isinstance(values, np.lib.npyio.NpzFile):
        values = values[values.files[0]]
    return pvrelief.height_field(np.asarray(values, dtype=np.float64), spacing=1.0)


def best_time(function, repeat):
    function()  # warm-up: kernel build, caches
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def report(name, dataset, repeat, numpy_points):
    n = dataset.n_points
    print(f"\n{name}: {n} points")
    timings = {}
    for scales in SCALE_SETS:
        seconds = best_time(lambda: pvrelief.analyze(dataset, scales=scales, directions=8, backend="opencl"), repeat)
        samples = n * 8 * max(scales)
        timings[scales] = seconds
        print(f"  opencl scales={scales!s:14} {seconds:7.3f} s  {n / seconds / 1e3:8.1f} k points/s  "
              f"{samples / seconds / 1e6:8.1f} M samples/s")
    ratio = timings[(35, 55, 75)] / timings[(75,)]
    print(f"  cost of {{35, 55, 75}} / cost of {{75}}: {ratio:.2f}")
    if isinstance(dataset, pv.ImageData):
        voided = with_voids(dataset)
        seconds = best_time(lambda: pvrelief.analyze(voided, scales=(35, 55, 75), directions=8, backend="opencl"),
                            repeat)
        print(f"  with 5% of voids, scales=(35, 55, 75) {seconds:7.3f} s  "
              f"{seconds / timings[(35, 55, 75)]:.2f}x the complete grid's time")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  peak resident memory of the process so far: {peak:.0f} MB")
    subset = subset_of(dataset, numpy_points)
    scales = (35, 55, 75)
    t_np = best_time(lambda: pvrelief.analyze(subset, scales=scales, directions=8, backend="numpy"), 1)
    t_cl = best_time(lambda: pvrelief.analyze(subset, scales=scales, directions=8, backend="opencl"), repeat)
    print(f"  subset of {subset.n_points} points, scales={scales}: numpy {t_np:.2f} s, opencl {t_cl:.3f} s, "
          f"ratio {t_np / t_cl:.0f}x")


def with_voids(grid, fraction=0.05, seed=0):
    """``grid`` with about ``fraction`` of its cells in square voids of nodata, 5-20 cells wide."""
    nx, ny, _ = grid.dimensions
    z = grid.point_data["relief_height"].reshape(ny, nx).astype(np.float64)
    rng = np.random.default_rng(seed)
    void = np.zeros(z.shape, dtype=bool)
    while void.mean() < fraction:
        row, col, size = rng.integers(0, ny), rng.integers(0, nx), rng.integers(5, 21)
        void[row : row + size, col : col + size] = True
    return pvrelief.height_field(np.where(void, -9999.0, z), spacing=grid.spacing[:2], nodata=-9999.0)


def subset_of(dataset, n_points):
    if isinstance(dataset, pv.ImageData):
        nx, ny, _ = dataset.dimensions
        side = int(np.sqrt(n_points))
        z = dataset.point_data["relief_height"].reshape(ny, nx)[:side, :side]
        return pvrelief.height_field(z, spacing=dataset.spacing[:2])
    centre = dataset.points[0]
    order = np.argsort(np.linalg.norm(dataset.points - centre, axis=1))
    keep = np.zeros(dataset.n_points, dtype=bool)
    keep[order[:n_points]] = True
    patch = dataset.extract_points(keep, adjacent_cells=False).extract_surface(algorithm="dataset_surface")
    return patch


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mesh", help="a triangle mesh (e.g. igea.ply)")
    parser.add_argument("--grid", help="a height field as .npy/.npz (e.g. TM1_564_146.npy)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--numpy-points", type=int, default=20000, help="size of the subset for the NumPy ratio")
    args = parser.parse_args()
    if not (args.mesh or args.grid):
        parser.error("give --mesh and/or --grid")
    if args.mesh:
        report(args.mesh, load_mesh(args.mesh), args.repeat, args.numpy_points)
    if args.grid:
        report(args.grid, load_grid(args.grid), args.repeat, args.numpy_points)


if __name__ == "__main__":
    main()
