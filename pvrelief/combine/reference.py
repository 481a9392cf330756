"""The NumPy reference of the combination, in float64: the same sums and formulas as ``kernels/combine.cl``.

:class:`NumpyPrepared` holds the parameter-independent sums over directions
of every scale (the preparation); :meth:`NumpyPrepared.combine` applies the
user's parameters. Its output dictionary has one entry per array of
:data:`pvrelief.arrays.COMBINED`.
"""

from __future__ import annotations

import random

import numpy as np

from pvrelief.combine.inputs import Analysis
from pvrelief.features import INVALID, cubic_features, local_normal, slice_directions
from pvrelief.params import (
    CONFIDENCE_WEIGHT,
    FEATURE_FILTER_QUANTILES,
    FEATURE_FILTER_SAMPLE,
    FILTER_TONE_FLOOR,
    GRID_FILTER_SAMPLE,
    MIN_FEATURE_MEASURE,
    CombineParameters,
)

_FLOAT32_MAX = float(np.finfo(np.float32).max)
_CHUNK = 8192  # points per preparation chunk (bounds its temporaries)


def _smoothstep(low, high, x):
    if high <= low:
        return (x >= high).astype(np.float64)
    s = np.clip((x - low) / (high - low), 0.0, 1.0)
    return s * s * (3 - 2 * s)


def filter_sample(n: int, row_length: int | None = None) -> np.ndarray:
    """The points whose filter quantities give the thresholds of ``feature_filter="auto"``, sorted.

    All ``n`` of them up to :data:`pvrelief.params.FEATURE_FILTER_SAMPLE`, else about that many: on a mesh,
    drawn at random, one in each of as many equal runs of point numbers (a stratified sample); on a height
    field (``row_length``: its columns), the cells of the whole rows of :func:`filter_strips`, so that a
    raster fitted a band at a time fits those rows alone for its thresholds. The same ones for every analysis
    of as many points (and columns).

    Examples
    --------
    >>> from pvrelief.combine.reference import filter_sample
    >>> len(filter_sample(1000)), len(filter_sample(10**6)), bool((filter_sample(10**6) == filter_sample(10**6)).all())
    (1000, 262144, True)
    >>> len(filter_sample(10**6, row_length=1000))  # 32 strips of 2 rows
    64000
    """
    if samples_every_point(n):
        return np.arange(n)
    if row_length is not None:
        rows = np.concatenate([np.arange(first, stop) for first, stop in filter_strips(n // row_length, row_length)])
        return (rows[:, None] * row_length + np.arange(row_length)).ravel()
    edges = np.arange(FEATURE_FILTER_SAMPLE + 1, dtype=np.int64) * n // FEATURE_FILTER_SAMPLE
    offsets = np.random.default_rng(_SAMPLE_SEED).random(FEATURE_FILTER_SAMPLE) * np.diff(edges)
    return edges[:-1] + offsets.astype(np.int64)


def samples_every_point(n: int) -> bool:
    """Whether :func:`filter_sample` of ``n`` points is all of them."""
    return n <= FEATURE_FILTER_SAMPLE


#: A height field's filter sample is made of this many strips of rows (fewer if its rows are long).
FILTER_STRIPS = 32


def filter_strips(n_rows: int, row_length: int) -> list[tuple[int, int]]:
    """The strips ``(first, stop)`` of whole rows of a height field's :func:`filter_sample` (more cells than
    :data:`pvrelief.params.FEATURE_FILTER_SAMPLE`): equal strips, one at a random place in each of as many
    equal runs of rows, about :data:`pvrelief.params.GRID_FILTER_SAMPLE` cells in all (at least a row)."""
    wanted = min(max(1, GRID_FILTER_SAMPLE // row_length), n_rows)
    height = max(1, wanted // FILTER_STRIPS)
    count = wanted // height
    edges = [k * n_rows // count for k in range(count + 1)]  # every run holds a strip: n_rows >= wanted
    # a few dozen draws: Python's generator, which the program has loaded (numpy.random costs a DEM's job 17 ms)
    draw = random.Random(_SAMPLE_SEED).random
    firsts = [start + int(draw() * (stop - start - height + 1)) for start, stop in zip(edges[:-1], edges[1:])]
    return [(first, first + height) for first in firsts]


_SAMPLE_SEED = 20120704  # any fixed seed: the sample must be the same in every process


def auto_feature_filter(measure, feature_weight, n_directions) -> tuple[float, float]:
    """The thresholds of ``feature_filter="auto"`` (docs/math.md 6.4).

    ``measure`` and ``feature_weight`` are ``(n, S)``: the filter's quantity and
    the total feature weight ``W_j`` of the points of :func:`filter_sample`
    and each scale. The thresholds
    are the :data:`pvrelief.params.FEATURE_FILTER_QUANTILES` of the quantity
    over the pairs whose feature confidence ``W_j / (D c_0)`` is at least 1/2
    (the points that hold a feature at that scale), each at least
    :data:`pvrelief.params.MIN_FEATURE_MEASURE` (which they both are when
    there are none): the bends of rounding noise on a flat surface are no
    features, however they rank among themselves.
    """
    held = np.asarray(feature_weight, np.float64) >= 0.5 * n_directions * CONFIDENCE_WEIGHT
    values = np.asarray(measure, np.float64)[held]
    values = values[np.isfinite(values)]
    if not values.size:
        return (MIN_FEATURE_MEASURE, MIN_FEATURE_MEASURE)
    low, high = np.maximum(np.quantile(values, FEATURE_FILTER_QUANTILES), MIN_FEATURE_MEASURE)
    return (float(low), float(high))


class NumpyPrepared:
    """The parameter-independent sums over directions, as float64 arrays."""

    def __init__(self, data: Analysis):
        n, D, S = data.fits.shape[0], data.n_directions, len(data.scales)
        names = ("w_free", "w_membership", "w_feature", "w_inflection", "kappa0", "kappa_feature", "height",
                 "inflection", "visibility", "filter")
        self.sums = {name: np.empty((n, S)) for name in names}
        self.membership = np.empty((n, S, 3))
        self.normal = np.empty((n, S, 3))
        self.radiance_weight = np.empty((n, S, D))
        self.log_attenuation = np.empty((n, S, D))
        self.n_directions = D
        self.row_length = data.row_length
        base = np.asarray(data.base_normal, dtype=np.float64)
        self.base_normal = base / np.linalg.norm(base, axis=1, keepdims=True)
        for start in range(0, n, _CHUNK):
            self._prepare(data, slice(start, min(start + _CHUNK, n)))

    def _prepare(self, data, rows):
        D, S = data.n_directions, len(data.scales)
        u = np.asarray(data.fits[rows], dtype=np.float64).reshape(-1, D, S, 5)
        f = cubic_features(u, data.half_support, vertical_scale=data.vertical_scale)
        valid = f.kind != INVALID
        nb = self.base_normal[rows]
        t_dir = slice_directions(data.frame[rows], nb, D)
        normals = local_normal(f.slope, t_dir[:, :, None, :], nb[:, None, None, :])
        wf, wm, wo, wi = f.w_free, f.w_membership, f.w_feature, f.w_inflection
        s = self.sums
        s["w_free"][rows] = wf.sum(1)
        s["w_membership"][rows] = wm.sum(1)
        s["w_feature"][rows] = wo.sum(1)
        s["w_inflection"][rows] = wi.sum(1)
        s["kappa0"][rows] = (wf * f.kappa0).sum(1)
        s["kappa_feature"][rows] = (wo * f.kappa_feature).sum(1)
        s["height"][rows] = (wf * f.height).sum(1)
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
        feature = s["kappa_feature"][rows] / np.maximum(w_feature, D * CONFIDENCE_WEIGHT)  # faded (docs/math.md 6.3)
        # dimensionless: the curvature times the half support (the normalised bend of the feature)
        # (of the analysed relief: the curvatures are / s)
        s["filter"][rows] = np.sqrt(var) * np.abs(feature) * data.half_support * data.vertical_scale
        self.radiance_weight[rows] = np.moveaxis(wo * f.kappa0, 1, 2)
        # (1 - spread^2)^gamma = 2^(gamma log2(1 - spread^2)), with 0^gamma = 0 and 0^0 = 1 (as the kernel)
        q = 1 - f.spread**2
        log_q = np.where(q > 0, np.log2(np.where(q > 0, q, 1)), -_FLOAT32_MAX)
        self.log_attenuation[rows] = np.moveaxis(log_q, 1, 2)

    def auto_feature_filter(self, data=None) -> tuple[float, float]:
        """The thresholds of ``feature_filter="auto"`` for this analysis."""
        rows = filter_sample(len(self.base_normal), self.row_length)
        return auto_feature_filter(self.sums["filter"][rows], self.sums["w_feature"][rows], self.n_directions)

    def combine(self, params: CombineParameters, data=None) -> dict:
        s = self.sums
        S = s["w_free"].shape[1]
        alpha = np.broadcast_to(np.asarray(params.scale_weights), s["w_free"].shape)
        # the filter fades what the picture draws, not the combination (docs/math.md 6.4)
        kept = alpha if params.feature_filter is None else alpha * _smoothstep(*params.feature_filter, s["filter"])
        alpha_sum = alpha.sum(1)
        # per direction and per unit of alpha, so that the confidence is that of a mean fit
        per_fit = self.n_directions * np.where(alpha_sum > 0, alpha_sum, 1.0) * CONFIDENCE_WEIGHT

        def total(values):
            return np.einsum("ns,ns...->n...", alpha, values)

        def ratio(numerator, weight):
            shape = (-1,) + (1,) * (numerator.ndim - 1)
            return numerator / np.where(weight > 0, weight, 1).reshape(shape)

        def confidence(weight):
            return np.where(alpha_sum > 0, np.minimum(weight / per_fit, 1.0), 0.0)

        w_free, w_membership = total(s["w_free"]), total(s["w_membership"])
        w_feature, w_inflection = total(s["w_feature"]), total(s["w_inflection"])
        c_free, c_membership = confidence(w_free), confidence(w_membership)
        c_feature, c_inflection = confidence(w_feature), confidence(w_inflection)
        alpha_bar = alpha_sum / S
        kept_bar = kept.sum(1) / S
        tone_bar = FILTER_TONE_FLOOR * alpha_bar + (1 - FILTER_TONE_FLOOR) * kept_bar
        radiance = total((self.radiance_weight * np.exp2(params.gamma * self.log_attenuation)).sum(2))
        inflection = np.array([0.0, 1.0, 0.0])
        membership = inflection + c_membership[:, None] * (ratio(total(self.membership), w_membership) - inflection)
        visibility = ratio(total(s["visibility"]), w_free)
        turn = params.beta * tone_bar * c_free

        nb = self.base_normal
        normal_sum = total(self.normal)
        length = np.linalg.norm(normal_sum, axis=1, keepdims=True)
        fitted = np.where(length > 0, normal_sum / np.where(length > 0, length, 1), nb)
        # slerp as a rotation of n_B towards N, capped at a quarter turn (as the kernel)
        cos_angle = np.maximum((nb * fitted).sum(1), 0.0)
        perp = fitted - cos_angle[:, None] * nb
        sin_angle = np.linalg.norm(perp, axis=1)
        angle = np.minimum(np.arctan2(sin_angle, cos_angle) * turn, np.pi / 2)
        direction = perp / np.where(sin_angle > 0, sin_angle, 1)[:, None]
        shading = np.cos(angle)[:, None] * nb + np.sin(angle)[:, None] * direction
        shading = np.where((sin_angle > 0)[:, None], shading, nb)
        shading /= np.linalg.norm(shading, axis=1, keepdims=True)

        scale_weight = c_membership[:, None] * ratio(alpha * s["w_membership"], w_membership)
        outputs = {
            "relief_membership": membership,
            "relief_normal": shading,
            "relief_curvature": tone_bar * c_feature * ratio(radiance, w_feature),
            "relief_mean_curvature": c_free * ratio(total(s["kappa0"]), w_free),
            "relief_feature_curvature": c_feature * ratio(total(s["kappa_feature"]), w_feature),
            "relief_visibility": np.clip(1 + tone_bar * c_free * (visibility - 1), 0, 1),
            "relief_height_fit": c_free * ratio(total(s["height"]), w_free),
            "relief_inflection_distance": c_inflection * ratio(total(s["inflection"]), w_inflection),
            "relief_alpha": kept_bar * c_free,
            "relief_scale_weight": scale_weight,
        }
        return {name: np.ascontiguousarray(value, dtype=np.float32) for name, value in outputs.items()}
