"""Features of one fitted cubic, in NumPy: the reference for ``kernels/relief_features.h``.

Every function is vectorised over arrays of cubics. A cubic is given by its
coefficients ``(u0, u1, u2, u3)`` of ``h(t) = u0 + u1 t + u2 t^2 + u3 t^3``
(``t`` the arc length along the slice, in world units), optionally followed by
the normal deviation ``eta``, as the last axis of an array, and by the half
support ``s_j / 2`` of its scale. The formulas are those of ``docs/math.md``
(sections 4 and 6).

The features are computed in the normalised variables ``x = t / H`` and
``y = h / H`` (``H`` the half support), where the fit is well conditioned and
where every feature location lies in ``[-1, 1]`` when it is inside the support:
the cubic becomes ``y = b0 + b1 x + b2 x^2 + b3 x^3`` with ``b_p = u_p H^(p-1)``.
Slopes (and so normals and visibility) are the same in both variables, curvature
scales as ``kappa_t = kappa_x / H``.

Every output is a continuous function of the coefficients (docs/math.md 6.2):
the curvature extrema, the memberships and the spread are written in closed
forms that hold for cubics, parabolas (``b3 = 0``, where the far extremum
leaves for infinity) and every case in between, with no switch between kinds;
the feature weights carry a *strength* factor ``A^2 / (A^2 + A_0^2)``,
``A^2 = b2^2 + b3^2``, that vanishes on a line, where no feature is defined.
A fit is invalid (every weight 0) when a coefficient or ``eta`` is not finite
or a normalised coefficient exceeds :data:`MAX_COEFFICIENT`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvrelief import params

#: A fit whose normalised coefficients exceed this is invalid (keeps every float32 product finite).
MAX_COEFFICIENT = 1e8
#: ``A_0`` of the strength factor: the normalised bend ``sqrt(b2^2 + b3^2)`` at which a feature gets half weight.
STRENGTH_REFERENCE = 0.02

#: Kinds of cubic, as stored in :attr:`CubicFeatures.kind` (for information: no formula switches on them).
INVALID, LINE, PARABOLA, CUBIC = 0, 1, 2, 3

_SQRT5 = np.sqrt(5.0)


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

    Positions are in world units (NaN where the feature does not exist, i.e.
    for invalid fits and lines; infinite for the far extremum of a parabola);
    everything else is finite for every input.
    """

    kind: np.ndarray  #: INVALID, LINE (b2 = b3 = 0), PARABOLA (b3 = 0) or CUBIC
    t_convex: np.ndarray
    t_concave: np.ndarray
    t_inflection: np.ndarray
    t_feature: np.ndarray  #: ``t_o``, the nearer curvature extremum (of the type of ``h''(0)``)
    d_convex: np.ndarray  #: normalised distances ``clamp(2 |t| / s_j)``, 1 if undefined
    d_concave: np.ndarray
    d_inflection: np.ndarray
    d_feature: np.ndarray
    membership: np.ndarray  #: ``(..., 3)`` convexity, inflection, concavity at ``t = 0``
    spread: np.ndarray  #: ``clamp(|t_o| / Delta)``, the radiance-scaling attenuation argument
    kappa0: np.ndarray  #: ``kappa(0)``
    kappa_feature: np.ndarray  #: ``m_o kappa(t_o)``: the nearer feature's curvature times its membership
    visibility: np.ndarray  #: ``v`` of eq. 10, in ``[0, 1]``
    height: np.ndarray  #: ``h(0)`` of the relief as given (0 if invalid)
    slope: np.ndarray  #: ``h'(0)`` of the relief as given (NaN if invalid): the local normal's (eq. 9)
    strength: np.ndarray  #: ``A^2 / (A^2 + A_0^2)``: 0 on a line, towards 1 for marked bends
    w_free: np.ndarray  #: ``1 - eta`` (0 if invalid): weight of height, mean curvature, normal, visibility
    w_membership: np.ndarray  #: ``(1 - eta) strength (1 - min(d_cvx, d_inf, d_ccv))``
    w_feature: np.ndarray  #: ``(1 - eta) strength (1 - d_o)``: weight of ``kappa_feature`` and of ``c``
    w_inflection: np.ndarray  #: ``(1 - eta) strength (1 - d_inf)``

    def radiance_curvature(self, gamma=params.GAMMA):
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


def extrema_closed_form(b1, b2, b3):
    """Return ``(rho, x_near, far)`` of normalised cubics, with no division by ``b3``.

    ``rho = |x_inf| / Delta`` (``x_inf = -b2 / (3 b3)`` the inflection, ``Delta``
    the half distance between the curvature extrema), ``x_near`` the extremum
    nearer to 0 (its type is the sign of ``b2``: convex for ``b2 < 0``) and
    ``far = 3 |b3| |x_far|`` (so that ``|x_far| = far / (3 |b3|)``). With
    ``P = b2^2 - 3 b1 b3``, ``R = sqrt(P^2 + 5 b3^2)``, ``D = R + 2P/3`` and
    ``Q = b2^2 + 2 b1 b3 + R`` (docs/math.md 6.2):

    ``rho = |b2| sqrt(5 / (3D))``,
    ``x_near = -sign(b2) (2 b1 b2^2 - b3 (1 + b1^2)) / (Q (|b2| + sqrt(3D/5)))``,
    ``far = |b2| + sqrt(3D/5)``.

    At ``b3 = 0`` they give the parabola's vertex ``-b1 / (2 b2)`` and
    ``rho = 1``; ``D`` and ``Q`` vanish only on a line (``b2 = b3 = 0``), where
    ``rho = 0`` and ``x_near = 0`` are returned.
    """
    P = b2 * b2 - 3 * b1 * b3
    R = np.hypot(P, _SQRT5 * b3)
    D = R + 2 * P / 3
    Q = b2 * b2 + 2 * b1 * b3 + R
    D = np.where(D > 0, D, 1.0)
    root = np.sqrt(0.6 * D)  # 3 |b3| Delta
    rho = np.abs(b2) * np.sqrt(5 / (3 * D))
    far = np.abs(b2) + root
    denominator = Q * far
    sign2 = np.where(b2 < 0, -1.0, 1.0)
    x_near = -sign2 * (2 * b1 * b2 * b2 - b3 * (1 + b1 * b1)) / np.where(denominator > 0, denominator, 1.0)
    return rho, x_near, far


def _far_distance(far, b3):
    """``clamp(far / (3 |b3|))`` without dividing by zero."""
    b3 = 3 * np.abs(b3)
    return np.where(far >= b3, 1.0, far / np.where(b3 > 0, b3, 1.0))


def cubic_features(coeffs, half_support, *, vertical_scale=1.0) -> CubicFeatures:
    """Compute the features of fitted cubics at ``t = 0`` (docs/math.md sections 4 and 6).

    Parameters
    ----------
    coeffs : array_like, shape (..., 5)
        ``u0, u1, u2, u3, eta`` per cubic; an invalid fit is NaN.
    half_support : array_like
        ``s_j / 2`` per cubic, broadcast against ``coeffs[..., 0]``.
    vertical_scale : float, default: 1.0
        ``s`` of the analysis (the cubics fit ``s h``): the features are those
        of the cubics as given; the curvatures, the visibility, the height and
        the slope are those of the cubic divided by ``s`` (the relief as given,
        as drawn; docs/math.md 6.1). The one place where the vertical scale is
        undone (the kernels' is ``relief_cubic_features``).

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
    line = valid & (b2 == 0) & (b3 == 0)
    kind = np.select([~valid, line, b3 == 0], [INVALID, LINE, PARABOLA], CUBIC).astype(np.int8)

    rho, x_near, far = extrema_closed_form(b1, b2, b3)
    convex_near = b2 < 0
    m_near = np.minimum(rho, 1.0)
    m_inf = np.maximum(1 - rho, 0.0)
    membership = np.stack([np.where(convex_near, m_near, 0.0), m_inf, np.where(convex_near, 0.0, m_near)], -1)
    membership = np.where(valid[..., None], membership, np.array([0.0, 1.0, 0.0]))
    spread = np.where(valid, np.minimum(np.abs(1 - rho), 1.0), 1.0)
    d_near = np.where(valid, np.minimum(np.abs(x_near), 1.0), 1.0)
    d_far = np.where(valid, _far_distance(far, b3), 1.0)
    d_inf = np.where(valid, _far_distance(np.abs(b2), b3), 1.0)
    d_cvx, d_ccv = np.where(convex_near, d_near, d_far), np.where(convex_near, d_far, d_near)

    # Curvatures (world units: kappa_t = kappa_x / H), in the unit of the relief as given (/ s).
    H = H * vertical_scale
    kappa0 = np.where(valid, 2 * b2 / (1 + b1 * b1) ** 1.5 / H, 0.0)
    slope_o = b1 + 2 * b2 * x_near + 3 * b3 * x_near * x_near
    kappa_o = np.where(valid, m_near * (2 * b2 + 6 * b3 * x_near) / (1 + slope_o * slope_o) ** 1.5 / H, 0.0)

    # Accessibility (eq. 10) of the relief as given: horizon slopes on both sides, normal (-b1, 1).
    v1, v2, v3 = b1 / vertical_scale, b2 / vertical_scale, b3 / vertical_scale
    g_plus = _horizon_slope(v1, v2, v3, 1.0)
    g_minus = _horizon_slope(v1, v2, v3, -1.0)
    norm_n = np.sqrt(1 + v1 * v1)
    cos_plus = np.maximum(0.0, (g_plus - v1) / (norm_n * np.sqrt(1 + g_plus * g_plus)))
    cos_minus = np.maximum(0.0, (g_minus + v1) / (norm_n * np.sqrt(1 + g_minus * g_minus)))
    visibility = np.where(valid, 1 - (cos_plus**2 + cos_minus**2) / 2, 1.0)

    bend = b2 * b2 + b3 * b3
    strength = np.where(valid, bend / (bend + STRENGTH_REFERENCE**2), 0.0)
    w_free = np.where(valid, 1 - eta, 0.0)
    w_strong = w_free * strength

    # Positions in world units, for information.
    defined = valid & ~line
    to_world = np.where(defined, H / vertical_scale, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        sign_inf = -np.sign(b2) * np.sign(b3)
        x_far = np.where(b3 != 0, np.where(sign_inf == 0, -np.sign(x_near), sign_inf) * far / (3 * np.abs(b3)),
                         np.inf)
        x_inf = np.where(b3 != 0, -b2 / (3 * np.where(b3 != 0, b3, 1.0)), np.nan)
    return CubicFeatures(
        kind=kind,
        t_convex=np.where(convex_near, x_near, x_far) * to_world,
        t_concave=np.where(convex_near, x_far, x_near) * to_world,
        t_inflection=x_inf * to_world,
        t_feature=x_near * to_world,
        d_convex=d_cvx,
        d_concave=d_ccv,
        d_inflection=d_inf,
        d_feature=d_near,
        membership=membership,
        spread=spread,
        kappa0=kappa0,
        kappa_feature=kappa_o,
        visibility=visibility,
        height=np.where(valid, u[..., 0] / vertical_scale, 0.0),
        slope=np.where(valid, u[..., 1] / vertical_scale, np.nan),
        strength=strength,
        w_free=w_free,
        w_membership=w_strong * (1 - np.minimum(d_near, d_inf)),
        w_feature=w_strong * (1 - d_near),
        w_inflection=w_strong * (1 - d_inf),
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
