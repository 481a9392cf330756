"""OpenCL plumbing: one context and queue per process, cached programs, chunked launches.

Device choice honours ``PYOPENCL_CTX`` (as ``pyopencl.create_some_context``
does); without it the first CPU or GPU device found is used. Programs are
built once per (context, source, options) and kept; PoCL also keeps its own
on-disk cache of compiled kernels.
"""

from __future__ import annotations

import os
import threading
import warnings
from functools import cache

import numpy as np

from pvrelief._resources import resource_dir

try:  # pyopencl is a hard dependency, but keep the NumPy path usable without it
    import pyopencl as cl
except ImportError:  # pragma: no cover - exercised only on broken installs
    cl = None


class OpenCLUnavailable(RuntimeError):
    """No OpenCL platform or device could be used."""


_context_lock = threading.Lock()


def _context_and_queue():
    # functools.cache alone would let two threads' first calls each create a context
    with _context_lock:
        return _create_context_and_queue()


@cache
def _create_context_and_queue():
    if cl is None:
        raise OpenCLUnavailable("pyopencl is not installed")
    try:
        if os.environ.get("PYOPENCL_CTX"):
            context = cl.create_some_context(interactive=False)
        else:
            devices = [d for p in cl.get_platforms() for d in p.get_devices()]
            if not devices:
                raise OpenCLUnavailable("no OpenCL device found")
            context = cl.Context([devices[0]])
    except cl.Error as exc:
        raise OpenCLUnavailable(f"no usable OpenCL device: {exc}") from exc
    return context, cl.CommandQueue(context)


def get_queue():
    """Return the process-wide ``pyopencl.CommandQueue``."""
    return _context_and_queue()[1]


def opencl_available() -> bool:
    """Return whether an OpenCL device can be used."""
    try:
        _context_and_queue()
    except OpenCLUnavailable:
        return False
    return True


def resolve_backend(backend: str) -> str:
    """Map ``"auto"`` to ``"opencl"`` or, with a warning, ``"numpy"``."""
    if backend == "opencl":
        _context_and_queue()  # raises OpenCLUnavailable with the reason
        return "opencl"
    if backend == "auto":
        if opencl_available():
            return "opencl"
        warnings.warn("OpenCL is unavailable; using the (much slower) NumPy reference", stacklevel=3)
        return "numpy"
    return "numpy"


@cache
def build_program(filename: str, options: tuple[str, ...] = ()):
    """Build ``kernels/<filename>`` for the process context, once per option set.

    ``#include "relief_features.h"`` works: the kernels folder is on the include path.
    """
    context = _context_and_queue()[0]
    folder = resource_dir("kernels")
    source = (folder / filename).read_text(encoding="utf-8")
    build_options = [f"-I{folder}", "-cl-mad-enable", *options]
    try:
        return cl.Program(context, source).build(options=build_options)
    except cl.RuntimeError as exc:
        raise RuntimeError(f"building OpenCL kernel {filename} with options {build_options} failed:\n{exc}") from exc


def to_device(array: np.ndarray, *, writable: bool = False):
    """Copy a contiguous array to a new device buffer."""
    context = _context_and_queue()[0]
    array = np.ascontiguousarray(array)
    if array.nbytes == 0:  # OpenCL has no empty buffers; kernels never read this one
        return empty_device(4)
    flags = (cl.mem_flags.READ_WRITE if writable else cl.mem_flags.READ_ONLY) | cl.mem_flags.COPY_HOST_PTR
    return cl.Buffer(context, flags, hostbuf=array)


def empty_device(nbytes: int):
    """Allocate an uninitialised device buffer."""
    context = _context_and_queue()[0]
    return cl.Buffer(context, cl.mem_flags.READ_WRITE, size=max(int(nbytes), 4))


def launch_chunked(kernel, n_items: int, args_for_chunk, *, chunk: int, local_size=None, progress=None):
    """Run ``kernel`` over ``n_items`` work items in chunks of ``chunk``.

    ``args_for_chunk(start, count)`` returns the kernel arguments of one chunk.
    Waiting on each chunk lets the progress bar move and a ``KeyboardInterrupt``
    land between chunks instead of after the whole job.
    """
    queue = get_queue()
    if local_size:
        chunk = max(local_size, chunk // local_size * local_size)
    for start in range(0, n_items, chunk):
        count = min(chunk, n_items - start)
        global_size = -(-count // local_size) * local_size if local_size else count
        event = kernel(queue, (global_size,), (local_size,) if local_size else None, *args_for_chunk(start, count))
        event.wait()
        if progress is not None:
            progress.update(count)
