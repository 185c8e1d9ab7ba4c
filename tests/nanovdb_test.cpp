// The .nvdb (--nanovdb) read back with NanoVDB itself and compared with the .vdb read back with OpenVDB:
// the same grids in the same order, every voxel's value and activity, backgrounds, the transform.
#include "test_util.h"

#include <gtest/gtest.h>

#include <nanovdb/util/IO.h>
#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>

#include <filesystem>

using namespace felt;
using namespace felt::test;

namespace {

struct Both {
    openvdb::GridPtrVecPtr vdb;
    std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> nano;
};

// writeVdb on a small felt, then writeNanoVdb from that file, as runFelt does.
Both writeBoth(const TempDir& dir, bool half = false) {
    openvdb::initialize();
    Settings s;
    s.input = "photo.png";
    s.exporter.halfFloat = half;
    const FiberSet fibers = grow(photoLike(24, 20), s.fibers, 3);
    const ShadowGrid grid = buildShadowGrid(fibers, s.shadow);
    writeVdb(dir.file("felt.vdb"), grid, fibers, s);
    writeNanoVdb(dir.file("felt.nvdb"), dir.file("felt.vdb"));
    Both b;
    openvdb::io::File file(dir.file("felt.vdb"));
    file.open();
    b.vdb = file.getGrids();
    file.close();
    b.nano = nanovdb::io::readGrids(dir.file("felt.nvdb"));
    return b;
}

// Every active voxel of the OpenVDB grid has the same value and is active in the NanoVDB grid, the
// counts agree (so NanoVDB has no active voxel OpenVDB lacks), and inactive space reads the background.
void expectSameGrid(const openvdb::FloatGrid& v, const nanovdb::FloatGrid& n) {
    EXPECT_EQ(std::string(n.gridName()), v.getName());
    EXPECT_EQ(n.activeVoxelCount(), v.activeVoxelCount());
    EXPECT_EQ(n.tree().background(), v.background());
    auto acc = n.getAccessor();
    size_t checked = 0, differ = 0;
    for (auto it = v.cbeginValueOn(); it; ++it) {
        if (it.isVoxelValue()) {
            const openvdb::Coord c = it.getCoord();
            const nanovdb::Coord nc(c.x(), c.y(), c.z());
            if (acc.getValue(nc) != *it || !acc.isActive(nc)) ++differ;
            ++checked;
        } else {  // an active tile: all its voxels hold the tile's value
            const openvdb::CoordBBox box = it.getBoundingBox();
            for (auto c = box.begin(); c; ++c) {
                const nanovdb::Coord nc((*c).x(), (*c).y(), (*c).z());
                if (acc.getValue(nc) != *it || !acc.isActive(nc)) ++differ;
                ++checked;
            }
        }
    }
    EXPECT_EQ(checked, size_t(v.activeVoxelCount()));
    EXPECT_EQ(differ, 0u) << "voxels whose NanoVDB value or activity differs from the .vdb";
    // Outside the active region: the background, inactive, in both.
    const openvdb::CoordBBox bb = v.evalActiveVoxelBoundingBox();
    for (const openvdb::Coord& c : {bb.min().offsetBy(-20), bb.max().offsetBy(20)}) {
        const nanovdb::Coord nc(c.x(), c.y(), c.z());
        EXPECT_EQ(acc.getValue(nc), v.tree().getValue(c));
        EXPECT_FALSE(acc.isActive(nc));
    }
    // The same affine lattice: index corners map to the same world points.
    for (const openvdb::Coord& c : {bb.min(), bb.max()}) {
        const openvdb::Vec3d w = v.indexToWorld(c);
        const nanovdb::Vec3d nw = n.indexToWorld(nanovdb::Vec3d(c.x(), c.y(), c.z()));
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(nw[k], w[k], 1e-9) << "axis " << k;
    }
}

}  // namespace

TEST(NanoVdb, SameGridsValuesAndTransformAsTheVdb) {
    TempDir dir;
    const Both b = writeBoth(dir);
    ASSERT_EQ(b.vdb->size(), 2u);
    ASSERT_EQ(b.nano.size(), 2u);
    const char* names[] = {"density", "transmittance"};
    for (size_t i = 0; i < 2; ++i) {
        auto v = openvdb::gridPtrCast<openvdb::FloatGrid>((*b.vdb)[i]);
        const nanovdb::FloatGrid* n = b.nano[i].grid<float>();
        ASSERT_TRUE(v) << names[i];
        ASSERT_NE(n, nullptr) << names[i] << " is a NanoVDB float grid";
        EXPECT_EQ(v->getName(), names[i]);
        ASSERT_GT(v->activeVoxelCount(), 0u) << names[i];
        expectSameGrid(*v, *n);
    }
    EXPECT_EQ(b.nano[0].grid<float>()->gridClass(), nanovdb::GridClass::FogVolume);
}

TEST(NanoVdb, HalfVdbGivesItsStoredValues) {
    TempDir dir;
    const Both b = writeBoth(dir, true);
    ASSERT_EQ(b.nano.size(), 2u);
    for (size_t i = 0; i < 2; ++i) expectSameGrid(*openvdb::gridPtrCast<openvdb::FloatGrid>((*b.vdb)[i]), *b.nano[i].grid<float>());
}

TEST(NanoVdb, SameVdbSameBytes) {
    TempDir dir;
    writeBoth(dir);
    writeNanoVdb(dir.file("again.nvdb"), dir.file("felt.vdb"));
    EXPECT_EQ(readFile(dir.file("felt.nvdb")), readFile(dir.file("again.nvdb")));
}

TEST(NanoVdb, ErrorsAreOutputErrorsNamingTheFile) {
    TempDir dir;
    try {
        writeNanoVdb(dir.file("out.nvdb"), dir.file("missing.vdb"));
        FAIL() << "no error for a missing .vdb";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Output);
        EXPECT_NE(std::string(e.what()).find("out.nvdb"), std::string::npos) << e.what();
    }
    writeBoth(dir);
    try {
        writeNanoVdb(dir.file("no/such/folder/out.nvdb"), dir.file("felt.vdb"));
        FAIL() << "no error for an unwritable path";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Output);
        EXPECT_NE(std::string(e.what()).find("out.nvdb"), std::string::npos) << e.what();
    }
}

// The whole tool: --nanovdb adds <stem>.nvdb to the outputs and the report; it needs the .vdb.
TEST(NanoVdb, ToolWritesNvdbBesideTheVdbAndRefusesNoVdb) {
    TempDir d;
    writePng(d.file("in.png"), photoLike(16, 16));
    std::filesystem::create_directories(d.file("out"));
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " --nanovdb --no-glb --no-preview -q", &err), 0) << err;
    EXPECT_TRUE(std::filesystem::file_size(d.file("out/in.nvdb")) > 0);
    EXPECT_TRUE(std::filesystem::exists(d.file("out/in.vdb")));
    const std::string report = readFile(d.file("out/in.json"));
    EXPECT_NE(report.find("\"kind\": \"nvdb\""), std::string::npos) << report;
    EXPECT_NE(report.find("\"nanovdb\": \"on\""), std::string::npos) << report;
    for (const auto& e : std::filesystem::directory_iterator(d.file("out")))
        EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << "temporary left: " << e.path();

    std::filesystem::create_directories(d.file("out2"));
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.file("out2") + " --nanovdb --no-vdb -q", &err), int(Phase::Usage));
    EXPECT_NE(err.find("--nanovdb"), std::string::npos) << err;
    EXPECT_TRUE(std::filesystem::is_empty(d.file("out2")));
}
