/* The features of kernels/relief_features.h per cubic, for tests/test_features.py (against pvrelief.features).
 * Built with the header inlined and combine.cl's build options (RELIEF_LANES, the feature constants). */
#include "relief_features.h"

/* 16 floats per cubic; the same cubic in every lane. */
__kernel void relief_cubic_features_kernel(__global const float *fits, /* (m, 5) */
                                           __global const float *half_support, /* (m,) */
                                           __global float *out, const int m)
{
    const int k = get_global_id(0);
    if (k >= m)
        return;
    __global const float *fit = fits + (size_t)k * 5;
    /* the same cubic in every lane */
    const relief_cubic f = relief_cubic_features(fit[0], fit[1], fit[2], fit[3], fit[4], half_support[k], 1.0f);
    __global float *o = out + (size_t)k * 16;
    o[0] = (float)f.kind.s0;
    o[1] = f.d_convex.s0;
    o[2] = f.d_concave.s0;
    o[3] = f.d_inflection.s0;
    o[4] = f.d_feature.s0;
    o[5] = f.m_convex.s0;
    o[6] = f.m_inflection.s0;
    o[7] = f.m_concave.s0;
    o[8] = f.spread.s0;
    o[9] = f.kappa0.s0;
    o[10] = f.kappa_feature.s0;
    o[11] = f.visibility.s0;
    o[12] = f.w_free.s0;
    o[13] = f.w_membership.s0;
    o[14] = f.w_feature.s0;
    o[15] = f.w_inflection.s0;
}
