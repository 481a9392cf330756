/* Small math primitives, always inlined.
 *
 * PoCL's CPU device links OpenCL built-ins such as dot, mix, fma, vload8 and
 * vstore8 from a shared library: each use is a function call that blocks inlining
 * and vectorisation in hot loops. These replacements compile to plain instructions
 * (clang's __builtin_sqrtf is the hardware instruction).
 */
#ifndef RELIEF_MATH_H
#define RELIEF_MATH_H

#define INLINE static inline __attribute__((always_inline))

INLINE float3 cross3(float3 a, float3 b)
{
    return (float3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

INLINE float sqrt1(float x) { return __builtin_sqrtf(x); }
INLINE int min1(int a, int b) { return a < b ? a : b; }
INLINE int max1(int a, int b) { return a > b ? a : b; }

/* Unaligned 8-wide loads (the hardware's unaligned vector load) and lane access. */
typedef float float8_unaligned __attribute__((ext_vector_type(8), aligned(4)));
#define LOAD8(pointer) (*(__global const float8_unaligned *)(pointer))
typedef union {
    float8 v;
    float s[8];
} lanes8;
typedef union {
    float16 v;
    float s[16];
} lanes16;

#endif
