/* Multi-direction, multi-scale cubic fits on a regular grid (docs/math.md sections 2-3).
 *
 * Every pixel of one direction shares the same sample offsets and bilinear weights,
 * so the fits are linear filters of the heights. The grids are padded (zero height,
 * invalid) by the largest tap offset, so no load needs a bounds check. Each work
 * item fits all directions of its pixels, so it writes their fits in one piece.
 *
 * Both fit the pixels of a window of the grid (all of it, or the core of a tile: the rest are samples only).
 *
 * grid_fast:    pixels whose slices lie wholly on valid data. The taps of each ring
 *               of samples (between two half-supports) are merged per offset into the
 *               weights (sum w, sum w k, sum w k^2, sum w k^3); a work item runs the
 *               same tap loop for eight neighbouring pixels of a row with vector loads,
 *               and closes a scale at the end of its ring with the pre-inverted normal
 *               equations of a complete slice.
 * grid_general: the other pixels (near the edge or near nodata): per sample, missing
 *               taps drop the sample, moments are accumulated and the normal equations
 *               solved per fit.
 *
 * Build options: RELIEF_D, RELIEF_S, RELIEF_SCALE_K (half-supports K_j, increasing), RELIEF_KMAX.
 */
#include "relief_fit.h"

__constant int scale_k[RELIEF_S] = {RELIEF_SCALE_K};

#define NSAMPLES (2 * RELIEF_KMAX + 1)

__kernel void grid_fast(__global const float *height,   /* padded relative heights */
                        __global const float *absnq,    /* RELIEF_D padded grids of |n . q_i| */
                        const int grid_size,            /* cells of one padded grid */
                        __global const int *tap_offset, /* linear offsets, all directions */
                        __global const float4 *tap_weight,
                        __global const int *ring_end,   /* RELIEF_D x RELIEF_S ends in the tap table */
                        __global const float *gain,     /* RELIEF_S x 8: g00 g02 g20 g22 g11 g13 g31 g33 */
                        const int pitch,                /* row length of a padded grid */
                        const int pad_x, const int pad_y,
                        const int col0, const int col1, /* interior columns [col0, col1) */
                        const int row0,                 /* first row of this launch */
                        const float height_offset,
                        const int win_row0, const int win_col0, const int win_nx, /* the fitted window */
                        __global float *fits)           /* (window cells, RELIEF_D, RELIEF_S, 5) */
{
    int col = col0 + 8 * get_global_id(0);
    int row = row0 + get_global_id(1);
    if (col >= col1) /* the group's items past the row's last block */
        return;
    int base = (row + pad_y) * pitch + col + pad_x;
    float8 h0 = LOAD8(height + base);
    int t = 0;
    for (int dir = 0; dir < RELIEF_D; ++dir) {
        __global const float *a = absnq + (size_t)dir * grid_size;
        float8 r0 = 0.0f, r1 = 0.0f, r2 = 0.0f, r3 = 0.0f, e = 0.0f;
        for (int j = 0; j < RELIEF_S; ++j) {
            int end = ring_end[dir * RELIEF_S + j];
            for (; t < end; ++t) {
                const int off = base + tap_offset[t];
                const float4 w = tap_weight[t];
                float8 hv = LOAD8(height + off) - h0;
                r0 += w.x * hv;
                r1 += w.y * hv;
                r2 += w.z * hv;
                r3 += w.w * hv;
                e += w.x * LOAD8(a + off);
            }
            __global const float *g = gain + 8 * j;
            lanes8 u[5];
            u[0].v = g[0] * r0 + g[1] * r2 + h0 + height_offset;
            u[1].v = g[4] * r1 + g[5] * r3;
            u[2].v = g[2] * r0 + g[3] * r2;
            u[3].v = g[6] * r1 + g[7] * r3;
            u[4].v = e * (1.0f / (float)(2 * scale_k[j] + 1));
            for (int lane = 0; lane < 8 && col + lane < col1; ++lane) {
                size_t cell = (size_t)(row - win_row0) * win_nx + col + lane - win_col0;
                __global float *out = fits + (cell * RELIEF_D + dir) * RELIEF_S * 5 + j * 5;
                for (int p = 0; p < 5; ++p)
                    out[p] = u[p].s[lane];
            }
        }
    }
}

__kernel void grid_general(__global const float *height,   /* padded relative heights */
                           __global const float *absnq,    /* RELIEF_D padded grids */
                           __global const float *valid,    /* padded, 1 valid, 0 missing or outside */
                           const int grid_size,
                           __global const int4 *sample_offset,   /* RELIEF_D x NSAMPLES: 4 linear tap offsets */
                           __global const float4 *sample_weight, /* RELIEF_D x NSAMPLES: 4 weights, 0 = unused */
                           __global const int *blocks,     /* blocks of 8 window pixels: row * ceil(win_nx / 8) + col / 8 */
                           const int n_blocks,
                           const int pitch, const int pad_x, const int pad_y,
                           const int win_row0, const int win_col0, const int win_nx, /* the fitted window */
                           const float dt,
                           const float height_offset,
                           __global float *fits)           /* (window cells, RELIEF_D, RELIEF_S, 5) */
{
    int item = get_global_id(0);
    if (item >= n_blocks)
        return;
    int per_row = (win_nx + 7) / 8;
    int win_row = blocks[item] / per_row, win_col = 8 * (blocks[item] % per_row);
    int row = win_row0 + win_row, col = win_col0 + win_col;
    int base = (row + pad_y) * pitch + col + pad_x;
    float8 centre_valid;
    float8 h0 = LOAD8(height + base);
    centre_valid = LOAD8(valid + base);
    for (int dir = 0; dir < RELIEF_D; ++dir) {
        __global const float *a = absnq + (size_t)dir * grid_size + base;
        __global const float *hb = height + base, *vb = valid + base;
        float8 m0 = 0.0f, m1 = 0.0f, m2 = 0.0f, m3 = 0.0f, m4 = 0.0f, m5 = 0.0f, m6 = 0.0f;
        float8 r0 = 0.0f, r1 = 0.0f, r2 = 0.0f, r3 = 0.0f, e = 0.0f, far_pos = 0.0f, far_neg = 0.0f;
        int j = 0;
        for (int step = 0; step <= RELIEF_KMAX; ++step) {
            for (int pass = 0; pass < (step ? 2 : 1); ++pass) {
                int k = pass ? -step : step;
                int s = dir * NSAMPLES + k + RELIEF_KMAX;
                int4 o = sample_offset[s];
                float4 w = sample_weight[s];
                int off[4] = {o.x, o.y, o.z, o.w};
                float wt[4] = {w.x, w.y, w.z, w.w};
                /* a sample is present when all its taps of non-zero weight are valid */
                float8 present = 1.0f, hk = 0.0f, ak = 0.0f;
                for (int tap = 0; tap < 4; ++tap) {
                    if (wt[tap] == 0.0f)
                        continue;
                    present *= LOAD8(vb + off[tap]);
                    hk += wt[tap] * LOAD8(hb + off[tap]);
                    ak += wt[tap] * LOAD8(a + off[tap]);
                }
                float k1 = (float)k, k2 = k1 * k1, k3 = k2 * k1;
                hk = (hk - h0) * present;
                m0 += present;
                m1 += present * k1;
                m2 += present * k2;
                m3 += present * k3;
                m4 += present * (k2 * k2);
                m5 += present * (k3 * k2);
                m6 += present * (k3 * k3);
                r0 += hk;
                r1 += hk * k1;
                r2 += hk * k2;
                r3 += hk * k3;
                e += ak * present;
                /* present is 0 or 1, and |k| grows: the last present sample is the furthest */
                if (k > 0)
                    far_pos = present * k1 + (1.0f - present) * far_pos;
                else if (k < 0)
                    far_neg = present * -k1 + (1.0f - present) * far_neg;
            }
            if (step == scale_k[j]) {
                float8 mm[7] = {m0, m1, m2, m3, m4, m5, m6}, rr[4] = {r0, r1, r2, r3};
                lanes8 u[5];
                float8 uv[5];
                lanes8 ok;
                ok.v = as_float8(fit8(mm, rr, e, far_neg, far_pos, h0 + height_offset, dt, uv)
                                 & (centre_valid != 0.0f));
                for (int p = 0; p < 5; ++p)
                    u[p].v = uv[p];
                for (int lane = 0; lane < 8 && win_col + lane < win_nx; ++lane) {
                    size_t cell = (size_t)win_row * win_nx + win_col + lane;
                    __global float *out = fits + (cell * RELIEF_D + dir) * RELIEF_S * 5 + j * 5;
                    int valid_fit = as_int(ok.s[lane]) != 0;
                    for (int p = 0; p < 5; ++p)
                        out[p] = valid_fit ? u[p].s[lane] : NAN;
                }
                ++j;
            }
        }
    }
}
