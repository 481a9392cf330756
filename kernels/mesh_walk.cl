/* Multi-direction, multi-scale cubic fits on a triangle mesh (docs/math.md sections 2-3).
 *
 * One work item per vertex (all of them, a block of them, or those of a list). Its 2 * RELIEF_D walks
 * (both sides of every slicing plane) run in the 16 lanes of vector registers, in lockstep: each
 * iteration crosses one triangle in every live walk. Each walk follows the intersection of its plane with
 * the base mesh, samples height and normal deviation every dt of arc length, and
 * closes the scales one after another as it passes their half-supports, so the cost
 * follows the largest scale only. Walk w of a vertex is direction w / 2, side w % 2
 * (0: along +t, 1: along -t).
 *
 * Build options: RELIEF_D, RELIEF_S. The half-supports K_j and the bound on the triangles one walk visits are
 * arguments: a program is built once for every scan, whatever its sample counts (a build takes seconds).
 */
#include "relief_fit.h"

#define LANES 16
#define NWALKS (2 * RELIEF_D)
#define NGROUPS ((NWALKS + LANES - 1) / LANES)

typedef float16 vfloat;
typedef int16 vint;
#if defined(__clang__)
/* Without AVX-512, clang warns that 16-wide arguments change the ABI: these helpers are all inlined, so no
 * call crosses an ABI boundary (and a warning in the build log would reach the user as a CompilerWarning). */
#pragma clang diagnostic ignored "-Wpsabi"
#endif

/* Vector helpers written out: PoCL's own vector built-ins are out-of-line calls. */
INLINE int any_lane(vint m)
{
    int8 a = m.lo | m.hi;
    int4 b = a.lo | a.hi;
    int2 c = b.lo | b.hi;
    return (c.x | c.y) < 0;
}

INLINE vfloat vabs(vfloat x) { return as_float16(as_int16(x) & (vint)0x7fffffff); }

INLINE vfloat vsqrt(vfloat x)
{
    return (vfloat)(sqrt1(x.s0), sqrt1(x.s1), sqrt1(x.s2), sqrt1(x.s3), sqrt1(x.s4), sqrt1(x.s5), sqrt1(x.s6),
                    sqrt1(x.s7), sqrt1(x.s8), sqrt1(x.s9), sqrt1(x.sa), sqrt1(x.sb), sqrt1(x.sc), sqrt1(x.sd),
                    sqrt1(x.se), sqrt1(x.sf));
}

#define GATHER(type, p, i)                                                                            \
    ((type)((p)[(i).s0], (p)[(i).s1], (p)[(i).s2], (p)[(i).s3], (p)[(i).s4], (p)[(i).s5], (p)[(i).s6], \
            (p)[(i).s7], (p)[(i).s8], (p)[(i).s9], (p)[(i).sa], (p)[(i).sb], (p)[(i).sc], (p)[(i).sd], \
            (p)[(i).se], (p)[(i).sf]))

INLINE vfloat mask_to_one(vint m) { return as_float16(m & as_int16((vfloat)1.0f)); }

/* An edge end per lane: base position, height, detailed normal . q, distance to the plane. */
typedef struct {
    vfloat x, y, z, h, nq, d;
    vint id;
} Ends;

INLINE Ends load_ends(__global const float *vdata, vint id, vfloat bx, vfloat by, vfloat bz,
                      vfloat qx, vfloat qy, vfloat qz, vfloat *valid)
{
    Ends e;
    vint o = 8 * id;
    e.x = GATHER(vfloat, vdata, o);
    e.y = GATHER(vfloat, vdata + 1, o);
    e.z = GATHER(vfloat, vdata + 2, o);
    e.h = GATHER(vfloat, vdata + 3, o);
    e.nq = GATHER(vfloat, vdata + 4, o) * qx + GATHER(vfloat, vdata + 5, o) * qy + GATHER(vfloat, vdata + 6, o) * qz;
    e.d = qx * (e.x - bx) + qy * (e.y - by) + qz * (e.z - bz);
    e.id = id;
    if (valid)
        *valid = GATHER(vfloat, vdata + 7, o);
    return e;
}

INLINE Ends pick(vint m, Ends a, Ends b) /* a where m is false, b where it is true */
{
    Ends e;
    e.x = m ? b.x : a.x;
    e.y = m ? b.y : a.y;
    e.z = m ? b.z : a.z;
    e.h = m ? b.h : a.h;
    e.nq = m ? b.nq : a.nq;
    e.d = m ? b.d : a.d;
    e.id = m ? b.id : a.id;
    return e;
}

__kernel void mesh_fits(__global const float *vdata,    /* 8 per vertex: x y z h nx ny nz valid */
                        __global const float4 *base_normal,
                        __global const float4 *frame_e1,
                        __global const int *tri_v,      /* 4 per triangle: its vertices, padding */
                        __global const int *tri_n,      /* 4 per triangle: across edge slot s, 4 * neighbour + its slot, or -1 */
                        __global const int *ring_start, /* CSR of the triangles around each vertex */
                        __global const int *ring_tri,
                        __global const float2 *dir_cs,  /* (cos, sin) of each direction */
                        __global const float *gain,     /* RELIEF_S x 8: inverted normal equations of whole slices */
                        __global const int *vertex_list, /* the vertex of each item, or NULL: item i is vertex i */
                        const int first_item,
                        const int n_items,
                        const int out_first,            /* the item whose fits are the first of `fits` */
                        const float dt,
                        __global const int *half_support, /* RELIEF_S half-supports K_j, increasing */
                        const int kmax,                 /* the last of them */
                        const int max_steps,            /* the most triangles one walk crosses */
                        __global float *fits)           /* (items from out_first, RELIEF_D, RELIEF_S, 5) */
{
    const int item = first_item + get_global_id(0);
    if (item >= n_items)
        return;
    int scale_k[RELIEF_S]; /* private: the stores to fits cannot alias them */
    for (int j = 0; j < RELIEF_S; ++j)
        scale_k[j] = half_support[j];
    const int v = vertex_list ? vertex_list[item] : item;
    const float bxs = vdata[8 * v], bys = vdata[8 * v + 1], bzs = vdata[8 * v + 2];
    const float h0 = vdata[8 * v + 3], centre_valid = vdata[8 * v + 7];
    const float3 nb = base_normal[v].xyz, e1 = frame_e1[v].xyz, e2 = cross3(nb, e1);
    const vfloat bx = bxs, by = bys, bz = bzs;
    const vint lane = (vint)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);

    for (int group = 0; group < NGROUPS; ++group) {
        vint walk = LANES * group + lane;
        vint used = walk < NWALKS;
        vint dir = used ? walk >> 1 : 0;
        vint behind = (walk & 1) != 0;
        vfloat sign = behind ? (vfloat)-1.0f : (vfloat)1.0f;
        vfloat ct = GATHER(vfloat, (__global const float *)dir_cs, 2 * dir);
        vfloat st = GATHER(vfloat, (__global const float *)dir_cs + 1, 2 * dir);
        vfloat tx = ct * e1.x + st * e2.x, ty = ct * e1.y + st * e2.y, tz = ct * e1.z + st * e2.z;
        /* q = t x n_B, the slicing plane's normal */
        vfloat qx = ty * nb.z - tz * nb.y, qy = tz * nb.x - tx * nb.z, qz = tx * nb.y - ty * nb.x;
        vfloat nq0 = vdata[8 * v + 4] * qx + vdata[8 * v + 5] * qy + vdata[8 * v + 6] * qz;

        /* Start: in the fan around b, the plane leaves each crossed triangle through the
         * edge opposite b; the exit furthest along this walk's way starts it. */
        vint tri = -1, slot = 0;
        vfloat best = 0.0f;
        if (centre_valid != 0.0f) {
            for (int r = ring_start[v]; r < ring_start[v + 1]; ++r) {
                int t = ring_tri[r];
                int corner = (tri_v[4 * t] == v) ? 0 : ((tri_v[4 * t + 1] == v) ? 1 : 2);
                int s = (corner + 1) % 3;
                int ia = tri_v[4 * t + s], ic = tri_v[4 * t + (s + 1) % 3];
                if (vdata[8 * ia + 7] == 0.0f || vdata[8 * ic + 7] == 0.0f)
                    continue;
                float ax = vdata[8 * ia] - bxs, ay = vdata[8 * ia + 1] - bys, az = vdata[8 * ia + 2] - bzs;
                float cx = vdata[8 * ic] - bxs, cy = vdata[8 * ic + 1] - bys, cz = vdata[8 * ic + 2] - bzs;
                vfloat da = qx * ax + qy * ay + qz * az, dc = qx * cx + qy * cy + qz * cz;
                vint crosses = (da >= 0.0f) != (dc >= 0.0f);
                vfloat f = da / (crosses ? da - dc : (vfloat)1.0f);
                vfloat along = tx * (ax + f * (cx - ax)) + ty * (ay + f * (cy - ay)) + tz * (az + f * (cz - az));
                vfloat score = sign * along;
                vint better = crosses & (score > best) & used;
                best = better ? score : best;
                tri = better ? (vint)t : tri;
                slot = better ? (vint)s : slot;
            }
        }
        vint alive = tri >= 0;
        /* lanes without a walk read the centre vertex: never an index out of bounds,
         * even for a mesh without a single triangle */
        vint ia = (vint)v, ic = (vint)v;
        if (any_lane(alive)) {
            vint t4 = 4 * (alive ? tri : 0);
            ia = alive ? GATHER(vint, tri_v, t4 + slot) : ia;
            ic = alive ? GATHER(vint, tri_v, t4 + (slot + 1) % 3) : ic;
        }
        Ends A = load_ends(vdata, ia, bx, by, bz, qx, qy, qz, 0);
        Ends C = load_ends(vdata, ic, bx, by, bz, qx, qy, qz, 0);

        vfloat acc[RELIEF_S][5];
        for (int j = 0; j < RELIEF_S; ++j) {
            for (int p = 0; p < 4; ++p)
                acc[j][p] = 0.0f;
            acc[j][4] = behind ? (vfloat)0.0f : vabs(nq0); /* the centre sample, counted once */
        }
        vfloat px = bx, py = by, pz = bz, hp = h0, nqp = nq0, tp = 0.0f;
        vfloat r0 = 0.0f, r1 = 0.0f, r2 = 0.0f, r3 = 0.0f, re = 0.0f;
        vint k = 1, j = 0, kj = scale_k[0]; /* next sample, next scale to close and its half-support */

        for (int step = 0; step < max_steps && any_lane(alive); ++step) {
            /* the plane leaves this triangle at the zero of d on edge (A, C) */
            vfloat s = A.d / (alive ? A.d - C.d : (vfloat)1.0f);
            vfloat xx = A.x + s * (C.x - A.x), xy = A.y + s * (C.y - A.y), xz = A.z + s * (C.z - A.z);
            vfloat hx = A.h + s * (C.h - A.h), nqx = A.nq + s * (C.nq - A.nq);
            vfloat lx = xx - px, ly = xy - py, lz = xz - pz;
            vfloat len = vsqrt(lx * lx + ly * ly + lz * lz);
            vfloat end = tp + len;
            vint positive = len > 0.0f;
            vfloat inv_len = 1.0f / (positive ? len : (vfloat)1.0f);
            vint emit = alive & (k <= kmax) & (convert_float16(k) * dt <= end);
            while (any_lane(emit)) {
                vfloat kf = convert_float16(k);
                vfloat f = positive ? (kf * dt - tp) * inv_len : (vfloat)1.0f;
                vfloat on = mask_to_one(emit);
                vfloat hk = (hp + f * (hx - hp) - h0) * on;
                vfloat kk = sign * kf;
                vfloat p1 = hk * kk, p2 = p1 * kk;
                r0 += hk;
                r1 += p1;
                r2 += p2;
                r3 += p2 * kk;
                re += on * vabs(nqp + f * (nqx - nqp));
                vint closing = emit & (k == kj);
                if (any_lane(closing)) {
                    for (int jj = 0; jj < RELIEF_S; ++jj) {
                        vfloat c = mask_to_one(closing & (j == jj));
                        acc[jj][0] += c * r0; acc[jj][1] += c * r1; acc[jj][2] += c * r2;
                        acc[jj][3] += c * r3; acc[jj][4] += c * re;
                    }
                    j -= closing; /* a true mask is -1 */
                    for (int jj = RELIEF_S - 1; jj >= 0; --jj)
                        kj = (j == jj) ? (vint)scale_k[jj] : kj;
                    kj = (j >= RELIEF_S) ? (vint)(kmax + 1) : kj;
                }
                k -= emit;
                emit = alive & (k <= kmax) & (convert_float16(k) * dt <= end);
            }
            tp = end;
            px = xx;
            py = xy;
            pz = xz;
            hp = hx;
            nqp = nqx;
            /* cross into the neighbour; boundaries and non-manifold edges (-1) end the walk */
            vint nbr = GATHER(vint, tri_n, 4 * (alive ? tri : 0) + slot);
            alive &= (k <= kmax) & (nbr >= 0);
            vint next = alive ? nbr >> 2 : 0, ns = alive ? nbr & 3 : 0;
            vint first = GATHER(vint, tri_v, 4 * next + ns);
            vint ie = GATHER(vint, tri_v, 4 * next + (ns + 2) % 3);
            vint swap = first != A.id; /* the shared edge is usually reversed in the neighbour */
            Ends A2 = pick(swap, A, C), C2 = pick(swap, C, A);
            vfloat valid_e;
            Ends E = load_ends(vdata, ie, bx, by, bz, qx, qy, qz, &valid_e);
            alive &= valid_e != 0.0f;
            vint via_c = (E.d >= 0.0f) == (A2.d >= 0.0f); /* leaves through (C, E), else through (E, A) */
            A = pick(via_c, E, C2);
            C = pick(via_c, A2, E);
            slot = (ns + (via_c ? (vint)1 : (vint)2)) % 3;
            tri = alive ? next : tri;
        }
        /* scales not reached by a walk take all its samples */
        for (int jj = 0; jj < RELIEF_S; ++jj) {
            vfloat c = mask_to_one(j <= jj);
            acc[jj][0] += c * r0; acc[jj][1] += c * r1; acc[jj][2] += c * r2; acc[jj][3] += c * r3; acc[jj][4] += c * re;
        }
        lanes16 reach;
        reach.v = convert_float16(k - 1);
        lanes16 sums[RELIEF_S][5];
        for (int jj = 0; jj < RELIEF_S; ++jj)
            for (int p = 0; p < 5; ++p)
                sums[jj][p].v = acc[jj][p];
        for (int l = 0; l + 1 < LANES; l += 2) {
            int d = (LANES * group + l) >> 1;
            if (d >= RELIEF_D)
                break;
            __global float *out = fits + ((size_t)(item - out_first) * RELIEF_D + d) * RELIEF_S * 5;
            for (int jj = 0; jj < RELIEF_S; ++jj) {
                int kj = scale_k[jj];
                int a = min1((int)reach.s[l + 1], kj), b = min1((int)reach.s[l], kj);
                float r[4];
                for (int p = 0; p < 4; ++p)
                    r[p] = sums[jj][p].s[l] + sums[jj][p].s[l + 1];
                float eta = sums[jj][4].s[l] + sums[jj][4].s[l + 1];
                __global float *o = out + jj * 5;
                if (a == kj && b == kj) { /* a whole slice: the normal equations are inverted once */
                    __global const float *g = gain + 8 * jj;
                    o[0] = g[0] * r[0] + g[1] * r[2] + h0;
                    o[1] = g[4] * r[1] + g[5] * r[3];
                    o[2] = g[2] * r[0] + g[3] * r[2];
                    o[3] = g[6] * r[1] + g[7] * r[3];
                    o[4] = eta / (float)(2 * kj + 1);
                } else {
                    float m[7];
                    contiguous_moments(a, b, m);
                    write_fit(m, r, eta, a, b, h0, dt, o);
                }
            }
        }
    }
}
