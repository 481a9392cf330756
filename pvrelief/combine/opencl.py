"""The OpenCL combination: ``relief_prepare`` once per analysis, ``relief_combine`` per call (``kernels/combine.cl``).

The output slots of ``relief_combine`` and the layout of its output buffer
come from :mod:`pvrelief.arrays`, the prepared buffer's from the constants below.
"""

from __future__ import annotations

import threading

import numpy as np

from pvrelief import _opencl, arrays
from pvrelief.combine.inputs import Analysis
from pvrelief.combine.reference import auto_feature_filter
from pvrelief.features import MAX_COEFFICIENT, STRENGTH_REFERENCE
from pvrelief.params import CONFIDENCE_WEIGHT, CombineParameters

#: Points per work item of ``relief_combine`` (``RELIEF_LANES``: ``relief_vec`` is a float8).
LANES = 8
#: Prepared slots per scale before the per-direction pairs (``RELIEF_RADIANCE`` in the kernel).
FIXED_SLOTS = 16
# Two of them, as kernels/combine.cl lays them out: W_feature and the filter's measure.
W_FEATURE_SLOT, FILTER_SLOT = 2, 15


def build_options(n_directions: int, n_scales: int) -> tuple[str, ...]:
    """The ``-D`` options of ``kernels/combine.cl`` for ``D`` directions and ``S`` scales."""
    return (f"-DRELIEF_D={n_directions}", f"-DRELIEF_S={n_scales}", f"-DRELIEF_LANES={LANES}",
            f"-DRELIEF_RADIANCE={FIXED_SLOTS}", f"-DRELIEF_CONFIDENCE_WEIGHT={CONFIDENCE_WEIGHT!r}f",
            f"-DRELIEF_MAX_COEFFICIENT={MAX_COEFFICIENT!r}f", f"-DRELIEF_STRENGTH_REFERENCE={STRENGTH_REFERENCE!r}f",
            *arrays.kernel_options(n_scales))


def _padded(n, multiple=64):
    # a global size with many divisors lets the runtime pick a good work-group size
    return -(-n // multiple) * multiple


class OpenCLPrepared:
    """The prepared slots resident on the device, and a reusable output buffer.

    The kernel's arguments and the output buffer are shared by every call: a lock
    makes each call's launch and copy back one step, so that threads cannot mix results.
    """

    def __init__(self, data: Analysis):
        import pyopencl as cl

        self.n = n = data.fits.shape[0]
        self.S = S = len(data.scales)
        D = data.n_directions
        self.n_pad = _padded(n, LANES)
        self.D = D
        self.program = _opencl.build_program("combine.cl", build_options(D, S))
        self.queue = _opencl.get_queue()
        self.per_scale = FIXED_SLOTS + 2 * D
        self.n_slots = S * self.per_scale + 3  # per scale, then the base normal
        self.prep = _opencl.empty_device(4 * self.n_slots * self.n_pad)
        self.layout = arrays.output_layout(n, self.n_pad, S)
        self.size = arrays.output_size(n, self.n_pad, S)
        self.out = _opencl.empty_device(4 * self.size)
        # the analysis's arrays read in place (no copy of the fits, 480 bytes a point by default)
        fits, frame, base = (_opencl.host_buffer(a) for a in (data.fits, data.frame, data.base_normal))
        half = _opencl.to_device(data.half_support.astype(np.float32))
        theta = np.pi * np.arange(D) / D  # as pvrelief.features.slice_directions
        directions = _opencl.to_device(np.c_[np.cos(theta), np.sin(theta)].astype(np.float32))
        prepare = cl.Kernel(self.program, "relief_prepare")
        prepare(self.queue, (_padded(self.n_pad // LANES, 16),), None, fits, frame, base, half, directions,
                self.prep, np.int32(n), np.float32(1.0 / data.vertical_scale)).wait()
        for buffer in (fits, frame, base, half, directions):
            buffer.release()
        self._kernel = cl.Kernel(self.program, "relief_combine")
        self._lock = threading.Lock()

    def auto_feature_filter(self) -> tuple[float, float]:
        """The thresholds of ``feature_filter="auto"``: the filter's quantity and ``W_feature`` read back once."""
        import pyopencl as cl

        if getattr(self, "_auto_filter", None) is None:
            n_slots = self.n_slots
            host = np.empty(n_slots * self.n_pad, dtype=np.float32)
            with self._lock:
                cl.enqueue_copy(self.queue, host, self.prep, is_blocking=True)
            # blocked layout: (blocks, slots, lanes)
            slots = host.reshape(self.n_pad // LANES, n_slots, LANES).transpose(1, 0, 2).reshape(n_slots, -1)
            scales = np.arange(self.S) * self.per_scale
            measure, weight = slots[scales + FILTER_SLOT, : self.n].T, slots[scales + W_FEATURE_SLOT, : self.n].T
            self._auto_filter = auto_feature_filter(measure, weight, self.D)
        return self._auto_filter

    def combine(self, params: CombineParameters) -> dict:
        import pyopencl as cl

        n, S = self.n, self.S
        host = np.empty(self.size, dtype=np.float32)
        weights = cl.Buffer(self.queue.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                            hostbuf=params.scale_weights.astype(np.float32))
        low, high = params.feature_filter if params.feature_filter is not None else (0.0, 0.0)
        with self._lock:
            self._kernel.set_args(self.prep, self.out, np.int32(n), weights, np.float32(params.gamma),
                                  np.float32(params.beta), np.float32(low), np.float32(high),
                                  np.int32(params.feature_filter is not None))
            cl.enqueue_nd_range_kernel(self.queue, self._kernel, (_padded(self.n_pad // LANES, 16),), None)
            cl.enqueue_copy(self.queue, host, self.out, is_blocking=True)
        weights.release()
        outputs = {}
        for array in arrays.COMBINED:
            offset, length = self.layout[array.name]
            values = host[offset : offset + length]
            outputs[array.name] = values if array.components == 1 else values.reshape(n, array.n_components(S))
        return outputs
