"""Argument checks shared by every public entry point.

Each check raises ``TypeError`` for the wrong kind of value and ``ValueError``
for a value out of range, naming the argument and what was expected.
"""

from __future__ import annotations

import numbers
import os

import numpy as np


def check_positive_int(value, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an ``int`` >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_positive_float(value, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite ``float`` > 0 (or >= 0 with ``allow_zero``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value}")
    return value


def check_choice(value, name: str, choices) -> str:
    """Return ``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def check_point_array(array, name: str, n_points: int, components: int = 1) -> np.ndarray:
    """Return a finite float64 copy of a point array of the expected shape."""
    values = np.asarray(array)
    if not np.issubdtype(values.dtype, np.number):
        raise TypeError(f"point array {name!r} must be numeric, got dtype {values.dtype}")
    expected = (n_points,) if components == 1 else (n_points, components)
    if components == 1 and values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    if values.shape != expected:
        raise ValueError(f"point array {name!r} must have shape {expected}, got {values.shape}")
    values = values.astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"point array {name!r} contains NaN or infinite values")
    return values


def check_cells(mesh, name: str) -> None:
    """Raise ``ValueError`` if a vertex, line, polygon or strip of PolyData ``mesh`` refers to a missing point.

    VTK does not check the indices of a cell array; filters then read past the
    points (garbage or a crash) and NumPy raises an ``IndexError``.
    """
    n = mesh.n_points
    for kind, cells in (("vertex", mesh.GetVerts()), ("line", mesh.GetLines()), ("polygon", mesh.GetPolys()),
                        ("strip", mesh.GetStrips())):
        if cells is None or cells.GetNumberOfCells() == 0:
            continue
        from vtkmodules.util.numpy_support import vtk_to_numpy

        index = vtk_to_numpy(cells.GetConnectivityArray())
        if index.size and (index.min() < 0 or index.max() >= n):
            bad = int(index[(index < 0) | (index >= n)][0])
            raise ValueError(f"{name}: a {kind} refers to point {bad}, but there are {n:,} points (corrupt cells)")


def available_memory() -> int | None:
    """Bytes of memory this process can still allocate without swapping, or ``None`` where unknown.

    Linux's ``MemAvailable`` (``/proc/meminfo``: free memory plus the caches it can drop), else the free
    physical pages ``os.sysconf`` reports.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def check_allocation(nbytes: float, what: str) -> None:
    """Raise ``ValueError`` naming ``what`` when about ``nbytes`` bytes cannot fit in the available memory.

    Called before large work (a picture, an analysis, a gridding) so that an option that asks for more memory
    than there is fails at once, in one line, instead of after a while with ``MemoryError`` or an abort.
    """
    available = available_memory()
    if available is not None and nbytes > available:
        raise ValueError(f"{what} needs about {_gib(nbytes)} of memory, more than the {_gib(available)} available")


def _gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB" if nbytes >= 2**30 else f"{nbytes / 2**20:.3g} MiB"
