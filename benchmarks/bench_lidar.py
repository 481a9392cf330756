"""LiDAR end to end: a LAZ tile of N points (default 10 million) gridded, analysed, shaded into a COG.

Usage::

    python benchmarks/bench_lidar.py [--points 10000000] [--density 10] [--scales 35 55 75]
        [--directions 8] [--chunk 512] [--keep DIR] [--input TILE.laz]

The tile is made here (laspy + lazrs): a synthetic terrain (rolling hills,
terraces and a road cut) with 80 % ground points (class 2) and 20 % vegetation
(class 5) a few metres above, uniformly scattered at ``--density`` points per
square metre. Then, and timed:

1. reading the LAZ (decompression, all points), in this process;
2. gridding the ground points (mean per cell, small holes interpolated), here;
3. ``pvrelief render-raster TILE.laz -o TILE.tif``, the whole command in a
   fresh process (it reads and grids again, then analyses, combines and shades
   tile by tile on Dask's threads and writes the RGBA Cloud-Optimised GeoTIFF),
   with the command's own step times and its peak resident memory.

Figures are printed; nothing is asserted (speed is measured here, not tested).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np


def make_tile(path, n_points, density, seed=0):
    """Write a LAZ of ``n_points`` over a square of ``n_points / density`` m^2; return its side in metres."""
    import laspy
    import pyproj

    side = float(np.sqrt(n_points / density))
    rng = np.random.default_rng(seed)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales, header.offsets = [0.001] * 3, [500000.0, 4000000.0, 0.0]
    header.add_crs(pyproj.CRS.from_epsg(32633))
    with laspy.open(str(path), mode="w", header=header) as writer:
        for start in range(0, n_points, 2_000_000):
            n = min(2_000_000, n_points - start)
            x, y = rng.uniform(0, side, n), rng.uniform(0, side, n)
            z = terrain(x, y)
            vegetation = rng.random(n) < 0.2
            z = z + np.where(vegetation, rng.uniform(2.0, 15.0, n), rng.normal(0, 0.03, n))
            points = laspy.ScaleAwarePointRecord.zeros(n, header=header)
            points.x, points.y, points.z = x + 500000.0, y + 4000000.0, z
            points.classification = np.where(vegetation, 5, 2).astype(np.uint8)
            writer.write_points(points)
    return side


def terrain(x, y):
    hills = 12.0 * np.sin(x / 97.0) * np.cos(y / 131.0) + 4.0 * np.sin((x + 2 * y) / 41.0)
    terraces = 0.6 * np.round(hills / 1.5)  # field terraces: steps of 0.9 m
    road = -1.5 * np.exp(-(((x - 0.4 * y - 120.0) / 4.0) ** 2))  # a sunken road 8 m wide
    return 200.0 + hills + terraces + road


def peak_rss_mb(who=resource.RUSAGE_SELF):
    return resource.getrusage(who).ru_maxrss / 1024.0  # kilobytes on Linux


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=10_000_000)
    parser.add_argument("--density", type=float, default=10.0, help="points per square metre (default 10)")
    parser.add_argument("--scales", type=int, nargs="+", default=[35, 55, 75])
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--chunk", type=int, default=512)
    parser.add_argument("--keep", default=None, metavar="DIR", help="write the tile and the picture here")
    parser.add_argument("--input", default=None, metavar="TILE.laz", help="use this LAZ instead of making one")
    args = parser.parse_args()

    from pvrelief.lidar import grid_points, read_points

    folder = args.keep or tempfile.mkdtemp(prefix="bench-lidar-")
    os.makedirs(folder, exist_ok=True)
    tile = args.input or os.path.join(folder, "tile.laz")
    if args.input is None:
        start = time.perf_counter()
        side = make_tile(tile, args.points, args.density)
        print(f"made {tile}: {args.points:,} points over {side:.0f} x {side:.0f} m, "
              f"{os.path.getsize(tile) / 2**20:.0f} MB LAZ ({time.perf_counter() - start:.1f} s, not counted)")

    start = time.perf_counter()
    x, y, z, _, what = read_points(tile)
    t_read = time.perf_counter() - start
    start = time.perf_counter()
    elevation, transform = grid_points(x, y, z)
    t_grid = time.perf_counter() - start
    holes = int(np.isnan(elevation).sum())
    print(f"1. read LAZ:  {t_read:7.1f} s  ({what})")
    print(f"2. grid:      {t_grid:7.1f} s  ({elevation.shape[1]} x {elevation.shape[0]} cells of {transform[0]:g} m, "
          f"{holes:,} left nodata)")
    print(f"   peak RSS of reading and gridding: {peak_rss_mb():,.0f} MB")
    del x, y, z, elevation

    out = os.path.join(folder, "tile-relief.tif")
    command = [sys.executable, "-m", "pvrelief", "render-raster", tile, "-o", out, "--scales",
               *map(str, args.scales), "--directions", str(args.directions), "--chunk", str(args.chunk)]
    start = time.perf_counter()
    run = subprocess.run(command, capture_output=True, text=True)
    t_total = time.perf_counter() - start
    if run.returncode != 0:
        sys.exit(f"render-raster failed: {run.stderr.strip()}")
    steps = [line for line in run.stderr.splitlines() if line.strip() and "rows" not in line]
    print(f"3. pvrelief render-raster (read, grid, analyse, combine, shade, COG), a fresh process: "
          f"{t_total:.1f} s, peak RSS {peak_rss_mb(resource.RUSAGE_CHILDREN):,.0f} MB")
    for line in steps:
        print(f"     {line}")
    print(f"   analyse + combine + shade + write, by difference: {t_total - t_read - t_grid:.1f} s")
    print(f"total end to end (step 3): {t_total:.1f} s for {args.points:,} points; picture "
          f"{os.path.getsize(out) / 2**20:.1f} MB at {out}")


if __name__ == "__main__":
    main()
