// Bake the paper's matte lighting into the vertex colours (Eq. 5).
#include "felt.h"

#include "shadow_lookup.h"

namespace felt {

LitFibers bakeLighting(const FiberSet& fibers, const ShadowGrid& grid, const LightSettings& light, const Model* core) {
    LitFibers lit;
    const size_t nv = fibers.vertexCount();
    lit.color.resize(nv);           // BigArray: left untouched here, first touched by the parallel loop
    lit.opacity = fibers.opacity;
    // A grid without extinction (no self-shadowing) has T = 1 everywhere: no lookups needed.
    const bool useGrid = grid.extinction > 0.0f && !grid.transmittance.empty();
    const glm::vec3* P = fibers.positions.data();
    glm::vec3* C = lit.color.data();
    // The trilinear lookup is inlined here (not a call per vertex into shadow.cpp): 8.65 M vertices.
    // Fibers are visited in the grid's fiberOrder (bands of its rows, fiber order within a band): the
    // fiber array runs layer by layer, each layer sweeping the whole grid, so plain index order would miss
    // the cache on most lookups.
    const bool ordered = useGrid && grid.fiberOrder.size() == fibers.fiberCount();
    const uint32_t* order = grid.fiberOrder.data();
    const detail::TransmittanceLookup lookup(grid);
    const uint32_t* start = fibers.fiberStart.data();
    const glm::vec3* strandColor = fibers.color.data();
    parallelFor(0, fibers.fiberCount(), [&, useGrid, ordered, order, start, strandColor, P, C](size_t b, size_t e) {
        using simd::f4;
        const detail::TransmittanceLookup L = lookup;  // by value, like the pointers: the stores cannot alias them
        const f4 ambient = simd::load3(light.ambient), diffuse = simd::load3(light.diffuse);
        for (size_t o = b; o < e; ++o) {
            const size_t f = ordered ? order[o] : o;
            const f4 strand = simd::load3(strandColor[f]);
            const f4 amb = strand * ambient, dif = strand * diffuse;
            for (uint32_t v = start[f]; v < start[f + 1]; ++v) {
                const float T = useGrid ? L(P[v]) : 1.0f;
                // Eq. 5: phi_P = phi_strand * phi_Ambient + phi_strand * Trans(P) * phi_Diffuse
                const f4 c = amb + T * dif;
                C[v] = simd::xyz(c);
            }
        }
    }, 1024);
    if (core) {
        // The core under the felt: the same light, with T looked up just outside the surface (past the
        // core's one-cell bias and half a cell more), so the body does not shadow its own skin.
        lit.coreLight.resize(core->positions.size());
        const float out = 1.5f * grid.voxel;
        parallelFor(0, core->positions.size(), [&](size_t b, size_t e) {
            for (size_t v = b; v < e; ++v) {
                const float T = useGrid ? sampleTransmittance(grid, core->positions[v] + core->normals[v] * out) : 1.0f;
                lit.coreLight[v] = light.ambient + T * light.diffuse;  // Eq. 5, without the colour
            }
        }, 4096);
    }
    return lit;
}

}  // namespace felt
