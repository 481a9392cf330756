/* Features of one fitted cubic (docs/math.md sections 4 and 6), shared by the kernels.
 *
 * The same math as pvrelief/features.py (the NumPy reference): read that module's
 * docstring for the normalised variables x = t / H, y = h / H (H the half support,
 * b_p = u_p H^(p-1)) and for the closed forms, continuous across cubics, parabolas and
 * lines. Everything here is float32 and returns finite values for every input, NaN fits
 * included (they are invalid). Do not build with -cl-fast-relaxed-math: the validity
 * test relies on isfinite.
 */
#ifndef RELIEF_FEATURES_H
#define RELIEF_FEATURES_H

/* RELIEF_MAX_COEFFICIENT and RELIEF_STRENGTH_REFERENCE come from the host (pvrelief/features.py) */

#define RELIEF_INVALID 0
#define RELIEF_LINE 1
#define RELIEF_PARABOLA 2
#define RELIEF_CUBIC 3

typedef struct {
    int kind;
    float d_convex, d_concave, d_inflection, d_feature; /* clamp(2|t|/s_j), 1 if undefined */
    float m_convex, m_inflection, m_concave;            /* memberships at t = 0 */
    float spread;                                       /* clamp(|t_o| / Delta) */
    float kappa0, kappa_feature;                        /* kappa(0), m_o kappa(t_o), world units */
    float visibility;                                   /* v of eq. 10 */
    float w_free, w_membership, w_feature, w_inflection;
} relief_cubic;

/* Max over x in (0, 1] (side = 1) or [-1, 0) (side = -1) of side * (b1 + b2 x + b3 x^2). */
static inline float relief_horizon_slope(float b1, float b2, float b3, float side)
{
    float best = fmax(side * b1, side * (b1 + side * b2 + b3));
    if (b3 != 0.0f) {
        float x_y = -b2 / (2.0f * b3);
        float sx = side * x_y;
        if (sx > 0.0f && sx <= 1.0f)
            best = fmax(best, side * (b1 + b2 * x_y + b3 * x_y * x_y));
    }
    return best;
}

/* clamp(far / (3 |b3|)) without dividing by zero */
static inline float relief_far_distance(float far, float b3)
{
    const float d = 3.0f * fabs(b3);
    return far >= d ? 1.0f : far / d;
}

/* u = (u0, u1, u2, u3) in world units, eta the normal deviation, H = s_j / 2; inv_scale = 1 / s (the fits
 * are those of s h): curvatures and visibility are those of the relief as given (docs/math.md 6.1). */
static inline relief_cubic relief_cubic_features(float4 u, float eta, float H, float inv_scale)
{
    relief_cubic f;
    float b0 = u.s0 / H, b1 = u.s1, b2 = u.s2 * H, b3 = u.s3 * H * H;
    int valid = isfinite(u.s0) && isfinite(u.s1) && isfinite(u.s2) && isfinite(u.s3) && isfinite(eta)
                && isfinite(H) && H > 0.0f && fabs(b0) <= RELIEF_MAX_COEFFICIENT
                && fabs(b1) <= RELIEF_MAX_COEFFICIENT && fabs(b2) <= RELIEF_MAX_COEFFICIENT
                && fabs(b3) <= RELIEF_MAX_COEFFICIENT;
    /* fall-back values, kept by invalid fits */
    f.kind = RELIEF_INVALID;
    f.d_convex = f.d_concave = f.d_inflection = f.d_feature = 1.0f;
    f.m_convex = 0.0f; f.m_inflection = 1.0f; f.m_concave = 0.0f;
    f.spread = 1.0f;
    f.kappa0 = 0.0f; f.kappa_feature = 0.0f;
    f.visibility = 1.0f;
    f.w_free = f.w_membership = f.w_feature = f.w_inflection = 0.0f;
    if (!valid)
        return f;
    f.kind = (b2 == 0.0f && b3 == 0.0f) ? RELIEF_LINE : (b3 == 0.0f ? RELIEF_PARABOLA : RELIEF_CUBIC);

    /* the curvature extrema and the inflection, with no division by b3 (docs/math.md 6.2) */
    const float P = b2 * b2 - 3.0f * b1 * b3;
    const float R = hypot(P, 2.2360679775f * b3);
    float D = R + (2.0f / 3.0f) * P;
    const float Q = b2 * b2 + 2.0f * b1 * b3 + R;
    D = D > 0.0f ? D : 1.0f;
    const float root = sqrt(0.6f * D); /* 3 |b3| Delta */
    const float rho = fabs(b2) * sqrt(5.0f / (3.0f * D)); /* |x_inf| / Delta */
    const float far = fabs(b2) + root;
    const float denominator = Q * far;
    const float sign2 = b2 < 0.0f ? -1.0f : 1.0f;
    const float x_o = -sign2 * (2.0f * b1 * b2 * b2 - b3 * (1.0f + b1 * b1)) / (denominator > 0.0f ? denominator : 1.0f);
    const int convex_near = b2 < 0.0f; /* the nearer extremum has the type of h''(0) */
    const float d_near = fmin(fabs(x_o), 1.0f), d_far = relief_far_distance(far, b3);
    f.d_convex = convex_near ? d_near : d_far;
    f.d_concave = convex_near ? d_far : d_near;
    f.d_inflection = relief_far_distance(fabs(b2), b3);
    f.d_feature = d_near;
    const float m_near = fmin(rho, 1.0f);
    f.m_convex = convex_near ? m_near : 0.0f;
    f.m_concave = convex_near ? 0.0f : m_near;
    f.m_inflection = fmax(1.0f - rho, 0.0f);
    f.spread = fmin(fabs(1.0f - rho), 1.0f);

    const float q0 = 1.0f + b1 * b1; /* (1 + h'^2)^1.5, without the slow pow() */
    const float Hs = H / inv_scale;
    f.kappa0 = 2.0f * b2 / (q0 * sqrt(q0)) / Hs;
    const float slope = b1 + 2.0f * b2 * x_o + 3.0f * b3 * x_o * x_o;
    const float qo = 1.0f + slope * slope;
    f.kappa_feature = m_near * (2.0f * b2 + 6.0f * b3 * x_o) / (qo * sqrt(qo)) / Hs;

    const float v1 = b1 * inv_scale, v2 = b2 * inv_scale, v3 = b3 * inv_scale; /* the relief as given */
    float g_plus = relief_horizon_slope(v1, v2, v3, 1.0f);
    float g_minus = relief_horizon_slope(v1, v2, v3, -1.0f);
    float norm_n = sqrt(1.0f + v1 * v1);
    float cos_plus = fmax(0.0f, (g_plus - v1) / (norm_n * sqrt(1.0f + g_plus * g_plus)));
    float cos_minus = fmax(0.0f, (g_minus + v1) / (norm_n * sqrt(1.0f + g_minus * g_minus)));
    f.visibility = 1.0f - 0.5f * (cos_plus * cos_plus + cos_minus * cos_minus);

    const float bend = b2 * b2 + b3 * b3;
    const float a0 = RELIEF_STRENGTH_REFERENCE * RELIEF_STRENGTH_REFERENCE;
    const float strength = bend / (bend + a0);
    f.w_free = 1.0f - clamp(eta, 0.0f, 1.0f);
    const float w = f.w_free * strength;
    f.w_membership = w * (1.0f - fmin(d_near, f.d_inflection));
    f.w_feature = w * (1.0f - d_near);
    f.w_inflection = w * (1.0f - f.d_inflection);
    return f;
}

/* World-space normal of a fit at t = 0 (eq. 9): (n_B - u1 t_i) / |...|. */
static inline float3 relief_local_normal(float u1, float3 t_dir, float3 n_base)
{
    return normalize(n_base - u1 * t_dir);
}

/* (1 - spread^2)^gamma is computed as exp2(gamma * relief_log_attenuation(spread)),
 * so that the log is taken once per analysis; 0^0 = 1 and 0^gamma = 0. */
static inline float relief_log_attenuation(float spread)
{
    float q = 1.0f - spread * spread;
    return q > 0.0f ? log2(q) : -FLT_MAX;
}

/* Fast helpers for the per-call kernel, on RELIEF_LANES points at a time (explicit SIMD:
 * PoCL's CPU compiler does not vectorise that kernel across work items by itself, and its
 * scalar builtins exp2/atan2/sin/cos are out-of-line library calls, 10x slower than the
 * polynomials below). That kernel runs on every slider move. Accuracy is stated per
 * function (float32 round-off aside). */
#ifndef RELIEF_LANES /* given by the host (pvrelief/combine/opencl.py) */
#define RELIEF_LANES 8
#endif
#if RELIEF_LANES != 8
#error "relief_vec is a float8: RELIEF_LANES must be 8"
#endif
typedef float8 relief_vec;
typedef int8 relief_ivec;
#if defined(__clang__)
#define relief_to_int(x) __builtin_convertvector((x), relief_ivec) /* truncates, as a C cast */
#else
#define relief_to_int(x) convert_int8_rtz(x)
#endif

static inline relief_vec relief_vmin(relief_vec a, relief_vec b) { return a < b ? a : b; }
static inline relief_vec relief_vmax(relief_vec a, relief_vec b) { return a > b ? a : b; }
static inline relief_vec relief_clamp01(relief_vec x)
{
    return x < 0.0f ? (relief_vec)(0.0f) : (x > 1.0f ? (relief_vec)(1.0f) : x);
}

/* 2^x for x <= 0 (0 below -126), relative error 8e-8: 2^k times a polynomial on (-1, 0]. */
static inline relief_vec relief_exp2_neg(relief_vec x)
{
    const relief_vec xc = x > -126.0f ? x : (relief_vec)(-126.0f);
    const relief_ivec k = relief_to_int(xc); /* toward zero, so f = xc - k lies in (-1, 0] */
    const relief_vec f = xc - convert_float8(k);
    relief_vec q = 9.3811715e-4f;
    q = q * f + 9.1868825e-3f;
    q = q * f + 5.5278152e-2f;
    q = q * f + 2.4017160e-1f;
    q = q * f + 6.9314218e-1f;
    q = q * f + 9.9999994e-1f;
    return x > -126.0f ? q * as_float8((k + 127) << 23) : (relief_vec)(0.0f);
}

/* atan(y / x) for y >= 0, x >= 0 (not both 0), absolute error 1.4e-8: r p(r^2) on [0, 1]
 * with r = min(y, x) / max(y, x), reflected about pi/4. */
static inline relief_vec relief_atan2_pos(relief_vec y, relief_vec x)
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
static inline void relief_sincos_quarter(relief_vec a, relief_vec *sine, relief_vec *cosine)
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
