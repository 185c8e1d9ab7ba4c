// Properties of the whole run (src/felt.cpp): the one up-front memory estimate, and the report.
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace felt;
using namespace felt::test;

namespace {

ImageInfo info(int w, int h) { return {w, h, 3, "png"}; }

}  // namespace

TEST(Memory, ShadowGridEstimateIsNeverBelowTheGridBuilt) {
    // The estimate sees only the input's size; the grid is built over the fibers' real bounds. Over
    // inputs of several shapes, lights and voxel sizes, the estimated grid memory (density and
    // transmittance over the lattice, plus the splat's per-fiber arrays) is at least the real one, and
    // not wildly above it.
    struct Case { int w, h; glm::vec3 light; float voxel; };
    for (const Case& c : {Case{48, 48, {-0.5f, 0.6f, 0.6f}, 3.0f}, Case{64, 24, {0.3f, -0.2f, 1.0f}, 2.0f},
                          Case{12, 80, {1.0f, 0.1f, 0.2f}, 3.0f}, Case{40, 40, {0.0f, 0.0f, 1.0f}, 1.5f}}) {
        Settings s;
        s.shadow.lightDir = c.light;
        s.shadow.voxelSize = c.voxel;
        const Felt f = feltOf(photoLike(c.w, c.h), s, 3);
        const double real = double(f.grid.cellCount()) * 8 + double(f.fibers.fiberCount()) * 12;
        const double est = estimateMemory(c.w, c.h, s).shadowGrid;
        std::printf("[ grid %dx%d ] estimated %.2f MB, built %.2f MB\n", c.w, c.h, est / 1e6, real / 1e6);
        EXPECT_GE(est, real) << c.w << "x" << c.h;
        EXPECT_LT(est, 4.0 * real) << c.w << "x" << c.h;
    }
}

TEST(Memory, OneLimitForEveryStageSetByMaxMemory) {
    // A tiny voxel makes the shadow grid most of the run's memory. The estimate names it and the option
    // that shrinks it, and --max-memory alone decides: there is no limit of the grid's own.
    Settings s;
    s.input = "in.png";
    s.shadow.voxelSize = 0.2f;
    const MemoryEstimate e = estimateMemory(128, 128, s);
    ASSERT_GT(e.shadowGrid + (e.phases.vdb - e.phases.shadow), 0.5 * e.total);  // the grid and its .vdb
    const double gib = e.total / 1073741824.0;
    ASSERT_GT(gib, 4.0) << "the case is meant to need more than the old grid limit of 4 GiB";
    s.maxMemoryGiB = gib * 0.9;
    try {
        checkMemory(info(128, 128), s);
        FAIL() << "expected a refusal";
    } catch (const Error& err) {
        EXPECT_EQ(err.phase, Phase::Input);
        const std::string m = err.what();
        EXPECT_NE(m.find("in.png"), std::string::npos) << m;
        EXPECT_NE(m.find("shadow grid"), std::string::npos) << m;
        EXPECT_NE(m.find("--voxel"), std::string::npos) << m;
        EXPECT_NE(m.find("--max-memory"), std::string::npos) << m;
    }
    s.maxMemoryGiB = gib * 1.1;
    EXPECT_NO_THROW(checkMemory(info(128, 128), s));
}

TEST(Memory, ALongThinHeaderIsJudgedFromItsSizeAlone) {
    // A header claiming 32 x 34464 pixels (once refused at the shadow grid after half a minute of work):
    // its grid, whose lattice the oblique default light would lay along the strip's diagonal, is in the
    // estimate from the header alone, so a limit below it refuses the run before any pixel is read. The
    // grid takes the reference axis that needs the fewest cells, so it is far below the 4+ GiB of a
    // lattice on the felt's normal.
    Settings s;
    s.input = "strip.jpg";
    const MemoryEstimate e = estimateMemory(32, 34464, s);
    std::printf("[ strip ] estimate %.2f GiB, %.2f GiB of it the shadow grid\n", e.total / 1073741824.0, e.shadowGrid / 1073741824.0);
    EXPECT_LT(e.shadowGrid, 2.0 * 1073741824.0);
    s.maxMemoryGiB = 0.9 * e.total / 1073741824.0;
    EXPECT_THROW(checkMemory(info(32, 34464), s), Error);
    s.maxMemoryGiB = 1.1 * e.total / 1073741824.0;
    EXPECT_NO_THROW(checkMemory(info(32, 34464), s));
}

TEST(Memory, EveryStageGrowsTheEstimate) {
    // Each stage's memory is in the estimate of that stage's peak, and the total is the largest of them
    // (runFelt frees what later stages do not need): turning an output off or shrinking a stage lowers
    // its stage's, and the total with it when that stage is the largest.
    const Settings d;
    const MemoryEstimate e = estimateMemory(64, 64, d);
    const double all = e.total;
    EXPECT_EQ(all, std::max({e.phases.fibers, e.phases.shadow, e.phases.vdb, e.phases.lighting, e.phases.glb, e.phases.preview}));
    Settings noGlb = d, noPreview = d, noVdb = d, coarse = d, masked = d;
    noGlb.exporter.glb = false;
    noPreview.preview.enabled = false;
    noVdb.exporter.vdb = false;
    coarse.shadow.voxelSize = 6.0f;
    masked.mask = "m.png";
    EXPECT_LT(estimateMemory(64, 64, noGlb).phases.glb, e.phases.glb);
    EXPECT_LT(estimateMemory(64, 64, noPreview).phases.preview, e.phases.preview);
    EXPECT_LT(estimateMemory(64, 64, noVdb).phases.vdb, e.phases.vdb);
    EXPECT_LT(estimateMemory(64, 64, coarse).phases.shadow, e.phases.shadow);
    EXPECT_LT(estimateMemory(64, 64, coarse).phases.lighting, e.phases.lighting);
    EXPECT_GT(estimateMemory(64, 64, masked).total, all);
    for (const Settings* off : {&noGlb, &noPreview, &noVdb, &coarse}) EXPECT_LE(estimateMemory(64, 64, *off).total, all);
    // Twice the layers: at least twice the fibers' 12 bytes per vertex more.
    Settings twice = d;
    twice.fibers.undirectedLayers *= 2;
    twice.fibers.directedLayers *= 2;
    EXPECT_GT(estimateMemory(64, 64, twice).total - all, 64.0 * 64 * 12 * 11 * 12);
}

TEST(GlbLimit, UncompressedSizeBoundsTheFileWritten) {
    // uncompressedGlbBytes is at least the .glb --compress none writes (lines and ribbons, one chunk per
    // layer or many, 16- or 32-bit indices), and with 32-bit indices (an 80 x 80 input's layers of 70,400
    // vertices) within 2% of it plus its fixed allowance: the 4 GiB refusal rests on it.
    Settings s;
    TempDir dir;
    for (int size : {40, 80}) {
        const Felt f = feltOf(photoLike(size, size), s, 5);
        for (Geometry g : {Geometry::Lines, Geometry::Ribbons})
            for (size_t chunk : {ExportSettings{}.chunkVertices, size_t(3000)}) {
                ExportSettings e;
                e.compress = Compression::None;
                e.geometry = g;
                e.chunkVertices = chunk;
                const GlbStats st = writeGlb(dir.file("none.glb"), f.fibers, f.lit, e, "in.png");
                const double bound = uncompressedGlbBytes(double(f.fibers.vertexCount()), double(f.fibers.fiberCount()),
                                                          int(f.fibers.layerCount()), e);
                EXPECT_GE(bound, double(st.bytes)) << size << " " << int(g) << " " << chunk;
                if (size == 80 && chunk > 70400) {
                    EXPECT_LE(bound, 1.02 * double(st.bytes) + (double(st.primitives) + 12) * 1036 + 4200) << int(g);
                }
            }
    }
}

TEST(GlbLimit, AnUncompressedGlbPastFourGiBIsRefusedUpFront) {
    // 1400 x 1400 at the default 12 layers of 11 vertices: 259 M vertices, about 5.6 GiB as plain lines.
    // Refused before any work, naming the limit and --compress; Draco or meshopt, or no glb, go ahead.
    Settings s;
    s.input = "big.png";
    s.maxMemoryGiB = 1000.0;  // the memory limit is not what is tested here
    s.exporter.compress = Compression::None;
    const MemoryEstimate e = estimateMemory(1400, 1400, s);
    EXPECT_GT(e.glbBytes, kGlbLimit);
    try {
        checkMemory(info(1400, 1400), s);
        FAIL() << "expected a refusal";
    } catch (const Error& err) {
        EXPECT_EQ(err.phase, Phase::Input);
        const std::string m = err.what();
        EXPECT_NE(m.find("big.png"), std::string::npos) << m;
        EXPECT_NE(m.find("4 GiB"), std::string::npos) << m;
        EXPECT_NE(m.find("--compress"), std::string::npos) << m;
    }
    // The same size fits as plain lines with 8-bit colours when the strands are fewer: 1024 x 1024 is
    // about 3.2 GiB; with --compress none's float COLOR_0 (--colors auto) it is past the limit.
    EXPECT_GT(estimateMemory(1024, 1024, s).glbBytes, kGlbLimit);
    EXPECT_THROW(checkMemory(info(1024, 1024), s), Error);
    s.exporter.colors = ColorFormat::U8;
    EXPECT_LT(estimateMemory(1024, 1024, s).glbBytes, kGlbLimit);
    EXPECT_NO_THROW(checkMemory(info(1024, 1024), s));
    for (Compression c : {Compression::Draco, Compression::Meshopt}) {
        s.exporter.compress = c;
        EXPECT_EQ(estimateMemory(1400, 1400, s).glbBytes, 0.0);
        EXPECT_NO_THROW(checkMemory(info(1400, 1400), s));
    }
    s.exporter.compress = Compression::None;
    s.exporter.glb = false;
    EXPECT_NO_THROW(checkMemory(info(1400, 1400), s));
}

TEST(Memory, ASculpturesGridEstimateIsNeverBelowTheGridBuilt) {
    // A sculpture's grid holds the felt shell in front of its core: the estimate counts it from the
    // surface's area (not the model's volume), and is still at least the grid built, on a sphere, a torus
    // and a cube under two lights.
    for (const char* name : {"sphere", "torus", "cube"})
        for (glm::vec3 light : {glm::vec3(-0.5f, 0.6f, 0.6f), glm::vec3(1.0f, 0.0f, 0.0f)}) {
            Settings s;
            s.fibers.roots = 8000;
            s.shadow.lightDir = light;
            const Model m = samples::modelByName(name, 48);
            const MeshSurface surf(m, s.fibers, 2);
            const FiberSet f = growFibers(surf, planStrands(surf, s.fibers, 2), s.fibers, 2);
            const ShadowGrid g = buildShadowGrid(f, s.shadow, &m);
            const double real = double(g.cellCount()) * 9 + double(f.fiberCount()) * 12;
            const double est = estimateMemory(m, s).shadowGrid;
            std::printf("[ %s ] grid estimated %.2f MB, built %.2f MB\n", name, est / 1e6, real / 1e6);
            EXPECT_GE(est, real) << name;
            EXPECT_LT(est, 10.0 * real) << name;
        }
}
