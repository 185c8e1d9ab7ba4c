// Properties of the baked lighting (paper Section 3, Eq. 5) on top of the shadow grid.
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace felt;
using namespace felt::test;

namespace {

struct LayerMeans { double top = 0, bottom = 0, topLum = 0, bottomLum = 0; };

LayerMeans layerMeans(const FiberSet& f, const ShadowGrid& g, const LitFibers& lit) {
    LayerMeans m;
    auto mean = [&](size_t L, double& t, double& lum) {
        size_t n = 0;
        for (uint32_t fi = f.layerStart[L]; fi < f.layerStart[L + 1]; ++fi)
            for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v, ++n) {
                t += sampleTransmittance(g, f.positions[v]);
                const glm::vec3 c = lit.colorOf(f, v, fi);
                lum += 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
            }
        t /= double(n);
        lum /= double(n);
    };
    mean(f.layerCount() - 1, m.top, m.topLum);
    mean(0, m.bottom, m.bottomLum);
    return m;
}

}  // namespace

TEST(Lighting, TopLayerGetsMoreLightThanBottomLayer) {
    const Settings s;
    const Felt w = feltOf(photoLike(64, 64), s, 5);
    const LayerMeans m = layerMeans(w.fibers, w.grid, w.lit);
    EXPECT_GT(m.top, m.bottom + 0.2) << "mean transmittance, top vs bottom layer";
    EXPECT_GT(m.topLum, m.bottomLum) << "mean lit luminance, top vs bottom layer";
    // The default f is meant to give a visible but not black self-shadow (see ShadowSettings).
    EXPECT_GT(m.bottom, 0.3);
    EXPECT_LT(m.bottom, 0.6);
}

TEST(Lighting, VertexColourIsEq5WithStrandOpacity) {
    Settings s;
    s.light.ambient = {0.2f, 0.3f, 0.4f};
    s.light.diffuse = {0.9f, 0.8f, 0.7f};
    const Felt w = feltOf(photoLike(20, 20), s, 2);
    const FiberSet& f = w.fibers;
    const ShadowGrid& g = w.grid;
    const LitFibers& lit = w.lit;
    ASSERT_EQ(lit.vertexCount(), f.vertexCount());
    for (size_t fi = 0; fi < f.fiberCount(); fi += 97)
        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) {
            const float T = sampleTransmittance(g, f.positions[v]);
            const glm::vec3 want = f.color[fi] * s.light.ambient + f.color[fi] * T * s.light.diffuse;  // Eq. 5
            ASSERT_NEAR(glm::length(lit.colorOf(f, v, fi) - want), 0.0f, 1e-5f);
            ASSERT_EQ(lit.rgba(f, v, fi, f.layerOf(fi)).a, f.layerOpacity[f.layerOf(fi)]);
        }
    ASSERT_EQ(lit.layerOpacity.size(), f.layerCount());
    for (float a : lit.layerOpacity) EXPECT_EQ(a, s.fibers.opacity) << "the paper: one strand opacity";
}

TEST(Lighting, TheBakeKeepsFourBytesAVertexAndTheSheensStrengthOnlyWithASheen) {
    // What varies per vertex is the light: the bake keeps one float a vertex (T), a second only with the
    // sheen, and no per-vertex colour (colorOf makes it from the strand's); the wool response adds a
    // strand's log absorption, per strand.
    Settings s;
    const Felt w = feltOf(photoLike(20, 20), s, 2);
    const size_t nv = w.fibers.vertexCount();
    EXPECT_EQ(w.lit.light.size(), nv);
    EXPECT_EQ(w.lit.vertexCount(), nv);
    EXPECT_TRUE(w.lit.color.empty());
    EXPECT_TRUE(w.lit.highlight.empty());
    EXPECT_TRUE(w.lit.logAbsorb.empty());
    LightSettings silk = s.light;
    silk.sheen = 0.5f;
    silk.response = Response::Wool;
    const LitFibers a = bakeLighting(w.fibers, w.grid, silk);
    EXPECT_EQ(a.light.size(), nv);
    EXPECT_EQ(a.highlight.size(), nv);
    EXPECT_EQ(a.logAbsorb.size(), w.fibers.fiberCount());
    EXPECT_TRUE(a.color.empty());
    // The light is T where nothing else shapes it: the trilinear lookup itself.
    for (size_t v = 0; v < nv; v += 101) ASSERT_EQ(w.lit.light[v], sampleTransmittance(w.grid, w.fibers.positions[v])) << v;
}

TEST(Lighting, NoShadowGivesFullDiffuse) {
    Settings s;
    s.shadow.enabled = false;
    const Felt w = feltOf(photoLike(20, 20), s, 2);
    const FiberSet& f = w.fibers;
    const LitFibers& lit = w.lit;
    EXPECT_EQ(w.grid.extinction, 0.0f) << "no self-shadowing is a grid without extinction";
    EXPECT_FALSE(w.grid.density.empty()) << "the density is still there for the VDB";
    for (size_t fi = 0; fi < f.fiberCount(); ++fi) {
        const glm::vec3 want = f.color[fi] * s.light.ambient + f.color[fi] * s.light.diffuse;  // Eq. 5, T = 1
        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) ASSERT_EQ(lit.colorOf(f, v, fi), want);
    }
}

TEST(Lighting, SameColoursAtAnyThreadCount) {
    const Settings s;
    const FiberSet f = grow(photoLike(40, 32), s.fibers, 9);
    setThreadCount(1);
    const LitFibers a = bakeLighting(f, buildShadowGrid(f, s.shadow), s.light);
    setThreadCount(2);
    const LitFibers b = bakeLighting(f, buildShadowGrid(f, s.shadow), s.light);
    setThreadCount(0);
    ASSERT_EQ(a.color.size(), b.color.size());
    EXPECT_EQ(0, std::memcmp(a.color.data(), b.color.data(), a.color.size() * sizeof(glm::vec3)));
}

TEST(Lighting, SheenPeaksOnStrandsAcrossTheHalfVectorAndAddsNoLight) {
    // Silk's sheen (Kajiya and Kay 1989, the specular term of a thin cylinder): for a fixed light and
    // viewer, a vertex's colour is the matte one times 1 + X (q - 1), q = sin(t, H)^p over its mean on the
    // strands: strongest where the tangent is perpendicular to the half vector H, falling off as sin^p;
    // a small exponent spreads it (mohair's halo), a large one narrows it (silk); and the mean colour is
    // the matte felt's, so the sheen changes where the light is, not the picture's colour.
    Settings s;
    s.shadow.enabled = false;  // T = 1: the highlight alone
    s.fibers.isotropic = true;
    s.fibers.beta = 1.0f;      // strands out of the plane too, so t.H covers -1..1
    const Felt w = feltOf(flatImage(32, 32, glm::vec3(0.2f)), s, 3);
    const glm::vec3 toLight = -w.grid.axisW;
    double at35[2] = {0, 0};
    for (float exponent : {4.0f, 150.0f}) {
        LightSettings sheen = s.light;
        sheen.sheen = 0.5f;
        sheen.sheenExponent = exponent;
        sheen.toViewer = viewerDirection(30.0f, 20.0f);
        const glm::vec3 H = glm::normalize(toLight + sheen.toViewer);
        const LitFibers a = bakeLighting(w.fibers, w.grid, sheen);
        // Bin the gain (sheen over matte, green) by |cos(t, H)|, and the lobe's own mean over the vertices.
        double gain[10] = {}, n[10] = {}, lobe = 0, nl = 0, sumSheen = 0, sumMatte = 0;
        const FiberSet& f = w.fibers;
        for (size_t fi = 0; fi < f.fiberCount(); ++fi)
            for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) {
                sumSheen += a.colorOf(f, v, fi).g, sumMatte += w.lit.colorOf(f, v, fi).g;
                if (v == f.fiberStart[fi] || v + 1 >= f.fiberStart[fi + 1]) continue;
                const glm::vec3 t = glm::normalize(f.positions[v + 1] - f.positions[v - 1]);
                const float c = std::fabs(glm::dot(t, H));
                const int b = std::min(9, int(c * 10.0f));
                gain[b] += double(a.colorOf(f, v, fi).g / w.lit.colorOf(f, v, fi).g), n[b] += 1;
                lobe += std::pow(std::max(0.0, 1.0 - double(c) * c), 0.5 * exponent), nl += 1;
            }
        for (int b = 0; b < 10; ++b) ASSERT_GT(n[b], 0) << "no strand with |cos(t, H)| in bin " << b;
        // The model at |cos| 0.05, the first bin's middle: 1 + 0.5 (sin^p / mean - 1).
        const double want0 = 1.0 + 0.5 * (std::pow(1.0 - 0.05 * 0.05, 0.5 * exponent) / (lobe / nl) - 1.0);
        std::printf("[ sheen p=%g ] gain by |cos(t,H)| bin: %.3f (0-0.1, model %.3f) %.3f (0.3-0.4) %.3f (0.9-1); mean colour %.4f of the matte's\n",
                    exponent, gain[0] / n[0], want0, gain[3] / n[3], gain[9] / n[9], sumSheen / sumMatte);
        for (int b = 0; b + 1 < 10; ++b) EXPECT_GE(gain[b] / n[b], gain[b + 1] / n[b + 1]) << "bin " << b;
        EXPECT_GT(gain[0] / n[0], 1.2) << "a highlight across H";
        EXPECT_NEAR(gain[0] / n[0], want0, 0.15 * want0);
        EXPECT_LT(gain[9] / n[9], 0.9) << "the light it takes from strands along H";
        EXPECT_NEAR(sumSheen / sumMatte, 1.0, 0.02) << "the sheen moves light, it adds none";
        at35[exponent > 10.0f] = gain[3] / n[3];
    }
    // The exponent narrows it: at |cos| 0.3-0.4 silk's strands are below the mean light, mohair's near it.
    EXPECT_LT(at35[1], 0.7);
    EXPECT_GT(at35[0], 0.9);
}
