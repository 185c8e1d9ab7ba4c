// Preview renderer: the felt picture the paper's figures show.
// STUB: replaced by the preview work (issue 5).
#include "felt.h"

namespace felt {

Picture renderPreview(const FiberSet& fibers, const LitFibers&, const PreviewSettings& s) {
    Picture p;
    p.width = fibers.outputWidth;
    p.height = fibers.outputHeight;
    p.pixels.assign(size_t(p.width) * p.height, s.background);
    return p;
}

}  // namespace felt
