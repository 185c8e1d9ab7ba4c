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
inline float lookupTransmittance(const ShadowGrid& g, const LatticeMap& m, glm::vec3 p) {
    // Clamped first so that float -> int stays defined for far-away points (the clamps below are exact).
    const glm::vec3 c = glm::clamp(m(p), glm::vec3(-1e7f), glm::vec3(1e7f));
    const float fi = std::floor(c.x), fj = std::floor(c.y), fk = std::floor(c.z);
    const float ax = c.x - fi, ay = c.y - fj, az = c.z - fk;
    const int nx = g.dims.x, ny = g.dims.y, nz = g.dims.z;
    // Lateral clamps: replicating the (empty, T = 1) border cells.
    const int i0 = std::clamp(int(fi), 0, nx - 1), i1 = std::clamp(int(fi) + 1, 0, nx - 1);
    const int j0 = std::clamp(int(fj), 0, ny - 1), j1 = std::clamp(int(fj) + 1, 0, ny - 1);
    const int K = int(fk);
    const float* T = g.transmittance.data();
    const size_t sx = size_t(nx), sxy = size_t(nx) * size_t(ny);
    float rows[2];
    const int js[2] = {j0, j1};
    for (int r = 0; r < 2; ++r) {
        const int off = g.rowOffset[size_t(js[r])];
        const int k0 = std::clamp(K - off, 0, nz - 1), k1 = std::clamp(K + 1 - off, 0, nz - 1);
        const size_t b = size_t(js[r]) * sx;
        const float* t0 = T + b + size_t(k0) * sxy;
        const float* t1 = T + b + size_t(k1) * sxy;
        const float a = t0[i0] + ax * (t0[i1] - t0[i0]);
        const float bb = t1[i0] + ax * (t1[i1] - t1[i0]);
        rows[r] = a + az * (bb - a);
    }
    return rows[0] + ay * (rows[1] - rows[0]);
}

}  // namespace felt::detail
