// OpenVDB export of the shadow grid. STUB: replaced by the shadow-grid work (issue 3).
#include "felt.h"

namespace felt {

void writeVdb(const std::string& path, const ShadowGrid&, const FiberSet&, const Settings&) {
    throw Error(Phase::Internal, "cannot write '" + path + "': VDB export is not built yet");
}

}  // namespace felt
