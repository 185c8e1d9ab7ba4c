// Inline trilinear transmittance lookup, shared by sampleTransmittance() (shadow.cpp) and the per-vertex
// loop of bakeLighting() (lighting.cpp), which calls it 8.65 million times at the paper's size.
#pragma once
#include "felt.h"

#include <algorithm>
#include <cmath>

namespace felt::detail {

// World -> lattice coordinates in cell-centre units: cell (i, j, K) has its centre at integer (i, j, K).
struct LatticeMap {
    glm::vec3 u, v, w;   // axes divided by the voxel size
    glm::vec3 origin;    // world position of the centre of lattice cell (0, 0, 0)
    explicit LatticeMap(const ShadowGrid& g)
        : u(g.axisU / g.voxel), v(g.axisV / g.voxel), w(g.axisW / g.voxel),
          origin(g.origin + 0.5f * g.voxel * (g.axisU + g.axisV + g.axisW)) {}
    glm::vec3 operator()(glm::vec3 p) const {
        const glm::vec3 d = p - origin;
        return {glm::dot(d, u), glm::dot(d, v), glm::dot(d, w)};
    }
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

[[gnu::always_inline]] inline float lookupTransmittance(const ShadowGrid& g, const LatticeMap& m, glm::vec3 p) {
    // Clamped first so that float -> int stays defined for far-away points (the clamps below are exact).
    const glm::vec3 c = glm::clamp(m(p), glm::vec3(-1e7f), glm::vec3(1e7f));
    // Fast path, every fiber vertex of the grid's own fibers: all eight taps inside, no clamps.
    if (c.x >= 0.0f && c.y >= 0.0f && c.z >= 0.0f && c.x < float(g.dims.x - 1) && c.y < float(g.dims.y - 1)) {
        const int i = int(c.x), j = int(c.y), K = int(c.z);
        const int k0 = K - g.rowOffset[size_t(j)], k1 = K - g.rowOffset[size_t(j) + 1];
        if (k0 >= 0 && k1 >= 0 && k0 < g.dims.z - 1 && k1 < g.dims.z - 1) {
            const float ax = c.x - float(i), ay = c.y - float(j), az = c.z - float(K);
            const size_t sI = g.strideI();
            const float* t0 = g.transmittance.data() + g.index(i, j, k0);
            const float* t1 = g.transmittance.data() + g.index(i, j + 1, k1);
            const float a0 = t0[0] + ax * (t0[sI] - t0[0]), b0 = t0[1] + ax * (t0[sI + 1] - t0[1]);
            const float a1 = t1[0] + ax * (t1[sI] - t1[0]), b1 = t1[1] + ax * (t1[sI + 1] - t1[1]);
            const float r0 = a0 + az * (b0 - a0), r1 = a1 + az * (b1 - a1);
            return r0 + ay * (r1 - r0);
        }
    }
    return lookupTransmittanceClamped(g, c);
}

}  // namespace felt::detail
