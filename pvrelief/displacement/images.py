"""Displacement images: 8- and 16-bit PNG, TIFF and OpenEXR read as Blender's Displace modifier reads them.

The value of a texel is the image's intensity in ``[0, 1]`` for an integer
image (8 bits over 255, 16 bits over 65535) and the stored number for a float
image (TIFF, OpenEXR), as Blender's image textures give them; the
displacement along the normal is ``(value - midlevel) * strength``
(:func:`displacement_heights`). A displacement map is grey: one channel, or
colour channels that agree; an image whose channels differ (a colour picture,
a tangent-space normal map) is refused.

Images are arrays ``(rows, cols)`` with row 0 at the top of the picture, which
is ``v = 1`` of the texture coordinates (OpenGL's, Blender's and OBJ's
convention: ``v`` runs upwards).
"""

from __future__ import annotations

import numbers
import os
import struct
from pathlib import Path

import numpy as np

from pvrelief._validate import check_allocation

#: The image formats :func:`read_displacement` reads, by suffix.
SUFFIXES = (".png", ".tif", ".tiff", ".exr")
#: Colour channels within this much of each other (in units of the value range) make a grey image.
GREY_TOLERANCE = 1.5 / 255
#: The largest side of a displacement image (texels).
MAX_SIDE = 32768


def read_displacement(source, *, name: str = "displacement") -> tuple[np.ndarray, bool]:
    """The texel values of a displacement image: ``(values, normalized)``.

    Parameters
    ----------
    source : str, os.PathLike or numpy.ndarray
        A ``.png`` (8 or 16 bits, grey or grey saved as RGB), ``.tif`` /
        ``.tiff`` (integer or float) or ``.exr`` (OpenEXR, through the
        ``OpenEXR`` package: its ``Y`` channel, or ``R``, ``G``, ``B`` that
        agree) file, or an array ``(rows, cols)`` (or ``(rows, cols, c)``
        with grey channels) of the values themselves: integers are
        normalised as a file's, floats taken as they are.
    name : str, default: "displacement"
        The argument's name in error messages.

    Returns
    -------
    values : numpy.ndarray
        ``(rows, cols)`` float64, row 0 at the top (``v = 1``).
    normalized : bool
        True for an integer image (its values are in ``[0, 1]``), False for a float one.

    Raises
    ------
    ValueError
        Naming ``name`` (and the file): no such file, an unknown suffix, a
        file the reader cannot decode, fewer than 2 x 2 texels, colour
        channels that differ, NaN or infinite values.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.displacement.images import read_displacement
    >>> values, normalized = read_displacement(np.array([[0, 255], [128, 64]], dtype=np.uint8))
    >>> values.round(3).tolist(), normalized
    ([[0.0, 1.0], [0.502, 0.251]], True)
    """
    if isinstance(source, np.ndarray):
        return _values(source, name)
    try:
        path = Path(os.fspath(source))
    except TypeError:
        raise TypeError(f"{name} must be an image path or a NumPy array, got {type(source).__name__}") from None
    if not path.is_file():
        raise ValueError(f"{name} {str(path)!r}: no such file")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"{name} {str(path)!r}: unknown image format {suffix or '(no suffix)'!r}; expected "
                         f"{', '.join(SUFFIXES)}")
    try:
        array = {".png": _read_png, ".exr": _read_exr}.get(suffix, _read_tiff)(path)
    except (ValueError, ImportError) as error:
        raise ValueError(f"{name} {str(path)!r}: {error}") from None
    except Exception as error:  # the decoders raise many kinds of error on a damaged file
        raise ValueError(f"{name} {str(path)!r}: cannot read the image ({type(error).__name__}: {error})") from None
    try:
        return _values(array, name)
    except ValueError as error:
        raise ValueError(f"{name} {str(path)!r}: {str(error).removeprefix(name + ': ')}") from None


def displacement_heights(values, *, strength, midlevel) -> np.ndarray:
    """``(values - midlevel) * strength``: the displacement along the normal (Blender's Displace modifier)."""
    return (np.asarray(values, np.float64) - midlevel) * strength


def check_strength(strength) -> float:
    """Return ``strength`` as a finite float (Blender's Displace *Strength*; negative turns the relief over)."""
    if isinstance(strength, bool) or not isinstance(strength, numbers.Real):
        raise TypeError(f"strength must be a real number, got {strength!r}")
    value = float(strength)
    if not np.isfinite(value):
        raise ValueError(f"strength must be finite, got {value}")
    return value


def check_midlevel(midlevel, normalized: bool) -> float:
    """Return ``midlevel`` as a finite float; within ``[0, 1]`` for an integer image, whose values are 0 to 1.

    Examples
    --------
    >>> from pvrelief.displacement.images import check_midlevel
    >>> check_midlevel(0.5, True)
    0.5
    >>> check_midlevel(128, True)
    Traceback (most recent call last):
    ...
    ValueError: midlevel must be in [0, 1] for an 8- or 16-bit image (its values run from 0 to 1), got 128: give \
the mid grey as a fraction (128 of 255 is 0.502)
    """
    if isinstance(midlevel, bool) or not isinstance(midlevel, numbers.Real):
        raise TypeError(f"midlevel must be a real number (the value of no displacement), got {midlevel!r}")
    value = float(midlevel)
    if not np.isfinite(value):
        raise ValueError(f"midlevel must be finite, got {value}")
    if normalized and not 0.0 <= value <= 1.0:
        hint = f": give the mid grey as a fraction ({value:g} of 255 is {value / 255:.3f})" if 1 < value <= 255 else ""
        raise ValueError(f"midlevel must be in [0, 1] for an 8- or 16-bit image (its values run from 0 to 1), "
                         f"got {midlevel!r}{hint}")
    return value


def _values(array, name) -> tuple[np.ndarray, bool]:
    """Checked texel values of a decoded image ``(rows, cols[, channels])``: see :func:`read_displacement`."""
    array = np.asarray(array)
    if array.dtype == bool or not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
        raise ValueError(f"{name}: an image of numbers is needed, got dtype {array.dtype}")
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] not in (2, 3, 4)):
        raise ValueError(f"{name}: an image (rows, cols) or (rows, cols, channels) is needed, got shape {array.shape}")
    if min(array.shape[:2]) < 2:
        raise ValueError(f"{name}: at least 2 x 2 texels are needed, got {array.shape[1]} x {array.shape[0]}")
    if max(array.shape[:2]) > MAX_SIDE:
        raise ValueError(f"{name}: at most {MAX_SIDE} texels a side, got {array.shape[1]} x {array.shape[0]}")
    normalized = bool(np.issubdtype(array.dtype, np.integer))
    if normalized:
        info = np.iinfo(array.dtype)
        if info.min < 0:
            raise ValueError(f"{name}: signed integer texels ({array.dtype}) are no image's; give 8- or 16-bit "
                             f"unsigned values or floats")
        top = 255.0 if info.max <= 255 else 65535.0 if info.max <= 65535 else float(info.max)
    check_allocation(array.shape[0] * array.shape[1] * 8.0 * 4, f"{name}: an image of {array.shape[1]} x "
                     f"{array.shape[0]} texels")
    values = array.astype(np.float64) / (top if normalized else 1.0)
    if values.ndim == 3:
        channels = values[:, :, :3] if values.shape[2] >= 3 else values[:, :, :1]  # grey + alpha: the grey
        spread = float(np.max(np.ptp(channels, axis=2))) if np.all(np.isfinite(channels)) else 0.0
        scale = 1.0 if normalized else max(float(np.nanmax(np.abs(channels))), 1e-300)
        if spread > GREY_TOLERANCE * scale:
            mean = channels.reshape(-1, channels.shape[2]).mean(axis=0)
            hint = (" (it looks like a tangent-space normal map: mostly blue)" if len(mean) == 3 and normalized
                    and mean[2] > 0.7 and abs(mean[0] - 0.5) < 0.15 and abs(mean[1] - 0.5) < 0.15 else "")
            raise ValueError(f"{name}: a colour image whose channels differ{hint}; a displacement map is grey "
                             f"(one channel, or R = G = B)")
        values = channels[:, :, 0]
    bad = ~np.isfinite(values)
    if bad.any():
        raise ValueError(f"{name}: {int(bad.sum()):,} texels are NaN or infinite")
    return np.ascontiguousarray(values), normalized


def _read_png(path: Path) -> np.ndarray:
    with open(path, "rb") as stream:
        head = stream.read(33)
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError("not a PNG file")
    width, height, depth, colour = struct.unpack(">IIBB", head[16:26])
    if max(width, height) > MAX_SIDE:
        raise ValueError(f"at most {MAX_SIDE} texels a side, got {width} x {height}")
    if depth == 16 and colour in (2, 6):
        raise ValueError("a 16-bit colour PNG: save the displacement as a 16-bit grey PNG (one channel)")
    if colour == 3:
        raise ValueError("a palette PNG: save the displacement as a grey PNG (8 or 16 bits)")
    from PIL import Image

    with Image.open(path) as image:
        image.load()
        if image.mode in ("I;16", "I;16B", "I;16L", "I") and depth == 16:
            return np.asarray(image, dtype=np.uint32).astype(np.uint16)
        return np.asarray(image)


def _read_tiff(path: Path) -> np.ndarray:
    import tifffile

    with tifffile.TiffFile(path) as tiff:
        if not tiff.pages:
            raise ValueError("the TIFF holds no image")
        page = tiff.pages[0]
        if max(page.shape[:2]) > MAX_SIDE:
            raise ValueError(f"at most {MAX_SIDE} texels a side, got shape {page.shape}")
        array = page.asarray()
    if array.ndim == 3 and array.shape[0] in (1, 3, 4) and array.shape[2] not in (1, 3, 4):
        array = np.moveaxis(array, 0, 2)  # planar channels first
    return array


def _read_exr(path: Path) -> np.ndarray:
    try:
        import OpenEXR
    except ImportError:
        raise ImportError("reading OpenEXR needs the OpenEXR package: pip install OpenEXR") from None
    with OpenEXR.File(str(path)) as exr:
        channels = {key: np.asarray(channel.pixels) for key, channel in exr.channels().items()}
    for key in ("Y", "R", "RGB", "RGBA"):
        if key in channels:
            break
    else:
        if len(channels) != 1:
            raise ValueError(f"an EXR of channels {', '.join(sorted(channels))}: expected Y, or R, G and B")
        key = next(iter(channels))
    if key == "R":
        array = np.stack([channels[c] for c in "RGB" if c in channels], axis=-1)
    else:
        array = channels[key]
    return np.asarray(array, dtype=np.float64) if array.dtype == np.float16 else array
