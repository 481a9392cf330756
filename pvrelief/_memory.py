"""Give freed memory back to the system between the long steps of a large job.

glibc's allocator keeps what a process frees in its heaps, and in the heaps of
the threads that freed it (the sparse products' and the fits' threads): NumPy's
blocks of a few megabytes each go there, and a scan of millions of points leaves
hundreds of megabytes held that the next step, with other sizes, does not reuse.
:func:`release` hands them back (``malloc_trim``); elsewhere it does nothing.
"""

from __future__ import annotations

import sys

_trim = None


def release() -> None:
    """Return the allocator's free memory to the system (glibc's ``malloc_trim``; a no-op elsewhere)."""
    global _trim
    if _trim is None:
        _trim = False
        if sys.platform.startswith("linux"):
            import ctypes  # here: a job that never trims (a DEM's) does without its 10 ms of imports
            import ctypes.util

            try:
                _trim = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
                _trim.argtypes, _trim.restype = [ctypes.c_size_t], ctypes.c_int
            except (OSError, AttributeError):  # not glibc (musl has no malloc_trim)
                _trim = False
    if _trim:
        _trim(0)
