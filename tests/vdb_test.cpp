// The .vdb read back with OpenVDB itself: grids, classes, backgrounds, ranges, metadata, alignment.
#include "test_util.h"

#include <gtest/gtest.h>

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <openvdb/tools/Diagnostics.h>
#include <openvdb/tools/Statistics.h>

#include <filesystem>
#include <tuple>

using namespace felt;
using namespace felt::test;

namespace {

// Minimum and maximum over the active values (tools::minMax replaces the deprecated evalMinMax).
std::pair<float, float> minMaxOf(const openvdb::FloatGrid& g) {
    const auto r = openvdb::tools::minMax(g.tree());
    return {r.min(), r.max()};
}

struct Written {
    Settings s;
    FiberSet fibers;
    ShadowGrid grid;
    openvdb::GridPtrVecPtr grids;
};

Written writeAndRead(const TempDir& dir, bool half = false) {
    openvdb::initialize();
    Written w;
    w.s.input = "/some/folder/photo.png";
    w.s.exporter.halfFloat = half;
    Felt f = feltOf(photoLike(32, 24), w.s, 4);
    w.fibers = std::move(f.fibers);
    w.grid = std::move(f.grid);
    const std::string path = dir.file("felt.vdb");
    writeVdb(path, w.grid, w.fibers, w.s);
    openvdb::io::File file(path);
    file.open();
    w.grids = file.getGrids();
    file.close();
    return w;
}

}  // namespace

TEST(Vdb, TwoFloatGridsDensityFirstWithClassesAndBackgrounds) {
    TempDir dir;
    const Written w = writeAndRead(dir);
    ASSERT_EQ(w.grids->size(), 2u);
    auto density = openvdb::gridPtrCast<openvdb::FloatGrid>((*w.grids)[0]);
    auto trans = openvdb::gridPtrCast<openvdb::FloatGrid>((*w.grids)[1]);
    ASSERT_TRUE(density && trans) << "both grids are float grids";
    EXPECT_EQ(density->getName(), "density");
    EXPECT_EQ(trans->getName(), "transmittance");
    EXPECT_EQ(density->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_EQ(trans->getGridClass(), openvdb::GRID_UNKNOWN);
    EXPECT_EQ(density->background(), 0.0f);
    EXPECT_EQ(trans->background(), 1.0f);
    // One affine lattice for both, linear (no frustum), and the light frame's voxel size.
    EXPECT_TRUE(density->transform() == trans->transform());
    EXPECT_TRUE(density->transform().isLinear());
    EXPECT_NEAR(density->voxelSize()[0], w.grid.voxel, 1e-9);
    // Values: density normalised to [0, 1] reaching 1, transmittance in [0, 1] with real shadow in it.
    auto [lo, hi] = minMaxOf(*density);
    EXPECT_GT(lo, 0.0f);
    EXPECT_LE(hi, 1.0f);
    EXPECT_NEAR(hi, 1.0f, 1e-6f);
    std::tie(lo, hi) = minMaxOf(*trans);
    EXPECT_GE(lo, 0.0f);
    EXPECT_LT(lo, 0.8f);
    EXPECT_LE(hi, 1.0f);
    EXPECT_EQ(openvdb::tools::checkFogVolume(*density), "") << "OpenVDB's fog-volume check";
    // Sparse: far fewer active voxels than the dense light-aligned box would have.
    EXPECT_LT(density->activeVoxelCount(), size_t(w.grid.dims.x) * w.grid.dims.y * w.grid.dims.z);
}

TEST(Vdb, MetadataDescribesTheRun) {
    TempDir dir;
    const Written w = writeAndRead(dir);
    for (const auto& g : *w.grids) {
        EXPECT_EQ(g->getCreator(), std::string("felt ") + kVersion);
        EXPECT_EQ(g->metaValue<std::string>("units"), "metres");
        EXPECT_EQ(g->metaValue<std::string>("up_axis"), "+Y");
        EXPECT_EQ(g->metaValue<std::string>("source_image"), "photo.png");
        EXPECT_EQ(g->metaValue<int64_t>("strand_count"), int64_t(w.fibers.fiberCount()));
        const openvdb::Vec3d L = g->metaValue<openvdb::Vec3d>("light_direction");
        const glm::vec3 want = glm::normalize(w.s.shadow.lightDir);
        EXPECT_NEAR(L.x(), want.x, 1e-6);
        EXPECT_NEAR(L.y(), want.y, 1e-6);
        EXPECT_NEAR(L.z(), want.z, 1e-6);
        EXPECT_NEAR(g->metaValue<openvdb::Vec3d>("ambient").x(), w.s.light.ambient.x, 1e-6);
        EXPECT_NEAR(g->metaValue<openvdb::Vec3d>("diffuse").y(), w.s.light.diffuse.y, 1e-6);
        EXPECT_GT(g->metaValue<double>("density_scale"), 0.0);
        EXPECT_NEAR(g->metaValue<double>("extinction_f"), w.s.shadow.extinction * w.fibers.pitch, 1e-12);
    }
}

TEST(Vdb, FiberVerticesLandInDenseVoxelsAndValuesMatchTheGrid) {
    TempDir dir;
    const Written w = writeAndRead(dir);
    auto density = openvdb::gridPtrCast<openvdb::FloatGrid>((*w.grids)[0]);
    auto trans = openvdb::gridPtrCast<openvdb::FloatGrid>((*w.grids)[1]);
    auto da = density->getConstAccessor();
    auto ta = trans->getConstAccessor();
    const double scale = density->metaValue<double>("density_scale");
    size_t checked = 0;
    for (size_t f = 0; f < w.fibers.fiberCount(); f += 131)
        for (uint32_t v = w.fibers.fiberStart[f]; v < w.fibers.fiberStart[f + 1]; v += 3) {
            const glm::vec3 p = w.fibers.positions[v];
            // The world frame is shared: the vertex's world position, through the VDB's own transform,
            // falls in a voxel holding fiber density.
            const openvdb::Vec3d idx = density->transform().worldToIndex(openvdb::Vec3d(p.x, p.y, p.z));
            const openvdb::Coord c = openvdb::Coord::round(idx);
            EXPECT_GT(da.getValue(c), 0.0f) << "vertex " << v;
            // And the voxel centre maps back into our own lattice cell with the same values.
            const openvdb::Vec3d wc = density->transform().indexToWorld(c);
            const ShadowGrid::Column& col = w.grid.columns[w.grid.column(c.x(), c.y())];
            ASSERT_GE(c.z(), col.lo);
            ASSERT_LE(c.z(), col.hi);
            const size_t cell = w.grid.index(c.x(), c.y(), c.z());
            EXPECT_NEAR(da.getValue(c) * scale, w.grid.density[cell], 1e-3 * scale);
            const float t = w.grid.transmittance[cell];
            EXPECT_NEAR(ta.getValue(c), t < 1.0f - 1e-5f ? t : 1.0f, 2e-5f);
            EXPECT_NEAR(sampleTransmittance(w.grid, glm::vec3(wc.x(), wc.y(), wc.z())), t, 1e-4f) << "cell centre";
            ++checked;
        }
    EXPECT_GT(checked, 100u);
}

TEST(Vdb, HalfFloatsStillReadBack) {
    TempDir dir;
    const Written w = writeAndRead(dir, true);
    auto density = openvdb::gridPtrCast<openvdb::FloatGrid>((*w.grids)[0]);
    ASSERT_TRUE(density);
    EXPECT_TRUE(density->saveFloatAsHalf());
    auto [lo, hi] = minMaxOf(*density);
    EXPECT_GT(lo, 0.0f);
    EXPECT_NEAR(hi, 1.0f, 1e-3f);
    EXPECT_EQ(openvdb::tools::checkFogVolume(*density), "");
}

TEST(Vdb, UnwritablePathIsAnOutputError) {
    const Settings s;
    const Felt f = feltOf(photoLike(8, 8), s, 1);
    try {
        writeVdb("/nonexistent-folder/x.vdb", f.grid, f.fibers, s);
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Output);
        EXPECT_NE(std::string(e.what()).find("/nonexistent-folder/x.vdb"), std::string::npos) << e.what();
    }
}

TEST(Vdb, SameGridSameBytes) {
    // OpenVDB stamps files with a random UUID; felt replaces it with one hashed from the content, so the
    // same seed gives the same bytes (and a different grid a different UUID), and OpenVDB still reads it.
    TempDir dir;
    const Settings s;
    const Felt felt = feltOf(photoLike(16, 12), s, 3);
    const FiberSet& f = felt.fibers;
    const ShadowGrid& g = felt.grid;
    writeVdb(dir.file("a.vdb"), g, f, s);
    writeVdb(dir.file("b.vdb"), g, f, s);
    const std::string a = readFile(dir.file("a.vdb")), b = readFile(dir.file("b.vdb"));
    ASSERT_FALSE(a.empty());
    EXPECT_TRUE(a == b);
    Settings s2 = s;
    s2.light.ambient = {0.1f, 0.2f, 0.3f};  // only metadata differs
    writeVdb(dir.file("c.vdb"), g, f, s2);
    EXPECT_NE(a.substr(21, 36), readFile(dir.file("c.vdb")).substr(21, 36)) << "the UUID follows the content";
    openvdb::initialize();
    openvdb::io::File file(dir.file("a.vdb"));
    EXPECT_NO_THROW(file.open());
    EXPECT_EQ(file.getUniqueTag().size(), 36u);
}
