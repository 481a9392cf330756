/* The lit-sphere styles shaded on OpenCL: a height field seen from above per pixel (pvrelief/shading/topdown.py),
 * a raster per cell (pvrelief/shading/cells.py, CellShader.picture). Their NumPy code is the reference.
 *
 * Both shade the vertex terms of glsl/relief_vs_impl.glsl as glsl/relief_shade.glsl does for the lit-sphere
 * styles (relief_shade below): the four lit-spheres, stacked in one 12-channel texture and looked up bilinearly,
 * blended by the weighted memberships, then radiance scaling and accessibility where the style has them.
 *
 * Terms: (points, n_terms) float32, the normal in 0-2 and the weights in 3-5, then where the style and the data
 * have them exp(-sigma), the accessibility factor and the valid flag: their channels, or -1. Both kernels take
 * the terms, their channels and the texture first (pvrelief.shading.cells.run_litsphere_kernel). No build
 * options: one program for every style, built while the analysis runs.
 */

#define MAX_TERMS 9

/* The colour of one point's terms, in [0, 1]. */
static float3 relief_shade(const float *value, const int exp_channel, const int access_channel,
                           __global const float *texture, const int tex_w, const int tex_h)
{
    /* reliefLitSphere: the texel at 0.5 + 0.5 n.xy, the rim's in the direction of n.xy for normals facing away */
    float3 n = (float3)(value[0], value[1], value[2]);
    n = n / fmax(length(n), 1e-30f);
    if (n.z < 0.0f) {
        const float r = length(n.xy);
        n.xy = r > 1e-6f ? n.xy / fmax(r, 1e-6f) : (float2)(0.0f, -1.0f);
    }
    const float x = clamp((0.5f + 0.5f * n.x) * tex_w - 0.5f, 0.0f, (float)(tex_w - 1));
    const float y = clamp((tex_h - 1) - ((0.5f + 0.5f * n.y) * tex_h - 0.5f), 0.0f, (float)(tex_h - 1));
    /* clamped as integers too: a NaN term (no data) reads the texture's corner, never beyond it */
    const int x0 = clamp((int)floor(x), 0, tex_w - 2), y0 = clamp((int)floor(y), 0, tex_h - 2);
    const float fx = x - x0, fy = y - y0;
    __global const float *t00 = texture + ((size_t)y0 * tex_w + x0) * 12;
    __global const float *t01 = t00 + 12, *t10 = t00 + (size_t)tex_w * 12, *t11 = t10 + 12;
    float texel[12];
    for (int k = 0; k < 12; ++k) {
        const float top = t00[k] * (1.0f - fx) + t01[k] * fx;
        const float bottom = t10[k] * (1.0f - fx) + t11[k] * fx;
        texel[k] = top * (1.0f - fy) + bottom * fy;
    }
    const float rest = 1.0f - (value[3] + value[4] + value[5]);
    float3 color = rest * (float3)(texel[9], texel[10], texel[11]);
    for (int k = 0; k < 3; ++k)
        color += value[3 + k] * (float3)(texel[3 * k], texel[3 * k + 1], texel[3 * k + 2]);
    if (exp_channel >= 0) { /* reliefRadianceScaling: the warp of Vergne et al. 2010 on the luminance */
        const float e = value[exp_channel], alpha = 0.1f;
        const float intensity = clamp(dot(color, (float3)(0.2126f, 0.7152f, 0.0722f)), 0.0f, 1.0f);
        const float scale = (alpha * e + intensity * (1.0f - alpha - alpha * e))
                            / (alpha + intensity * (e - alpha - alpha * e));
        color = clamp(color * scale, 0.0f, 1.0f);
    }
    if (access_channel >= 0) /* reliefOcclude, the lit-spheres' colour its ambient */
        color = fmax(color - (1.0f - value[access_channel]) * color, 0.0f);
    return clamp(color, 0.0f, 1.0f);
}

static void put_rgb(__global uchar *out, const float3 color)
{
    out[0] = (uchar)rint(color.x * 255.0f);
    out[1] = (uchar)rint(color.y * 255.0f);
    out[2] = (uchar)rint(color.z * 255.0f);
}

/* A height field seen from above: one work item per pixel of the picture. Each pixel interpolates the terms
 * linearly over the grid cell's triangle that holds it, as the rasteriser does; the background beyond the grid
 * and in holes. */
__kernel void top_down(__global const float *terms,
                       const int n_terms,               /* channels of terms, at most MAX_TERMS */
                       const int exp_channel, const int access_channel, const int valid_channel,
                       __global const float *texture,   /* (tex_h, tex_w, 12), quantised */
                       const int tex_w, const int tex_h,
                       const int nx,                    /* grid columns */
                       __global const int *col_cell,    /* per pixel column: the cell's first grid column, -1 beyond */
                       __global const float *col_frac,  /* and the place in it, [0, 1] */
                       __global const int *row_cell,    /* per pixel row: the cell's first grid row */
                       __global const float *row_frac,
                       const uchar back_r, const uchar back_g, const uchar back_b,
                       const int channels,              /* 3, or 4 with an alpha channel */
                       const int cols, const int rows,  /* the picture's size */
                       __global uchar *picture)         /* (rows, cols, channels) */
{
    const int col = get_global_id(0), row = get_global_id(1);
    if (col >= cols || row >= rows) /* the group's items past the picture's edge */
        return;
    __global uchar *out = picture + ((size_t)row * cols + col) * channels;
    if (col_cell[col] < 0 || row_cell[row] < 0) { /* beyond the grid: the background */
        out[0] = back_r; out[1] = back_g; out[2] = back_b;
        if (channels == 4)
            out[3] = 0;
        return;
    }
    const float t = col_frac[col], s = row_frac[row];
    const size_t a = (size_t)row_cell[row] * nx + col_cell[col];
    /* the cell's triangles (a, b, c) where t >= s and (a, c, d) where t < s: a + u (p - a) + v (c - p) */
    const int lower = t >= s;
    const float u = lower ? t : s, v = lower ? s : t;
    const size_t p = lower ? a + 1 : a + nx, c = a + nx + 1;
    __global const float *ta = terms + a * n_terms, *tp = terms + p * n_terms, *tc = terms + c * n_terms;
    if (valid_channel >= 0 && !(fmin(fmin(ta[valid_channel], tp[valid_channel]), tc[valid_channel]) > 0.0f)) {
        out[0] = back_r; out[1] = back_g; out[2] = back_b; /* a hole: a corner without data */
        if (channels == 4)
            out[3] = 0;
        return;
    }
    float value[MAX_TERMS];
    for (int k = 0; k < n_terms && k < MAX_TERMS; ++k)
        value[k] = ta[k] + u * (tp[k] - ta[k]) + v * (tc[k] - tp[k]);
    put_rgb(out, relief_shade(value, exp_channel, access_channel, texture, tex_w, tex_h));
    if (channels == 4)
        out[3] = 255;
}

/* A raster shaded per cell: one work item per cell, its own terms. */
__kernel void cells(__global const float *terms,
                    const int n_terms,
                    const int exp_channel, const int access_channel,
                    __global const float *texture,
                    const int tex_w, const int tex_h,
                    const int n,                        /* cells */
                    __global uchar *rgb)                /* (cells, 3) */
{
    const size_t cell = get_global_id(0);
    if (cell >= (size_t)n)
        return;
    float value[MAX_TERMS];
    for (int k = 0; k < n_terms && k < MAX_TERMS; ++k)
        value[k] = terms[cell * n_terms + k];
    put_rgb(rgb + cell * 3, relief_shade(value, exp_channel, access_channel, texture, tex_w, tex_h));
}
