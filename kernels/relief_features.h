/* Features of one fitted cubic (relief-math.md section 4), shared by the kernels.
 *
 * The same math as pvrelief/features.py (the NumPy reference): read that module's
 * docstring for the normalised variables x = t / H, y = h / H (H the half support,
 * b_p = u_p H^(p-1)) and for the degenerate cases. Everything here is float32 and
 * returns finite values for every input, NaN fits included (they are invalid).
 * Do not build with -cl-fast-relaxed-math: the validity test relies on isfinite.
 */
#ifndef RELIEF_FEATURES_H
#define RELIEF_FEATURES_H

#define RELIEF_PARABOLA_RATIO 1e-3f
#define RELIEF_LINE_TOLERANCE 1e-6f
#define RELIEF_MAX_COEFFICIENT 1e18f

#define RELIEF_INVALID 0
#define RELIEF_LINE 1
#define RELIEF_PARABOLA 2
#define RELIEF_CUBIC 3

typedef struct {
    int kind;
    float d_convex, d_concave, d_inflection, d_feature; /* clamp(2|t|/s_j), 1 if undefined */
    float m_convex, m_inflection, m_concave;            /* memberships at t = 0 */
    float spread;                                       /* clamp(|t_o| / Delta) */
    float kappa0, kappa_feature;                        /* kappa(0), kappa(t_o), world units */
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

static inline float relief_distance(float x) { return fmin(fabs(x), 1.0f); }

/* u = (u0, u1, u2, u3) in world units, eta the normal deviation, H = s_j / 2. */
static inline relief_cubic relief_cubic_features(float4 u, float eta, float H)
{
    relief_cubic f;
    float b0 = u.s0 / H, b1 = u.s1, b2 = u.s2 * H, b3 = u.s3 * H * H;
    int valid = isfinite(u.s0) && isfinite(u.s1) && isfinite(u.s2) && isfinite(u.s3) && isfinite(eta)
                && isfinite(H) && H > 0.0f && fabs(b0) <= RELIEF_MAX_COEFFICIENT
                && fabs(b1) <= RELIEF_MAX_COEFFICIENT && fabs(b2) <= RELIEF_MAX_COEFFICIENT
                && fabs(b3) <= RELIEF_MAX_COEFFICIENT;
    /* fall-back values, kept by invalid fits and lines */
    f.kind = RELIEF_INVALID;
    f.d_convex = f.d_concave = f.d_inflection = f.d_feature = 1.0f;
    f.m_convex = 0.0f; f.m_inflection = 1.0f; f.m_concave = 0.0f;
    f.spread = 1.0f;
    f.kappa0 = 0.0f; f.kappa_feature = 0.0f;
    f.visibility = 1.0f;
    f.w_free = f.w_membership = f.w_feature = f.w_inflection = 0.0f;
    if (!valid)
        return f;

    float tolerance = RELIEF_LINE_TOLERANCE * (1.0f + fabs(b0) + fabs(b1));
    int line = fabs(b2) <= tolerance && fabs(b3) <= tolerance;
    int parabola = !line && fabs(b3) <= RELIEF_PARABOLA_RATIO * fabs(b2);
    f.kind = line ? RELIEF_LINE : (parabola ? RELIEF_PARABOLA : RELIEF_CUBIC);

    float x_o = 0.0f;
    if (f.kind == RELIEF_CUBIC) {
        float x_inf = -b2 / (3.0f * b3);
        float a = b1 + b2 * x_inf; /* slope at the inflection */
        float s3 = b3 > 0.0f ? 1.0f : -1.0f;
        float delta = sqrt((hypot(3.0f * a, 2.2360679775f) - 2.0f * a * s3) / (15.0f * fabs(b3)));
        /* h'' = 6 u3 (t - t_inf): the + side has the sign of u3 (concave for u3 > 0) */
        float x_ccv = x_inf + s3 * delta;
        float x_cvx = x_inf - s3 * delta;
        f.d_convex = relief_distance(x_cvx);
        f.d_concave = relief_distance(x_ccv);
        f.d_inflection = relief_distance(x_inf);
        x_o = fabs(x_cvx) <= fabs(x_ccv) ? x_cvx : x_ccv;
        float side_cvx = -s3; /* sign(x_cvx - x_inf) */
        f.m_convex = clamp(-x_inf * side_cvx / delta, 0.0f, 1.0f);
        f.m_concave = clamp(x_inf * side_cvx / delta, 0.0f, 1.0f);
        f.m_inflection = clamp(1.0f - fabs(x_inf) / delta, 0.0f, 1.0f);
        f.spread = fmin(fabs(x_o) / delta, 1.0f);
    } else if (f.kind == RELIEF_PARABOLA) {
        x_o = -b1 / (2.0f * b2);
        if (b2 < 0.0f) {
            f.d_convex = relief_distance(x_o);
            f.m_convex = 1.0f;
        } else {
            f.d_concave = relief_distance(x_o);
            f.m_concave = 1.0f;
        }
        f.m_inflection = 0.0f;
        f.spread = 0.0f;
    }
    f.d_feature = fmin(f.d_convex, f.d_concave);

    const float q0 = 1.0f + b1 * b1; /* (1 + h'^2)^1.5, without the slow pow() */
    f.kappa0 = 2.0f * b2 / (q0 * sqrt(q0)) / H;
    if (f.kind >= RELIEF_PARABOLA) {
        float slope = b1 + 2.0f * b2 * x_o + 3.0f * b3 * x_o * x_o;
        const float qo = 1.0f + slope * slope;
        f.kappa_feature = (2.0f * b2 + 6.0f * b3 * x_o) / (qo * sqrt(qo)) / H;
    }

    float g_plus = relief_horizon_slope(b1, b2, b3, 1.0f);
    float g_minus = relief_horizon_slope(b1, b2, b3, -1.0f);
    float norm_n = sqrt(1.0f + b1 * b1);
    float cos_plus = fmax(0.0f, (g_plus - b1) / (norm_n * sqrt(1.0f + g_plus * g_plus)));
    float cos_minus = fmax(0.0f, (g_minus + b1) / (norm_n * sqrt(1.0f + g_minus * g_minus)));
    f.visibility = 1.0f - 0.5f * (cos_plus * cos_plus + cos_minus * cos_minus);

    f.w_free = 1.0f - clamp(eta, 0.0f, 1.0f);
    f.w_membership = f.w_free * (1.0f - fmin(fmin(f.d_convex, f.d_inflection), f.d_concave));
    f.w_feature = f.w_free * (1.0f - f.d_feature);
    f.w_inflection = f.w_free * (1.0f - f.d_inflection);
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
