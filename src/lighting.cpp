// Bake the paper's matte lighting into the vertex colours (Eq. 5).
#include "felt.h"

namespace felt {

LitFibers bakeLighting(const FiberSet& fibers, const ShadowGrid& grid, const ShadowSettings& shadow,
                       const LightSettings& light) {
    LitFibers lit;
    const size_t nv = fibers.vertexCount();
    lit.color.resize(nv);
    lit.transmittance.resize(nv);
    parallelFor(0, fibers.fiberCount(), [&](size_t b, size_t e) {
        for (size_t f = b; f < e; ++f) {
            const glm::vec3 strand = fibers.color[f];
            for (uint32_t v = fibers.fiberStart[f]; v < fibers.fiberStart[f + 1]; ++v) {
                const float T = shadow.enabled ? sampleTransmittance(grid, fibers.positions[v]) : 1.0f;
                // Eq. 5: phi_P = phi_strand * phi_Ambient + phi_strand * Trans(P) * phi_Diffuse
                const glm::vec3 c = strand * light.ambient + strand * T * light.diffuse;
                lit.color[v] = glm::vec4(c, fibers.opacity);
                lit.transmittance[v] = T;
            }
        }
    }, 1024);
    return lit;
}

}  // namespace felt
