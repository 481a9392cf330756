"""The OpenCL combination: ``relief_prepare`` once per analysis, ``relief_combine`` per call (``kernels/combine.cl``).

The output slots of ``relief_combine`` and the layout of its output buffer
come from :mod:`pvrelief.arrays`, the prepared buffer's from the constants below.
"""

from __future__ import annotations

import threading

import numpy as np

from pvrelief import _opencl, arrays
from pvrelief.combine.inputs import Analysis
from pvrelief.combine.reference import auto_feature_filter, filter_sample
from pvrelief.features import MAX_COEFFICIENT, STRENGTH_REFERENCE
from pvrelief.params import CONFIDENCE_WEIGHT, FILTER_TONE_FLOOR, CombineParameters

#: Prepared slots per scale before the per-direction pairs (``RELIEF_RADIANCE`` in the kernel).
FIXED_SLOTS = 16
# Two of them, as kernels/combine.cl lays them out: W_feature and the filter's measure.
W_FEATURE_SLOT, FILTER_SLOT = 2, 15


def build_options(n_directions: int, n_scales: int, lanes: int = _opencl.CPU_VARIANT.lanes) -> tuple[str, ...]:
    """The ``-D`` options of ``kernels/combine.cl``: ``D`` directions, ``S`` scales, ``lanes`` points a work item."""
    return (f"-DRELIEF_D={n_directions}", f"-DRELIEF_S={n_scales}", f"-DRELIEF_LANES={lanes}",
            f"-DRELIEF_RADIANCE={FIXED_SLOTS}", f"-DRELIEF_CONFIDENCE_WEIGHT={CONFIDENCE_WEIGHT!r}f",
            f"-DRELIEF_TONE_FLOOR={FILTER_TONE_FLOOR!r}f",
            f"-DRELIEF_MAX_COEFFICIENT={MAX_COEFFICIENT!r}f", f"-DRELIEF_STRENGTH_REFERENCE={STRENGTH_REFERENCE!r}f",
            *arrays.kernel_options(n_scales))


class OpenCLPrepared:
    """The combination of one analysis on the device: its first call at once, later ones from prepared slots.

    The first :meth:`combine` runs ``relief_combine_direct``, which prepares
    and combines each block in the work item's own memory; the second prepares
    the slots (``relief_prepare``) into a buffer kept on the device, from which
    every later call combines (``relief_combine``, fast enough for a slider).
    Most analyses are combined once, and then never write the prepared buffer
    (4 bytes a slot, 99 slots a point by default) nor map the fresh memory it
    would fill. Both read the analysis's arrays in place: the caller passes its
    :class:`~pvrelief.combine.inputs.Analysis` to each call (the cache keeps none).

    The kernels' arguments are shared by every call: a lock makes each call's
    launch one step, so that threads cannot mix results. ``variant``: the
    kernels' layout (:class:`pvrelief._opencl.KernelVariant`; default: the
    device's).
    """

    def __init__(self, data: Analysis, variant: _opencl.KernelVariant | None = None):
        import pyopencl as cl

        self.variant = variant = _opencl.device_variant() if variant is None else variant
        self.lanes = lanes = variant.lanes
        self.local_size = variant.combine_local_size
        self.n = n = data.fits.shape[0]
        self.S = S = len(data.scales)
        self.D = D = data.n_directions
        self.n_pad = _opencl.round_up(n, lanes)
        # a work item per block of lanes points
        self._global_size = (_opencl.round_up(self.n_pad // lanes, self.local_size),)
        self.program = _opencl.build_program("combine.cl", build_options(D, S, lanes))
        self.queue = _opencl.get_queue()
        self.per_scale = FIXED_SLOTS + 2 * D
        self.n_slots = S * self.per_scale + 3  # per scale, then the base normal
        self.layout = arrays.output_layout(n, self.n_pad, S)
        self.size = arrays.output_size(n, self.n_pad, S)
        self.vertical_scale = data.vertical_scale
        self.row_length = data.row_length
        self.prep = None
        self._combined = False
        self._kernel = cl.Kernel(self.program, "relief_combine")
        self._lock = threading.Lock()

    def _inputs(self, data: Analysis):
        """The per-cubic inputs of the preparation: device buffers, the analysis's arrays read in place."""
        if data is None or data.fits.shape[0] != self.n:
            raise ValueError("the analysis of this preparation is needed to prepare it")
        theta = np.pi * np.arange(self.D) / self.D  # as pvrelief.features.slice_directions
        return (*(_opencl.host_buffer(a) for a in (data.fits, data.frame, data.base_normal)),
                _opencl.to_device(data.half_support.astype(np.float32)),
                _opencl.to_device(np.c_[np.cos(theta), np.sin(theta)].astype(np.float32)))

    def _prepare(self, data: Analysis) -> None:
        """Fill the prepared buffer (once; the caller holds the lock)."""
        import pyopencl as cl

        if self.prep is not None:
            return
        inputs = self._inputs(data)
        self.prep = _opencl.empty_device(4 * self.n_slots * self.n_pad)
        prepare = cl.Kernel(self.program, "relief_prepare")
        prepare(self.queue, self._global_size, (self.local_size,), *inputs, self.prep, np.int32(self.n),
                np.float32(1.0 / self.vertical_scale)).wait()
        for buffer in inputs:
            buffer.release()

    def auto_feature_filter(self, data: Analysis = None) -> tuple[float, float]:
        """The thresholds of ``feature_filter="auto"``: the filter's quantity and ``W_feature`` read back once.

        ``data``: the analysis, needed if the slots are not prepared yet.
        """
        import pyopencl as cl

        rows = filter_sample(self.n, self.row_length)
        if getattr(self, "_auto_filter", None) is None and self.prep is None and data is not None:
            # not prepared yet: only the two slots it reads are written (the analysis is then combined in one pass,
            # without the prepared buffer's 4 N_SLOTS bytes a point)
            self._auto_filter = auto_feature_filter(*self.filter_measures(data, rows), self.D)
        if getattr(self, "_auto_filter", None) is None:
            scales = np.arange(self.S) * self.per_scale
            with self._lock:  # mapped, not copied: only two slots per scale are read
                self._prepare(data)
                mapped, _ = cl.enqueue_map_buffer(self.queue, self.prep, cl.map_flags.READ, 0,
                                                  (self.n_pad // self.lanes, self.n_slots, self.lanes), np.float32)
                # blocked layout: (blocks, slots, lanes) -> (n, S), of the sample's points
                blocks, lanes = np.divmod(rows, self.lanes)
                measure, weight = (mapped[blocks[:, None], scales + slot, lanes[:, None]]
                                   for slot in (FILTER_SLOT, W_FEATURE_SLOT))
                del mapped
            self._auto_filter = auto_feature_filter(measure, weight, self.D)
        return self._auto_filter

    def filter_measures(self, data: Analysis, rows) -> tuple[np.ndarray, np.ndarray]:
        """The feature filter's measure and ``W_feature`` of the points ``rows``, ``(len(rows), S)`` each, read from
        the two slots that ``relief_filter_slots`` writes for every point of ``data``, the analysis."""
        import pyopencl as cl

        inputs = self._inputs(data)
        blocks = self.n_pad // self.lanes
        host = _opencl.aligned_empty(blocks * 2 * self.S * self.lanes)
        out = _opencl.host_output(host)
        with self._lock:
            cl.Kernel(self.program, "relief_filter_slots")(
                self.queue, self._global_size, (self.local_size,), *inputs, out, np.int32(self.n),
                np.float32(1.0 / self.vertical_scale)).wait()
            _opencl.read_back(out, host)
        for buffer in (*inputs, out):
            buffer.release()
        slots = host.reshape(blocks, self.S, 2, self.lanes)
        block, lane = np.divmod(rows, self.lanes)
        return slots[block, :, 0, lane], slots[block, :, 1, lane]

    def combine(self, params: CombineParameters, data: Analysis = None, *, out=None) -> dict:
        """The combined arrays; ``data``, the analysis, is needed until the slots are prepared (the first two calls).

        ``out``: a page-aligned float32 buffer of at least :attr:`size` values (:func:`pvrelief._opencl.aligned_empty`)
        that the arrays are written into and are views of, for a caller that combines block after block and
        copies them out (fresh memory for each block would be mapped, page by page, each time).
        """
        import pyopencl as cl

        n, S = self.n, self.S
        # the kernel writes the outputs here, in place
        host = _opencl.aligned_empty(self.size) if out is None else out[: self.size]
        out = _opencl.host_output(host)
        weights = _opencl.to_device(np.asarray(params.scale_weights, np.float32))
        low, high = params.feature_filter if params.feature_filter is not None else (0.0, 0.0)
        user = (np.int32(n), weights, np.float32(params.gamma), np.float32(params.beta), np.float32(low),
                np.float32(high), np.int32(params.feature_filter is not None))
        with self._lock:
            if self.prep is None and not self._combined:
                inputs = self._inputs(data)
                direct = cl.Kernel(self.program, "relief_combine_direct")
                direct(self.queue, self._global_size, (self.local_size,), *inputs,
                       np.float32(1.0 / self.vertical_scale), out, *user).wait()
                for buffer in inputs:
                    buffer.release()
            else:
                self._prepare(data)
                self._kernel.set_args(self.prep, out, *user)
                cl.enqueue_nd_range_kernel(self.queue, self._kernel, self._global_size, (self.local_size,))
            self._combined = True
            _opencl.read_back(out, host)
        for buffer in (out, weights):
            buffer.release()
        outputs = {}
        for array in arrays.COMBINED:
            offset, length = self.layout[array.name]
            values = host[offset : offset + length]
            outputs[array.name] = values if array.components == 1 else values.reshape(n, array.n_components(S))
        return outputs
