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
                const glm::vec3 c = lit.color[v];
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
    ASSERT_EQ(lit.color.size(), f.vertexCount());
    for (size_t fi = 0; fi < f.fiberCount(); fi += 97)
        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) {
            const float T = sampleTransmittance(g, f.positions[v]);
            const glm::vec3 want = f.color[fi] * s.light.ambient + f.color[fi] * T * s.light.diffuse;  // Eq. 5
            ASSERT_NEAR(glm::length(lit.color[v] - want), 0.0f, 1e-5f);
            ASSERT_EQ(lit.rgba(v, f.layerOf(fi)).a, f.layerOpacity[f.layerOf(fi)]);
        }
    ASSERT_EQ(lit.layerOpacity.size(), f.layerCount());
    for (float a : lit.layerOpacity) EXPECT_EQ(a, s.fibers.opacity) << "the paper: one strand opacity";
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
        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) ASSERT_EQ(lit.color[v], want);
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
