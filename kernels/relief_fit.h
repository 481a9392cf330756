/* Least-squares cubic fit of one slice from its moments (docs/math.md section 3).
 *
 * Samples sit at t_k = k * dt with integer k; missing samples are allowed. The
 * moments are accumulated in units of k and solved in the normalised variable
 * x = k / kn, kn the furthest sample present (the half-support when the slice is
 * complete), so the 4x4 normal equations stay well conditioned in float32.
 */
#ifndef RELIEF_FIT_H
#define RELIEF_FIT_H

#include "relief_math.h"

/* Power sums S_p(n) = sum_{k=1..n} k^p for p = 0..6 (Faulhaber). */
INLINE void power_sums(float n, float s[7])
{
    float n1 = n + 1.0f, n2 = 2.0f * n + 1.0f, nn = n * n1;
    s[0] = n;
    s[1] = 0.5f * nn;
    s[2] = nn * n2 / 6.0f;
    s[3] = s[1] * s[1];
    s[4] = nn * n2 * (3.0f * nn - 1.0f) / 30.0f;
    s[5] = nn * nn * (2.0f * nn - 1.0f) / 12.0f;
    s[6] = nn * n2 * (3.0f * nn * nn - 3.0f * nn + 1.0f) / 42.0f;
}

/* Moments sum_k k^p over the contiguous samples k = -a..b (k = 0 included). */
INLINE void contiguous_moments(int a, int b, float m[7])
{
    float sa[7], sb[7];
    power_sums((float)a, sa);
    power_sums((float)b, sb);
    for (int p = 0; p < 7; ++p)
        m[p] = sb[p] + ((p & 1) ? -sa[p] : sa[p]);
    m[0] += 1.0f;
}

/* Solve A c = r, A[i][j] = m[i + j], by Cholesky; returns 0 when (nearly) singular. */
INLINE int solve_normal4(const float m[7], const float r[4], float c[4])
{
    float L[4][4];
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j <= i; ++j) {
            float s = m[i + j];
            for (int k = 0; k < j; ++k)
                s -= L[i][k] * L[j][k];
            if (i == j) {
                if (!(s > 1e-6f * m[2 * i]))
                    return 0;
                L[i][i] = sqrt1(s);
            } else {
                L[i][j] = s / L[j][j];
            }
        }
    }
    float y[4];
    for (int i = 0; i < 4; ++i) {
        float s = r[i];
        for (int k = 0; k < i; ++k)
            s -= L[i][k] * y[k];
        y[i] = s / L[i][i];
    }
    for (int i = 3; i >= 0; --i) {
        float s = y[i];
        for (int k = i + 1; k < 4; ++k)
            s -= L[k][i] * c[k];
        c[i] = s / L[i][i];
    }
    return 1;
}

/* Fit from k-unit moments m[7], r[4] (heights relative to h0), eta sum and the
 * furthest samples a (t < 0 side) and b (t > 0 side); writes u0..u3, eta.
 * Invalid fits (fewer than 4 samples, one side reaching less than half as far as
 * the other, singular) are five NaN: a lopsided slice would be extrapolated over
 * its missing side (false horizons and features along borders and holes). */
INLINE void write_fit(const float mk[7], const float rk[4], float eta_sum, int a, int b,
                      float h0, float dt, __global float *out)
{
    int n = (int)(mk[0] + 0.5f);
    float c[4];
    if (a >= 1 && b >= 1 && 2 * min1(a, b) >= max1(a, b) && n >= 4) {
        float kn = (float)max1(a, b), inv = 1.0f / kn;
        float m[7], r[4], scale = 1.0f;
        for (int p = 0; p < 7; ++p) {
            m[p] = mk[p] * scale;
            if (p < 4)
                r[p] = rk[p] * scale;
            scale *= inv;
        }
        if (solve_normal4(m, r, c)) {
            float len = 1.0f / (kn * dt), f = 1.0f;
            for (int p = 0; p < 4; ++p) {
                out[p] = c[p] * f + (p == 0 ? h0 : 0.0f);
                f *= len;
            }
            out[4] = eta_sum / mk[0];
            return;
        }
    }
    for (int p = 0; p < 5; ++p)
        out[p] = NAN;
}

/* solve_normal4 for 8 systems at once (the lanes of a block of grid cells): the same operations in the same
 * order, lane by lane, so each lane's c is what solve_normal4 gives it. Returns the lanes that solved (-1);
 * the others' c is undefined. */
INLINE int8 solve_normal4_8(const float8 m[7], const float8 r[4], float8 c[4])
{
    float8 L[4][4];
    int8 ok = (int8)(-1);
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j <= i; ++j) {
            float8 s = m[i + j];
            for (int k = 0; k < j; ++k)
                s -= L[i][k] * L[j][k];
            if (i == j) {
                ok &= s > 1e-6f * m[2 * i];
                lanes8 root;
                root.v = s > 0.0f ? s : (float8)(1.0f); /* a failed lane: anything finite */
                for (int lane = 0; lane < 8; ++lane)
                    root.s[lane] = sqrt1(root.s[lane]);
                L[i][i] = root.v;
            } else {
                L[i][j] = s / L[j][j];
            }
        }
    }
    float8 y[4];
    for (int i = 0; i < 4; ++i) {
        float8 s = r[i];
        for (int k = 0; k < i; ++k)
            s -= L[i][k] * y[k];
        y[i] = s / L[i][i];
    }
    for (int i = 3; i >= 0; --i) {
        float8 s = y[i];
        for (int k = i + 1; k < 4; ++k)
            s -= L[k][i] * c[k];
        c[i] = s / L[i][i];
    }
    return ok;
}

/* write_fit's u0..u3 and eta for 8 slices at once: u[5] and the lanes whose fit is valid (-1). a and b are
 * the furthest samples present (whole numbers, as floats). */
INLINE int8 fit8(const float8 mk[7], const float8 rk[4], float8 eta_sum, float8 a, float8 b, float8 h0,
                 float dt, float8 u[5])
{
    float8 near = a < b ? a : b, far = a < b ? b : a; /* not fmin / fmax: library calls on PoCL */
    int8 ok = (a >= 1.0f) & (b >= 1.0f) & (2.0f * near >= far) & (mk[0] + 0.5f >= 4.0f);
    float8 kn = ok ? far : (float8)(1.0f), inv = 1.0f / kn;
    float8 m[7], r[4], scale = 1.0f;
    for (int p = 0; p < 7; ++p) {
        m[p] = mk[p] * scale;
        if (p < 4)
            r[p] = rk[p] * scale;
        scale *= inv;
    }
    float8 c[4];
    ok &= solve_normal4_8(m, r, c);
    float8 len = 1.0f / (kn * dt), f = 1.0f;
    for (int p = 0; p < 4; ++p) {
        u[p] = c[p] * f + (p == 0 ? h0 : (float8)(0.0f));
        f *= len;
    }
    u[4] = eta_sum / mk[0];
    return ok;
}

#endif
