/* Features of fitted cubics (docs/math.md sections 4 and 6), shared by the kernels.
 *
 * The same math as pvrelief/features.py (the NumPy reference): read that module's
 * docstring for the normalised variables x = t / H, y = h / H (H the half support,
 * b_p = u_p H^(p-1)) and for the closed forms, continuous across cubics, parabolas and
 * lines. Everything here is float32 and returns finite values for every input, NaN fits
 * included (they are invalid). Do not build with -cl-fast-relaxed-math: the validity
 * test relies on infinities and NaN.
 *
 * Everything works on RELIEF_LANES cubics (or points) at a time, in explicit SIMD: PoCL's
 * CPU compiler does not vectorise these kernels across work items by itself, and its
 * builtins (fmin, fabs, isfinite, exp2, atan2, ...) are out-of-line library calls. So the
 * code is straight-line: every branch is a per-lane select, and the helpers below compile
 * to plain instructions. Accuracy is stated per function (float32 round-off aside).
 */
#ifndef RELIEF_FEATURES_H
#define RELIEF_FEATURES_H

#include "relief_math.h"

#ifndef RELIEF_LANES /* given by the host (pvrelief/_opencl.py's kernel variants) */
#define RELIEF_LANES 8
#endif
#define RELIEF_JOIN_(a, b) a##b
#define RELIEF_JOIN(a, b) RELIEF_JOIN_(a, b)
/* F(component, index) for every lane: x.s##component is lane index of a vector x */
#if RELIEF_LANES == 2
#define RELIEF_EACH_LANE(F) F(0, 0), F(1, 1)
#elif RELIEF_LANES == 4
#define RELIEF_EACH_LANE(F) F(0, 0), F(1, 1), F(2, 2), F(3, 3)
#elif RELIEF_LANES == 8
#define RELIEF_EACH_LANE(F) F(0, 0), F(1, 1), F(2, 2), F(3, 3), F(4, 4), F(5, 5), F(6, 6), F(7, 7)
#elif RELIEF_LANES == 16
#define RELIEF_EACH_LANE(F) F(0, 0), F(1, 1), F(2, 2), F(3, 3), F(4, 4), F(5, 5), F(6, 6), F(7, 7), F(8, 8), \
        F(9, 9), F(a, 10), F(b, 11), F(c, 12), F(d, 13), F(e, 14), F(f, 15)
#else
#error "RELIEF_LANES must be 2, 4, 8 or 16 (the widths of OpenCL's vector types)"
#endif
typedef RELIEF_JOIN(float, RELIEF_LANES) relief_vec;
typedef RELIEF_JOIN(int, RELIEF_LANES) relief_ivec;
#define relief_as_vec(x) RELIEF_JOIN(as_float, RELIEF_LANES)(x)
#define relief_as_ivec(x) RELIEF_JOIN(as_int, RELIEF_LANES)(x)
#if defined(__clang__)
#define relief_to_int(x) __builtin_convertvector((x), relief_ivec) /* truncates, as a C cast */
#define relief_to_float(x) __builtin_convertvector((x), relief_vec)
#else
#define relief_to_int(x) RELIEF_JOIN(RELIEF_JOIN(convert_int, RELIEF_LANES), _rtz)(x)
#define relief_to_float(x) RELIEF_JOIN(convert_float, RELIEF_LANES)(x)
#endif
/* The lane numbers 0, 1, ... as a vector. */
#define RELIEF_LANE_INDEX(component, index) index
#define relief_lane_index() ((relief_ivec)(RELIEF_EACH_LANE(RELIEF_LANE_INDEX)))

/* min and max of lanes that are not NaN; |x|; whether x is finite (not inf, not NaN) */
INLINE relief_vec relief_vmin(relief_vec a, relief_vec b) { return a < b ? a : b; }
INLINE relief_vec relief_vmax(relief_vec a, relief_vec b) { return a > b ? a : b; }
INLINE relief_vec relief_clamp01(relief_vec x)
{
    return x < 0.0f ? (relief_vec)(0.0f) : (x > 1.0f ? (relief_vec)(1.0f) : x);
}
INLINE relief_vec relief_vabs(relief_vec x) { return relief_as_vec(relief_as_ivec(x) & 0x7fffffff); }
INLINE relief_ivec relief_visfinite(relief_vec x) { return (relief_as_ivec(x) & 0x7f800000) != 0x7f800000; }
/* Correctly rounded square root, lane by lane: the compiler merges the lanes into one vector
 * instruction (the float8 builtin is a library call) */
#define RELIEF_SQRT_LANE(component, index) sqrt1(x.s##component)
INLINE relief_vec relief_sqrt(relief_vec x) { return (relief_vec)(RELIEF_EACH_LANE(RELIEF_SQRT_LANE)); }
/* sqrt(a^2 + b^2) without overflow or underflow, to 2 ulp */
INLINE relief_vec relief_hypot(relief_vec a, relief_vec b)
{
    const relief_vec x = relief_vabs(a), y = relief_vabs(b);
    const relief_vec large = relief_vmax(x, y), ratio = relief_vmin(x, y) / large;
    return large > 0.0f ? large * relief_sqrt(1.0f + ratio * ratio) : (relief_vec)(0.0f);
}

/* RELIEF_MAX_COEFFICIENT and RELIEF_STRENGTH_REFERENCE come from the host (pvrelief/features.py) */

#define RELIEF_INVALID 0
#define RELIEF_LINE 1
#define RELIEF_PARABOLA 2
#define RELIEF_CUBIC 3

typedef struct {
    relief_ivec kind;
    relief_vec d_convex, d_concave, d_inflection, d_feature; /* clamp(2|t|/s_j), 1 if undefined */
    relief_vec m_convex, m_inflection, m_concave;            /* memberships at t = 0 */
    relief_vec spread;                                       /* clamp(|t_o| / Delta) */
    relief_vec kappa0, kappa_feature;                        /* kappa(0), m_o kappa(t_o), world units */
    relief_vec visibility;                                   /* v of eq. 10 */
    relief_vec height, slope;                                /* h(0), h'(0) of the relief as given */
    relief_vec w_free, w_membership, w_feature, w_inflection;
} relief_cubic;

/* Max over x in (0, 1] (side = 1) or [-1, 0) (side = -1) of side * (b1 + b2 x + b3 x^2). */
INLINE relief_vec relief_horizon_slope(relief_vec b1, relief_vec b2, relief_vec b3, float side)
{
    const relief_vec best = relief_vmax(side * b1, side * (b1 + side * b2 + b3));
    const relief_vec x_y = -b2 / (2.0f * b3); /* inf or NaN where b3 = 0, and not inside */
    const relief_vec sx = side * x_y;
    const relief_ivec inside = (b3 != 0.0f) & (sx > 0.0f) & (sx <= 1.0f);
    return inside ? relief_vmax(best, side * (b1 + b2 * x_y + b3 * x_y * x_y)) : best;
}

/* clamp(far / (3 |b3|)) without dividing by zero, given inv = 1 / (3 |b3|) (inf where b3 = 0) */
INLINE relief_vec relief_far_distance(relief_vec far, relief_vec b3, relief_vec inv)
{
    return far >= 3.0f * relief_vabs(b3) ? (relief_vec)(1.0f) : far * inv;
}

/* u0..u3 in world units, eta the normal deviation, H = s_j / 2; inv_scale = 1 / s (the fits
 * are those of s h): curvatures, visibility, height and slope are those of the relief as given
 * (docs/math.md 6.1); the one place where the kernels undo the vertical scale.
 * Invalid lanes get the fall-back values (every weight 0). */
INLINE relief_cubic relief_cubic_features(relief_vec u0, relief_vec u1, relief_vec u2, relief_vec u3,
                                                 relief_vec eta, relief_vec H, float inv_scale)
{
    const relief_vec zero = 0.0f, one = 1.0f;
    relief_cubic f;
    const relief_vec inv_H = 1.0f / H;
    const relief_vec b0 = u0 * inv_H, b1 = u1, b2 = u2 * H, b3 = u3 * H * H;
    const relief_ivec valid = relief_visfinite(u0) & relief_visfinite(u1) & relief_visfinite(u2)
                              & relief_visfinite(u3) & relief_visfinite(eta) & relief_visfinite(H) & (H > 0.0f)
                              & (relief_vabs(b0) <= RELIEF_MAX_COEFFICIENT) & (relief_vabs(b1) <= RELIEF_MAX_COEFFICIENT)
                              & (relief_vabs(b2) <= RELIEF_MAX_COEFFICIENT) & (relief_vabs(b3) <= RELIEF_MAX_COEFFICIENT);
    const relief_ivec kind = ((b2 == 0.0f) & (b3 == 0.0f)) ? (relief_ivec)(RELIEF_LINE)
                             : (b3 == 0.0f ? (relief_ivec)(RELIEF_PARABOLA) : (relief_ivec)(RELIEF_CUBIC));
    f.kind = valid ? kind : (relief_ivec)(RELIEF_INVALID);

    /* the curvature extrema and the inflection, with no division by b3 (docs/math.md 6.2) */
    const relief_vec P = b2 * b2 - 3.0f * b1 * b3;
    const relief_vec R = relief_hypot(P, 2.2360679775f * b3);
    relief_vec D = R + (2.0f / 3.0f) * P;
    const relief_vec Q = b2 * b2 + 2.0f * b1 * b3 + R;
    D = D > 0.0f ? D : one;
    const relief_vec root = relief_sqrt(0.6f * D); /* 3 |b3| Delta */
    const relief_vec rho = relief_vabs(b2) * relief_sqrt(5.0f / (3.0f * D)); /* |x_inf| / Delta */
    const relief_vec far = relief_vabs(b2) + root;
    const relief_vec inv_b3 = 1.0f / (3.0f * relief_vabs(b3));
    const relief_vec denominator = Q * far;
    const relief_vec sign2 = b2 < 0.0f ? -one : one;
    const relief_vec x_o = -sign2 * (2.0f * b1 * b2 * b2 - b3 * (1.0f + b1 * b1)) / (denominator > 0.0f ? denominator : one);
    const relief_ivec convex_near = b2 < 0.0f; /* the nearer extremum has the type of h''(0) */
    const relief_vec d_near = relief_vmin(relief_vabs(x_o), one), d_far = relief_far_distance(far, b3, inv_b3);
    const relief_vec d_inflection = relief_far_distance(relief_vabs(b2), b3, inv_b3);
    const relief_vec m_near = relief_vmin(rho, one);
    const relief_vec m_inflection = relief_vmax(1.0f - rho, zero);
    const relief_vec spread = relief_vmin(relief_vabs(1.0f - rho), one);

    const relief_vec q0 = 1.0f + b1 * b1; /* (1 + h'^2)^1.5, without the slow pow() */
    const relief_vec inv_Hs = inv_H * inv_scale; /* 1 / H in the relief as given */
    const relief_vec kappa0 = 2.0f * b2 * inv_Hs / (q0 * relief_sqrt(q0));
    const relief_vec slope = b1 + 2.0f * b2 * x_o + 3.0f * b3 * x_o * x_o;
    const relief_vec qo = 1.0f + slope * slope;
    const relief_vec kappa_feature = m_near * (2.0f * b2 + 6.0f * b3 * x_o) * inv_Hs / (qo * relief_sqrt(qo));

    const relief_vec v1 = b1 * inv_scale, v2 = b2 * inv_scale, v3 = b3 * inv_scale; /* the relief as given */
    const relief_vec g_plus = relief_horizon_slope(v1, v2, v3, 1.0f);
    const relief_vec g_minus = relief_horizon_slope(v1, v2, v3, -1.0f);
    const relief_vec norm_n = relief_sqrt(1.0f + v1 * v1);
    const relief_vec cos_plus = relief_vmax(zero, (g_plus - v1) / (norm_n * relief_sqrt(1.0f + g_plus * g_plus)));
    const relief_vec cos_minus = relief_vmax(zero, (g_minus + v1) / (norm_n * relief_sqrt(1.0f + g_minus * g_minus)));
    const relief_vec visibility = 1.0f - 0.5f * (cos_plus * cos_plus + cos_minus * cos_minus);

    const relief_vec bend = b2 * b2 + b3 * b3;
    const float a0 = RELIEF_STRENGTH_REFERENCE * RELIEF_STRENGTH_REFERENCE;
    const relief_vec strength = bend / (bend + a0);
    const relief_vec w_free = 1.0f - relief_clamp01(eta);
    const relief_vec w = w_free * strength;

    /* invalid lanes keep the fall-back values */
    f.d_convex = valid ? (convex_near ? d_near : d_far) : one;
    f.d_concave = valid ? (convex_near ? d_far : d_near) : one;
    f.d_inflection = valid ? d_inflection : one;
    f.d_feature = valid ? d_near : one;
    f.m_convex = (valid & convex_near) ? m_near : zero;
    f.m_concave = (valid & !convex_near) ? m_near : zero;
    f.m_inflection = valid ? m_inflection : one;
    f.spread = valid ? spread : one;
    f.kappa0 = valid ? kappa0 : zero;
    f.kappa_feature = valid ? kappa_feature : zero;
    f.visibility = valid ? visibility : one;
    f.height = valid ? u0 * inv_scale : zero;
    f.slope = valid ? u1 * inv_scale : zero;
    f.w_free = valid ? w_free : zero;
    f.w_membership = valid ? w * (1.0f - relief_vmin(d_near, d_inflection)) : zero;
    f.w_feature = valid ? w * (1.0f - d_near) : zero;
    f.w_inflection = valid ? w * (1.0f - d_inflection) : zero;
    return f;
}

/* Three components of RELIEF_LANES vectors. */
typedef struct {
    relief_vec x, y, z;
} relief_vec3;

/* World-space normal of a fit at t = 0 (eq. 9): (n_B - u1 t_i) / |...|. */
INLINE relief_vec3 relief_local_normal(relief_vec u1, relief_vec3 t_dir, relief_vec3 n_base)
{
    relief_vec3 n = {n_base.x - u1 * t_dir.x, n_base.y - u1 * t_dir.y, n_base.z - u1 * t_dir.z};
    const relief_vec inv = 1.0f / relief_sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    n.x *= inv;
    n.y *= inv;
    n.z *= inv;
    return n;
}

/* log2(x) for normal x > 0, absolute error 1e-7 (float32 round-off of the result aside): the
 * exponent, plus the atanh series of the mantissa m in [sqrt(1/2), sqrt(2)),
 * log2(m) = 2 / ln(2) atanh(r), r = (m - 1) / (m + 1), to r^9 (|r| < 0.172). */
INLINE relief_vec relief_log2_pos(relief_vec x)
{
    const relief_ivec bits = relief_as_ivec(x);
    relief_vec m = relief_as_vec((bits & 0x007fffff) | 0x3f800000); /* in [1, 2) */
    const relief_ivec high = m > 1.41421356f;
    m = high ? 0.5f * m : m;
    const relief_ivec exponent = ((bits >> 23) & 0xff) - 127 - high; /* high is -1 where true */
    const relief_vec r = (m - 1.0f) / (m + 1.0f), r2 = r * r;
    relief_vec p = 1.0f / 9.0f;
    p = p * r2 + 1.0f / 7.0f;
    p = p * r2 + 1.0f / 5.0f;
    p = p * r2 + 1.0f / 3.0f;
    p = p * r2 + 1.0f;
    return relief_to_float(exponent) + (r * p) * 2.88539008f;
}

/* (1 - spread^2)^gamma is computed as exp2(gamma * relief_log_attenuation(spread)),
 * so that the log is taken once per analysis; 0^0 = 1 and 0^gamma = 0. (q is 0 or at
 * least 2^-24 for spread in [0, 1].) */
INLINE relief_vec relief_log_attenuation(relief_vec spread)
{
    const relief_vec q = 1.0f - spread * spread;
    return q > 0.0f ? relief_log2_pos(q) : (relief_vec)(-FLT_MAX);
}

/* The per-call kernel's fast functions. */
/* 2^x for x <= 0 (0 below -126), relative error 8e-8: 2^k times a polynomial on (-1, 0]. */
INLINE relief_vec relief_exp2_neg(relief_vec x)
{
    const relief_vec xc = x > -126.0f ? x : (relief_vec)(-126.0f);
    const relief_ivec k = relief_to_int(xc); /* toward zero, so f = xc - k lies in (-1, 0] */
    const relief_vec f = xc - relief_to_float(k);
    relief_vec q = 9.3811715e-4f;
    q = q * f + 9.1868825e-3f;
    q = q * f + 5.5278152e-2f;
    q = q * f + 2.4017160e-1f;
    q = q * f + 6.9314218e-1f;
    q = q * f + 9.9999994e-1f;
    return x > -126.0f ? q * relief_as_vec((k + 127) << 23) : (relief_vec)(0.0f);
}

/* atan(y / x) for y >= 0, x >= 0 (not both 0), absolute error 1.4e-8: r p(r^2) on [0, 1]
 * with r = min(y, x) / max(y, x), reflected about pi/4. */
INLINE relief_vec relief_atan2_pos(relief_vec y, relief_vec x)
{
    const relief_ivec swap = y > x;
    const relief_vec r = swap ? x / y : y / x;
    const relief_vec r2 = r * r;
    relief_vec q = 2.93265e-3f;
    q = q * r2 - 1.641277e-2f;
    q = q * r2 + 4.327764e-2f;
    q = q * r2 - 7.556856e-2f;
    q = q * r2 + 1.066747e-1f;
    q = q * r2 - 1.4211103e-1f;
    q = q * r2 + 1.9993694e-1f;
    q = q * r2 - 3.3333138e-1f;
    q = q * r2 + 1.0f;
    const relief_vec a = r * q;
    return swap ? M_PI_2_F - a : a;
}

/* sin and cos of a in [0, pi/2], Taylor series to a^13 and a^14 (error below 1e-9). */
INLINE void relief_sincos_quarter(relief_vec a, relief_vec *sine, relief_vec *cosine)
{
    const relief_vec a2 = a * a;
    relief_vec s = 1.0f / 6227020800.0f;
    s = s * a2 - 1.0f / 39916800.0f;
    s = s * a2 + 1.0f / 362880.0f;
    s = s * a2 - 1.0f / 5040.0f;
    s = s * a2 + 1.0f / 120.0f;
    s = s * a2 - 1.0f / 6.0f;
    s = s * a2 + 1.0f;
    relief_vec c = -1.0f / 87178291200.0f;
    c = c * a2 + 1.0f / 479001600.0f;
    c = c * a2 - 1.0f / 3628800.0f;
    c = c * a2 + 1.0f / 40320.0f;
    c = c * a2 - 1.0f / 720.0f;
    c = c * a2 + 1.0f / 24.0f;
    c = c * a2 - 0.5f;
    c = c * a2 + 1.0f;
    *sine = a * s;
    *cosine = c;
}

#endif
