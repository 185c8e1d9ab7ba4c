// The pipeline's seams: the outputs' table (one row an output, read by the overwrite check, the writes, the
// report and the memory estimate), the root key a strand's random streams are keyed by, and the report's
// JSON writer.
#include "felt.h"
#include "json.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <map>

using namespace felt;
using namespace felt::test;
namespace fs = std::filesystem;

TEST(Pipeline, EveryFileARunWritesIsOneWantedRowOfTheTable) {
    TempDir d;
    writePng(d.file("in.png"), photoLike(12, 10));
    Settings s = smallSettings();
    s.input = d.file("in.png");
    s.outDir = d.file("out");
    s.exporter.nanovdb = true;
    s.preview.format = "exr";
    const RunReport r = runFelt(s);
    // The wanted rows, stage by stage in the table's order: the order the files are written in.
    std::vector<std::string> wanted, kinds;
    for (Stage st : {Stage::Shadow, Stage::Lighting, Stage::Report})
        for (const OutputKind& o : outputKinds())
            if (o.after == st && o.wanted(s)) wanted.push_back(o.kind);
    EXPECT_EQ(wanted, (std::vector<std::string>{"vdb", "glb", "nvdb", "preview", "report"}));
    for (const OutputFile& f : r.files) {
        kinds.push_back(f.kind);
        EXPECT_TRUE(fs::is_regular_file(f.path)) << f.path;
        EXPECT_EQ(f.bytes, fs::file_size(f.path)) << f.path;
        for (const OutputKind& o : outputKinds()) {
            if (f.kind != o.kind) continue;
            EXPECT_EQ(f.path, (fs::path(s.outDir) / ("in." + extensionOf(o, s))).string());
        }
    }
    EXPECT_EQ(kinds, wanted);
    EXPECT_EQ(std::distance(fs::directory_iterator(s.outDir), fs::directory_iterator()), ptrdiff_t(wanted.size()));
}

TEST(Pipeline, AnOutputTurnedOffIsNeitherWrittenNorListed) {
    TempDir d;
    writePng(d.file("in.png"), photoLike(8, 8));
    Settings s = smallSettings();
    s.input = d.file("in.png");
    s.outDir = d.file("out");
    s.exporter.vdb = false;
    s.preview.enabled = false;
    const RunReport r = runFelt(s);
    ASSERT_EQ(r.files.size(), 2u);
    EXPECT_EQ(r.files[0].kind, "glb");
    EXPECT_EQ(r.files[1].kind, "report");
    EXPECT_FALSE(fs::exists(d.file("out/in.vdb")));
    EXPECT_FALSE(fs::exists(d.file("out/in.png")));
}

TEST(Pipeline, TheEstimateCountsEveryRowWithAMemoryTerm) {
    Settings s = smallSettings();
    const MemoryEstimate e = estimateMemory(64, 64, s);
    std::vector<std::string> rows, counted;
    for (const OutputKind& o : outputKinds())
        if (o.memory) rows.push_back(o.kind);
    double peak = std::max({e.phases.read, e.phases.surface, e.phases.fibers, e.phases.shadow, e.phases.lighting});
    for (const auto& [kind, bytes] : e.outputs) {
        counted.push_back(kind);
        peak = std::max(peak, bytes);
    }
    EXPECT_EQ(counted, rows);
    EXPECT_EQ(e.total, peak);
    // An output turned off still has its entry (what the run holds there), less its writer's memory.
    Settings off = s;
    off.exporter.glb = false;
    const MemoryEstimate f = estimateMemory(64, 64, off);
    ASSERT_EQ(f.outputs.size(), e.outputs.size());
    for (size_t i = 0; i < e.outputs.size(); ++i) {
        if (e.outputs[i].first == "glb") {
            EXPECT_LT(f.outputs[i].second, e.outputs[i].second);
        } else {
            EXPECT_EQ(f.outputs[i].second, e.outputs[i].second) << e.outputs[i].first;
        }
    }
}

TEST(Pipeline, AStrandIsTheSameWhateverElseGrows) {
    // Keyed by its root's key (the pixel), not by what else is in the run: masking out half the picture
    // leaves every other strand bit for bit as it was. Undirected layers only (the Sobel gradient at the
    // mask's edge is the picture's either way, but the paper's Eq. 4 is not what this tests).
    const int W = 16, H = 12;
    const Image img = photoLike(W, H);
    FiberSettings fs;
    fs.directedLayers = 0;
    std::vector<float> mask(size_t(W) * H, 1.0f);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W / 2; ++x) mask[size_t(y) * W + x] = 0.0f;
    const ImagePlane whole(img, {}, fs), half(img, mask, fs);
    for (size_t id = 0; id < whole.rootCount(); ++id) {
        const glm::ivec2 p = whole.pixelOf(id);
        ASSERT_EQ(whole.rootKey(id), uint64_t(p.y) * W + uint64_t(p.x));
    }
    const FiberSet a = growFibers(whole, planStrands(whole, fs, 3), fs, 3);
    const FiberSet b = growFibers(half, planStrands(half, fs, 3), fs, 3);
    std::map<std::pair<size_t, uint32_t>, size_t> fiberOf;  // (layer, root) -> fiber in a
    for (size_t i = 0; i < a.fiberCount(); ++i) fiberOf[{a.layerOf(i), a.root[i]}] = i;
    ASSERT_GT(b.fiberCount(), 0u);
    ASSERT_LT(b.fiberCount(), a.fiberCount());
    for (size_t i = 0; i < b.fiberCount(); ++i) {
        const size_t j = fiberOf.at({b.layerOf(i), b.root[i]});
        const size_t n = b.fiberStart[i + 1] - b.fiberStart[i];
        ASSERT_EQ(n, a.fiberStart[j + 1] - a.fiberStart[j]);
        EXPECT_EQ(std::memcmp(&b.positions[b.fiberStart[i]], &a.positions[a.fiberStart[j]], n * sizeof(glm::vec3)), 0) << i;
    }
}

TEST(Json, SpacedBreaksLinesWhereAskedAndCompactIsUnchanged) {
    JsonWriter c;
    c.beginObject().field("a", 1).key("b").beginArray().number(2).number(3).endArray().endObject();
    EXPECT_EQ(c.str(), "{\"a\":1,\"b\":[2,3]}");
    JsonWriter j(JsonWriter::Spaced);
    j.beginObject().line(2).field("a", 1).line(2).key("b").beginArray();
    j.line(4).beginObject().field("x", "y").key("f").format("%.2f", 0.5).endObject();
    j.line(4).raw("7");
    j.line(2).endArray().line(2).key("c").beginArray().endArray().line(0).endObject();
    EXPECT_EQ(j.str(), "{\n  \"a\": 1,\n  \"b\": [\n    {\"x\": \"y\", \"f\": 0.50},\n    7\n  ],\n  \"c\": []\n}");
}
