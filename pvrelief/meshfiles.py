"""Mesh files read by VTK (through pyvista): the suffixes it knows, and the checks its readers skip.

The loaders here return the dataset as read; :func:`pvrelief.read` checks
and cleans it (cells, coincident points, surfaces of volumes).
"""

from __future__ import annotations

from pathlib import Path


def mesh_suffixes():
    """The suffixes :func:`pyvista.read` has a reader for (its table of readers)."""
    from pyvista.core.utilities.reader import CLASS_READERS

    return CLASS_READERS


def read_vtk(path: Path):
    """Any file :func:`pyvista.read` reads, as it reads it."""
    import pyvista as pv

    return pv.read(path)


def read_stl(path: Path):
    """An STL file, refused if binary and shorter than the triangles it counts (:func:`check_binary_stl`)."""
    import pyvista as pv

    check_binary_stl(path)
    return pv.read(path)


def check_binary_stl(path: Path) -> None:
    """Refuse a binary STL whose size is not that of the triangles its header counts (VTK reads garbage)."""
    with open(path, "rb") as stream:
        head = stream.read(84)
    if head[:5].lower() == b"solid" or len(head) < 84:
        return  # ASCII (or a binary one named so: VTK's reader tells them apart)
    count, size = int.from_bytes(head[80:84], "little"), path.stat().st_size
    if size < 84 + 50 * count:
        raise ValueError(f"binary STL {str(path)!r} counts {count:,} triangles, but its {size:,} bytes hold "
                         f"{(size - 84) // 50:,} (truncated or corrupt file)")
