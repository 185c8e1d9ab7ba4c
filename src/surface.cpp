// The surfaces felt grows on. ImagePlane: the paper's case, an image lying in a plane, one root per pixel.
#include "felt.h"

#include <algorithm>
#include <climits>
#include <cmath>

namespace felt {

namespace {

// Sobel gradient of display-referred luminance (the paper worked on 8-bit images) times coverage, so the
// outline of a cut-out or a mask is an edge the directed layers follow. Raw, un-normalised kernels on
// values in [0, 1]: a full-contrast step gives |G| = 4, so along a strong edge the edge term of Eq. 4
// (|G|^2 = 16) dominates the uniform term (alpha = 1), and for a faint edge the uniform term does,
// exactly as the paper describes ("If the magnitude is low, the random variable will dominate").
std::vector<glm::vec2> sobel(const std::vector<glm::vec3>& color, const std::vector<float>& coverage, int w, int h) {
    std::vector<float> lum(size_t(w) * h);
    for (size_t p = 0; p < lum.size(); ++p) {
        const glm::vec3& c = color[p];
        lum[p] = linearToSrgb(0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b) * coverage[p];
    }
    auto L = [&](int x, int y) {
        x = std::clamp(x, 0, w - 1);
        y = std::clamp(y, 0, h - 1);
        return lum[size_t(y) * w + x];
    };
    std::vector<glm::vec2> g(lum.size());
    parallelFor(0, size_t(h), [&](size_t y0, size_t y1) {
        for (int y = int(y0); y < int(y1); ++y)
            for (int x = 0; x < w; ++x) {
                float gx = (L(x + 1, y - 1) + 2 * L(x + 1, y) + L(x + 1, y + 1)) -
                           (L(x - 1, y - 1) + 2 * L(x - 1, y) + L(x - 1, y + 1));
                float gyDown = (L(x - 1, y + 1) + 2 * L(x, y + 1) + L(x + 1, y + 1)) -
                               (L(x - 1, y - 1) + 2 * L(x, y - 1) + L(x + 1, y - 1));
                g[size_t(y) * w + x] = {gx, -gyDown};  // image rows run down, world +Y up: (T, B) = (x, y)
            }
    }, 16);
    return g;
}

}  // namespace

ImagePlane::ImagePlane(const Image& img, const std::vector<float>& mask, const FiberSettings& s)
    : ImagePlane(img, mask, s, {0, 0, img.width, img.height}, -1.0f) {}

ImagePlane::ImagePlane(const Image& img, const std::vector<float>& mask, const FiberSettings& s, glm::ivec4 win, float gain)
    : width(img.width), height(img.height), window(win) {
    pitchIn = (s.size > 0.0f ? s.size : kImageSize) / float(std::max(width, height));  // metres per input pixel
    pitch = pitchIn / float(s.scale);
    footprint = s.scale;
    if (!mask.empty() && mask.size() != size_t(width) * size_t(height)) throw Error(Phase::Internal, "mask size does not match the image");
    if (win.x < 0 || win.y < 0 || win.z < 1 || win.w < 1 || win.x + win.z > width || win.y + win.w > height)
        throw Error(Phase::Internal, "a tile's window lies outside the image");
    // The window and a one-pixel ring around it (inside the image): the Sobel gradient of the window's
    // pixels is then the whole image's, its clamped edges only where the image's own are.
    const int rx0 = std::max(0, win.x - 1), ry0 = std::max(0, win.y - 1);
    const int rx1 = std::min(width, win.x + win.z + 1), ry1 = std::min(height, win.y + win.w + 1);
    const int rw = rx1 - rx0, rh = ry1 - ry0;
    const bool whole = rw == win.z && rh == win.w;
    std::vector<glm::vec3> color(size_t(rw) * size_t(rh));
    std::vector<float> coverage(color.size());
    for (int y = ry0; y < ry1; ++y)
        for (int x = rx0; x < rx1; ++x) {
            const size_t p = size_t(y) * size_t(width) + size_t(x), q = size_t(y - ry0) * size_t(rw) + size_t(x - rx0);
            const glm::vec4& c = img.pixels[p];
            color[q] = glm::vec3(c);
            coverage[q] = std::clamp(c.a * (mask.empty() ? 1.0f : mask[p]), 0.0f, 1.0f);
        }
    std::vector<glm::vec2> gradient;
    if (s.directedLayers > 0 || (s.uprightLayers > 0 && s.lean > 0.0f)) gradient = sobel(color, coverage, rw, rh);
    if (whole) {
        color_ = std::move(color);
        coverage_ = std::move(coverage);
        gradient_ = std::move(gradient);
    } else {
        const size_t n = size_t(win.z) * size_t(win.w);
        color_.resize(n);
        coverage_.resize(n);
        gradient_.resize(gradient.empty() ? 0 : n);
        for (int y = 0; y < win.w; ++y)
            for (int x = 0; x < win.z; ++x) {
                const size_t r = size_t(y) * size_t(win.z) + size_t(x);
                const size_t q = size_t(y + win.y - ry0) * size_t(rw) + size_t(x + win.x - rx0);
                color_[r] = color[q];
                coverage_[r] = coverage[q];
                if (!gradient.empty()) gradient_[r] = gradient[q];
            }
    }
    if (s.edgeContrast && !gradient_.empty() && gain >= 0.0f) {
        // A tile: the whole picture's gain (the plan's).
        edgeGain = gain;
        for (glm::vec2& g : gradient_) g *= gain;
    } else if (s.edgeContrast && !gradient_.empty()) {
        // The picture's own contrast: its 90th percentile gradient (where wool grows) made that of a
        // full-contrast step, |G| = 4, by at most edgeGainMax (a flat picture's noise stays noise).
        std::vector<float> mag;
        mag.reserve(gradient_.size());
        for (size_t p = 0; p < gradient_.size(); ++p)
            if (coverage_[p] > 0.0f) mag.push_back(glm::length(gradient_[p]));
        if (!mag.empty()) {
            std::nth_element(mag.begin(), mag.begin() + ptrdiff_t(0.9 * double(mag.size() - 1)), mag.end());
            const float p90 = mag[size_t(0.9 * double(mag.size() - 1))];
            const float g90 = p90 > 0.0f ? std::clamp(4.0f / p90, 1.0f, s.edgeGainMax) : 1.0f;
            edgeGain = g90;
            for (glm::vec2& g : gradient_) g *= g90;
        }
    }
}

Root ImagePlane::root(size_t id) const {
    Root r;  // T, B, N: the plane's +X, +Y, +Z
    r.color = color_[id];
    if (!gradient_.empty()) r.gradient = gradient_[id];
    r.coverage = coverage_[id];
    return r;
}

glm::vec3 ImagePlane::start(size_t id, glm::vec2 j) const {
    const glm::ivec2 p = pixelOf(id);
    const int x = p.x, y = p.y;
    return {(float(x) + j.x - 0.5f * float(width)) * pitchIn, (0.5f * float(height) - (float(y) + j.y)) * pitchIn, 0.0f};
}

double ImagePlane::coverageSum() const {
    double sum = 0.0;
    for (float c : coverage_) sum += c;
    return sum;
}

Framing ImagePlane::framing(const FiberSet& f) const {
    // The rectangle of input pixels that grew a strand, at the output scale. For a whole image that is
    // the output raster, and preview pixel (x, y) lies over output cell (x, y).
    int x0 = INT_MAX, y0 = INT_MAX, x1 = INT_MIN, y1 = INT_MIN;
    for (uint32_t r : f.root) {
        const glm::ivec2 p = pixelOf(r);
        x0 = std::min(x0, p.x); x1 = std::max(x1, p.x);
        y0 = std::min(y0, p.y); y1 = std::max(y1, p.y);
    }
    if (x0 > x1) x0 = y0 = 0, x1 = width - 1, y1 = height - 1;  // nothing grew: the whole image
    const float z0 = f.vertexCount() ? f.boundsMin.z : 0.0f, z1 = f.vertexCount() ? f.boundsMax.z : 0.0f;
    return framingOf({x0, y0, x1, y1}, z0, z1);
}

Framing ImagePlane::framingOf(glm::ivec4 r, float z0, float z1) const {
    const int x0 = r.x, y0 = r.y, x1 = r.z, y1 = r.w;
    Framing fr;
    fr.width = (x1 - x0 + 1) * footprint;
    fr.height = (y1 - y0 + 1) * footprint;
    const float hw = 0.5f * float(fr.width) * pitch, hh = 0.5f * float(fr.height) * pitch;
    const float cx = (0.5f * float(x0 + x1 + 1) - 0.5f * float(width)) * pitchIn;
    const float cy = (0.5f * float(height) - 0.5f * float(y0 + y1 + 1)) * pitchIn;
    fr.lo = {cx - hw, cy - hh, z0};
    fr.hi = {cx + hw, cy + hh, z1};
    fr.stackNormal = {0, 0, 1};
    fr.origin = {x0 * footprint, y0 * footprint};
    return fr;
}

}  // namespace felt
