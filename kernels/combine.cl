/* Multi-scale combination and filtering of the relief fits (relief-math.md section 5).
 *
 * Two kernels, so that a re-run with new user parameters is cheap:
 *   relief_prepare   once per analysis: the features of every cubic, summed over the
 *                    directions of each scale (the parameter-independent part of eq. 5);
 *   relief_combine   per call: the feature filter (eq. 8), the sum over scales (eqs. 6-7),
 *                    the radiance-scaling exponent gamma and the normal slerp with beta.
 * Build options: -DRELIEF_D=<directions> -DRELIEF_S=<scales>.
 *
 * The prepared buffer holds one record of N_SLOTS floats per point (point-major: PoCL runs
 * work items one after the other, so each reads one contiguous record). Per scale j, from
 * j * PER_SCALE:
 *   0 W_free   1 W_membership   2 W_feature   3 W_inflection   (sums over i of the weights)
 *   4-6 sum w_membership * (m_cvx, m_inf, m_ccv)
 *   7 sum w_free kappa(0)   8 sum w_feature kappa(t_o)   9 sum w_free h(0)
 *   10 sum w_inflection (1 - d_inf)   11 sum w_free v   12-14 sum w_free n (world)
 *   15 filter measure std_i(eta) |sum w_feature kappa(t_o) / W_feature|
 *   16 + 2 i, 17 + 2 i: w_feature kappa(0) and log2(1 - spread^2) of direction i
 *   ((1 - spread^2)^gamma = 2^(gamma log2(1 - spread^2)): the log is taken once per analysis);
 * then the unit base normal (3 slots) at BASE_NORMAL.
 */
#include "relief_features.h"

#define RADIANCE 16
#define PER_SCALE (RADIANCE + 2 * RELIEF_D)
#define BASE_NORMAL (PER_SCALE * RELIEF_S)
#define N_SLOTS (BASE_NORMAL + 3)

#define SLOT(k) prep[(size_t)p * N_SLOTS + (k)]

__kernel void relief_prepare(__global const float *fits,        /* (n, D, S, 5) */
                             __global const float *frame,       /* (n, 3) e1 */
                             __global const float *base_normal, /* (n, 3) */
                             __constant float *half_support,    /* (S,) */
                             __global float *prep, const int n)
{
    const int p = get_global_id(0);
    if (p >= n)
        return;
    const float3 nb = normalize(vload3(p, base_normal));
    const float3 e1 = vload3(p, frame);
    const float3 e2 = cross(nb, e1);

    float acc[RELIEF_S][15];
    float etas[RELIEF_S][RELIEF_D];
    for (int j = 0; j < RELIEF_S; ++j)
        for (int k = 0; k < 15; ++k)
            acc[j][k] = 0.0f;

    for (int i = 0; i < RELIEF_D; ++i) {
        const float theta = (float)i * M_PI_F / (float)RELIEF_D;
        const float3 t_dir = cos(theta) * e1 + sin(theta) * e2;
        for (int j = 0; j < RELIEF_S; ++j) {
            __global const float *fit = fits + ((size_t)p * RELIEF_D * RELIEF_S + i * RELIEF_S + j) * 5;
            const float4 u = (float4)(fit[0], fit[1], fit[2], fit[3]);
            const relief_cubic f = relief_cubic_features(u, fit[4], half_support[j]);
            const int valid = f.kind != RELIEF_INVALID;
            const float3 normal = valid ? relief_local_normal(u.s1, t_dir, nb) : nb;
            float *a = acc[j];
            a[0] += f.w_free;
            a[1] += f.w_membership;
            a[2] += f.w_feature;
            a[3] += f.w_inflection;
            a[4] += f.w_membership * f.m_convex;
            a[5] += f.w_membership * f.m_inflection;
            a[6] += f.w_membership * f.m_concave;
            a[7] += f.w_free * f.kappa0;
            a[8] += f.w_feature * f.kappa_feature;
            a[9] += valid ? f.w_free * u.s0 : 0.0f;
            a[10] += f.w_inflection * (1.0f - f.d_inflection);
            a[11] += f.w_free * f.visibility;
            a[12] += f.w_free * normal.x;
            a[13] += f.w_free * normal.y;
            a[14] += f.w_free * normal.z;
            etas[j][i] = valid ? clamp(fit[4], 0.0f, 1.0f) : NAN;
            const int r = j * PER_SCALE + RADIANCE + 2 * i;
            SLOT(r) = f.w_feature * f.kappa0;
            SLOT(r + 1) = relief_log_attenuation(f.spread);
        }
    }

    for (int j = 0; j < RELIEF_S; ++j) {
        for (int k = 0; k < 15; ++k)
            SLOT(j * PER_SCALE + k) = acc[j][k];
        /* eq. 8: spread of eta over the valid directions times the scale's feature curvature */
        float mean = 0.0f, count = 0.0f;
        for (int i = 0; i < RELIEF_D; ++i)
            if (!isnan(etas[j][i])) {
                mean += etas[j][i];
                count += 1.0f;
            }
        float var = 0.0f;
        if (count > 0.0f) {
            mean /= count;
            for (int i = 0; i < RELIEF_D; ++i)
                if (!isnan(etas[j][i]))
                    var += (etas[j][i] - mean) * (etas[j][i] - mean);
            var /= count;
        }
        const float feature = acc[j][2] > 0.0f ? acc[j][8] / acc[j][2] : 0.0f;
        SLOT(j * PER_SCALE + 15) = sqrt(var) * fabs(feature);
    }
    SLOT(BASE_NORMAL) = nb.x;
    SLOT(BASE_NORMAL + 1) = nb.y;
    SLOT(BASE_NORMAL + 2) = nb.z;
}

/* Cubic smoothstep psi between low and high (a step at high when low == high). */
static inline float relief_smoothstep(float low, float high, float x)
{
    if (high <= low)
        return x >= high ? 1.0f : 0.0f;
    const float s = relief_clamp01((x - low) / (high - low));
    return s * s * (3.0f - 2.0f * s);
}

/* Output layout (floats): membership (n, 3), normal (n, 3), then (n,) each of
 * curvature C_alpha, mean curvature, feature curvature, visibility V_alpha,
 * height fit, inflection distance, alpha_bar, then scale weights (n, S).
 * Only plain arithmetic here (see relief_features.h), so that PoCL vectorises it. */
__kernel void relief_combine(__global const float *prep, __global float *out, const int n,
                             __constant float *scale_weights, /* (S,) the user's alpha_j */
                             const float gamma, const float beta, const float low, const float high,
                             const int use_filter)
{
    const int p = get_global_id(0);
    if (p >= n)
        return;
    float alpha[RELIEF_S];
    float w_free = 0.0f, w_membership = 0.0f, w_feature = 0.0f, w_inflection = 0.0f, alpha_sum = 0.0f;
    float m_cvx = 0.0f, m_inf = 0.0f, m_ccv = 0.0f, kappa0 = 0.0f, kappa_o = 0.0f, height = 0.0f;
    float inflection = 0.0f, visibility = 0.0f, radiance = 0.0f;
    float nx = 0.0f, ny = 0.0f, nz = 0.0f;
    for (int j = 0; j < RELIEF_S; ++j) {
        const int s = j * PER_SCALE;
        float a = scale_weights[j];
        if (use_filter)
            a *= relief_smoothstep(low, high, SLOT(s + 15));
        alpha[j] = a;
        alpha_sum += a;
        w_free += a * SLOT(s);
        w_membership += a * SLOT(s + 1);
        w_feature += a * SLOT(s + 2);
        w_inflection += a * SLOT(s + 3);
        m_cvx += a * SLOT(s + 4);
        m_inf += a * SLOT(s + 5);
        m_ccv += a * SLOT(s + 6);
        kappa0 += a * SLOT(s + 7);
        kappa_o += a * SLOT(s + 8);
        height += a * SLOT(s + 9);
        inflection += a * SLOT(s + 10);
        visibility += a * SLOT(s + 11);
        nx += a * SLOT(s + 12);
        ny += a * SLOT(s + 13);
        nz += a * SLOT(s + 14);
        float c = 0.0f;
        for (int i = 0; i < RELIEF_D; ++i) {
            const int r = j * PER_SCALE + RADIANCE + 2 * i;
            c += SLOT(r) * relief_exp2_neg(gamma * SLOT(r + 1));
        }
        radiance += a * c;
    }
    const float3 nb = (float3)(SLOT(BASE_NORMAL), SLOT(BASE_NORMAL + 1), SLOT(BASE_NORMAL + 2));
    const int any = w_free > 0.0f;
    const float alpha_bar = any ? alpha_sum / (float)RELIEF_S : 0.0f;

    /* eq. 6 with the fall-backs F_B where every weight is 0 */
    const int any_membership = w_membership > 0.0f;
    const float membership_norm = any_membership ? 1.0f / w_membership : 0.0f;
    const float feature_norm = w_feature > 0.0f ? 1.0f / w_feature : 0.0f;
    const float free_norm = any ? 1.0f / w_free : 0.0f;
    const float v = any ? visibility * free_norm : 1.0f;
    const float visibility_alpha = relief_clamp01(1.0f + alpha_bar * (v - 1.0f));

    /* N_alpha = slerp(n_B, N, beta alpha_bar): n_B turned towards N by beta alpha_bar times
     * their angle, at most a quarter turn (never past the base's tangent plane). Every local
     * normal leans to the n_B side, so dot(n_B, N) > 0. */
    float3 fitted = (float3)(nx, ny, nz);
    const float fitted_length = relief_sqrt(relief_dot(fitted, fitted));
    fitted = any && fitted_length > 0.0f ? fitted * (1.0f / fitted_length) : nb;
    const float cos_angle = relief_max(relief_dot(nb, fitted), 0.0f);
    const float3 perp = fitted - cos_angle * nb;
    const float sin_angle = relief_sqrt(relief_dot(perp, perp));
    const float angle = relief_min(relief_atan2_pos(sin_angle, cos_angle) * beta * alpha_bar, M_PI_2_F);
    const float2 sc = relief_sincos_quarter(angle);
    float3 shading = sin_angle > 0.0f ? sc.y * nb + (sc.x / sin_angle) * perp : nb;
    shading *= 1.0f / relief_sqrt(relief_dot(shading, shading));

    __global float *o = out + (size_t)3 * p;
    o[0] = any_membership ? m_cvx * membership_norm : 0.0f;
    o[1] = any_membership ? m_inf * membership_norm : 1.0f;
    o[2] = any_membership ? m_ccv * membership_norm : 0.0f;
    o = out + (size_t)3 * n + (size_t)3 * p;
    o[0] = shading.x;
    o[1] = shading.y;
    o[2] = shading.z;
    __global float *scalars = out + (size_t)6 * n + p;
    scalars[0] = alpha_bar * radiance * feature_norm;
    scalars[n] = kappa0 * free_norm;
    scalars[(size_t)2 * n] = kappa_o * feature_norm;
    scalars[(size_t)3 * n] = visibility_alpha;
    scalars[(size_t)4 * n] = height * free_norm;
    scalars[(size_t)5 * n] = w_inflection > 0.0f ? inflection / w_inflection : 0.0f;
    scalars[(size_t)6 * n] = alpha_bar;
    __global float *weights = out + (size_t)13 * n + (size_t)p * RELIEF_S;
    for (int j = 0; j < RELIEF_S; ++j)
        weights[j] = alpha[j] * SLOT(j * PER_SCALE + 1) * membership_norm;
}

/* Per-cubic features for tests (header against pvrelief.features): 16 floats per cubic. */
__kernel void relief_cubic_features_kernel(__global const float *fits, /* (m, 5) */
                                           __global const float *half_support, /* (m,) */
                                           __global float *out, const int m)
{
    const int k = get_global_id(0);
    if (k >= m)
        return;
    __global const float *fit = fits + (size_t)k * 5;
    const relief_cubic f =
        relief_cubic_features((float4)(fit[0], fit[1], fit[2], fit[3]), fit[4], half_support[k]);
    __global float *o = out + (size_t)k * 16;
    o[0] = (float)f.kind;
    o[1] = f.d_convex;
    o[2] = f.d_concave;
    o[3] = f.d_inflection;
    o[4] = f.d_feature;
    o[5] = f.m_convex;
    o[6] = f.m_inflection;
    o[7] = f.m_concave;
    o[8] = f.spread;
    o[9] = f.kappa0;
    o[10] = f.kappa_feature;
    o[11] = f.visibility;
    o[12] = f.w_free;
    o[13] = f.w_membership;
    o[14] = f.w_feature;
    o[15] = f.w_inflection;
}
