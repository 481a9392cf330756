"""combine(): per-cubic features combined over directions and scales, then filtered.

The work is split in two (relief-math.md sections 4-5):

1. *prepare*, once per analysis: the features of every cubic and their weighted
   sums over the directions of each scale, which do not depend on any user
   parameter. The result stays resident (on the OpenCL device, or as NumPy
   arrays) in a small cache keyed on the analysis's arrays;
2. *combine*, per call: the feature filter, the sum over scales with the user's
   weights, the radiance-scaling exponent and the normal slerp. On OpenCL this is
   one kernel launch and one copy back, cheap enough for a slider.
"""

from __future__ import annotations

import numbers
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import pyvista as pv

from pvrelief import _validate
from pvrelief.features import INVALID, cubic_features, local_normal, slice_directions

#: Point arrays that :func:`combine` adds.
OUTPUT_ARRAYS = (
    "relief_membership",
    "relief_normal",
    "relief_curvature",
    "relief_mean_curvature",
    "relief_feature_curvature",
    "relief_visibility",
    "relief_height_fit",
    "relief_inflection_distance",
    "relief_alpha",
    "relief_scale_weight",
)
#: The largest accepted scale weight (keeps every sum finite in float32).
MAX_SCALE_WEIGHT = 1e6
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_CACHE_SIZE = 3  # prepared analyses kept (each holds its prepared arrays or device buffers)
_CHUNK = 8192  # points per NumPy preparation chunk (bounds its temporaries)


@dataclass(frozen=True)
class _Parameters:
    scale_weights: np.ndarray  # (S,) float64
    feature_filter: tuple[float, float] | None
    gamma: float
    beta: float


@dataclass
class _Analysis:
    fits: np.ndarray  # (n, D * S * 5)
    frame: np.ndarray  # (n, 3)
    base_normal: np.ndarray  # (n, 3)
    n_directions: int
    scales: tuple[int, ...]
    half_support: np.ndarray  # (S,) float64
    key: tuple
    owners: tuple  # the VTK arrays behind the key


def _field_value(dataset, name):
    if name not in dataset.field_data:
        raise ValueError(f"analysis has no field array {name!r}: pass the result of pvrelief.analyze()")
    return np.asarray(dataset.field_data[name]).ravel()


def _point_array(dataset, name, components):
    if name not in dataset.point_data:
        raise ValueError(f"analysis has no point array {name!r}: pass the result of pvrelief.analyze()")
    values = dataset.point_data[name]
    expected = (dataset.n_points, components)
    if values.shape != expected:
        raise ValueError(f"point array {name!r} must have shape {expected}, got {values.shape}")
    if not np.issubdtype(values.dtype, np.floating):
        raise TypeError(f"point array {name!r} must be floating point, got dtype {values.dtype}")
    return values


def _read_analysis(analysis) -> _Analysis:
    if not isinstance(analysis, pv.DataSet):
        raise TypeError(f"analysis must be a pyvista.DataSet returned by pvrelief.analyze(), got {type(analysis)}")
    if "relief_fits" not in analysis.point_data:
        raise ValueError("analysis has no point array 'relief_fits': pass the result of pvrelief.analyze()")
    scales = _field_value(analysis, "relief_scales")
    directions = _field_value(analysis, "relief_directions")
    spacing = _field_value(analysis, "relief_spacing")
    if scales.size == 0 or not np.all(np.isfinite(scales)) or np.any(scales < 2) or np.any(np.diff(scales) <= 0):
        raise ValueError(f"field array 'relief_scales' must hold increasing sample counts >= 2, got {scales}")
    if directions.size != 1 or not np.isfinite(directions[0]) or directions[0] < 1:
        raise ValueError(f"field array 'relief_directions' must hold one count >= 1, got {directions}")
    if spacing.size != 1 or not np.isfinite(spacing[0]) or spacing[0] <= 0:
        raise ValueError(f"field array 'relief_spacing' must hold one positive length, got {spacing}")
    scales = tuple(int(s) for s in scales)
    n_directions = int(directions[0])
    fits = _point_array(analysis, "relief_fits", n_directions * len(scales) * 5)
    frame = _point_array(analysis, "relief_frame", 3)
    base_normal = _point_array(analysis, "relief_base_normal", 3)
    # s_j = 2 K_j dt with K_j = (N_j - 1) // 2; the fit uses t in [-s_j / 2, s_j / 2].
    half_support = np.array([(s - 1) // 2 for s in scales], dtype=np.float64) * float(spacing[0])

    point_data = analysis.GetPointData()
    owners = tuple(point_data.GetArray(name) for name in ("relief_fits", "relief_frame", "relief_base_normal"))
    key = (
        tuple((a.__array_interface__["data"][0], a.shape, a.dtype.str) for a in (fits, frame, base_normal)),
        tuple(owner.GetMTime() for owner in owners),
        scales,
        n_directions,
        float(spacing[0]),
    )
    return _Analysis(fits, frame, base_normal, n_directions, scales, half_support, key, owners)


def _check_parameters(n_scales, scale_weights, feature_filter, gamma, beta) -> _Parameters:
    if scale_weights is None:
        weights = np.ones(n_scales)
    else:
        if isinstance(scale_weights, (str, bytes)) or isinstance(scale_weights, numbers.Number):
            raise TypeError(f"scale_weights must be a sequence of {n_scales} numbers, got {scale_weights!r}")
        try:
            weights = np.array(scale_weights, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"scale_weights must be a sequence of {n_scales} numbers, got {scale_weights!r}") from None
        if weights.shape != (n_scales,):
            raise ValueError(
                f"scale_weights must have one weight per scale ({n_scales}), got shape {weights.shape}"
            )
        if not np.all(np.isfinite(weights)) or np.any(weights < 0) or np.any(weights > MAX_SCALE_WEIGHT):
            raise ValueError(f"scale_weights must be finite, >= 0 and <= {MAX_SCALE_WEIGHT:g}, got {weights}")
    if feature_filter is not None:
        if isinstance(feature_filter, (str, bytes)):
            raise TypeError(f"feature_filter must be None or a pair (low, high), got {feature_filter!r}")
        try:
            low, high = (float(v) for v in feature_filter)
        except (TypeError, ValueError):
            raise TypeError(f"feature_filter must be None or a pair (low, high), got {feature_filter!r}") from None
        if not (np.isfinite(low) and np.isfinite(high)):
            raise ValueError(f"feature_filter thresholds must be finite, got {feature_filter!r}")
        if low > high:
            raise ValueError(f"feature_filter must have low <= high, got low={low}, high={high}")
        feature_filter = (low, high)
    gamma = _validate.check_positive_float(gamma, "gamma", allow_zero=True)
    beta = _validate.check_positive_float(beta, "beta", allow_zero=True)
    return _Parameters(weights, feature_filter, gamma, beta)


# --------------------------------------------------------------------------- NumPy


def _smoothstep(low, high, x):
    if high <= low:
        return (x >= high).astype(np.float64)
    s = np.clip((x - low) / (high - low), 0.0, 1.0)
    return s * s * (3 - 2 * s)


class _NumpyPrepared:
    """The parameter-independent sums over directions, as float64 arrays."""

    def __init__(self, data: _Analysis):
        n, D, S = data.fits.shape[0], data.n_directions, len(data.scales)
        names = ("w_free", "w_membership", "w_feature", "w_inflection", "kappa0", "kappa_feature", "height",
                 "inflection", "visibility", "filter")
        self.sums = {name: np.empty((n, S)) for name in names}
        self.membership = np.empty((n, S, 3))
        self.normal = np.empty((n, S, 3))
        self.radiance_weight = np.empty((n, S, D))
        self.log_attenuation = np.empty((n, S, D))
        base = np.asarray(data.base_normal, dtype=np.float64)
        self.base_normal = base / np.linalg.norm(base, axis=1, keepdims=True)
        for start in range(0, n, _CHUNK):
            self._prepare(data, slice(start, min(start + _CHUNK, n)))

    def _prepare(self, data, rows):
        D, S = data.n_directions, len(data.scales)
        u = np.asarray(data.fits[rows], dtype=np.float64).reshape(-1, D, S, 5)
        f = cubic_features(u, data.half_support)
        valid = f.kind != INVALID
        nb = self.base_normal[rows]
        t_dir = slice_directions(data.frame[rows], nb, D)
        normals = local_normal(u[..., 1], t_dir[:, :, None, :], nb[:, None, None, :])
        wf, wm, wo, wi = f.w_free, f.w_membership, f.w_feature, f.w_inflection
        s = self.sums
        s["w_free"][rows] = wf.sum(1)
        s["w_membership"][rows] = wm.sum(1)
        s["w_feature"][rows] = wo.sum(1)
        s["w_inflection"][rows] = wi.sum(1)
        s["kappa0"][rows] = (wf * f.kappa0).sum(1)
        s["kappa_feature"][rows] = (wo * f.kappa_feature).sum(1)
        s["height"][rows] = np.where(valid, wf * np.nan_to_num(u[..., 0]), 0.0).sum(1)
        s["inflection"][rows] = (wi * (1 - f.d_inflection)).sum(1)
        s["visibility"][rows] = (wf * f.visibility).sum(1)
        self.membership[rows] = (wm[..., None] * f.membership).sum(1)
        self.normal[rows] = (wf[..., None] * normals).sum(1)
        # eq. 8: std over the valid directions of eta, times |F_j| of the feature curvature
        eta = np.where(valid, np.clip(np.nan_to_num(u[..., 4]), 0, 1), np.nan)
        count = valid.sum(1)
        safe = np.maximum(count, 1)
        mean = np.where(valid, eta, 0.0).sum(1) / safe
        var = np.where(valid, (np.nan_to_num(eta) - mean[:, None, :]) ** 2, 0.0).sum(1) / safe
        w_feature = s["w_feature"][rows]
        feature = np.where(w_feature > 0, s["kappa_feature"][rows] / np.where(w_feature > 0, w_feature, 1), 0.0)
        s["filter"][rows] = np.sqrt(var) * np.abs(feature)
        self.radiance_weight[rows] = np.moveaxis(wo * f.kappa0, 1, 2)
        # (1 - spread^2)^gamma = 2^(gamma log2(1 - spread^2)), with 0^gamma = 0 and 0^0 = 1 (as the kernel)
        q = 1 - f.spread**2
        log_q = np.where(q > 0, np.log2(np.where(q > 0, q, 1)), -_FLOAT32_MAX)
        self.log_attenuation[rows] = np.moveaxis(log_q, 1, 2)

    def combine(self, params: _Parameters) -> dict:
        s = self.sums
        S = s["w_free"].shape[1]
        alpha = np.broadcast_to(params.scale_weights, s["w_free"].shape)
        if params.feature_filter is not None:
            alpha = alpha * _smoothstep(*params.feature_filter, s["filter"])

        def total(values):
            return np.einsum("ns,ns...->n...", alpha, values)

        def ratio(numerator, weight, fallback):
            ok = weight > 0
            shape = (-1,) + (1,) * (numerator.ndim - 1)
            out = numerator / np.where(ok, weight, 1).reshape(shape)
            return np.where(ok.reshape(shape), out, fallback)

        w_free, w_membership = total(s["w_free"]), total(s["w_membership"])
        w_feature, w_inflection = total(s["w_feature"]), total(s["w_inflection"])
        any_fit = w_free > 0
        alpha_bar = np.where(any_fit, alpha.sum(1) / S, 0.0)
        radiance = total((self.radiance_weight * np.exp2(params.gamma * self.log_attenuation)).sum(2))
        membership = ratio(total(self.membership), w_membership, np.array([0.0, 1.0, 0.0]))
        visibility = ratio(total(s["visibility"]), w_free, 1.0)

        nb = self.base_normal
        normal_sum = total(self.normal)
        length = np.linalg.norm(normal_sum, axis=1, keepdims=True)
        fitted = np.where(any_fit[:, None], normal_sum / np.where(length > 0, length, 1), nb)
        # slerp as a rotation of n_B towards N, capped at a quarter turn (as the kernel)
        cos_angle = np.maximum((nb * fitted).sum(1), 0.0)
        perp = fitted - cos_angle[:, None] * nb
        sin_angle = np.linalg.norm(perp, axis=1)
        angle = np.minimum(np.arctan2(sin_angle, cos_angle) * params.beta * alpha_bar, np.pi / 2)
        direction = perp / np.where(sin_angle > 0, sin_angle, 1)[:, None]
        shading = np.cos(angle)[:, None] * nb + np.sin(angle)[:, None] * direction
        shading = np.where((sin_angle > 0)[:, None], shading, nb)
        shading /= np.linalg.norm(shading, axis=1, keepdims=True)

        scale_weight = ratio(alpha * s["w_membership"], w_membership, 0.0)
        outputs = {
            "relief_membership": membership,
            "relief_normal": shading,
            "relief_curvature": alpha_bar * ratio(radiance, w_feature, 0.0),
            "relief_mean_curvature": ratio(total(s["kappa0"]), w_free, 0.0),
            "relief_feature_curvature": ratio(total(s["kappa_feature"]), w_feature, 0.0),
            "relief_visibility": np.clip(1 + alpha_bar * (visibility - 1), 0, 1),
            "relief_height_fit": ratio(total(s["height"]), w_free, 0.0),
            "relief_inflection_distance": ratio(total(s["inflection"]), w_inflection, 0.0),
            "relief_alpha": alpha_bar,
            "relief_scale_weight": scale_weight,
        }
        return {name: np.ascontiguousarray(value, dtype=np.float32) for name, value in outputs.items()}


# --------------------------------------------------------------------------- OpenCL


def _padded(n, multiple=64):
    # a global size with many divisors lets the runtime pick a good work-group size
    return -(-n // multiple) * multiple


class _OpenCLPrepared:
    """The prepared slots resident on the device, and a reusable output buffer.

    The kernel's arguments and the output buffer are shared by every call: a lock
    makes each call's launch and copy back one step, so that threads cannot mix results.
    """

    LANES = 8  # points per work item of relief_combine (RELIEF_LANES in the kernels)

    def __init__(self, data: _Analysis):
        import pyopencl as cl

        from pvrelief.analysis import opencl

        self.n = n = data.fits.shape[0]
        self.S = S = len(data.scales)
        D = data.n_directions
        self.n_pad = _padded(n, self.LANES)
        options = (f"-DRELIEF_D={D}", f"-DRELIEF_S={S}")
        self.program = opencl.build_program("combine.cl", options)
        self.queue = opencl.get_queue()
        n_slots = S * (16 + 2 * D) + 3
        self.prep = opencl.empty_device(4 * n_slots * self.n_pad)
        self.out = opencl.empty_device(4 * (7 * self.n_pad + (6 + S) * n))
        fits = opencl.to_device(np.ascontiguousarray(data.fits, dtype=np.float32))
        frame = opencl.to_device(np.ascontiguousarray(data.frame, dtype=np.float32))
        base = opencl.to_device(np.ascontiguousarray(data.base_normal, dtype=np.float32))
        half = opencl.to_device(data.half_support.astype(np.float32))
        prepare = cl.Kernel(self.program, "relief_prepare")
        prepare(self.queue, (_padded(self.n_pad),), None, fits, frame, base, half, self.prep, np.int32(n)).wait()
        for buffer in (fits, frame, base, half):
            buffer.release()
        self._kernel = cl.Kernel(self.program, "relief_combine")
        self._lock = threading.Lock()

    def combine(self, params: _Parameters) -> dict:
        import pyopencl as cl

        n, S, n_pad = self.n, self.S, self.n_pad
        host = np.empty(7 * n_pad + (6 + S) * n, dtype=np.float32)
        weights = cl.Buffer(self.queue.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                            hostbuf=params.scale_weights.astype(np.float32))
        low, high = params.feature_filter if params.feature_filter is not None else (0.0, 0.0)
        with self._lock:
            self._kernel.set_args(self.prep, self.out, np.int32(n), weights, np.float32(params.gamma),
                                  np.float32(params.beta), np.float32(low), np.float32(high),
                                  np.int32(params.feature_filter is not None))
            cl.enqueue_nd_range_kernel(self.queue, self._kernel, (_padded(n_pad // self.LANES, 16),), None)
            cl.enqueue_copy(self.queue, host, self.out, is_blocking=True)
        weights.release()
        scalars = host[: 7 * n_pad].reshape(7, n_pad)[:, :n]
        rest = np.split(host[7 * n_pad :], [3 * n, 6 * n])
        outputs = dict(zip(OUTPUT_ARRAYS[2:9], scalars))
        outputs["relief_membership"] = rest[0].reshape(n, 3)
        outputs["relief_normal"] = rest[1].reshape(n, 3)
        outputs["relief_scale_weight"] = rest[2].reshape(n, S)
        return {name: outputs[name] for name in OUTPUT_ARRAYS}


_cache: OrderedDict = OrderedDict()
# Guards _cache; held while preparing, so that threads asking for the same analysis prepare it once.
# Re-entrant: a VTK DeleteEvent (below) may fire in the thread that holds it.
_cache_lock = threading.RLock()


def _forget(key):
    with _cache_lock:
        _cache.pop(key, None)


def _prepared(data: _Analysis, backend: str):
    with _cache_lock:
        return _prepared_locked(data, backend)


def _prepared_locked(data: _Analysis, backend: str):
    key = (backend, data.key)
    entry = _cache.get(key)
    if entry is not None:
        _cache.move_to_end(key)
        return entry
    for name, values in (("relief_frame", data.frame), ("relief_base_normal", data.base_normal)):
        norms = np.linalg.norm(np.asarray(values, dtype=np.float64), axis=1)
        if not np.all(np.isfinite(norms)) or np.any(norms < 1e-6):
            raise ValueError(f"point array {name!r} must hold finite, non-zero vectors")
    prepared = _OpenCLPrepared(data) if backend == "opencl" else _NumpyPrepared(data)
    _cache[key] = prepared
    # The key holds buffer addresses: forget the entry when one of its arrays is deleted,
    # before the memory can be reused (and so that the cache never keeps an analysis alive).
    for owner in data.owners:
        owner.AddObserver("DeleteEvent", lambda *_, key=key: _forget(key))
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return prepared


def clear_cache():
    """Drop every prepared analysis (device buffers included)."""
    with _cache_lock:
        _cache.clear()


def combine(analysis, *, scale_weights=None, feature_filter=None, gamma=1.0, beta=1.0, backend="auto"):
    """Combine the relief fits into features, curvatures, visibility and normals.

    The features of every fitted cubic (curvature extrema, inflection,
    memberships, horizon-based visibility, local normal; relief-math.md
    section 4) are averaged over directions with weights that trust low normal
    deviation and nearby features (eq. 5), then over scales with the user's
    weights ``alpha_j`` (eqs. 6-7), optionally filtered (eq. 8).

    The first call on an analysis prepares (and caches) everything that does not
    depend on the parameters; later calls with other parameters only run the
    cheap combination, fast enough for a slider.

    Parameters
    ----------
    analysis : pyvista.DataSet
        The result of :func:`pvrelief.analyze`: the point arrays
        ``relief_fits``, ``relief_frame``, ``relief_base_normal`` and the field
        arrays ``relief_scales``, ``relief_directions``, ``relief_spacing``.
        Changing ``relief_fits`` in place (rather than assigning a new array)
        is not detected by the cache: call ``Modified()`` on the VTK array or
        ``clear_cache()`` of the module ``pvrelief.combine``.
    scale_weights : sequence of float, optional
        The user's ``alpha_j``, one per scale (in increasing order), each in
        ``[0, 1e6]``; default all 1. A zero weight removes that scale; weights
        above 1 exaggerate the shading quantities (``relief_alpha > 1``).
    feature_filter : tuple of float, optional
        ``(low, high)``, ``low <= high``: multiply each ``alpha_j`` by a cubic
        smoothstep, from 0 at ``low`` to 1 at ``high``, of
        ``std_i(eta_ij) |F_j(kappa(t_o))|`` (eq. 8; an inverse length, in the
        dataset's units). Default: no filter.
    gamma : float, default: 1.0
        Exponent ``>= 0`` of the radiance-scaling attenuation (eq. 12).
    beta : float, default: 1.0
        Normal enhancement ``>= 0``: ``N_alpha = slerp(n_B, N, beta alpha_bar)``;
        0 gives the base normal, 1 the fitted normal, more exaggerates.
    backend : {"auto", "opencl", "numpy"}, default: "auto"
        ``"auto"`` uses OpenCL when a device is available. Both give the same
        numbers to float32 precision.

    Returns
    -------
    pyvista.DataSet
        A shallow copy of ``analysis`` (its arrays are shared, never written)
        with the float32 point arrays ``relief_membership`` ``(n, 3)``
        (convexity, inflection, concavity; they sum to 1), ``relief_curvature``
        (``C_alpha``), ``relief_mean_curvature``, ``relief_feature_curvature``,
        ``relief_visibility`` (``V_alpha`` in ``[0, 1]``), ``relief_normal``
        ``(n, 3)`` (``N_alpha``), ``relief_height_fit``,
        ``relief_inflection_distance``, ``relief_alpha`` and
        ``relief_scale_weight`` ``(n, S)``, and the field arrays
        ``relief_scale_weights``, ``relief_gamma``, ``relief_beta`` and, when
        the filter is on, ``relief_feature_filter``.

    Notes
    -----
    The convexity and concavity of a cubic are its curvature extrema (paper
    eqs. 13-14). They sit about ``0.39 / sqrt(|u3|)`` from the inflection when
    the slopes are small, so on gentle relief (height variations across a
    support much smaller than the support) they fall outside the support: the
    feature weights vanish and ``relief_feature_curvature`` and
    ``relief_curvature`` keep their fall-back 0 except near crests and troughs,
    where the fits are nearly parabolas. Exaggerating the heights before
    :func:`pvrelief.analyze` (slopes of order 1) brings the features back.
    ``V_alpha`` is clamped to ``[0, 1]`` and the slerp turns ``n_B`` by at most
    a quarter turn, so that weights above 1 cannot produce invalid shading.

    Examples
    --------
    Fabricated fits of a crest (``h = -t^2 / 2`` in every direction):

    >>> import numpy as np
    >>> import pyvista as pv
    >>> import pvrelief
    >>> mesh = pv.PolyData(np.zeros((1, 3)))
    >>> mesh.point_data["relief_fits"] = np.tile([0, 0, -0.5, 0, 0], 8 * 2).astype(np.float32)[None]
    >>> mesh.point_data["relief_frame"] = np.array([[1.0, 0, 0]], np.float32)
    >>> mesh.point_data["relief_base_normal"] = np.array([[0, 0, 1.0]], np.float32)
    >>> mesh.field_data["relief_scales"] = np.array([5, 9], np.int32)
    >>> mesh.field_data["relief_directions"] = np.array([8], np.int32)
    >>> mesh.field_data["relief_spacing"] = np.array([0.1])
    >>> out = pvrelief.combine(mesh, backend="numpy")
    >>> out["relief_membership"].round(3).tolist(), out["relief_mean_curvature"].round(3).tolist()
    ([[1.0, 0.0, 0.0]], [-1.0])
    """
    from pvrelief.analysis.opencl import resolve_backend

    _validate.check_choice(backend, "backend", _validate.BACKENDS)
    data = _read_analysis(analysis)
    params = _check_parameters(len(data.scales), scale_weights, feature_filter, gamma, beta)
    backend = resolve_backend(backend)
    outputs = _prepared(data, backend).combine(params)

    result = analysis.copy(deep=False)
    for name, values in outputs.items():
        result.point_data[name] = values
    result.field_data["relief_scale_weights"] = params.scale_weights
    result.field_data["relief_gamma"] = np.array([params.gamma])
    result.field_data["relief_beta"] = np.array([params.beta])
    if params.feature_filter is not None:
        result.field_data["relief_feature_filter"] = np.array(params.feature_filter)
    elif "relief_feature_filter" in result.field_data:
        result.field_data.remove("relief_feature_filter")
    return result
