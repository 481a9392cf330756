"""How much detail each style shows at its defaults, against ``plain``: band-limited contrast energy.

Usage::

    python benchmarks/bench_style_detail.py [INPUT ...] [--size 1200]

INPUT: meshes or rasters (default: the built-in tablet). Each is decomposed if
needed, analysed and combined with the defaults and rendered in every style by
``pvrelief render``'s picture function (auto camera, defaults). The measure,
:func:`detail_energy`, is the mean over the object of ``|grad DoG(Y)|^2 / mean(Y)^2``:
``Y`` the picture's luminance, ``DoG`` the difference of Gaussians of 1 and 6
pixels (the band of engraved strokes and terrain texture at this picture size)
and the division by the mean luminance squared making it a (Weber) contrast, so
that a style that darkens the whole picture (accessibility) is not counted as
showing less. Prints the measure per style and its ratio to ``plain``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

#: The band of the measure: Gaussian widths in pixels.
BAND = (1.0, 6.0)


def detail_energy(image, background=255, band=BAND) -> float:
    """Band-limited Weber contrast energy of an RGB uint8 picture over its object (not the background)."""
    from scipy import ndimage

    rgb = np.asarray(image, dtype=np.float64)[..., :3]
    luminance = (rgb / 255.0) @ np.array([0.2126, 0.7152, 0.0722])
    inside = np.any(np.abs(rgb - background) > 2, axis=-1)
    # Away from the outline, whose step would dominate any style.
    inside = ndimage.binary_erosion(inside, iterations=int(3 * band[1]))
    if not inside.any():
        raise ValueError("the object covers too little of the picture to measure")
    dog = ndimage.gaussian_filter(luminance, band[0]) - ndimage.gaussian_filter(luminance, band[1])
    gy, gx = np.gradient(dog)
    return float(np.mean((gx * gx + gy * gy)[inside]) / np.mean(luminance[inside]) ** 2)


def style_energies(dataset, size=None) -> dict:
    """``{style: detail_energy}`` of a combined relief dataset rendered by ``pvrelief render`` at its defaults."""
    import skimage.io

    from pvrelief.shading.picture import picture, save_picture
    from pvrelief.shading.styles import STYLES

    energies = {}
    with tempfile.TemporaryDirectory() as folder:
        for style in STYLES:
            path = Path(folder) / f"{style}.png"
            save_picture(picture(dataset, style=style, size=size), path)
            energies[style] = detail_energy(skimage.io.imread(path))
    return energies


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
