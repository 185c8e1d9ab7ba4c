// Inline trilinear transmittance lookup, shared by sampleTransmittance() (shadow.cpp) and the per-vertex
// loop of bakeLighting() (lighting.cpp), which calls it 8.65 million times at the paper's size.
#pragma once
#include "felt.h"
#include "simd.h"

#include <algorithm>
#include <cmath>

namespace felt::detail {

// World -> lattice coordinates in cell-centre units: cell (i, j, K) has its centre at integer (i, j, K).
// A tile's grid (ShadowGrid::offset) takes the whole lattice's coordinates, the same bits as the whole
// run's, and subtracts its offset only from the whole cell numbers (floor), never from a coordinate.
struct LatticeMap {
    // Columns: the lattice coordinates of world x, y and z, i.e. (u.x, v.x, w.x, 0) ... for the axes u,
    // v, w divided by the voxel size; and the world position of the centre of lattice cell (0, 0, 0).
    simd::f4 cx, cy, cz, o4;
    explicit LatticeMap(const ShadowGrid& g)
        : LatticeMap(g.axisU / g.voxel, g.axisV / g.voxel, g.axisW / g.voxel,
                     g.origin + 0.5f * g.voxel * (g.axisU + g.axisV + g.axisW)) {}
    LatticeMap(glm::vec3 u, glm::vec3 v, glm::vec3 w, glm::vec3 origin)
        : cx{u.x, v.x, w.x, 0.0f}, cy{u.y, v.y, w.y, 0.0f}, cz{u.z, v.z, w.z, 0.0f}, o4(simd::load3(origin)) {}
    // Lanes (dot(d, u), dot(d, v), dot(d, w), 0) for d = p - origin, each summed (x + y) + z as glm::dot.
    simd::f4 operator()(simd::f4 p) const {
        const simd::f4 d = p - o4;
        return d[0] * cx + d[1] * cy + d[2] * cz;
    }
    glm::vec3 operator()(glm::vec3 p) const { return simd::xyz((*this)(simd::load3(p))); }
};

// Trilinear filtering of the cell-centre transmittance (paper, Section 3: "transmittance values are
// filtered using trilinear interpolation to remove any patterns aligned with the shadow map").
// Outside the lattice's lateral range there are no fibers (T = 1: the border cells are empty by
// construction); along a column, positions before its stored window are lit (its first cell is empty,
// T = 1) and positions after it see the whole column (its last cell is empty, or dark inside a core):
// clamping K to the window is exact.
//
// Points near the lattice's edges or outside a column's window: clamped taps (rare; kept out of line so
// the fast path below stays small enough to inline into the per-vertex loop).
[[gnu::noinline]] inline float lookupTransmittanceClamped(const ShadowGrid& g, glm::vec3 c) {
    // Clamped first so that float -> int stays defined for far-away points (the clamps below are exact);
    // fmax/fmin, not glm::clamp, so that NaN (a NaN vertex of a model) becomes -1e7, a lit border cell,
    // instead of reaching int(), which is undefined for it.
    for (int k = 0; k < 3; ++k) c[k] = std::fmin(std::fmax(c[k], -1e7f), 1e7f);
    const float fi = std::floor(c.x), fj = std::floor(c.y), fk = std::floor(c.z);
    const float ax = c.x - fi, ay = c.y - fj, az = c.z - fk;
    const int nx = g.dims.x, ny = g.dims.y, ox = g.offset.x, oy = g.offset.y;
    // Lateral clamps: replicating the (empty, T = 1) border cells.
    const int i0 = std::clamp(int(fi) - ox, 0, nx - 1), i1 = std::clamp(int(fi) - ox + 1, 0, nx - 1);
    const int j0 = std::clamp(int(fj) - oy, 0, ny - 1), j1 = std::clamp(int(fj) - oy + 1, 0, ny - 1);
    const int K = int(fk);
    const float* T = g.transmittance.data();
    // T at lattice depth k of a column, clamped to its window (an empty window: lit).
    auto at = [&](int i, int j, int k) {
        const ShadowGrid::Column& col = g.columns[g.column(i, j)];
        return col.lo > col.hi ? 1.0f : T[col.base + std::clamp(k, col.lo, col.hi)];
    };
    float rows[2];
    const int js[2] = {j0, j1};
    for (int r = 0; r < 2; ++r) {
        const float t00 = at(i0, js[r], K), t10 = at(i1, js[r], K);
        const float t01 = at(i0, js[r], K + 1), t11 = at(i1, js[r], K + 1);
        const float a = t00 + ax * (t10 - t00);
        const float bb = t01 + ax * (t11 - t01);
        rows[r] = a + az * (bb - a);
    }
    return rows[0] + ay * (rows[1] - rows[0]);
}

// The fast path, every fiber vertex of the grid's own fibers: all eight taps inside, no clamps. The two
// rows j and j + 1 are filtered together in the lanes of one vector (same operations, same order as
// lookupTransmittanceClamped, so the same bits).
struct TransmittanceLookup {
    LatticeMap m;
    const ShadowGrid* g;
    const float* T;
    const ShadowGrid::Column* col;
    size_t nx;
    simd::f4 fastLo;        // (offset, 0, 0): at or above it the taps are inside (0 for a whole piece)
    simd::f4 fastHi;        // (nx - 1, ny - 1, 1e7, 1e7) + offset: below it the +1 taps in x, y are inside, int(z) defined
    int ox, oy;
    explicit TransmittanceLookup(const ShadowGrid& grid)
        : m(grid), g(&grid), T(grid.transmittance.data()), col(grid.columns.data()), nx(size_t(grid.dims.x)),
          fastLo{float(grid.offset.x), float(grid.offset.y), 0.0f, 0.0f},
          fastHi{float(grid.dims.x - 1 + grid.offset.x), float(grid.dims.y - 1 + grid.offset.y), 1e7f, 1e7f},
          ox(grid.offset.x), oy(grid.offset.y) {}

    [[gnu::always_inline]] float operator()(simd::f4 p) const {
        using namespace simd;
        const f4 c = m(p);
        if (all3((c >= fastLo) & (c < fastHi))) {  // false for NaN too
            const i4 ic = toInt(c);
            const int i = ic[0] - ox, j = ic[1] - oy, K = ic[2];
            const size_t c00 = size_t(i) + nx * size_t(j), c01 = c00 + nx;
            const ShadowGrid::Column &a0 = col[c00], &a1 = col[c00 + 1], &b0 = col[c01], &b1 = col[c01 + 1];
            // K and K + 1 inside all four windows.
            if (K >= std::max(std::max(a0.lo, a1.lo), std::max(b0.lo, b1.lo)) &&
                K < std::min(std::min(a0.hi, a1.hi), std::min(b0.hi, b1.hi))) {
                const f4 a = c - toFloat(ic);  // (ax, ay, az)
                const f4 lo = pairs(T + a0.base + K, T + b0.base + K), hi = pairs(T + a1.base + K, T + b1.base + K);
                const f4 x = lo + a[0] * (hi - lo);                      // along i: (a0, b0, a1, b1)
                const f4 x0 = shuffle<0, 2, 0, 2>(x, x), x1 = shuffle<1, 3, 1, 3>(x, x);
                const f4 r = x0 + a[2] * (x1 - x0);                      // along k: (r0, r1, ...)
                return r[0] + a[1] * (r[1] - r[0]);                      // along j
            }
            // Past all four windows (behind a sculpture's core): each column's last value, filtered along
            // i and j only; the same operations as the clamped path, whose K taps are then equal.
            if (K >= std::max(std::max(a0.hi, a1.hi), std::max(b0.hi, b1.hi)) && a0.lo <= a0.hi && a1.lo <= a1.hi &&
                b0.lo <= b0.hi && b1.lo <= b1.hi) {
                const float ax = c[0] - float(ic[0]), ay = c[1] - float(ic[1]), az = c[2] - float(K);
                float rows[2];
                const float t00[2] = {T[a0.base + a0.hi], T[b0.base + b0.hi]}, t10[2] = {T[a1.base + a1.hi], T[b1.base + b1.hi]};
                for (int r = 0; r < 2; ++r) {
                    const float a = t00[r] + ax * (t10[r] - t00[r]);
                    rows[r] = a + az * (a - a);
                }
                return rows[0] + ay * (rows[1] - rows[0]);
            }
        }
        return lookupTransmittanceClamped(*g, xyz(c));
    }
    float operator()(glm::vec3 p) const { return (*this)(simd::load3(p)); }
};

}  // namespace felt::detail
