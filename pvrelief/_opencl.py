"""OpenCL plumbing shared by the analysis, the combination and the tiles: context, queue, programs, launches.

Device choice honours ``PYOPENCL_CTX`` (as ``pyopencl.create_some_context``
does); without it the first CPU or GPU device found is used. Programs are
built once per (context, file, options) and kept; their binaries are kept on
disk too (:func:`kept_binary_path`), so that the next process builds each from
its binary, in a tenth of the time of PoCL's own cache of builds from source.

The kernels' variants (how many points a work item holds in its vectors, the
work-group sizes) are chosen from what the device reports
(:func:`device_profile`, :func:`kernel_variant`), never from its name: on a CPU
the variant PoCL is tuned for, elsewhere one sized by the device's preferred
vector width and work-group multiple.
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import threading
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from pathlib import Path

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
            context = _first_working_context([d for p in cl.get_platforms() for d in p.get_devices()])
    except cl.Error as exc:
        raise OpenCLUnavailable(f"no usable OpenCL device: {exc}") from exc
    return context, cl.CommandQueue(context)


@contextmanager
def _compiling():
    """SIGINT and SIGTERM held off this thread while PoCL's compiler runs in it (restored, and any pending one
    delivered, after): a signal in the middle of the compiler fails one of its system calls and it prints
    "1 error generated." before the program's one line; held here, it reaches the program's watcher thread
    (:mod:`pvrelief.interrupt`), which exits at once."""
    if not hasattr(signal, "pthread_sigmask"):  # (Windows)
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


_PROBE = "__kernel void probe(__global float *a) { a[get_global_id(0)] = sqrt((float)get_global_id(0)); }"


def _first_working_context(devices):
    """A context on the first device that builds a kernel: a PoCL whose LLVM predates the CPU lists it,
    then fails every build ("unknown target CPU 'generic'"), and another platform may hold one that works."""
    if not devices:
        raise OpenCLUnavailable("no OpenCL device found")
    failures = []
    for device in devices:
        context = cl.Context([device])
        try:
            with _compiling():
                _build(context, _PROBE, [])
        except cl.Error as exc:
            log = str(exc).strip().splitlines()
            failures.append(f"{device.name}: {next((line for line in log if 'error' in line.lower()), log[0])}")
            continue
        return context
    hint = ""
    if any("unknown target CPU" in failure for failure in failures):
        hint = (" (this PoCL's compiler does not know the CPU: install a newer PoCL, e.g. the distribution's "
                "pocl-opencl-icd, or set PYOPENCL_CTX)")
    raise OpenCLUnavailable("no OpenCL device builds kernels: " + "; ".join(failures) + hint)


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


def get_context():
    """Return the process-wide ``pyopencl.Context``."""
    return _context_and_queue()[0]


@dataclass(frozen=True)
class DeviceProfile:
    """What an OpenCL device reports of itself, as far as the kernels' variants depend on it."""

    name: str
    is_cpu: bool
    #: ``CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT``: floats the device likes in one vector (1 on most GPUs).
    float_vector_width: int
    #: Bytes of local (work-group) memory.
    local_memory: int
    max_work_group_size: int
    compute_units: int


def device_profile(device=None) -> DeviceProfile:
    """The :class:`DeviceProfile` of ``device`` (default: the process context's device)."""
    if device is None:
        device = get_context().devices[0]
    return DeviceProfile(
        name=device.name.strip(),
        is_cpu=bool(device.type & cl.device_type.CPU),
        float_vector_width=int(device.preferred_vector_width_float),
        local_memory=int(device.local_mem_size),
        max_work_group_size=int(device.max_work_group_size),
        compute_units=int(device.max_compute_units),
    )


#: The vector widths the kernels are written for (``RELIEF_LANES`` of ``kernels/relief_features.h``).
LANE_COUNTS = (2, 4, 8, 16)


@dataclass(frozen=True)
class KernelVariant:
    """How the kernels are laid out on a device.

    ``lanes``: points per work item of the combination, one per lane of its
    vectors (``RELIEF_LANES``); ``combine_local_size``, ``mesh_local_size``,
    ``grid_local_size`` and ``pixel_local_size``: work items per group of the
    combination, of the mesh walks, of a height field's fits (along a row) and of
    the per-pixel shading.

    Every kernel is launched with its group size fixed, the global size rounded
    up to it (the kernels skip the items beyond their work): PoCL compiles a
    kernel anew for each group size it runs, and a size left to the runtime follows
    the work's, so that every raster of new dimensions cost seconds of compiling.
    """

    lanes: int = 8
    combine_local_size: int = 16
    mesh_local_size: int = 8
    grid_local_size: int = 16
    pixel_local_size: int = 256

    def __post_init__(self):
        if self.lanes not in LANE_COUNTS:
            raise ValueError(f"lanes must be one of {LANE_COUNTS}, got {self.lanes!r}")
        for name in ("combine_local_size", "mesh_local_size", "grid_local_size", "pixel_local_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


#: A CPU's variant (PoCL's): 8 lanes, the width of AVX's vectors; 16 work items a group of the combination,
#: whose slots PoCL keeps for the whole group on one thread's stack (99 vectors a work item by default: a
#: group size left to the runtime can be thousands, and the stack overflow a crash); 8 a group of the mesh
#: walks, which diverge (PoCL's work-group vectoriser gains nothing on them, and eight walks of one vertex's
#: neighbourhood side by side share the triangles they load).
CPU_VARIANT = KernelVariant()

# Work items a group on other devices, in multiples of their SIMD width (a warp or wavefront).
_GPU_GROUP = 64


def kernel_variant(profile: DeviceProfile | None = None) -> KernelVariant:
    """The :class:`KernelVariant` for a device (default: the process context's).

    A CPU gets :data:`CPU_VARIANT`. Another device gets vectors of its
    preferred float width (at least 2: one point per lane, each work item a
    few points) and groups of 64 work items, or as many as it takes.

    Examples
    --------
    >>> from pvrelief._opencl import DeviceProfile, kernel_variant
    >>> gpu = DeviceProfile("a GPU", False, 1, 49152, 1024, 132)
    >>> kernel_variant(gpu)
    KernelVariant(lanes=2, combine_local_size=64, mesh_local_size=64, grid_local_size=64, pixel_local_size=64)
    """
    if profile is None:
        profile = device_profile()
    if profile.is_cpu:
        return CPU_VARIANT
    lanes = min((n for n in LANE_COUNTS if n >= profile.float_vector_width), default=LANE_COUNTS[-1])
    group = max(1, min(_GPU_GROUP, profile.max_work_group_size))
    return KernelVariant(lanes=lanes, combine_local_size=group, mesh_local_size=group, grid_local_size=group,
                         pixel_local_size=group)


@cache
def _device_variant(context) -> KernelVariant:
    return kernel_variant(device_profile(context.devices[0]))


def device_variant() -> KernelVariant:
    """The :class:`KernelVariant` of the process context's device (computed once)."""
    return _device_variant(get_context())


_build_lock = threading.Lock()  # two threads' first calls build a program once


def build_program(filename: str, options: tuple[str, ...] = ()):
    """Build ``kernels/<filename>`` for the process context, once per option set.

    The kernels' own ``#include "relief_features.h"`` lines are resolved here
    (:func:`kernel_source`), not through an ``-I`` option: PoCL accepts no quoted
    include path, so an unquoted one would break in a folder with a space.
    """
    with _build_lock:
        return _built_program(get_context(), filename, tuple(options))


@cache
def _built_program(context, filename, options):
    build_options = ["-cl-mad-enable", *options]
    try:
        with _compiling():
            return _build(context, kernel_source(filename), build_options)
    except cl.RuntimeError as exc:
        raise RuntimeError(f"building OpenCL kernel {filename} with options {build_options} failed:\n{exc}") from exc


def _build(context, source: str, options: list[str]):
    """``cl.Program(context, source).build(options=options)``, from the binary of an earlier build where one was kept
    (:func:`kept_binary_path`): PoCL's own cache of builds from source still preprocesses the source, 25-40 ms a
    program, where a binary builds in 2-3 ms. A binary the device refuses (damaged, or of another driver that
    reports the same version) is replaced by a new build."""
    path = kept_binary_path(context, source, options)
    if path is not None and path.is_file():
        try:
            return cl.Program(context, context.devices, [path.read_bytes()]).build(options=options)
        except (cl.Error, OSError):
            pass
    program = cl.Program(context, source).build(options=options)
    if path is not None:
        _keep_binary(program, path)
    return program


#: The folder of the kept binaries: this environment variable, else the user's cache folder; ``off`` keeps none.
KERNEL_CACHE_VARIABLE = "PVRELIEF_KERNEL_CACHE"


def kept_binary_path(context, source: str, options) -> Path | None:
    """Where the binary of ``source`` built with ``options`` for the device of ``context`` is kept, or ``None``
    (no binaries kept: :data:`KERNEL_CACHE_VARIABLE` is ``off``, or pyopencl's ``PYOPENCL_NO_CACHE`` is set, or the
    context has several devices). Its name is a hash of the source, the options and the device, its platform and
    driver as they report themselves: a new driver or PoCL builds anew."""
    folder = os.environ.get(KERNEL_CACHE_VARIABLE, "")
    if folder.lower() == "off" or os.environ.get("PYOPENCL_NO_CACHE") or len(context.devices) != 1:
        return None
    if not folder:
        import platformdirs  # (pyopencl's own dependency)

        folder = Path(platformdirs.user_cache_dir("pvrelief")) / "kernels"
    device = context.devices[0]
    identity = [source, *options, device.name, device.version, device.driver_version, device.platform.name,
                device.platform.version]
    return Path(folder) / (hashlib.sha256("\0".join(identity).encode()).hexdigest() + ".bin")


def _keep_binary(program, path: Path) -> None:
    """Write ``program``'s binary to ``path`` whole (a partial file under another name, renamed), or nothing: a
    folder that cannot be written only costs the next process its build."""
    partial = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}")
    try:
        binary = program.binaries[0]
        if binary:
            path.parent.mkdir(parents=True, exist_ok=True)
            partial.write_bytes(binary)
            os.replace(partial, path)
    except (cl.Error, OSError):
        try:
            partial.unlink(missing_ok=True)
        except OSError:
            pass


def warm_up(programs=None) -> None:
    """Make the context and build ``programs()`` (``(filename, options)`` pairs) on a thread of their own.

    For a caller that needs them after some host work: the device is found and
    the programs built (or read from PoCL's cache) meanwhile, on another core
    (PoCL's compiler releases the GIL); :func:`build_program` then finds them
    built, or waits for the build under way. ``programs`` is called once the
    context exists (the options may depend on the device). Failures are left
    for the caller's own calls to report. The thread is not a daemon: the
    interpreter's exit waits for a build under way (a fraction of a second),
    where a daemon thread still inside PoCL's compiler made the process abort
    ("terminate called without an active exception") when a command failed
    early, about one time in two.
    """
    if cl is None:
        return

    def run():
        try:
            _context_and_queue()
            for filename, options in programs() if programs is not None else ():
                build_program(filename, options)
        except Exception:  # reported by the caller's own calls, in its thread
            pass

    threading.Thread(target=run, name="pvrelief-opencl", daemon=False).start()


_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$', re.MULTILINE)


def kernel_source(filename: str) -> str:
    """The text of ``kernels/<filename>`` with its ``#include "..."`` of the kernels folder inlined (once each)."""
    folder = resource_dir("kernels")
    seen = set()

    def inline(name):
        if name in seen:
            return ""
        seen.add(name)
        text = (folder / name).read_text(encoding="utf-8")
        return _INCLUDE.sub(lambda match: inline(match.group(1)), text)

    return inline(filename)


def to_device(array: np.ndarray):
    """Copy an array to a new read-only device buffer."""
    context = _context_and_queue()[0]
    array = np.ascontiguousarray(array)
    if array.nbytes == 0:  # OpenCL has no empty buffers; kernels never read this one
        return empty_device(4)
    return cl.Buffer(context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=array)


def host_buffer(array: np.ndarray, dtype=np.float32):
    """A read-only device buffer over ``array`` itself (``USE_HOST_PTR``): no copy on a CPU device.

    The array (converted to contiguous ``dtype`` first if it is not) must not change while
    kernels read the buffer; the buffer keeps it alive.
    """
    context = _context_and_queue()[0]
    array = np.ascontiguousarray(array, dtype=dtype)
    if array.nbytes == 0:
        return empty_device(4)
    return cl.Buffer(context, cl.mem_flags.READ_ONLY | cl.mem_flags.USE_HOST_PTR, hostbuf=array)


def aligned_empty(count: int, dtype=np.float32, alignment: int = 4096) -> np.ndarray:
    """An uninitialised 1-D array whose data starts on an ``alignment``-byte boundary.

    For :func:`host_output`: kernels store whole vectors, which must be aligned.
    """
    itemsize = np.dtype(dtype).itemsize
    raw = np.empty(count * itemsize + alignment, dtype=np.uint8)
    start = -raw.ctypes.data % alignment
    return raw[start : start + count * itemsize].view(dtype)


def host_output(array: np.ndarray):
    """A write-only device buffer over ``array`` itself (``USE_HOST_PTR``): kernels write into it in place.

    Call :func:`read_back` after the kernels and before reading ``array``.
    """
    return cl.Buffer(_context_and_queue()[0], cl.mem_flags.WRITE_ONLY | cl.mem_flags.USE_HOST_PTR, hostbuf=array)


def read_back(buffer, array: np.ndarray) -> None:
    """Make the device's writes to ``buffer`` (from :func:`host_output`) visible in ``array``.

    A blocking map and unmap: no copy where the device shares the host's memory.
    """
    mapped, _ = cl.enqueue_map_buffer(get_queue(), buffer, cl.map_flags.READ, 0, array.shape, array.dtype)
    del mapped


def empty_device(nbytes: int):
    """Allocate an uninitialised device buffer."""
    context = _context_and_queue()[0]
    return cl.Buffer(context, cl.mem_flags.READ_WRITE, size=max(int(nbytes), 4))


def round_up(n: int, multiple: int) -> int:
    """``n`` rounded up to a multiple of ``multiple``: a global size for work groups of ``multiple`` items."""
    return -(-int(n) // multiple) * multiple


def launch_chunked(kernel, n_items: int, args_for_chunk, *, chunk: int, local_size: int, progress=None):
    """Run ``kernel`` over ``n_items`` work items in chunks of ``chunk``, in groups of ``local_size``.

    Each launch has a multiple of ``local_size`` items: the kernel skips those past the chunk's ``count``.
    ``args_for_chunk(start, count)`` returns the kernel arguments of one chunk.
    Waiting on each chunk lets the progress bar move and a ``KeyboardInterrupt``
    land between chunks instead of after the whole job.
    """
    queue = get_queue()
    chunk = max(local_size, chunk // local_size * local_size)
    for start in range(0, n_items, chunk):
        count = min(chunk, n_items - start)
        event = kernel(queue, (round_up(count, local_size),), (local_size,), *args_for_chunk(start, count))
        event.wait()
        if progress is not None:
            progress.update(count)
