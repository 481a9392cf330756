/* Multi-direction, multi-scale cubic fits on a triangle mesh (relief-math.md sections 2-3).
 *
 * One work item per (vertex, direction), directions fastest so that the eight
 * walks of a vertex run side by side over the same triangles. Each walk follows
 * the intersection of the slicing plane with the base mesh from the vertex, both
 * ways, sampling height and normal deviation every dt of arc length; the scales
 * are closed one after another as the walk passes their half-support, so the cost
 * follows the largest scale only.
 *
 * Build options: NDIR, NSCALES, SCALE_K (comma-separated half-supports K_j, increasing),
 * KMAX (= the last of SCALE_K), MAX_STEPS (bound on the triangles one walk visits).
 */
#include "relief_fit.h"

__constant int scale_k[NSCALES] = {SCALE_K};

typedef struct {
    float3 p;   /* base position */
    float h;    /* relief height */
    float nq;   /* detailed normal . plane normal */
    float d;    /* signed distance to the slicing plane */
    int id;     /* vertex index */
} EdgeEnd;

inline EdgeEnd edge_end(__global const float8 *vdata, int id, float3 b, float3 q)
{
    float8 v = vdata[id];
    EdgeEnd e;
    e.p = v.s012;
    e.h = v.s3;
    e.nq = dot(v.s456, q);
    e.d = dot(q, e.p - b);
    e.id = id;
    return e;
}

/* d = 0 counts as positive, so a plane through a vertex still picks one way. */
inline int side_of(float d) { return d >= 0.0f; }

__kernel void mesh_fits(__global const float8 *vdata,   /* x y z h nx ny nz valid */
                        __global const float4 *base_normal,
                        __global const float4 *frame_e1,
                        __global const int4 *tri_v,     /* vertices of each triangle */
                        __global const int4 *tri_n,     /* across edge slot s: 4 * neighbour + its slot, or -1 */
                        __global const int *ring_start, /* CSR of the triangles around each vertex */
                        __global const int *ring_tri,
                        const int first_vertex,
                        const int n_vertices,
                        const float dt,
                        __global float *fits)           /* (n_vertices, NDIR, NSCALES, 5) */
{
    int item = get_global_id(0);
    int v = first_vertex + item / NDIR;
    int dir = item % NDIR;
    if (v >= n_vertices)
        return;
    __global float *out = fits + ((size_t)v * NDIR + dir) * NSCALES * 5;

    float8 vv = vdata[v];
    float3 b = vv.s012, nb = base_normal[v].xyz, e1 = frame_e1[v].xyz;
    float3 e2 = cross(nb, e1);
    float ct, st = sincos(M_PI_F * (float)dir / (float)NDIR, &ct);
    float3 t = ct * e1 + st * e2;
    float3 q = cross(t, nb);
    float h0 = vv.s3;

    /* Start: in the fan around b, the plane leaves each crossed triangle through the
     * edge opposite b; the exit furthest along +t (resp. -t) starts that side's walk. */
    int start_tri[2] = {-1, -1}, start_slot[2] = {0, 0};
    float best[2] = {0.0f, 0.0f};
    if (vv.s7 != 0.0f) {
        for (int r = ring_start[v]; r < ring_start[v + 1]; ++r) {
            int tri = ring_tri[r];
            int4 tv = tri_v[tri];
            int corner = (tv.x == v) ? 0 : ((tv.y == v) ? 1 : 2);
            int slot = (corner + 1) % 3;
            int ia = (slot == 0) ? tv.x : ((slot == 1) ? tv.y : tv.z);
            int ic = (slot == 0) ? tv.y : ((slot == 1) ? tv.z : tv.x);
            float8 va = vdata[ia], vc = vdata[ic];
            if (va.s7 == 0.0f || vc.s7 == 0.0f)
                continue;
            float da = dot(q, va.s012 - b), dc = dot(q, vc.s012 - b);
            if (side_of(da) == side_of(dc))
                continue;
            float s = da / (da - dc);
            float along = dot(mix(va.s012, vc.s012, s) - b, t);
            int side = along > 0.0f ? 0 : 1;
            float score = fabs(along);
            if (score > best[side]) {
                best[side] = score;
                start_tri[side] = tri;
                start_slot[side] = slot;
            }
        }
    }

    float acc[NSCALES][5];
    float nq0 = dot(vv.s456, q);
    for (int j = 0; j < NSCALES; ++j) {
        for (int p = 0; p < 4; ++p)
            acc[j][p] = 0.0f;
        acc[j][4] = fabs(nq0);
    }
    int reach[2] = {0, 0};

    for (int side = 0; side < 2; ++side) {
        float sg = side ? -1.0f : 1.0f;
        float R0 = 0.0f, R1 = 0.0f, R2 = 0.0f, R3 = 0.0f, RE = 0.0f;
        int k = 1, j = 0;
        int tri = start_tri[side];
        if (tri >= 0) {
            int slot = start_slot[side];
            int4 tv = tri_v[tri];
            int ia = (slot == 0) ? tv.x : ((slot == 1) ? tv.y : tv.z);
            int ic = (slot == 0) ? tv.y : ((slot == 1) ? tv.z : tv.x);
            EdgeEnd A = edge_end(vdata, ia, b, q), C = edge_end(vdata, ic, b, q);
            float3 P = b;
            float hP = h0, nqP = nq0, tP = 0.0f;
            for (int step = 0; step < MAX_STEPS; ++step) {
                /* the plane leaves this triangle at the zero of d on edge (A, C) */
                float s = A.d / (A.d - C.d);
                float3 X = mix(A.p, C.p, s);
                float hX = mix(A.h, C.h, s), nqX = mix(A.nq, C.nq, s);
                float L = distance(P, X);
                while (k <= KMAX && (float)k * dt <= tP + L) {
                    float f = L > 0.0f ? ((float)k * dt - tP) / L : 1.0f;
                    float hk = mix(hP, hX, f) - h0;
                    float kk = sg * (float)k;
                    float p1 = hk * kk, p2 = p1 * kk;
                    R0 += hk;
                    R1 += p1;
                    R2 += p2;
                    R3 += p2 * kk;
                    RE += fabs(mix(nqP, nqX, f));
                    if (k == scale_k[j]) {
                        acc[j][0] += R0; acc[j][1] += R1; acc[j][2] += R2; acc[j][3] += R3; acc[j][4] += RE;
                        ++j;
                    }
                    ++k;
                }
                if (k > KMAX)
                    break;
                tP += L;
                P = X;
                hP = hX;
                nqP = nqX;
                /* cross into the neighbour; boundaries and non-manifold edges end the walk */
                int nbr = (slot == 0) ? tri_n[tri].x : ((slot == 1) ? tri_n[tri].y : tri_n[tri].z);
                if (nbr < 0)
                    break;
                tri = nbr >> 2;
                int ns = nbr & 3;
                tv = tri_v[tri];
                int ie = (ns == 0) ? tv.z : ((ns == 1) ? tv.x : tv.y);
                int first = (ns == 0) ? tv.x : ((ns == 1) ? tv.y : tv.z);
                if (first != A.id) { /* shared edge is usually reversed in the neighbour */
                    EdgeEnd tmp = A; A = C; C = tmp;
                }
                EdgeEnd E = edge_end(vdata, ie, b, q);
                if (vdata[ie].s7 == 0.0f)
                    break;
                if (side_of(E.d) == side_of(A.d)) { /* leaves through (C, E), slot ns + 1 */
                    A = C;
                    C = E;
                    slot = (ns + 1) % 3;
                } else {                            /* leaves through (E, A), slot ns + 2 */
                    C = A;
                    A = E;
                    slot = (ns + 2) % 3;
                }
            }
        }
        for (; j < NSCALES; ++j) {
            acc[j][0] += R0; acc[j][1] += R1; acc[j][2] += R2; acc[j][3] += R3; acc[j][4] += RE;
        }
        reach[side] = k - 1;
    }

    for (int j = 0; j < NSCALES; ++j) {
        int kj = scale_k[j];
        int a = min(reach[1], kj), bb = min(reach[0], kj);
        float m[7];
        contiguous_moments(a, bb, m);
        float r[4] = {acc[j][0], acc[j][1], acc[j][2], acc[j][3]};
        write_fit(m, r, acc[j][4], a, bb, h0, dt, out + j * 5);
    }
}
