// Felt sculptures (src/mesh.cpp, src/readers/model*.cpp): felt grown on a textured 3D model, the paper's
// future work. Properties of the roots, the strands on the surface, the core's shadow, the preview, and
// reading models in every form felt's users feed it.
#include "model_internal.h"
#include "settings.h"
#include "test_util.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <glm/gtc/constants.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

// Closest point of triangle abc to p (Ericson 5.1.5), for distances to the surface.
glm::vec3 closestOnTriangle(glm::vec3 p, glm::vec3 a, glm::vec3 b, glm::vec3 c) {
    const glm::vec3 ab = b - a, ac = c - a, ap = p - a;
    const float d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const glm::vec3 bp = p - b;
    const float d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const float vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
    const glm::vec3 cp = p - c;
    const float d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const float vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
    const float va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    const float denom = 1.0f / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

// Signed distance of p to a closed model's surface (positive outside), by brute force.
float signedDistance(const Model& m, glm::vec3 p) {
    float best = INFINITY, sign = 1.0f;
    for (const glm::uvec3& t : m.triangles) {
        const glm::vec3 a = m.positions[t.x], b = m.positions[t.y], c = m.positions[t.z];
        const glm::vec3 q = closestOnTriangle(p, a, b, c);
        const float d = glm::length(p - q);
        if (d < best) {
            best = d;
            const glm::vec3 n = glm::cross(b - a, c - a);
            sign = glm::dot(p - q, n) >= 0.0f ? 1.0f : -1.0f;
        }
    }
    return sign * best;
}

Model loadedSample(const std::string& name, int detail, const TempDir& d) {
    const std::string path = d.file(name + ".glb");
    writeModel(path, samples::modelByName(name, detail));
    return readModel(path);
}

struct Sculpture {
    Model model;
    std::unique_ptr<MeshSurface> surface;
    FiberSet fibers;
    ShadowGrid grid;
    LitFibers lit;
};

Sculpture sculpt(Model m, const Settings& s, uint64_t seed = 1, bool grid = true) {
    Sculpture r;
    r.model = std::move(m);
    r.surface = std::make_unique<MeshSurface>(r.model, s.fibers, seed);
    r.fibers = growFibers(*r.surface, planStrands(*r.surface, s.fibers, seed), s.fibers, seed);
    if (grid) {
        r.grid = buildShadowGrid(r.fibers, s.shadow, &r.model);
        r.lit = bakeLighting(r.fibers, r.grid, s.light, &r.model);
    }
    return r;
}

}  // namespace

TEST(Sculpture, RootDensityIsUniformOverTrianglesOfVeryDifferentSizes) {
    // A 0.2 m square cut into a fan of 40 triangles whose areas span a factor of over 100. Each triangle
    // gets its share of roots: a chi-square against the area-proportional expectation, well under the
    // 0.1% critical value for 39 degrees of freedom (72.1); a Poisson count would sit near 39.
    Model m;
    m.positions.push_back({0, 0, 0});
    const int n = 40;
    for (int k = 0; k <= n; ++k) {
        // Points along the square's two far edges, spaced geometrically: tiny triangles near one end.
        const float t = std::pow(float(k) / n, 3.0f) * 2.0f;
        m.positions.push_back(t <= 1.0f ? glm::vec3(0.2f, 0.2f * t, 0) : glm::vec3(0.2f * (2.0f - t), 0.2f, 0));
    }
    for (int k = 0; k < n; ++k) m.triangles.push_back({0u, uint32_t(k + 1), uint32_t(k + 2)});
    m.normals.assign(m.positions.size(), glm::vec3(0, 0, 1));
    m.materials.push_back(Material{glm::vec4(0.5f), -1, "grey"});
    detail::finishModel(m, "fan");
    std::vector<double> area(m.triangles.size());
    double amin = INFINITY, amax = 0;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        const glm::vec3 a = m.positions[m.triangles[t].x], b = m.positions[m.triangles[t].y], c = m.positions[m.triangles[t].z];
        area[t] = 0.5 * glm::length(glm::cross(b - a, c - a));
        amin = std::min(amin, area[t]);
        amax = std::max(amax, area[t]);
    }
    ASSERT_GT(amax / amin, 100.0);
    FiberSettings s;
    s.roots = 20000;
    const MeshSurface surf(m, s, 3);
    ASSERT_NEAR(double(surf.rootCount()), 20000.0, 1.0);
    std::vector<double> count(m.triangles.size(), 0.0);
    for (size_t r = 0; r < surf.rootCount(); ++r) count[surf.rootTriangle(r)] += 1.0;
    // Triangles pooled in index order (neighbours in the fan) until each bin expects 20 roots, as a
    // chi-square needs.
    double chi2 = 0.0, e = 0.0, o = 0.0;
    int bins = 0;
    for (size_t t = 0; t < count.size(); ++t) {
        e += area[t] / m.area * 20000.0;
        o += count[t];
        if (e >= 20.0 || t + 1 == count.size()) {
            chi2 += (o - e) * (o - e) / e;
            ++bins;
            e = o = 0.0;
        }
    }
    std::printf("[ fan ] chi-square %.3f over %d bins of %zu triangles (areas %.3g..%.3g m^2)\n", chi2, bins, count.size(), amin, amax);
    ASSERT_GT(bins, 20);
    EXPECT_LT(chi2, 2.0 * bins) << "about the degrees of freedom for a Poisson scatter; stratified roots do far better";
    // No clumps: few roots have a neighbour closer than a quarter of the spacing (a Poisson scatter has
    // 18%); no bald patches: every cell of twice the spacing holds a root (a Poisson scatter leaves 1.8%
    // of them empty).
    const float sp = surf.rootPitch();
    std::vector<glm::vec3> pts(surf.rootCount());
    for (size_t r = 0; r < pts.size(); ++r) pts[r] = surf.start(r, {0.5f, 0.5f});
    const int cells = int(0.2f / sp) + 1;
    std::vector<std::vector<uint32_t>> bin(size_t(cells) * cells);
    auto cellOf = [&](glm::vec3 p) { return glm::ivec2(std::clamp(int(p.x / sp), 0, cells - 1), std::clamp(int(p.y / sp), 0, cells - 1)); };
    for (size_t r = 0; r < pts.size(); ++r) { const glm::ivec2 c = cellOf(pts[r]); bin[size_t(c.y) * cells + c.x].push_back(uint32_t(r)); }
    size_t close = 0;
    for (size_t r = 0; r < pts.size(); ++r) {
        const glm::ivec2 c = cellOf(pts[r]);
        float nearest = INFINITY;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                const int x = c.x + dx, y = c.y + dy;
                if (x < 0 || y < 0 || x >= cells || y >= cells) continue;
                for (uint32_t q : bin[size_t(y) * cells + x])
                    if (q != r) nearest = std::min(nearest, glm::length(pts[q] - pts[r]));
            }
        close += nearest < 0.25f * sp;
    }
    size_t empty = 0, total = 0;
    const int inside = int(0.2f / sp);  // cells wholly inside the square
    for (int y = 0; y + 1 < inside; y += 2)
        for (int x = 0; x + 1 < inside; x += 2, ++total)
        {
            const bool hole = bin[size_t(y) * cells + x].empty() && bin[size_t(y) * cells + x + 1].empty() &&
                              bin[size_t(y + 1) * cells + x].empty() && bin[size_t(y + 1) * cells + x + 1].empty();
            if (hole) std::printf("[ fan ] empty at %.4f, %.4f m\n", x * sp, y * sp);
            empty += hole;
        }
    std::printf("[ fan ] %.2f%% of roots have a neighbour within spacing/4, %zu of %zu 2x2 cells empty\n", 100.0 * close / pts.size(), empty, total);
    EXPECT_LT(double(close) / pts.size(), 0.03);
    EXPECT_EQ(empty, 0u);
}

TEST(Sculpture, EveryVertexLiesInsideTheFeltShell) {
    // On a torus (convex and saddle-shaped parts) and a cube (hard edges, vertices split per face): every
    // strand vertex is above the surface and below the top layer's height plus a strand's own rise.
    TempDir d;
    Settings s;
    s.fibers.roots = 3000;
    for (const char* name : {"torus", "cube"}) {
        const Sculpture sc = sculpt(loadedSample(name, 48, d), s, 2, false);
        const float top = float(s.fibers.undirectedLayers + s.fibers.directedLayers - 1) * s.fibers.layerSpacing * sc.fibers.pitch;
        const float rise = float(s.fibers.segments) * s.fibers.segmentLength * sc.fibers.pitch * 1.5f;
        float lo = INFINITY, hi = -INFINITY;
        for (size_t v = 0; v < sc.fibers.vertexCount(); v += 37) {
            const float dist = signedDistance(sc.model, sc.fibers.positions[v]);
            lo = std::min(lo, dist);
            hi = std::max(hi, dist);
        }
        std::printf("[ %s ] vertex heights above the surface %.3g..%.3g m (shell %.3g m)\n", name, lo, hi, top + rise);
        EXPECT_GE(lo, -1e-5f) << name << ": a vertex inside the model";
        EXPECT_LE(hi, top + rise) << name << ": a vertex above the felt shell";
    }
}

TEST(Sculpture, DirectedStrandsRunAlongTheStripesEdgesOnASphere) {
    // A sphere with 12 vertical stripes, dark and light in turn (edges of full contrast along the
    // meridians, as the paper's checkerboard has): directed strands whose roots lie on a stripe's edge
    // follow it, mean |cos| to the meridian >= 0.9; undirected ones do not.
    Settings s;
    s.fibers.roots = 30000;
    const float radius = 0.1f;
    Image tex = flatImage(768, 256, glm::vec3(0.0f));
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 768; ++x) tex.at(x, y) = glm::vec4(glm::vec3((x / 64) % 2 ? 0.8f : 0.02f), 1.0f);
    const Sculpture sc = sculpt(samples::sphere(48, 96, radius, tex), s, 4, false);
    const FiberSet& f = sc.fibers;
    double dirSum = 0, undSum = 0;
    size_t dirN = 0, undN = 0, L = 0;
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        while (i >= f.layerStart[L + 1]) ++L;
        const glm::vec3 p = sc.surface->start(f.root[i], {0.5f, 0.5f}) / radius;
        if (std::fabs(p.y) > 0.7f) continue;  // near the poles the meridians converge
        const float phi = std::atan2(p.x, p.z), th = std::acos(std::clamp(p.y, -1.0f, 1.0f));
        const float stripe = 2.0f * glm::pi<float>() / 12.0f;
        const float off = std::remainder(phi, stripe);  // to the nearest edge, radians
        if (std::fabs(off) * radius * std::sin(th) > 0.5f * sc.surface->rootPitch()) continue;
        const glm::vec3 meridian(std::cos(th) * std::sin(phi), -std::sin(th), std::cos(th) * std::cos(phi));
        const glm::vec3 chord = f.positions[f.fiberStart[i + 1] - 1] - f.positions[f.fiberStart[i]];
        if (!(glm::length(chord) > 0.0f)) continue;
        const double c = std::fabs(glm::dot(glm::normalize(chord), meridian));
        (f.layerKind[L] == StrandKind::Directed ? dirSum : undSum) += c;
        ++(f.layerKind[L] == StrandKind::Directed ? dirN : undN);
    }
    std::printf("[ stripes ] mean |cos| to the meridian: directed %.3f (%zu), undirected %.3f (%zu)\n", dirSum / dirN, dirN, undSum / undN, undN);
    ASSERT_GT(dirN, 300u);
    EXPECT_GE(dirSum / dirN, 0.9);
    EXPECT_LT(undSum / undN, 0.75);
}

TEST(Sculpture, TheFarSideLiesInTheCoresShadow) {
    // A sphere lit from +X: the core is opaque, so the fibres on the far side get less than a tenth of
    // the near side's light (mean T over their vertices).
    Settings s;
    s.fibers.roots = 20000;
    s.shadow.lightDir = {1.0f, 0.0f, 0.0f};
    const Sculpture sc = sculpt(samples::sphere(32, 64, 0.1f, samples::stripes(256, 128, 6)), s, 5);
    double nearT = 0, farT = 0;
    size_t nearN = 0, farN = 0;
    for (size_t i = 0; i < sc.fibers.fiberCount(); ++i) {
        const float facing = sc.surface->root(sc.fibers.root[i]).N.x;
        if (std::fabs(facing) < 0.5f) continue;
        for (uint32_t v = sc.fibers.fiberStart[i]; v < sc.fibers.fiberStart[i + 1]; ++v) {
            const float T = sampleTransmittance(sc.grid, sc.fibers.positions[v]);
            (facing > 0 ? nearT : farT) += T;
            ++(facing > 0 ? nearN : farN);
        }
    }
    nearT /= double(nearN);
    farT /= double(farN);
    std::printf("[ core ] mean T: near side %.3f, far side %.4f; grid %d x %d x %d, %zu cells\n", nearT, farT, sc.grid.dims.x,
                sc.grid.dims.y, sc.grid.dims.z, sc.grid.cellCount());
    EXPECT_GT(nearT, 0.3);
    EXPECT_LT(farT, 0.1 * nearT);
    // And the core's own skin: lit on the near side, in shadow on the far side.
    double nearL = 0, farL = 0;
    size_t nn = 0, fn = 0;
    for (size_t v = 0; v < sc.model.positions.size(); ++v) {
        const float x = sc.model.normals[v].x;
        if (x > 0.5f) { nearL += sc.lit.coreLight[v].r; ++nn; }
        if (x < -0.5f) { farL += sc.lit.coreLight[v].r; ++fn; }
    }
    EXPECT_GT(nearL / nn, 0.6);
    EXPECT_LT(farL / fn, 0.35);
}

TEST(Sculpture, PreviewShowsTheWholeCoreAndItsTextureFromEveryView) {
    // From four views: the felted preview covers at least 99% of the core's silhouette, and its 32 x 32
    // thumbnail correlates at >= 0.9 per channel with a plain textured render of the core alone.
    Settings s;
    s.fibers.roots = 20000;
    // The strands at the length this check was set at: 10 segments of 0.3 m / 1024 (the pitch a model had
    // before its pitch followed its own area, modelPitch). What it checks is the core's texture showing
    // under the felt, not the default strand length, which is 1.18x that on this sphere.
    Model ball = samples::sphere(32, 64, 0.1f, samples::stripes(256, 128, 6));
    const float k = (kImageSize / 256.0f / float(s.fibers.scale)) / modelPitch(ball.area, s.fibers);
    s.fibers.segmentLength *= k;
    s.fibers.layerSpacing *= k;
    const Sculpture sc = sculpt(std::move(ball), s, 6);
    FiberSet none;
    none.pitch = sc.fibers.pitch;
    none.fiberStart = {0};
    none.layerStart = {0, 0};
    none.layerKind = {StrandKind::Undirected};
    LitFibers plain;  // the core alone, under the same baked light
    plain.coreLight = sc.lit.coreLight;
    for (glm::vec2 view : {glm::vec2(35, 25), glm::vec2(0, 0), glm::vec2(180, -30), glm::vec2(-90, 60)}) {
        PreviewSettings p;
        p.autoView = false;
        p.azimuth = view.x;
        p.elevation = view.y;
        p.size = {256, 256};
        p.background = glm::vec4(0.0f);
        const Framing fr = sc.surface->framing(sc.fibers, p);
        const Picture felt = renderPreview(sc.fibers, sc.lit, fr, p, &sc.model);
        const Picture core = renderPreview(none, plain, fr, p, &sc.model);
        size_t coreN = 0, covered = 0;
        for (size_t i = 0; i < core.pixels.size(); ++i)
            if (core.pixels[i].a > 0.5f) {
                ++coreN;
                covered += felt.pixels[i].a > 0.5f;
            }
        ASSERT_GT(coreN, 5000u) << "view " << view.x << "," << view.y;
        EXPECT_GE(double(covered) / coreN, 0.99) << "view " << view.x << "," << view.y;
        for (int c = 0; c < 3; ++c) {
            std::vector<double> a, b;
            for (int ty = 0; ty < 32; ++ty)
                for (int tx = 0; tx < 32; ++tx) {
                    double sa = 0, sb = 0;
                    for (int y = ty * 8; y < ty * 8 + 8; ++y)
                        for (int x = tx * 8; x < tx * 8 + 8; ++x) {
                            sa += felt.at(x, y)[c] * felt.at(x, y).a;
                            sb += core.at(x, y)[c] * core.at(x, y).a;
                        }
                    a.push_back(sa);
                    b.push_back(sb);
                }
            const double r = correlation(a, b);
            std::printf("[ view %g,%g ] channel %d thumbnail correlation %.3f, silhouette covered %.4f\n", view.x, view.y, c, r,
                        double(covered) / coreN);
            EXPECT_GE(r, 0.9) << "view " << view.x << "," << view.y << " channel " << c;
        }
    }
}

TEST(Sculpture, SameFibresAndGridAtAnyThreadCount) {
    Settings s;
    s.fibers.roots = 5000;
    const Model m = samples::torus(24, 48, 0.08f, 0.03f, samples::photoLike(128, 64));
    setThreadCount(1);
    const Sculpture a = sculpt(m, s, 9);
    setThreadCount(2);
    const Sculpture b = sculpt(m, s, 9);
    setThreadCount(0);
    ASSERT_EQ(a.fibers.vertexCount(), b.fibers.vertexCount());
    EXPECT_EQ(0, std::memcmp(a.fibers.positions.data(), b.fibers.positions.data(), a.fibers.vertexCount() * sizeof(glm::vec3)));
    ASSERT_EQ(a.grid.transmittance.size(), b.grid.transmittance.size());
    EXPECT_EQ(0, std::memcmp(a.grid.transmittance.data(), b.grid.transmittance.data(), a.grid.transmittance.size() * sizeof(float)));
    ASSERT_EQ(a.lit.vertexCount(), a.fibers.vertexCount());
    const std::vector<glm::vec3> ca = litColors(a.fibers, a.lit), cb = litColors(b.fibers, b.lit);
    EXPECT_EQ(0, std::memcmp(ca.data(), cb.data(), ca.size() * sizeof(glm::vec3)));
}

// --- reading models ------------------------------------------------------------------------------

TEST(Models, GlbRoundTripKeepsGeometryTextureAndMaterial) {
    TempDir d;
    const Model m = samples::cube(0.15f, samples::checkerboard(64, 64, 8, glm::vec3(0.6f, 0.05f, 0.04f), glm::vec3(0.9f, 0.75f, 0.3f)));
    writeModel(d.file("cube.glb"), m);
    const Model r = readModel(d.file("cube.glb"));
    ASSERT_EQ(r.triangles.size(), 12u);
    ASSERT_EQ(r.positions.size(), 24u);
    ASSERT_EQ(r.textures.size(), 1u);
    EXPECT_EQ(r.textures[0].image.width, 64);
    EXPECT_NEAR(r.area, 6 * 0.15 * 0.15, 1e-6);
    for (size_t v = 0; v < 24; ++v) {
        EXPECT_EQ(r.positions[v], m.positions[v]);
        EXPECT_EQ(r.uvs[v], m.uvs[v]);
        EXPECT_NEAR(glm::length(r.normals[v] - m.normals[v]), 0.0f, 1e-6f);
    }
    // The texture through its PNG: sRGB 8-bit, so within half a step of the source.
    for (int y = 0; y < 64; y += 7)
        for (int x = 0; x < 64; x += 5)
            EXPECT_NEAR(linearToSrgb(r.textures[0].image.at(x, y).r), linearToSrgb(m.textures[0].image.at(x, y).r), 0.6f / 255);
}

TEST(Models, FeltsOwnCompressedRibbonsReadBackAsTriangles) {
    // Draco and meshopt glTF input: felt's own ribbons (triangles) decode to the ribbon geometry it wrote.
    TempDir d;
    const Settings s;
    Felt f = feltOf(photoLike(8, 8), s, 3);
    glm::vec3 plainLo(0.0f), plainHi(0.0f);
    for (Compression c : {Compression::None, Compression::Draco, Compression::Meshopt}) {
        ExportSettings e;
        e.compress = c;
        e.geometry = Geometry::Ribbons;
        const std::string path = d.file("ribbons" + std::to_string(int(c)) + ".glb");
        writeGlb(path, f.fibers, f.lit, e, "test");
        const Model m = readModel(path);
        EXPECT_EQ(m.triangles.size(), 2 * f.fibers.segmentCount()) << path;
        EXPECT_EQ(m.positions.size(), 2 * f.fibers.vertexCount()) << path;
        // Positions: the ribbons straddle the fibres by half their width; compressed, within the
        // quantisation the writer used (14 bits over the ~0.3 m piece: 18 um) of the plain file's.
        glm::vec3 lo(INFINITY), hi(-INFINITY);
        for (const glm::vec3& p : f.fibers.positions) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
        const float half = 0.5f * e.ribbonWidth * f.fibers.pitch;
        EXPECT_NEAR(m.boundsMin.x, lo.x, half + 1e-4f) << path;
        EXPECT_NEAR(m.boundsMax.y, hi.y, half + 1e-4f) << path;
        if (c == Compression::None) {
            plainLo = m.boundsMin;
            plainHi = m.boundsMax;
        } else {
            EXPECT_LT(glm::length(m.boundsMin - plainLo), 1e-4f) << path;
            EXPECT_LT(glm::length(m.boundsMax - plainHi), 1e-4f) << path;
        }
        ASSERT_EQ(m.colors.size(), m.positions.size()) << path;
        // The strand alpha as drawn: the vertex alpha times its material's (Draco ribbons keep it in the
        // material, their COLOR_0 RGB: the vertex alpha reads 1).
        ASSERT_FALSE(m.triangleMaterial.empty()) << path;
        const float materialAlpha = m.materials[m.triangleMaterial[0]].baseColor.a;
        EXPECT_NEAR(m.colors[0].a * materialAlpha, s.fibers.opacity, 1.0f / 255) << path;
        if (c == Compression::Draco) {
            EXPECT_EQ(m.colors[0].a, 1.0f) << path;
        }
    }
}

TEST(Models, GltfWithExternalFilesNodeTransformsStripsAndFans) {
    // A .gltf with an external .bin and .png, two nodes (a parent's translation and scale, a child's
    // rotation), one TRIANGLE_STRIP and one non-indexed TRIANGLE_FAN primitive, and a LINES primitive that
    // is skipped with a warning.
    TempDir d;
    writePng(d.file("tex.png"), samples::checkerboard(16, 16, 4, glm::vec3(0.1f), glm::vec3(0.9f)));
    struct V { float p[3]; float uv[2]; };
    // The strip's vertices zig-zag across the quad; the fan's go around it.
    const V quad[4] = {{{0, 0, 0}, {0, 0}}, {{1, 0, 0}, {1, 0}}, {{0, 1, 0}, {0, 1}}, {{1, 1, 0}, {1, 1}}};
    const float fan[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    std::string bin(reinterpret_cast<const char*>(quad), sizeof quad);
    const uint16_t strip[4] = {0, 1, 2, 3};
    bin.append(reinterpret_cast<const char*>(strip), sizeof strip);
    bin.append(reinterpret_cast<const char*>(fan), sizeof fan);
    { std::ofstream(d.file("m.bin"), std::ios::binary) << bin; }
    const std::string json = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
      "nodes":[{"translation":[1,2,3],"scale":[2,2,2],"children":[1],"mesh":0},{"rotation":[0,0,0.70710678,0.70710678],"mesh":1}],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"indices":2,"mode":5,"material":0}]},
                {"primitives":[{"attributes":{"POSITION":3},"mode":6},{"attributes":{"POSITION":0},"mode":1}]}],
      "materials":[{"pbrMetallicRoughness":{"baseColorFactor":[1,0.5,0.25,1],"baseColorTexture":{"index":0}}}],
      "textures":[{"source":0}],"images":[{"uri":"tex.png"}],
      "buffers":[{"uri":"m.bin","byteLength":136}],
      "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":80,"byteStride":20},{"buffer":0,"byteOffset":80,"byteLength":8},
                     {"buffer":0,"byteOffset":88,"byteLength":48}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                   {"bufferView":0,"byteOffset":12,"componentType":5126,"count":4,"type":"VEC2"},
                   {"bufferView":1,"componentType":5123,"count":4,"type":"SCALAR"},
                   {"bufferView":2,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}]})";
    { std::ofstream(d.file("m.gltf")) << json; }
    const Model m = readModel(d.file("m.gltf"));
    ASSERT_EQ(m.triangles.size(), 4u);  // strip: 2, fan of 4 vertices: 2
    ASSERT_EQ(m.textures.size(), 1u);
    EXPECT_EQ(m.materials[0].baseColor, glm::vec4(1, 0.5f, 0.25f, 1));
    ASSERT_FALSE(m.warnings.empty());
    EXPECT_NE(m.warnings[0].find("lines"), std::string::npos) << m.warnings[0];
    // The parent maps (1, 1, 0) to (3, 4, 3); the child's quarter turn about z maps (1, 0, 0) to (0, 1, 0),
    // then the parent: (1, 4, 3).
    EXPECT_NEAR(glm::length(m.positions[3] - glm::vec3(3, 4, 3)), 0.0f, 1e-5f);
    EXPECT_NEAR(glm::length(m.positions[5] - glm::vec3(1, 4, 3)), 0.0f, 1e-5f);
    EXPECT_NEAR(m.area, 4 * 2 * 1.0, 1e-4);  // two unit quads, each scaled by 2 on both axes
    // Every triangle faces the same way as the quad (+z): strips keep their winding.
    for (const glm::uvec3& t : m.triangles) {
        const glm::vec3 n = glm::cross(m.positions[t.y] - m.positions[t.x], m.positions[t.z] - m.positions[t.x]);
        EXPECT_GT(n.z, 0.0f);
    }
}

TEST(Models, ObjWithItsMtlTexture) {
    TempDir d;
    writePng(d.file("wood.png"), samples::checkerboard(8, 8, 2, glm::vec3(0.3f, 0.2f, 0.1f), glm::vec3(0.8f, 0.6f, 0.3f)));
    { std::ofstream(d.file("q.mtl")) << "newmtl wood\nKd 1 1 1\nmap_Kd wood.png\n"; }
    { std::ofstream(d.file("q.obj")) << "mtllib q.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl wood\nf 1/1 2/2 3/3 4/4\n"; }
    const Model m = readModel(d.file("q.obj"));
    ASSERT_EQ(m.triangles.size(), 2u);
    ASSERT_EQ(m.textures.size(), 1u);
    EXPECT_EQ(m.textures[0].image.width, 8);
    ASSERT_EQ(m.uvs.size(), m.positions.size());
    EXPECT_NEAR(m.area, 1.0, 1e-6);
    // Assimp's v runs up the image; felt's (glTF's) down: flipped on the way in.
    for (size_t v = 0; v < m.positions.size(); ++v) EXPECT_NEAR(m.uvs[v].y, 1.0f - m.positions[v].y, 1e-6f);
}

TEST(Models, BadModelsEndWithOneClearError) {
    TempDir d;
    const Settings s;
    Felt lines = feltOf(photoLike(4, 4), s, 1);
    writeGlb(d.file("lines.glb"), lines.fibers, lines.lit, ExportSettings{}, "lines");
    { std::ofstream(d.file("noisy.obj")) << "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"; }
    {
        writeModel(d.file("whole.glb"), samples::cube(0.1f, samples::flatImage(4, 4, glm::vec3(0.5f))));
        const std::string whole = readFile(d.file("whole.glb"));
        std::ofstream(d.file("cut.glb"), std::ios::binary) << whole.substr(0, whole.size() / 2);
    }
    {
        std::ofstream(d.file("notex.gltf")) << R"({"asset":{"version":"2.0"},"images":[{"uri":"gone.png"}],"textures":[{"source":0}],
          "materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0}}}],"meshes":[],"buffers":[]})";
    }
    struct Case { const char* file; const char* mention; };
    for (const Case& c : {Case{"lines.glb", "no triangles"}, Case{"noisy.obj", "no triangles"}, Case{"cut.glb", "cut.glb"},
                          Case{"notex.gltf", "gone.png"}, Case{"absent.glb", "no such file"}}) {
        try {
            readModel(d.file(c.file));
            ADD_FAILURE() << c.file << ": no error";
        } catch (const Error& e) {
            EXPECT_EQ(e.phase, Phase::Input) << c.file;
            EXPECT_NE(std::string(e.what()).find(c.mention), std::string::npos) << c.file << ": " << e.what();
            EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << c.file << ": " << e.what();
        }
    }
}

TEST(Models, PlyWithVertexColoursAndKhrTextureTransform) {
    TempDir d;
    {
        std::ofstream(d.file("tri.ply")) << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                            "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
                                            "property list uchar int vertex_indices\nend_header\n0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n3 0 1 2\n";
    }
    const Model p = readModel(d.file("tri.ply"));
    ASSERT_EQ(p.triangles.size(), 1u);
    ASSERT_EQ(p.colors.size(), 3u);
    EXPECT_NEAR(p.colors[0].r, 1.0f, 1e-6f);
    EXPECT_NEAR(p.colors[1].g, 1.0f, 1e-6f);
    // KHR_texture_transform (offset 0.5, 0.25; scale 2, 4; no rotation): uv' = offset + scale * uv.
    writePng(d.file("t.png"), flatImage(4, 4, glm::vec3(0.5f)));
    const float data[15] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0.0f, 0.0f, 0.5f, 0.0f, 0.0f, 0.5f};
    { std::ofstream(d.file("t.bin"), std::ios::binary).write(reinterpret_cast<const char*>(data), sizeof data); }
    {
        std::ofstream(d.file("t.gltf")) << R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
          "extensionsUsed":["KHR_texture_transform"],
          "meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"material":0}]}],
          "materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0,
             "extensions":{"KHR_texture_transform":{"offset":[0.5,0.25],"scale":[2,4]}}}}}],
          "textures":[{"source":0}],"images":[{"uri":"t.png"}],"buffers":[{"uri":"t.bin","byteLength":60}],
          "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":24}],
          "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                       {"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}]})";
    }
    const Model t = readModel(d.file("t.gltf"));
    ASSERT_EQ(t.uvs.size(), 3u);
    const glm::vec2 want[3] = {{0.5f, 0.25f}, {0.5f + 2 * 0.5f, 0.25f}, {0.5f, 0.25f + 4 * 0.5f}};  // from (0,0), (0.5,0), (0,0.5)
    for (int v = 0; v < 3; ++v) EXPECT_NEAR(glm::length(t.uvs[v] - want[v]), 0.0f, 1e-6f) << "vertex " << v;
}

TEST(SculptureTool, BadModelsEndWithOneLineAndNoFileOrRunWithOneWarning) {
    TempDir d;
    fs::create_directory(d.file("out"));
    // Refused: no triangles (felt's own lines), a truncated GLB, a missing texture, NaN everywhere, a
    // memory estimate past --max-memory.
    const Settings s;
    Felt lines = feltOf(photoLike(4, 4), s, 1);
    writeGlb(d.file("lines.glb"), lines.fibers, lines.lit, ExportSettings{}, "lines");
    writeModel(d.file("cube.glb"), samples::cube(0.1f, samples::flatImage(8, 8, glm::vec3(0.5f))));
    {
        const std::string whole = readFile(d.file("cube.glb"));
        std::ofstream(d.file("cut.glb"), std::ios::binary) << whole.substr(0, whole.size() * 2 / 3);
    }
    { std::ofstream(d.file("nan.obj")) << "v nan 0 0\nv 1 nan 0\nv 0 1 nan\nf 1 2 3\n"; }
    struct Bad { std::string args, mention; };
    for (const Bad& b : {Bad{d.file("lines.glb"), "no triangles"}, Bad{d.file("cut.glb"), "cut.glb"}, Bad{d.file("nan.obj"), "no triangles"},
                         Bad{d.file("cube.glb") + " --roots 2000000000 --max-memory 1", "--max-memory"}}) {
        std::string err;
        EXPECT_EQ(runTool(b.args + " -o " + d.file("out") + " -q", &err), 3) << b.args << ": " << err;
        EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
        EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
        EXPECT_NE(err.find(b.mention), std::string::npos) << err;
        size_t files = 0;
        for ([[maybe_unused]] auto& e : fs::directory_iterator(d.file("out"))) ++files;
        EXPECT_EQ(files, 0u) << b.args << " left a file behind";
    }
    // Run, with one warning line: no UVs (directed layers grow undirected); an open, non-manifold mesh
    // with a degenerate triangle.
    { std::ofstream(d.file("plain.obj")) << "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n"; }
    { std::ofstream(d.file("odd.obj")) << "vt 0 0\nvt 1 0\nvt 0 1\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nv 0.05 0 0\n"
                                          "f 1/1 2/2 3/3\nf 1/1 2/2 4/3\nf 1/1 2/2 5/3\nf 1/1 5/2 2/3\n"; }
    for (const Bad& b : {Bad{d.file("plain.obj"), "no UVs"}, Bad{d.file("odd.obj"), "no area"}}) {
        fs::remove_all(d.file("ok"));
        fs::create_directory(d.file("ok"));
        std::string err;
        EXPECT_EQ(runTool(b.args + " -o " + d.file("ok") + " -q --roots 500 --preview-size 64", &err), 0) << err;
        EXPECT_NE(err.find("felt: warning: "), std::string::npos) << err;
        EXPECT_NE(err.find(b.mention), std::string::npos) << err;
        EXPECT_TRUE(fs::exists(d.file("ok/" + fs::path(b.args).stem().string() + ".glb"))) << err;
    }
}

// --geometry shells on a model (renderShells' sculpture form, writeShellsGlb with a core): textures in
// the model's UV space, each shell the surface moved along its welded normals.
namespace {

Settings flatLight() {
    // Each strand shows its root's colour exactly: no shadow, all ambient.
    Settings s;
    s.fibers.roots = 12000;
    s.shadow.enabled = false;
    s.light.ambient = glm::vec3(1.0f);
    s.light.diffuse = glm::vec3(0.0f);
    return s;
}

}  // namespace

TEST(SculptureShells, EachTexelShowsTheWoolGrownOverItsPlaceInTheModelsTexture) {
    TempDir d;
    const Settings s = flatLight();
    const Sculpture sc = sculpt(loadedSample("torus", 48, d), s);
    ExportSettings e;
    e.shellAlpha = ShellAlpha::Blend;  // the blended texture's colours (a sculpture's auto is hashed)
    e.shellSize = 256;
    const ShellSet set = renderShells(sc.fibers, sc.lit, *sc.surface, sc.model, e);
    ASSERT_EQ(set.shells.size(), 4u);
    ASSERT_EQ(set.offsetNormals.size(), sc.model.positions.size());
    EXPECT_EQ(set.base.a, 0.0f);  // the core is the base
    const Texture& tex = sc.model.textures[0];
    for (size_t i = 0; i < set.shells.size(); ++i) {
        const Shell& sh = set.shells[i];
        ASSERT_EQ(sh.image.width, 256);
        ASSERT_EQ(sh.image.height, 256);
        if (i) {
            EXPECT_GT(sh.height, set.shells[i - 1].height);
        }
        EXPECT_GT(sh.height, 0.0f);
        EXPECT_LT(sh.height, 12.0f * sc.fibers.pitch);  // within the felt's 12 layers
        // Where a shell holds wool, its colour is the model's texture there (the torus's patches, 43 x 64
        // texels each here: a strand spills a few texels over a border). Against the texture moved by a
        // patch (another colour in every patch) the same texels must not agree: the comparison can tell.
        std::vector<double> got[3], want[3], moved[3];
        double covered = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                const glm::vec4 c = sh.image.at(x, y);
                covered += c.a > 0.0f;
                if (c.a < 0.05f) continue;
                const glm::vec2 uv((float(x) + 0.5f) / 256.0f, (float(y) + 0.5f) / 256.0f);
                const glm::vec4 t = sampleTexture(tex, uv), u = sampleTexture(tex, uv + glm::vec2(1.0f / 12.0f, 0.0f));
                for (int k = 0; k < 3; ++k) {
                    got[k].push_back(c[k]);
                    want[k].push_back(t[k]);
                    moved[k].push_back(u[k]);
                }
            }
        EXPECT_GT(covered / (256.0 * 256.0), 0.5) << "shell " << i << " holds wool over too little of the texture";
        for (int k = 0; k < 3; ++k) {
            const double r = correlation(got[k], want[k]), r0 = correlation(got[k], moved[k]);
            EXPECT_GE(r, 0.9) << "shell " << i << " channel " << k;  // measured 0.975-0.980, moved -0.68-0.07
            EXPECT_LT(r0, 0.3) << "shell " << i << " channel " << k << ": moved texture agrees too (r " << r0 << ")";
        }
    }
}

TEST(SculptureShells, TheGlbMovesTheSurfaceAlongItsWeldedNormalsOverTheCoreAndStaysClosedAtHardEdges) {
    TempDir d;
    Settings s = flatLight();
    s.fibers.roots = 3000;
    const Sculpture sc = sculpt(loadedSample("cube", 8, d), s);
    ExportSettings e;
    e.shells = 3;
    e.shellSize = 64;
    e.shellUVs = ShellUVs::Model;  // the model's own UVs (the cube's overlap: auto takes an atlas, next tests)
    e.shellAlpha = ShellAlpha::Blend;  // BLEND materials (a sculpture's auto is hashed: the Lit/Hashed test below)
    const ShellSet set = renderShells(sc.fibers, sc.lit, *sc.surface, sc.model, e);
    const std::string path = d.file("c.glb");
    const GlbStats st = writeShellsGlb(path, set, "cube.glb", &sc.model, &sc.lit);
    const size_t nv = sc.model.positions.size(), nt = sc.model.triangles.size();
    EXPECT_EQ(st.primitives, 3u);
    EXPECT_EQ(st.vertices, 3 * nv);
    EXPECT_EQ(st.indices, 3 * 3 * nt);
    EXPECT_EQ(st.core.vertices, nv);
    EXPECT_EQ(st.core.triangles, nt);

    tinygltf::Model m;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
    ASSERT_EQ(m.nodes.size(), 5u);  // core, 3 shells, the root
    EXPECT_EQ(m.nodes[0].name, "core");
    EXPECT_EQ(m.nodes[4].children, (std::vector<int>{0, 1, 2, 3}));
    auto floats = [&](int accessor) {
        const tinygltf::Accessor& a = m.accessors[size_t(accessor)];
        const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
        return reinterpret_cast<const float*>(&m.buffers[0].data[v.byteOffset + a.byteOffset]);
    };
    const tinygltf::Primitive& core = m.meshes[size_t(m.nodes[0].mesh)].primitives[0];
    EXPECT_EQ(m.materials[size_t(core.material)].alphaMode, "OPAQUE");
    const float* cp = floats(core.attributes.at("POSITION"));
    for (int n = 1; n <= 3; ++n) {
        const tinygltf::Primitive& p = m.meshes[size_t(m.nodes[size_t(n)].mesh)].primitives[0];
        EXPECT_EQ(p.attributes.at("TEXCOORD_0"), core.attributes.at("TEXCOORD_0"));  // the model's UVs
        EXPECT_EQ(m.accessors[size_t(p.indices)].count, 3 * nt);
        const tinygltf::Material& mat = m.materials[size_t(p.material)];
        EXPECT_EQ(mat.alphaMode, "BLEND");
        EXPECT_TRUE(mat.doubleSided);
        EXPECT_TRUE(mat.extensions.count("KHR_materials_unlit"));
        const int tex = mat.pbrMetallicRoughness.baseColorTexture.index;
        ASSERT_GE(tex, 0);
        const tinygltf::Texture& t = m.textures[size_t(tex)];
        EXPECT_EQ(m.samplers[size_t(t.sampler)].wrapS, 10497);  // repeat, as UVs past [0, 1] need
        EXPECT_EQ(m.images[size_t(t.source)].width, 64);
        const float h = set.shells[size_t(n - 1)].height;
        const float* sp = floats(p.attributes.at("POSITION"));
        double worst = 0.0;
        for (size_t v = 0; v < nv; ++v) {
            const glm::vec3 want = glm::vec3(cp[3 * v], cp[3 * v + 1], cp[3 * v + 2]) + set.offsetNormals[v] * h;
            worst = std::max(worst, double(glm::length(glm::vec3(sp[3 * v], sp[3 * v + 1], sp[3 * v + 2]) - want)));
            EXPECT_NEAR(glm::length(set.offsetNormals[v]), 1.0f, 1e-5f);
        }
        EXPECT_LT(worst, 1e-7);
        // The cube's faces have their own vertices (hard edges): a shell moved along the faces' normals
        // would open at every edge. Along the welded ones, vertices at one place stay at one place.
        size_t pairs = 0;
        for (size_t a = 0; a < nv; ++a)
            for (size_t b = a + 1; b < nv; ++b)
                if (sc.model.positions[a] == sc.model.positions[b]) {
                    ++pairs;
                    EXPECT_EQ(glm::vec3(sp[3 * a], sp[3 * a + 1], sp[3 * a + 2]), glm::vec3(sp[3 * b], sp[3 * b + 1], sp[3 * b + 2]));
                }
        EXPECT_GT(pairs, 0u);
    }
}

TEST(SculptureShells, TheToolRefusesAModelWithoutUvsAndWarnsOfSharedUvs) {
    TempDir d;
    std::string err;
    Model tri;
    tri.positions = {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.1f, 0}};
    tri.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
    tri.triangles = {{0, 1, 2}};
    tri.triangleMaterial = {0};
    tri.materials.resize(1);
    writeModel(d.file("tri.glb"), tri);
    ASSERT_EQ(runTool("'" + d.file("tri.glb") + "' -o '" + d.file("m") + "' --geometry shells --quiet", &err), 3);  // an input error
    EXPECT_NE(err.find("felt: error: --geometry shells: '" + d.file("tri.glb") + "' has no UVs, and a model's shells are textured in its UV space"),
              std::string::npos) << err;
    EXPECT_FALSE(fs::exists(d.file("m/tri.glb")));
    // The cube maps every face onto the whole texture: with its own UVs (--shell-uvs model) warned, and
    // written; by default its shells take an atlas of their own, unwarned.
    writeModel(d.file("cube.glb"), samples::modelByName("cube", 8));
    ASSERT_EQ(runTool("'" + d.file("cube.glb") + "' -o '" + d.file("cm") + "' --geometry shells --shell-uvs model --roots 500 --no-vdb --preview-size 64 --quiet", &err), 0) << err;
    EXPECT_NE(err.find("100% of its UV area is mapped from more than one part of the surface"), std::string::npos) << err;
    ASSERT_EQ(runTool("'" + d.file("cube.glb") + "' -o '" + d.file("c") + "' --geometry shells --roots 500 --no-vdb --preview-size 64 --quiet", &err), 0) << err;
    EXPECT_EQ(err.find("UV area"), std::string::npos) << err;
    const std::string report = readFile(d.file("c/cube.json"));
    EXPECT_NE(report.find("\"core\": {\"primitives\": 1, \"vertices\": 24, \"triangles\": 12}"), std::string::npos) << report;
    EXPECT_NE(report.find("\"shells\": {\"textures\": 4, \"width\": 768, \"height\": 768"), std::string::npos) << report;
    // The torus's UVs are its own: no warning.
    writeModel(d.file("torus.glb"), samples::modelByName("torus", 16));
    ASSERT_EQ(runTool("'" + d.file("torus.glb") + "' -o '" + d.file("t") + "' --geometry shells --roots 500 --no-vdb --preview-size 64 --quiet", &err), 0) << err;
    EXPECT_EQ(err.find("UV area"), std::string::npos) << err;
    EXPECT_NEAR(uvOverlap(samples::modelByName("torus", 16)), 0.0, 0.02);
    EXPECT_NEAR(uvOverlap(samples::modelByName("cube", 8)), 1.0, 1e-9);
}

// Shells on a model whose UVs overlap (felt-sample mirrored: the halves x > 0 and x < 0 share their UVs,
// their COLOR_0 warm and cool): the atlas of their own (ExportSettings::shellUVs, auto).
namespace {

// Per channel: the correlation of each shell texel (with wool, inside a triangle of the texture's layout)
// with the model's colour at the surface point that texel stands for, texture x COLOR_0 (flatLight: a
// strand shows its root's colour). layout(t) gives triangle t's three corners in the texture's UVs;
// keep(t) which triangles count.
template <class Layout, class Keep>
std::array<double, 3> colourCorrelation(const Model& m, const Shell& sh, Layout layout, Keep keep) {
    std::vector<double> got[3], want[3];
    const int T = sh.image.width;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        if (!keep(t)) continue;
        const std::array<glm::vec2, 3> q = layout(t);
        glm::vec2 a = q[0] * float(T), b = q[1] * float(T), c = q[2] * float(T);
        const float area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        if (!(std::fabs(area) > 1e-6f)) continue;
        const glm::vec2 lo = glm::min(a, glm::min(b, c)), hi = glm::max(a, glm::max(b, c));
        for (int y = std::max(0, int(lo.y)); y <= std::min(T - 1, int(hi.y)); ++y)
            for (int x = std::max(0, int(lo.x)); x <= std::min(T - 1, int(hi.x)); ++x) {
                const glm::vec2 p(float(x) + 0.5f, float(y) + 0.5f);
                const float w1 = ((p.x - a.x) * (c.y - a.y) - (p.y - a.y) * (c.x - a.x)) / area;
                const float w2 = ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)) / area;
                const glm::vec3 w(1.0f - w1 - w2, w1, w2);
                if (w.x < 0.05f || w.y < 0.05f || w.z < 0.05f) continue;  // off the borders, where strands spill
                const glm::vec4 g = sh.image.at(x, y);
                if (g.a < 0.05f) continue;
                const glm::uvec3 V = m.triangles[t];
                const glm::vec2 uv = m.uvs[V.x] * w.x + m.uvs[V.y] * w.y + m.uvs[V.z] * w.z;
                const glm::vec4 vc = m.colors[V.x] * w.x + m.colors[V.y] * w.y + m.colors[V.z] * w.z;
                const glm::vec4 e = coreColor(m, m.triangleMaterial[t], uv, vc);
                for (int k = 0; k < 3; ++k) {
                    got[k].push_back(g[k]);
                    want[k].push_back(e[k]);
                }
            }
    }
    return {correlation(got[0], want[0]), correlation(got[1], want[1]), correlation(got[2], want[2])};
}

}  // namespace

TEST(SculptureShells, OnMirroredUvsEachAtlasTexelShowsTheWoolOfItsOwnPlaceWhereTheModelsUvsMixBothHalves) {
    TempDir d;
    const Settings s = flatLight();
    const Sculpture sc = sculpt(loadedSample("mirrored", 48, d), s);
    const Model& m = sc.model;
    ASSERT_GT(uvOverlap(m), kAtlasOverlap);
    ExportSettings e;
    e.shellSize = 512;
    const ShellSet set = renderShells(sc.fibers, sc.lit, *sc.surface, m, e);
    ASSERT_FALSE(set.atlas.empty());  // auto: the UVs overlap
    EXPECT_EQ(set.atlas.size, 512);
    e.shellUVs = ShellUVs::Model;
    const ShellSet own = renderShells(sc.fibers, sc.lit, *sc.surface, m, e);
    ASSERT_TRUE(own.atlas.empty());
    auto atlasLayout = [&](size_t t) {
        const glm::uvec3 Q = set.atlas.triangles[t];
        return std::array<glm::vec2, 3>{set.atlas.uv[Q.x], set.atlas.uv[Q.y], set.atlas.uv[Q.z]};
    };
    auto modelLayout = [&](size_t t) {
        const glm::uvec3 V = m.triangles[t];
        return std::array<glm::vec2, 3>{m.uvs[V.x], m.uvs[V.y], m.uvs[V.z]};
    };
    // The warm half only: in the model's UVs its texels are the cool half's too.
    auto warm = [&](size_t t) {
        const glm::uvec3 V = m.triangles[t];
        return m.positions[V.x].x + m.positions[V.y].x + m.positions[V.z].x > 0.0f;
    };
    auto all = [](size_t) { return true; };
    for (size_t i = 0; i < set.shells.size(); ++i) {
        const std::array<double, 3> a = colourCorrelation(m, set.shells[i], atlasLayout, all);
        const std::array<double, 3> w = colourCorrelation(m, own.shells[i], modelLayout, warm);
        for (int k = 0; k < 3; ++k) {
            // Measured: the atlas 0.99 in red and blue, 0.94-0.95 in green (which the halves share); the
            // model's UVs on the warm half 0.30-0.32 in red, 0.08-0.13 in blue, which tell the halves apart.
            EXPECT_GE(a[size_t(k)], 0.9) << "shell " << i << " channel " << k;
            if (k != 1) {
                EXPECT_LT(w[size_t(k)], 0.6) << "shell " << i << " channel " << k << ": the model's UVs agree too";
            }
        }
    }
}

TEST(SculptureShells, TheAtlassGlbGivesTheShellsTheirOwnVerticesUvsAndIndicesOverTheModelsCore) {
    TempDir d;
    Settings s = flatLight();
    s.fibers.roots = 3000;
    const Sculpture sc = sculpt(loadedSample("cube", 8, d), s);
    ExportSettings e;
    e.shells = 3;
    e.shellSize = 64;
    const ShellSet set = renderShells(sc.fibers, sc.lit, *sc.surface, sc.model, e);
    ASSERT_FALSE(set.atlas.empty());
    const UvAtlas& A = set.atlas;
    const std::string path = d.file("c.glb");
    const GlbStats st = writeShellsGlb(path, set, "cube.glb", &sc.model, &sc.lit);
    const size_t nv = sc.model.positions.size(), na = A.vertex.size(), nt = sc.model.triangles.size();
    EXPECT_EQ(st.primitives, 3u);
    EXPECT_EQ(st.vertices, 3 * na);
    EXPECT_EQ(st.indices, 3 * 3 * nt);
    EXPECT_EQ(st.core.vertices, nv);
    tinygltf::Model g;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, path)) << err;
    auto data = [&](int accessor) {
        const tinygltf::Accessor& a = g.accessors[size_t(accessor)];
        const tinygltf::BufferView& v = g.bufferViews[size_t(a.bufferView)];
        return &g.buffers[0].data[v.byteOffset + a.byteOffset];
    };
    const tinygltf::Primitive& core = g.meshes[size_t(g.nodes[0].mesh)].primitives[0];
    EXPECT_EQ(g.accessors[size_t(core.attributes.at("TEXCOORD_0"))].count, nv);  // the core keeps the model's UVs
    const float* cp = reinterpret_cast<const float*>(data(core.attributes.at("POSITION")));
    for (int n = 1; n <= 3; ++n) {
        const tinygltf::Primitive& p = g.meshes[size_t(g.nodes[size_t(n)].mesh)].primitives[0];
        EXPECT_NE(p.attributes.at("TEXCOORD_0"), core.attributes.at("TEXCOORD_0"));
        EXPECT_EQ(g.accessors[size_t(p.attributes.at("TEXCOORD_0"))].count, na);
        EXPECT_EQ(g.accessors[size_t(p.attributes.at("NORMAL"))].count, na);
        EXPECT_EQ(g.accessors[size_t(p.attributes.at("POSITION"))].count, na);
        const float* uv = reinterpret_cast<const float*>(data(p.attributes.at("TEXCOORD_0")));
        const float* nm = reinterpret_cast<const float*>(data(p.attributes.at("NORMAL")));
        const float* sp = reinterpret_cast<const float*>(data(p.attributes.at("POSITION")));
        const uint32_t* ix = reinterpret_cast<const uint32_t*>(data(p.indices));
        EXPECT_EQ(g.accessors[size_t(p.indices)].count, 3 * nt);
        const float h = set.shells[size_t(n - 1)].height;
        double worst = 0.0;
        for (size_t v = 0; v < na; ++v) {
            const uint32_t mv = A.vertex[v];
            EXPECT_EQ(glm::vec2(uv[2 * v], uv[2 * v + 1]), A.uv[v]);
            EXPECT_EQ(glm::vec3(nm[3 * v], nm[3 * v + 1], nm[3 * v + 2]), sc.model.normals[mv]);
            const glm::vec3 want = glm::vec3(cp[3 * mv], cp[3 * mv + 1], cp[3 * mv + 2]) + set.offsetNormals[mv] * h;
            worst = std::max(worst, double(glm::length(glm::vec3(sp[3 * v], sp[3 * v + 1], sp[3 * v + 2]) - want)));
        }
        EXPECT_LT(worst, 1e-7);
        for (size_t t = 0; t < nt; ++t)
            for (int k = 0; k < 3; ++k) EXPECT_EQ(ix[3 * t + size_t(k)], A.triangles[t][k]);
        const tinygltf::Texture& tex = g.textures[size_t(g.materials[size_t(p.material)].pbrMetallicRoughness.baseColorTexture.index)];
        EXPECT_EQ(g.samplers[size_t(tex.sampler)].wrapS, 33071);  // clamped: the atlas lies inside the texture
        EXPECT_EQ(g.samplers[size_t(tex.sampler)].wrapT, 33071);
    }
}

// --material lit and --shell-alpha hashed on a model (issue 30): the core and the shells lit with
// KHR_materials_sheen (no KHR_materials_unlit anywhere), the core's COLOR_0 the model's own colour (the
// baked core's holds Eq. 5's light, darker where the felt shadows it), the shells MASK at 0.5 over an
// opaque core.
TEST(SculptureShells, LitAndHashedTheCoreAndShellsCarryTheSheenAndTheModelsOwnColour) {
    TempDir d;
    Settings s;
    s.fibers.roots = 3000;
    const Sculpture sc = sculpt(loadedSample("cube", 8, d), s);
    ExportSettings e;
    e.shells = 2;
    e.shellSize = 64;
    e.shellUVs = ShellUVs::Model;
    auto written = [&](const ShellSet& set, const std::string& name) {
        const std::string path = d.file(name);
        writeShellsGlb(path, set, "cube.glb", &sc.model, &sc.lit);
        tinygltf::Model m;
        tinygltf::TinyGLTF loader;
        std::string err, warn;
        EXPECT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
        return m;
    };
    auto coreColours = [](const tinygltf::Model& m) {
        const tinygltf::Primitive& core = m.meshes[size_t(m.nodes[0].mesh)].primitives[0];
        const tinygltf::Accessor& a = m.accessors[size_t(core.attributes.at("COLOR_0"))];
        EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE);
        const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
        const unsigned char* p = &m.buffers[0].data[v.byteOffset + a.byteOffset];
        return std::vector<unsigned char>(p, p + 4 * a.count);
    };
    const tinygltf::Model baked = written(renderShells(sc.fibers, sc.lit, *sc.surface, sc.model, e), "baked.glb");
    e.material = MaterialKind::Lit;
    e.shellAlpha = ShellAlpha::Hashed;
    const tinygltf::Model lit = written(renderShells(sc.fibers, sc.lit, *sc.surface, sc.model, e), "lit.glb");
    EXPECT_EQ(lit.extensionsUsed, std::vector<std::string>{"KHR_materials_sheen"});
    const SheenFactors want = sheenOf(sc.lit.settings);
    for (const tinygltf::Material& mat : lit.materials) {
        EXPECT_FALSE(mat.extensions.count("KHR_materials_unlit")) << mat.name;
        ASSERT_TRUE(mat.extensions.count("KHR_materials_sheen")) << mat.name;
        EXPECT_NEAR(mat.extensions.at("KHR_materials_sheen").Get("sheenRoughnessFactor").GetNumberAsDouble(), want.roughness, 1e-6);
        const bool core = mat.name.rfind("core ", 0) == 0;
        EXPECT_EQ(mat.alphaMode, core ? "OPAQUE" : "MASK") << mat.name;
        if (!core) {
            EXPECT_EQ(mat.alphaCutoff, 0.5) << mat.name;
        }
    }
    const std::vector<unsigned char> bc = coreColours(baked), lc = coreColours(lit);
    ASSERT_EQ(bc.size(), 4 * sc.model.positions.size());
    ASSERT_EQ(lc.size(), bc.size());
    size_t darker = 0;
    for (size_t v = 0; v < sc.model.positions.size(); ++v) {
        const glm::vec4 c = sc.model.colors.size() == sc.model.positions.size() ? sc.model.colors[v] : glm::vec4(1.0f);
        for (int k = 0; k < 3; ++k) {
            EXPECT_NEAR(lc[4 * v + k], std::lround(255.0f * std::clamp(c[k], 0.0f, 1.0f)), 1) << "vertex " << v;  // linear, as glTF
            darker += bc[4 * v + k] + 2 < lc[4 * v + k];
        }
    }
    EXPECT_GT(darker, 0u);  // the baked core holds the felt's shadow: the comparison can tell
}

namespace {

// The mean linear luminance of the middle quarter of a face-on preview of a sculpture, and its pixels.
Picture faceOn(const Sculpture& sc, float az, float el, int size) {
    PreviewSettings p;
    p.autoView = false;
    p.azimuth = az;
    p.elevation = el;
    p.size = {size, size};
    p.background = glm::vec4(0.0f);
    return renderPreview(sc.fibers, sc.lit, sc.surface->framing(sc.fibers, p), p, &sc.model);
}

double middleLuminance(const Picture& p) {
    double sum = 0;
    size_t n = 0;
    for (int y = p.height * 3 / 8; y < p.height * 5 / 8; ++y)
        for (int x = p.width * 3 / 8; x < p.width * 5 / 8; ++x) {
            const glm::vec4 c = p.at(x, y);
            if (c.a < 0.5f) continue;
            sum += 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b, ++n;
        }
    return n ? sum / double(n) : 0.0;
}

Settings pictureSculpture() {
    Settings s;
    EXPECT_EQ(applyStyle(s, "picture"), "");
    s.fibers.paletteResponse = paletteResponse(s.light);
    s.fibers.roots = 6000;
    s.shadow.lightDir = {-1.0f, 0.2f, 0.4f};  // from the left side (-x), a little from the front
    return s;
}

}  // namespace

TEST(Sculpture, FacesShowWhereTheLightIsAndAYellowStaysYellowInItsShadow) {
    // Issue 28, goal 5. A white cube lit from its -x side: the face turned away (+x, in the core's shadow)
    // at most 0.6 of the lit face's linear luminance, and the front (+z, the light at 66 degrees from its
    // normal) at least 10% darker than the -x face (the wool response alone, 1 - (1 - c)^k, kept a white at
    // 0.95-1.0 from every side); a yellow sphere's darkest and lightest 10% within 8 degrees of hue.
    TempDir d;
    const Settings s = pictureSculpture();
    const std::string cubePath = d.file("white.glb");
    writeModel(cubePath, samples::cube(0.15f, flatImage(32, 32, glm::vec3(0.9f))));
    const Sculpture cube = sculpt(readModel(cubePath), s, 4);
    const double lit = middleLuminance(faceOn(cube, 90.0f, 0.0f, 128));    // the -x face
    const double away = middleLuminance(faceOn(cube, -90.0f, 0.0f, 128));  // the +x face
    const double front = middleLuminance(faceOn(cube, 0.0f, 0.0f, 128));   // the +z face
    std::printf("[ white cube ] -x %.3f, +z %.3f (%.2f), +x %.3f (%.2f)\n", lit, front, front / lit, away, away / lit);
    EXPECT_GT(lit, 0.3);
    EXPECT_LE(away, 0.6 * lit);
    EXPECT_LE(front, 0.9 * lit);
    const std::string spherePath = d.file("yellow.glb");
    writeModel(spherePath, samples::sphere(16, 32, 0.1f, flatImage(32, 32, glm::vec3(0.9f, 0.65f, 0.05f))));
    const Sculpture sphere = sculpt(readModel(spherePath), s, 4);
    const Picture p = faceOn(sphere, kModelAzimuth, kModelElevation, 192);
    std::vector<std::pair<float, glm::vec3>> px;
    for (const glm::vec4& c : p.pixels)
        if (c.a > 0.99f) px.push_back({0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b, glm::vec3(c)});
    ASSERT_GT(px.size(), 1000u);
    std::sort(px.begin(), px.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    auto hue = [&](size_t b, size_t e) {
        glm::vec3 m(0.0f);
        for (size_t i = b; i < e; ++i) m += px[i].second;
        const glm::vec3 q = linearToLab(m / float(e - b));
        return glm::degrees(std::atan2(q.z, q.y));
    };
    const float dark = hue(0, px.size() / 10), light = hue(px.size() - px.size() / 10, px.size());
    std::printf("[ yellow sphere ] hue of the darkest 10%% %.1f, of the lightest %.1f\n", dark, light);
    EXPECT_LE(std::fabs(light - dark), 8.0f);
    EXPECT_LT(px.front().first, 0.6f * px.back().first) << "and it is shaded";
}
