"""The size of a scan's glTF export in each encoding, beside its PLY export and the input file.

Usage::

    python benchmarks/bench_gltf_size.py igea.ply [--scales 35 55 75] [--out FOLDER]

Analyses the scan once (as ``pvrelief analyze``), then writes the PLY export
(``save_ply``) and the GLB (``save_glb``) quantized and float32, each with every
``relief_*`` array, with one (``relief_curvature``) and with none, and prints
each file's size, and its size gzip-compressed (what a web server sends with
``Content-Encoding: gzip``). With DracoPy installed it also prints the size of
a Draco buffer of the same surface (16-bit positions, 10-bit normals, the
colours, the arrays as float32 attributes): what ``KHR_draco_mesh_compression``
would hold, for comparison; pvrelief does not write Draco.
"""

from __future__ import annotations

import argparse
import gzip
import tempfile
import time
from pathlib import Path

import numpy as np
import pyvista as pv

import pvrelief
from pvrelief.export import exported_surface, save_ply
from pvrelief.gltf import save_glb


def sizes(path):
    data = Path(path).read_bytes()
    return len(data), len(gzip.compress(data, compresslevel=6))


def row(label, size, gz=None):
    mb = f"{size / 1e6:8.2f} MB"
    print(f"{label:44s} {mb}" + ("" if gz is None else f"   gzip {gz / 1e6:7.2f} MB"))


def draco_size(relief, arrays):
    try:
        import DracoPy
    except ImportError:
        return None
    surface, colors, available = exported_surface(relief)
    faces = np.asarray(surface.faces).reshape(-1, 4)[:, 1:].astype(np.uint32)
    generic = {index: available[name].astype(np.float64) for index, name in enumerate(arrays, start=10)}
    buffer = DracoPy.encode(np.asarray(surface.points, np.float64), faces, quantization_bits=16, compression_level=7,
                            colors=colors, normals=np.asarray(surface.point_data["Normals"], np.float64),
                            normal_quantization_bits=10, generic_attributes=generic or None)
    return len(buffer)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scan")
    parser.add_argument("--scales", type=int, nargs="+", default=[35, 55, 75])
    parser.add_argument("--out", help="folder for the files (default: a temporary one)")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp())
    start = time.perf_counter()
    relief = pvrelief.workflow.relief(pvrelief.read(args.scan), scales=tuple(args.scales))
    print(f"{args.scan}: {relief.n_points} points, {relief.n_cells} triangles "
          f"(analysed in {time.perf_counter() - start:.0f} s)")
    row("input", *sizes(args.scan))
    name = Path(args.scan).stem
    save_ply(relief, out / f"{name}.ply")
    row("PLY export (every array)", *sizes(out / f"{name}.ply"))
    _, _, available = exported_surface(relief)
    choices = {"every array": None, "relief_curvature": ["relief_curvature"], "no array": []}
    for encoding in ("float", "quantized"):
        for label, arrays in choices.items():
            path = out / f"{name}-{encoding}-{label.replace(' ', '_')}.glb"
            save_glb(relief, path, encoding=encoding, arrays=arrays)
            row(f"GLB {encoding} ({label})", *sizes(path))
    for label, arrays in choices.items():
        size = draco_size(relief, list(available) if arrays is None else arrays)
        if size is not None:
            row(f"Draco buffer, for comparison ({label})", size)
    print(f"files in {out}")


if __name__ == "__main__":
    pv.OFF_SCREEN = True
    main()
