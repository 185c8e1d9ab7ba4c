// Read any common image format through OpenImageIO; colours to linear light.
#include "felt.h"

#include <OpenImageIO/imageio.h>

#include <filesystem>

namespace felt {

static std::string oiioError() {
    std::string e = OIIO::geterror();
    while (!e.empty() && (e.back() == '\n' || e.back() == ' ')) e.pop_back();
    if (auto nl = e.find('\n'); nl != std::string::npos) e = e.substr(0, nl);
    return e.empty() ? "not a readable image" : e;
}

static std::unique_ptr<OIIO::ImageInput> openImage(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': no such file");
    if (std::filesystem::is_directory(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': is a directory");
    auto in = OIIO::ImageInput::open(path);
    if (!in) throw Error(Phase::Input, "cannot read '" + path + "': " + oiioError());
    const OIIO::ImageSpec& spec = in->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
        throw Error(Phase::Input, "'" + path + "' has no pixels (" + std::to_string(spec.width) + "x" +
                                      std::to_string(spec.height) + ")");
    return in;
}

ImageInfo probeImage(const std::string& path) {
    auto in = openImage(path);
    const OIIO::ImageSpec& spec = in->spec();
    return {spec.width, spec.height, spec.nchannels, in->format_name()};
}

Image readImage(const std::string& path) {
    auto in = openImage(path);
    const OIIO::ImageSpec& spec = in->spec();
    const int w = spec.width, h = spec.height, nc = spec.nchannels;
    std::vector<float> raw(size_t(w) * h * nc);
    if (!in->read_image(0, 0, 0, nc, OIIO::TypeDesc::FLOAT, raw.data()))
        throw Error(Phase::Input, "cannot read '" + path + "': " + oiioError());

    // 8- and 16-bit integer files (PNG, JPEG, TIFF, ...) are sRGB-encoded unless they say otherwise;
    // float files (EXR, HDR) are already linear.
    std::string cs = spec.get_string_attribute("oiio:ColorSpace");
    bool linear = cs == "Linear" || cs == "linear" || cs == "scene_linear" ||
                  (cs.empty() && (spec.format == OIIO::TypeDesc::FLOAT || spec.format == OIIO::TypeDesc::HALF));
    const int alphaChannel = spec.alpha_channel >= 0 ? spec.alpha_channel : (nc == 2 ? 1 : (nc >= 4 ? 3 : -1));

    Image img;
    img.width = w;
    img.height = h;
    img.pixels.resize(size_t(w) * h);
    for (size_t p = 0; p < img.pixels.size(); ++p) {
        const float* px = &raw[p * nc];
        glm::vec4 c;
        if (nc < 3) c = glm::vec4(px[0], px[0], px[0], 1.0f);
        else c = glm::vec4(px[0], px[1], px[2], 1.0f);
        if (alphaChannel >= 0) c.a = px[alphaChannel];
        if (!linear)
            for (int k = 0; k < 3; ++k) c[k] = srgbToLinear(c[k]);
        img.pixels[p] = c;
    }
    return img;
}

}  // namespace felt
