"""Time pvrelief.combine() on a mesh: the slider case (new parameters, same analysis).

Usage::

    python benchmarks/bench_combine.py MESH_PATH [--repeat 30] [--fabricate]

The mesh is analysed once with 8 directions x scales (35, 55, 75) (OpenCL). A mesh
without a ``relief_height`` point array (a raw scan) is split into a base and a relief
first with ``pvrelief.decompose`` (default scale). ``--fabricate`` skips the analysis and
uses random fits of the right shape instead.

Printed: the first call (with OpenCL: the features and their combination at once), the
second (which prepares the cached per-cubic features), and the median and minimum of
repeated calls, each with other parameters (a slider), for OpenCL and NumPy.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pyvista as pv

import pvrelief
from pvrelief._opencl import opencl_available

SCALES = (35, 55, 75)
DIRECTIONS = 8


def fabricated_analysis(mesh: pv.PolyData, seed=0) -> pv.PolyData:
    """Random fits of the analysis's shape: curvatures and slopes of a plausible relief."""
    rng = np.random.default_rng(seed)
    n, S = mesh.n_points, len(SCALES)
    dt = 0.5 * float(np.mean(mesh.extract_all_edges().compute_cell_sizes()["Length"]))
    half = np.array([(s - 1) // 2 for s in SCALES]) * dt
    b = rng.normal(size=(n, DIRECTIONS, S, 4)) * [0.1, 0.3, 0.2, 0.1]
    u = b / half[None, None, :, None] ** np.array([-1.0, 0, 1, 2])
    fits = np.concatenate([u, rng.uniform(0, 0.5, (n, DIRECTIONS, S, 1))], -1).astype(np.float32)
    normals = mesh.compute_normals(point_normals=True, cell_normals=False)["Normals"]
    e1 = np.cross(normals, [0.267, 0.535, 0.802])
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    out = mesh.copy()
    out.point_data["relief_fits"] = fits.reshape(n, -1)
    out.point_data["relief_frame"] = e1.astype(np.float32)
    out.point_data["relief_base_normal"] = normals.astype(np.float32)
    out.field_data["relief_scales"] = np.array(SCALES, np.int32)
    out.field_data["relief_directions"] = np.array([DIRECTIONS], np.int32)
    out.field_data["relief_spacing"] = np.array([dt])
    return out


def time_combine(analysis, backend: str, repeat: int):
    start = time.perf_counter()
    pvrelief.combine(analysis, backend=backend)
    first = time.perf_counter() - start
    start = time.perf_counter()
    pvrelief.combine(analysis, backend=backend, gamma=2.0)
    second = time.perf_counter() - start
    times = []
    for k in range(repeat):  # a slider: every call has new parameters
        t = k / max(repeat - 1, 1)
        kwargs = {"gamma": 0.5 + 2 * t, "beta": 2 * t, "scale_weights": (1.0, 1 - t, t),
                  "feature_filter": None if k % 2 else (0.0, 10.0 * t)}
        start = time.perf_counter()
        pvrelief.combine(analysis, backend=backend, **kwargs)
        times.append(time.perf_counter() - start)
    return first, second, float(np.median(times)), float(np.min(times))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh", help="path of a mesh readable by pyvista.read")
    parser.add_argument("--repeat", type=int, default=30, help="timed calls per backend (NumPy: a fifth)")
    parser.add_argument("--fabricate", action="store_true", help="random fits instead of a real analysis")
    args = parser.parse_args()

    mesh = pv.read(args.mesh)
    if not isinstance(mesh, pv.PolyData):
        mesh = mesh.extract_surface()
    if args.fabricate:
        analysis = fabricated_analysis(mesh.triangulate().clean())
        print(f"{args.mesh}: {analysis.n_points} points, FABRICATED random fits, "
              f"{DIRECTIONS} directions x scales {SCALES}")
    else:
        start = time.perf_counter()
        relief = mesh if "relief_height" in mesh.point_data else pvrelief.decompose(mesh)
        decomposed = time.perf_counter() - start
        start = time.perf_counter()
        analysis = pvrelief.analyze(relief, scales=SCALES, directions=DIRECTIONS, backend="auto")
        source = "its relief_height" if relief is mesh else f"relief by pvrelief.decompose in {decomposed:.1f} s"
        print(f"{args.mesh}: {analysis.n_points} points ({source}), analyze with "
              f"{DIRECTIONS} directions x scales {SCALES}: {time.perf_counter() - start:.2f} s")

    backends = (["opencl"] if opencl_available() else []) + ["numpy"]
    for backend in backends:
        repeat = args.repeat if backend == "opencl" else max(args.repeat // 5, 3)
        first, second, median, best = time_combine(analysis, backend, repeat)
        print(f"combine [{backend:6s}] first call {first * 1e3:8.1f} ms, second {second * 1e3:8.1f} ms; "
              f"then median {median * 1e3:7.1f} ms, min {best * 1e3:7.1f} ms over {repeat} calls")


if __name__ == "__main__":
    main()
