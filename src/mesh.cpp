// Felt on a textured triangle model (the paper's future work: "a felt sculpture from an arbitrary model"):
// MeshSurface places roots over the surface, gives each its tangent frame, colour, Eq. 4 edge gradient and
// coverage, and bends the strands grown in a root's tangent plane onto the surface.
#include "felt.h"
#include "model_internal.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace felt {

// ------------------------------------------------------------------------------------------------
// Model housekeeping, after any reader.

namespace detail {

namespace {
template <int N> bool finite(const glm::vec<N, float>& v) {
    for (int k = 0; k < N; ++k)
        if (!std::isfinite(v[k])) return false;
    return true;
}
}  // namespace

std::vector<uint32_t> weldPositions(const std::vector<glm::vec3>& p, uint32_t& count) {
    std::vector<uint32_t> order(p.size());
    std::iota(order.begin(), order.end(), 0u);
    auto less = [&](uint32_t a, uint32_t b) {
        if (p[a].x != p[b].x) return p[a].x < p[b].x;
        if (p[a].y != p[b].y) return p[a].y < p[b].y;
        if (p[a].z != p[b].z) return p[a].z < p[b].z;
        return a < b;
    };
    std::sort(order.begin(), order.end(), less);
    std::vector<uint32_t> id(p.size());
    count = 0;
    for (size_t i = 0; i < order.size(); ++i) {
        if (i > 0 && p[order[i]] != p[order[i - 1]]) ++count;
        id[order[i]] = count;
    }
    if (!p.empty()) ++count;
    return id;
}

void finishModel(Model& m, const std::string& path) {
    const size_t nv = m.positions.size();
    if (m.normals.size() != nv) m.normals.assign(nv, glm::vec3(0.0f));
    if (m.materials.empty()) m.materials.push_back(Material{glm::vec4(1.0f), -1, "default"});
    if (m.triangleMaterial.size() != m.triangles.size()) m.triangleMaterial.assign(m.triangles.size(), 0);
    // Triangles with a non-finite or repeated corner, or no area, carry no surface: dropped.
    size_t nonFinite = 0, degenerate = 0, kept = 0;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        const glm::uvec3 tri = m.triangles[t];
        const glm::vec3 a = m.positions[tri.x], b = m.positions[tri.y], c = m.positions[tri.z];
        if (!(finite(a) && finite(b) && finite(c))) { ++nonFinite; continue; }
        if (!(glm::length(glm::cross(b - a, c - a)) > 0.0f)) { ++degenerate; continue; }
        m.triangles[kept] = tri;
        m.triangleMaterial[kept] = std::min<uint32_t>(m.triangleMaterial[t], uint32_t(m.materials.size() - 1));
        ++kept;
    }
    m.triangles.resize(kept);
    m.triangleMaterial.resize(kept);
    if (nonFinite) m.warnings.push_back("dropped " + std::to_string(nonFinite) + " triangles with NaN or infinite positions");
    if (degenerate) m.warnings.push_back("dropped " + std::to_string(degenerate) + " triangles with no area");
    if (m.triangles.empty())
        throw Error(Phase::Input, "'" + path + "' has no triangles to grow felt on" +
                                      (m.warnings.empty() ? std::string() : " (" + m.warnings.front() + ")"));
    for (glm::vec2& uv : m.uvs)
        if (!finite(uv)) uv = glm::vec2(0.0f);
    // Only the materials (and textures) triangles use, in their order.
    {
        std::vector<int> newMat(m.materials.size(), -1), newTex(m.textures.size(), -1);
        std::vector<Material> mats;
        for (uint32_t& tm : m.triangleMaterial) {
            if (newMat[tm] < 0) { newMat[tm] = int(mats.size()); mats.push_back(m.materials[tm]); }
            tm = uint32_t(newMat[tm]);
        }
        std::vector<Texture> texs;
        for (Material& mat : mats)
            if (mat.texture >= 0) {
                if (newTex[size_t(mat.texture)] < 0) { newTex[size_t(mat.texture)] = int(texs.size()); texs.push_back(std::move(m.textures[size_t(mat.texture)])); }
                mat.texture = newTex[size_t(mat.texture)];
            }
        m.materials = std::move(mats);
        m.textures = std::move(texs);
    }
    // Missing normals: area-weighted face normals over all vertices at one position (smooth).
    uint32_t groups = 0;
    const std::vector<uint32_t> weld = weldPositions(m.positions, groups);
    std::vector<glm::dvec3> acc(groups, glm::dvec3(0.0));
    m.boundsMin = glm::vec3(INFINITY);
    m.boundsMax = glm::vec3(-INFINITY);
    m.area = 0.0;
    for (const glm::uvec3& t : m.triangles) {
        const glm::dvec3 a(m.positions[t.x]), b(m.positions[t.y]), c(m.positions[t.z]);
        const glm::dvec3 n = glm::cross(b - a, c - a);  // |n| = twice the area
        m.area += 0.5 * glm::length(n);
        for (uint32_t v : {t.x, t.y, t.z}) {
            acc[weld[v]] += n;
            m.boundsMin = glm::min(m.boundsMin, m.positions[v]);
            m.boundsMax = glm::max(m.boundsMax, m.positions[v]);
        }
    }
    for (size_t v = 0; v < nv; ++v) {
        const glm::vec3 given = m.normals[v];
        if (finite(given) && glm::length(given) > 0.5f) { m.normals[v] = glm::normalize(given); continue; }
        const glm::dvec3 s = acc[weld[v]];
        m.normals[v] = glm::length(s) > 0.0 ? glm::vec3(glm::normalize(s)) : glm::vec3(0, 0, 1);
    }
}

}  // namespace detail

void scaleModel(Model& m, float size) {
    const glm::vec3 ext = m.boundsMax - m.boundsMin;
    const float longest = std::max({ext.x, ext.y, ext.z});
    if (!(longest > 0.0f) || !(size > 0.0f)) return;
    const float k = size / longest;
    for (glm::vec3& p : m.positions) p *= k;
    m.boundsMin *= k;
    m.boundsMax *= k;
    m.area *= double(k) * double(k);
}

namespace {
// The texel at or below x of a bilinear lookup, int(floor(x)), and x's fraction past it: defined for any
// float (float -> int is undefined for NaN and past int's range: a NaN or a huge UV of a model). Every
// real lookup takes the first line. Far out, floor(x) is an integer-valued float that fmod reduces
// exactly to one period of the wrap (two texture widths: a mirror's period too), or a clamp's edge, so
// the texel is the one the wrap gives it; NaN and the infinities look up texel 0.
struct Tap { int i; float t; };
Tap texelTap(float x, int n, Texture::Wrap w) {
    const float f = std::floor(x);
    if (std::fabs(f) < 1e9f) return {int(f), x - f};
    if (!std::isfinite(f)) return {0, 0.0f};
    return {int(w == Texture::Clamp ? std::clamp(f, -1.0f, float(n)) : std::fmod(f, 2.0f * float(n))), 0.0f};
}
}  // namespace

glm::vec4 sampleTexture(const Texture& t, glm::vec2 uv) {
    const Image& im = t.image;
    if (im.width <= 0 || im.height <= 0) return glm::vec4(1.0f);
    const Tap tu = texelTap(uv.x * float(im.width) - 0.5f, im.width, t.wrapU), tv = texelTap(uv.y * float(im.height) - 0.5f, im.height, t.wrapV);
    const float tx = tu.t, ty = tv.t;
    auto wrap = [](int i, int n, Texture::Wrap w) {
        if (w == Texture::Clamp) return std::clamp(i, 0, n - 1);
        if (w == Texture::Mirror) { const int p = 2 * n, k = ((i % p) + p) % p; return k < n ? k : p - 1 - k; }
        return ((i % n) + n) % n;
    };
    auto at = [&](int xx, int yy) { return im.at(wrap(xx, im.width, t.wrapU), wrap(yy, im.height, t.wrapV)); };
    const int x0 = tu.i, y0 = tv.i;
    const glm::vec4 top = at(x0, y0) * (1.0f - tx) + at(x0 + 1, y0) * tx;
    const glm::vec4 bottom = at(x0, y0 + 1) * (1.0f - tx) + at(x0 + 1, y0 + 1) * tx;
    return top * (1.0f - ty) + bottom * ty;
}

glm::vec4 coreColor(const Model& m, uint32_t material, glm::vec2 uv, glm::vec4 vertexColor) {
    const Material& mat = m.materials[std::min<size_t>(material, m.materials.size() - 1)];
    glm::vec4 c = mat.baseColor * vertexColor;
    if (mat.texture >= 0 && !m.uvs.empty()) c *= sampleTexture(m.textures[size_t(mat.texture)], uv);
    return c;
}

double modelRoots(const FiberSettings& s) { return s.roots > 0 ? double(s.roots) : kModelRoots; }

float modelPitch(double area, const FiberSettings& s) { return float(std::sqrt(area / kModelRoots) / double(s.scale)); }

// ------------------------------------------------------------------------------------------------

namespace {

constexpr uint64_t kRootStream = uint64_t(0x5007) << 32;  // root placement's own random streams

// One level of a texture's mip chain: linear RGBA and the Sobel gradient of its display luminance times
// alpha (as ImagePlane has it), in texels of this level.
struct Level {
    int w = 0, h = 0;
    std::vector<glm::vec4> rgba;
    std::vector<glm::vec2> grad;  // (d/du, d/dv) in texel units, Sobel-scaled (a full step: 4)
};

struct Mip {
    std::vector<Level> levels;
    Texture::Wrap wrapU = Texture::Repeat, wrapV = Texture::Repeat;
};

int wrapIndex(int i, int n, Texture::Wrap w) {
    if (w == Texture::Clamp) return std::clamp(i, 0, n - 1);
    if (w == Texture::Mirror) {
        const int p = 2 * n;
        int k = ((i % p) + p) % p;
        return k < n ? k : p - 1 - k;
    }
    return ((i % n) + n) % n;
}

Mip buildMip(const Texture& t, bool gradients) {
    Mip m;
    m.wrapU = t.wrapU;
    m.wrapV = t.wrapV;
    Level base;
    base.w = t.image.width;
    base.h = t.image.height;
    base.rgba = t.image.pixels;
    m.levels.push_back(std::move(base));
    while (m.levels.back().w > 1 || m.levels.back().h > 1) {
        const Level& a = m.levels.back();
        Level b;
        b.w = std::max(1, a.w / 2);
        b.h = std::max(1, a.h / 2);
        b.rgba.resize(size_t(b.w) * b.h);
        for (int y = 0; y < b.h; ++y)
            for (int x = 0; x < b.w; ++x) {
                glm::vec4 s(0.0f);
                for (int dy = 0; dy < 2; ++dy)
                    for (int dx = 0; dx < 2; ++dx)
                        s += a.rgba[size_t(std::min(2 * y + dy, a.h - 1)) * a.w + size_t(std::min(2 * x + dx, a.w - 1))];
                b.rgba[size_t(y) * b.w + x] = 0.25f * s;
            }
        m.levels.push_back(std::move(b));
    }
    if (gradients)
        for (Level& L : m.levels) {
            std::vector<float> lum(L.rgba.size());
            for (size_t p = 0; p < lum.size(); ++p) {
                const glm::vec4& c = L.rgba[p];
                lum[p] = linearToSrgb(0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b) * c.a;
            }
            auto at = [&](int x, int y) { return lum[size_t(wrapIndex(y, L.h, m.wrapV)) * L.w + size_t(wrapIndex(x, L.w, m.wrapU))]; };
            L.grad.resize(lum.size());
            parallelFor(0, size_t(L.h), [&](size_t y0, size_t y1) {
                for (int y = int(y0); y < int(y1); ++y)
                    for (int x = 0; x < L.w; ++x) {
                        const float gx = (at(x + 1, y - 1) + 2 * at(x + 1, y) + at(x + 1, y + 1)) - (at(x - 1, y - 1) + 2 * at(x - 1, y) + at(x - 1, y + 1));
                        const float gy = (at(x - 1, y + 1) + 2 * at(x, y + 1) + at(x + 1, y + 1)) - (at(x - 1, y - 1) + 2 * at(x, y - 1) + at(x + 1, y - 1));
                        L.grad[size_t(y) * L.w + x] = {gx, gy};
                    }
            }, 16);
        }
    return m;
}

// Bilinear lookup at (u, v) (v down the image, as glTF has it) of one level's array.
template <class T> T bilinear(const Level& L, const std::vector<T>& a, glm::vec2 uv, const Mip& m) {
    const Tap tu = texelTap(uv.x * float(L.w) - 0.5f, L.w, m.wrapU), tv = texelTap(uv.y * float(L.h) - 0.5f, L.h, m.wrapV);
    const float tx = tu.t, ty = tv.t;
    const int x0 = tu.i, y0 = tv.i;
    auto at = [&](int xx, int yy) { return a[size_t(wrapIndex(yy, L.h, m.wrapV)) * L.w + size_t(wrapIndex(xx, L.w, m.wrapU))]; };
    const T top = at(x0, y0) * (1.0f - tx) + at(x0 + 1, y0) * tx;
    const T bottom = at(x0, y0 + 1) * (1.0f - tx) + at(x0 + 1, y0 + 1) * tx;
    return top * (1.0f - ty) + bottom * ty;
}

struct Tri {
    glm::vec3 p0{0.0f}, b1{0.0f}, b2{0.0f};  // barycentrics of q: u = dot(q - p0, b1), v = dot(q - p0, b2)
    glm::vec3 faceN{0.0f};
    uint32_t v[3] = {0, 0, 0};              // model vertices
    uint32_t w[3] = {0, 0, 0};              // welded ids: the shell normals
    int32_t nb[3] = {-1, -1, -1};           // the triangle across edge k (opposite corner k), -1: none
    // UV mapping on this triangle: J = (dP/du, dP/dv), and the gradient map J (J^T J)^-1 as its two
    // columns; uvOk is false without UVs or with a degenerate mapping.
    glm::vec3 dPdu{0.0f}, dPdv{0.0f}, gU{0.0f}, gV{0.0f};
    bool uvOk = false;
    float lod = 0.0f;                       // the texture level (fractional) whose texel is a root's spacing
};

struct RootData {
    uint32_t tri = 0;
    glm::vec3 bary{1, 0, 0};
    glm::vec3 pos{0.0f};
    Root root;
};

// Closest point of triangle abc to q, as barycentrics (Ericson, Real-Time Collision Detection, 5.1.5).
glm::vec3 closestBary(glm::vec3 q, glm::vec3 a, glm::vec3 b, glm::vec3 c) {
    const glm::vec3 ab = b - a, ac = c - a, ap = q - a;
    const float d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
    const glm::vec3 bp = q - b;
    const float d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
    const float vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) { const float v = d1 / (d1 - d3); return {1 - v, v, 0}; }
    const glm::vec3 cp = q - c;
    const float d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
    const float vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) { const float w = d2 / (d2 - d6); return {1 - w, 0, w}; }
    const float va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) { const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6)); return {0, 1 - w, w}; }
    const float denom = 1.0f / (va + vb + vc);
    const float v = vb * denom, w = vc * denom;
    return {1 - v - w, v, w};
}

}  // namespace

// What the walk and the interpolation read of a triangle, in one place (they run per strand vertex, in
// millions): the barycentric basis, the corners, their shell normals, the neighbours.
struct HotTri {
    glm::vec3 p0, b1, b2;
    glm::vec3 p1, p2;
    glm::vec3 n0, n1, n2;
    int32_t nb[3];
};

struct MeshSurface::Impl {
    const Model& model;
    std::vector<Tri> tris;
    std::vector<HotTri> hot;         // per triangle, from tris and shellN
    std::vector<glm::vec3> shellN;   // per welded id
    std::vector<uint32_t> weld;      // per model vertex: its welded id
    std::vector<Mip> mips;           // per texture
    std::vector<RootData> roots;
    float spacing = 0.0f;            // metres between a layer's roots
    bool directed = false;

    explicit Impl(const Model& m) : model(m) {}

    // The constructor's steps, in order.
    void buildTriangles();
    void buildHot();
    void loadTextures(const FiberSettings& s);
    void placeRoots(const FiberSettings& s, uint64_t seed);
    void frameRoots();

    glm::vec3 position(uint32_t t, glm::vec3 b) const {
        const HotTri& H = hot[t];
        return H.p0 * b.x + H.p1 * b.y + H.p2 * b.z;
    }
    glm::vec3 normal(uint32_t t, glm::vec3 b) const {
        const HotTri& H = hot[t];
        const glm::vec3 n = H.n0 * b.x + H.n1 * b.y + H.n2 * b.z;
        const float l = glm::length(n);
        return l > 1e-12f ? n / l : tris[t].faceN;
    }

    // Roots repel their neighbours within 2 spacings (a smooth kernel, only between roots whose
    // normals agree, so the two sides of a thin part leave each other alone), each moving in its tangent
    // plane but staying on its own triangle, so every triangle keeps its share of roots (systematic
    // sampling gave it). Jacobi steps
    // (all moves from the same positions), neighbours from a uniform grid filled in root order: the result
    // does not depend on the schedule.
    void relax(int steps = 6) {
        const size_t n = roots.size();
        if (n < 2 || !(spacing > 0.0f)) return;
        const float r0 = 2.0f * spacing, step = 0.15f * spacing, maxMove = 0.3f * spacing;
        // Neighbours once, within r0 and half a spacing more: the steps move roots by fractions of a
        // spacing, and one that comes into range later only misses some of a step's push.
        const float reach = r0 + 0.5f * spacing;
        glm::vec3 lo(INFINITY), hi(-INFINITY);
        for (const RootData& r : roots) { lo = glm::min(lo, r.pos); hi = glm::max(hi, r.pos); }
        const glm::vec3 ext = (hi - lo) / reach;
        const double cells = (double(ext.x) + 2) * (double(ext.y) + 2) * (double(ext.z) + 2);
        if (!(cells < 64.0 * 1024 * 1024)) return;  // a model far larger than its roots' spacing: as placed
        const glm::ivec3 dim = glm::ivec3(ext) + 1;
        auto cellOf = [&](glm::vec3 p) { return glm::clamp(glm::ivec3((p - lo) / reach), glm::ivec3(0), dim - 1); };
        auto cellIndex = [&](glm::ivec3 c) { return size_t(c.x) + size_t(dim.x) * (size_t(c.y) + size_t(dim.y) * size_t(c.z)); };
        std::vector<uint32_t> start(size_t(dim.x) * dim.y * dim.z + 1, 0), list(n);
        for (const RootData& r : roots) ++start[cellIndex(cellOf(r.pos)) + 1];
        for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
        {
            std::vector<uint32_t> fill(start.begin(), start.end() - 1);
            for (size_t i = 0; i < n; ++i) list[fill[cellIndex(cellOf(roots[i].pos))]++] = uint32_t(i);
        }
        std::vector<glm::vec3> normals(n);
        parallelFor(0, n, [&](size_t b, size_t e) {
            for (size_t i = b; i < e; ++i) normals[i] = normal(roots[i].tri, roots[i].bary);
        }, 1024);
        // Candidates per root: in reach, facing the same way. Counted, then filled (CSR), in root order.
        std::vector<uint32_t> nbStart(n + 1, 0);
        auto scan = [&](size_t i, auto&& take) {
            const glm::ivec3 c = cellOf(roots[i].pos);
            for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const glm::ivec3 q = c + glm::ivec3(dx, dy, dz);
                        if (glm::any(glm::lessThan(q, glm::ivec3(0))) || glm::any(glm::greaterThanEqual(q, dim))) continue;
                        const size_t cell = cellIndex(q);
                        for (uint32_t k = start[cell]; k < start[cell + 1]; ++k) {
                            const uint32_t o = list[k];
                            if (o != i && glm::dot(normals[i], normals[o]) >= 0.5f && glm::length(roots[o].pos - roots[i].pos) < reach) take(o);
                        }
                    }
        };
        parallelFor(0, n, [&](size_t b, size_t e) {
            for (size_t i = b; i < e; ++i) {
                uint32_t k = 0;
                scan(i, [&](uint32_t) { ++k; });
                nbStart[i + 1] = k;
            }
        }, 1024);
        for (size_t i = 0; i < n; ++i) nbStart[i + 1] += nbStart[i];
        std::vector<uint32_t> nb(nbStart[n]);
        parallelFor(0, n, [&](size_t b, size_t e) {
            for (size_t i = b; i < e; ++i) {
                uint32_t k = nbStart[i];
                scan(i, [&](uint32_t o) { nb[k++] = o; });
            }
        }, 1024);
        std::vector<RootData> next(roots);
        for (int it = 0; it < steps; ++it) {
            parallelFor(0, n, [&](size_t b, size_t e) {
                for (size_t i = b; i < e; ++i) {
                    const glm::vec3 p = roots[i].pos, N = normals[i];
                    glm::vec3 push(0.0f);
                    for (uint32_t k = nbStart[i]; k < nbStart[i + 1]; ++k) {
                        const glm::vec3 d = p - roots[nb[k]].pos;
                        const float l = glm::length(d);
                        if (!(l < r0) || !(l > 0.0f)) continue;
                        const float w = 1.0f - l / r0;
                        push += d / l * (w * w);
                    }
                    // A border of an open surface repels like a mirror image of the root across it, so
                    // roots do not crowd against it for want of neighbours beyond.
                    const Tri& T = tris[roots[i].tri];
                    for (int k = 0; k < 3; ++k) {
                        if (T.nb[k] >= 0) continue;
                        const glm::vec3 a = model.positions[T.v[(k + 1) % 3]], bb = model.positions[T.v[(k + 2) % 3]];
                        const glm::vec3 ab = bb - a;
                        const float t = std::clamp(glm::dot(p - a, ab) / glm::dot(ab, ab), 0.0f, 1.0f);
                        const glm::vec3 d = p - (a + ab * t);
                        const float l = 2.0f * glm::length(d);
                        if (!(l < r0) || !(l > 0.0f)) continue;
                        const float w = 1.0f - l / r0;
                        push += 2.0f * d / l * (w * w);
                    }
                    push -= N * glm::dot(N, push);  // in the tangent plane
                    glm::vec3 move = push * step;
                    const float len = glm::length(move);
                    if (len > maxMove) move *= maxMove / len;
                    RootData& r = next[i];
                    r = roots[i];
                    r.bary = closestBary(p + move, model.positions[T.v[0]], model.positions[T.v[1]], model.positions[T.v[2]]);
                    r.pos = position(r.tri, r.bary);
                }
            }, 256);
            std::swap(roots, next);
        }
    }

    // Moves the surface point (tri, bary) toward target (a point near the surface): project it onto the
    // triangle's plane and, while that falls outside, step into the neighbour across the edge it left
    // by. At a border, a fold or after a step back, it stops at the closest point of the triangle.
    void walk(uint32_t& tri, glm::vec3& bary, glm::vec3 target) const {
        int32_t from = -1;
        for (int it = 0; it < 64; ++it) {
            const HotTri& T = hot[tri];
            const glm::vec3 d = target - T.p0;
            const float u = glm::dot(d, T.b1), v = glm::dot(d, T.b2), w = 1.0f - u - v;
            int edge = 0;
            float worst = w;
            if (u < worst) { worst = u; edge = 1; }
            if (v < worst) { worst = v; edge = 2; }
            if (worst >= -1e-6f) {
                bary = glm::max(glm::vec3(w, u, v), glm::vec3(0.0f));
                bary /= bary.x + bary.y + bary.z;
                return;
            }
            const int32_t next = T.nb[edge];
            if (next < 0 || next == from) break;
            from = int32_t(tri);
            tri = uint32_t(next);
        }
        const HotTri& T = hot[tri];
        bary = closestBary(target, T.p0, T.p1, T.p2);
    }
};

MeshSurface::~MeshSurface() = default;
size_t MeshSurface::rootCount() const { return impl_->roots.size(); }
Root MeshSurface::root(size_t id) const { return impl_->roots[id].root; }
uint32_t MeshSurface::rootTriangle(size_t id) const { return impl_->roots[id].tri; }
float MeshSurface::rootPitch() const { return impl_->spacing; }
bool MeshSurface::directedEdges() const { return impl_->directed; }

// Shell normals over welded positions (so strands cross UV seams and hard edges without a crack), and
// triangle adjacency over welded edges (manifold edges only: a border or an edge of 3+ triangles stops a
// walk); per triangle its barycentric basis and, with UVs, its UV Jacobian.
void MeshSurface::Impl::buildTriangles() {
    const Model& m = model;
    const size_t nt = m.triangles.size();
    const bool uvs = m.uvs.size() == m.positions.size();
    uint32_t groups = 0;
    weld = detail::weldPositions(m.positions, groups);
    std::vector<glm::vec3> acc(groups, glm::vec3(0.0f));
    for (size_t v = 0; v < m.positions.size(); ++v) acc[weld[v]] += m.normals[v];
    shellN.resize(groups);
    for (uint32_t g = 0; g < groups; ++g) shellN[g] = glm::length(acc[g]) > 1e-12f ? glm::normalize(acc[g]) : glm::vec3(0, 0, 1);
    tris.resize(nt);
    struct Edge { uint32_t a, b, tri, k; };
    std::vector<Edge> edges;
    edges.reserve(nt * 3);
    for (size_t t = 0; t < nt; ++t) {
        Tri& T = tris[t];
        const glm::uvec3 tv = m.triangles[t];
        T.v[0] = tv.x; T.v[1] = tv.y; T.v[2] = tv.z;
        for (int k = 0; k < 3; ++k) T.w[k] = weld[T.v[k]];
        const glm::vec3 p0 = m.positions[tv.x], e1 = m.positions[tv.y] - p0, e2 = m.positions[tv.z] - p0;
        const glm::vec3 n = glm::cross(e1, e2);
        const float n2 = glm::dot(n, n);
        T.p0 = p0;
        T.b1 = glm::cross(e2, n) / n2;
        T.b2 = glm::cross(n, e1) / n2;
        T.faceN = glm::normalize(n);
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = T.w[(k + 1) % 3], b = T.w[(k + 2) % 3];  // edge opposite corner k
            edges.push_back({std::min(a, b), std::max(a, b), uint32_t(t), uint32_t(k)});
        }
        if (uvs) {
            const glm::vec2 u0 = m.uvs[tv.x], du1 = m.uvs[tv.y] - u0, du2 = m.uvs[tv.z] - u0;
            const float det = du1.x * du2.y - du2.x * du1.y;
            if (std::fabs(det) > 1e-12f) {
                // J = dP * dU^-1
                const float inv = 1.0f / det;
                T.dPdu = (e1 * du2.y - e2 * du1.y) * inv;
                T.dPdv = (e2 * du1.x - e1 * du2.x) * inv;
                const float a = glm::dot(T.dPdu, T.dPdu), b = glm::dot(T.dPdu, T.dPdv), c = glm::dot(T.dPdv, T.dPdv);
                const float jd = a * c - b * b;
                if (jd > 0.0f && std::isfinite(jd)) {
                    // J (J^T J)^-1: columns (c dPdu - b dPdv, a dPdv - b dPdu) / jd
                    T.gU = (T.dPdu * c - T.dPdv * b) / jd;
                    T.gV = (T.dPdv * a - T.dPdu * b) / jd;
                    T.uvOk = true;
                }
            }
        }
    }
    std::sort(edges.begin(), edges.end(), [](const Edge& x, const Edge& y) {
        return x.a != y.a ? x.a < y.a : x.b != y.b ? x.b < y.b : x.tri != y.tri ? x.tri < y.tri : x.k < y.k;
    });
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].a == edges[i].a && edges[j].b == edges[i].b) ++j;
        if (j - i == 2) {
            tris[edges[i].tri].nb[edges[i].k] = int32_t(edges[i + 1].tri);
            tris[edges[i + 1].tri].nb[edges[i + 1].k] = int32_t(edges[i].tri);
        }
        i = j;
    }
}

// The walks' compact copy of every triangle (HotTri).
void MeshSurface::Impl::buildHot() {
    hot.resize(tris.size());
    for (size_t t = 0; t < tris.size(); ++t) {
        const Tri& T = tris[t];
        HotTri& H = hot[t];
        H.p0 = T.p0;
        H.b1 = T.b1;
        H.b2 = T.b2;
        H.p1 = model.positions[T.v[1]];
        H.p2 = model.positions[T.v[2]];
        H.n0 = shellN[T.w[0]];
        H.n1 = shellN[T.w[1]];
        H.n2 = shellN[T.w[2]];
        for (int k = 0; k < 3; ++k) H.nb[k] = T.nb[k];
    }
}

// Textures, with their gradients where directed layers will use them.
void MeshSurface::Impl::loadTextures(const FiberSettings& s) {
    const Model& m = model;
    bool anyTexture = false;
    for (uint32_t t = 0; t < m.triangles.size() && !anyTexture; ++t) anyTexture = m.materials[m.triangleMaterial[t]].texture >= 0;
    directed = m.uvs.size() == m.positions.size() && anyTexture;
    for (const Texture& t : m.textures) mips.push_back(buildMip(t, directed && (s.directedLayers > 0 || (s.uprightLayers > 0 && s.lean > 0.0f))));
}

// Roots per triangle by systematic sampling of the cumulative area: each triangle gets the floor or the
// ceiling of its expected share, whatever its size; then each triangle's texture level, and its roots.
void MeshSurface::Impl::placeRoots(const FiberSettings& s, uint64_t seed) {
    const Model& m = model;
    const size_t nt = m.triangles.size();
    const double total = modelRoots(s);
    spacing = float(std::sqrt(m.area / std::max(total, 1.0)));
    const double density = total / m.area;
    std::vector<uint32_t> first(nt + 1, 0);
    {
        const double u0 = Rng(seed, kRootStream, 0).uniform();
        double cum = 0.0;
        long long prev = 0;
        for (size_t t = 0; t < nt; ++t) {
            const glm::vec3 e1 = m.positions[m.triangles[t].y] - m.positions[m.triangles[t].x];
            const glm::vec3 e2 = m.positions[m.triangles[t].z] - m.positions[m.triangles[t].x];
            cum += 0.5 * double(glm::length(glm::cross(e1, e2))) * density;
            const long long upto = (long long)std::floor(cum + u0);
            first[t + 1] = first[t] + uint32_t(std::max(0LL, upto - prev));
            prev = std::max(prev, upto);
        }
    }
    roots.resize(first[nt]);
    // Texture level per triangle: the one whose texel on the surface is about a root's spacing.
    for (size_t t = 0; t < nt; ++t) {
        Tri& T = tris[t];
        const Material& mat = m.materials[m.triangleMaterial[t]];
        if (!T.uvOk || mat.texture < 0) continue;
        const Level& L0 = mips[size_t(mat.texture)].levels[0];
        const float texel = std::sqrt(glm::length(glm::cross(T.dPdu, T.dPdv)) / (float(L0.w) * float(L0.h)));
        const float levels = float(mips[size_t(mat.texture)].levels.size() - 1);
        T.lod = texel > 0.0f ? std::clamp(std::log2(spacing / texel), 0.0f, levels) : 0.0f;
    }
    // Inside a triangle: the R2 sequence (Roberts 2018, the plastic number) from a random offset, mapped
    // by area (Osada et al. 2002: distance sqrt(u) from corner A, v across) with A the corner opposite the
    // shortest edge. The sequence's first coordinate is a Weyl sequence, evenly spread on its own, so even a
    // sliver's few roots spread along its length instead of bunching.
    const double g = 1.32471795724474602596, a1 = 1.0 / g, a2 = 1.0 / (g * g);
    parallelFor(0, nt, [&](size_t b, size_t e) {
        for (size_t t = b; t < e; ++t) {
            const uint32_t n = first[t + 1] - first[t];
            if (!n) continue;
            Rng rng(seed, kRootStream + 1, t);
            const double ox = rng.uniform(), oy = rng.uniform();
            const glm::vec3 p[3] = {m.positions[m.triangles[t].x], m.positions[m.triangles[t].y], m.positions[m.triangles[t].z]};
            int A = 0;  // opposite the shortest edge
            float shortest = INFINITY;
            for (int k = 0; k < 3; ++k) {
                const float l = glm::length(p[(k + 1) % 3] - p[(k + 2) % 3]);
                if (l < shortest) { shortest = l; A = k; }
            }
            for (uint32_t k = 0; k < n; ++k) {
                double u = ox + a1 * (k + 1), v = oy + a2 * (k + 1);
                u -= std::floor(u);
                v -= std::floor(v);
                const double su = std::sqrt(u);
                glm::vec3 bary(0.0f);
                bary[A] = float(1.0 - su);
                bary[(A + 1) % 3] = float(su * (1.0 - v));
                bary[(A + 2) % 3] = float(su * v);
                RootData& r = roots[first[t] + k];
                r.tri = uint32_t(t);
                r.bary = bary;
                r.pos = position(r.tri, r.bary);
            }
        }
    }, 64);
}

// Each root's frame (N the shell normal, T along +U where there is a UV mapping), colour (the material's,
// the vertex colours', the texture's at a root's footprint) and Eq. 4's gradient on the surface.
void MeshSurface::Impl::frameRoots() {
    const Model& m = model;
    const bool uvs = m.uvs.size() == m.positions.size();
    parallelFor(0, roots.size(), [&](size_t b, size_t e) {
        for (size_t id = b; id < e; ++id) {
            RootData& r = roots[id];
            const Tri& T = tris[r.tri];
            const Material& mat = m.materials[m.triangleMaterial[r.tri]];
            Root& R = r.root;
            R.N = normal(r.tri, r.bary);
            // T along +U where there is a UV mapping; else any tangent.
            glm::vec3 t0 = T.uvOk ? T.dPdu : glm::vec3(0.0f);
            t0 -= R.N * glm::dot(R.N, t0);
            if (!(glm::length(t0) > 1e-12f)) {
                const glm::vec3 ref = std::fabs(R.N.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0);
                t0 = glm::cross(ref, R.N);
            }
            R.T = glm::normalize(t0);
            R.B = glm::cross(R.N, R.T);
            glm::vec4 c = mat.baseColor;
            if (!m.colors.empty())
                c *= m.colors[T.v[0]] * r.bary.x + m.colors[T.v[1]] * r.bary.y + m.colors[T.v[2]] * r.bary.z;
            if (mat.texture >= 0 && uvs) {
                // Trilinear: the two levels around the one whose texel is a root's spacing, so a strand
                // takes the colour of its footprint, as it takes its pixel's on an image.
                const glm::vec2 uv = m.uvs[T.v[0]] * r.bary.x + m.uvs[T.v[1]] * r.bary.y + m.uvs[T.v[2]] * r.bary.z;
                const Mip& mip = mips[size_t(mat.texture)];
                const size_t l0 = size_t(T.lod), l1 = std::min(l0 + 1, mip.levels.size() - 1);
                const float t = T.lod - float(l0);
                const Level &L0 = mip.levels[l0], &L1 = mip.levels[l1];
                c *= bilinear(L0, L0.rgba, uv, mip) * (1.0f - t) + bilinear(L1, L1.rgba, uv, mip) * t;
                if (T.uvOk && !L0.grad.empty()) {
                    // Eq. 4's gradient on the surface: the texture's (per texel of a level, Sobel scaled)
                    // to per uv, through the UV Jacobian to per metre, then per root spacing, so a
                    // full-contrast edge gives |G| = 4 as on an image.
                    const glm::vec2 g0 = bilinear(L0, L0.grad, uv, mip) * glm::vec2(float(L0.w), float(L0.h));
                    const glm::vec2 g1 = bilinear(L1, L1.grad, uv, mip) * glm::vec2(float(L1.w), float(L1.h));
                    const glm::vec2 gt = g0 * (1.0f - t) + g1 * t;
                    const glm::vec3 g3 = (T.gU * gt.x + T.gV * gt.y) * spacing;
                    R.gradient = glm::vec2(glm::dot(g3, R.T), glm::dot(g3, R.B));
                }
            }
            R.color = glm::vec3(c);
            R.coverage = std::clamp(c.a, 0.0f, 1.0f);
        }
    }, 1024);
}

MeshSurface::MeshSurface(const Model& m, const FiberSettings& s, uint64_t seed) : impl_(std::make_unique<Impl>(m)) {
    // The lengths' unit follows the model's size (modelPitch), so the felt scales with the model.
    pitch = modelPitch(m.area, s);
    footprint = s.scale;
    Impl& I = *impl_;
    I.buildTriangles();
    I.buildHot();
    I.loadTextures(s);
    I.placeRoots(s, seed);
    // Across triangles the sequences know nothing of each other: where small or thin triangles meet, roots
    // can gather or leave gaps. A few steps of repulsion over the surface even them out.
    I.relax();
    I.frameRoots();
}

glm::vec3 MeshSurface::start(size_t id, glm::vec2 j) const {
    // The root's footprint: a square of the roots' spacing in its tangent plane (conform brings the
    // strand down onto the surface).
    const RootData& r = impl_->roots[id];
    const float side = impl_->spacing;
    return r.pos + r.root.T * ((j.x - 0.5f) * side) + r.root.B * ((j.y - 0.5f) * side);
}

void MeshSurface::conform(size_t id, glm::vec3* v, size_t n) const {
    // Each step of the strand, as grown in the root's frame, is re-based where the strand now is: its
    // part along the root's surface, projected onto the local tangent plane, walks over the surface; its
    // part along the root's normal changes the height, which never goes below the surface. (Projecting
    // instead of carrying a frame along costs a strand a fraction of a percent of its length where the
    // surface turns by a few degrees over it.)
    const Impl& I = *impl_;
    const RootData& r = I.roots[id];
    const glm::vec3 N0 = r.root.N;
    glm::vec3 N = N0;
    uint32_t tri = r.tri;
    glm::vec3 bary = r.bary, at = r.pos, prev = r.pos;
    float z = 0.0f;
    for (size_t k = 0; k < n; ++k) {
        const glm::vec3 d = v[k] - prev;
        prev = v[k];
        const float c = glm::dot(d, N0);
        glm::vec3 t = d - N0 * c;
        t -= N * glm::dot(N, t);
        I.walk(tri, bary, at + t);
        at = I.position(tri, bary);
        N = I.normal(tri, bary);
        z = std::max(0.0f, z + c);
        v[k] = at + N * z;
    }
}

void MeshSurface::locate(size_t id, const glm::vec3* v, size_t n, SurfacePoint* out) const {
    // conform's walk again, from the root, over the strand as it now is: each vertex's foot is where the
    // walk toward it, in the tangent plane at the previous foot, ends; its height is along the normal there.
    const Impl& I = *impl_;
    const Model& m = I.model;
    const bool uvs = m.uvs.size() == m.positions.size();
    const RootData& r = I.roots[id];
    uint32_t tri = r.tri;
    glm::vec3 bary = r.bary, at = r.pos, N = r.root.N;
    for (size_t k = 0; k < n; ++k) {
        I.walk(tri, bary, v[k] - N * glm::dot(v[k] - at, N));
        at = I.position(tri, bary);
        N = I.normal(tri, bary);
        const glm::uvec3 t = m.triangles[tri];
        out[k].uv = uvs ? m.uvs[t.x] * bary.x + m.uvs[t.y] * bary.y + m.uvs[t.z] * bary.z : glm::vec2(0.0f);
        out[k].height = std::max(0.0f, glm::dot(v[k] - at, N));
        out[k].tri = tri;
        out[k].bary = bary;
    }
}

glm::vec2 MeshSurface::uvStep(uint32_t tri, glm::vec3 d) const {
    const Tri& T = impl_->tris[tri];
    return T.uvOk ? glm::vec2(glm::dot(T.gU, d), glm::dot(T.gV, d)) : glm::vec2(0.0f);
}

float MeshSurface::uvScale(uint32_t tri) const {
    const Tri& T = impl_->tris[tri];
    return T.uvOk ? std::sqrt(glm::length(glm::cross(T.dPdu, T.dPdv))) : 0.0f;
}

glm::vec3 MeshSurface::offsetNormal(uint32_t vertex) const { return impl_->shellN[impl_->weld[vertex]]; }

glm::vec2 MeshSurface::mapUV(size_t id) const {
    // The root's UV as its colour is looked up, wrapped into [0, 1) (glTF's default repeat).
    const Impl& I = *impl_;
    const Model& m = I.model;
    if (m.uvs.size() != m.positions.size()) return glm::vec2(0.5f);
    const RootData& r = I.roots[id];
    const glm::uvec3 t = m.triangles[r.tri];
    const glm::vec2 uv = m.uvs[t.x] * r.bary.x + m.uvs[t.y] * r.bary.y + m.uvs[t.z] * r.bary.z;
    return uv - glm::floor(uv);
}

Framing MeshSurface::framing(const FiberSet& f, const PreviewSettings& s) const {
    Framing fr;
    fr.width = s.size.x > 0 ? s.size.x : 1024;
    fr.height = s.size.y > 0 ? s.size.y : fr.width;
    fr.lo = glm::min(impl_->model.boundsMin, f.vertexCount() ? f.boundsMin : impl_->model.boundsMin);
    fr.hi = glm::max(impl_->model.boundsMax, f.vertexCount() ? f.boundsMax : impl_->model.boundsMax);
    fr.depthSort = true;
    return fr;
}

}  // namespace felt
