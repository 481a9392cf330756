"""Displacement maps per texel: time of the analysis and of a picture, and agreement with the other paths.

    python benchmarks/bench_displacement.py [--texels-per-cm 3.2 6.4] [--repeat 2]

On the built-in inscribed column (``load_inscribed_column``: 256 base
triangles) it prints, per map resolution, the texels, the points of the dense
mesh, the time of ``analyze_texels`` (best of ``--repeat``) and of a 1200 x
800 picture per pixel. Then the agreement figures of the tests, larger: a
plane with a 128 x 128 map against the height-field path on the same heights,
and the cube-mapped sphere (96 texels a chart) against a dense icosphere
(163,842 points) carrying the same relief (mean absolute differences).
"""

import argparse
import time

import numpy as np
import pyvista as pv
from scipy.spatial import cKDTree

import pvrelief
from pvrelief.displacement import analyze_texels, texel_maps
from pvrelief.displacement.atlas import atlas_of, texel_map
from pvrelief.displacement.samples import (
    load_displaced_sphere,
    load_inscribed_column,
    load_textured_plane,
    sphere_relief,
)


def best(function, repeat):
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def column(texels_per_cm, repeat):
    base, values = load_inscribed_column(texels_per_cm=texels_per_cm)
    seconds, relief = best(lambda: analyze_texels(base, values, strength=1.0, midlevel=0.0), repeat)
    drawing, _ = best(lambda: pvrelief.screenshot(relief, window_size=(1200, 800)), repeat)
    k, points = (int(v) for v in relief.field_data["relief_texels_lattice"])
    print(f"column, {texels_per_cm:g} texels/cm: {values.shape[1]} x {values.shape[0]} texels, dense mesh of "
          f"{points:,} points (k = {k}): analysis {seconds:.1f} s, picture {drawing:.2f} s")


def plane(n=128):
    r, c = np.mgrid[0:n, 0:n]
    x, y = (c + 0.5) / n, (n - r - 0.5) / n
    heights = (0.03 * np.sin(2 * np.pi * x / 0.21) * np.cos(2 * np.pi * y / 0.17)
               + 0.02 * np.exp(-((x - 0.5) ** 2 + (y - 0.4) ** 2) / 0.005))
    scales = (9, 17, 25)
    common = {"directions": 8, "vertical_scale": 1.0, "feature_filter": None}
    textured = analyze_texels(load_textured_plane(quads=3), heights / 0.1 + 0.5, strength=0.1,
                              scale_lengths=tuple((s - 1) / n for s in scales), **common)
    grid = pvrelief.workflow.relief(pvrelief.height_field(heights[::-1], spacing=1 / n), scales=scales, **common)
    maps, inner = texel_maps(textured), (slice(13, n - 13), slice(13, n - 13))
    figures = []
    for name in ("membership", "visibility", "curvature", "normal"):
        expected = np.asarray(grid.point_data["relief_" + name]).reshape(n, n, -1)[::-1][inner]
        got = maps[name].reshape(n, n, -1)[inner]
        figures.append(f"{name} {np.abs(got - expected).mean():.4f} (range {np.ptp(expected):.3g})")
    print(f"plane {n} x {n} against the height field: " + ", ".join(figures))


def sphere(chart=96):
    base, values = load_displaced_sphere(quads=8, chart=chart)
    textured = analyze_texels(base, values, strength=0.04)
    dense = pv.Icosphere(radius=1.0, nsub=7)
    dense["relief_height"] = 0.02 * sphere_relief(dense.points)
    reference = pvrelief.workflow.relief(dense, scale_lengths=tuple(textured.field_data["relief_scale_lengths"]))
    atlas = atlas_of(base)
    tmap = texel_map(atlas, values.shape)
    inside = tmap.inside
    points = np.einsum("tc,tcd->td", tmap.bary[inside], atlas.points[atlas.triangles[tmap.triangle[inside]]])
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    _, nearest = cKDTree(np.asarray(reference.points)).query(points)
    maps = texel_maps(textured)
    membership = np.abs(maps["membership"][inside] - reference["relief_membership"][nearest]).mean(axis=1)
    sorted_abs = np.sort(np.abs(points), axis=1)
    seam = sorted_abs[:, 2] - sorted_abs[:, 1] < 0.05
    print(f"sphere, {chart} texels a chart, against a dense icosphere of {dense.n_points:,} points: memberships "
          f"{membership.mean():.4f} mean absolute, {membership[seam].mean():.4f} within 0.05 of a seam")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--texels-per-cm", type=float, nargs="+", default=[3.2, 6.4])
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    for resolution in args.texels_per_cm:
        column(resolution, args.repeat)
    plane()
    sphere()


if __name__ == "__main__":
    main()
