// Tiles (tiles.cpp, merge.cpp): a piece cut into tiles with halos is the one-piece run's piece. Every strand
// of the one-piece run is in exactly one tile, with the same position bits; its vertex colours differ by
// at most 2/255 (the shadow grid's sums in another order); the tiles' previews put together are the
// one-piece preview to 2/255; the merged .vdb is the one-piece .vdb to 1e-5. Bad counts, tiles and plans
// are refused in one line, with nothing written.
#include "test_util.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>

namespace fs = std::filesystem;

namespace felt {
namespace {

using test::TempDir;

// A .glb's strands (--compress none: float positions and colours), keyed by their positions' bytes: per
// strand its vertex colours, once per time it occurs.
using Strands = std::map<std::string, std::vector<std::vector<glm::vec4>>>;

void readStrands(const std::string& path, Strands& out, size_t* count = nullptr) {
    tinygltf::Model m;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << path << ": " << err;
    for (const tinygltf::Mesh& mesh : m.meshes)
        for (const tinygltf::Primitive& p : mesh.primitives) {
            if (p.mode != TINYGLTF_MODE_LINE) continue;
            auto data = [&](int acc) {
                const tinygltf::Accessor& a = m.accessors[size_t(acc)];
                const tinygltf::BufferView& bv = m.bufferViews[size_t(a.bufferView)];
                return m.buffers[size_t(bv.buffer)].data.data() + bv.byteOffset + a.byteOffset;
            };
            const tinygltf::Accessor& ia = m.accessors[size_t(p.indices)];
            ASSERT_EQ(m.accessors[size_t(p.attributes.at("POSITION"))].componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
            ASSERT_EQ(m.accessors[size_t(p.attributes.at("COLOR_0"))].componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
            const auto* P = reinterpret_cast<const glm::vec3*>(data(p.attributes.at("POSITION")));
            const auto* C = reinterpret_cast<const glm::vec4*>(data(p.attributes.at("COLOR_0")));
            const unsigned char* I = data(p.indices);
            auto index = [&](size_t k) -> uint32_t {
                if (ia.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
                    uint16_t v;
                    std::memcpy(&v, I + 2 * k, 2);
                    return v;
                }
                uint32_t v;
                std::memcpy(&v, I + 4 * k, 4);
                return v;
            };
            // Segments (a, b) in order; a strand is a run where each segment starts at the last one's end.
            std::vector<uint32_t> run;
            auto flush = [&] {
                if (run.empty()) return;
                std::string key(run.size() * 12, '\0');
                std::vector<glm::vec4> cols;
                for (size_t i = 0; i < run.size(); ++i) {
                    std::memcpy(&key[i * 12], &P[run[i]], 12);
                    cols.push_back(C[run[i]]);
                }
                out[key].push_back(cols);
                if (count) ++*count;
                run.clear();
            };
            for (size_t s = 0; s + 1 < ia.count; s += 2) {
                const uint32_t a = index(s), b = index(s + 1);
                if (run.empty() || run.back() != a) {
                    flush();
                    run.push_back(a);
                }
                run.push_back(b);
            }
            flush();
        }
}

// Per channel, the largest difference of two sRGB 8-bit pictures, in 255ths.
int maxDiff255(const Image& a, const Image& b) {
    int d = 0;
    for (size_t p = 0; p < a.pixels.size(); ++p)
        for (int k = 0; k < 3; ++k)
            d = std::max(d, std::abs(int(std::lround(255.0f * linearToSrgb(a.pixels[p][k]))) - int(std::lround(255.0f * linearToSrgb(b.pixels[p][k])))));
    return d;
}

// The tiles' previews put together by their records' crops.
Image stitched(const std::string& dir, int tiles, int w, int h) {
    Image whole;
    whole.width = w;
    whole.height = h;
    whole.pixels.assign(size_t(w) * size_t(h), glm::vec4(-1.0f));
    for (int k = 0; k < tiles; ++k) {
        const std::string rec = test::readFile(tileDir(dir, k) + "/in.tile.json");
        const size_t at = rec.find("\"crop\"");
        int c[4] = {0, 0, 0, 0};
        size_t pos = rec.find('[', at);
        for (int i = 0; i < 4; ++i) {
            pos = rec.find_first_of("0123456789", pos);
            c[i] = std::stoi(rec.substr(pos));
            pos = rec.find_first_not_of("0123456789", pos);
        }
        const Image pic = readImage(tileDir(dir, k) + "/in.png");
        EXPECT_EQ(pic.width, c[2]);
        EXPECT_EQ(pic.height, c[3]);
        for (int y = 0; y < pic.height; ++y)
            for (int x = 0; x < pic.width; ++x) whole.at(c[0] + x, c[1] + y) = pic.at(x, y);
    }
    return whole;
}

struct Piece {
    TempDir dir;
    std::string input, one;
    Piece() {
        input = dir.file("in.png");
        test::writePng(input, test::photoLike(128, 128));
        one = dir.file("one");
        std::string err;
        // Tiles write every layer as strands (tileSettings): the one-piece run's base as strands too.
        EXPECT_EQ(test::runTool(input + " -o " + one + " --compress none --no-base-quad -q", &err), 0) << err;
    }
};

Piece& piece() {
    static Piece p;
    return p;
}

void expectSamePiece(const std::string& grid, int tiles) {
    Piece& p = piece();
    const std::string dir = p.dir.file("t" + grid);
    std::string err;
    ASSERT_EQ(test::runTool(p.input + " -o " + dir + " --tiles " + grid + " --compress none -q", &err), 0) << err;
    Strands one, all;
    size_t nOne = 0, nAll = 0;
    readStrands(p.one + "/in.glb", one, &nOne);
    for (int k = 0; k < tiles; ++k) readStrands(tileDir(dir, k) + "/in.glb", all, &nAll);
    ASSERT_GT(nOne, 100000u);
    EXPECT_EQ(nAll, nOne);
    // Every strand of the one piece in exactly one tile, with the same position bits (its key).
    size_t missing = 0, twice = 0;
    double worst = 0.0, sum = 0.0;
    size_t n = 0;
    for (const auto& [key, cols] : one) {
        auto it = all.find(key);
        if (it == all.end()) { missing += cols.size(); continue; }
        twice += it->second.size() != cols.size();
        for (size_t v = 0; v < cols[0].size(); ++v)
            for (int k = 0; k < 3; ++k) {
                const double d = std::fabs(double(cols[0][v][k]) - double(it->second[0][v][k]));
                worst = std::max(worst, d);
                sum += d;
                ++n;
            }
    }
    EXPECT_EQ(missing, 0u);
    EXPECT_EQ(twice, 0u);
    EXPECT_LE(worst, 2.0 / 255.0);
    EXPECT_LT(sum / double(std::max<size_t>(n, 1)), 0.2 / 255.0);
    std::printf("[ tiles %s ] %zu strands; vertex colours differ by at most %.3f/255, mean %.5f/255\n", grid.c_str(), nOne,
                worst * 255.0, sum / double(std::max<size_t>(n, 1)) * 255.0);
    // The previews put together: every pixel covered once, within 2/255 of the one piece's.
    const Image whole = readImage(p.one + "/in.png");
    const Image parts = stitched(dir, tiles, whole.width, whole.height);
    size_t uncovered = 0;
    for (const glm::vec4& c : parts.pixels) uncovered += c.a < 0.0f;
    EXPECT_EQ(uncovered, 0u);
    const int d = maxDiff255(whole, parts);
    EXPECT_LE(d, 2);
    std::printf("[ tiles %s ] previews put together: at most %d/255 from the one piece's\n", grid.c_str(), d);
}

TEST(Tiles, TwoByTwoIsTheOnePieceRun) { expectSamePiece("2x2", 4); }
TEST(Tiles, FourByFourIsTheOnePieceRun) { expectSamePiece("4x4", 16); }

}  // namespace
}  // namespace felt

namespace felt {
namespace {

// Every file under dir, relative: what a refused run must leave as it was.
std::vector<std::string> filesUnder(const std::string& dir) {
    std::vector<std::string> out;
    std::error_code ec;
    if (fs::exists(dir, ec))
        for (const auto& e : fs::recursive_directory_iterator(dir, ec)) out.push_back(fs::relative(e.path(), dir).string());
    std::sort(out.begin(), out.end());
    return out;
}

// felt with args refused with code, in one `felt: error:` line that contains what; nothing under dir changed.
void expectRefused(const std::string& args, int code, const std::string& what, const std::string& dir) {
    const std::vector<std::string> before = filesUnder(dir);
    std::string err;
    EXPECT_EQ(test::runTool(args, &err), code) << args << "\n" << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_NE(err.find(what), std::string::npos) << "expected '" << what << "' in: " << err;
    EXPECT_EQ(filesUnder(dir), before) << args;
}

TEST(TilesRefuse, BadCountsTilesAndPlansInOneLineWritingNothing) {
    TempDir d;
    const std::string a = d.file("a.png"), b = d.file("b.png"), dir = d.file("out");
    test::writePng(a, test::photoLike(64, 64));
    test::writePng(b, test::checkerboard(64, 64, 8, glm::vec3(0.1f), glm::vec3(0.8f)));
    const std::string run = a + " -o " + dir + " -q --no-vdb";
    // Counts that do not divide the piece sensibly: tiles under their halo, none, or a --tile without them.
    expectRefused(run + " --tiles 40x2", 2, "at most", dir);
    expectRefused(run + " --tiles 0x2", 2, "--tiles must be NxM", dir);
    expectRefused(run + " --tile 1", 2, "--tile K needs --tiles", dir);
    expectRefused(run + " --tiles 2x2 --tile 0", 3, "no plan", dir);
    EXPECT_FALSE(fs::exists(dir));
    std::string err;
    ASSERT_EQ(test::runTool(run + " --tiles 2x2 --plan-only", &err), 0) << err;
    ASSERT_TRUE(fs::exists(planPath(dir)));
    // A tile out of range; a plan of another input, of other options, of another count.
    expectRefused(run + " --tiles 2x2 --tile 4", 2, "--tile 4 is out of range", dir);
    expectRefused(b + " -o " + dir + " -q --no-vdb --tiles 2x2 --tile 0", 3, "the plan of another input", dir);
    expectRefused(run + " --tiles 2x2 --tile 0 --seed 7", 3, "other options", dir);
    expectRefused(run + " --tiles 1x2 --tile 0", 3, "not --tiles 1x2", dir);
    // Models are felted whole.
    expectRefused(d.file("m.glb") + " -o " + dir + " --tiles 2x2", 2, "--tiles is for images", dir);
}

}  // namespace
}  // namespace felt

namespace felt {
namespace {

// Both grids of a .vdb, by name: voxel -> value.
std::map<std::string, std::map<std::array<int, 3>, float>> vdbVoxels(const std::string& path) {
    openvdb::initialize();
    openvdb::io::File f(path);
    f.open(false);
    std::map<std::string, std::map<std::array<int, 3>, float>> out;
    for (const char* name : {"density", "transmittance"}) {
        auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid(name));
        EXPECT_TRUE(g) << path << " " << name;
        if (!g) continue;
        auto& m = out[name];
        for (auto it = g->cbeginValueOn(); it; ++it) {
            openvdb::CoordBBox box;
            it.getBoundingBox(box);
            for (auto c = box.begin(); c; ++c) m[{(*c).x(), (*c).y(), (*c).z()}] = *it;
        }
    }
    f.close();
    return out;
}

TEST(TilesMerge, TheMergedVdbAndPreviewAreTheOnePiecesAndTheTilesetNamesEveryTile) {
    Piece& p = piece();
    const std::string dir = p.dir.file("m2x2");
    std::string err;
    ASSERT_EQ(test::runTool(p.input + " -o " + dir + " --tiles 2x2 --compress none -q", &err), 0) << err;
    ASSERT_EQ(test::runTool("--merge " + dir + " -q", &err), 0) << err;
    // The .vdb: every voxel of either grid in the other, within 1e-5.
    const auto one = vdbVoxels(p.one + "/in.vdb"), merged = vdbVoxels(dir + "/in.vdb");
    for (const char* name : {"density", "transmittance"}) {
        const auto& a = one.at(name);
        const auto& b = merged.at(name);
        const float bg = std::string(name) == "density" ? 0.0f : 1.0f;
        double worst = 0.0;
        for (const auto& [c, v] : a) {
            auto it = b.find(c);
            worst = std::max(worst, double(std::fabs(v - (it == b.end() ? bg : it->second))));
        }
        for (const auto& [c, v] : b)
            if (!a.count(c)) worst = std::max(worst, double(std::fabs(v - bg)));
        EXPECT_GT(a.size(), 10000u) << name;
        EXPECT_EQ(b.size(), a.size()) << name;  // the same voxels active (writeVdb's threshold on the whole scale)
        EXPECT_LE(worst, 1e-5) << name;
        std::printf("[ merge 2x2 ] %s: %zu voxels (one piece %zu), at most %.3g apart\n", name, b.size(), a.size(), worst);
    }
    // The whole preview.
    const Image whole = readImage(p.one + "/in.png"), stitchedPreview = readImage(dir + "/in.png");
    ASSERT_EQ(stitchedPreview.width, whole.width);
    ASSERT_EQ(stitchedPreview.height, whole.height);
    EXPECT_LE(maxDiff255(whole, stitchedPreview), 2);
    // The tileset: 3D Tiles 1.1, a parent with content and an error, one leaf per tile, every file there.
    const std::string ts = test::readFile(dir + "/tileset.json");
    EXPECT_NE(ts.find("\"version\": \"1.1\""), std::string::npos) << ts;
    EXPECT_TRUE(fs::exists(dir + "/in.parent.glb"));
    for (int k = 0; k < 4; ++k) EXPECT_NE(ts.find("\"tile-" + std::to_string(k) + "/in.glb\""), std::string::npos) << ts;
}

TEST(TilesMerge, ATileMissingOrOfAnotherPlanIsNamedAndNothingIsMerged) {
    Piece& p = piece();
    const std::string dir = p.dir.file("r2x2"), other = p.dir.file("o2x2");
    std::string err;
    ASSERT_EQ(test::runTool(p.input + " -o " + dir + " --tiles 2x2 --no-vdb --no-glb -q", &err), 0) << err;
    ASSERT_EQ(test::runTool(p.input + " -o " + other + " --tiles 2x2 --no-vdb --no-glb -q --seed 9", &err), 0) << err;
    // Tile 1 from another plan (another seed).
    fs::remove_all(tileDir(dir, 1));
    fs::copy(tileDir(other, 1), tileDir(dir, 1), fs::copy_options::recursive);
    expectRefused("--merge " + dir, 3, "tile 1 (", dir);
    expectRefused("--merge " + dir, 3, "another plan", dir);
    // Tile 1 missing (a half-written tile has no record: it is written with the rest, renamed together).
    fs::remove_all(tileDir(dir, 1));
    expectRefused("--merge " + dir, 3, "tile 1 is missing", dir);
    // Re-run alone, the set merges.
    ASSERT_EQ(test::runTool(p.input + " -o " + dir + " --tiles 2x2 --tile 1 --no-vdb --no-glb -q", &err), 0) << err;
    ASSERT_EQ(test::runTool("--merge " + dir + " -q", &err), 0) << err;
    EXPECT_TRUE(fs::exists(dir + "/in.png"));
}

}  // namespace
}  // namespace felt
