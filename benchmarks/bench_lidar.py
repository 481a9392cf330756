"""LiDAR end to end: a LAZ of N points (default 10 million), or a folder of tiles, gridded, analysed, shaded.

Usage::

    python benchmarks/bench_lidar.py [--points 10000000] [--tiles K] [--density 10] [--scales 35 55 75]
        [--directions 8] [--chunk 512] [--scheduler threads|local] [--workers 2] [--in-memory] [--grid-only]
        [--keep DIR] [--input PATH ...]

The data are made here (laspy + lazrs), chunk by chunk: a synthetic terrain
(rolling hills, terraces and a road cut) with 80 % ground points (class 2) and
20 % vegetation (class 5) a few metres above, uniformly scattered at
``--density`` points per square metre: one LAZ of ``--points`` points, or with
``--tiles K`` a folder of K square tiles of ``--points`` points each, side by
side (K a square: 4, 9, 16, ...), over one continuous terrain. Then, and timed:

1. (``--in-memory``, one file) reading the LAZ whole and gridding its ground
   points in this process, as ``pvrelief.lidar.grid_points`` does in memory
   (the reference the streaming gridding equals);
2. ``pvrelief render-raster INPUT -o OUT.tif`` (``--grid-only``: the gridding
   alone, to a DEM in Zarr, with its CPU time), the whole command in a fresh
   process: the points streamed into the grid tile by tile (sorted by place,
   a mean per cell, holes joined across tiles and filled), the DEM written to
   Zarr as it goes, then analysed, combined and shaded tile by tile on
   ``--scheduler`` and written as an RGBA Cloud-Optimised GeoTIFF. Its step
   times, its gridding throughput, and the peak resident memory of every one of
   its processes (the command and, with ``--scheduler local``, its workers),
   sampled every 0.1 s from ``/proc``, and the largest total.

Figures are printed; nothing is asserted (speed is measured here, not tested).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

CHUNK = 2_000_000  # points made and written at a time


def make_tile(path, n_points, density, seed=0, origin=(0.0, 0.0)):
    """Write a LAZ of ``n_points`` over a square of ``n_points / density`` m^2 from ``origin``; return its side."""
    import laspy
    import pyproj

    side = float(np.sqrt(n_points / density))
    rng = np.random.default_rng(seed)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales, header.offsets = [0.001] * 3, [500000.0, 4000000.0, 0.0]
    header.add_crs(pyproj.CRS.from_epsg(32633))
    with laspy.open(str(path), mode="w", header=header) as writer:
        for start in range(0, n_points, CHUNK):
            n = min(CHUNK, n_points - start)
            x, y = origin[0] + rng.uniform(0, side, n), origin[1] + rng.uniform(0, side, n)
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


def make_tiles(folder, n_tiles, n_points, density):
    """A folder of ``n_tiles`` tiles of ``n_points`` each, side by side in a square."""
    across = math.isqrt(n_tiles)
    if across * across != n_tiles:
        sys.exit(f"--tiles must be a square number (4, 9, 16, ...), got {n_tiles}")
    side = float(np.sqrt(n_points / density))
    os.makedirs(folder, exist_ok=True)
    for k in range(n_tiles):
        i, j = divmod(k, across)
        make_tile(os.path.join(folder, f"tile_{i:02d}_{j:02d}.laz"), n_points, density, seed=k,
                  origin=(j * side, i * side))
    return side * across


def peak_rss_mb(who=resource.RUSAGE_SELF):
    return resource.getrusage(who).ru_maxrss / 1024.0  # kilobytes on Linux


class TreeMemory(threading.Thread):
    """Sample the resident memory of a process and its descendants every ``period`` s (from /proc)."""

    def __init__(self, pid, period=0.1):
        super().__init__(daemon=True)
        self.pid, self.period = pid, period
        self.peaks = {}  # pid -> (peak MB, command)
        self.total = 0.0
        self.done = threading.Event()
        self.start()

    def tree(self):
        children = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    with open(f"/proc/{entry}/stat") as f:
                        parent = int(f.read().rsplit(")", 1)[1].split()[1])
                    children.setdefault(parent, []).append(int(entry))
                except (OSError, IndexError, ValueError):
                    pass
        found, todo = [], [self.pid]
        while todo:
            pid = todo.pop()
            found.append(pid)
            todo += children.get(pid, [])
        return found

    def run(self):
        while not self.done.wait(self.period):
            total = 0.0
            for pid in self.tree():
                try:
                    with open(f"/proc/{pid}/status") as f:
                        rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:")) / 1024.0
                    with open(f"/proc/{pid}/cmdline", "rb") as f:
                        command = f.read().replace(b"\0", b" ").decode(errors="replace")[:80]
                except (OSError, StopIteration):
                    continue
                total += rss
                if rss > self.peaks.get(pid, (0.0, ""))[0]:
                    self.peaks[pid] = (rss, command)
            self.total = max(self.total, total)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=10_000_000, help="points of the file, or of each tile")
    parser.add_argument("--tiles", type=int, default=0, help="make a folder of this many tiles (a square number)")
    parser.add_argument("--density", type=float, default=10.0, help="points per square metre (default 10)")
    parser.add_argument("--scales", type=int, nargs="+", default=[35, 55, 75])
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--chunk", type=int, default=512)
    parser.add_argument("--scheduler", default="threads", help="render-raster's --scheduler (threads, local)")
    parser.add_argument("--workers", type=int, default=2, help="workers of --scheduler local")
    parser.add_argument("--memory-limit", default="2GB", help="memory limit of each worker of --scheduler local")
    parser.add_argument("--in-memory", action="store_true", help="also read and grid the file in memory")
    parser.add_argument("--grid-only", action="store_true", help="time the gridding alone (to Zarr), not the render")
    parser.add_argument("--keep", default=None, metavar="DIR", help="write the data and the picture here")
    parser.add_argument("--input", default=None, nargs="+", metavar="PATH", help="use these point clouds")
    args = parser.parse_args()

    folder = args.keep or tempfile.mkdtemp(prefix="bench-lidar-")
    os.makedirs(folder, exist_ok=True)
    if args.input is not None:
        inputs = args.input
    elif args.tiles:
        tiles = os.path.join(folder, f"tiles-{args.tiles}x{args.points}")
        start = time.perf_counter()
        if not os.path.isdir(tiles) or len(os.listdir(tiles)) != args.tiles:
            side = make_tiles(tiles, args.tiles, args.points, args.density)
            print(f"made {tiles}: {args.tiles} tiles of {args.points:,} points, {side:.0f} x {side:.0f} m in all, "
                  f"{sum(p.stat().st_size for p in Path(tiles).iterdir()) / 2**20:.0f} MB of LAZ "
                  f"({time.perf_counter() - start:.1f} s, not counted)")
        inputs = [tiles]
    else:
        tile = os.path.join(folder, f"tile-{args.points}.laz")
        if not os.path.exists(tile):
            start = time.perf_counter()
            side = make_tile(tile, args.points, args.density)
            print(f"made {tile}: {args.points:,} points over {side:.0f} x {side:.0f} m, "
                  f"{os.path.getsize(tile) / 2**20:.0f} MB LAZ ({time.perf_counter() - start:.1f} s, not counted)")
        inputs = [tile]
    n_points = sum(_points(p) for p in inputs)

    if args.in_memory:
        from pvrelief.lidar import grid_points, read_points

        start = time.perf_counter()
        x, y, z, _, what = read_points(inputs[0])
        t_read = time.perf_counter() - start
        start = time.perf_counter()
        elevation, transform = grid_points(x, y, z)
        t_grid = time.perf_counter() - start
        print(f"1. in memory: read {t_read:.1f} s ({what}), grid {t_grid:.1f} s ({elevation.shape[1]} x "
              f"{elevation.shape[0]} cells of {transform[0]:g} m), peak RSS {peak_rss_mb():,.0f} MB")
        del x, y, z, elevation

    if args.grid_only:
        grid_alone(inputs, folder, n_points, args)
        return
    out = os.path.join(folder, "relief.tif")
    command = [sys.executable, "-m", "pvrelief", "render-raster", *inputs, "-o", out, "--scales",
               *map(str, args.scales), "--directions", str(args.directions), "--chunk", str(args.chunk),
               "--scheduler", args.scheduler, "--workers", str(args.workers), "--memory-limit", args.memory_limit]
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    memory = TreeMemory(process.pid)
    stdout, stderr = process.communicate()
    t_total = time.perf_counter() - start
    memory.done.set()
    memory.join()
    if process.returncode != 0:
        sys.exit(f"render-raster failed: {stderr.strip()}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    steps = [line.strip() for line in stderr.splitlines() if line.strip() and "rows" not in line]
    print(f"2. pvrelief render-raster of {n_points:,} points ({', '.join(inputs)}), --scheduler {args.scheduler}"
          + (f" --workers {args.workers}" if args.scheduler == "local" else "") + f": {t_total:.1f} s in all")
    for line in steps:
        print(f"     {line}")
    grid = next((float(m.group(1)) for line in steps
                 if (m := re.match(r"grid: .* points/s \(([\d.]+) s\)$", line))), None)
    if grid:
        print(f"   gridding: {grid:.1f} s, {n_points / grid / 1e6:.2f} M points/s (sort, means, holes; DEM to Zarr)")
    peaks = sorted(memory.peaks.values(), reverse=True)
    print(f"   peak RSS of any process: {peaks[0][0]:,.0f} MB ({peaks[0][1].strip()[:60]}); of the largest child "
          f"(getrusage): {peak_rss_mb(resource.RUSAGE_CHILDREN):,.0f} MB; of all at once: {memory.total:,.0f} MB")
    for rss, what in peaks[1:4]:
        print(f"     also {rss:,.0f} MB ({what.strip()[:60]})")
    print(f"   CPU time of the command and its processes: {cpu:.0f} s ({cpu / t_total:.2f} cores busy on average, "
          f"of {os.cpu_count()}); load average {load:.1f} before, {os.getloadavg()[0]:.1f} after (other jobs count)")
    print(f"total end to end: {t_total:.1f} s for {n_points:,} points; picture "
          f"{os.path.getsize(out) / 2**20:.1f} MB at {out}")


GRID_SCRIPT = """
import sys, time, dask
from pvrelief import lidar_stream
from pvrelief.cli.options import Log
from pvrelief.tiled.render import Scheduler
inputs, out, scheduler, workers, limit = sys.argv[1:-4], sys.argv[-4], sys.argv[-3], int(sys.argv[-2]), sys.argv[-1]
with Scheduler(scheduler, workers=workers, memory_limit=limit) as where, dask.config.set(scheduler=where.scheduler):
    start = time.perf_counter()
    gridded = lidar_stream.grid_to_zarr(inputs if len(inputs) > 1 else inputs[0], out, log=Log(False),
                                        compress=False)
    print(f"{time.perf_counter() - start:.2f} {gridded.description}")
"""


def grid_alone(inputs, folder, n_points, args):
    """The gridding alone (to a DEM in Zarr), in a fresh process: its time, its CPU time, its memory."""
    import shutil

    out = os.path.join(folder, "dem.zarr")
    shutil.rmtree(out, ignore_errors=True)
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-c", GRID_SCRIPT, *inputs, out, args.scheduler, str(args.workers),
                                args.memory_limit], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    memory = TreeMemory(process.pid)
    stdout, stderr = process.communicate()
    t_total = time.perf_counter() - start
    memory.done.set()
    memory.join()
    if process.returncode != 0:
        sys.exit(f"gridding failed: {stderr.strip()}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    t_grid, description = stdout.strip().splitlines()[-1].split(" ", 1)
    t_grid = float(t_grid)
    print(f"gridding alone ({', '.join(inputs)}), --scheduler {args.scheduler}: {description}")
    for line in stderr.splitlines():
        if line.strip():
            print(f"     {line.strip()}")
    print(f"   {t_grid:.1f} s: {n_points / t_grid / 1e6:.2f} M points/s; the process {t_total:.1f} s with its start, "
          f"CPU time {cpu:.0f} s ({n_points / cpu / 1e6:.2f} M points per CPU second: "
          f"{2 * n_points / cpu / 1e6:.2f} M points/s on 2 free cores)")
    print(f"   peak RSS of any process {max(m for m, _ in memory.peaks.values()):,.0f} MB, of all at once "
          f"{memory.total:,.0f} MB; load average {load:.1f} before, {os.getloadavg()[0]:.1f} after")
    shutil.rmtree(out, ignore_errors=True)


def _points(path):
    import laspy

    paths = sorted(Path(path).glob("*.la[sz]")) if os.path.isdir(path) else [path]
    total = 0
    for p in paths:
        with laspy.open(str(p)) as reader:
            total += reader.header.point_count
    return total


if __name__ == "__main__":
    main()
