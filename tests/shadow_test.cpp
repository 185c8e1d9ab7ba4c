// Properties of the self-shadowing grid (paper Section 3, Eq. 1 corrected; Bertails et al. 2005).
#include "test_util.h"
#include "shadow_lookup.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace felt;
using namespace felt::test;

namespace {

// A FiberSet from polylines, one layer, bounds set as growFibers sets them.
struct Builder {
    FiberSet f;
    explicit Builder(float pitch) {
        f.pitch = pitch;
        f.fiberStart.push_back(0);
    }
    void line(glm::vec3 a, glm::vec3 b, int segments) {
        for (int s = 0; s <= segments; ++s) f.positions.push_back(a + (b - a) * (float(s) / float(segments)));
        f.fiberStart.push_back(uint32_t(f.positions.size()));
        f.color.push_back(glm::vec3(0.5f));
        f.root.push_back(0);
    }
    FiberSet done() {
        f.layerStart = {0, uint32_t(f.color.size())};
        f.layerKind = {StrandKind::Undirected};
        f.normal = {glm::vec3(0, 0, 1)};
        f.boundsMin = glm::vec3(INFINITY);
        f.boundsMax = glm::vec3(-INFINITY);
        for (const glm::vec3& p : f.positions) {
            f.boundsMin = glm::min(f.boundsMin, p);
            f.boundsMax = glm::max(f.boundsMax, p);
        }
        return std::move(f);
    }
};

// A uniform slab z in [0, 0.4] m, x and y in [-1, 1] m: straight fibers along x on a square lattice of
// spacing h in (y, z), each standing for an h x h cross-section, so the density (fiber length per volume)
// is rho = 1 / h^2 and the slab's top face is at z = 0.4.
constexpr float kH = 0.005f, kTop = 0.4f, kPitch = 0.01f;
FiberSet uniformSlab() {
    Builder b(kPitch);
    for (int iz = 0; iz < int(std::lround(kTop / kH)); ++iz)
        for (int iy = 0; iy < int(std::lround(2.0f / kH)); ++iy) {
            const float y = -1.0f + (float(iy) + 0.5f) * kH, z = (float(iz) + 0.5f) * kH;
            b.line({-1.0f, y, z}, {1.0f, y, z}, 40);
        }
    return b.done();
}

void expectSlabBeerLambert(glm::vec3 lightDir) {
    const FiberSet slab = uniformSlab();
    ShadowSettings s;
    s.lightDir = lightDir;
    s.voxelSize = 2.0f;           // 2 cm cells
    s.extinction = 0.0125f;     // f = 1.25e-4 m: f rho ds = 0.1 per cell, lookup error (0.1)^2 / 8
    const ShadowGrid g = buildShadowGrid(slab, s);
    ASSERT_GT(g.dims.x * g.dims.y * g.dims.z, 0);
    const float rho = 1.0f / (kH * kH);
    const float f = s.extinction * kPitch;
    const float cosine = std::fabs(glm::normalize(lightDir).z);  // path length = vertical depth / cosine
    for (float depth : {0.05f, 0.1f, 0.2f, 0.3f}) {
        const glm::vec3 p(0.0f, 0.0f, kTop - depth);
        const float expected = std::exp(-f * rho * depth / cosine);  // T = exp(-f d rho), d along the light
        const float got = sampleTransmittance(g, p);
        EXPECT_NEAR(got / expected, 1.0f, 0.01f) << "vertical depth " << depth << " m: T " << got << ", exp(-f d rho) " << expected;
    }
    // Above the slab the light is unobstructed.
    EXPECT_NEAR(sampleTransmittance(g, {0.0f, 0.0f, kTop + 0.05f}), 1.0f, 1e-6f);
}

}  // namespace

TEST(ShadowGrid, FrameIsLightAlignedOrthonormalRightHanded) {
    ShadowSettings s;
    const ShadowGrid g = buildShadowGrid(uniformSlab(), s);
    const glm::vec3 w = -glm::normalize(s.lightDir);
    EXPECT_NEAR(glm::length(g.axisW - w), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::dot(g.axisU, g.axisV), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::dot(g.axisU, g.axisW), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::length(glm::cross(g.axisU, g.axisV) - g.axisW), 0.0f, 1e-6f);
    // worldFromIndex maps lattice cell centres as the header says.
    const glm::mat4 M = g.worldFromIndex();
    const glm::vec3 c = glm::vec3(M * glm::vec4(3.5f, 4.5f, 5.5f, 1.0f));
    const glm::vec3 expect = g.origin + g.voxel * (3.5f * g.axisU + 4.5f * g.axisV + 5.5f * g.axisW);
    EXPECT_NEAR(glm::length(c - expect), 0.0f, 1e-5f);
}

TEST(ShadowGrid, UniformSlabGivesBeerLambertAxisAligned) { expectSlabBeerLambert({0.0f, 0.0f, 1.0f}); }
TEST(ShadowGrid, UniformSlabGivesBeerLambertOblique) { expectSlabBeerLambert({-0.5f, 0.6f, 0.6f}); }

TEST(ShadowGrid, DepositDoesNotDependOnVertexCount) {
    // The same straight fiber as 1, 13 and 150 segments: the same total length deposited and the same
    // density field (long segments are integrated exactly against the trilinear kernel).
    auto grid = [](int segments) {
        Builder b(0.01f);
        b.line({-0.3f, -0.1f, 0.0f}, {0.35f, 0.2f, 0.07f}, segments);
        b.line({-0.3f, 0.3f, 0.0f}, {-0.3f, 0.3f, 0.0f + 1e-4f}, 1);  // a second fiber: same bounds both times
        return buildShadowGrid(b.done(), ShadowSettings{});
    };
    const ShadowGrid a = grid(1), b = grid(13), c = grid(150);  // 2.4 cells and 0.16 cell segments
    ASSERT_EQ(a.dims, b.dims);
    ASSERT_EQ(a.dims, c.dims);
    const double cellVolume = double(a.voxel) * a.voxel * a.voxel;
    double ma = 0, mb = 0, mc = 0, diff = 0, diffShort = 0;
    for (size_t i = 0; i < a.density.size(); ++i) {
        ma += a.density[i] * cellVolume;
        mb += b.density[i] * cellVolume;
        mc += c.density[i] * cellVolume;
        diff += std::fabs(double(a.density[i]) - double(b.density[i])) * cellVolume;
        diffShort += std::fabs(double(a.density[i]) - double(c.density[i])) * cellVolume;
    }
    const double length = glm::length(glm::vec3(0.65f, 0.3f, 0.07f)) + 1e-4;
    EXPECT_NEAR(ma / length, 1.0, 1e-4);
    EXPECT_NEAR(mb / length, 1.0, 1e-4);
    EXPECT_NEAR(mc / length, 1.0, 1e-4);
    // Short segments go in runs of < 0.75 cell, one sample per run at its centroid: close, not exact.
    EXPECT_LT(diffShort / length, 0.05) << "L1 difference, 150 short segments vs the exact deposit";
    EXPECT_LT(diff / length, 1e-4) << "L1 difference of the two density fields, relative to the length";
}

TEST(ShadowGrid, DensePatchShadowsWhatIsBehindItNotBeside) {
    // A sparse floor of fibers at z = -0.3 and a dense patch at z = 0 above it: the patch's shadow falls on
    // the floor along the light, not beside it.
    Builder b(0.005f);
    for (int iy = 0; iy < 50; ++iy) {  // floor: 1 m x 1 m, fibers 2 cm apart
        const float y = -0.5f + (float(iy) + 0.5f) * 0.02f;
        b.line({-0.5f, y, -0.3f}, {0.5f, y, -0.3f}, 20);
    }
    for (int iz = 0; iz < 10; ++iz)  // patch: 0.1 x 0.1 x 0.05 m, fibers 5 mm apart
        for (int iy = 0; iy < 20; ++iy) {
            const float y = -0.05f + (float(iy) + 0.5f) * 0.005f, z = (float(iz) + 0.5f) * 0.005f;
            b.line({-0.05f, y, z}, {0.05f, y, z}, 4);
        }
    ShadowSettings s;
    s.voxelSize = 2.0f;       // 1 cm cells
    s.extinction = 0.1f;    // f = 5e-4 m; patch rho = 4e4 / m^2: optical depth ~ 1.6 across the patch
    const ShadowGrid g = buildShadowGrid(b.done(), s);
    const glm::vec3 L = glm::normalize(s.lightDir);
    const glm::vec3 centre(0.0f, 0.0f, 0.025f);
    const glm::vec3 behind = centre - L * (0.325f / L.z);             // on the floor, along the light
    const glm::vec3 side = behind + glm::vec3(0.3f, 0.3f, 0.0f);      // on the floor, well beside the shadow
    const glm::vec3 front = centre + L * 0.1f;                        // between the patch and the light
    const float tb = sampleTransmittance(g, behind), ts = sampleTransmittance(g, side), tf = sampleTransmittance(g, front);
    EXPECT_LT(tb, 0.5f) << "the floor behind the patch";
    EXPECT_GT(ts, 0.95f) << "the floor beside the patch's shadow";
    EXPECT_GT(tf, 0.999f) << "the light's side of the patch";
    EXPECT_LT(tb, 0.5f * ts);
}

TEST(ShadowGrid, SameGridAtAnyThreadCount) {
    const FiberSet f = grow(photoLike(48, 40), FiberSettings{}, 7);
    setThreadCount(1);
    const ShadowGrid a = buildShadowGrid(f, ShadowSettings{});
    setThreadCount(2);
    const ShadowGrid b = buildShadowGrid(f, ShadowSettings{});
    setThreadCount(0);
    ASSERT_EQ(a.dims, b.dims);
    ASSERT_EQ(a.density.size(), b.density.size());
    ASSERT_GT(a.density.size(), 0u);
    EXPECT_EQ(0, std::memcmp(a.density.data(), b.density.data(), a.density.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(a.transmittance.data(), b.transmittance.data(), a.transmittance.size() * sizeof(float)));
    ASSERT_EQ(a.columns.size(), b.columns.size());
    for (size_t c = 0; c < a.columns.size(); ++c) {
        ASSERT_EQ(a.columns[c].base, b.columns[c].base);
        ASSERT_EQ(a.columns[c].lo, b.columns[c].lo);
        ASSERT_EQ(a.columns[c].hi, b.columns[c].hi);
    }
}

TEST(ShadowGrid, WindowsHoldAllDensityAndEndsAreEmpty) {
    // The windows must hold every deposit, with an empty first and last cell, so that clamping a lookup
    // along the column is exact; and the lateral border cells are empty (T = 1 outside). A flat piece's
    // windows are one per row: every column of a row alike, stored one after the other.
    const FiberSet f = grow(photoLike(40, 40), FiberSettings{}, 3);
    const ShadowGrid g = buildShadowGrid(f, ShadowSettings{});
    const double cellVolume = double(g.voxel) * g.voxel * g.voxel;
    double mass = 0, length = 0;
    for (float d : g.density) mass += d * cellVolume;
    for (size_t i = 0; i < f.fiberCount(); ++i)
        for (uint32_t v = f.fiberStart[i] + 1; v < f.fiberStart[i + 1]; ++v) length += glm::length(f.positions[v] - f.positions[v - 1]);
    EXPECT_NEAR(mass / length, 1.0, 1e-3);
    size_t expectBase = 0;
    for (int j = 0; j < g.dims.y; ++j)
        for (int i = 0; i < g.dims.x; ++i) {
            const ShadowGrid::Column& c = g.columns[g.column(i, j)];
            ASSERT_EQ(c.hi - c.lo + 1, g.dims.z);
            ASSERT_EQ(c.lo, g.columns[g.column(0, j)].lo);
            ASSERT_EQ(size_t(c.base + c.lo), expectBase);
            expectBase += size_t(g.dims.z);
            ASSERT_EQ(g.density[g.index(i, j, c.lo)], 0.0f);
            ASSERT_EQ(g.density[g.index(i, j, c.hi)], 0.0f);
            if (i == 0 || i == g.dims.x - 1) {
                for (int K = c.lo; K <= c.hi; ++K) ASSERT_EQ(g.density[g.index(i, j, K)], 0.0f);
            }
        }
    EXPECT_EQ(expectBase, g.density.size());
    for (float t : g.transmittance) {
        ASSERT_GT(t, 0.0f);
        ASSERT_LE(t, 1.0f);
    }
}

TEST(ShadowGrid, RefusesAnAbsurdGridBeforeAllocatingIt) {
    // The run refuses it up front from its memory estimate (run_test.cpp); a direct caller is still
    // refused before any cell is allocated, with the option to change.
    const FiberSet f = grow(photoLike(16, 16), FiberSettings{}, 1);
    ShadowSettings s;
    s.voxelSize = 0.002f;
    try {
        buildShadowGrid(f, s);
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Input);
        EXPECT_NE(std::string(e.what()).find("--voxel"), std::string::npos) << e.what();
    }
}

TEST(ShadowGrid, FrameFollowsTheFeltNotTheWorld) {
    // The same felt turned so that it faces +X instead of +Z, lit the same way relative to it: the grid
    // picks the felt's normal as its reference axis, so it has the same number of cells (give or take
    // rounding at the box's edges), not the hundreds of cells along the light a +Z reference would give.
    FiberSet a = grow(photoLike(40, 40), FiberSettings{}, 3);
    FiberSet b = a;
    for (glm::vec3& p : b.positions) p = glm::vec3(p.z, p.y, -p.x);  // +Z -> +X, a rotation about +Y
    positionBounds(b, b.boundsMin, b.boundsMax);
    ShadowSettings sa, sb;
    sb.lightDir = glm::vec3(sa.lightDir.z, sa.lightDir.y, -sa.lightDir.x);
    const ShadowGrid ga = buildShadowGrid(a, sa), gb = buildShadowGrid(b, sb);
    EXPECT_NEAR(double(gb.cellCount()) / double(ga.cellCount()), 1.0, 0.05);
    EXPECT_NEAR(std::fabs(glm::dot(gb.axisV, glm::vec3(1, 0, 0))), std::fabs(glm::dot(ga.axisV, glm::vec3(0, 0, 1))), 1e-5);
    // And transmittance at corresponding vertices agrees.
    double diff = 0;
    for (size_t v = 0; v < a.vertexCount(); v += 101)
        diff = std::max(diff, double(std::fabs(sampleTransmittance(ga, a.positions[v]) - sampleTransmittance(gb, b.positions[v]))));
    EXPECT_LT(diff, 0.02);
}

TEST(ShadowGrid, NoShadowMeansFullLight) {
    const FiberSet f = grow(photoLike(24, 24), FiberSettings{}, 1);
    ShadowSettings s;
    s.enabled = false;
    const ShadowGrid g = buildShadowGrid(f, s);
    for (float t : g.transmittance) ASSERT_EQ(t, 1.0f);
    double mass = 0;
    for (float d : g.density) mass += d;
    EXPECT_GT(mass, 0.0) << "the density is still there for the VDB";
}

TEST(ShadowGrid, VectorLookupIsTheScalarTrilinearBitForBit) {
    // The per-vertex lookup (4-wide lanes, no clamps) and the plain scalar trilinear with clamps must give
    // the same float, bit for bit, wherever the fast path applies (all fiber vertices of the grid's own
    // fibers), and agree anywhere else too (points off the felt and far away take the clamped path).
    const FiberSet f = grow(photoLike(48, 40), FiberSettings{}, 11);
    const ShadowGrid g = buildShadowGrid(f, ShadowSettings{});
    const detail::LatticeMap m(g);
    size_t shadowed = 0;
    for (size_t v = 0; v < f.vertexCount(); v += 7) {
        const glm::vec3 p = f.positions[v];
        const float fast = sampleTransmittance(g, p), scalar = detail::lookupTransmittanceClamped(g, m(p));
        ASSERT_EQ(fast, scalar) << "vertex " << v;
        shadowed += fast < 0.99f;
    }
    EXPECT_GT(shadowed, f.vertexCount() / 7 / 4) << "the test must see shadowed vertices, not only T = 1";
    glm::vec3 lo, hi;
    positionBounds(f, lo, hi);
    Rng rng(3, 0, 0);
    for (int n = 0; n < 20000; ++n) {
        const glm::vec3 t(rng.uniform(), rng.uniform(), rng.uniform());
        const glm::vec3 p = lo - (hi - lo) + 3.0f * (hi - lo) * t;  // around the felt and well beyond it
        ASSERT_EQ(sampleTransmittance(g, p), detail::lookupTransmittanceClamped(g, m(p))) << n;
    }
    EXPECT_EQ(sampleTransmittance(g, glm::vec3(1e30f)), 1.0f) << "far beyond the lattice: unshadowed";
}
