/* Multi-scale combination and filtering of the relief fits (docs/math.md sections 5 and 6).
 *
 * Two kernels, so that a re-run with new user parameters is cheap:
 *   relief_prepare   once per analysis: the features of every cubic, summed over the
 *                    directions of each scale (the parameter-independent part of eq. 5);
 *   relief_combine   per call: the feature filter (eq. 8), the sum over scales (eqs. 6-7),
 *                    the radiance-scaling exponent gamma and the normal slerp with beta;
 * and relief_combine_direct, both at once without the prepared buffer, for the first call
 * (most analyses are combined once: the command line, a script's one picture).
 * Build options (pvrelief/combine/opencl.py): -DRELIEF_D=<directions> -DRELIEF_S=<scales>,
 * RELIEF_LANES, RELIEF_RADIANCE (the prepared slots below), RELIEF_CONFIDENCE_WEIGHT (c_0 of
 * docs/math.md 6.3), and the output slots of
 * pvrelief/arrays.py: RELIEF_N_SCALARS and one RELIEF_OUT_<NAME> per combined array.
 *
 * The prepared buffer is blocked: points are grouped by RELIEF_LANES, and a block holds its
 * N_SLOTS slots one after the other, each as RELIEF_LANES consecutive floats (one per point),
 * so relief_combine reads a block contiguously, one relief_vec per slot. Slots, per scale j,
 * from j * PER_SCALE (RELIEF_RADIANCE = 16):
 *   0 W_free   1 W_membership   2 W_feature   3 W_inflection   (sums over i of the weights)
 *   4-6 sum w_membership * (m_cvx, m_inf, m_ccv)
 *   7 sum w_free kappa(0)   8 sum w_feature kappa(t_o)   9 sum w_free h(0)
 *   10 sum w_inflection (1 - d_inf)   11 sum w_free v   12-14 sum w_free n (world)
 *   15 filter measure std_i(eta) |sum w_feature kappa_feature / max(W_feature, D c_0)| H_j
 *   16 + 2 i, 17 + 2 i: w_feature kappa(0) and log2(1 - spread^2) of direction i
 *   ((1 - spread^2)^gamma = 2^(gamma log2(1 - spread^2)): the log is taken once per analysis);
 * then the unit base normal (3 slots) at BASE_NORMAL.
 */
#include "relief_features.h"

#define PER_SCALE (RELIEF_RADIANCE + 2 * RELIEF_D)
#define BASE_NORMAL (PER_SCALE * RELIEF_S)
#define N_SLOTS (BASE_NORMAL + 3)

/* slot k of the block b of RELIEF_LANES points, as one vector */
#define VSLOT(k) (*(__global const relief_vec *)(prep + ((size_t)b * N_SLOTS + (k)) * RELIEF_LANES))
#define WSLOT(k) (*(__global relief_vec *)(prep + ((size_t)b * N_SLOTS + (k)) * RELIEF_LANES))
/* slot k in the work item's own copy */
#define PSLOT(k) (slots[k])
#define FIT_STRIDE (RELIEF_D * RELIEF_S * 5)

/* The rows (of `stride` floats) of the points of a block; the lanes past the last point repeat it. */
typedef struct {
    __global const float *row[RELIEF_LANES];
} relief_rows;

INLINE relief_rows relief_rows_of(__global const float *values, int stride, int first, int n)
{
    relief_rows r;
    for (int l = 0; l < RELIEF_LANES; ++l)
        r.row[l] = values + (size_t)(first + l < n ? first + l : n - 1) * stride;
    return r;
}

/* Float k of every lane's row. */
#define RELIEF_GATHER_LANE(component, index) r->row[index][k]
INLINE relief_vec relief_gather(const relief_rows *r, int k) { return (relief_vec)(RELIEF_EACH_LANE(RELIEF_GATHER_LANE)); }

/* The prepared slots of the block of RELIEF_LANES points from `first` (eq. 5's sums over the directions),
 * into the work item's own `slots`: relief_prepare stores them, relief_combine_direct combines them at once. */
INLINE void relief_prepare_slots(__global const float *fits, __global const float *frame,
                                 __global const float *base_normal, __constant float *half_support,
                                 __constant float2 *directions, const int first, const int n,
                                 const float inv_vertical_scale, relief_vec *slots)
{
    const relief_vec zero = 0.0f, one = 1.0f;
    /* the padding lanes of the last block: weights 0, finite */
    const relief_ivec pad = relief_lane_index() >= n - first;
    const relief_rows fit = relief_rows_of(fits, FIT_STRIDE, first, n);
    const relief_rows frame_rows = relief_rows_of(frame, 3, first, n);
    const relief_rows base_rows = relief_rows_of(base_normal, 3, first, n);

    relief_vec3 nb = {relief_gather(&base_rows, 0), relief_gather(&base_rows, 1), relief_gather(&base_rows, 2)};
    const relief_vec inv_length = 1.0f / relief_sqrt(nb.x * nb.x + nb.y * nb.y + nb.z * nb.z);
    nb.x *= inv_length;
    nb.y *= inv_length;
    nb.z *= inv_length;
    const relief_vec3 e1 = {relief_gather(&frame_rows, 0), relief_gather(&frame_rows, 1),
                            relief_gather(&frame_rows, 2)};
    const relief_vec3 e2 = {nb.y * e1.z - nb.z * e1.y, nb.z * e1.x - nb.x * e1.z, nb.x * e1.y - nb.y * e1.x};

#pragma nounroll
    for (int j = 0; j < RELIEF_S; ++j) {
        const int s = j * PER_SCALE;
        const relief_vec H = half_support[j];
        relief_vec w_free = zero, w_membership = zero, w_feature = zero, w_inflection = zero;
        relief_vec m_cvx = zero, m_inf = zero, m_ccv = zero, kappa0 = zero, kappa_o = zero, height = zero;
        relief_vec inflection = zero, visibility = zero, nx = zero, ny = zero, nz = zero;
        relief_vec etas[RELIEF_D];
#pragma nounroll
        for (int i = 0; i < RELIEF_D; ++i) {
            const int k = (i * RELIEF_S + j) * 5;
            const relief_vec u0 = relief_gather(&fit, k), u1 = relief_gather(&fit, k + 1);
            const relief_vec u2 = relief_gather(&fit, k + 2), u3 = relief_gather(&fit, k + 3);
            const relief_vec eta = relief_gather(&fit, k + 4);
            const relief_cubic f = relief_cubic_features(u0, u1, u2, u3, eta, H, inv_vertical_scale);
            const relief_ivec valid = f.kind != RELIEF_INVALID;
            const float2 cs = directions[i];
            const relief_vec3 t_dir = {cs.x * e1.x + cs.y * e2.x, cs.x * e1.y + cs.y * e2.y, cs.x * e1.z + cs.y * e2.z};
            const relief_vec3 normal = relief_local_normal(f.slope, t_dir, nb);
            w_free += f.w_free;
            w_membership += f.w_membership;
            w_feature += f.w_feature;
            w_inflection += f.w_inflection;
            m_cvx += f.w_membership * f.m_convex;
            m_inf += f.w_membership * f.m_inflection;
            m_ccv += f.w_membership * f.m_concave;
            kappa0 += f.w_free * f.kappa0;
            kappa_o += f.w_feature * f.kappa_feature;
            height += f.w_free * f.height;
            inflection += f.w_inflection * (1.0f - f.d_inflection);
            visibility += f.w_free * f.visibility;
            nx += f.w_free * (valid ? normal.x : nb.x);
            ny += f.w_free * (valid ? normal.y : nb.y);
            nz += f.w_free * (valid ? normal.z : nb.z);
            etas[i] = valid ? relief_clamp01(eta) : (relief_vec)(NAN);
            const int r = s + RELIEF_RADIANCE + 2 * i;
            PSLOT(r) = pad ? zero : f.w_feature * f.kappa0;
            PSLOT(r + 1) = pad ? zero : relief_log_attenuation(f.spread);
        }
        /* eq. 8: spread of eta over the valid directions times the scale's feature curvature */
        relief_vec mean = zero, count = zero;
        for (int i = 0; i < RELIEF_D; ++i) {
            const relief_ivec ok = etas[i] == etas[i];
            mean += ok ? etas[i] : zero;
            count += ok ? one : zero;
        }
        mean /= count; /* NaN where no direction is valid, and unused there */
        relief_vec var = zero;
        for (int i = 0; i < RELIEF_D; ++i) {
            const relief_vec deviation = etas[i] - mean;
            var += etas[i] == etas[i] ? deviation * deviation : zero;
        }
        var = count > 0.0f ? var / count : zero;
        const relief_vec feature = kappa_o / relief_vmax(w_feature, (relief_vec)(RELIEF_D * RELIEF_CONFIDENCE_WEIGHT));
        /* dimensionless: the analysed relief's normalised bend (the curvatures are / s) */
        const relief_vec filter = relief_sqrt(var) * relief_vabs(feature) * H / inv_vertical_scale;
        PSLOT(s) = pad ? zero : w_free;
        PSLOT(s + 1) = pad ? zero : w_membership;
        PSLOT(s + 2) = pad ? zero : w_feature;
        PSLOT(s + 3) = pad ? zero : w_inflection;
        PSLOT(s + 4) = pad ? zero : m_cvx;
        PSLOT(s + 5) = pad ? zero : m_inf;
        PSLOT(s + 6) = pad ? zero : m_ccv;
        PSLOT(s + 7) = pad ? zero : kappa0;
        PSLOT(s + 8) = pad ? zero : kappa_o;
        PSLOT(s + 9) = pad ? zero : height;
        PSLOT(s + 10) = pad ? zero : inflection;
        PSLOT(s + 11) = pad ? zero : visibility;
        PSLOT(s + 12) = pad ? zero : nx;
        PSLOT(s + 13) = pad ? zero : ny;
        PSLOT(s + 14) = pad ? zero : nz;
        PSLOT(s + 15) = pad ? zero : filter;
    }
    PSLOT(BASE_NORMAL) = pad ? zero : nb.x;
    PSLOT(BASE_NORMAL + 1) = pad ? zero : nb.y;
    PSLOT(BASE_NORMAL + 2) = pad ? one : nb.z;
}


/* One work item prepares a block of RELIEF_LANES points into the prepared buffer. */
__kernel void relief_prepare(__global const float *fits,        /* (n, D, S, 5) */
                             __global const float *frame,       /* (n, 3) e1 */
                             __global const float *base_normal, /* (n, 3) */
                             __constant float *half_support,    /* (S,) */
                             __constant float2 *directions,     /* (D,) cos and sin of theta_i = i pi / D */
                             __global float *prep, const int n,
                             const float inv_vertical_scale) /* 1 / s: normals and heights as given */
{
    const int b = get_global_id(0);
    const int first = b * RELIEF_LANES;
    if (first >= n)
        return;
    relief_vec slots[N_SLOTS];
    relief_prepare_slots(fits, frame, base_normal, half_support, directions, first, n, inv_vertical_scale, slots);
    for (int k = 0; k < N_SLOTS; ++k)
        WSLOT(k) = slots[k];
}

/* What the automatic feature filter reads of the prepared slots, alone: per scale j the filter's measure
 * (slot 15) and W_feature (slot 2), into filter[(b * 2 * RELIEF_S + 2 j + k) * RELIEF_LANES + lane] (k = 0:
 * the measure, 1: W_feature): 2 RELIEF_S floats a point instead of N_SLOTS. */
__kernel void relief_filter_slots(__global const float *fits, __global const float *frame,
                                  __global const float *base_normal, __constant float *half_support,
                                  __constant float2 *directions, __global float *filter, const int n,
                                  const float inv_vertical_scale)
{
    const int b = get_global_id(0);
    const int first = b * RELIEF_LANES;
    if (first >= n)
        return;
    relief_vec slots[N_SLOTS];
    relief_prepare_slots(fits, frame, base_normal, half_support, directions, first, n, inv_vertical_scale, slots);
    __global relief_vec *out = (__global relief_vec *)(filter + (size_t)b * 2 * RELIEF_S * RELIEF_LANES);
    for (int j = 0; j < RELIEF_S; ++j) {
        out[2 * j] = PSLOT(j * PER_SCALE + 15);
        out[2 * j + 1] = PSLOT(j * PER_SCALE + 2);
    }
}

/* Cubic smoothstep psi between low and high (a step at high when low == high). */
INLINE relief_vec relief_smoothstep(float low, float high, relief_vec x)
{
    if (high <= low)
        return x >= high ? (relief_vec)(1.0f) : (relief_vec)(0.0f);
    const relief_vec s = relief_clamp01((x - low) / (high - low));
    return s * s * (3.0f - 2.0f * s);
}

/* Write the lanes of v that are points (p < n) to out[p * stride + offset]. */
INLINE void relief_store_lanes(__global float *out, relief_vec v, int first, int n, int stride,
                                      int offset)
{
    __attribute__((aligned(4 * RELIEF_LANES))) float lanes[RELIEF_LANES];
    *(relief_vec *)lanes = v;
    for (int l = 0; l < RELIEF_LANES; ++l)
        if (first + l < n)
            out[(size_t)(first + l) * stride + offset] = lanes[l];
}

/* One work item combines a block of RELIEF_LANES points.
 * Output layout (floats; pvrelief.arrays.output_layout), with n_pad = n rounded up to RELIEF_LANES:
 * RELIEF_N_SCALARS sections of n_pad, scalar array X in section RELIEF_OUT_X; then the vectors
 * (n, c) interleaved, vector array X at RELIEF_OUT_X * n floats after the scalar sections. */
INLINE void relief_combine_slots(const relief_vec *slots, __global float *out, const int first, const int n,
                                 __constant float *scale_weights, /* (S,) the user's alpha_j */
                                 const float gamma, const float beta, const float low, const float high,
                                 const int use_filter)
{
    const int n_pad = (n + RELIEF_LANES - 1) / RELIEF_LANES * RELIEF_LANES;
    const relief_vec zero = 0.0f;
    relief_vec alpha[RELIEF_S];
    relief_vec w_free = zero, w_membership = zero, w_feature = zero, w_inflection = zero, alpha_sum = zero;
    relief_vec kept = zero; /* sum_j alpha_j psi(q_j): the share the feature filter keeps (eq. 8) */
    relief_vec m_cvx = zero, m_inf = zero, m_ccv = zero, kappa0 = zero, kappa_o = zero, height = zero;
    relief_vec inflection = zero, visibility = zero, radiance = zero, nx = zero, ny = zero, nz = zero;
    for (int j = 0; j < RELIEF_S; ++j) {
        const int s = j * PER_SCALE;
        const relief_vec a = scale_weights[j];
        kept += use_filter ? a * relief_smoothstep(low, high, PSLOT(s + 15)) : a;
        alpha[j] = a;
        alpha_sum += a;
        w_free += a * PSLOT(s);
        w_membership += a * PSLOT(s + 1);
        w_feature += a * PSLOT(s + 2);
        w_inflection += a * PSLOT(s + 3);
        m_cvx += a * PSLOT(s + 4);
        m_inf += a * PSLOT(s + 5);
        m_ccv += a * PSLOT(s + 6);
        kappa0 += a * PSLOT(s + 7);
        kappa_o += a * PSLOT(s + 8);
        height += a * PSLOT(s + 9);
        inflection += a * PSLOT(s + 10);
        visibility += a * PSLOT(s + 11);
        nx += a * PSLOT(s + 12);
        ny += a * PSLOT(s + 13);
        nz += a * PSLOT(s + 14);
        relief_vec c = zero;
        for (int i = 0; i < RELIEF_D; ++i) {
            const int r = s + RELIEF_RADIANCE + 2 * i;
            c += PSLOT(r) * relief_exp2_neg(gamma * PSLOT(r + 1));
        }
        radiance += a * c;
    }
    const relief_vec bx = PSLOT(BASE_NORMAL), by = PSLOT(BASE_NORMAL + 1), bz = PSLOT(BASE_NORMAL + 2);
    const relief_vec alpha_bar = alpha_sum * (1.0f / RELIEF_S);

    /* eq. 6 faded towards the fall-backs F_B with the confidence c = min(W / (D c_0 sum_j alpha_j), 1):
     * c F = sum / max(W, D c_0 sum_j alpha_j) (docs/math.md 6.3) */
    const relief_ivec any = alpha_sum > 0.0f;
    const relief_vec full = alpha_sum * (RELIEF_D * RELIEF_CONFIDENCE_WEIGHT);
    const relief_vec free_norm = any ? 1.0f / relief_vmax(w_free, full) : zero;
    const relief_vec membership_norm = any ? 1.0f / relief_vmax(w_membership, full) : zero;
    const relief_vec feature_norm = any ? 1.0f / relief_vmax(w_feature, full) : zero;
    const relief_vec inflection_norm = any ? 1.0f / relief_vmax(w_inflection, full) : zero;
    const relief_vec c_free = w_free * free_norm;
    /* The filter fades what the picture draws, not the combination (docs/math.md 6.4): the colours
     * (relief_alpha) wholly, the tone's quantities (visibility, radiance-scaling curvature, the normal's
     * turn) down to RELIEF_TONE_FLOOR of their strength. */
    const relief_vec kept_bar = kept * (1.0f / RELIEF_S);
    const relief_vec tone_bar = RELIEF_TONE_FLOOR * alpha_bar + (1.0f - RELIEF_TONE_FLOOR) * kept_bar;

    /* N_alpha = slerp(n_B, N, beta alpha c): n_B turned towards N by beta alpha c times
     * their angle, at most a quarter turn (never past the base's tangent plane). Every local
     * normal leans to the n_B side, so dot(n_B, N) > 0. */
    const relief_vec length = relief_sqrt(nx * nx + ny * ny + nz * nz);
    const relief_ivec fitted_ok = length > 0.0f;
    const relief_vec inv_length = fitted_ok ? 1.0f / length : zero;
    const relief_vec fx = fitted_ok ? nx * inv_length : bx;
    const relief_vec fy = fitted_ok ? ny * inv_length : by;
    const relief_vec fz = fitted_ok ? nz * inv_length : bz;
    const relief_vec cos_angle = relief_vmax(bx * fx + by * fy + bz * fz, zero);
    const relief_vec px = fx - cos_angle * bx, py = fy - cos_angle * by, pz = fz - cos_angle * bz;
    const relief_vec sin_angle = relief_sqrt(px * px + py * py + pz * pz);
    const relief_vec angle = relief_vmin(relief_atan2_pos(sin_angle, cos_angle) * (beta * tone_bar * c_free), (relief_vec)(M_PI_2_F));
    relief_vec sine, cosine;
    relief_sincos_quarter(angle, &sine, &cosine);
    const relief_ivec turned = sin_angle > 0.0f;
    const relief_vec along = turned ? sine / sin_angle : zero;
    relief_vec sx = turned ? cosine * bx + along * px : bx;
    relief_vec sy = turned ? cosine * by + along * py : by;
    relief_vec sz = turned ? cosine * bz + along * pz : bz;
    const relief_vec inv = 1.0f / relief_sqrt(sx * sx + sy * sy + sz * sz);
    sx *= inv;
    sy *= inv;
    sz *= inv;

    __global relief_vec *scalars = (__global relief_vec *)(out + first);
    const int section = n_pad / RELIEF_LANES; /* in vectors */
#define SCALAR(name) scalars[(name) * section]
#define VECTOR(name) (out + (size_t)RELIEF_N_SCALARS * n_pad + (size_t)(name) * n)
    SCALAR(RELIEF_OUT_CURVATURE) = tone_bar * radiance * feature_norm;
    SCALAR(RELIEF_OUT_MEAN_CURVATURE) = kappa0 * free_norm;
    SCALAR(RELIEF_OUT_FEATURE_CURVATURE) = kappa_o * feature_norm;
    SCALAR(RELIEF_OUT_VISIBILITY) = relief_clamp01(1.0f + tone_bar * (visibility * free_norm - c_free));
    SCALAR(RELIEF_OUT_HEIGHT_FIT) = height * free_norm;
    SCALAR(RELIEF_OUT_INFLECTION_DISTANCE) = inflection * inflection_norm;
    SCALAR(RELIEF_OUT_ALPHA) = kept_bar * c_free;
    __global float *membership = VECTOR(RELIEF_OUT_MEMBERSHIP);
    relief_store_lanes(membership, m_cvx * membership_norm, first, n, 3, 0);
    relief_store_lanes(membership, m_inf * membership_norm + (1.0f - w_membership * membership_norm), first, n, 3, 1);
    relief_store_lanes(membership, m_ccv * membership_norm, first, n, 3, 2);
    __global float *normal = VECTOR(RELIEF_OUT_NORMAL);
    relief_store_lanes(normal, sx, first, n, 3, 0);
    relief_store_lanes(normal, sy, first, n, 3, 1);
    relief_store_lanes(normal, sz, first, n, 3, 2);
    __global float *weights = VECTOR(RELIEF_OUT_SCALE_WEIGHT);
    for (int j = 0; j < RELIEF_S; ++j)
        relief_store_lanes(weights, alpha[j] * PSLOT(j * PER_SCALE + 1) * membership_norm, first, n, RELIEF_S, j);
#undef SCALAR
#undef VECTOR
}


/* The combination of the prepared buffer's slots (each call of pvrelief.combine after the first). */
__kernel void relief_combine(__global const float *prep, __global float *out, const int n,
                             __constant float *scale_weights, const float gamma, const float beta,
                             const float low, const float high, const int use_filter)
{
    const int b = get_global_id(0);
    const int first = b * RELIEF_LANES;
    if (first >= n)
        return;
    relief_vec slots[N_SLOTS];
    for (int k = 0; k < N_SLOTS; ++k)
        slots[k] = VSLOT(k);
    relief_combine_slots(slots, out, first, n, scale_weights, gamma, beta, low, high, use_filter);
}

/* Preparation and combination at once, without the prepared buffer (the first call of pvrelief.combine:
 * its 4 N_SLOTS bytes a point need not be written, nor the fresh memory they would fill be mapped). */
__kernel void relief_combine_direct(__global const float *fits, __global const float *frame,
                                    __global const float *base_normal, __constant float *half_support,
                                    __constant float2 *directions, const float inv_vertical_scale,
                                    __global float *out, const int n, __constant float *scale_weights,
                                    const float gamma, const float beta, const float low, const float high,
                                    const int use_filter)
{
    const int first = get_global_id(0) * RELIEF_LANES;
    if (first >= n)
        return;
    relief_vec slots[N_SLOTS];
    relief_prepare_slots(fits, frame, base_normal, half_support, directions, first, n, inv_vertical_scale, slots);
    relief_combine_slots(slots, out, first, n, scale_weights, gamma, beta, low, high, use_filter);
}
