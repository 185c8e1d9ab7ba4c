// What a .glb writes of the fibres: the segments that can be seen, and of those the vertices a strand
// needs (GlbSelection, felt.h). The preview, the .vdb and the shadow use every strand; only writeGlb
// consults this.
//
// cullHidden: a flat piece seen from its front is drawn in the painter's order (layers bottom to top:
// felt's preview, and three.js, which draws felt's blended layers in file order without depth writes).
// The preview's model of a strand (preview.cpp, drawSegment) is a line one output pixel wide whose
// coverage of a pixel is a tent, 1 - distance; a pixel's colour is "over" composited, so what a segment
// adds to a pixel is at most its alpha x coverage x colour (<= 1) x T, with T the product of (1 - alpha x
// coverage) of everything drawn after it there. A segment whose every pixel within 1 + margin output
// pixels has T < 1/255 cannot change any 8-bit pixel of the front view, nor of a view whose parallax
// between it and its cover is under the margin: it is not written. The layers are swept top to
// bottom; T is accumulated from the segments kept (a dropped one never covers anything), as an optical
// depth -ln T in integer steps, added atomically: integer sums are the same in any order, so the mask
// never depends on the threads. Each step rounds down: T is never under the true product.
//
// simplifyStrands: where a strand is nearly straight its interior vertices are dropped (greedily, from
// each kept vertex as far along as every skipped vertex lies within the tolerance of the chord, in 3D,
// and its colour within tolerance x kColorPerPixel of the chord's interpolation): the lines drawn move by less
// than a fraction of an output pixel.
#include "felt.h"

#include <atomic>
#include <cfloat>
#include <cmath>

namespace felt {

namespace {

constexpr double kDepthStep = 1.0 / 4096.0;     // optical depth per integer step
const double kHiddenDepth = std::log(255.0);    // T < 1/255
constexpr float kMaxCover = 0.9999f;            // a tent's peak: T never exactly 0 (finite depth)
// Colour tolerance per output pixel of position tolerance, linear RGB per channel (--simplify 0.25: 1/255).
constexpr float kColorPerPixel = 4.0f / 255.0f;
// A translucent layer's simplification tolerance: X / its opacity, at most this many times X (2: the
// baboon_256x300's front render r 0.989, 0.983, 0.991 against 0.992, 0.987, 0.993 at 1, and 0.986, 0.977,
// 0.988 at 4; docs/glb-size.md).
constexpr float kMaxTranslucentScale = 2.0f;

// The raster over the fibres' box, in output pixels, one optical-depth counter per pixel.
struct Raster {
    int W = 0, H = 0;
    float x0 = 0.0f, y0 = 0.0f, inv = 1.0f;   // pixel coords: (p.x - x0) * inv, (y0 - p.y) * inv
    std::vector<uint32_t> depth;
    glm::vec2 at(glm::vec3 p) const { return {(p.x - x0) * inv, (y0 - p.y) * inv}; }
};

// Calls f(x, y, d2) for each pixel centre within distance r of segment a-b (d2: that distance squared)
// until f returns true.
template <class F>
void footprint(const Raster& R, glm::vec2 a, glm::vec2 b, float r, F&& f) {
    const int xa = std::max(0, int(std::min(a.x, b.x) - r + 0.5f)), xb = std::min(R.W - 1, int(std::max(a.x, b.x) + r - 0.5f));
    const int ya = std::max(0, int(std::min(a.y, b.y) - r + 0.5f)), yb = std::min(R.H - 1, int(std::max(a.y, b.y) + r - 0.5f));
    const glm::vec2 d = b - a;
    const float len2 = glm::dot(d, d), inv = len2 > 1e-12f ? 1.0f / len2 : 0.0f, r2 = r * r;
    for (int y = ya; y <= yb; ++y)
        for (int x = xa; x <= xb; ++x) {
            const glm::vec2 q = glm::vec2(float(x) + 0.5f, float(y) + 0.5f) - a;
            const float t = std::clamp(glm::dot(q, d) * inv, 0.0f, 1.0f);
            const glm::vec2 e = q - t * d;
            const float d2 = glm::dot(e, e);
            if (d2 <= r2 && f(x, y, d2)) return;
        }
}

float alphaOf(const FiberSet& fibers, const LitFibers& lit, size_t v, size_t f, size_t L) {
    (void)f;  // LitFibers::rgba's alpha
    if (!lit.alpha.empty()) return lit.alpha[v];
    return L < lit.layerOpacity.size() ? lit.layerOpacity[L] : fibers.layerOpacity[L];
}

}  // namespace

BigArray<uint8_t> cullHidden(const FiberSet& fibers, const LitFibers& lit, float margin) {
    BigArray<uint8_t> seen;
    const size_t nf = fibers.fiberCount(), nv = fibers.vertexCount();
    // A flat piece only: one stack normal, +Z (an image). A sculpture is seen from every side.
    if (nf == 0 || fibers.normal.size() != 1 || !(fibers.normal[0].z > 0.999f) || !(fibers.pitch > 0.0f)) return seen;
    Raster R;
    R.inv = 1.0f / fibers.pitch;
    const float pad = margin + 2.0f;
    R.x0 = fibers.boundsMin.x - pad * fibers.pitch;
    R.y0 = fibers.boundsMax.y + pad * fibers.pitch;
    R.W = int(std::ceil((fibers.boundsMax.x - fibers.boundsMin.x) * R.inv + 2 * pad));
    R.H = int(std::ceil((fibers.boundsMax.y - fibers.boundsMin.y) * R.inv + 2 * pad));
    if (R.W <= 0 || R.H <= 0 || double(R.W) * R.H > 1e9) return seen;
    R.depth.assign(size_t(R.W) * size_t(R.H), 0u);
    const uint32_t hidden = uint32_t(std::ceil(kHiddenDepth / kDepthStep));
    seen.assign(nv, 0);
    for (size_t L = fibers.layerCount(); L-- > 0;) {
        const uint32_t fb = fibers.layerStart[L], fe = fibers.layerStart[L + 1];
        // Test: a segment is seen where it could add 1/255 or more to a pixel: its tent moved by up to
        // the margin covers a pixel at distance d by at most w = min(1, 1 + margin - d), under T there.
        parallelFor(fb, fe, [&](size_t b, size_t e) {
            for (size_t f = b; f < e; ++f)
                for (uint32_t v = fibers.fiberStart[f]; v + 1 < fibers.fiberStart[f + 1]; ++v) {
                    bool any = false;
                    footprint(R, R.at(fibers.positions[v]), R.at(fibers.positions[v + 1]), 1.0f + margin, [&](int x, int y, float d2) {
                        const uint32_t depth = R.depth[size_t(y) * size_t(R.W) + size_t(x)];
                        if (depth >= hidden) return false;
                        const float w = std::min(1.0f, 1.0f + margin - std::sqrt(d2));
                        any = w >= 1.0f || double(depth) * kDepthStep < kHiddenDepth + std::log(double(w));
                        return any;
                    });
                    seen[v] = any;
                }
        }, 256);
        // Cover: the kept segments' tents (the preview's coverage) times their alpha, into the depth.
        parallelFor(fb, fe, [&](size_t b, size_t e) {
            for (size_t f = b; f < e; ++f)
                for (uint32_t v = fibers.fiberStart[f]; v + 1 < fibers.fiberStart[f + 1]; ++v) {
                    if (!seen[v]) continue;
                    const float a = alphaOf(fibers, lit, v, f, L);
                    footprint(R, R.at(fibers.positions[v]), R.at(fibers.positions[v + 1]), 1.0f, [&](int x, int y, float d2) {
                        const float c = std::min((1.0f - std::sqrt(d2)) * a, kMaxCover);
                        const uint32_t k = uint32_t(-std::log1p(-double(c)) / kDepthStep);  // rounded down
                        if (k) std::atomic_ref<uint32_t>(R.depth[size_t(y) * size_t(R.W) + size_t(x)]).fetch_add(k, std::memory_order_relaxed);
                        return false;
                    });
                }
        }, 256);
    }
    return seen;
}

GlbSelection simplifyStrands(const FiberSet& fibers, const LitFibers& lit, const BigArray<uint8_t>& seen, float tolerance,
                             float maxTranslucentScale) {
    GlbSelection sel;
    const size_t nf = fibers.fiberCount(), nv = fibers.vertexCount();
    // Nothing to leave out: everything, as writeGlb writes it without a selection (the same bytes).
    auto allSeen = [&] {
        for (size_t f = 0; f < nf && !seen.empty(); ++f)
            for (uint32_t v = fibers.fiberStart[f]; v + 1 < fibers.fiberStart[f + 1]; ++v)
                if (!seen[v]) return false;
        return true;
    };
    if (!(tolerance > 0.0f) && allSeen()) return sel;
    sel.flags.assign(nv, 0);
    sel.fiberVertices.assign(nf, 0);
    // A translucent layer's strand moved by X pixels changes a pixel by its alpha times what an opaque one
    // would: its tolerance is X / alpha, at most maxTranslucentScale times X.
    std::vector<float> scale(fibers.layerCount(), 1.0f);
    for (size_t L = 0; L < scale.size(); ++L) {
        const float op = L < lit.layerOpacity.size() ? lit.layerOpacity[L] : fibers.layerOpacity[L];
        if (lit.alpha.empty() && op > 0.0f && op < 1.0f) scale[L] = std::clamp(1.0f / op, 1.0f, maxTranslucentScale);
    }
    const bool colours = lit.vertexCount() == nv;
    parallelFor(0, nf, [&](size_t b, size_t e) {
        std::vector<glm::vec3> cols;
        for (size_t f = b; f < e; ++f) {
            const float widen = scale[fibers.layerOf(f)];
            const float tol = widen * tolerance * fibers.pitch, ctol = widen * tolerance * kColorPerPixel;
            const uint32_t a = fibers.fiberStart[f], z = fibers.fiberStart[f + 1];
            if (colours && tol > 0.0f) {
                cols.resize(z - a);
                for (uint32_t v = a; v < z; ++v) cols[v - a] = lit.colorOf(fibers, v, f);
            }
            auto colour = [&](uint32_t v) { return cols.empty() ? glm::vec3(0.0f) : cols[v - a]; };
            uint32_t count = 0;
            for (uint32_t v = a; v + 1 < z;) {
                if (!seen.empty() && !seen[v]) { ++v; continue; }
                // A run of seen segments [v, w): its vertices v..w.
                uint32_t w = v + 1;
                while (w + 1 < z && (seen.empty() || seen[w])) ++w;
                uint32_t anchor = v;
                sel.flags[anchor] = GlbSelection::kWritten;
                ++count;
                while (anchor < w) {
                    uint32_t next = anchor + 1;
                    if (tol > 0.0f) {
                        // The farthest j whose skipped vertices all lie within tol of the chord anchor-j.
                        for (uint32_t j = anchor + 2; j <= w; ++j) {
                            const glm::vec3 p = fibers.positions[anchor], q = fibers.positions[j], d = q - p;
                            const float len2 = glm::dot(d, d);
                            const glm::vec3 cp = colour(anchor), cq = colour(j);
                            bool ok = true;
                            for (uint32_t k = anchor + 1; k < j && ok; ++k) {
                                const glm::vec3 r = fibers.positions[k] - p;
                                const float t = len2 > 0.0f ? std::clamp(glm::dot(r, d) / len2, 0.0f, 1.0f) : 0.0f;
                                const glm::vec3 off = r - t * d;
                                ok = glm::dot(off, off) <= tol * tol;
                                if (ok && !cols.empty()) {
                                    const glm::vec3 c = colour(k) - (cp + t * (cq - cp));
                                    ok = std::max({std::fabs(c.r), std::fabs(c.g), std::fabs(c.b)}) <= ctol;
                                }
                            }
                            if (!ok) break;
                            next = j;
                        }
                    }
                    sel.flags[anchor] |= GlbSelection::kJoined;
                    sel.flags[next] = GlbSelection::kWritten;
                    ++count;
                    anchor = next;
                }
                v = w;
            }
            sel.fiberVertices[f] = count;
        }
    }, 1024);
    return sel;
}

namespace {

// The bottom run of layers whose every strand is opaque (the picture style's dense base), at most all but
// the top layer.
size_t opaqueBase(const FiberSet& fibers, const LitFibers& lit) {
    const size_t nl = fibers.layerCount();
    size_t n = 0;
    while (n + 1 < nl) {
        const float op = n < lit.layerOpacity.size() ? lit.layerOpacity[n] : fibers.layerOpacity[n];
        bool opaque = op >= 1.0f;
        if (opaque && !lit.alpha.empty())
            for (uint32_t v = fibers.fiberStart[fibers.layerStart[n]]; v < fibers.fiberStart[fibers.layerStart[n + 1]] && opaque; ++v)
                opaque = lit.alpha[v] >= 1.0f;
        if (!opaque) break;
        ++n;
    }
    return n;
}

// COLOR_0 as the .glb holds it: 8-bit linear (gltf.cpp's packColor).
glm::vec3 asWritten(glm::vec3 c) {
    auto q = [](float v) { return std::floor(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f) / 255.0f; };
    return {q(c.r), q(c.g), q(c.b)};
}

// A line one pixel wide as a rasteriser draws it without antialiasing: along its major axis, each pixel
// column (row) whose centre lies in [a, b) gets the pixel its centre's point on the line falls in, with
// the colour interpolated there (as Bresenham's algorithm; of the rules tried, the one whose base matched
// SwiftShader's render of the same strands best, docs/glb-size.md).
// Pixels (x, y) count from the raster's top-left corner, y down (of the two, the closer match: 95.6% of
// pixels against 95.3%). kSubpixel: window coordinates snapped (to 1/16 px, SwiftShader's
// 4 subpixel bits: 95.6% within 2/255, against 94.6% unsnapped, 94.6% at 1/256 and 89.9% at 1/8).
constexpr float kSubpixel = 16.0f;
template <class F>
void drawLine(glm::vec2 a, glm::vec2 b, F&& plot) {
    a = glm::round(a * kSubpixel) / kSubpixel;
    b = glm::round(b * kSubpixel) / kSubpixel;
    const glm::vec2 d = b - a;
    const bool xMajor = std::fabs(d.x) >= std::fabs(d.y);
    const float da = xMajor ? d.x : d.y;
    if (!(std::fabs(da) > 0.0f)) return;
    const float s = xMajor ? a.x : a.y, e = xMajor ? b.x : b.y;
    // Centres c = i + 0.5 with s <= c < e (forward) or e < c <= s (backward).
    const int i0 = da > 0 ? int(std::ceil(s - 0.5f)) : int(std::floor(e - 0.5f)) + 1;
    const int i1 = da > 0 ? int(std::ceil(e - 0.5f)) - 1 : int(std::floor(s - 0.5f));
    for (int i = i0; i <= i1; ++i) {
        const float t = (float(i) + 0.5f - s) / da;
        const float m = xMajor ? a.y + t * d.y : a.x + t * d.x;
        const int j = int(std::floor(m));
        if (xMajor) plot(i, j, t); else plot(j, i, t);
    }
}

// The base layers' strands, every segment, bottom to top and in file order (a later one over an earlier
// one, as a client draws one primitive), into a picture over the frame: linear RGB of the colours as
// written, alpha 1 where a strand lies and 0 (the clients' background) where none does.
// Positions as a client decodes them: Draco's and meshopt's grid (gltf.cpp's quantisationGrid) over every
// vertex of the lines (the full file's), s.positionBits a coordinate; --compress none keeps floats.
Picture drawBase(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, size_t layers, const ExportSettings& s) {
    const bool quantised = s.compress != Compression::None;
    const glm::dvec3 origin(fibers.boundsMin), ext = glm::dvec3(fibers.boundsMax) - origin;
    const float range = float(std::max({ext.x, ext.y, ext.z})) * (1.0f + 4.0f * FLT_EPSILON);
    const double step = double(range > 0.0f ? range : 1.0f) / double((1 << s.positionBits) - 1), inv = 1.0 / step;
    auto decoded = [&](glm::vec3 p) {
        if (!quantised) return p;
        glm::vec3 q;
        for (int k = 0; k < 3; ++k) q[k] = float(origin[k] + std::floor((double(p[k]) - origin[k]) * inv + 0.5) * step);
        return q;
    };
    Picture pic;
    pic.width = frame.width;
    pic.height = frame.height;
    pic.pixels.assign(size_t(pic.width) * size_t(pic.height), glm::vec4(0.0f));
    const float kx = float(frame.width) / (frame.hi.x - frame.lo.x), ky = float(frame.height) / (frame.hi.y - frame.lo.y);
    auto at = [&](glm::vec3 p) { return glm::vec2((p.x - frame.lo.x) * kx, (frame.hi.y - p.y) * ky); };
    for (size_t L = 0; L < layers; ++L)
        for (uint32_t f = fibers.layerStart[L]; f < fibers.layerStart[L + 1]; ++f) {
            const uint32_t a = fibers.fiberStart[f], z = fibers.fiberStart[f + 1];
            if (z <= a) continue;
            glm::vec3 ca = asWritten(lit.colorOf(fibers, a, f));
            for (uint32_t v = a; v + 1 < z; ++v) {
                const glm::vec3 cb = asWritten(lit.colorOf(fibers, v + 1, f));
                drawLine(at(decoded(fibers.positions[v])), at(decoded(fibers.positions[v + 1])), [&](int x, int y, float t) {
                    if (x < 0 || y < 0 || x >= pic.width || y >= pic.height) return;
                    pic.pixels[size_t(y) * size_t(pic.width) + size_t(x)] = glm::vec4(ca + t * (cb - ca), 1.0f);
                });
                ca = cb;
            }
        }
    return pic;
}

}  // namespace

Model texturedQuad(glm::vec2 lo, glm::vec2 hi, float z, Texture texture) {
    Model m;
    // Top-left, top-right, bottom-right, bottom-left.
    m.positions = {{lo.x, hi.y, z}, {hi.x, hi.y, z}, {hi.x, lo.y, z}, {lo.x, lo.y, z}};
    m.normals.assign(4, glm::vec3(0, 0, 1));
    m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    m.triangles = {{0, 3, 2}, {0, 2, 1}};
    m.triangleMaterial = {0, 0};
    Material mat;
    mat.texture = 0;
    mat.name = texture.name;
    m.textures.push_back(std::move(texture));
    m.materials.push_back(mat);
    m.boundsMin = {lo.x, lo.y, z};
    m.boundsMax = {hi.x, hi.y, z};
    return m;
}

GlbPlan planGlb(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, const ExportSettings& s) {
    GlbPlan plan;
    if (s.keepHidden) {
        plan.sel = simplifyStrands(fibers, lit, BigArray<uint8_t>(), s.simplify, 1.0f);
        return plan;
    }
    BigArray<uint8_t> seen = cullHidden(fibers, lit);
    // A flat piece only (cullHidden's test), seen as lines or ribbons, over a frame of its own raster.
    const bool flat = !seen.empty() && frame.width > 0 && frame.height > 0 && frame.hi.x > frame.lo.x && frame.hi.y > frame.lo.y;
    const size_t base = flat && !s.strandBase ? opaqueBase(fibers, lit) : 0;
    if (base > 0 && fibers.layerStart[base] > 0) {
        plan.baseLayers = base;
        for (uint32_t v = 0; v < fibers.fiberStart[fibers.layerStart[base]]; ++v) seen[v] = 0;
        Texture t;
        t.image = drawBase(fibers, lit, frame, base, s);
        // Open texels (alpha 0, masked out) take the colour around them: black there was filtered into
        // the base's colour wherever a client samples between texels or from a mipmap, a view not one
        // screen pixel per output pixel (the 256 px photo's base drawn 640 px wide correlated 0.957-0.973
        // with the preview, 2.5-3.4/255 dark, on 64 x 64 blocks; docs/glb-size.md).
        bleedColours(t.image);
        t.name = "base";
        t.wrapU = t.wrapV = Texture::Clamp;
        plan.base = texturedQuad(glm::vec2(frame.lo), glm::vec2(frame.hi), frame.lo.z, std::move(t));
        plan.base.materials[0].mask = true;
        plan.base.area = double(frame.hi.x - frame.lo.x) * double(frame.hi.y - frame.lo.y);
    }
    // The wider tolerance in translucent layers only over a base quad: without one, the strands-only
    // file's front render fell from r 0.974 to 0.969 in green on the baboon (docs/glb-size.md).
    plan.sel = simplifyStrands(fibers, lit, seen, s.simplify, plan.baseLayers > 0 ? kMaxTranslucentScale : 1.0f);
    return plan;
}

}  // namespace felt
