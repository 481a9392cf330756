"""Height fields in plain files read without GDAL: NumPy ``.npy`` and ``.npz`` arrays, grey ``.png`` heightmaps.

Each header is checked against the file's size (and the machine's memory)
before anything is allocated: a corrupt or hostile file gets a ``ValueError``,
not a gigabyte array. The readers return what :mod:`pvrelief.formats` asks of
a raster reader: ``(elevation, spacing, nodata, georeference)``.
"""

from __future__ import annotations

import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
from numpy.lib import format as npformat

from pvrelief.raster.georeference import degree_lengths


def read_npy(path: Path, *, spacing=None):
    """A ``.npy`` array: ``(elevation, 1.0, None, None)`` (cells of 1, no nodata, no georeferencing)."""
    with open(path, "rb") as stream:
        _check_npy_header(stream, path.stat().st_size, "")
    return np.load(path, allow_pickle=False), 1.0, None, None


def read_npz(path: Path, *, spacing=None):
    """A ``.npz`` archive's ``elevation`` array, else its first 2D one (named in a warning if there are several),
    with the cell size of :func:`_npz_spacing`."""
    shapes = _check_npz_headers(path)
    with np.load(path, allow_pickle=False) as archive:
        if not archive.files:
            raise ValueError("the archive holds no array")
        if "elevation" in archive.files:
            name = "elevation"
        else:
            grids = [name for name in archive.files if len(shapes.get(name, ())) == 2]
            name = grids[0] if grids else archive.files[0]
            if len(grids) > 1:
                warnings.warn(f"{path}: several 2D arrays ({', '.join(grids)}) and none named 'elevation': "
                              f"reading {name!r} (save the heights as elevation=)", stacklevel=3)
        return archive[name], _npz_spacing(archive), None, None


def read_png(path: Path, *, spacing=None):
    """A grey ``.png`` heightmap (8 or 16 bits; transparent pixels missing): ``(elevation, 1.0, None, None)``."""
    return _read_png(path), 1.0, None, None


def _npz_spacing(archive):
    """Cell size of an archive in matplotlib's DEM layout (``dx``, ``dy``, bounds), else 1.

    Bounds that are longitudes and latitudes make ``dx``/``dy`` degrees: they are
    turned into metres at the mean latitude, so that heights in metres keep their
    true proportion to the ground.
    """
    if not {"dx", "dy"} <= set(archive.files):
        return 1.0
    dx, dy = abs(float(archive["dx"])), abs(float(archive["dy"]))
    bounds = {key: float(archive[key]) for key in ("xmin", "xmax", "ymin", "ymax") if key in archive.files}
    if len(bounds) == 4 and max(abs(bounds["xmin"]), abs(bounds["xmax"])) <= 180 \
            and max(abs(bounds["ymin"]), abs(bounds["ymax"])) <= 90 and max(dx, dy) < 0.1:
        metres_lon, metres_lat = degree_lengths(0.5 * (bounds["ymin"] + bounds["ymax"]))
        dx, dy = dx * metres_lon, dy * metres_lat
    return (dx, dy)


def _memory_bytes() -> int:
    """The machine's memory in bytes: no file may claim an array larger than that."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):  # no sysconf (Windows): a bound no machine reaches
        return 1 << 50


def _check_claim(claimed: int, present: int, what: str) -> None:
    """Refuse an array of ``claimed`` bytes that the ``present`` bytes cannot hold, or the memory cannot."""
    if claimed > present:
        raise ValueError(f"{what}, more than the file's data can hold ({present:,} bytes at most; truncated "
                         "or corrupt file)")
    if claimed > _memory_bytes():
        raise ValueError(f"{what}, more than this machine's {_memory_bytes():,} bytes of memory")


def _check_npy_header(stream, size: int, member: str) -> tuple:
    """Check the header of a ``.npy`` stream of ``size`` bytes against them, before NumPy allocates its array;
    return the array's shape.

    ``member``: the archive member's name, for messages (empty for a ``.npy`` file).
    """
    where = f"member {member!r}" if member else "it"
    try:
        version = npformat.read_magic(stream)
    except ValueError:
        raise ValueError(f"{where} is not a NumPy .npy array (no \\x93NUMPY signature)") from None
    readers = {(1, 0): npformat.read_array_header_1_0, (2, 0): npformat.read_array_header_2_0}
    if version not in readers:
        raise ValueError(f"{where}: unsupported .npy format version {version[0]}.{version[1]}")
    try:
        shape, _, dtype = readers[version](stream)
    except ValueError as error:
        raise ValueError(f"{where} has a corrupt .npy header ({' '.join(str(error).split())})") from None
    if dtype.hasobject:
        raise ValueError(f"{where} holds Python objects (pickled data), not numbers")
    claimed = int(np.prod(shape, dtype=object)) * dtype.itemsize
    _check_claim(claimed, size - stream.tell(),
                 f"{where} claims a {' x '.join(map(str, shape)) or 'scalar'} {dtype} array of {claimed:,} bytes")
    return shape


# The most that deflate expands its input (1032:1, plus a block's overhead).
_DEFLATE_RATIO = 1032


def _check_npz_headers(path: Path) -> dict:
    """Check each array of a ``.npz`` archive against its declared and its possible size, before any is read;
    return their shapes by name."""
    shapes = {}
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            if not info.filename.endswith(".npy"):
                continue
            size = info.file_size  # what zipfile lets a member's reader deliver
            if info.compress_type == zipfile.ZIP_STORED:
                size = min(size, info.compress_size)
            elif info.compress_type == zipfile.ZIP_DEFLATED:
                size = min(size, _DEFLATE_RATIO * info.compress_size + 1024)
            with archive.open(info) as stream:
                shapes[info.filename[:-4]] = _check_npy_header(stream, size, info.filename[:-4])
    return shapes


# Channels of each PNG colour type (a palette is expanded to RGBA at most).
_PNG_CHANNELS = {0: 1, 2: 3, 3: 4, 4: 2, 6: 4}


def _read_png(path: Path) -> np.ndarray:
    import skimage.io

    with open(path, "rb") as stream:
        head = stream.read(29)
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file (bad signature)")
    if len(head) < 29 or head[12:16] != b"IHDR":
        raise ValueError("corrupt PNG file (no IHDR header)")
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    depth, colour = head[24], head[25]
    if colour not in _PNG_CHANNELS or depth not in (1, 2, 4, 8, 16):
        raise ValueError(f"corrupt PNG file (colour type {colour}, bit depth {depth})")
    # the image's rows, compressed by deflate into the file (IHDR's own channels, one filter byte per row)
    raw = height * (1 + (width * {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[colour] * depth + 7) // 8)
    _check_claim(raw, _DEFLATE_RATIO * path.stat().st_size + 1024,
                 f"its header claims a {width} x {height} image of {raw:,} bytes")
    _check_claim(width * height * _PNG_CHANNELS[colour] * (2 if depth == 16 else 1), _memory_bytes(),
                 f"its header claims a {width} x {height} image")
    try:
        image = skimage.io.imread(path)
    except Exception as error:  # PIL's errors on a damaged PNG take many forms (SyntaxError, zlib.error, ...)
        raise ValueError(f"corrupt PNG file ({type(error).__name__}: {' '.join(str(error).split())})") from None
    if image.ndim == 3:
        # Grey stored as RGB(A): equal colour channels carry one height.
        colour = image[..., :3] if image.shape[2] >= 3 else image[..., :1]
        if not np.all(colour == colour[..., :1]):
            raise ValueError("it is a colour image, not a grey heightmap")
        transparent = image[..., -1] == 0 if image.shape[2] in (2, 4) else None
        image = colour[..., 0]
        if transparent is not None and transparent.any():  # holes: missing cells, not heights
            image = np.where(transparent, np.nan, image.astype(np.float64))
    return image
