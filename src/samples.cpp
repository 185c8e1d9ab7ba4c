// Synthetic input images: the tests, the benchmark and the README's first command use them, so felt can
// be tried without shipping pictures in the repo.
#include "samples.h"

#include <algorithm>
#include <cmath>

namespace felt::samples {

Image flatImage(int w, int h, glm::vec3 c) {
    Image img;
    img.width = w;
    img.height = h;
    img.pixels.assign(size_t(w) * h, glm::vec4(c, 1.0f));
    return img;
}

Image checkerboard(int w, int h, int cell, glm::vec3 a, glm::vec3 b) {
    Image img = flatImage(w, h, a);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            if (((x / cell) + (y / cell)) % 2) img.at(x, y) = glm::vec4(b, 1.0f);
    return img;
}

Image photoLike(int w, int h) {
    Image img = flatImage(w, h, glm::vec3(0));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float u = (x + 0.5f) / w, v = (y + 0.5f) / h;
            float r = 0.5f + 0.45f * std::sin(6.0f * u + 1.0f) * std::cos(4.0f * v);
            float g = 0.5f + 0.45f * std::sin(9.0f * v + 2.0f * u);
            float b = 0.5f + 0.45f * std::cos(7.0f * (u - v));
            // a bright disc and a dark bar: sharp edges for the directed layers
            float dx = u - 0.35f, dy = v - 0.4f;
            if (dx * dx + dy * dy < 0.04f) { r = 0.95f; g = 0.8f; b = 0.2f; }
            if (u > 0.65f && u < 0.8f) { r *= 0.2f; g *= 0.2f; b = 0.7f; }
            img.at(x, y) = glm::vec4(srgbToLinear(r), srgbToLinear(g), srgbToLinear(b), 1.0f);
        }
    return img;
}

Image cutout(int w, int h) {
    Image img = flatImage(w, h, glm::vec3(1.0f));
    for (glm::vec4& p : img.pixels) p.a = 0.0f;
    constexpr int kSub = 4;  // 4 x 4 samples per pixel give the edge its partial alpha
    const float s = float(std::min(w, h));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            int inPetal = 0, inHeart = 0;
            for (int sy = 0; sy < kSub; ++sy)
                for (int sx = 0; sx < kSub; ++sx) {
                    const float u = (float(x) + (sx + 0.5f) / kSub - 0.5f * w) / s;
                    const float v = (float(y) + (sy + 0.5f) / kSub - 0.5f * h) / s;
                    const float r = std::sqrt(u * u + v * v), th = std::atan2(v, u);
                    const bool heart = r < 0.1f;
                    inHeart += heart;
                    inPetal += !heart && r < 0.42f * (0.62f + 0.38f * std::cos(5.0f * th));
                }
            const int n = kSub * kSub, inside = inPetal + inHeart;
            if (!inside) continue;
            const float u = (x + 0.5f) / w, v = (y + 0.5f) / h;
            // Petals: a warm gradient with a darker vein pattern; the heart: a deep yellow.
            const glm::vec3 petal(0.85f - 0.25f * v, 0.25f + 0.3f * u, 0.35f + 0.2f * std::sin(12.0f * u));
            const glm::vec3 heart(0.95f, 0.75f, 0.1f);
            const glm::vec3 c = (petal * float(inPetal) + heart * float(inHeart)) / float(inside);
            img.at(x, y) = glm::vec4(srgbToLinear(c.r), srgbToLinear(c.g), srgbToLinear(c.b), float(inside) / float(n));
        }
    return img;
}

Image byName(const std::string& name, int w, int h) {
    if (name == "checker") return checkerboard(w, h, std::max(1, w / 8), glm::vec3(0.6f, 0.05f, 0.04f), glm::vec3(0.9f, 0.75f, 0.3f));
    if (name == "flat") return flatImage(w, h, glm::vec3(0.45f, 0.2f, 0.5f));
    if (name == "photo") return photoLike(w, h);
    if (name == "cutout") return cutout(w, h);
    throw Error(Phase::Usage, "unknown sample '" + name + "' (expected photo, checker, flat or cutout)");
}

}  // namespace felt::samples
