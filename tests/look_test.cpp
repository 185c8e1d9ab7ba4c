// Properties of the look beyond the paper (the picture style, settings.cpp): isotropic fuzz, crimp,
// faint edges followed, colour variation, heathered palette, wool response and exposure.
#include "settings.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <numbers>
#include <tuple>

using namespace felt;
using namespace felt::test;

namespace {

Settings pictureStyle() {
    Settings s;
    EXPECT_EQ(applyStyle(s, "picture"), "");
    return s;
}

// Mean cos(4 theta) of the undirected strands' chords in the plane: 0 for directions uniform on the
// circle, negative when the diagonals are favoured (Eq. 3's uniform square).
double fourFold(const FiberSet& f) {
    double c4 = 0;
    size_t n = 0;
    for (size_t L = 0; L < f.layerCount(); ++L) {
        if (f.layerKind[L] != StrandKind::Undirected) continue;
        for (uint32_t i = f.layerStart[L]; i < f.layerStart[L + 1]; ++i) {
            const glm::vec3 d = f.positions[f.fiberStart[i + 1] - 1] - f.positions[f.fiberStart[i]];
            c4 += std::cos(4.0 * std::atan2(double(d.y), double(d.x)));
            ++n;
        }
    }
    return c4 / double(n);
}

// Turning angles (radians, in the plane) between consecutive segments of every strand.
std::vector<float> turningAngles(const FiberSet& f) {
    std::vector<float> a;
    for (size_t i = 0; i < f.fiberCount(); ++i)
        for (uint32_t v = f.fiberStart[i] + 2; v < f.fiberStart[i + 1]; ++v) {
            const glm::vec3 d0 = f.positions[v - 1] - f.positions[v - 2], d1 = f.positions[v] - f.positions[v - 1];
            a.push_back(float(std::atan2(double(d0.x * d1.y - d0.y * d1.x), double(d0.x * d1.x + d0.y * d1.y))));
        }
    return a;
}

// Mean |cos| between directed strands' chords and the edge direction, at roots beside the faint edges
// of vertical stripes 4 px wide of the given contrast (the edges run along y; the picture's own
// contrast is its 90th percentile gradient, so its edges must be a good part of it, as a photo's are).
double alongFaintEdge(const FiberSettings& s, float contrast) {
    const int w = 64, h = 64;
    Image img = flatImage(w, h, glm::vec3(0.4f));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            if ((x / 4) % 2) img.pixels[size_t(y) * w + x] = glm::vec4(glm::vec3(0.4f + contrast), 1.0f);
    const FiberSet f = grow(img, s, 11);
    double sum = 0;
    size_t n = 0;
    for (size_t L = 0; L < f.layerCount(); ++L) {
        if (f.layerKind[L] != StrandKind::Directed) continue;
        for (uint32_t i = f.layerStart[L]; i < f.layerStart[L + 1]; ++i) {
            const int x = int(f.root[i] % w), y = int(f.root[i] / w);
            if ((x % 4 != 0 && x % 4 != 3) || x < 4 || x >= w - 4 || y < 4 || y >= h - 4) continue;
            const glm::vec2 c = glm::vec2(f.positions[f.fiberStart[i + 1] - 1] - f.positions[f.fiberStart[i]]);
            sum += std::fabs(c.y) / glm::length(c);
            ++n;
        }
    }
    EXPECT_GT(n, 300u);
    return sum / double(n);
}

}  // namespace

TEST(Look, IsotropicUndirectedStrandsHaveNoFourFoldBias) {
    // Eq. 3's uniform square: directions favour the diagonals (cos 4 theta < 0); --isotropic draws the
    // in-plane term on the circle. (sigma 0 and no crimp, so only the overall direction counts.)
    Image img = flatImage(96, 96, glm::vec3(0.5f));
    FiberSettings s;
    s.sigma = 0.0f;
    const double square = fourFold(grow(img, s, 3));
    s.isotropic = true;
    const double circle = fourFold(grow(img, s, 3));
    std::printf("mean cos(4 theta) of undirected chords: square %.4f, isotropic %.4f\n", square, circle);
    EXPECT_LT(square, -0.05) << "the paper's square favours the diagonals";
    EXPECT_LT(std::fabs(circle), 0.01) << "isotropic: no preferred axis";
}

TEST(Look, CrimpWavesStrandsByItsAmplitudeAndPeriod) {
    // Without noise (sigma 0) a crimped strand turns by crimp (sin(phase + a) - sin(phase)) per segment,
    // a = 2 pi / period: its turning angles are bounded by 2 crimp sin(a / 2) and their rms is
    // crimp sin(a / 2) sqrt(2). Straight strands do not turn at all.
    Image img = flatImage(40, 40, glm::vec3(0.5f));
    FiberSettings s;
    s.sigma = 0.0f;
    s.segments = 24;
    s.beta = 0.0f;  // in the plane, so the plane's turning angle is the whole turn
    for (const float crimp : {0.0f, 0.2f, 0.4f}) {
        s.crimp = crimp;
        s.crimpPeriod = 8.0f;
        const std::vector<float> a = turningAngles(grow(img, s, 5));
        double sq = 0, mx = 0;
        for (float t : a) sq += double(t) * t, mx = std::max(mx, double(std::fabs(t)));
        const double rms = std::sqrt(sq / double(a.size())), half = std::sin(std::numbers::pi / 8.0);
        EXPECT_NEAR(rms, crimp * half * std::sqrt(2.0), 0.01 + 0.03 * crimp) << "crimp " << crimp;
        EXPECT_LE(mx, 2.0 * crimp * half + 1e-3) << "crimp " << crimp;
    }
}

TEST(Look, CrimpedStrandsTurningAnglesWithTheStylesNoise) {
    // The picture style's strands (sigma 0.2, crimp 0.35 over 6 segments): the distribution the README
    // documents. Crimp widens the paper's turning angles and keeps them a wave (no loops).
    Image img = flatImage(48, 48, glm::vec3(0.5f));
    FiberSettings paper;
    const Settings picture = pictureStyle();
    auto stats = [&](const FiberSettings& s, const char* name) {
        std::vector<float> a = turningAngles(grow(img, s, 8));
        std::sort(a.begin(), a.end(), [](float x, float y) { return std::fabs(x) < std::fabs(y); });
        auto q = [&](double p) { return std::fabs(a[size_t(p * double(a.size() - 1))]) * 180.0 / std::numbers::pi; };
        std::printf("%s turning angles |deg|: median %.1f, 90%% %.1f, 99%% %.1f\n", name, q(0.5), q(0.9), q(0.99));
        return q(0.5);
    };
    const double p = stats(paper, "paper"), c = stats(picture.fibers, "picture");
    EXPECT_GT(c, p * 1.1) << "crimp adds turning";
    EXPECT_LT(c, 60.0) << "a wave, not a tangle";
}

TEST(Look, EdgeContrastFollowsFaintEdges) {
    // A step of 0.03 in linear light: its Sobel gradient is far below Eq. 4's uniform term, so the
    // paper's directed strands barely notice it; at the picture's own contrast they follow it.
    FiberSettings s;
    const double paper = alongFaintEdge(s, 0.03f);
    s.edgeContrast = true;
    s.edgeGainMax = 64.0f;
    const double scaled = alongFaintEdge(s, 0.03f);
    std::printf("|cos| to a faint edge: paper %.3f, edge contrast %.3f\n", paper, scaled);
    EXPECT_LT(paper, 0.8);
    EXPECT_GE(scaled, 0.9);
}

TEST(Look, VariationKeepsTheMeanColourAndVaries) {
    // c -> 1 - (1 - c')^V with V lognormal of mean 1, c' the wool dyed for c: the mean is c for dark
    // and light wool alike (without the dye the map, concave in V, darkened light wool: 0.9 -> 0.84 at
    // variation 0.5), strands differ, none passes white.
    for (const float grey : {0.05f, 0.4f, 0.7f, 0.9f}) {
        Image img = flatImage(64, 64, glm::vec3(grey));
        FiberSettings s;
        s.variation = 0.5f;
        const FiberSet f = grow(img, s, 4);
        double sum = 0, sq = 0, mx = 0;
        for (const glm::vec3& c : f.color) sum += c.g, sq += double(c.g) * c.g, mx = std::max(mx, double(c.g));
        const double mean = sum / double(f.color.size()), sd = std::sqrt(sq / double(f.color.size()) - mean * mean);
        EXPECT_NEAR(mean, grey, 0.01) << "grey " << grey;
        EXPECT_GT(sd, 0.1 * grey * (1.0 - grey)) << "grey " << grey;
        EXPECT_LE(mx, 1.0);
    }
}

TEST(Look, PaletteSharesMixToTheColour) {
    // Inside the palette's hull the shares' mean is the colour exactly (no residual); outside, the
    // residual is what the mix lacks.
    const std::vector<glm::vec3> P = {{0.1f, 0.1f, 0.1f}, {0.8f, 0.2f, 0.1f}, {0.2f, 0.7f, 0.2f}, {0.2f, 0.2f, 0.9f}, {0.9f, 0.9f, 0.8f}};
    float cdf[5];
    for (const glm::vec3 c : {glm::vec3(0.4f, 0.4f, 0.4f), glm::vec3(0.5f, 0.3f, 0.2f), glm::vec3(0.3f, 0.5f, 0.4f)}) {
        const glm::vec3 res = paletteShares(P, c, 0.3f, cdf);
        glm::vec3 mean(0.0f);
        float prev = 0.0f;
        int used = 0;
        for (int i = 0; i < 5; ++i) {
            ASSERT_GE(cdf[i], prev);
            mean += (cdf[i] - prev) * P[i];
            used += cdf[i] - prev > 0.05f;
            prev = cdf[i];
        }
        EXPECT_FLOAT_EQ(cdf[4], 1.0f);
        EXPECT_LT(glm::length(mean - c), 1e-3f) << "inside the hull";
        EXPECT_LT(glm::length(res), 1e-3f);
        EXPECT_GE(used, 2) << "a mix, not one colour";
    }
    const glm::vec3 outside(0.0f, 0.0f, 0.0f);
    const glm::vec3 res = paletteShares(P, outside, 0.3f, cdf);
    EXPECT_GT(glm::length(res), 0.05f);
}

TEST(Look, PaletteSharesOffALineOfTwoWoolsKeepBoth) {
    // A colour just off the line between two wools (0.03 from their midpoint) is outside the palette's
    // hull: the mix keeps both (the soft constraint), where the exact one put 0.94 on one wool and left a
    // residual of 0.24; the residual is the rest.
    const std::vector<glm::vec3> P = {{0.05f, 0.05f, 0.05f}, {0.57f, 0.55f, 0.21f}, {0.80f, 0.16f, 0.05f}, {0.1f, 0.2f, 0.9f}};
    const glm::vec3 mid = 0.5f * (P[1] + P[2]), off = mid + glm::vec3(0.012f, -0.004f, 0.027f);
    float cdf[4];
    const glm::vec3 res = paletteShares(P, off, 0.15f, cdf);
    const float w1 = cdf[1] - cdf[0], w2 = cdf[2] - cdf[1];
    EXPECT_GT(w1, 0.25f);
    EXPECT_GT(w2, 0.25f);
    glm::vec3 mean(0.0f);
    float prev = 0.0f;
    for (int i = 0; i < 4; ++i) mean += (cdf[i] - prev) * P[i], prev = cdf[i];
    EXPECT_LT(glm::length(mean + res - off), 1e-4f) << "the residual makes up the mean";
    EXPECT_LT(glm::length(res), 0.05f);
}

TEST(Look, PaletteSharesTakeNoWoolBeyondTheirReach) {
    // A purple between a blue pair, far from an orange and a white: mixed exactly, the orange takes a
    // share (tufts of orange in purple); within reach 0.4 only the blues share it, and the residual
    // keeps the colour.
    const std::vector<glm::vec3> P = {{0.05f, 0.05f, 0.5f}, {0.15f, 0.15f, 0.8f}, {0.95f, 0.5f, 0.1f}, {0.95f, 0.95f, 0.95f}};
    const glm::vec3 purple(0.4f, 0.05f, 0.6f);
    float exact[4], near[4];
    paletteShares(P, purple, 0.15f, exact);
    const glm::vec3 res = paletteShares(P, purple, 0.15f, near, 0.4f);
    EXPECT_GT(exact[2] - exact[1], 0.05f) << "the exact mix uses the orange";
    EXPECT_FLOAT_EQ(near[2] - near[1], 0.0f);
    EXPECT_FLOAT_EQ(near[3] - near[2], 0.0f);
    glm::vec3 mean = near[0] * P[0] + (near[1] - near[0]) * P[1];
    EXPECT_LT(glm::length(mean + res - purple), 1e-4f);
}

TEST(Look, PaletteHeathersSaturatedColoursAndKeepsTheirLook) {
    // Four flat quadrants as the OpenCV logo's (a red and a blue at the gamut's edge, R = 1 and B = 1, a
    // green, a grey) and a few white pixels, in the picture style with --palette 8 (4 pairs). Every
    // quadrant is heathered, mixed of at least two wools in large shares (a red at R = 1 cannot be mixed
    // from a lighter and a darker red: its pair must differ in hue), and its lit colour's mean stays
    // within dE 2 of the run without the palette. Every wool is inside the gamut.
    const int n = 48;
    const glm::vec3 q[4] = {{1.0f, 0.023f, 0.058f}, {0.258f, 0.70f, 0.136f}, {0.006f, 0.266f, 1.0f}, {0.18f, 0.18f, 0.18f}};
    Image img;
    img.width = img.height = n;
    img.pixels.resize(size_t(n) * n);
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) img.at(x, y) = glm::vec4(q[(y >= n / 2) * 2 + (x >= n / 2)], 1.0f);
    for (int i = 0; i < 6; ++i) img.at(3 + i, 3) = glm::vec4(1.0f);
    Settings s = pictureStyle();
    const Felt plain = feltOf(img, s, 4);
    s.fibers.palette = 8;
    const Felt heathered = feltOf(img, s, 4);
    ASSERT_EQ(heathered.fibers.palette.size(), 8u);
    for (const glm::vec3& w : heathered.fibers.palette) {
        EXPECT_GE(std::min({w.r, w.g, w.b}), 0.0f);
        EXPECT_LE(std::max({w.r, w.g, w.b}), 1.0f);
    }
    const std::vector<glm::vec3> c0 = litColors(plain.fibers, plain.lit), c1 = litColors(heathered.fibers, heathered.lit);
    auto woolOf = [&](size_t fi) {  // the nearest wool to the strand's colour (before its variation)
        size_t best = 0;
        for (size_t k = 1; k < 8; ++k)
            if (glm::length(heathered.fibers.color[fi] - heathered.fibers.palette[k]) < glm::length(heathered.fibers.color[fi] - heathered.fibers.palette[best])) best = k;
        return best;
    };
    for (int quad = 0; quad < 4; ++quad) {
        auto inside = [&](uint32_t root) {  // inside the quadrant, away from its borders (strands reach ~2 px)
            const int x = int(root % n), y = int(root / n), qx = quad % 2, qy = quad / 2;
            return x >= qx * n / 2 + 4 && x < (qx + 1) * n / 2 - 4 && y >= qy * n / 2 + 4 && y < (qy + 1) * n / 2 - 4;
        };
        glm::dvec3 m0(0.0), m1(0.0);
        size_t v0 = 0, v1 = 0;
        std::vector<size_t> count(8, 0);
        size_t strands = 0;
        for (const Felt* f : {&plain, &heathered})
            for (size_t fi = 0; fi < f->fibers.fiberCount(); ++fi) {
                if (!inside(f->fibers.root[fi])) continue;
                for (uint32_t v = f->fibers.fiberStart[fi]; v < f->fibers.fiberStart[fi + 1]; ++v)
                    (f == &plain ? m0 : m1) += glm::dvec3(f == &plain ? c0[v] : c1[v]), ++(f == &plain ? v0 : v1);
                if (f == &heathered) ++count[woolOf(fi)], ++strands;
            }
        std::sort(count.begin(), count.end(), std::greater<>());
        const double dE = glm::length(linearToLab(glm::vec3(m1 / double(v1))) - linearToLab(glm::vec3(m0 / double(v0))));
        std::printf("[ palette ] quadrant %d: its two commonest wools %.2f and %.2f of its strands, dE %.2f\n", quad,
                    double(count[0]) / double(strands), double(count[1]) / double(strands), dE);
        EXPECT_GT(double(count[1]) / double(strands), 0.2) << "quadrant " << quad << " is of one wool";
        EXPECT_LT(dE, 2.0) << "quadrant " << quad;
    }
}

TEST(Look, PaletteHeathersAFlatPatchAndKeepsItsMean) {
    // A flat patch: every strand one of a few wools, each root's layers mixed so their mean is the
    // patch's colour, and the strands' colours differ (palette off: all alike).
    Image img = flatImage(48, 48, glm::vec3(0.5f, 0.25f, 0.1f));
    FiberSettings s;
    s.palette = 6;
    s.paletteTuft = 0.0f;  // each root's layers stratified: its mean is the colour (tufts: the next test)
    const FiberSet f = grow(img, s, 6);
    ASSERT_FALSE(f.palette.empty());
    ASSERT_EQ(f.paletteCount.size(), f.palette.size());
    size_t total = 0, kinds = 0;
    for (size_t n : f.paletteCount) total += n, kinds += n > 0;
    EXPECT_EQ(total, f.fiberCount());
    EXPECT_GE(kinds, 2u);
    glm::dvec3 mean(0.0);
    std::map<std::tuple<float, float, float>, size_t> distinct;
    for (const glm::vec3& c : f.color) mean += glm::dvec3(c), ++distinct[{c.r, c.g, c.b}];
    mean /= double(f.color.size());
    EXPECT_LT(glm::length(glm::vec3(mean) - glm::vec3(0.5f, 0.25f, 0.1f)), 0.01f);
    EXPECT_GE(distinct.size(), 2u);
}

TEST(Look, PaletteTuftsAreOfOneWoolAndKeepTheMeanOverTheirBlocks) {
    // With tufts (--palette-tuft 3, the default) neighbouring roots take the same wool in a layer far
    // more often than roots drawing alone, and every 12 x 12 block of roots (4 x 4 tufts, stratified)
    // keeps the patch's colour.
    const int n = 48;
    Image img = flatImage(n, n, glm::vec3(0.5f, 0.25f, 0.1f));
    auto woolOf = [](const FiberSet& f, size_t fi) {
        size_t best = 0;
        for (size_t k = 1; k < f.palette.size(); ++k)
            if (glm::length(f.color[fi] - f.palette[k]) < glm::length(f.color[fi] - f.palette[best])) best = k;
        return best;
    };
    double same[2] = {0, 0};
    for (int tufts = 0; tufts < 2; ++tufts) {
        FiberSettings s;
        s.palette = 6;
        s.variation = 0.0f;
        s.paletteTuft = tufts ? 3.0f : 0.0f;
        const FiberSet f = grow(img, s, 6);
        ASSERT_EQ(f.fiberCount(), size_t(n * n) * f.layerStart.size() - size_t(n * n));  // every root grows
        size_t pairs = 0, agree = 0;
        std::vector<glm::dvec3> block(16, glm::dvec3(0.0));
        for (size_t L = 0; L + 1 < f.layerStart.size(); ++L) {
            const uint32_t b = f.layerStart[L];
            for (int y = 0; y < n; ++y)
                for (int x = 0; x < n; ++x) {
                    const size_t fi = b + size_t(y) * n + x;
                    ASSERT_EQ(f.root[fi], uint32_t(y * n + x));
                    block[size_t(y / 12) * 4 + size_t(x / 12)] += glm::dvec3(f.color[fi]);
                    if (x + 1 < n) ++pairs, agree += woolOf(f, fi) == woolOf(f, fi + 1);
                }
        }
        same[tufts] = double(agree) / double(pairs);
        if (tufts) {
            // A block holds about 16 tufts, cut irregularly. One draw per tuft with no strata would put
            // a block's mean some 0.07 (the pair's 0.28 half-distance / 4) from the colour, and the worst
            // of 16 blocks twice that; the strata keep every block within 0.06, the whole within 0.01.
            const double perBlock = 144.0 * double(f.layerStart.size() - 1);
            glm::dvec3 all(0.0);
            double worst = 0;
            for (const glm::dvec3& m : block) {
                all += m;
                worst = std::max(worst, double(glm::length(glm::vec3(m / perBlock) - glm::vec3(0.5f, 0.25f, 0.1f))));
            }
            std::printf("[ tufts ] mean off by %.4f, the worst 12 x 12 block by %.4f\n",
                        double(glm::length(glm::vec3(all / (16.0 * perBlock)) - glm::vec3(0.5f, 0.25f, 0.1f))), worst);
            EXPECT_LT(glm::length(glm::vec3(all / (16.0 * perBlock)) - glm::vec3(0.5f, 0.25f, 0.1f)), 0.01f);
            EXPECT_LT(worst, 0.06);
        }
    }
    std::printf("[ tufts ] neighbours of one wool: %.3f alone, %.3f in tufts of 3\n", same[0], same[1]);
    EXPECT_GT(same[1], same[0] + 0.25);
}

TEST(Look, WoolResponseAndExposureNeverPassWhite) {
    // At any exposure the wool response 1 - (1 - c)^k stays below 1, and the linear path scales a
    // colour past white down keeping its hue.
    for (const Response r : {Response::Wool, Response::Linear}) {
        Settings s = pictureStyle();
        s.light.response = r;
        s.light.exposure = 20.0f;
        s.fibers.variation = 0.0f;  // every strand the input's hue
        const Felt w = feltOf(flatImage(24, 24, glm::vec3(0.9f, 0.6f, 0.3f)), s, 3);
        size_t atTop = 0;
        for (const glm::vec3& c : litColors(w.fibers, w.lit)) {
            ASSERT_LE(std::max({c.r, c.g, c.b}), 1.0f + 1e-6f);
            ASSERT_GE(std::min({c.r, c.g, c.b}), 0.0f);
            if (r == Response::Linear && c.r > 0.999f) {
                EXPECT_NEAR(c.g / c.r, 0.6f / 0.9f, 0.01f) << "hue kept";
                ++atTop;
            }
        }
        if (r == Response::Linear) {
            EXPECT_GT(atTop, 0u);
        }
    }
}

TEST(Look, ThePictureStyleGivesTheSameBytesAtAnyThreadCount) {
    Settings s = pictureStyle();
    s.fibers.palette = 6;
    const Image img = photoLike(48, 40);
    setThreadCount(1);
    const Felt a = feltOf(img, s, 21);
    setThreadCount(2);
    const Felt b = feltOf(img, s, 21);
    setThreadCount(0);
    ASSERT_EQ(a.lit.vertexCount(), b.lit.vertexCount());
    EXPECT_EQ(0, std::memcmp(a.fibers.positions.data(), b.fibers.positions.data(), a.fibers.positions.size() * sizeof(glm::vec3)));
    EXPECT_EQ(a.fibers.color, b.fibers.color);
    const std::vector<glm::vec3> ca = litColors(a.fibers, a.lit), cb = litColors(b.fibers, b.lit);
    EXPECT_EQ(0, std::memcmp(ca.data(), cb.data(), ca.size() * sizeof(glm::vec3)));
}

TEST(Look, EveryStyleRunsOnAnImageAndAModelAndSaysSo) {
    // Each style (--style NAME) makes every output from an image and from a textured model, and the
    // report names the style and its settings; the styles differ from each other where they say.
    TempDir dir;
    writePng(dir.file("in.png"), photoLike(24, 24));
    writeModel(dir.file("torus.glb"), samples::torus(12, 24, 0.08f, 0.03f, photoLike(64, 32)));
    std::map<std::string, std::string> reports;
    for (const std::string& style : styleNames())
        for (const char* input : {"in.png", "torus.glb"}) {
            const std::string stem = std::string(input).substr(0, std::string(input).find('.'));
            const std::string out = dir.file(style + "-" + stem);
            std::string err;
            ASSERT_EQ(runTool("'" + dir.file(input) + "' -o '" + out + "' -q --style " + style + " --roots 3000", &err), 0) << style << " " << input << ": " << err;
            for (const char* ext : {".glb", ".vdb", ".png", ".json"})
                EXPECT_GT(std::filesystem::file_size(out + "/" + stem + ext), 100u) << style << " " << input << ext;
            const std::string report = readFile(out + "/" + stem + ".json");
            EXPECT_NE(report.find("\"style\": \"" + style + "\""), std::string::npos) << style;
            if (std::string(input) == "in.png") reports[style] = report;
        }
    auto has = [&](const std::string& style, const std::string& text) { return reports[style].find(text) != std::string::npos; };
    EXPECT_TRUE(has("hat", "\"segments\": 5")) << reports["hat"];
    EXPECT_TRUE(has("loose", "\"segments\": 28"));
    EXPECT_TRUE(has("silk", "\"sheen\": 0.5"));
    EXPECT_TRUE(has("mohair", "\"sheen-exponent\": 30"));
    EXPECT_TRUE(has("paper", "\"sheen\": 0"));
}

namespace {

// The mean linear colour of a preview over black (its alpha is the felt's coverage).
glm::dvec3 meanOverBlack(const Picture& p) {
    glm::dvec3 m(0.0);
    for (const glm::vec4& c : p.pixels) m += glm::dvec3(glm::vec3(c) * c.a);
    return m / double(p.pixels.size());
}

double lstarOf(glm::dvec3 c) {
    const double Y = 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
    return Y > 0.008856 ? 116.0 * std::cbrt(Y) - 16.0 : 903.3 * Y;
}

}  // namespace

TEST(Look, SilkAndMohairKeepThePicturesColourAndShineAcrossTheHalfVector) {
    // Issue 28, goal 4: a sheen is a narrow highlight along the strands (Kajiya and Kay's lobe about the
    // half vector H), not a colour added: silk and mohair within +3 L* and every channel within 10% of the
    // picture style on the same input, and their lightest strands those across H.
    const Image img = photoLike(64, 64);
    std::map<std::string, glm::dvec3> mean;
    for (const char* style : {"picture", "silk", "mohair"}) {
        Settings s;
        ASSERT_EQ(applyStyle(s, style), "");
        s.fibers.paletteResponse = paletteResponse(s.light);
        s.preview.background = glm::vec4(0.0f);
        const Felt w = feltOf(img, s, 5);
        mean[style] = meanOverBlack(renderPreview(w.fibers, w.lit, w.frame(), s.preview));
    }
    for (const char* style : {"silk", "mohair"}) {
        const glm::dvec3 r = mean[style] / mean["picture"];
        std::printf("[ %s ] against the picture style: dL* %+.2f, R %.3f G %.3f B %.3f\n", style, lstarOf(mean[style]) - lstarOf(mean["picture"]), r.r, r.g, r.b);
        EXPECT_LE(lstarOf(mean[style]) - lstarOf(mean["picture"]), 3.0) << style;
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(r[c], 1.0, 0.10) << style << " channel " << c;
    }
    // On a flat grey, silk's strands across H (within 20 degrees of the in-plane direction perpendicular
    // to H's, the front view) against those along it (beyond 45 degrees): the highlight is on the first.
    // The picture style's fibre shading favours them a little too (sin(t, light)); the sheen far more.
    auto acrossOverAlong = [](const char* style) {
        Settings s;
        EXPECT_EQ(applyStyle(s, style), "");
        s.fibers.paletteResponse = paletteResponse(s.light);
        const Felt w = feltOf(flatImage(40, 40, glm::vec3(0.25f)), s, 2);
        const glm::vec3 H = glm::normalize(glm::normalize(s.shadow.lightDir) + s.light.toViewer);
        const double want = std::atan2(double(H.x), double(-H.y));
        double lum[2] = {0, 0}, n[2] = {0, 0};
        const FiberSet& f = w.fibers;
        for (size_t fi = 0; fi < f.fiberCount(); ++fi)
            for (uint32_t v = f.fiberStart[fi]; v + 1 < f.fiberStart[fi + 1]; ++v) {
                const glm::vec3 d = f.positions[v + 1] - f.positions[v];
                double a = std::fmod(std::fabs(std::atan2(double(d.y), double(d.x)) - want), std::numbers::pi);
                a = std::min(a, std::numbers::pi - a) * 180.0 / std::numbers::pi;
                const int b = a <= 20.0 ? 0 : a >= 45.0 ? 1 : -1;
                if (b < 0) continue;
                const glm::vec3 c = w.lit.colorOf(f, v, fi);
                lum[b] += 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b, n[b] += 1;
            }
        return (lum[0] / n[0]) / (lum[1] / n[1]);
    };
    const double picture = acrossOverAlong("picture"), silk = acrossOverAlong("silk"), mohair = acrossOverAlong("mohair");
    std::printf("[ across H / along it ] picture %.3f, silk %.3f, mohair %.3f\n", picture, silk, mohair);
    EXPECT_GT(silk, 1.8 * picture);
    EXPECT_GT(mohair, 1.1 * picture);
}
