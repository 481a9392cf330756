"""The size of a scan's glTF export in each encoding, beside its PLY export and the input file.

Usage::

    python benchmarks/bench_gltf_size.py igea.ply [--scales 35 55 75] [--out FOLDER]

Analyses the scan once (as ``pvrelief analyze``), then writes the PLY export
(``save_ply``) and the GLB (``save_glb``) in each encoding (float32, quantized and,
with DracoPy installed, Draco), each with every ``relief_*`` array, with one
(``relief_curvature``) and with none, and prints each file's size and its size
gzip-compressed (what a web server sends with ``Content-Encoding: gzip``), and the
time each GLB took to write (the vertex colours' shading included).
"""

from __future__ import annotations

import argparse
import gzip
import tempfile
import time
from pathlib import Path

import pyvista as pv

import pvrelief
from pvrelief.export import save_ply
from pvrelief.gltf import save_glb


def sizes(path):
    data = Path(path).read_bytes()
    return len(data), len(gzip.compress(data, compresslevel=6))


def row(label, size, gz, seconds=None):
    took = "" if seconds is None else f"   written in {seconds:5.2f} s"
    print(f"{label:36s} {size / 1e6:8.2f} MB   gzip {gz / 1e6:7.2f} MB{took}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scan")
    parser.add_argument("--scales", type=int, nargs="+", default=None,
                        help="sample counts (default: the automatic scale lengths)")
    parser.add_argument("--out", help="folder for the files (default: a temporary one)")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp())
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    relief = pvrelief.workflow.relief(pvrelief.read(args.scan), scales=args.scales and tuple(args.scales))
    print(f"{args.scan}: {relief.n_points} points, {relief.n_cells} triangles "
          f"(analysed in {time.perf_counter() - start:.0f} s)")
    row("input", *sizes(args.scan))
    name = Path(args.scan).stem
    save_ply(relief, out / f"{name}.ply")
    row("PLY export (every array)", *sizes(out / f"{name}.ply"))
    choices = {"every array": None, "relief_curvature": ["relief_curvature"], "no array": []}
    try:
        import DracoPy  # noqa: F401

        encodings = ("float", "quantized", "draco")
    except ImportError:
        encodings = ("float", "quantized")
    for encoding in encodings:
        for label, arrays in choices.items():
            path = out / f"{name}-{encoding}-{label.replace(' ', '_')}.glb"
            start = time.perf_counter()
            save_glb(relief, path, encoding=encoding, arrays=arrays)
            row(f"GLB {encoding} ({label})", *sizes(path), time.perf_counter() - start)
    print(f"files in {out}")


if __name__ == "__main__":
    pv.OFF_SCREEN = True
    main()
