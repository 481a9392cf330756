"""How much detail each style shows at its defaults, against ``plain``: band-limited contrast energy.

Usage::

    python benchmarks/bench_style_detail.py [INPUT ...] [--size 1200]

INPUT: meshes or rasters (default: the built-in tablet). Each is decomposed if
needed, analysed and combined with the defaults and rendered in every style by
``pvrelief render``'s picture function (auto camera, defaults), and measured by
:func:`pvrelief.shading.detail.detail_energy` (band-limited Weber contrast energy).
Prints the measure per style and its ratio to ``plain``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pvrelief.shading.detail import style_energies


def main():
    import pyvista as pv

    import pvrelief

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("inputs", nargs="*", help="meshes or rasters (default: the built-in tablet)")
    parser.add_argument("--size", type=int, default=1200, help="longer side of the pictures (default: 1200)")
    args = parser.parse_args()
    for source in args.inputs or ["tablet"]:
        data = pvrelief.datasets.load_tablet(resolution=256) if source == "tablet" else pvrelief.read(source)
        if not isinstance(data, pv.ImageData) and "relief_height" not in data.point_data:
            data = pvrelief.decompose(data)
        relief = pvrelief.combine(pvrelief.analyze(data))
        from pvrelief.shading.camera import frame, view_vectors
        from pvrelief.shading.surface import is_height_field, relief_surface

        surface = relief_surface(relief)
        _, size = frame(surface.points, *view_vectors("auto", surface, is_height_field(relief)))
        scale = args.size / max(size)
        energies = style_energies(relief, size=(round(size[0] * scale), round(size[1] * scale)))
        print(f"{Path(source).name}: band-limited contrast energy (x 1e6) and ratio to plain")
        for style, value in energies.items():
            print(f"  {style:18s} {value * 1e6:9.2f}  {value / energies['plain']:5.2f}")


if __name__ == "__main__":
    main()
