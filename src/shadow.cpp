// Self-shadowing: light-aligned voxel grid (Bertails et al. 2005; paper Section 3, Eq. 1).
// STUB: replaced by the shadow-grid work (issue 3).
#include "felt.h"

namespace felt {

glm::mat4 ShadowGrid::worldFromIndex() const { return glm::mat4(1.0f); }

ShadowGrid buildShadowGrid(const FiberSet&, const ShadowSettings&) { return {}; }
void splatDensity(const FiberSet&, ShadowGrid&) {}
void sweepTransmittance(ShadowGrid&) {}
float sampleTransmittance(const ShadowGrid&, glm::vec3) { return 1.0f; }

}  // namespace felt
