// glTF 2.0 export of the fibers. STUB: replaced by the glTF work (issue 4).
#include "felt.h"

namespace felt {

GlbStats writeGlb(const std::string& path, const FiberSet&, const LitFibers&, const ExportSettings&, const std::string&) {
    throw Error(Phase::Internal, "cannot write '" + path + "': glTF export is not built yet");
}

}  // namespace felt
