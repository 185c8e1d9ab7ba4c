// Bake the paper's matte lighting into the vertex colours (Eq. 5).
#include "felt.h"

#include "shadow_lookup.h"

namespace felt {

LitFibers bakeLighting(const FiberSet& fibers, const ShadowGrid& grid, const ShadowSettings& shadow,
                       const LightSettings& light) {
    LitFibers lit;
    const size_t nv = fibers.vertexCount();
    lit.color.resize(nv);           // BigArray: left untouched here, first touched by the parallel loop
    lit.transmittance.resize(nv);
    const bool useGrid = shadow.enabled && !grid.transmittance.empty();
    const detail::LatticeMap map(grid);
    const glm::vec3* P = fibers.positions.data();
    glm::vec4* C = lit.color.data();
    float* Tout = lit.transmittance.data();
    // The trilinear lookup is inlined here (not a call per vertex into shadow.cpp): 8.65 M vertices.
    // Fibers are visited in the grid's band order when it has one (bands of world y, fiber order within
    // a band): the fiber array runs layer by layer, each layer sweeping the whole grid, so plain index
    // order would miss the cache on most lookups.
    const bool ordered = useGrid && grid.fiberOrder.size() == fibers.fiberCount();
    const uint32_t* order = grid.fiberOrder.data();
    parallelFor(0, fibers.fiberCount(), [&](size_t b, size_t e) {
        for (size_t o = b; o < e; ++o) {
            const size_t f = ordered ? order[o] : o;
            const glm::vec3 strand = fibers.color[f];
            const glm::vec3 amb = strand * light.ambient, dif = strand * light.diffuse;
            for (uint32_t v = fibers.fiberStart[f]; v < fibers.fiberStart[f + 1]; ++v) {
                const float T = useGrid ? detail::lookupTransmittance(grid, map, P[v]) : 1.0f;
                // Eq. 5: phi_P = phi_strand * phi_Ambient + phi_strand * Trans(P) * phi_Diffuse
                C[v] = glm::vec4(amb + T * dif, fibers.opacity);
                Tout[v] = T;
            }
        }
    }, 1024);
    return lit;
}

}  // namespace felt
