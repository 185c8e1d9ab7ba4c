// Properties of the shells' own UV atlas (buildAtlas, src/atlas.cpp): every triangle has a place of
// positive area in [0, 1]^2, no two charts come within their gutter of each other, no two triangles of a
// chart overlap, and a vertex shared across charts is split (each chart its own copy of it).
#include "test_util.h"

#include <gtest/gtest.h>

#include <glm/gtc/constants.hpp>

using namespace felt;
using namespace felt::test;

namespace {

float cross2(glm::vec2 a, glm::vec2 b) { return a.x * b.y - a.y * b.x; }

// Distance from p to the triangle abc (0 inside).
float distanceToTriangle(glm::vec2 p, glm::vec2 a, glm::vec2 b, glm::vec2 c) {
    const float s = cross2(b - a, c - a) >= 0.0f ? 1.0f : -1.0f;
    if (s * cross2(b - a, p - a) >= 0.0f && s * cross2(c - b, p - b) >= 0.0f && s * cross2(a - c, p - c) >= 0.0f) return 0.0f;
    auto seg = [&](glm::vec2 u, glm::vec2 v) {
        const glm::vec2 d = v - u;
        const float t = glm::clamp(glm::dot(p - u, d) / std::max(glm::dot(d, d), 1e-30f), 0.0f, 1.0f);
        return glm::length(p - (u + d * t));
    };
    return std::min({seg(a, b), seg(b, c), seg(c, a)});
}

// Rasterises the atlas at its texture's size. Returns "" or what is wrong: a texel within `reach` texels
// of two charts' triangles (their gutters overlap), a texel centre strictly inside two triangles of one
// chart, a triangle of no area, a UV outside [0, 1], a triangle whose corners are not its model's.
std::string checkAtlas(const Model& m, const UvAtlas& A, float reach) {
    if (A.triangles.size() != m.triangles.size() || A.chart.size() != m.triangles.size()) return "not one entry per triangle";
    if (A.uv.size() != A.vertex.size()) return "UVs and vertices differ in count";
    const int T = A.size;
    std::vector<int32_t> owner(size_t(T) * T, -1);    // the chart within reach of the texel
    std::vector<int32_t> inside(size_t(T) * T, -1);   // the triangle whose interior holds the texel's centre
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        const glm::uvec3 Q = A.triangles[t];
        for (int k = 0; k < 3; ++k) {
            if (Q[k] >= A.vertex.size()) return "a corner past the atlas's vertices";
            if (A.vertex[Q[k]] != m.triangles[t][k]) return "triangle " + std::to_string(t) + "'s corner is not its model vertex";
            const glm::vec2 uv = A.uv[Q[k]];
            if (!(uv.x >= 0.0f && uv.x <= 1.0f && uv.y >= 0.0f && uv.y <= 1.0f)) return "a UV outside [0, 1]";
        }
        const glm::vec2 a = A.uv[Q.x] * float(T), b = A.uv[Q.y] * float(T), c = A.uv[Q.z] * float(T);
        const float area = 0.5f * std::fabs(cross2(b - a, c - a));
        if (!(area > 0.0f)) return "triangle " + std::to_string(t) + " maps to no area";
        const int32_t chart = int32_t(A.chart[t]);
        const glm::vec2 lo = glm::min(a, glm::min(b, c)) - reach, hi = glm::max(a, glm::max(b, c)) + reach;
        for (int y = std::max(0, int(std::floor(lo.y))); y <= std::min(T - 1, int(std::ceil(hi.y))); ++y)
            for (int x = std::max(0, int(std::floor(lo.x))); x <= std::min(T - 1, int(std::ceil(hi.x))); ++x) {
                const glm::vec2 p(float(x) + 0.5f, float(y) + 0.5f);
                const size_t i = size_t(y) * T + x;
                if (distanceToTriangle(p, a, b, c) <= reach) {
                    if (owner[i] >= 0 && owner[i] != chart)
                        return "texel " + std::to_string(x) + "," + std::to_string(y) + " lies within " + std::to_string(reach) +
                               " texels of charts " + std::to_string(owner[i]) + " and " + std::to_string(chart);
                    owner[i] = chart;
                }
                // Strictly inside (by a hundredth of a texel): triangles that share an edge never both are.
                const float s = cross2(b - a, c - a) > 0.0f ? 1.0f : -1.0f;
                const float e0 = s * cross2(b - a, p - a) / glm::length(b - a), e1 = s * cross2(c - b, p - b) / glm::length(c - b),
                            e2 = s * cross2(a - c, p - c) / glm::length(a - c);
                if (e0 > 0.01f && e1 > 0.01f && e2 > 0.01f) {
                    if (inside[i] >= 0) return "triangles " + std::to_string(inside[i]) + " and " + std::to_string(t) + " of chart " +
                                               std::to_string(chart) + " overlap at texel " + std::to_string(x) + "," + std::to_string(y);
                    inside[i] = int32_t(t);
                }
            }
    }
    return "";
}

// A bumpy, folded sheet: a height field z = f(x, y) with ridges steep enough to need many charts, and a
// fold (the sheet turned back over itself) that a single projection would overlap.
Model foldedSheet(int n) {
    Model m;
    auto at = [&](int i, int j) { return uint32_t(j * (n + 1) + i); };
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) {
            const float u = float(i) / float(n), v = float(j) / float(n);
            // Along u: out, then back over itself in a helix-like turn (the fold); z: ridges.
            const float a = u * 1.6f * glm::pi<float>();
            const glm::vec3 p(0.1f * std::sin(a) + 0.02f * u, 0.2f * v, 0.1f * (1.0f - std::cos(a)) + 0.01f * std::sin(12.0f * v));
            m.positions.push_back(p);
            m.normals.push_back(glm::vec3(0, 0, 1));
            m.uvs.push_back({0.5f, 0.5f});  // every vertex on one UV point: no UV mapping to keep
        }
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    m.triangleMaterial.assign(m.triangles.size(), 0);
    m.materials.resize(1);
    return m;
}

}  // namespace

TEST(Atlas, ChartsOfTheSampleModelsNeitherOverlapNorComeWithinTheirGutterAndEveryTriangleHasArea) {
    for (const char* name : {"mirrored", "cube", "sphere", "torus"}) {
        const Model m = samples::modelByName(name, 48);
        const UvAtlas A = buildAtlas(m, 512, 4);
        ASSERT_FALSE(A.empty()) << name;
        EXPECT_EQ(A.gutter, 4) << name;
        EXPECT_GT(A.texelsPerMetre, 0.0f) << name;
        // The gutter is on each side: charts are 2 x 4 texels apart, so texels within 3.5 of two never are.
        EXPECT_EQ(checkAtlas(m, A, 3.5f), "") << name << ": " << A.charts << " charts";
        // And the check can fail: with more reach than the charts' spacing, neighbours meet.
        EXPECT_NE(checkAtlas(m, A, 6.0f), "") << name << ": charts farther apart than their gutters";
        // The packing fills a fair share of the square (the duck's: about 0.55).
        double area = 0.0;
        for (const glm::uvec3& t : A.triangles) area += 0.5 * std::fabs(double(cross2(A.uv[t.y] - A.uv[t.x], A.uv[t.z] - A.uv[t.x])));
        EXPECT_GT(area, 0.3) << name;
    }
}

TEST(Atlas, ACubeSplitsItsCornersPerChartAndAFoldedSheetNeverOverlapsItself) {
    // The cube: six faces 90 degrees apart, so six charts; each corner vertex of a face is its own.
    const Model cube = samples::modelByName("cube", 8);
    const UvAtlas A = buildAtlas(cube, 256, 4);
    EXPECT_EQ(A.charts, 6u);
    EXPECT_EQ(A.vertex.size(), cube.positions.size());  // the cube's faces already have their own vertices
    // A smooth sphere: its vertices shared by triangles of different charts are split, one copy a chart.
    const Model sphere = samples::modelByName("sphere", 32);
    const UvAtlas S = buildAtlas(sphere, 256, 4);
    EXPECT_GT(S.charts, 4u);
    EXPECT_GT(S.vertex.size(), sphere.positions.size());
    std::vector<std::vector<uint32_t>> chartsOf(S.vertex.size());
    for (size_t t = 0; t < S.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) chartsOf[S.triangles[t][k]].push_back(S.chart[t]);
    for (const auto& c : chartsOf)
        for (uint32_t x : c) EXPECT_EQ(x, c[0]);  // an atlas vertex belongs to one chart
    // A sheet folded back over itself, its UVs all one point: charts that do not overlap, whatever the
    // normals allow.
    const Model sheet = foldedSheet(40);
    const UvAtlas F = buildAtlas(sheet, 512, 3);
    EXPECT_EQ(checkAtlas(sheet, F, 2.5f), "") << F.charts << " charts";
    // The same atlas for the same model (it is part of the .glb's bytes).
    const UvAtlas F2 = buildAtlas(sheet, 512, 3);
    EXPECT_EQ(F.uv, F2.uv);
    EXPECT_EQ(F.triangles, F2.triangles);
}

TEST(Atlas, TooManyChartsForTheTextureIsAnInputErrorNamingTheWayOut) {
    // Every triangle its own chart (a cloud of disjoint triangles): 4096 charts do not fit 16 x 16 texels.
    Model m;
    for (int i = 0; i < 4096; ++i) {
        const glm::vec3 o(float(i % 64), float(i / 64), 0.0f);
        const uint32_t b = uint32_t(m.positions.size());
        m.positions.insert(m.positions.end(), {o, o + glm::vec3(0.5f, 0, 0), o + glm::vec3(0, 0.5f, 0)});
        m.triangles.push_back({b, b + 1, b + 2});
    }
    m.normals.assign(m.positions.size(), glm::vec3(0, 0, 1));
    try {
        buildAtlas(m, 16, 4);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Input);
        EXPECT_NE(std::string(e.what()).find("--shell-size"), std::string::npos) << e.what();
    }
    // At 1024 texels they fit, with a narrower gutter if need be.
    const UvAtlas A = buildAtlas(m, 1024, 4);
    EXPECT_EQ(A.charts, 4096u);
    EXPECT_EQ(checkAtlas(m, A, std::max(0.0f, float(A.gutter) - 0.5f)), "");
}
