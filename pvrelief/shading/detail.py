"""How much detail a picture shows: band-limited contrast energy, to compare the styles of one relief.

:func:`detail_energy` is the mean over the object of ``|grad DoG(Y)|^2 / mean(Y)^2``:
``Y`` the picture's luminance, ``DoG`` the difference of Gaussians of 1 and 6
pixels (the band of engraved strokes and terrain texture at the pictures'
usual size), and the division by the mean luminance squared making it a
(Weber) contrast, so that a style that darkens the whole picture
(accessibility) is not counted as showing less. ``benchmarks/bench_style_detail.py``
prints it for every style; the tests hold every style above ``plain``.
"""

from __future__ import annotations

import numpy as np

from pvrelief.shading.picture import picture
from pvrelief.shading.styles import STYLES

__all__ = ["BAND", "detail_energy", "style_energies"]

#: The band of the measure: Gaussian widths in pixels.
BAND = (1.0, 6.0)


def detail_energy(image, background=255, band=BAND) -> float:
    """Band-limited Weber contrast energy of an RGB uint8 picture over its object (not the background).

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.shading.detail import detail_energy
    >>> flat = np.full((120, 160, 3), 128, np.uint8)
    >>> ripples = flat + (40 * np.sin(np.arange(160) / 2)).astype(np.int16)[None, :, None]
    >>> detail_energy(flat), detail_energy(ripples.clip(0, 254).astype(np.uint8)) > 0
    (0.0, True)
    """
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
    """``{style: detail_energy}`` of a combined relief dataset in ``pvrelief render``'s picture of each style."""
    return {style: detail_energy(picture(dataset, style=style, size=size)) for style in STYLES}
