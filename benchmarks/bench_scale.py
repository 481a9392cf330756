"""``pvrelief render`` of a scan at growing sizes: time and peak memory per stage, cost per vertex.

Usage::

    python benchmarks/bench_scale.py igea.ply --subdivide 0 1 2 3 --tmp DIR [--repeat 2]
    python benchmarks/bench_scale.py big-scan.ply [other.ply ...]

Each size runs ``python -m pvrelief render MESH -o OUT.png`` in a fresh process
(``--subdivide K``: the mesh Loop-subdivided K times, ``pyvista``'s
``subdivide(K, "loop")``, written as a binary PLY into ``--tmp``, not timed).
The stages are the command's own log lines (read, decompose, analyze and
combine, render), each with the peak resident memory of the process while it
ran, sampled every 50 ms; the whole command's figures are its wall and CPU
time and the kernel's peak resident memory (``getrusage``). With ``--repeat``,
the runs of the sizes alternate and each size's best wall time is kept (its
peak memory is the largest seen). Printed: a table, and each size's cost per
vertex against the first size's.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

# Python's bytecode caches are kept, as an installed package has them (see bench_render.py).
_ENV = {name: value for name, value in os.environ.items() if name != "PYTHONDONTWRITEBYTECODE"}
_STAGE = re.compile(r"^(read|decompose|analyze|combine|render)\b.*\((\d+(?:\.\d+)?) s\)")


def run(mesh: Path, picture: Path) -> dict:
    """One fresh ``pvrelief render``: per stage seconds and peak MB, and the whole command's figures."""
    import psutil

    command = [sys.executable, "-m", "pvrelief", "render", str(mesh), "-o", str(picture)]
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=_ENV)
    watched = psutil.Process(process.pid)
    peak = {"now": 0.0}

    def sample():
        while process.poll() is None:
            try:
                peak["now"] = max(peak["now"], watched.memory_info().rss / 1e6)
            except psutil.Error:
                break
            time.sleep(0.05)

    threading.Thread(target=sample, daemon=True).start()
    stages, log = {}, []
    for line in process.stderr:
        log.append(line)
        found = _STAGE.match(line.strip())
        if found:
            stages[found[1]] = (float(found[2]), peak["now"])
            peak["now"] = 0.0
    _, status, usage = os.wait4(process.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{''.join(log)}")
    return {"wall": time.perf_counter() - start, "cpu": usage.ru_utime + usage.ru_stime,
            "rss": usage.ru_maxrss * 1024 / 1e6, "stages": stages}


def points_of(mesh: Path) -> int:
    """The mesh's point count, read in another process: this one stays small, so that the peak memory of the
    processes it starts is theirs (a forked child counts its parent's pages until it runs the command)."""
    script = "import sys, pyvista as pv; print(pv.read(sys.argv[1]).n_points)"
    return int(subprocess.run([sys.executable, "-c", script, str(mesh)], capture_output=True, text=True,
                              check=True).stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("meshes", nargs="+", type=Path)
    parser.add_argument("--subdivide", type=int, nargs="+", default=None,
                        help="Loop subdivisions of the (one) mesh, each a size (needs --tmp)")
    parser.add_argument("--tmp", type=Path, default=None, help="folder for the subdivided meshes and the pictures")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each size, alternating")
    args = parser.parse_args()
    folder = args.tmp or Path(os.environ.get("TMPDIR", "/tmp"))
    inputs = list(args.meshes)
    if args.subdivide is not None:
        if len(args.meshes) != 1 or args.tmp is None:
            raise SystemExit("--subdivide takes one mesh and --tmp")
        inputs = []
        for times in args.subdivide:
            target = args.tmp / f"{args.meshes[0].stem}-sub{times}.ply"
            if not target.exists():  # (in another process, as above)
                script = ("import sys, pyvista as pv; mesh = pv.read(sys.argv[1]); k = int(sys.argv[3]); "
                          "(mesh.subdivide(k, 'loop') if k else mesh).save(sys.argv[2], binary=True)")
                subprocess.run([sys.executable, "-c", script, str(args.meshes[0]), str(target), str(times)],
                               check=True)
            inputs.append(target)
    sizes = {path: points_of(path) for path in inputs}
    results = {path: [] for path in inputs}
    for k in range(max(1, args.repeat)):
        for path in inputs if k % 2 == 0 else inputs[::-1]:
            results[path].append(run(path, folder / "bench-scale.png"))
    names = ("read", "decompose", "analyze", "combine", "render")
    print(f"{'points':>11} " + " ".join(f"{name:>17}" for name in names)
          + f" {'end to end':>11} {'cpu':>8} {'peak RSS':>9} {'us/vertex':>10} {'ratio':>6}")
    first = None
    for path in inputs:
        best = min(results[path], key=lambda r: r["wall"])
        rss = max(r["rss"] for r in results[path])
        per_vertex = 1e6 * best["wall"] / sizes[path]
        first = first or per_vertex
        cells = []
        for name in names:
            seconds, peak = best["stages"].get(name, (float("nan"), float("nan")))
            cells.append(f"{seconds:7.1f} s {peak:6.0f} MB")
        print(f"{sizes[path]:11,d} " + " ".join(cells) + f" {best['wall']:9.1f} s {best['cpu']:6.0f} s"
              f" {rss:6.0f} MB {per_vertex:10.2f} {per_vertex / first:6.2f}")
    print("(stages: seconds as the command logs them, and the peak resident memory while each ran; ratio: the "
          "cost per vertex against the first size's)")


if __name__ == "__main__":
    main()
