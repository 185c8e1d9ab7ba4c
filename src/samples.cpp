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

Model mirrored(int rings, int segments, float radius) {
    // The sphere's u folded about its +X/-X meridians: u' = |2u - 1|, so the halves x > 0 and x < 0 map
    // to the same UVs, mirrored (as a game asset's symmetric halves share one half of its texture).
    const Image texture = checkerboard(256, 256, 32, glm::vec3(0.95f), glm::vec3(0.55f));
    Model m = sphere(rings, segments, radius, texture);
    for (glm::vec2& uv : m.uvs) uv.x = std::fabs(2.0f * uv.x - 1.0f);
    // The halves' felt differs though their UVs agree: a warm COLOR_0 on x > 0, a cool one on x < 0 (their
    // mean on the meridians between).
    const glm::vec4 warm(0.9f, 0.35f, 0.08f, 1.0f), cool(0.08f, 0.35f, 0.9f, 1.0f);
    m.colors.resize(m.positions.size());
    for (size_t v = 0; v < m.positions.size(); ++v) {
        const float x = m.positions[v].x / radius;
        m.colors[v] = x > 1e-4f ? warm : x < -1e-4f ? cool : 0.5f * (warm + cool);
    }
    m.textures[0].name = m.materials[0].name = "mirrored";
    return m;
}

Model eyes(int rings, int segments, float radius) {
    // felt-sample mirrored's fold (u' = |2u - 1|) over a yellow texture with one small eye at u' = 0.5,
    // v = 0.4: the halves x > 0 and x < 0 share it, so the sphere has an eye on each side, 9 mm across on
    // the 0.1 m sphere (the duck's shape of problem: a small, dark, high-contrast detail on mirrored UVs).
    // A black pupil in a white ring, a white highlight in the pupil; u' and v span the same length (half
    // the circumference), so the eye is round on the surface.
    constexpr int T = 512;
    Image tex = flatImage(T, T, glm::vec3(srgbToLinear(0.98f), srgbToLinear(0.80f), srgbToLinear(0.05f)));
    const glm::vec2 c(0.5f, 0.4f);
    const float R = 0.015f;  // the white ring's outer radius, in UV
    for (int y = 0; y < T; ++y)
        for (int x = 0; x < T; ++x) {
            const glm::vec2 p((float(x) + 0.5f) / T, (float(y) + 0.5f) / T);
            const float d = glm::length(p - c), dh = glm::length(p - c - glm::vec2(0.3f * R, -0.3f * R));
            if (d > R) continue;
            const float v = d > 0.72f * R ? 1.0f : dh < 0.25f * R ? 1.0f : 0.0f;
            tex.at(x, y) = glm::vec4(glm::vec3(v), 1.0f);
        }
    Model m = sphere(rings, segments, radius, tex);
    for (glm::vec2& uv : m.uvs) uv.x = std::fabs(2.0f * uv.x - 1.0f);
    m.textures[0].name = m.materials[0].name = "eyes";
    return m;
}

bool isModelName(const std::string& name) {
    return name == "sphere" || name == "torus" || name == "cube" || name == "mirrored" || name == "eyes";
}

Model modelByName(const std::string& name, int detail) {
    const int n = std::max(detail, 4);
    if (name == "sphere") return sphere(n / 2, n, 0.1f, stripes(512, 256, 12));
    if (name == "torus") return torus(n / 2, n, 0.08f, 0.03f, patches(512, 256, 12, 4));
    if (name == "mirrored") return mirrored(n / 2, n, 0.1f);
    if (name == "eyes") return eyes(n / 2, n, 0.1f);
    if (name == "cube") return cube(0.15f, checkerboard(256, 256, 32, glm::vec3(0.6f, 0.05f, 0.04f), glm::vec3(0.9f, 0.75f, 0.3f)));
    throw Error(Phase::Usage, "unknown sample model '" + name + "' (expected sphere, torus, cube, mirrored or eyes)");
}

std::string modelFile(const Model& m, const std::string& format, const std::string& mtl) {
    std::string o;
    char b[160];
    auto text = [&](const char* fmt, auto... v) {
        std::snprintf(b, sizeof b, fmt, v...);
        o += b;
    };
    auto raw = [&](const void* p, size_t n, bool big) {
        const char* c = static_cast<const char*>(p);
        for (size_t k = 0; k < n; ++k) o += c[big ? n - 1 - k : k];  // this host is little-endian
    };
    const bool uv = m.uvs.size() == m.positions.size(), nrm = m.normals.size() == m.positions.size();
    if (format == "ply" || format == "ply-le" || format == "ply-be") {
        const bool ascii = format == "ply", big = format == "ply-be";
        o = "ply\nformat " + std::string(ascii ? "ascii" : big ? "binary_big_endian" : "binary_little_endian") + " 1.0\n";
        o += "comment felt-sample\nelement vertex " + std::to_string(m.positions.size()) + "\n";
        o += "property float x\nproperty float y\nproperty float z\n";
        if (nrm) o += "property float nx\nproperty float ny\nproperty float nz\n";
        if (uv) o += "property float s\nproperty float t\n";
        o += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
        o += "element face " + std::to_string(m.triangles.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
        for (size_t v = 0; v < m.positions.size(); ++v) {
            std::vector<float> f = {m.positions[v].x, m.positions[v].y, m.positions[v].z};
            if (nrm) f.insert(f.end(), {m.normals[v].x, m.normals[v].y, m.normals[v].z});
            if (uv) f.insert(f.end(), {m.uvs[v].x, 1.0f - m.uvs[v].y});
            const uint8_t rgb[3] = {uint8_t(40 + v * 37 % 200), uint8_t(90 + v * 11 % 150), uint8_t(200 - v * 7 % 180)};
            for (size_t k = 0; k < f.size(); ++k) {
                if (ascii) text(k ? " %.9g" : "%.9g", double(f[k]));
                else raw(&f[k], 4, big);
            }
            if (ascii) text(" %d %d %d\n", rgb[0], rgb[1], rgb[2]);
            else raw(rgb, 1, big), raw(rgb + 1, 1, big), raw(rgb + 2, 1, big);
        }
        for (const glm::uvec3& t : m.triangles) {
            if (ascii) { text("3 %u %u %u\n", t.x, t.y, t.z); continue; }
            o += char(3);
            for (int k = 0; k < 3; ++k) { const int32_t i = int32_t(t[k]); raw(&i, 4, big); }
        }
    } else if (format == "obj") {
        if (!mtl.empty()) o += "mtllib " + mtl + "\n";
        for (const glm::vec3& p : m.positions) text("v %.9g %.9g %.9g\n", double(p.x), double(p.y), double(p.z));
        if (uv) for (const glm::vec2& t : m.uvs) text("vt %.9g %.9g\n", double(t.x), double(1.0f - t.y));
        if (nrm) for (const glm::vec3& n : m.normals) text("vn %.9g %.9g %.9g\n", double(n.x), double(n.y), double(n.z));
        if (!mtl.empty()) o += "usemtl " + (m.materials.empty() || m.materials[0].name.empty() ? std::string("wool") : m.materials[0].name) + "\n";
        for (const glm::uvec3& t : m.triangles) {
            o += "f";
            for (int k = 0; k < 3; ++k) {
                const unsigned i = t[k] + 1;
                if (uv && nrm) text(" %u/%u/%u", i, i, i);
                else if (uv) text(" %u/%u", i, i);
                else if (nrm) text(" %u//%u", i, i);
                else text(" %u", i);
            }
            o += "\n";
        }
    } else if (format == "stl" || format == "stl-binary") {
        const bool ascii = format == "stl";
        if (ascii) o = "solid felt\n";
        else {
            o.assign(80, '\0');
            o.replace(0, 16, "binary felt mesh");
            const uint32_t n = uint32_t(m.triangles.size());
            raw(&n, 4, false);
        }
        for (const glm::uvec3& t : m.triangles) {
            const glm::vec3 a = m.positions[t.x], bb = m.positions[t.y], c = m.positions[t.z];
            glm::vec3 n = glm::cross(bb - a, c - a);
            n = glm::length(n) > 0.0f ? glm::normalize(n) : glm::vec3(0, 0, 1);
            if (ascii) {
                text("facet normal %.9g %.9g %.9g\n outer loop\n", double(n.x), double(n.y), double(n.z));
                for (const glm::vec3& p : {a, bb, c}) text("  vertex %.9g %.9g %.9g\n", double(p.x), double(p.y), double(p.z));
                o += " endloop\nendfacet\n";
            } else {
                for (const glm::vec3& p : {n, a, bb, c}) raw(&p, 12, false);
                o += std::string(2, '\0');
            }
        }
        if (ascii) o += "endsolid felt\n";
    } else if (format == "dae") {
        o = "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<COLLADA xmlns=\"http://www.collada.org/2005/11/COLLADASchema\" version=\"1.4.1\">\n"
            "<asset><unit name=\"meter\" meter=\"1\"/><up_axis>Y_UP</up_axis></asset>\n<library_geometries><geometry id=\"m\"><mesh>\n";
        auto source = [&](const char* id, const float* f, size_t n, int stride, const char* names) {
            text("<source id=\"%s\"><float_array id=\"%s-a\" count=\"%zu\">", id, id, n * size_t(stride));
            for (size_t k = 0; k < n * size_t(stride); ++k) text(k ? " %.9g" : "%.9g", double(f[k]));
            text("</float_array><technique_common><accessor source=\"#%s-a\" count=\"%zu\" stride=\"%d\">", id, n, stride);
            for (const char* c = names; *c; ++c) text("<param name=\"%c\" type=\"float\"/>", *c);
            o += "</accessor></technique_common></source>\n";
        };
        source("p", &m.positions[0].x, m.positions.size(), 3, "XYZ");
        if (nrm) source("n", &m.normals[0].x, m.normals.size(), 3, "XYZ");
        std::vector<float> st;
        for (const glm::vec2& t : m.uvs) st.insert(st.end(), {t.x, 1.0f - t.y});
        if (uv) source("t", st.data(), m.uvs.size(), 2, "ST");
        o += "<vertices id=\"v\"><input semantic=\"POSITION\" source=\"#p\"/></vertices>\n";
        text("<triangles count=\"%zu\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>", m.triangles.size());
        if (nrm) o += "<input semantic=\"NORMAL\" source=\"#n\" offset=\"0\"/>";
        if (uv) o += "<input semantic=\"TEXCOORD\" source=\"#t\" offset=\"0\" set=\"0\"/>";
        o += "<p>";
        for (size_t t = 0; t < m.triangles.size(); ++t) text(t ? " %u %u %u" : "%u %u %u", m.triangles[t].x, m.triangles[t].y, m.triangles[t].z);
        o += "</p></triangles>\n</mesh></geometry></library_geometries>\n"
             "<library_visual_scenes><visual_scene id=\"s\"><node id=\"n\"><instance_geometry url=\"#m\"/></node></visual_scene></library_visual_scenes>\n"
             "<scene><instance_visual_scene url=\"#s\"/></scene>\n</COLLADA>\n";
    } else {
        throw Error(Phase::Usage, "unknown model format '" + format + "'");
    }
    return o;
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
