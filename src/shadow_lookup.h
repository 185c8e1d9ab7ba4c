// Inline trilinear transmittance lookup, shared by sampleTransmittance() (shadow.cpp) and the per-vertex
// loop of bakeLighting() (lighting.cpp), which calls it 8.65 million times at the paper's size.
#pragma once
#include "felt.h"
#include "simd.h"

#include <algorithm>
#include <cmath>

namespace felt::detail {

// World -> lattice coordinates in cell-centre units: cell (i, j, K) has its centre at integer (i, j, K).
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
// construction); along a column, positions before a row's stored window are lit (its first cell is empty,
// T = 1) and positions after it see the whole column (its last cell is empty): clamping k is exact.
//
// Points near the lattice's edges or outside a row's window: clamped taps (rare; kept out of line so the
// fast path below stays small enough to inline into the per-vertex loop).
[[gnu::noinline]] inline float lookupTransmittanceClamped(const ShadowGrid& g, glm::vec3 c) {
    // Clamped first so that float -> int stays defined for far-away points (the clamps below are exact).
    c = glm::clamp(c, glm::vec3(-1e7f), glm::vec3(1e7f));
    const float fi = std::floor(c.x), fj = std::floor(c.y), fk = std::floor(c.z);
    const float ax = c.x - fi, ay = c.y - fj, az = c.z - fk;
    const int nx = g.dims.x, ny = g.dims.y, nz = g.dims.z;
    // Lateral clamps: replicating the (empty, T = 1) border cells.
    const int i0 = std::clamp(int(fi), 0, nx - 1), i1 = std::clamp(int(fi) + 1, 0, nx - 1);
    const int j0 = std::clamp(int(fj), 0, ny - 1), j1 = std::clamp(int(fj) + 1, 0, ny - 1);
    const int K = int(fk);
    const float* T = g.transmittance.data();
    float rows[2];
    const int js[2] = {j0, j1};
    for (int r = 0; r < 2; ++r) {
        const int off = g.rowOffset[size_t(js[r])];
        const int k0 = std::clamp(K - off, 0, nz - 1), k1 = std::clamp(K + 1 - off, 0, nz - 1);
        const float* t00 = T + g.index(i0, js[r], k0);
        const float* t10 = T + g.index(i1, js[r], k0);
        const float* t01 = T + g.index(i0, js[r], k1);
        const float* t11 = T + g.index(i1, js[r], k1);
        const float a = *t00 + ax * (*t10 - *t00);
        const float bb = *t01 + ax * (*t11 - *t01);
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
    const int32_t* off;
    size_t sI, sJ;
    int lastK;              // dims.z - 1: k0 and k1 must be below it (k + 1 is a tap)
    simd::f4 fastHi;        // (nx - 1, ny - 1, 1e7, 1e7): below it the +1 taps in x, y are inside, int(z) defined
    explicit TransmittanceLookup(const ShadowGrid& grid)
        : m(grid), g(&grid), T(grid.transmittance.data()), off(grid.rowOffset.data()), sI(grid.strideI()),
          sJ(grid.strideJ()), lastK(grid.dims.z - 1),
          fastHi{float(grid.dims.x - 1), float(grid.dims.y - 1), 1e7f, 1e7f} {}

    [[gnu::always_inline]] float operator()(simd::f4 p) const {
        using namespace simd;
        const f4 c = m(p);
        if (all3((c >= splat(0.0f)) & (c < fastHi))) {  // false for NaN too
            const i4 ic = toInt(c);
            const int i = ic[0], j = ic[1], K = ic[2];
            const int k0 = K - off[j], k1 = K - off[j + 1];
            if ((k0 | k1) >= 0 && k0 < lastK && k1 < lastK) {
                const f4 a = c - toFloat(ic);  // (ax, ay, az)
                const float* t0 = T + ShadowGrid::index(sI, sJ, i, j, k0);
                const float* t1 = T + ShadowGrid::index(sI, sJ, i, j + 1, k1);
                const f4 lo = pairs(t0, t1), hi = pairs(t0 + sI, t1 + sI);  // (t[k], t[k + 1]) of both rows
                const f4 x = lo + a[0] * (hi - lo);                      // along i: (a0, b0, a1, b1)
                const f4 x0 = shuffle<0, 2, 0, 2>(x, x), x1 = shuffle<1, 3, 1, 3>(x, x);
                const f4 r = x0 + a[2] * (x1 - x0);                      // along k: (r0, r1, ...)
                return r[0] + a[1] * (r[1] - r[0]);                      // along j
            }
        }
        return lookupTransmittanceClamped(*g, xyz(c));
    }
    float operator()(glm::vec3 p) const { return (*this)(simd::load3(p)); }
};

}  // namespace felt::detail
