// Properties of the fiber model (paper Section 3, Eq. 2-4).
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <set>

using namespace felt;
using namespace felt::test;

namespace {

FiberSettings paper() { return FiberSettings{}; }

glm::vec2 strandChordXY(const FiberSet& f, size_t i) {
    glm::vec3 a = f.positions[f.fiberStart[i]], b = f.positions[f.fiberStart[i + 1] - 1];
    return glm::vec2(b - a);
}

// The input pixel fiber i grew from, for an image of the given width (ImagePlane: root y * width + x).
glm::ivec2 pixelOf(const FiberSet& f, size_t i, int width) { return {int(f.root[i] % width), int(f.root[i] / width)}; }

float arcLength(const FiberSet& f, size_t i) {
    float len = 0;
    for (uint32_t v = f.fiberStart[i] + 1; v < f.fiberStart[i + 1]; ++v) len += glm::length(f.positions[v] - f.positions[v - 1]);
    return len;
}

}  // namespace

TEST(Fibers, CountsFollowLayersPixelsAndSegments) {
    Image img = photoLike(23, 17);
    FiberSettings s = paper();
    s.segments = 7;
    const ImagePlane plane(img, {}, s);
    const StrandPlan plan = planStrands(plane, s, 3);
    FiberSet f = growFibers(plane, plan, s, 3);
    const size_t layers = size_t(s.undirectedLayers + s.directedLayers), pixels = 23u * 17u;
    EXPECT_EQ(plan.candidates, pixels * layers);
    EXPECT_EQ(f.fiberCount(), pixels * layers);
    EXPECT_EQ(f.vertexCount(), f.fiberCount() * 8);
    EXPECT_EQ(f.segmentCount(), f.fiberCount() * 7);
    ASSERT_EQ(f.layerCount(), layers);
    ASSERT_EQ(f.fiberStart.back(), f.vertexCount());
    for (size_t L = 0; L < layers; ++L) {
        EXPECT_EQ(f.layerKind[L], L >= size_t(s.undirectedLayers) ? StrandKind::Directed : StrandKind::Undirected);
        // An opaque image: every pixel grows one strand per layer, in pixel order.
        ASSERT_EQ(f.layerStart[L], L * pixels);
        for (uint32_t i = f.layerStart[L]; i < f.layerStart[L + 1]; ++i) ASSERT_EQ(f.root[i], i - L * pixels);
    }
    const Framing fr = plane.framing(f);
    EXPECT_EQ(fr.width, 23 * 4);
    EXPECT_EQ(fr.height, 17 * 4);
}

TEST(Fibers, StrandColourIsItsSourcePixel) {
    Image img = photoLike(16, 12);
    FiberSet f = grow(img, paper(), 1);
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        glm::ivec2 p = pixelOf(f, i, img.width);
        ASSERT_EQ(f.color[i], glm::vec3(img.at(p.x, p.y)));
    }
}

TEST(Fibers, WorldFrameIsCentredWithTopAtPlusY) {
    // A 200x100 image, 0.3 m along its longer side: x spans +-0.15 m, y +-0.075 m; row 0 is at +Y.
    Image img = flatImage(200, 100, glm::vec3(0.5f));
    FiberSettings s = paper();
    s.undirectedLayers = 1;
    s.directedLayers = 0;
    FiberSet f = grow(img, s, 1);
    const float pitch = 0.3f / 200;
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        glm::vec3 start = f.positions[f.fiberStart[i]];
        glm::ivec2 p = pixelOf(f, i, img.width);
        // the start lies within its pixel's footprint
        ASSERT_GE(start.x, (p.x - 100) * pitch - 1e-6f);
        ASSERT_LE(start.x, (p.x + 1 - 100) * pitch + 1e-6f);
        ASSERT_LE(start.y, (50 - p.y) * pitch + 1e-6f);
        ASSERT_GE(start.y, (50 - p.y - 1) * pitch - 1e-6f);
    }
    EXPECT_NEAR(f.pitch, pitch / 4, 1e-9);
}

TEST(Fibers, DirectedStrandsFollowEdgesUndirectedShowNoPreferredDirection) {
    // The paper's Fig. 8 test image: a checkerboard. Strands starting within one pixel of an edge (and
    // away from the corners, where the edge has no single tangent) should run along the edge.
    const int n = 64, cell = 16;
    Image img = checkerboard(n, n, cell, glm::vec3(0.02f), glm::vec3(0.8f));
    FiberSet f = grow(img, paper(), 7);
    double dirSum = 0, undSum = 0, cos2 = 0, sin2 = 0;
    size_t dirN = 0, undN = 0, allN = 0;
    size_t L = 0;
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        while (i >= f.layerStart[L + 1]) ++L;
        glm::ivec2 p = pixelOf(f, i, n);
        int dx = std::min(p.x % cell, cell - 1 - p.x % cell);  // pixels to the nearest vertical edge
        int dy = std::min(p.y % cell, cell - 1 - p.y % cell);
        bool nearV = dx == 0 && p.x > 0 && p.x < n - 1, nearH = dy == 0 && p.y > 0 && p.y < n - 1;
        glm::vec2 c = strandChordXY(f, i);
        float len = glm::length(c);
        if (len <= 0) continue;
        c /= len;
        bool directed = f.layerKind[L] == StrandKind::Directed;
        if (!directed) {
            float th = std::atan2(c.y, c.x);
            cos2 += std::cos(2 * th);
            sin2 += std::sin(2 * th);
            ++allN;
        }
        if (nearV == nearH) continue;            // not near an edge, or near a corner
        if (dx < 2 && dy < 2) continue;
        float along = nearV ? std::fabs(c.y) : std::fabs(c.x);  // |cos| to the edge tangent
        (directed ? dirSum : undSum) += along;
        ++(directed ? dirN : undN);
    }
    ASSERT_GT(dirN, 500u);
    ASSERT_GT(undN, 500u);
    EXPECT_GE(dirSum / dirN, 0.9) << "directed strands near edges should run along them";
    EXPECT_LT(undSum / undN, 0.75) << "undirected strands should not follow edges";
    // No preferred direction: the orientation tensor of undirected strands is isotropic.
    EXPECT_LT(std::fabs(cos2 / allN), 0.03);
    EXPECT_LT(std::fabs(sin2 / allN), 0.03);
}

TEST(Fibers, FlatImageDirectedLayersAreUndirected) {
    // Eq. 4 with |G| = 0 reduces to Eq. 3: no edge, no preferred direction.
    Image img = flatImage(48, 48, glm::vec3(0.4f));
    FiberSet f = grow(img, paper(), 2);
    double cos2 = 0, sin2 = 0;
    size_t k = 0;
    ASSERT_GT(paper().directedLayers, 0);
    ASSERT_EQ(f.layerKind[paper().undirectedLayers], StrandKind::Directed);
    for (size_t i = f.layerStart[paper().undirectedLayers]; i < f.fiberCount(); ++i) {
        glm::vec2 c = strandChordXY(f, i);
        float th = std::atan2(c.y, c.x);
        cos2 += std::cos(2 * th);
        sin2 += std::sin(2 * th);
        ++k;
    }
    EXPECT_LT(std::fabs(cos2 / k), 0.05);
    EXPECT_LT(std::fabs(sin2 / k), 0.05);
}

TEST(Fibers, ZeroSigmaGivesStraightStrandsLargerSigmaLongerAndWigglier) {
    Image img = photoLike(32, 32);
    auto stats = [&](float sigma, double& meanLen, double& straightness) {
        FiberSettings s = paper();
        s.sigma = sigma;
        FiberSet f = grow(img, s, 5);
        meanLen = straightness = 0;
        for (size_t i = 0; i < f.fiberCount(); ++i) {
            float arc = arcLength(f, i);
            glm::vec3 chord = f.positions[f.fiberStart[i + 1] - 1] - f.positions[f.fiberStart[i]];
            meanLen += arc;
            straightness += glm::length(chord) / arc;
        }
        meanLen /= f.fiberCount();
        straightness /= f.fiberCount();
        return f;
    };
    double len0, st0, len1, st1, len2, st2;
    FiberSet f0 = stats(0.0f, len0, st0);
    stats(0.2f, len1, st1);
    stats(1.0f, len2, st2);
    // sigma = 0: every segment is the unit strand direction times the segment length.
    const float seg = f0.pitch;
    for (size_t i = 0; i < f0.fiberCount(); i += 7) {
        glm::vec3 d0 = f0.positions[f0.fiberStart[i] + 1] - f0.positions[f0.fiberStart[i]];
        for (uint32_t v = f0.fiberStart[i] + 1; v < f0.fiberStart[i + 1]; ++v) {
            glm::vec3 d = f0.positions[v] - f0.positions[v - 1];
            ASSERT_NEAR(glm::length(d), seg, seg * 1e-3f);
            ASSERT_LT(glm::length(glm::cross(d, d0)), seg * seg * 1e-3f);
        }
    }
    EXPECT_NEAR(st0, 1.0, 1e-4);
    EXPECT_GT(len1, len0 * 1.01);   // Eq. 2: variance also lengthens segments
    EXPECT_GT(len2, len1 * 1.2);
    EXPECT_LT(st1, st0);
    EXPECT_LT(st2, st1 - 0.1);
}

TEST(Fibers, EachLayerLiesAboveThePrevious) {
    Image img = photoLike(32, 32);
    FiberSet f = grow(img, paper(), 9);
    double prev = -1e9;
    for (size_t L = 0; L < f.layerCount(); ++L) {
        double z = 0, n = 0, startZ = 0;
        for (uint32_t i = f.layerStart[L]; i < f.layerStart[L + 1]; ++i) {
            startZ += f.positions[f.fiberStart[i]].z;
            for (uint32_t v = f.fiberStart[i]; v < f.fiberStart[i + 1]; ++v, ++n) z += f.positions[v].z;
        }
        z /= n;
        startZ /= (f.layerStart[L + 1] - f.layerStart[L]);
        EXPECT_NEAR(startZ, L * f.pitch, 1e-7) << "layer " << L << " starts one spacing above the last";
        EXPECT_GT(z, prev + 0.5 * f.pitch) << "layer " << L;
        prev = z;
    }
}

namespace {
// Marks every output pixel cell a point lands in. Output cell (cx, cy) of a WxH input at scale s spans
// world x in [(cx/s - W/2) pitch, ...).
struct Coverage {
    int w, h;
    std::vector<uint8_t> hit;
    const FiberSet& f;
    float x0, y0;
    Coverage(const FiberSet& fs, const Image& img, int scale)
        : w(img.width * scale), h(img.height * scale), hit(size_t(w) * h), f(fs) {
        x0 = -0.5f * w * fs.pitch;
        y0 = 0.5f * h * fs.pitch;
    }
    void mark(glm::vec3 p) {
        int cx = int(std::floor((p.x - x0) / f.pitch)), cy = int(std::floor((y0 - p.y) / f.pitch));
        if (cx >= 0 && cy >= 0 && cx < w && cy < h) hit[size_t(cy) * w + cx] = 1;
    }
    size_t empty() const { return size_t(std::count(hit.begin(), hit.end(), 0)); }
};
}  // namespace

TEST(Fibers, StartsAndStrandsFillTheUpscaledPlane) {
    Image img = photoLike(40, 30);
    // With at least scale^2 layers the stratified start offsets alone cover every output cell.
    FiberSettings s = paper();
    s.undirectedLayers = 13;
    s.directedLayers = 3;
    FiberSet f16 = grow(img, s, 4);
    Coverage starts(f16, img, s.scale);
    for (size_t i = 0; i < f16.fiberCount(); ++i) starts.mark(f16.positions[f16.fiberStart[i]]);
    EXPECT_EQ(starts.empty(), 0u);

    // The paper's 12 layers: 12 starts per 16 cells cannot cover every cell; the strands nearly do. Each
    // strand crosses ~10 output cells, so a cell is crossed ~12 * 10 / 16 = 7.5 times on average; if
    // crossings were independent, e^-7.5 = 0.06% of cells would stay empty. Stratified starts do better
    // than independent ones, so fewer than 0.1% empty cells is the bound.
    FiberSet f = grow(img, paper(), 4);
    Coverage starts12(f, img, paper().scale), strands(f, img, paper().scale);
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        starts12.mark(f.positions[f.fiberStart[i]]);
        for (uint32_t v = f.fiberStart[i] + 1; v < f.fiberStart[i + 1]; ++v)
            for (int k = 0; k <= 8; ++k) strands.mark(glm::mix(f.positions[v - 1], f.positions[v], k / 8.0f));
    }
    EXPECT_EQ(starts12.empty(), size_t(40 * 30 * 4));  // exactly 12 of each pixel's 16 cells hold a start
    EXPECT_LT(double(strands.empty()) / strands.hit.size(), 0.001);
}

TEST(Fibers, SameSeedSameFibersAtAnyThreadCountDifferentSeedDiffers) {
    Image img = photoLike(64, 48);
    setThreadCount(1);
    FiberSet a = grow(img, paper(), 42);
    setThreadCount(2);
    FiberSet b = grow(img, paper(), 42);
    setThreadCount(0);
    FiberSet c = grow(img, paper(), 43);
    ASSERT_EQ(a.positions.size(), b.positions.size());
    EXPECT_EQ(std::memcmp(a.positions.data(), b.positions.data(), a.positions.size() * sizeof(glm::vec3)), 0);
    EXPECT_EQ(a.color, b.color);
    EXPECT_NE(std::memcmp(a.positions.data(), c.positions.data(), a.positions.size() * sizeof(glm::vec3)), 0);
}

TEST(Rng, PermutationIsABijection) {
    for (uint32_t n : {1u, 2u, 16u, 17u, 100u}) {
        std::set<uint32_t> seen;
        for (uint32_t i = 0; i < n; ++i) seen.insert(permutationElement(i, n, 12345));
        EXPECT_EQ(seen.size(), n);
        EXPECT_LT(*seen.rbegin(), n);
    }
}

TEST(Rng, NormalMatchesTheStandardNormalDistribution) {
    // Moments and tail masses of N(0, 1): mean 0, variance 1, kurtosis 3, P(|z| > 1) = 0.3173,
    // P(|z| > 2) = 0.0455, P(|z| > 3) = 0.0027 (the ziggurat's tail and wedge paths are exercised too).
    Rng r(1, 2, 3);
    double m = 0, v = 0, k4 = 0, over1 = 0, over2 = 0, over3 = 0;
    const int n = 2000000;
    for (int i = 0; i < n / 2; ++i) {
        glm::vec2 z = r.normal2();
        for (float x : {z.x, z.y}) {
            m += x;
            v += double(x) * x;
            k4 += double(x) * x * x * x;
            over1 += std::fabs(x) > 1;
            over2 += std::fabs(x) > 2;
            over3 += std::fabs(x) > 3;
        }
    }
    m /= n;
    v = v / n - m * m;
    EXPECT_NEAR(m, 0.0, 0.003);
    EXPECT_NEAR(v, 1.0, 0.005);
    EXPECT_NEAR(k4 / n, 3.0, 0.03);
    EXPECT_NEAR(over1 / n, 0.3173, 0.002);
    EXPECT_NEAR(over2 / n, 0.0455, 0.0008);
    EXPECT_NEAR(over3 / n, 0.0027, 0.0002);
}
