// Write a picture through OpenImageIO: PNG (and other 8-bit formats) sRGB-encoded, EXR linear half.
//
// Alpha: a Picture holds straight (unassociated) alpha. PNG stores straight alpha too, but OIIO assumes
// in-memory pixels are premultiplied and divides by alpha on the way out unless told otherwise
// ("oiio:UnassociatedAlpha" = 1), which would brighten every partly transparent pixel. EXR stores
// premultiplied alpha, so the colour is multiplied by alpha here.
#include "felt.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace felt {

namespace {

// 8-bit sRGB RGBA with straight alpha, rounded to nearest, so the bytes are exactly ours (no dither, no
// conversion by OIIO).
std::vector<uint8_t> srgb8(const Picture& pic) {
    auto q = [](float v) { return uint8_t(std::lround(std::clamp(std::isfinite(v) ? v : 0.0f, 0.0f, 1.0f) * 255.0f)); };
    std::vector<uint8_t> px(pic.pixels.size() * 4);
    for (size_t i = 0; i < pic.pixels.size(); ++i) {
        const glm::vec4 c = pic.pixels[i];
        for (int k = 0; k < 3; ++k) px[i * 4 + k] = q(linearToSrgb(std::clamp(c[k], 0.0f, 1.0f)));
        px[i * 4 + 3] = q(c.a);
    }
    return px;
}

OIIO::ImageSpec pngSpec(const Picture& pic) {
    OIIO::ImageSpec spec(pic.width, pic.height, 4, OIIO::TypeDesc::UINT8);
    spec.alpha_channel = 3;
    spec.attribute("oiio:ColorSpace", "sRGB");
    spec.attribute("Software", std::string("felt ") + kVersion);
    spec.attribute("oiio:UnassociatedAlpha", 1);
    // zlib level 1: a felt texture is noise to zlib; level 6 (the default) was 3x slower (0.43 s
    // against 0.14 s at 1024 x 1024) for a file only 4% smaller.
    spec.attribute("png:compressionLevel", 1);
    return spec;
}

}  // namespace

std::string encodePng(const Picture& pic) {
    if (pic.width <= 0 || pic.height <= 0 || pic.pixels.size() != size_t(pic.width) * pic.height)
        throw Error(Phase::Internal, "cannot encode an empty or malformed picture");
    std::vector<unsigned char> bytes;
    OIIO::Filesystem::IOVecOutput vec(bytes);
    auto out = OIIO::ImageOutput::create("memory.png");
    const std::vector<uint8_t> px = srgb8(pic);
    if (!out || !out->set_ioproxy(&vec) || !out->open("memory.png", pngSpec(pic)) ||
        !out->write_image(OIIO::TypeDesc::UINT8, px.data()) || !out->close())
        throw Error(Phase::Internal, "cannot encode a PNG: " + (out ? out->geterror() : OIIO::geterror()));
    return std::string(bytes.begin(), bytes.end());
}

// A data texture (a normal map): RGB, each channel in [0, 1] stored linearly, as glTF reads a
// normalTexture (never sRGB-decoded).
std::string encodeDataPng(const Picture& pic) {
    if (pic.width <= 0 || pic.height <= 0 || pic.pixels.size() != size_t(pic.width) * pic.height)
        throw Error(Phase::Internal, "cannot encode an empty or malformed picture");
    std::vector<uint8_t> px(pic.pixels.size() * 3);
    for (size_t i = 0; i < pic.pixels.size(); ++i)
        for (int k = 0; k < 3; ++k) {
            const float v = pic.pixels[i][k];
            px[i * 3 + size_t(k)] = uint8_t(std::lround(std::clamp(std::isfinite(v) ? v : 0.0f, 0.0f, 1.0f) * 255.0f));
        }
    OIIO::ImageSpec spec(pic.width, pic.height, 3, OIIO::TypeDesc::UINT8);
    spec.attribute("Software", std::string("felt ") + kVersion);
    spec.attribute("png:compressionLevel", 1);
    std::vector<unsigned char> bytes;
    OIIO::Filesystem::IOVecOutput vec(bytes);
    auto out = OIIO::ImageOutput::create("memory.png");
    if (!out || !out->set_ioproxy(&vec) || !out->open("memory.png", spec) ||
        !out->write_image(OIIO::TypeDesc::UINT8, px.data()) || !out->close())
        throw Error(Phase::Internal, "cannot encode a PNG: " + (out ? out->geterror() : OIIO::geterror()));
    return std::string(bytes.begin(), bytes.end());
}

void writeImage(const OutputPath& target, const Picture& pic) {
    const std::string& path = target.path;
    std::string ext = std::filesystem::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    const bool linear = ext == ".exr" || ext == ".hdr";
    if (pic.width <= 0 || pic.height <= 0 || pic.pixels.size() != size_t(pic.width) * pic.height)
        throw Error(Phase::Internal, "cannot write '" + path + "': empty or malformed picture");
    // Encoded into memory, then written by writeFileBytes, which checks every write and the close:
    // OpenImageIO's PNG writer ignores a failed write (a full disk, a file-size limit) and reports
    // success on a truncated file. It also writes through the temporary's descriptor, never its name.
    // Every format OIIO 2.4 has takes the memory proxy; one that did not would open the descriptor's
    // /proc/self/fd link (OIIO's fopen "wb" empties that same file) and leave a write error unseen.
    std::vector<unsigned char> encoded;
    OIIO::Filesystem::IOVecOutput memory(encoded);
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw Error(Phase::Output, "cannot write '" + path + "': " + OIIO::geterror());
    const bool inMemory = out->supports("ioproxy") && out->set_ioproxy(&memory);
    OIIO::ImageSpec spec = linear ? OIIO::ImageSpec(pic.width, pic.height, 4, OIIO::TypeDesc::HALF) : pngSpec(pic);
    spec.alpha_channel = 3;
    spec.attribute("oiio:ColorSpace", linear ? "Linear" : "sRGB");
    spec.attribute("Software", std::string("felt ") + kVersion);
    // Same seed, same bytes: OpenImageIO stamps an EXR with the time of writing (its capDate) unless
    // DateTime is given, so it is given empty.
    spec.attribute("DateTime", "");
    const size_t n = pic.pixels.size();
    bool ok;
    if (linear) {
        std::vector<float> px(n * 4);
        for (size_t i = 0; i < n; ++i) {
            const glm::vec4 c = pic.pixels[i];
            for (int k = 0; k < 3; ++k) px[i * 4 + k] = c[k] * c.a;  // EXR: associated alpha
            px[i * 4 + 3] = c.a;
        }
        ok = out->open(inMemory ? path : descriptorPath(target), spec) && out->write_image(OIIO::TypeDesc::FLOAT, px.data());
    } else {
        const std::vector<uint8_t> px = srgb8(pic);
        ok = out->open(inMemory ? path : descriptorPath(target), spec) && out->write_image(OIIO::TypeDesc::UINT8, px.data());
    }
    // Deterministic bytes: OIIO's PNG writer adds no timestamp, and the EXR's is set empty above.
    if (!ok || !out->close())
        throw Error(Phase::Output, "cannot write '" + path + "': " + replaceAll(out->geterror(), descriptorPath(target), path));
    if (inMemory) writeFileBytes(target, encoded.data(), encoded.size());
}

}  // namespace felt
