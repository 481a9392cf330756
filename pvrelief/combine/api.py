"""The public ``combine`` filter and its cache of prepared analyses.

The work is split in two (docs/math.md sections 4-6):

1. *prepare*, once per analysis: the features of every cubic and their weighted
   sums over the directions of each scale, which do not depend on any user
   parameter. The result stays resident (on the OpenCL device, or as NumPy
   arrays) in a small cache keyed on the analysis's arrays;
2. *combine*, per call: the feature filter, the sum over scales with the user's
   weights, the radiance-scaling exponent and the normal slerp. On OpenCL this is
   one kernel launch and one copy back, cheap enough for a slider.
"""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict

import numpy as np

from pvrelief import arrays, params
from pvrelief._opencl import resolve_backend
from pvrelief.combine.inputs import Analysis, read_analysis
from pvrelief.combine.opencl import OpenCLPrepared
from pvrelief.combine.reference import NumpyPrepared

#: Point arrays that :func:`combine` adds (:data:`pvrelief.arrays.COMBINED`).
OUTPUT_ARRAYS = tuple(array.name for array in arrays.COMBINED)
_CACHE_SIZE = 3  # prepared analyses kept (each holds its prepared arrays or device buffers)

_cache: OrderedDict = OrderedDict()
# Guards _cache; held while preparing, so that threads asking for the same analysis prepare it once.
# Re-entrant: a VTK DeleteEvent (below) may fire in the thread that holds it.
_cache_lock = threading.RLock()


def _forget(key):
    with _cache_lock:
        _cache.pop(key, None)


def _prepared(data: Analysis, backend: str):
    with _cache_lock:
        return _prepared_locked(data, backend)


def _prepared_locked(data: Analysis, backend: str):
    key = (backend, data.key)
    entry = _cache.get(key)
    if entry is not None:
        _cache.move_to_end(key)
        return entry
    for name, values in (("relief_frame", data.frame), ("relief_base_normal", data.base_normal)):
        # in the arrays' own precision (float32: what the kernels compute with), without a float64 copy
        squared = np.einsum("ij,ij->i", values, values)
        if not np.all(np.isfinite(squared)) or np.any(squared < 1e-12):
            raise ValueError(f"point array {name!r} must hold finite, non-zero vectors")
    prepared = prepare(data, backend)
    _cache[key] = prepared
    # The key holds buffer addresses: forget the entry when one of its arrays is deleted,
    # before the memory can be reused (and so that the cache never keeps an analysis alive).
    for owner in data.owners:
        owner.AddObserver("DeleteEvent", lambda *_, key=key: _forget(key))
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return prepared


def prepare(data: Analysis, backend: str):
    """The parameter-independent preparation of an analysis, not cached: ``prepare(data, ...).combine(checked, data)``.

    ``backend`` is ``"opencl"`` or ``"numpy"`` (resolved); ``checked`` is a
    :class:`pvrelief.params.CombineParameters` for its scales. For callers that combine once and
    check the parameters once for many analyses (the tiles of :mod:`pvrelief.tiled`).
    """
    return OpenCLPrepared(data) if backend == "opencl" else NumpyPrepared(data)


def clear_cache():
    """Drop every prepared analysis (device buffers included)."""
    with _cache_lock:
        _cache.clear()


def combine(analysis, *, scale_weights=params.SCALE_WEIGHTS, feature_filter=params.FEATURE_FILTER, gamma=params.GAMMA,
            beta=params.BETA, backend=params.BACKEND):
    """Combine the relief fits into features, curvatures, visibility and normals.

    The features of every fitted cubic (curvature extrema, inflection,
    memberships, horizon-based visibility, local normal; docs/math.md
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
        ``[0, 1e6]`` (``pvrelief.params.MAX_SCALE_WEIGHT``); default all 1. A zero weight removes that scale; weights
        above 1 exaggerate the shading quantities (``relief_alpha > 1``).
    feature_filter : "auto" or tuple of float, optional
        ``(low, high)``, ``0 <= low <= high``: a cubic smoothstep ``psi_j``, from 0 at
        ``low`` to 1 at ``high``, of the dimensionless
        ``std_i(eta_ij) |F_j(m_o kappa(t_o))| H_j`` (eq. 8 times the half support:
        the anisotropy times the normalised bend of the nearest feature), which
        fades what the picture draws, not the combination (docs/math.md 6.4):
        ``relief_alpha`` (the colours) is the mean of ``alpha_j psi_j``, and the
        tone's arrays (visibility, ``relief_curvature``, the normal's turn) keep
        :data:`pvrelief.params.FILTER_TONE_FLOOR` of their strength where
        ``psi`` is 0. ``"auto"`` (the default): the 40th and 80th percentiles of
        that quantity over the points and scales that hold a feature (the
        thresholds used are recorded in ``relief_feature_filter``). ``None``: no
        filter (the paper's combination).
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
    eqs. 13-14). On gentle relief they leave the support unless the heights are
    rescaled: :func:`pvrelief.analyze` does that (``vertical_scale="auto"``,
    docs/math.md 6.1). Every output is a continuous function of the fits: it
    fades towards its fall-back with the total weight behind it (docs/math.md
    6.2-6.3), so borders, holes and flat ground go smoothly to the base.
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
    params.check_backend(backend)
    checked = params.CombineParameters(scale_weights=scale_weights, feature_filter=feature_filter, gamma=gamma,
                                       beta=beta)
    return combine_with(analysis, checked, backend=backend)


def combine_with(analysis, checked: params.CombineParameters, *, backend=params.BACKEND):
    """:func:`combine` with its parameters as one checked object (cached as ``combine`` is)."""
    data = read_analysis(analysis)
    checked = checked.for_scales(len(data.scales))
    return combined(analysis, _prepared(data, resolve_backend(backend)), checked, data)


def combined(analysis, prepared, checked, data):
    """What :func:`combine` returns: a shallow copy of ``analysis`` with the arrays of ``prepared.combine(checked)``.

    ``prepared`` comes from :func:`prepare` (or the cache) for ``analysis``, whose arrays ``data``
    (:func:`~pvrelief.combine.inputs.read_analysis`) it reads until it has prepared them,
    ``checked`` a :class:`pvrelief.params.CombineParameters` for its scales
    (:meth:`~pvrelief.params.CombineParameters.for_scales`); ``"auto"``
    feature filters are resolved here.
    """
    if checked.feature_filter == "auto":
        checked = dataclasses.replace(checked, feature_filter=prepared.auto_feature_filter(data))
    outputs = prepared.combine(checked, data)
    result = analysis.copy(deep=False)
    record_combination(result, outputs, checked)
    return result


def record_combination(result, outputs: dict, checked: params.CombineParameters) -> None:
    """Put a combination's point arrays ``outputs`` and its parameters ``checked`` (thresholds resolved)
    into the dataset ``result``, as :func:`combine` returns them."""
    for name, values in outputs.items():
        result.point_data[name] = values
    result.field_data["relief_scale_weights"] = np.asarray(checked.scale_weights)
    result.field_data["relief_gamma"] = np.array([checked.gamma])
    result.field_data["relief_beta"] = np.array([checked.beta])
    if checked.feature_filter is not None:
        result.field_data["relief_feature_filter"] = np.array(checked.feature_filter)
    elif "relief_feature_filter" in result.field_data:
        result.field_data.remove("relief_feature_filter")
