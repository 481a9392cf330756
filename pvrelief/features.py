"""Features of one fitted cubic, in NumPy: the reference for ``kernels/relief_features.h``.

Every function is vectorised over arrays of cubics. A cubic is given by its
coefficients ``(u0, u1, u2, u3)`` of ``h(t) = u0 + u1 t + u2 t^2 + u3 t^3``
(``t`` the arc length along the slice, in world units), optionally followed by
the normal deviation ``eta``, as the last axis of an array, and by the half
support ``s_j / 2`` of its scale. The formulas are those of section 4 of
``relief-math.md``.

The features are computed in the normalised variables ``x = t / H`` and
``y = h / H`` (``H`` the half support), where the fit is well conditioned and
where every feature location lies in ``[-1, 1]`` when it is inside the support:
the cubic becomes ``y = b0 + b1 x + b2 x^2 + b3 x^3`` with ``b_p = u_p H^(p-1)``.
Slopes (and so normals and visibility) are the same in both variables, curvature
scales as ``kappa_t = kappa_x / H``.

Degenerate cubics (decided on the ``b_p``):

- invalid: a coefficient or ``eta`` is not finite, or a normalised coefficient
  exceeds :data:`MAX_COEFFICIENT` (float32 could not represent its features);
  every weight is 0;
- line: ``|b2|`` and ``|b3|`` are below ``LINE_TOLERANCE * (1 + |b0| + |b1|)``
  (round-off of a float32 fit of a flat or tilted slice); no feature, all
  distances 1, so every feature weight is 0;
- parabola: ``|b3| <= PARABOLA_RATIO * |b2|`` (the inflection is more than
  ``1 / (3 PARABOLA_RATIO)`` half supports away); one feature at the vertex,
  no inflection, all membership on the vertex's type, and the spread ratio
  ``|t_o| / Delta`` is 0 (its limit as ``u3 -> 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: ``|b3| <= PARABOLA_RATIO * |b2|`` makes a cubic a parabola.
PARABOLA_RATIO = 1e-3
#: ``|b2|, |b3| <= LINE_TOLERANCE * (1 + |b0| + |b1|)`` makes a cubic a line.
LINE_TOLERANCE = 1e-6
#: A fit whose normalised coefficients exceed this is invalid.
MAX_COEFFICIENT = 1e18

#: Kinds of cubic, as stored in :attr:`CubicFeatures.kind`.
INVALID, LINE, PARABOLA, CUBIC = 0, 1, 2, 3


def curvature(coeffs, t):
    """Return the curvature ``kappa(t) = h''(t) / (1 + h'(t)^2)^(3/2)`` of cubics.

    ``kappa < 0`` is a convexity (ridge, bump), ``kappa > 0`` a concavity.

    Parameters
    ----------
    coeffs : array_like, shape (..., 4) or (..., 5)
        ``u0, u1, u2, u3`` (a fifth column, ``eta``, is ignored).
    t : array_like
        Arc lengths, broadcast against ``coeffs[..., 0]``.

    Returns
    -------
    numpy.ndarray
        The curvature, in the inverse unit of ``t``.

    Examples
    --------
    >>> from pvrelief.features import curvature
    >>> float(curvature([0.0, 0.0, 0.5, 0.0], 0.0))  # h = t^2 / 2: radius 1
    1.0
    """
    u = np.asarray(coeffs, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    u1, u2, u3 = u[..., 1], u[..., 2], u[..., 3]
    slope = u1 + 2 * u2 * t + 3 * u3 * t * t
    second = 2 * u2 + 6 * u3 * t
    return second / (1 + slope * slope) ** 1.5


def curvature_extrema(coeffs):
    """Return the closed-form convexity and concavity centres ``(t_convex, t_concave)``.

    They are the two real roots of ``kappa'(t)``, symmetric about the inflection
    ``t_inf = -u2 / (3 u3)``: ``t_inf -+ sqrt(X)`` with ``a = u1 - u2^2 / (3 u3)``
    and ``X = (sqrt(9 a^2 + 5) - 2 a sign(u3)) / (15 |u3|)`` (paper eqs. 13-14).
    The one where ``h'' < 0`` is the convexity.

    Parameters
    ----------
    coeffs : array_like, shape (..., 4) or (..., 5)
        Cubics with ``u3 != 0`` (NaN is returned where ``u3 == 0``).

    Returns
    -------
    tuple of numpy.ndarray
        ``(t_convex, t_concave)``.

    Examples
    --------
    >>> from pvrelief.features import curvature_extrema
    >>> t_cvx, t_ccv = curvature_extrema([0.0, 0.0, 0.0, 1.0])  # h = t^3
    >>> bool(t_cvx < 0 < t_ccv)
    True
    """
    u = np.asarray(coeffs, dtype=np.float64)
    u1, u2, u3 = u[..., 1], u[..., 2], u[..., 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_inf = -u2 / (3 * u3)
        a = u1 + u2 * t_inf
        root = np.sqrt((np.hypot(3 * a, np.sqrt(5.0)) - 2 * a * np.sign(u3)) / (15 * np.abs(u3)))
    # h'' = 6 u3 (t - t_inf): on the + side it has the sign of u3.
    t_concave = np.where(u3 > 0, t_inf + root, t_inf - root)
    t_convex = np.where(u3 > 0, t_inf - root, t_inf + root)
    return t_convex, t_concave


@dataclass
class CubicFeatures:
    """Features of cubics at ``t = 0`` (arrays of the cubics' shape).

    Positions are in world units (NaN where the feature does not exist);
    everything else is finite for every input.
    """

    kind: np.ndarray  #: INVALID, LINE, PARABOLA or CUBIC
    t_convex: np.ndarray
    t_concave: np.ndarray
    t_inflection: np.ndarray
    t_feature: np.ndarray  #: ``t_o``, the closer of convexity and concavity
    d_convex: np.ndarray  #: normalised distances ``clamp(2 |t| / s_j)``, 1 if undefined
    d_concave: np.ndarray
    d_inflection: np.ndarray
    d_feature: np.ndarray
    membership: np.ndarray  #: ``(..., 3)`` convexity, inflection, concavity at ``t = 0``
    spread: np.ndarray  #: ``clamp(|t_o| / Delta)``, the radiance-scaling attenuation argument
    kappa0: np.ndarray  #: ``kappa(0)``
    kappa_feature: np.ndarray  #: ``kappa(t_o)`` (0 without feature)
    visibility: np.ndarray  #: ``v`` of eq. 10, in ``[0, 1]``
    w_free: np.ndarray  #: ``1 - eta`` (0 if invalid): weight of height, mean curvature, normal, visibility
    w_membership: np.ndarray  #: ``(1 - eta)(1 - min(d_cvx, d_inf, d_ccv))``
    w_feature: np.ndarray  #: ``(1 - eta)(1 - d_o)``: weight of ``kappa(t_o)`` and of ``c``
    w_inflection: np.ndarray  #: ``(1 - eta)(1 - d_inf)``

    def radiance_curvature(self, gamma=1.0):
        """Return ``c = kappa(0) (1 - spread^2)^gamma`` (eq. 12)."""
        return self.kappa0 * radiance_attenuation(self.spread, gamma)


def radiance_attenuation(spread, gamma):
    """Return ``(1 - spread^2)^gamma``, with ``0^0 = 1``."""
    return np.power(np.clip(1 - np.asarray(spread, np.float64) ** 2, 0, 1), gamma)


def _horizon_slope(b1, b2, b3, side):
    """Max over ``x`` in ``(0, 1]`` (side +1) or ``[-1, 0)`` (side -1) of ``side * g(x)``.

    ``g(x) = b1 + b2 x + b3 x^2`` is the slope of the chord from the point to ``x``.
    """
    end = side * (b1 + side * b2 + b3)
    best = np.maximum(side * b1, end)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_y = -b2 / (2 * b3)
    inside = (b3 != 0) & (side * x_y > 0) & (side * x_y <= 1)
    x_y = np.where(inside, x_y, 0.0)
    return np.where(inside, np.maximum(best, side * (b1 + b2 * x_y + b3 * x_y * x_y)), best)


def cubic_features(coeffs, half_support) -> CubicFeatures:
    """Compute the features of fitted cubics at ``t = 0`` (section 4 of relief-math.md).

    Parameters
    ----------
    coeffs : array_like, shape (..., 5)
        ``u0, u1, u2, u3, eta`` per cubic; an invalid fit is NaN.
    half_support : array_like
        ``s_j / 2`` per cubic, broadcast against ``coeffs[..., 0]``.

    Returns
    -------
    CubicFeatures
        Feature locations, distances, memberships, curvatures, visibility and
        the four combination weights.

    Examples
    --------
    >>> import numpy as np
    >>> from pvrelief.features import cubic_features
    >>> f = cubic_features(np.array([[0.0, 0.0, -0.5, 0.0, 0.0]]), 2.0)  # a crest
    >>> f.membership.round(6).tolist(), f.kappa0.tolist()
    ([[1.0, 0.0, 0.0]], [-1.0])
    """
    u = np.asarray(coeffs, dtype=np.float64)
    if u.shape[-1] != 5:
        raise ValueError(f"coeffs must have 5 values (u0, u1, u2, u3, eta) on its last axis, got {u.shape}")
    H = np.broadcast_to(np.asarray(half_support, dtype=np.float64), u.shape[:-1])
    with np.errstate(all="ignore"):
        b = u[..., :4] * H[..., None] ** np.array([-1.0, 0.0, 1.0, 2.0])
        valid = (
            np.all(np.isfinite(u), axis=-1)
            & np.isfinite(H)
            & (H > 0)
            & np.all(np.abs(b) <= MAX_COEFFICIENT, axis=-1)
        )
    b = np.where(valid[..., None], b, 0.0)
    H = np.where(valid, H, 1.0)
    eta = np.where(valid, np.clip(np.nan_to_num(u[..., 4]), 0, 1), 1.0)
    b0, b1, b2, b3 = np.moveaxis(b, -1, 0)

    tolerance = LINE_TOLERANCE * (1 + np.abs(b0) + np.abs(b1))
    line = valid & (np.abs(b2) <= tolerance) & (np.abs(b3) <= tolerance)
    parabola = valid & ~line & (np.abs(b3) <= PARABOLA_RATIO * np.abs(b2))
    cubic = valid & ~line & ~parabola
    kind = np.select([cubic, parabola, line], [CUBIC, PARABOLA, LINE], INVALID).astype(np.int8)

    # Cubic: extrema symmetric about the inflection (x variables).
    b3c = np.where(cubic, b3, 1.0)
    x_inf = -b2 / (3 * b3c)
    a = b1 + b2 * x_inf
    spread_x = np.sqrt((np.hypot(3 * a, np.sqrt(5.0)) - 2 * a * np.sign(b3c)) / (15 * np.abs(b3c)))
    x_ccv = np.where(b3c > 0, x_inf + spread_x, x_inf - spread_x)
    x_cvx = np.where(b3c > 0, x_inf - spread_x, x_inf + spread_x)
    # Parabola: one feature at the vertex.
    b2p = np.where(parabola, b2, 1.0)
    x_vertex = -b1 / (2 * b2p)
    x_cvx = np.where(cubic, x_cvx, np.where(parabola & (b2 < 0), x_vertex, np.nan))
    x_ccv = np.where(cubic, x_ccv, np.where(parabola & (b2 > 0), x_vertex, np.nan))
    x_inf = np.where(cubic, x_inf, np.nan)

    def distance(x):
        return np.where(np.isnan(x), 1.0, np.minimum(np.abs(np.nan_to_num(x)), 1.0))

    d_cvx, d_ccv, d_inf = distance(x_cvx), distance(x_ccv), distance(x_inf)
    convex_first = np.nan_to_num(np.abs(x_cvx), nan=np.inf) <= np.nan_to_num(np.abs(x_ccv), nan=np.inf)
    x_o = np.where(convex_first, x_cvx, x_ccv)
    d_o = np.minimum(d_cvx, d_ccv)

    # Memberships at x = 0 (section 5.3); delta = |x_cvx - x_ccv| / 2 = spread_x.
    xi = np.where(cubic, x_inf, 0.0)
    side_cvx = -np.sign(b3c)  # sign(x_cvx - x_inf)
    m_cvx = np.clip(-xi * side_cvx / spread_x, 0, 1)
    m_ccv = np.clip(xi * side_cvx / spread_x, 0, 1)
    m_inf = np.clip(1 - np.abs(xi) / spread_x, 0, 1)
    m_cvx = np.where(cubic, m_cvx, np.where(parabola & (b2 < 0), 1.0, 0.0))
    m_ccv = np.where(cubic, m_ccv, np.where(parabola & (b2 > 0), 1.0, 0.0))
    m_inf = np.where(cubic, m_inf, np.where(parabola, 0.0, 1.0))
    membership = np.stack([m_cvx, m_inf, m_ccv], axis=-1)
    spread = np.where(cubic, np.minimum(np.abs(np.nan_to_num(x_o)) / spread_x, 1.0), np.where(parabola, 0.0, 1.0))

    # Curvatures (world units: kappa_t = kappa_x / H).
    kappa0 = np.where(valid, 2 * b2 / (1 + b1 * b1) ** 1.5 / H, 0.0)
    xo = np.nan_to_num(x_o)
    slope_o = b1 + 2 * b2 * xo + 3 * b3 * xo * xo
    with np.errstate(over="ignore"):
        kappa_o = (2 * b2 + 6 * b3 * xo) / (1 + slope_o * slope_o) ** 1.5 / H
    kappa_o = np.where(cubic | parabola, kappa_o, 0.0)

    # Accessibility (eq. 10): horizon slopes on both sides, normal (-b1, 1).
    g_plus = _horizon_slope(b1, b2, b3, 1.0)
    g_minus = _horizon_slope(b1, b2, b3, -1.0)
    norm_n = np.sqrt(1 + b1 * b1)
    cos_plus = np.maximum(0.0, (g_plus - b1) / (norm_n * np.sqrt(1 + g_plus * g_plus)))
    cos_minus = np.maximum(0.0, (g_minus + b1) / (norm_n * np.sqrt(1 + g_minus * g_minus)))
    visibility = np.where(valid, 1 - (cos_plus**2 + cos_minus**2) / 2, 1.0)

    w_free = np.where(valid, 1 - eta, 0.0)
    to_world = np.where(valid, H, np.nan)
    return CubicFeatures(
        kind=kind,
        t_convex=x_cvx * to_world,
        t_concave=x_ccv * to_world,
        t_inflection=x_inf * to_world,
        t_feature=x_o * to_world,
        d_convex=d_cvx,
        d_concave=d_ccv,
        d_inflection=d_inf,
        d_feature=d_o,
        membership=membership,
        spread=spread,
        kappa0=kappa0,
        kappa_feature=kappa_o,
        visibility=visibility,
        w_free=w_free,
        w_membership=w_free * (1 - np.minimum(np.minimum(d_cvx, d_inf), d_ccv)),
        w_feature=w_free * (1 - d_o),
        w_inflection=w_free * (1 - d_inf),
    )


def slice_directions(e1, n_base, n_directions):
    """Return the unit slice directions ``t_i``, shape ``(n, D, 3)``.

    ``t_i = cos(theta_i) e1 + sin(theta_i) e2`` with ``theta_i = i pi / D`` and
    ``e2 = n_B x e1``.
    """
    e1 = np.asarray(e1, dtype=np.float64)
    n_base = np.asarray(n_base, dtype=np.float64)
    e2 = np.cross(n_base, e1)
    theta = np.pi * np.arange(n_directions) / n_directions
    return np.cos(theta)[None, :, None] * e1[:, None, :] + np.sin(theta)[None, :, None] * e2[:, None, :]


def local_normal(u1, t_dir, n_base):
    """Return the world-space normal of a fit at ``t = 0`` (eq. 9): ``(n_B - u1 t_i) / |...|``.

    Parameters
    ----------
    u1 : array_like
        Slopes ``h'(0)``; NaN (invalid fits) gives ``n_B``.
    t_dir, n_base : array_like, shape (..., 3)
        Slice directions and base normals, broadcast against ``u1[..., None]``.
    """
    slope = np.nan_to_num(np.asarray(u1, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    vector = np.asarray(n_base, np.float64) - slope[..., None] * np.asarray(t_dir, np.float64)
    return vector / np.linalg.norm(vector, axis=-1, keepdims=True)
