// Read any common image format through OpenImageIO: colours to linear light, alpha straight; and masks,
// read as data.
#include "felt.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace felt {

namespace {

constexpr float kMaxColour = 65504.0f;  // the largest half float

// What a reader reports, in one line: the error text OpenImageIO kept (on the ImageInput, or globally
// when there is none yet) and the lines its libraries printed on stderr (libpng's "libpng error: ..."),
// joined with "; ", each said once.
std::string readerError(const std::string& kept, const std::string& printed) {
    std::vector<std::string> parts;
    auto add = [&](const std::string& text) {
        size_t at = 0;
        while (at < text.size()) {
            size_t nl = text.find('\n', at);
            if (nl == std::string::npos) nl = text.size();
            std::string line = text.substr(at, nl - at);
            at = nl + 1;
            for (const char* prefix : {"libpng error: ", "libpng warning: "})
                if (line.rfind(prefix, 0) == 0) line.erase(0, std::strlen(prefix));
            while (!line.empty() && (line.back() == ' ' || line.back() == '\r')) line.pop_back();
            if (line.empty()) continue;
            bool said = false;
            for (std::string& p : parts) {
                if (p.find(line) != std::string::npos) said = true;
                else if (line.find(p) != std::string::npos) p = line, said = true;
            }
            if (!said) parts.push_back(line);
        }
    };
    add(kept);
    add(printed);
    std::string e;
    for (const std::string& p : parts) e += (e.empty() ? "" : "; ") + p;
    return e;
}

std::string orUnreadable(const std::string& e) { return e.empty() ? "not a readable image" : e; }

// A reader can throw on a bad file (OpenImageIO's GIF reader sizes a vector from the header's canvas and
// throws std::length_error): that is the file's fault, an input error, not felt's.
template <class F> auto guarded(const std::string& path, F&& call) {
    try {
        return call();
    } catch (const std::bad_alloc&) {
        throw Error(Phase::Input, "cannot read '" + path + "': its reader ran out of memory (the file claims a huge image)");
    } catch (const std::exception& x) {
        throw Error(Phase::Input, "cannot read '" + path + "': its reader failed (" + x.what() + ")");
    }
}

// proxy: the file's bytes in memory (path then only names it, and its extension picks the format).
std::unique_ptr<OIIO::ImageInput> openImage(const std::string& path, OIIO::Filesystem::IOProxy* proxy = nullptr) {
    std::error_code ec;
    if (!proxy && !std::filesystem::exists(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': no such file");
    if (!proxy && std::filesystem::is_directory(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': is a directory");
    // Straight alpha as the file has it: without this hint OpenImageIO premultiplies PNG and TIFF colours
    // by alpha in their sRGB encoding on the way in.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    std::unique_ptr<OIIO::ImageInput> in;
    std::string e;
    {
        CaptureStderr printed;
        // (open() with a proxy fails on OIIO 2.4's PNG reader; create() with do_open takes it.)
        in = guarded(path, [&] {
            return proxy ? OIIO::ImageInput::create(path, true, &config, proxy) : OIIO::ImageInput::open(path, &config);
        });
        e = readerError(in ? in->geterror() : OIIO::geterror(), printed.text());
    }
    if (!in) throw Error(Phase::Input, "cannot read '" + path + "': " + orUnreadable(e));
    if (!e.empty()) warn("'" + path + "': " + e);
    const OIIO::ImageSpec& spec = in->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
        throw Error(Phase::Input, "'" + path + "' has no pixels (" + std::to_string(spec.width) + "x" +
                                      std::to_string(spec.height) + ")");
    return in;
}

// The pixels as floats, nchannels per pixel, in the file's own encoding.
struct Raw {
    int w = 0, h = 0, nc = 0;
    int alpha = -1;           // channel index, or -1
    bool associated = false;  // colours premultiplied by alpha (EXR; or formats OIIO premultiplies)
    bool linear = false;      // no transfer curve (float files, or said so)
    std::vector<float> px;
};

// Float files can hold NaN and infinities, which no stage expects (a NaN colour reached the preview and,
// through an undefined float-to-int conversion, the glb). NaN becomes 0; an infinity the largest (or
// smallest) finite value of its channel, 0 or 1 if the channel has none. One warning says how many.
void sanitise(Raw& r, const std::string& path) {
    size_t nans = 0, infs = 0;
    for (const float v : r.px) {
        nans += std::isnan(v);
        infs += std::isinf(v);
    }
    if (nans + infs == 0) return;
    for (int c = 0; c < r.nc; ++c) {
        float lo = INFINITY, hi = -INFINITY;
        for (size_t i = size_t(c); i < r.px.size(); i += size_t(r.nc))
            if (std::isfinite(r.px[i])) {
                lo = std::min(lo, r.px[i]);
                hi = std::max(hi, r.px[i]);
            }
        if (lo > hi) lo = 0.0f, hi = 1.0f;
        for (size_t i = size_t(c); i < r.px.size(); i += size_t(r.nc)) {
            float& v = r.px[i];
            if (std::isnan(v)) v = 0.0f;
            else if (std::isinf(v)) v = v > 0 ? hi : lo;
        }
    }
    warn("'" + path + "' holds " + std::to_string(nans) + " NaN and " + std::to_string(infs) +
         " infinite values: NaN read as 0, infinities as the largest or smallest finite value of their channel");
}

Raw readRaw(const std::string& path, double limitBytes, OIIO::Filesystem::IOProxy* proxy = nullptr) {
    auto in = openImage(path, proxy);
    const OIIO::ImageSpec& spec = in->spec();
    std::error_code ec;
    const double fileBytes = proxy ? double(proxy->size()) : double(std::filesystem::file_size(path, ec));
    checkDecodedSize({spec.width, spec.height, spec.nchannels, in->format_name()}, ec ? kNoLimit : fileBytes, limitBytes, path);
    Raw r;
    r.w = spec.width;
    r.h = spec.height;
    r.nc = spec.nchannels;
    r.px.resize(size_t(r.w) * r.h * r.nc);
    bool ok;
    std::string e;
    {
        CaptureStderr printed;
        ok = guarded(path, [&] { return in->read_image(0, 0, 0, r.nc, OIIO::TypeDesc::FLOAT, r.px.data()); });
        e = readerError(in->geterror(), printed.text() + (ok ? "" : OIIO::geterror()));
    }
    if (!ok) throw Error(Phase::Input, "cannot read '" + path + "': " + orUnreadable(e));
    // A reader that finished with an error kept (libjpeg on a file cut short: "Premature end of JPEG
    // file") gave pixels it did not read: the felt would be partly grey.
    if (!e.empty()) warn("'" + path + "' was read with an error, its pixels may be incomplete: " + e);
    // 8- and 16-bit integer files (PNG, JPEG, TIFF, ...) are sRGB-encoded unless they say otherwise;
    // float files (EXR, HDR) are already linear.
    const std::string cs = spec.get_string_attribute("oiio:ColorSpace");
    r.linear = cs == "Linear" || cs == "linear" || cs == "scene_linear" ||
               (cs.empty() && (spec.format == OIIO::TypeDesc::FLOAT || spec.format == OIIO::TypeDesc::HALF));
    // The alpha channel OIIO names, when it is one of the channels read (its GIF reader names index 4 of
    // 4), else the usual place: grey + alpha, or RGB + alpha.
    r.alpha = spec.alpha_channel >= 0 && spec.alpha_channel < r.nc ? spec.alpha_channel
                                                                   : (r.nc == 2 ? 1 : (r.nc >= 4 ? 3 : -1));
    r.associated = r.alpha >= 0 && spec.get_int_attribute("oiio:UnassociatedAlpha", 0) == 0;
    sanitise(r, path);
    return r;
}

}  // namespace

double decodedBytes(const ImageInfo& info) {
    // readRaw's floats, nchannels a pixel, beside toLinear's RGBA (or a map's; a mask's is smaller).
    return double(info.width) * double(info.height) * (4.0 * std::max(info.channels, 1) + 16.0);
}

void checkDecodedSize(const ImageInfo& info, double fileBytes, double limitBytes, const std::string& name) {
    const double need = decodedBytes(info), pixels = double(info.width) * double(info.height), gib = 1073741824.0;
    char buf[384];
    if (need > limitBytes) {
        std::snprintf(buf, sizeof buf, "'%s' declares %dx%d pixels, %d channels: decoding it would take %.2f GiB, past the %.2f GiB "
                      "limit (--max-memory)", name.c_str(), info.width, info.height, info.channels, need / gib, limitBytes / gib);
        throw Error(Phase::Input, buf);
    }
    if (need > kDecodeFloor && pixels > kMaxPixelsPerByte * fileBytes) {
        std::snprintf(buf, sizeof buf, "'%s' declares %dx%d pixels in a file of %.0f bytes, more than any image encoding packs in "
                      "it (a cut or forged header); refused before decoding %.2f GiB", name.c_str(), info.width, info.height,
                      fileBytes, need / gib);
        throw Error(Phase::Input, buf);
    }
}

ImageInfo probeImage(const std::string& path) {
    auto in = openImage(path);
    const OIIO::ImageSpec& spec = in->spec();
    return {spec.width, spec.height, spec.nchannels, in->format_name()};
}

static Image toLinear(const Raw& r) {
    Image img;
    img.width = r.w;
    img.height = r.h;
    img.pixels.resize(size_t(r.w) * r.h);
    for (size_t p = 0; p < img.pixels.size(); ++p) {
        const float* px = &r.px[p * r.nc];
        glm::vec4 c = r.nc < 3 ? glm::vec4(px[0], px[0], px[0], 1.0f) : glm::vec4(px[0], px[1], px[2], 1.0f);
        if (r.alpha >= 0) {
            c.a = std::clamp(px[r.alpha], 0.0f, 1.0f);
            // Strands take the colour of the wool, not of wool mixed with nothing: un-premultiply, in the
            // file's own encoding, before its transfer curve is undone.
            if (r.associated && c.a > 0.0f)
                for (int k = 0; k < 3; ++k) c[k] /= c.a;
        }
        if (!r.linear)
            for (int k = 0; k < 3; ++k) c[k] = srgbToLinear(c[k]);
        // A finite value can still overflow on the way (a colour divided by a tiny alpha, a huge one
        // through the sRGB curve): colours stay within the EXR preview's half floats, whose largest value
        // is far above any light a picture holds.
        for (int k = 0; k < 3; ++k) c[k] = std::clamp(c[k], -kMaxColour, kMaxColour);
        img.pixels[p] = c;
    }
    return img;
}

Image readImage(const std::string& path, double limitBytes) { return toLinear(readRaw(path, limitBytes)); }

Image decodeImage(const std::string& name, const std::string& bytes, double limitBytes) {
    OIIO::Filesystem::IOMemReader mem(bytes.data(), bytes.size());
    return toLinear(readRaw(name, limitBytes, &mem));
}

std::vector<float> readMask(const std::string& path, int w, int h, double limitBytes) {
    const Raw r = readRaw(path, limitBytes);
    // One value per mask pixel: grey (Rec. 709 luma of RGB) times alpha, as stored: a mask is data, so no
    // transfer curve is undone. Premultiplied grey already holds its alpha.
    std::vector<float> m(size_t(r.w) * r.h);
    for (size_t p = 0; p < m.size(); ++p) {
        const float* px = &r.px[p * r.nc];
        float v = r.nc < 3 ? px[0] : 0.2126f * px[0] + 0.7152f * px[1] + 0.0722f * px[2];
        if (r.alpha >= 0 && !r.associated) v *= px[r.alpha];
        m[p] = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
    }
    // Bilinear resampling to w x h, pixel centres onto pixel centres, edges clamped.
    std::vector<float> out(size_t(w) * h);
    const float sx = float(r.w) / float(w), sy = float(r.h) / float(h);
    for (int y = 0; y < h; ++y) {
        const float fy = std::clamp((float(y) + 0.5f) * sy - 0.5f, 0.0f, float(r.h - 1));
        const int y0 = int(fy), y1 = std::min(y0 + 1, r.h - 1);
        const float ty = fy - float(y0);
        for (int x = 0; x < w; ++x) {
            const float fx = std::clamp((float(x) + 0.5f) * sx - 0.5f, 0.0f, float(r.w - 1));
            const int x0 = int(fx), x1 = std::min(x0 + 1, r.w - 1);
            const float tx = fx - float(x0);
            auto at = [&](int xx, int yy) { return m[size_t(yy) * r.w + xx]; };
            const float top = at(x0, y0) + tx * (at(x1, y0) - at(x0, y0));
            const float bottom = at(x0, y1) + tx * (at(x1, y1) - at(x0, y1));
            out[size_t(y) * w + x] = top + ty * (bottom - top);
        }
    }
    return out;
}

ParamMap readParamMap(const MapSpec& spec, double limitBytes) {
    const Raw r = readRaw(spec.file, limitBytes);
    // Data, like a mask: values as stored, no transfer curve undone; grey as R = G = B.
    ParamMap m;
    m.spec = spec;
    m.hasAlpha = r.alpha >= 0;
    m.data.width = r.w;
    m.data.height = r.h;
    m.data.pixels.resize(size_t(r.w) * r.h);
    for (size_t p = 0; p < m.data.pixels.size(); ++p) {
        const float* px = &r.px[p * r.nc];
        glm::vec4 c = r.nc < 3 ? glm::vec4(px[0], px[0], px[0], 1.0f) : glm::vec4(px[0], px[1], px[2], 1.0f);
        if (r.alpha >= 0) c.a = px[r.alpha];
        // A premultiplied file (EXR) holds grey times alpha: straight values, so a map means the same
        // whatever file it came in.
        if (r.associated && c.a > 0.0f)
            for (int k = 0; k < 3; ++k) c[k] /= c.a;
        for (int k = 0; k < 4; ++k) c[k] = std::isfinite(c[k]) ? std::clamp(c[k], 0.0f, 1.0f) : 0.0f;
        m.data.pixels[p] = c;
    }
    return m;
}

glm::vec4 ParamMap::sample(glm::vec2 uv) const {
    const int w = data.width, h = data.height;
    const float fx = std::clamp(uv.x * float(w) - 0.5f, 0.0f, float(w - 1));
    const float fy = std::clamp(uv.y * float(h) - 0.5f, 0.0f, float(h - 1));
    const int x0 = int(fx), y0 = int(fy), x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
    const float tx = fx - float(x0), ty = fy - float(y0);
    const glm::vec4 top = data.at(x0, y0) + tx * (data.at(x1, y0) - data.at(x0, y0));
    const glm::vec4 bottom = data.at(x0, y1) + tx * (data.at(x1, y1) - data.at(x0, y1));
    return top + ty * (bottom - top);
}

float ParamMap::value(glm::vec2 uv) const {
    const glm::vec4 c = sample(uv);
    // Grey times alpha, as a mask is read: a transparent pixel says LO.
    const float g = (0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b) * c.a;
    return spec.lo + (spec.hi - spec.lo) * std::clamp(g, 0.0f, 1.0f);
}

}  // namespace felt
