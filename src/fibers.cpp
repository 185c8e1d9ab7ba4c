// Grow the felt: layers of strands, one strand per input pixel per layer (paper, Section 3).
#include "felt.h"

#include <algorithm>
#include <cmath>

namespace felt {

namespace {

// Sobel gradient of display-referred luminance (the paper worked on 8-bit images). Raw, un-normalised
// kernels on values in [0, 1]: a full-contrast step gives |G| = 4, so along a strong edge the edge term of
// Eq. 4 (|G|^2 = 16) dominates the uniform term (alpha = 1), and for a faint edge the uniform term does,
// exactly as the paper describes ("If the magnitude is low, the random variable will dominate").
struct Gradient { std::vector<glm::vec2> g; };  // world-frame gradient (x right, y up)

Gradient sobel(const Image& img) {
    const int w = img.width, h = img.height;
    std::vector<float> lum(size_t(w) * h);
    for (size_t p = 0; p < lum.size(); ++p) {
        const glm::vec4& c = img.pixels[p];
        lum[p] = linearToSrgb(0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b);
    }
    auto L = [&](int x, int y) {
        x = std::clamp(x, 0, w - 1);
        y = std::clamp(y, 0, h - 1);
        return lum[size_t(y) * w + x];
    };
    Gradient out;
    out.g.resize(lum.size());
    parallelFor(0, size_t(h), [&](size_t y0, size_t y1) {
        for (int y = int(y0); y < int(y1); ++y)
            for (int x = 0; x < w; ++x) {
                float gx = (L(x + 1, y - 1) + 2 * L(x + 1, y) + L(x + 1, y + 1)) -
                           (L(x - 1, y - 1) + 2 * L(x - 1, y) + L(x - 1, y + 1));
                float gyDown = (L(x - 1, y + 1) + 2 * L(x, y + 1) + L(x + 1, y + 1)) -
                               (L(x - 1, y - 1) + 2 * L(x, y - 1) + L(x + 1, y - 1));
                out.g[size_t(y) * w + x] = {gx, -gyDown};  // image rows run down, world +Y up
            }
    }, 16);
    return out;
}

}  // namespace

FiberSet growFibers(const Image& img, const FiberSettings& s, uint64_t seed) {
    const int w = img.width, h = img.height;
    const int layers = s.undirectedLayers + s.directedLayers;
    const size_t pixels = size_t(w) * h;
    const size_t strands = pixels * size_t(layers);
    const int vps = s.segments + 1;  // vertices per strand

    FiberSet f;
    f.opacity = s.opacity;
    const float pitchIn = s.size / float(std::max(w, h));  // metres per input pixel
    f.outputPitch = pitchIn / float(s.scale);
    f.outputWidth = w * s.scale;
    f.outputHeight = h * s.scale;
    f.positions.resize(strands * vps);
    f.fiberStart.resize(strands + 1);
    f.color.resize(strands);
    f.layer.resize(strands);
    f.sourcePixel.resize(strands);
    f.layerStart.resize(layers + 1);
    f.layerDirected.resize(layers);
    for (int L = 0; L <= layers; ++L) f.layerStart[L] = uint32_t(size_t(L) * pixels);
    for (int L = 0; L < layers; ++L) f.layerDirected[L] = L >= s.undirectedLayers;

    const Gradient grad = s.directedLayers > 0 ? sobel(img) : Gradient{};
    const float segLen = s.segmentLength * f.outputPitch;
    const uint32_t strata = uint32_t(s.scale) * uint32_t(s.scale);

    parallelFor(0, strands, [&](size_t b, size_t e) {
        std::vector<glm::vec2> noise(size_t(s.segments) * 3 / 2 + 1);
        for (size_t fi = b; fi < e; ++fi) {
            const int L = int(fi / pixels);
            const size_t p = fi % pixels;
            const int x = int(p % w), y = int(p / w);
            Rng rng(seed, uint64_t(L), p);

            // Start: a random offset within the pixel's footprint fills the upscaled plane (Section 3).
            // Offsets are stratified over the scale x scale output cells of the pixel: each layer takes
            // another cell of a per-pixel permutation, jittered inside it, so the layers of one pixel
            // spread over its footprint instead of clumping.
            uint32_t cell = permutationElement(uint32_t(L) % strata, strata,
                                               uint32_t(Rng(seed, 0xfe17, p).next()));
            float sx = (float(cell % s.scale) + rng.uniform()) / float(s.scale);
            float sy = (float(cell / s.scale) + rng.uniform()) / float(s.scale);
            glm::vec3 pos((float(x) + sx - 0.5f * float(w)) * pitchIn,
                          (0.5f * float(h) - (float(y) + sy)) * pitchIn,
                          float(L) * s.layerSpacing * f.outputPitch);

            // Overall strand direction, normalised so strand length does not depend on edge strength.
            glm::vec3 D;
            if (!f.layerDirected[L]) {
                D = {s.alpha * rng.uniformSigned(), s.alpha * rng.uniformSigned(), s.beta * rng.uniformSigned()};  // Eq. 3
            } else {
                glm::vec2 g = grad.g[p];
                glm::vec2 t(-g.y, g.x);           // the gradient rotated 90 degrees: along the edge
                float mag = glm::length(g);       // |G|
                D = {t.x * mag + s.alpha * rng.uniformSigned(), t.y * mag + s.alpha * rng.uniformSigned(),
                     s.beta * rng.uniformSigned()};  // Eq. 4
            }
            float len = glm::length(D);
            D = len > 1e-12f ? D / len : glm::vec3(1, 0, 0);

            // Eq. 2: each segment's direction is (N(Dx, sigma), N(Dy, sigma), N(Dz, sigma)).
            for (size_t k = 0; k < noise.size(); ++k) noise[k] = rng.normal2();
            const float* n = &noise[0].x;
            glm::vec3* out = &f.positions[fi * vps];
            out[0] = pos;
            for (int i = 0; i < s.segments; ++i) {
                glm::vec3 d(D.x + s.sigma * n[3 * i], D.y + s.sigma * n[3 * i + 1], D.z + s.sigma * n[3 * i + 2]);
                pos += d * segLen;
                out[i + 1] = pos;
            }
            f.fiberStart[fi] = uint32_t(fi * vps);
            const glm::vec4& c = img.pixels[p];
            f.color[fi] = glm::vec3(c);  // the strand keeps its source pixel's colour along its length
            f.layer[fi] = uint16_t(L);
            f.sourcePixel[fi] = {x, y};
        }
    }, 256);
    f.fiberStart[strands] = uint32_t(strands * vps);

    positionBounds(f, f.boundsMin, f.boundsMax);
    return f;
}

void positionBounds(const FiberSet& f, glm::vec3& lo, glm::vec3& hi) {
    lo = glm::vec3(INFINITY);
    hi = glm::vec3(-INFINITY);
    for (const glm::vec3& q : f.positions) {
        lo = glm::min(lo, q);
        hi = glm::max(hi, q);
    }
}

}  // namespace felt
