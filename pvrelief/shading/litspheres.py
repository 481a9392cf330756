"""Lit-spheres (matcaps): pictures of a shaded sphere, looked up with the view-space normal.

The package draws its default lit-spheres procedurally; any picture file that
VTK reads (PNG, JPEG, TIFF, BMP...) or any ``(h, w, 3)`` array works too.
Arrays are in picture order: row 0 is the top of the sphere.
"""

from __future__ import annotations

import os
from functools import cache

import numpy as np

LITSPHERE_KEYS = ("convex", "inflection", "concave", "base")


def litsphere(light, dark, *, highlight=0.0, shininess=24.0, light_direction=(0.0, 0.0, 1.0), wrap=0.0, falloff=3.0,
              size=256):
    """Draw a lit-sphere: a sphere lit by one light, toned from ``dark`` to ``light``.

    The tone is a wrapped Lambertian term ``((cos + wrap) / (1 + wrap)) ** falloff``: ``wrap = 0``
    is Lambert's law (black away from the light), ``wrap = 1`` half-Lambert (soft); a ``falloff``
    above 1 darkens gentle slopes faster. The default light comes from the viewer, so that every
    slope is darker than the surface facing the viewer whichever way it faces: a groove then reads
    as a dark line on both of its walls (docs/math.md 5.3).
    A white highlight of strength ``highlight`` marks the convex shape.

    Parameters
    ----------
    light, dark : sequence of float
        RGB colours in ``[0, 1]`` of the lit and of the unlit side.
    highlight : float, default: 0.0
        Strength of the specular highlight in ``[0, 1]``.
    shininess : float, default: 24.0
        Phong exponent of the highlight.
    light_direction : sequence of float, default: (0.0, 0.0, 1.0)
        Direction towards the light in view space (``+x`` right, ``+y`` up, ``+z``
        towards the viewer).
    wrap : float, default: 0.0
        How far the light wraps around the sphere, in ``[0, 1]``.
    falloff : float, default: 3.0
        Exponent of the tone, ``> 0``.
    size : int, default: 256
        Width and height of the picture in pixels.

    Returns
    -------
    numpy.ndarray
        ``(size, size, 3)`` float32 array in ``[0, 1]``, row 0 at the top.
        Pixels outside the disc repeat the rim, so that filtering never mixes
        in a background colour.

    Examples
    --------
    >>> from pvrelief.shading import litsphere
    >>> warm = litsphere((1.0, 0.8, 0.5), (0.3, 0.15, 0.05), highlight=0.4)
    >>> warm.shape
    (256, 256, 3)
    """
    light = _check_rgb(light, "light")
    dark = _check_rgb(dark, "dark")
    if not 0.0 <= float(highlight) <= 1.0:
        raise ValueError(f"highlight must lie in [0, 1], got {highlight!r}")
    if not 0.0 <= float(wrap) <= 1.0:
        raise ValueError(f"wrap must lie in [0, 1], got {wrap!r}")
    if not float(falloff) > 0.0:
        raise ValueError(f"falloff must be > 0, got {falloff!r}")
    if int(size) < 8:
        raise ValueError(f"size must be at least 8 pixels, got {size!r}")
    size = int(size)
    direction = np.asarray(light_direction, dtype=np.float64)
    if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.any(direction):
        raise ValueError(f"light_direction must be a non-zero 3-vector, got {light_direction!r}")
    direction /= np.linalg.norm(direction)

    # Pixel centres in [-1, 1]; +y up, so row 0 (top) is y = +1.
    coords = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(coords, -coords)
    r = np.hypot(x, y)
    scale = np.where(r > 1.0, 1.0 / np.maximum(r, 1e-12), 1.0)  # clamp to the rim
    x, y = x * scale, y * scale
    z = np.sqrt(np.clip(1.0 - x * x - y * y, 0.0, 1.0))
    normal = np.stack([x, y, z], axis=-1)

    cosine = normal @ direction
    tone = np.clip((cosine + float(wrap)) / (1.0 + float(wrap)), 0.0, 1.0) ** float(falloff)
    color = dark + tone[..., None] * (light - dark)
    if highlight:
        reflected = 2.0 * cosine[..., None] * normal - direction
        specular = np.clip(reflected[..., 2], 0.0, 1.0) ** float(shininess)
        color = color + float(highlight) * specular[..., None] * (1.0 - color)
    return np.clip(color, 0.0, 1.0).astype(np.float32)


@cache
def _defaults():
    # Saturated hues, far apart, so that partial memberships still read; lit from the viewer (litsphere's
    # default), so that the tone tells the slope and the hue the feature.
    return {
        # warm gold with a highlight: bumps and ridges
        "convex": litsphere((0.95, 0.68, 0.30), (0.45, 0.22, 0.04), highlight=0.35),
        # neutral: the flanks between features
        "inflection": litsphere((0.74, 0.74, 0.72), (0.15, 0.15, 0.16)),
        # blue: pits and grooves
        "concave": litsphere((0.30, 0.45, 0.90), (0.02, 0.05, 0.20)),
        # light neutral: where no feature was found (alpha = 0)
        "base": litsphere((0.80, 0.80, 0.78), (0.22, 0.22, 0.22)),
    }


def default_litspheres() -> dict:
    """Return the package's default lit-spheres, keyed by ``convex``, ``inflection``, ``concave``, ``base``.

    Returns
    -------
    dict of numpy.ndarray
        Fresh ``(256, 256, 3)`` float32 arrays (warm gold convex, neutral inflection,
        blue concave, light neutral base).

    Examples
    --------
    >>> from pvrelief.shading import default_litspheres
    >>> sorted(default_litspheres())
    ['base', 'concave', 'convex', 'inflection']
    """
    return {key: image.copy() for key, image in _defaults().items()}


def load_litsphere(source, name: str = "litsphere") -> np.ndarray:
    """Return a lit-sphere as a ``(h, w, 3)`` float32 array in ``[0, 1]``, row 0 at the top.

    Parameters
    ----------
    source : str, os.PathLike or array_like
        A picture file that VTK can read, or an ``(h, w, 3)`` or ``(h, w, 4)``
        array (alpha is dropped): ``uint8`` in ``[0, 255]`` or floats in ``[0, 1]``.
    name : str, default: "litsphere"
        The argument's name, for error messages.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.shading import load_litsphere
    >>> float(load_litsphere(np.full((4, 4, 3), 255, np.uint8)).max())
    1.0
    """
    if isinstance(source, (str, os.PathLike)):
        return _read_picture(source, name)
    values = np.asarray(source)
    if values.ndim != 3 or values.shape[2] not in (3, 4) or min(values.shape[:2]) < 1:
        raise ValueError(f"{name} must be an image path or an (h, w, 3) array, got shape {values.shape}")
    values = values[..., :3]
    if values.dtype == np.uint8:
        return (values / 255.0).astype(np.float32)
    if not np.issubdtype(values.dtype, np.number) or values.dtype == bool:
        raise TypeError(f"{name} must hold uint8 or float values, got dtype {values.dtype}")
    values = values.astype(np.float32)
    if not np.all(np.isfinite(values)) or values.min() < 0.0 or values.max() > 1.0:
        raise ValueError(f"{name}: float lit-spheres must lie in [0, 1] (use uint8 for 0-255)")
    return values


def _read_picture(path, name):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import VTK_UNSIGNED_SHORT
    from vtkmodules.vtkIOImage import vtkImageReader2Factory

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{name}: no such image file {path!r}")
    reader = vtkImageReader2Factory.CreateImageReader2(path)
    if reader is None:
        raise ValueError(f"{name}: {path!r} is not a picture format that VTK reads")
    reader.SetFileName(path)
    reader.Update()
    image = reader.GetOutput()
    nx, ny, _ = image.GetDimensions()
    scalars = vtk_to_numpy(image.GetPointData().GetScalars())
    scalars = scalars.reshape(ny, nx, -1)[::-1]  # VTK's row 0 is the bottom
    if scalars.shape[2] < 3:  # grey (+ alpha)
        scalars = np.repeat(scalars[..., :1], 3, axis=2)
    scalars = scalars[..., :3].astype(np.float32)
    peak = 65535.0 if image.GetScalarType() == VTK_UNSIGNED_SHORT else 255.0
    return np.clip(scalars / peak, 0.0, 1.0)


def _check_rgb(color, name):
    values = np.asarray(color, dtype=np.float64)
    if values.shape != (3,) or not np.all(np.isfinite(values)) or values.min() < 0 or values.max() > 1:
        raise ValueError(f"{name} must be an RGB triple in [0, 1], got {color!r}")
    return values
