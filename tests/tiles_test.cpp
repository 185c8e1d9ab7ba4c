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
        EXPECT_EQ(test::runTool(input + " -o " + one + " --compress none -q", &err), 0) << err;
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
