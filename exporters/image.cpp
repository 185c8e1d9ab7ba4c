// Write a picture through OpenImageIO: PNG (and other 8-bit formats) sRGB-encoded, EXR linear half.
#include "felt.h"

#include <OpenImageIO/imageio.h>

#include <filesystem>

namespace felt {

void writeImage(const std::string& path, const Picture& pic) {
    const std::string ext = std::filesystem::path(path).extension().string();
    const bool linear = ext == ".exr" || ext == ".hdr";
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw Error(Phase::Output, "cannot write '" + path + "': " + OIIO::geterror());
    OIIO::ImageSpec spec(pic.width, pic.height, 4, linear ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::UINT8);
    spec.attribute("oiio:ColorSpace", linear ? "Linear" : "sRGB");
    spec.attribute("Software", std::string("felt ") + kVersion);
    std::vector<float> px(size_t(pic.width) * pic.height * 4);
    for (size_t i = 0; i < pic.pixels.size(); ++i) {
        const glm::vec4 c = pic.pixels[i];
        for (int k = 0; k < 3; ++k) px[i * 4 + k] = linear ? c[k] : linearToSrgb(c[k]);
        px[i * 4 + 3] = c.a;
    }
    // Deterministic bytes: no timestamp metadata is added by OIIO's PNG writer.
    if (!out->open(path, spec) || !out->write_image(OIIO::TypeDesc::FLOAT, px.data()) || !out->close())
        throw Error(Phase::Output, "cannot write '" + path + "': " + out->geterror());
}

}  // namespace felt
