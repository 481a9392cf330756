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

INLINE EdgeEnd edge_end(__global const float8 *vdata, int id, float3 b, float3 q)
{
    float8 v = vdata[id];
    EdgeEnd e;
    e.p = v.s012;
    e.h = v.s3;
    e.nq = dot3(v.s456, q);
    e.d = dot3(q, e.p - b);
    e.id = id;
    return e;
}

/* d = 0 counts as positive, so a plane through a vertex still picks one way. */
INLINE int side_of(float d) { return d >= 0.0f; }

/* One side of a slice: the walk's position on the mesh and its running sums. */
typedef struct {
    EdgeEnd A, C;     /* the edge through which the plane leaves the current triangle */
    float3 P;         /* last edge point passed, at arc length tP */
    float hP, nqP, tP;
    float sign;       /* +1 along +t, -1 along -t */
    int tri, slot;    /* current triangle and the slot of its exit edge */
    int k, j;         /* next sample, next scale to close */
    int alive;
    float R0, R1, R2, R3, RE;
} Walk;

INLINE void walk_start(Walk *w, __global const float8 *vdata, __global const int *tri_v, int tri, int slot,
                       float sign, float3 b, float3 q, float h0, float nq0)
{
    w->sign = sign;
    w->tri = tri;
    w->slot = slot;
    w->k = 1;
    w->j = 0;
    w->alive = tri >= 0;
    w->R0 = w->R1 = w->R2 = w->R3 = w->RE = 0.0f;
    w->P = b;
    w->hP = h0;
    w->nqP = nq0;
    w->tP = 0.0f;
    if (w->alive) {
        w->A = edge_end(vdata, tri_v[4 * tri + slot], b, q);
        w->C = edge_end(vdata, tri_v[4 * tri + (slot + 1) % 3], b, q);
    }
}

/* Cross one triangle: sample the segment to the exit point, then step into the neighbour. */
INLINE void walk_step(Walk *w, float acc[NSCALES][5], __global const float8 *vdata,
                      __global const int *tri_v, __global const int *tri_n, float3 b, float3 q,
                      float h0, float dt)
{
    if (!w->alive)
        return;
    EdgeEnd A = w->A, C = w->C;
    float s = A.d / (A.d - C.d);
    float3 X = lerp3(A.p, C.p, s);
    float hX = lerp1(A.h, C.h, s), nqX = lerp1(A.nq, C.nq, s);
    float3 seg = X - w->P;
    float L = sqrt1(dot3(seg, seg));
    float end = w->tP + L, inv_L = L > 0.0f ? 1.0f / L : 0.0f;
    while (w->k <= KMAX && (float)w->k * dt <= end) {
        float f = L > 0.0f ? ((float)w->k * dt - w->tP) * inv_L : 1.0f;
        float hk = lerp1(w->hP, hX, f) - h0;
        float kk = w->sign * (float)w->k;
        float p1 = hk * kk, p2 = p1 * kk;
        w->R0 += hk;
        w->R1 += p1;
        w->R2 += p2;
        w->R3 += p2 * kk;
        w->RE += abs1(lerp1(w->nqP, nqX, f));
        if (w->k == scale_k[w->j]) {
            int j = w->j++;
            acc[j][0] += w->R0; acc[j][1] += w->R1; acc[j][2] += w->R2; acc[j][3] += w->R3; acc[j][4] += w->RE;
        }
        ++w->k;
    }
    w->tP = end;
    w->P = X;
    w->hP = hX;
    w->nqP = nqX;
    /* boundaries and non-manifold edges (-1) end the walk */
    int nbr = tri_n[4 * w->tri + w->slot];
    if (w->k > KMAX || nbr < 0) {
        w->alive = 0;
        return;
    }
    int tri = nbr >> 2, ns = nbr & 3;
    int first = tri_v[4 * tri + ns], ie = tri_v[4 * tri + (ns + 2) % 3];
    if (first != A.id) { /* the shared edge is usually reversed in the neighbour */
        EdgeEnd t = A; A = C; C = t;
    }
    EdgeEnd E = edge_end(vdata, ie, b, q);
    w->alive = vdata[ie].s7 != 0.0f;
    int via_c = side_of(E.d) == side_of(A.d); /* leaves through (C, E), else through (E, A) */
    w->A = via_c ? C : E;
    w->C = via_c ? E : A;
    w->slot = (ns + (via_c ? 1 : 2)) % 3;
    w->tri = tri;
}

INLINE int walk_finish(Walk *w, float acc[NSCALES][5])
{
    for (int j = w->j; j < NSCALES; ++j) {
        acc[j][0] += w->R0; acc[j][1] += w->R1; acc[j][2] += w->R2; acc[j][3] += w->R3; acc[j][4] += w->RE;
    }
    return w->k - 1;
}

__kernel void mesh_fits(__global const float8 *vdata,   /* x y z h nx ny nz valid */
                        __global const float4 *base_normal,
                        __global const float4 *frame_e1,
                        __global const int *tri_v,      /* 4 per triangle: its vertices, padding */
                        __global const int *tri_n,      /* 4 per triangle: across edge slot s, 4 * neighbour + its slot, or -1 */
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
    float3 e2 = cross3(nb, e1);
    float ct, st = sincos(M_PI_F * (float)dir / (float)NDIR, &ct);
    float3 t = ct * e1 + st * e2;
    float3 q = cross3(t, nb);
    float h0 = vv.s3;

    /* Start: in the fan around b, the plane leaves each crossed triangle through the
     * edge opposite b; the exit furthest along +t (resp. -t) starts that side's walk. */
    int start_tri[2] = {-1, -1}, start_slot[2] = {0, 0};
    float best[2] = {0.0f, 0.0f};
    if (vv.s7 != 0.0f) {
        for (int r = ring_start[v]; r < ring_start[v + 1]; ++r) {
            int tri = ring_tri[r];
            int corner = (tri_v[4 * tri] == v) ? 0 : ((tri_v[4 * tri + 1] == v) ? 1 : 2);
            int slot = (corner + 1) % 3;
            float8 va = vdata[tri_v[4 * tri + slot]], vc = vdata[tri_v[4 * tri + (slot + 1) % 3]];
            if (va.s7 == 0.0f || vc.s7 == 0.0f)
                continue;
            float da = dot3(q, va.s012 - b), dc = dot3(q, vc.s012 - b);
            if (side_of(da) == side_of(dc))
                continue;
            float along = dot3(lerp3(va.s012, vc.s012, da / (da - dc)) - b, t);
            int side = along > 0.0f ? 0 : 1;
            if (abs1(along) > best[side]) {
                best[side] = abs1(along);
                start_tri[side] = tri;
                start_slot[side] = slot;
            }
        }
    }

    float acc[NSCALES][5];
    float nq0 = dot3(vv.s456, q);
    for (int j = 0; j < NSCALES; ++j) {
        for (int p = 0; p < 4; ++p)
            acc[j][p] = 0.0f;
        acc[j][4] = abs1(nq0);
    }
    /* both sides advance in the same loop: two independent dependency chains keep
     * the core busy while one waits on its loads and divisions */
    Walk ahead, behind;
    walk_start(&ahead, vdata, tri_v, start_tri[0], start_slot[0], 1.0f, b, q, h0, nq0);
    walk_start(&behind, vdata, tri_v, start_tri[1], start_slot[1], -1.0f, b, q, h0, nq0);
    for (int step = 0; step < MAX_STEPS && (ahead.alive || behind.alive); ++step) {
        walk_step(&ahead, acc, vdata, tri_v, tri_n, b, q, h0, dt);
        walk_step(&behind, acc, vdata, tri_v, tri_n, b, q, h0, dt);
    }
    int reach_pos = walk_finish(&ahead, acc), reach_neg = walk_finish(&behind, acc);

    for (int j = 0; j < NSCALES; ++j) {
        int kj = scale_k[j];
        int a = min1(reach_neg, kj), bb = min1(reach_pos, kj);
        float m[7];
        contiguous_moments(a, bb, m);
        float r[4] = {acc[j][0], acc[j][1], acc[j][2], acc[j][3]};
        write_fit(m, r, acc[j][4], a, bb, h0, dt, out + j * 5);
    }
}
