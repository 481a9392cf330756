"""Tiled analysis, combination and shading of a large raster on a dask.distributed LocalCluster.

Usage::

    python benchmarks/bench_tiled.py large [--size 20000] [--scales 35 55 75] [--directions 8]
        [--workers 2] [--memory-limit 1GB] [--chunk 512] [--format tif|zarr] [--input DEM.tif]
    python benchmarks/bench_tiled.py ratio [--size 3072] [--scales 35 55 75] [--directions 8]

The scales and directions default to the package's (``pvrelief.params``).

``large`` shades a ``size x size`` float32 raster (synthetic terrain made
chunk by chunk on the workers, never held whole; or ``--input``, read lazily)
into a GeoTIFF (or Zarr) on a temporary folder, and prints the wall time,
cells per second, and the peak resident memory of each worker process
(psutil, sampled every 0.1 s) and of the client (which assembles the GeoTIFF's
bands). A worker that went over its memory limit would have been restarted by
its nanny: the script reports whether the workers' processes are the same at
the end.

``ratio`` runs the same pipeline (to Zarr) on a moderate raster with one and
with two single-threaded workers and prints the speed ratio. The load average
of the machine (``os.getloadavg``) is printed next to every figure: the
workers share the machine's cores with whatever else runs.

Each worker's OpenCL device (pocl on the CPU) is limited to one thread
(``POCL_MAX_PTHREAD_COUNT=1``) so that a worker uses one core, as its one
dask thread does with the NumPy backend.

Measured on a 2-core machine with pocl (OpenCL on the CPU), scales 9 17, 4 directions, tiles of 512:

- ``large --size 20000 --scales 9 17 --directions 4`` (1.6 GB float32 input, 28.8 GB of products, two
  workers of 1 GB): 956 s, 418,000 cells/s, load average about 2.7 (the two workers); peak RSS 598 and
  656 MiB per worker, 646 MiB for the client; no worker restarted. The default scales (35 55 75, 8
  directions) ran at 127,000 cells/s on a 1000 x 1000 DEM (``--input``, machine shared with another
  job) and peaked at about 820 MiB per worker with tiles of 512, 680 MiB with ``--chunk 384``.
- ``ratio --size 3072 --repeat 2``: best 37.7 s with one worker, 20.7 s with two: 1.82x (load average
  0.2 before the one-worker runs, from the runs themselves only).

After the tiles fit and combine only their core (the default scales, 35 55 75 and 8 directions, two
workers of 1 GB, tiles of 512), on the same machine shared with other jobs (load average 13-23):
``large --size 4096``: 725 s wall, no worker restarted, peak RSS 595 and 592 MiB per worker, 309 MiB
for the client; ``large --size 2048``: 21 CPU s per worker (204,000 cells/s on two free cores), against
28 CPU s (152,000 cells/s) for the code before, and peak RSS 577 / 575 MiB against 611 / 618 MiB; with
the faster per-cubic preparation of ``combine`` as well: 11 CPU s per worker (387,000 cells/s on two
free cores), peak RSS 500 / 506 MiB; ``large --size 4096``: 308 s wall (load average 15), 40 CPU s per
worker (418,000 cells/s on two free cores: about 16 minutes for 20000 x 20000), peak RSS 498 / 498 MiB,
308 MiB for the client, no worker restarted.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import threading
import time

import numpy as np

from pvrelief import params


def synthetic_terrain(size, chunk, dtype=np.float32):
    """A rough terrain ``(size, size)`` made tile by tile: a few sinusoids plus hashed noise, no seams."""
    import dask.array as da

    def block(block_info=None):
        (r0, r1), (c0, c1) = block_info[None]["array-location"]
        y, x = np.mgrid[r0:r1, c0:c1].astype(np.float64)
        z = 40.0 * np.sin(x / 900.0) * np.cos(y / 1300.0) + 6.0 * np.sin((x + 2 * y) / 170.0)
        z += 1.5 * np.sin(x / 23.0) * np.sin(y / 31.0)
        noise = np.sin(x * 12.9898 + y * 78.233) * 43758.5453  # a per-cell hash, the same on every tile
        z += 0.2 * (noise - np.floor(noise))
        return z.astype(dtype)

    return da.map_blocks(block, chunks=da.core.normalize_chunks(chunk, (size, size)), dtype=dtype,
                         meta=np.empty((0, 0), dtype))


class MemorySampler:
    """Peak RSS and CPU seconds (user + system, from the start) of the given processes, sampled in a thread."""

    def __init__(self, pids, interval=0.1):
        import psutil

        self.processes = {pid: psutil.Process(pid) for pid in pids}
        self.peak = dict.fromkeys(pids, 0)
        self.cpu = dict.fromkeys(pids, 0.0)
        self._cpu0 = {pid: self._cpu_seconds(p) for pid, p in self.processes.items()}
        self.interval = interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            for pid, process in self.processes.items():
                try:
                    self.peak[pid] = max(self.peak[pid], process.memory_info().rss)
                    self.cpu[pid] = self._cpu_seconds(process) - self._cpu0[pid]
                except Exception:  # a restarted (killed) worker
                    pass
            self._stop.wait(self.interval)

    @staticmethod
    def _cpu_seconds(process):
        times = process.cpu_times()
        return times.user + times.system

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def load():
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"


def pipeline(height, args, spacing=(1.0, 1.0)):
    import pvrelief.tiled

    relief = pvrelief.tiled.relief_arrays(height, spacing=spacing, scales=tuple(args.scales),
                                          directions=args.directions, backend=args.backend)
    return pvrelief.tiled.shade(relief, style=args.style)


def start_cluster(n_workers, args):
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, memory_limit=args.memory_limit,
                           dashboard_address=":0", processes=True)
    client = Client(cluster)
    pids = sorted(client.run(os.getpid).values())
    return cluster, client, pids


def warm_up(client, args):
    """Build the kernels and import everything on every worker (not timed)."""
    # one small compute pinned to each worker (different sizes: different keys), so that each builds its kernels
    workers = list(client.scheduler_info()["workers"])
    futures = [client.compute(pipeline(synthetic_terrain(200 + i, 128), args).sum(), workers=[w],
                              allow_other_workers=False) for i, w in enumerate(workers)]
    client.gather(futures)


def run_large(args):
    import dask

    import pvrelief.tiled
    from pvrelief.tiled.analysis import _n_channels

    if args.input:
        height, info = pvrelief.tiled.open_raster(args.input, chunks=args.chunk)
        height, spacing = height[::-1], info.spacing  # north-up file, analysis wants row 0 at y = 0
    else:
        height, info, spacing = synthetic_terrain(args.size, args.chunk), None, (1.0, 1.0)
    rows, cols = height.shape
    print(f"raster {rows} x {cols} {height.dtype} ({height.nbytes / 1e9:.2f} GB; products "
          f"{rows * cols * _n_channels(len(args.scales)) * 4 / 1e9:.1f} GB float32, "
          f"picture {rows * cols * 3 / 1e9:.2f} GB), "
          f"tiles {args.chunk}, scales {tuple(args.scales)}, {args.directions} directions, backend {args.backend}, "
          f"style {args.style}")
    print(f"{args.workers} workers x 1 thread, memory_limit {args.memory_limit} each")
    cluster, client, pids = start_cluster(args.workers, args)
    try:
        warm_up(client, args)
        image = pipeline(height, args, spacing)
        if args.input:
            image = image[::-1]
        with tempfile.TemporaryDirectory(dir=args.tmp) as folder:
            out = os.path.join(folder, "picture.tif" if args.format == "tif" else "picture.zarr")
            print(f"start: {load()}", flush=True)
            done = [0]

            def progress(n):
                done[0] += n
                if done[0] % (8 * args.chunk) < n or done[0] == rows:
                    print(f"  {done[0]}/{rows} rows, {time.perf_counter() - start:.0f} s, {load()}", flush=True)

            with dask.config.set(scheduler=client), MemorySampler(pids) as memory:
                start = time.perf_counter()
                if args.format == "tif":
                    pvrelief.tiled.write_geotiff(image, out, info=info, tile=256, progress=progress)
                else:
                    pvrelief.tiled.write_zarr(image, out, info=info)
                seconds = time.perf_counter() - start
            size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(out) for f in fs) \
                if os.path.isdir(out) else os.path.getsize(out)
            print(f"wrote {args.format} of {size / 1e6:.0f} MB")
        after = sorted(client.run(os.getpid).values())
    finally:
        client.close()
        cluster.close()
    print(f"\nwall time {seconds:.1f} s, {rows * cols / seconds:,.0f} cells/s, end: {load()}")
    for pid in pids:
        print(f"peak RSS of worker {pid}: {memory.peak[pid] / 2**20:.0f} MiB (memory_limit {args.memory_limit}), "
              f"{memory.cpu[pid]:.0f} CPU s")
    # a loaded machine stretches the wall time, not the work: the workers' CPU time, one core each
    busiest = max(memory.cpu.values())
    print(f"the same on {len(pids)} free cores (the busiest worker's CPU time): about {busiest:.0f} s, "
          f"{rows * cols / max(busiest, 1e-9):,.0f} cells/s")
    print(f"peak RSS of the client: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print("workers restarted: " + ("none" if after == pids else f"yes ({pids} -> {after})"))


def run_ratio(args):
    import dask

    import pvrelief.tiled

    height = synthetic_terrain(args.size, args.chunk)
    print(f"raster {args.size} x {args.size}, tiles {args.chunk}, scales {tuple(args.scales)}, "
          f"{args.directions} directions, backend {args.backend}, best of {args.repeat}")
    seconds = {}
    for n in (1, 2):
        cluster, client, _ = start_cluster(n, args)
        try:
            warm_up(client, args)
            times = []
            for _ in range(args.repeat):
                with tempfile.TemporaryDirectory(dir=args.tmp) as folder, dask.config.set(scheduler=client):
                    before = load()
                    start = time.perf_counter()
                    pvrelief.tiled.write_zarr(pipeline(height, args), os.path.join(folder, "p.zarr"))
                    times.append(time.perf_counter() - start)
                print(f"{n} worker(s): {times[-1]:.1f} s, {args.size**2 / times[-1]:,.0f} cells/s "
                      f"(before: {before}; after: {load()})", flush=True)
            seconds[n] = min(times)
        finally:
            client.close()
            cluster.close()
    print(f"\nspeed-up of 2 workers over 1: {seconds[1] / seconds[2]:.2f}x "
          f"(best {seconds[1]:.1f} s vs {seconds[2]:.1f} s)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mode", choices=("large", "ratio"))
    parser.add_argument("--size", type=int, default=None, help="raster side (default: 20000 large, 3072 ratio)")
    parser.add_argument("--input", default=None, help="large: a GeoTIFF or Zarr elevation raster instead")
    parser.add_argument("--scales", type=int, nargs="+", default=list(params.SCALES))
    parser.add_argument("--directions", type=int, default=params.DIRECTIONS)
    parser.add_argument("--style", default="combined")
    parser.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    parser.add_argument("--chunk", type=int, default=512)
    parser.add_argument("--workers", type=int, default=2, help="large: number of workers")
    parser.add_argument("--memory-limit", default="1GB")
    parser.add_argument("--format", default="tif", choices=("tif", "zarr"))
    parser.add_argument("--repeat", type=int, default=2, help="ratio: runs per worker count")
    parser.add_argument("--tmp", default=None, help="folder for the temporary output")
    args = parser.parse_args()
    if args.size is None:
        args.size = 20000 if args.mode == "large" else 3072
    # one core per worker with pocl as well (workers inherit the environment)
    os.environ.setdefault("POCL_MAX_PTHREAD_COUNT", "1")
    np.seterr(all="ignore")
    (run_large if args.mode == "large" else run_ratio)(args)


if __name__ == "__main__":
    main()
