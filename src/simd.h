// Four floats as one value, for the per-vertex hot loops of the shadow grid (splat, trilinear lookup).
//
// GCC / Clang vector extensions, not ISA intrinsics: the same source builds for any Debian architecture
// (SSE2 on x86-64, NEON on arm64) without -march flags. Every lane does exactly the scalar operation
// in the scalar order (dot products as (x + y) + z, no fused multiply-add), so the results are the
// same bits as the glm code they replace: tests compare against glm, and outputs stay byte-identical.
#pragma once
#include <glm/glm.hpp>

#include <cstdint>
#include <cstring>

namespace felt::simd {

typedef float f4 __attribute__((vector_size(16)));
typedef int32_t i4 __attribute__((vector_size(16)));

inline f4 splat(float x) { return f4{x, x, x, x}; }
inline f4 load3(const glm::vec3& p, float w = 0.0f) { return f4{p.x, p.y, p.z, w}; }
inline glm::vec3 xyz(f4 v) { return {v[0], v[1], v[2]}; }
inline f4 min(f4 a, f4 b) { return b < a ? b : a; }   // glm::min's order, NaN and ties alike
inline f4 max(f4 a, f4 b) { return a < b ? b : a; }   // glm::max's order
inline f4 select(bool c, f4 a, f4 b) { return c ? a : b; }
// x, y and z of a lane mask all set (w ignored).
inline bool all3(i4 m) {
#if defined(__SSE__)
    return (__builtin_ia32_movmskps(f4(m)) & 7) == 7;  // one instruction instead of three lane moves
#else
    return (m[0] & m[1] & m[2]) != 0;
#endif
}
// (a[0], a[1], b[0], b[1]): two adjacent pairs of floats, one 8-byte load each.
inline f4 pairs(const float* a, const float* b) {
    typedef float f2 __attribute__((vector_size(8)));
    f2 x, y;
    std::memcpy(&x, a, sizeof x);
    std::memcpy(&y, b, sizeof y);
    return __builtin_shufflevector(x, y, 0, 1, 2, 3);
}
// Truncation toward zero (floor for the non-negative lattice coordinates it is used on).
inline i4 toInt(f4 v) { return __builtin_convertvector(v, i4); }
inline f4 toFloat(i4 v) { return __builtin_convertvector(v, f4); }
template <int A, int B, int C, int D> inline f4 shuffle(f4 a, f4 b) { return __builtin_shufflevector(a, b, A, B, C, D); }

}  // namespace felt::simd
