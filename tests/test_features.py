"""Per-cubic feature math (pvrelief.features) against closed forms and dense numeric searches."""

from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from pvrelief import features as F


def random_cubics(n, seed=0):
    """Cubics with |u3| in [0.1, 1] (no degenerate case), eta in [0, 0.5]."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, size=(n, 5))
    u[:, 3] = rng.choice([-1, 1], n) * rng.uniform(0.1, 1, n)
    u[:, 4] = rng.uniform(0, 0.5, n)
    return u


def shifted(u, t0):
    """Coefficients of h(t + t0) (so that the point t0 of h becomes t = 0)."""
    u0, u1, u2, u3 = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    return np.stack(
        [
            u0 + u1 * t0 + u2 * t0**2 + u3 * t0**3,
            u1 + 2 * u2 * t0 + 3 * u3 * t0**2,
            u2 + 3 * u3 * t0,
            u3,
            u[..., 4],
        ],
        axis=-1,
    )


def test_curvature_extrema_match_dense_search_of_kappa_prime_zeros():
    u = random_cubics(400, seed=1)
    t_cvx, t_ccv = F.curvature_extrema(u)
    for k in range(len(u)):
        h = u[k, :4]
        d1, d2, d3 = P.polyder(h, 1), P.polyder(h, 2), P.polyder(h, 3)
        # kappa' = 0  <=>  h''' (1 + h'^2) - 3 h' h''^2 = 0 (a quartic)
        quartic = P.polysub(P.polymul(d3, P.polyadd([1.0], P.polymul(d1, d1))), 3 * P.polymul(d1, P.polymul(d2, d2)))
        bound = 1 + np.max(np.abs(quartic[:-1] / quartic[-1]))  # Cauchy: every root inside
        t = np.linspace(-bound, bound, 40001)
        values = P.polyval(t, quartic)
        change = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))
        assert len(change) == 2, f"cubic {h}: expected exactly two real extrema of curvature"
        lo, hi = t[change], t[change + 1]
        for _ in range(60):  # bisection
            mid = (lo + hi) / 2
            left = np.sign(P.polyval(lo, quartic)) == np.sign(P.polyval(mid, quartic))
            lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
        roots = (lo + hi) / 2
        second = P.polyval(roots, d2)
        assert second[0] * second[1] < 0  # one convexity, one concavity
        numeric_cvx, numeric_ccv = roots[second < 0][0], roots[second > 0][0]
        np.testing.assert_allclose([t_cvx[k], t_ccv[k]], [numeric_cvx, numeric_ccv], rtol=1e-7, atol=1e-9)
        # they are extrema of the curvature: kappa is lowest at the convexity nearby
        eps = 1e-3
        assert F.curvature(h, numeric_cvx) <= min(F.curvature(h, numeric_cvx - eps), F.curvature(h, numeric_cvx + eps))
        assert F.curvature(h, numeric_ccv) >= max(F.curvature(h, numeric_ccv - eps), F.curvature(h, numeric_ccv + eps))


def test_features_of_cubics_agree_with_closed_form_and_curvature():
    u = random_cubics(2000, seed=2)
    half = 3.0
    f = F.cubic_features(u, half)
    assert np.all(f.kind == F.CUBIC)
    t_cvx, t_ccv = F.curvature_extrema(u)
    np.testing.assert_allclose(f.t_convex, t_cvx, rtol=1e-12)
    np.testing.assert_allclose(f.t_concave, t_ccv, rtol=1e-12)
    np.testing.assert_allclose(f.t_inflection, -u[:, 2] / (3 * u[:, 3]), rtol=1e-12)
    # h'' vanishes at the inflection
    np.testing.assert_allclose(2 * u[:, 2] + 6 * u[:, 3] * f.t_inflection, 0, atol=1e-12)
    np.testing.assert_allclose(f.d_convex, np.minimum(np.abs(t_cvx) / half, 1))
    t_o = np.where(np.abs(t_cvx) <= np.abs(t_ccv), t_cvx, t_ccv)
    np.testing.assert_allclose(f.t_feature, t_o)
    # the nearer extremum's curvature times its membership (0 at the inflection: no switch there)
    m_o = np.where(t_o == t_cvx, f.membership[:, 0], f.membership[:, 2])
    np.testing.assert_allclose(f.kappa_feature, m_o * F.curvature(u, t_o), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(f.kappa0, F.curvature(u, 0.0), rtol=1e-12)
    delta = np.abs(t_cvx - t_ccv) / 2
    np.testing.assert_allclose(f.spread, np.minimum(np.abs(t_o) / delta, 1))
    expected_c = F.curvature(u, 0.0) * (1 - np.minimum(np.abs(t_o) / delta, 1) ** 2) ** 2.5
    np.testing.assert_allclose(f.radiance_curvature(2.5), expected_c, rtol=1e-9, atol=1e-14)
    eta = u[:, 4]
    np.testing.assert_allclose(f.w_free, 1 - eta)
    bend = (u[:, 2] * half) ** 2 + (u[:, 3] * half**2) ** 2
    strength = bend / (bend + F.STRENGTH_REFERENCE**2)
    np.testing.assert_allclose(f.strength, strength)
    d_min = np.minimum(np.minimum(f.d_convex, f.d_concave), f.d_inflection)
    np.testing.assert_allclose(f.w_membership, (1 - eta) * strength * (1 - d_min))
    np.testing.assert_allclose(f.w_feature, (1 - eta) * strength * (1 - f.d_feature))
    np.testing.assert_allclose(f.w_inflection, (1 - eta) * strength * (1 - f.d_inflection))


@pytest.mark.parametrize("where, expected", [("convex", [1, 0, 0]), ("inflection", [0, 1, 0]), ("concave", [0, 0, 1])])
def test_membership_is_one_at_its_feature(where, expected):
    u = random_cubics(300, seed=3)
    f = F.cubic_features(u, 1.0)
    t0 = {"convex": f.t_convex, "inflection": f.t_inflection, "concave": f.t_concave}[where]
    g = F.cubic_features(shifted(u, t0), 1.0)
    np.testing.assert_allclose(g.membership, np.broadcast_to(expected, g.membership.shape), atol=1e-9)
    distance = {"convex": g.d_convex, "inflection": g.d_inflection, "concave": g.d_concave}[where]
    np.testing.assert_allclose(distance, 0, atol=1e-9)


def test_membership_halfway_between_inflection_and_convexity():
    u = random_cubics(300, seed=4)
    f = F.cubic_features(u, 1.0)
    g = F.cubic_features(shifted(u, (f.t_inflection + f.t_convex) / 2), 1.0)
    np.testing.assert_allclose(g.membership, np.broadcast_to([0.5, 0.5, 0], g.membership.shape), atol=1e-9)


def test_partition_of_unity_and_finite_for_every_kind():
    rng = np.random.default_rng(5)
    u = rng.normal(size=(3000, 5)) * rng.choice([1e-9, 1e-3, 1, 1e3], size=(3000, 5))
    u[::7, 3] = 0  # parabolas
    u[::11, 2:4] = 0  # lines
    u[::13] = np.nan  # invalid
    u[::17, 4] = 7.0  # eta out of range: clamped
    f = F.cubic_features(u, rng.uniform(0.1, 10, 3000))
    assert {F.INVALID, F.LINE, F.PARABOLA, F.CUBIC} <= set(np.unique(f.kind))
    np.testing.assert_allclose(f.membership.sum(-1), 1, atol=1e-12)
    assert np.all((f.membership >= 0) & (f.membership <= 1))
    for name in ("d_convex", "d_concave", "d_inflection", "d_feature", "spread", "kappa0", "kappa_feature",
                 "visibility", "w_free", "w_membership", "w_feature", "w_inflection", "membership"):
        assert np.all(np.isfinite(getattr(f, name))), name
    assert np.all((f.visibility >= 0) & (f.visibility <= 1))
    for w in (f.w_free, f.w_membership, f.w_feature, f.w_inflection):
        assert np.all((w >= 0) & (w <= 1))
    invalid = f.kind == F.INVALID
    assert np.all(f.w_free[invalid] == 0) and np.all(f.w_membership[invalid] == 0)


def test_parabola_line_and_invalid_cases():
    half = 2.0
    cubics = np.array(
        [
            [0.1, 0.3, 0.5, 0.0, 0.2],  # concave parabola, vertex at t = -0.3
            [0.0, -0.4, -0.25, 0.0, 0.0],  # convex parabola, vertex at t = -0.8
            [1.0, 0.7, 0.0, 0.0, 0.0],  # tilted line
            [np.nan] * 5,  # invalid
        ]
    )
    f = F.cubic_features(cubics, half)
    np.testing.assert_array_equal(f.kind, [F.PARABOLA, F.PARABOLA, F.LINE, F.INVALID])
    np.testing.assert_allclose(f.membership, [[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 1, 0]])
    np.testing.assert_allclose(f.t_concave[0], -0.3)
    np.testing.assert_allclose(f.t_convex[1], -0.8)
    np.testing.assert_allclose(f.d_concave[0], 0.3 / half)
    np.testing.assert_allclose(f.d_convex[1], 0.8 / half)
    np.testing.assert_allclose(f.d_inflection, 1)  # no inflection anywhere
    np.testing.assert_allclose(f.kappa_feature[:2], [1.0, -0.5])  # 2 u2 at the vertex
    np.testing.assert_allclose(f.spread[:2], 0)
    strength = 1 / (1 + F.STRENGTH_REFERENCE**2 / np.array([1.0, 0.25]))  # b2 = u2 H = 1 and -0.5
    np.testing.assert_allclose(f.w_feature, [0.8 * (1 - 0.15) * strength[0], (1 - 0.4) * strength[1], 0, 0])
    np.testing.assert_allclose(f.w_free, [0.8, 1, 1, 0])
    assert f.w_membership[2] == 0 and f.w_inflection[2] == 0  # a line has no feature


def test_near_parabola_cubic_tends_to_the_parabola():
    parabola = np.array([0.0, 0.2, 0.5, 0.0, 0.0])
    a = F.cubic_features(parabola, 1.0)
    assert a.kind == F.PARABOLA
    for u3 in (1e-2, 1e-3, 6e-4, 1e-9):
        b = F.cubic_features(parabola + [0, 0, 0, u3, 0], 1.0)
        assert b.kind == F.CUBIC
        # the difference vanishes linearly with u3: the same formulas hold on both sides
        assert abs(b.t_concave - a.t_concave) < 4 * u3
        assert abs(b.kappa_feature / a.kappa_feature - 1) < 4 * u3
        assert abs(b.spread - a.spread) < 4 * u3
        np.testing.assert_allclose(b.membership, a.membership, atol=4 * u3)


def test_visibility_closed_forms():
    H = 1.5
    k = np.array([0.0, 0.3, 1.0, 4.0])
    # flat, pit h = k t^2: both horizons at slope k H, v = 1 / (1 + (k H)^2)
    pits = np.stack([np.zeros(4), np.zeros(4), k, np.zeros(4), np.zeros(4)], -1)
    np.testing.assert_allclose(F.cubic_features(pits, H).visibility, 1 / (1 + (k * H) ** 2))
    # a bump and a tilted plane are fully visible
    others = np.array([[0, 0, -2.0, 0, 0], [0, 3.0, 0, 0, 0], [0, -1.0, 0, 0, 0]])
    np.testing.assert_allclose(F.cubic_features(others, H).visibility, 1)


def test_visibility_matches_dense_horizon_search():
    u = random_cubics(500, seed=6)
    H = 1.3
    f = F.cubic_features(u, H)
    t = np.linspace(H / 20000, H, 20000)
    def chord_slope(t):  # (h(t) - h(0)) / t
        return u[:, 1:2] + u[:, 2:3] * t + u[:, 3:4] * t * t

    g_plus = chord_slope(t).max(1)
    g_minus = (-chord_slope(-t)).max(1)  # rise over run to the left
    norm = np.sqrt(1 + u[:, 1] ** 2)
    cos_plus = np.maximum(0, (g_plus - u[:, 1]) / (norm * np.sqrt(1 + g_plus**2)))
    cos_minus = np.maximum(0, (g_minus + u[:, 1]) / (norm * np.sqrt(1 + g_minus**2)))
    np.testing.assert_allclose(f.visibility, 1 - (cos_plus**2 + cos_minus**2) / 2, atol=1e-6)


def test_scaling_lengths_and_heights_scales_curvature_only():
    u = random_cubics(500, seed=7)
    s = 10.0
    scaled = u.copy()
    scaled[:, :4] = u[:, :4] * s ** (1 - np.arange(4))  # h_s(t) = s h(t / s)
    a, b = F.cubic_features(u, 0.8), F.cubic_features(scaled, 0.8 * s)
    for name in ("membership", "d_convex", "d_concave", "d_inflection", "spread", "visibility", "w_membership"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b.kappa0, a.kappa0 / s, rtol=1e-9)
    np.testing.assert_allclose(b.kappa_feature, a.kappa_feature / s, rtol=1e-9)


def test_local_normal_is_normal_to_the_slice_curve():
    rng = np.random.default_rng(8)
    n_base = rng.normal(size=(200, 3))
    n_base /= np.linalg.norm(n_base, axis=1, keepdims=True)
    e1 = np.cross(n_base, rng.normal(size=(200, 3)))
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    t_dir = F.slice_directions(e1, n_base, 8)
    np.testing.assert_allclose(np.linalg.norm(t_dir, axis=-1), 1)
    np.testing.assert_allclose(np.einsum("ndk,nk->nd", t_dir, n_base), 0, atol=1e-12)
    np.testing.assert_allclose(t_dir[:, 0], e1)
    slope = rng.normal(size=(200, 8))
    normal = F.local_normal(slope, t_dir, n_base[:, None, :])
    tangent = t_dir + slope[..., None] * n_base[:, None, :]  # d/dt of b + t t_i + h(t) n_B
    np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1)
    np.testing.assert_allclose((normal * tangent).sum(-1), 0, atol=1e-12)
    assert np.all((normal * n_base[:, None, :]).sum(-1) > 0)


def check_header_features(lanes):
    """The features of kernels/relief_features.h, built with ``lanes`` lanes, against pvrelief.features."""
    import pyopencl as cl

    from pvrelief import _opencl as opencl
    from pvrelief.combine.opencl import build_options

    rng = np.random.default_rng(9)
    m = 4000
    fits = np.concatenate([random_cubics(m // 2, seed=10), rng.normal(size=(m // 2, 5))])
    fits[:, 4] = np.abs(fits[:, 4]) % 1
    fits[::9, 3] = 0  # parabolas
    fits[::10, 2:4] = 0  # lines
    fits[::23] = np.nan
    fits = fits.astype(np.float32)
    half = rng.uniform(0.2, 3, m).astype(np.float32)
    # the test kernel (tests/kernels), with the header inlined as the package's kernels have it
    text = (Path(__file__).parent / "kernels" / "cubic_features.cl").read_text(encoding="utf-8")
    source = text.replace('#include "relief_features.h"', opencl.kernel_source("relief_features.h"))
    program = cl.Program(opencl.get_context(), source).build(options=["-cl-mad-enable", *build_options(1, 1, lanes)])
    out = np.empty((m, 16), np.float32)
    buffer = opencl.empty_device(out.nbytes)
    cl.Kernel(program, "relief_cubic_features_kernel")(
        opencl.get_queue(), (m,), None, opencl.to_device(fits), opencl.to_device(half), buffer, np.int32(m)
    )
    cl.enqueue_copy(opencl.get_queue(), out, buffer)
    f = F.cubic_features(fits.astype(np.float64), half.astype(np.float64))
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out[:, 0], f.kind)
    expected = np.column_stack(
        [f.d_convex, f.d_concave, f.d_inflection, f.d_feature, f.membership, f.spread, f.kappa0,
         f.kappa_feature, f.visibility, f.w_free, f.w_membership, f.w_feature, f.w_inflection]
    )
    scale = np.maximum(1, np.abs(expected))
    np.testing.assert_allclose(out[:, 1:] / scale, expected / scale, atol=2e-5)


def test_opencl_header_matches_numpy():
    from pvrelief import _opencl as opencl

    if not opencl.opencl_available():
        pytest.skip("no OpenCL device")
    check_header_features(opencl.CPU_VARIANT.lanes)
