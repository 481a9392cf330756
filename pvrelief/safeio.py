"""Safe outputs: never overwrite an input, never leave a partial file that looks like a result.

Every writer of pvrelief (the CLI's pictures and datasets, the tiled GeoTIFF
and Zarr writers) goes through two steps:

- :func:`check_output` before any work: the output is not one of the inputs
  nor any file they read (:func:`input_files`: a VRT's sources, a multi-block
  file's pieces, sidecars; the same path, the same file through a symbolic or
  hard link, a store inside an input store or holding one), no folder but a
  Zarr store is replaced, and its folder exists and takes a new file;
  :func:`check_distinct`: the outputs of one command are different files;
- :func:`atomic_output` around the writing: the writer writes to a hidden
  temporary name beside the output, renamed onto it (``os.replace``) only once
  complete, and removed if the writing fails or is interrupted.
"""

from __future__ import annotations

import functools
import os
import re
import shutil
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_output", "check_distinct", "check_output", "commit", "discard", "discard_partial_outputs",
           "input_files", "partial_path", "same_file"]

# Hidden temporary names carry this mark, so that a killed run's leftovers are recognisable.
TEMP_MARK = ".pvrelief-partial-"


def _stat(path):
    try:
        return os.stat(path)
    except OSError:
        return None


def same_file(a, b) -> bool:
    """Whether paths ``a`` and ``b`` name the same file (also through a symbolic or hard link).

    Examples
    --------
    >>> import os, tempfile
    >>> from pvrelief.safeio import same_file
    >>> folder = tempfile.mkdtemp()
    >>> a = os.path.join(folder, "a.tif")
    >>> open(a, "w").close()
    >>> os.link(a, os.path.join(folder, "b.tif"))
    >>> same_file(a, os.path.join(folder, "b.tif")), same_file(a, os.path.join(folder, "c.tif"))
    (True, False)
    """
    sa, sb = _stat(a), _stat(b)
    if sa is not None and sb is not None:
        return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)
    return Path(os.path.abspath(a)).resolve() == Path(os.path.abspath(b)).resolve()


def _contains(folder: Path, path: Path) -> bool:
    """Whether ``path`` lies inside the folder ``folder`` (links followed)."""
    folder_stat = _stat(folder)
    if folder_stat is None or not os.path.isdir(folder):
        return False
    for parent in Path(os.path.abspath(path)).resolve().parents:
        st = _stat(parent)
        if st is not None and (st.st_dev, st.st_ino) == (folder_stat.st_dev, folder_stat.st_ino):
            return True
    return False


# VTK XML files that only name other files (their pieces), read with them.
_VTK_COLLECTIONS = (".vtm", ".vtmb", ".pvd", ".pvtp", ".pvtu", ".pvti", ".pvts", ".pvtr")
# Inputs read without GDAL: no GDAL file list, no GDAL sidecar.
_NOT_GDAL = (".npy", ".npz", ".png", ".las", ".laz", ".ply", ".obj", ".stl", ".vtp", ".vtk", ".vti", ".vtu",
             ".vts", ".vtr", ".off", ".g", ".glb", ".gltf", ".zarr") + _VTK_COLLECTIONS


def _vtk_pieces(path: Path) -> list:
    """The files a VTK collection (``.vtm``, ``.pvd``, ``.pvtp``, ...) names, relative to its folder."""
    import xml.etree.ElementTree as ElementTree  # here: most jobs read no collection

    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError):
        return []  # the reader reports it
    names = [element.get("file") or element.get("Source") for element in root.iter()]
    return [path.parent / name for name in names if name]


def _gdal_files(path: Path) -> list:
    """GDAL's list of the files of the raster ``path`` (its sources, sidecars, ...); none if GDAL does not open it."""
    st = _stat(path)
    if st is None:
        return []
    # each output of a command is checked against every input: each file is opened once while it is unchanged
    return list(_gdal_file_list(os.path.abspath(path), st.st_ino, st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=1024)
def _gdal_file_list(path, *version) -> tuple:
    try:
        import rasterio
    except ImportError:
        return ()
    try:
        with warnings.catch_warnings(), rasterio.Env(CPL_LOG="/dev/null"):
            warnings.simplefilter("ignore")
            with rasterio.open(path) as dataset:
                return tuple(Path(name) for name in dataset.files)
    except Exception:  # not a raster, or a broken one: the reader reports it
        return ()


def _sidecars(path: Path) -> list:
    """The files beside a raster that GDAL reads with it, where they exist (overviews, masks, world files, ...)."""
    suffix = path.suffix.lower()
    names = [path.name + ending for ending in (".aux.xml", ".ovr", ".msk", ".aux")]
    if suffix:
        world = [".wld", suffix + "w"] + ([suffix[:2] + suffix[-1] + "w"] if len(suffix) > 2 else [])
        names += [path.stem + ending for ending in [".prj", ".aux", *world]]
    return [path.parent / name for name in names if (path.parent / name).is_file()]


def input_files(path) -> list:
    """Every file that reading the input ``path`` reads, ``path`` first.

    A raster's files by GDAL (a ``.vrt``'s sources, nested ones included, its
    ``.aux.xml``, ``.ovr``, world file, ...), the pieces of a VTK multi-block
    or collection file (``.vtm``, ``.pvd``, ``.pvtp``, ...), and the sidecars
    GDAL would read beside a raster. A folder (a Zarr store) is itself only.

    Examples
    --------
    >>> import os, tempfile
    >>> from pvrelief.safeio import input_files
    >>> folder = tempfile.mkdtemp()
    >>> vtm = os.path.join(folder, "scan.vtm")
    >>> with open(vtm, "w") as stream:
    ...     _ = stream.write('<VTKFile type="vtkMultiBlockDataSet"><vtkMultiBlockDataSet>'
    ...                      '<DataSet index="0" file="scan/scan_0.vtp"/></vtkMultiBlockDataSet></VTKFile>')
    >>> [p.name for p in input_files(vtm)]
    ['scan.vtm', 'scan_0.vtp']
    """
    path = Path(os.fspath(path))
    found, todo, seen, sidecars = [], [path], set(), set()
    while todo:
        current = todo.pop(0)
        key = os.path.abspath(current)
        if key in seen:
            continue
        seen.add(key)
        found.append(current)
        if not current.is_file():
            continue
        suffix = current.suffix.lower()
        if suffix in _VTK_COLLECTIONS:
            todo += _vtk_pieces(current)
        elif suffix not in _NOT_GDAL and current.name not in sidecars:
            if current == path or suffix == ".vrt":  # a VRT's sources may be VRTs: GDAL lists their own files
                todo += _gdal_files(current)
            more = _sidecars(current)
            sidecars.update(p.name for p in more)
            todo += more
    return found


# What a Zarr store may hold at its top: metadata files, array or group folders, chunks.
_ZARR_METADATA = ("zarr.json", ".zgroup", ".zarray", ".zattrs", ".zmetadata")
_CHUNK_KEY = re.compile(r"^\d+([./]\d+)*$")


def _foreign_entry(folder: Path):
    """Why the existing ``folder`` is no Zarr store that an output may replace (``None`` if it is one)."""
    try:
        entries = sorted(os.listdir(folder))
    except OSError as error:
        return error.strerror or type(error).__name__
    if not entries:  # nothing in it to lose
        return None
    if not any(name in entries for name in ("zarr.json", ".zgroup", ".zarray")):
        return "it is not a Zarr store"
    for name in entries:
        entry = folder / name
        if name in _ZARR_METADATA or _CHUNK_KEY.match(name):
            continue
        if entry.is_dir() and not entry.is_symlink() and (
                name == "c" or any((entry / meta).is_file() for meta in ("zarr.json", ".zarray", ".zgroup"))):
            continue
        return f"it holds {name!r}, which is no part of a Zarr store"
    return None


def _check_replaceable_folder(out: Path, name: str) -> None:
    if out.is_dir() and not out.is_symlink():
        why = _foreign_entry(out)
        if why is not None:
            raise ValueError(f"{name} {str(out)!r} is an existing folder and {why}: refusing to replace it")


def check_distinct(outputs, *, name="outputs") -> None:
    """Check that no two of ``outputs`` are one file (the same path, or through a symbolic or hard link).

    Raises
    ------
    ValueError
        Naming the two outputs.

    Examples
    --------
    >>> from pvrelief.safeio import check_distinct
    >>> check_distinct(["a.png", "b.tif"])
    >>> check_distinct(["same.tif", "other/../same.tif"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: outputs 'same.tif' and 'other/../same.tif' are the same file: refusing to write one over the other
    """
    outputs = [Path(os.fspath(output)) for output in outputs]
    for k, first in enumerate(outputs):
        for second in outputs[k + 1:]:
            if same_file(first, second):
                raise ValueError(f"{name} {str(first)!r} and {str(second)!r} are the same file: "
                                 f"refusing to write one over the other")


def check_output(output, inputs=(), *, name="output") -> Path:
    """Check, before any work, that ``output`` may be written; return it as a ``Path``.

    Parameters
    ----------
    output : str or os.PathLike
        The file (or store folder) to be written.
    inputs : iterable of str or os.PathLike
        Files and stores the work reads; the files they read in turn count too
        (:func:`input_files`).
    name : str, default: "output"
        How messages call the output.

    Raises
    ------
    ValueError
        If ``output`` is one of ``inputs`` or of the files they read (same
        path, or the same file through a link), lies inside an input store, or
        is a folder holding an input; if it is an existing folder other than a
        Zarr store; if its folder does not exist or takes no new file.

    Examples
    --------
    >>> import os, tempfile
    >>> from pvrelief.safeio import check_output
    >>> folder = tempfile.mkdtemp()
    >>> dem = os.path.join(folder, "dem.tif")
    >>> open(dem, "w").close()
    >>> check_output(os.path.join(folder, "dem-relief.tif"), [dem]).name
    'dem-relief.tif'
    >>> check_output(dem, [dem])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: output ... is the input ...: refusing to overwrite it
    """
    out = Path(os.fspath(output))
    for source in inputs:
        source = Path(os.fspath(source))
        if same_file(out, source):
            raise ValueError(f"{name} {str(out)!r} is the input {str(source)!r}: refusing to overwrite it")
        for read in input_files(source)[1:]:
            if same_file(out, read):
                raise ValueError(f"{name} {str(out)!r} is a file the input {str(source)!r} reads ({str(read)!r}): "
                                 f"refusing to overwrite it")
        if _contains(source, out):
            raise ValueError(f"{name} {str(out)!r} lies inside the input {str(source)!r}: refusing to write there")
        if _contains(out, source):
            raise ValueError(f"{name} {str(out)!r} holds the input {str(source)!r}: refusing to replace it")
    _check_replaceable_folder(out, name)
    parent = Path(os.path.abspath(out)).parent
    if not parent.is_dir():
        raise ValueError(f"{name} {str(out)!r}: folder {str(parent)!r} does not exist")
    # The writer creates a temporary file beside the output: try that now, not after the work.
    probe = parent / f"{TEMP_MARK}probe-{os.urandom(4).hex()}"
    _ACTIVE.add(os.fspath(probe))  # a Ctrl-C between its creation and its removal removes it too
    try:
        with open(probe, "xb"):
            pass
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise ValueError(f"{name} {str(out)!r}: cannot write in folder {str(parent)!r} ({reason})") from None
    finally:
        try:
            os.unlink(probe)
        except OSError:
            pass
        _ACTIVE.discard(os.fspath(probe))
    if out.exists() and not os.access(out, os.W_OK, follow_symlinks=False) and not out.is_symlink():
        raise ValueError(f"{name} {str(out)!r} exists and is read-only")
    return out


# Partial outputs being written, removed by discard_partial_outputs when the program is interrupted.
_ACTIVE: set = set()


def _hidden_name(output) -> Path:
    out = Path(os.fspath(output))
    return out.with_name(f"{TEMP_MARK}{os.urandom(4).hex()}-{out.name}")


def partial_path(output) -> Path:
    """A fresh hidden temporary name beside ``output``, with its suffix (see :func:`atomic_output`).

    It is remembered until :func:`commit` or :func:`discard`, so that
    :func:`discard_partial_outputs` can remove it if the program is stopped.
    """
    partial = _hidden_name(output)
    _ACTIVE.add(os.fspath(partial))
    return partial


def discard_partial_outputs() -> None:
    """Remove every partial output still being written (``pvrelief.interrupt`` calls it before exiting)."""
    for partial in list(_ACTIVE):
        discard(partial)


def commit(partial, output) -> None:
    """Rename the complete ``partial`` onto ``output`` (a folder replaces a folder too).

    A link at ``output`` is replaced, never written through (it may point to an input).
    """
    partial, out = Path(partial), Path(output)
    if not partial.exists():
        raise OSError(f"{str(out)!r} was not written")
    if partial.is_dir() and out.is_dir() and not out.is_symlink():
        old = _hidden_name(out)  # the previous output: never discarded by an interrupt
        os.replace(out, old)
        try:
            os.replace(partial, out)
        except BaseException:
            os.replace(old, out)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        if out.is_dir() and not out.is_symlink():
            raise OSError(f"{str(out)!r} is a folder: refusing to replace it by a file")
        os.replace(partial, out)
    _ACTIVE.discard(os.fspath(partial))


def discard(partial) -> None:
    """Remove ``partial`` (a file or a folder), if it is there."""
    _ACTIVE.discard(os.fspath(partial))
    partial = Path(partial)
    if partial.is_dir() and not partial.is_symlink():
        # a writer still running (a dask task after another one failed) may add a file meanwhile
        for attempt in range(50):
            shutil.rmtree(partial, ignore_errors=True)
            if not partial.exists():
                break
            time.sleep(0.02 * attempt)
    else:
        try:
            os.unlink(partial)
        except OSError:
            pass
    _discard_companions(partial)


def _discard_companions(partial: Path) -> None:
    """Remove the files a library wrote beside ``partial`` under names of its own (GDAL's ``NAME.ovr.tmp``, ...).

    The partial's name is unique (a random token), so what starts with it is its own.
    """
    if TEMP_MARK not in partial.name:
        return
    try:
        names = os.listdir(partial.parent)
    except OSError:
        return
    for name in names:
        if name.startswith(partial.name + "."):
            try:
                os.unlink(partial.parent / name)
            except OSError:
                pass


@contextmanager
def atomic_output(output):
    """Yield a temporary path beside ``output``; rename it onto ``output`` when the block completes.

    The temporary name is hidden, carries ``output``'s suffix (writers that
    choose the format by the suffix choose the same) and is removed if the
    block raises or is interrupted (``KeyboardInterrupt`` included), so that an
    output either is complete or keeps what it was before. A folder (a Zarr
    store) replaces an existing output folder too.

    Examples
    --------
    >>> import os, tempfile
    >>> from pvrelief.safeio import atomic_output
    >>> path = os.path.join(tempfile.mkdtemp(), "out.txt")
    >>> with atomic_output(path) as partial:
    ...     with open(partial, "w") as stream:
    ...         _ = stream.write("complete")
    >>> open(path).read()
    'complete'
    """
    partial = partial_path(output)
    try:
        yield partial
        commit(partial, output)
    except OSError as error:  # a writer given the partial names it: name the output asked for instead
        _name_output(error, partial, output)
        raise
    finally:
        discard(partial)


def _name_output(error: OSError, partial, output) -> None:
    """Put ``output`` in place of ``partial`` in ``error``'s file name and message (in place)."""
    hidden, shown = os.fspath(partial), os.fspath(output)
    if isinstance(error.filename, str) and error.filename == hidden:
        error.filename = shown
    if error.errno is None and error.args and isinstance(error.args[0], str):
        error.args = (error.args[0].replace(hidden, shown), *error.args[1:])
