// Synthetic input images: the tests, the benchmark and the README's first command use them, so felt can
// be tried without shipping pictures in the repo.
#include "samples.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <glm/gtc/constants.hpp>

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

Image stripes(int w, int h, int count) {
    const glm::vec3 wool[6] = {{0.75f, 0.12f, 0.1f}, {0.95f, 0.8f, 0.3f}, {0.15f, 0.35f, 0.7f},
                               {0.2f, 0.55f, 0.25f}, {0.85f, 0.45f, 0.7f}, {0.95f, 0.93f, 0.85f}};
    Image img = flatImage(w, h, glm::vec3(0.0f));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const int band = x * count / w;
            const glm::vec3 c = wool[band % 6];
            img.at(x, y) = glm::vec4(srgbToLinear(c.r), srgbToLinear(c.g), srgbToLinear(c.b), 1.0f);
        }
    return img;
}

Image patches(int w, int h, int nu, int nv) {
    const glm::vec3 wool[6] = {{0.75f, 0.12f, 0.1f}, {0.95f, 0.8f, 0.3f}, {0.15f, 0.35f, 0.7f},
                               {0.2f, 0.55f, 0.25f}, {0.85f, 0.45f, 0.7f}, {0.95f, 0.93f, 0.85f}};
    Image img = flatImage(w, h, glm::vec3(0.0f));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const glm::vec3 c = wool[(x * nu / w + 2 * (y * nv / h)) % 6];
            img.at(x, y) = glm::vec4(srgbToLinear(c.r), srgbToLinear(c.g), srgbToLinear(c.b), 1.0f);
        }
    return img;
}

namespace {

Texture textureOf(const Image& img, const std::string& name) {
    Texture t;
    t.image = img;
    t.name = name;
    return t;
}

// Finishes a generated model: bounds, area, and every triangle wound counter-clockwise seen from the
// side its vertex normals point to.
Model finish(Model m, const Image& texture, const std::string& name) {
    m.textures.push_back(textureOf(texture, name));
    m.materials.push_back(Material{glm::vec4(1.0f), 0, name});
    m.boundsMin = glm::vec3(INFINITY);
    m.boundsMax = glm::vec3(-INFINITY);
    m.area = 0.0;
    std::vector<glm::uvec3> kept;
    for (glm::uvec3 t : m.triangles) {
        const glm::vec3 a = m.positions[t.x], b = m.positions[t.y], c = m.positions[t.z];
        const glm::vec3 n = glm::cross(b - a, c - a);
        if (!(glm::length(n) > 0.0f)) continue;  // a sphere's poles: no area
        if (glm::dot(n, m.normals[t.x] + m.normals[t.y] + m.normals[t.z]) < 0.0f) std::swap(t.y, t.z);
        m.area += 0.5 * double(glm::length(n));
        kept.push_back(t);
    }
    m.triangles = std::move(kept);
    m.triangleMaterial.assign(m.triangles.size(), 0);
    for (const glm::vec3& p : m.positions) {
        m.boundsMin = glm::min(m.boundsMin, p);
        m.boundsMax = glm::max(m.boundsMax, p);
    }
    return m;
}

// A (rings + 1) x (segments + 1) grid of vertices from f(u, v) -> (position, normal), two triangles per
// cell; u across the segments, v across the rings.
template <class F> Model grid(int rings, int segments, F f) {
    Model m;
    for (int r = 0; r <= rings; ++r)
        for (int s = 0; s <= segments; ++s) {
            const float u = float(s) / float(segments), v = float(r) / float(rings);
            glm::vec3 p, n;
            f(u, v, p, n);
            m.positions.push_back(p);
            m.normals.push_back(n);
            m.uvs.push_back({u, v});
        }
    auto id = [&](int r, int s) { return uint32_t(r * (segments + 1) + s); };
    for (int r = 0; r < rings; ++r)
        for (int s = 0; s < segments; ++s) {
            m.triangles.push_back({id(r, s), id(r + 1, s), id(r, s + 1)});
            m.triangles.push_back({id(r + 1, s), id(r + 1, s + 1), id(r, s + 1)});
        }
    return m;
}

}  // namespace

Model sphere(int rings, int segments, float radius, const Image& texture) {
    // v = 0 at the north pole (+Y), the top of the texture; u around, increasing toward +X from +Z.
    Model m = grid(rings, segments, [&](float u, float v, glm::vec3& p, glm::vec3& n) {
        const float th = v * glm::pi<float>(), ph = u * 2.0f * glm::pi<float>();
        n = glm::vec3(std::sin(th) * std::sin(ph), std::cos(th), std::sin(th) * std::cos(ph));
        p = radius * n;
    });
    // The poles' degenerate triangles carry no area: finishModel drops them when felt reads the file.
    return finish(std::move(m), texture, "sphere");
}

Model torus(int rings, int segments, float major, float minor, const Image& texture) {
    Model m = grid(rings, segments, [&](float u, float v, glm::vec3& p, glm::vec3& n) {
        const float a = u * 2.0f * glm::pi<float>(), b = v * 2.0f * glm::pi<float>();
        const glm::vec3 axis(std::sin(a), 0.0f, std::cos(a));
        n = std::cos(b) * axis + std::sin(b) * glm::vec3(0, 1, 0);
        p = major * axis + minor * n;
    });
    return finish(std::move(m), texture, "torus");
}

Model cube(float side, const Image& texture) {
    Model m;
    const float h = 0.5f * side;
    const glm::vec3 normals[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    for (const glm::vec3& n : normals) {
        // Two axes in the face, right-handed with n: (a, b, n).
        const glm::vec3 a = std::fabs(n.y) > 0.5f ? glm::vec3(1, 0, 0) : glm::cross(glm::vec3(0, 1, 0), n);
        const glm::vec3 b = glm::cross(n, a);
        const uint32_t base = uint32_t(m.positions.size());
        for (int k = 0; k < 4; ++k) {
            const float su = (k == 1 || k == 2) ? 1.0f : 0.0f, sv = k >= 2 ? 1.0f : 0.0f;
            m.positions.push_back(h * n + (su * 2.0f - 1.0f) * h * a - (sv * 2.0f - 1.0f) * h * b);
            m.normals.push_back(n);
            m.uvs.push_back({su, sv});
        }
        m.triangles.push_back({base, base + 1, base + 2});
        m.triangles.push_back({base, base + 2, base + 3});
    }
    return finish(std::move(m), texture, "cube");
}

bool isModelName(const std::string& name) { return name == "sphere" || name == "torus" || name == "cube"; }

Model modelByName(const std::string& name, int detail) {
    const int n = std::max(detail, 4);
    if (name == "sphere") return sphere(n / 2, n, 0.1f, stripes(512, 256, 12));
    if (name == "torus") return torus(n / 2, n, 0.08f, 0.03f, patches(512, 256, 12, 4));
    if (name == "cube") return cube(0.15f, checkerboard(256, 256, 32, glm::vec3(0.6f, 0.05f, 0.04f), glm::vec3(0.9f, 0.75f, 0.3f)));
    throw Error(Phase::Usage, "unknown sample model '" + name + "' (expected sphere, torus or cube)");
}

Image halves(int w, int h) {
    Image img = flatImage(w, h, glm::vec3(0.0f));  // every pixel set below
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) img.at(x, y) = 2 * x < w ? glm::vec4(0, 0, 0, 1) : glm::vec4(1, 1, 1, 1);
    return img;
}

Image disc(int w, int h) {
    Image img = flatImage(w, h, glm::vec3(0.0f));  // every pixel set below
    const float r = 0.3f * float(std::min(w, h));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float d = glm::length(glm::vec2(float(x) + 0.5f - 0.5f * float(w), float(y) + 0.5f - 0.5f * float(h)));
            const float v = std::clamp(r + 0.5f - d, 0.0f, 1.0f);  // one pixel of soft edge
            img.at(x, y) = glm::vec4(v, v, v, 1.0f);
        }
    return img;
}

Image swirl(int w, int h) {
    Image img = flatImage(w, h, glm::vec3(0.0f));  // every pixel set below
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            // Right and up from the centre (G up the picture); the flow turns counter-clockwise about it.
            const glm::vec2 q(float(x) + 0.5f - 0.5f * float(w), 0.5f * float(h) - (float(y) + 0.5f));
            const float len = glm::length(q);
            const glm::vec2 d = len > 0.0f ? glm::vec2(-q.y, q.x) / len : glm::vec2(1, 0);
            img.at(x, y) = glm::vec4(0.5f + 0.5f * d.x, 0.5f + 0.5f * d.y, 1.0f, 1.0f);
        }
    return img;
}

Image asData(Image img) {
    for (glm::vec4& c : img.pixels)
        for (int k = 0; k < 3; ++k) c[k] = srgbToLinear(c[k]);
    return img;
}

bool isMapName(const std::string& name) { return name == "halves" || name == "disc" || name == "swirl"; }

Image byName(const std::string& name, int w, int h) {
    if (name == "halves") return asData(halves(w, h));
    if (name == "disc") return asData(disc(w, h));
    if (name == "swirl") return asData(swirl(w, h));
    if (name == "checker") return checkerboard(w, h, std::max(1, w / 8), glm::vec3(0.6f, 0.05f, 0.04f), glm::vec3(0.9f, 0.75f, 0.3f));
    if (name == "flat") return flatImage(w, h, glm::vec3(0.45f, 0.2f, 0.5f));
    if (name == "photo") return photoLike(w, h);
    if (name == "cutout") return cutout(w, h);
    throw Error(Phase::Usage, "unknown sample '" + name + "' (expected photo, checker, flat, cutout, halves, disc or swirl)");
}

void writeModelAs(const std::string& path, const Model& m) {
    namespace fs = std::filesystem;
    const std::string ext = fs::path(path).extension().string();
    if (ext == ".glb") return writeModel(path, m);
    std::string out;
    char line[160];
    if (ext == ".obj") {
        const std::string stem = fs::path(path).stem().string(), dir = fs::path(path).parent_path().string();
        const std::string side = (dir.empty() ? std::string() : dir + "/") + stem;
        std::string mtl = "newmtl wool\nKd 1 1 1\n";
        if (!m.textures.empty()) {
            writeImage(side + ".png", m.textures.front().image);
            mtl += "map_Kd " + stem + ".png\n";
        }
        writeFileBytes(side + ".mtl", mtl.data(), mtl.size());
        out = "mtllib " + stem + ".mtl\nusemtl wool\n";
        for (const glm::vec3& p : m.positions) { std::snprintf(line, sizeof line, "v %.7g %.7g %.7g\n", p.x, p.y, p.z); out += line; }
        for (const glm::vec2& t : m.uvs) { std::snprintf(line, sizeof line, "vt %.7g %.7g\n", t.x, 1.0f - t.y); out += line; }
        const bool uv = m.uvs.size() == m.positions.size();
        for (const glm::uvec3& t : m.triangles) {
            if (uv) std::snprintf(line, sizeof line, "f %u/%u %u/%u %u/%u\n", t.x + 1, t.x + 1, t.y + 1, t.y + 1, t.z + 1, t.z + 1);
            else std::snprintf(line, sizeof line, "f %u %u %u\n", t.x + 1, t.y + 1, t.z + 1);
            out += line;
        }
    } else if (ext == ".ply") {
        std::snprintf(line, sizeof line, "ply\nformat binary_little_endian 1.0\nelement vertex %zu\n", m.positions.size());
        out = line;
        out += "property float x\nproperty float y\nproperty float z\n";
        std::snprintf(line, sizeof line, "element face %zu\n", m.triangles.size());
        out += line;
        out += "property list uchar int vertex_indices\nend_header\n";
        out.append(reinterpret_cast<const char*>(m.positions.data()), m.positions.size() * sizeof(glm::vec3));
        for (const glm::uvec3& t : m.triangles) {
            out += char(3);
            out.append(reinterpret_cast<const char*>(&t), sizeof t);
        }
    } else {
        throw Error(Phase::Usage, "'" + path + "': a sample model is written as .glb, .obj or .ply");
    }
    writeFileBytes(path, out.data(), out.size());
}

}  // namespace felt::samples
