// Model files as an attack surface (issue 26): every malicious glTF, GLB, OBJ/MTL and PLY below is built
// here, in code, and must end as one clear input error (Error(Phase::Input) from readModel; exit 3, one
// `felt: error:` line and no file from the felt binary), fast and small, or read correctly: no memory
// error, no abort inside libmeshoptimizer, no file outside the model's folder read, no NaN or inf passed
// on to the output.
#include "model_internal.h"
#include "test_util.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <future>
#include <sys/stat.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;
using nlohmann::json;

namespace {

// ------------------------------------------------------------------------------------------------
// A small glTF builder: one triangle (or more), its positions in buffer 0, as a .gltf with an external
// or data: buffer, or as a .glb with a BIN chunk.

struct Gltf {
    json doc;
    std::string bin;  // buffer 0's bytes

    // Triangles over the given vertices (3 floats each), non-indexed.
    explicit Gltf(const std::vector<float>& xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0}) {
        bin.assign(reinterpret_cast<const char*>(xyz.data()), xyz.size() * 4);
        doc = {{"asset", {{"version", "2.0"}}},
               {"scene", 0},
               {"scenes", json::array({{{"nodes", {0}}}})},
               {"nodes", json::array({{{"mesh", 0}}})},
               {"meshes", json::array({{{"primitives", json::array({{{"attributes", {{"POSITION", 0}}}}})}}})},
               {"buffers", json::array({{{"byteLength", bin.size()}}})},
               {"bufferViews", json::array({{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", bin.size()}}})},
               {"accessors", json::array({{{"bufferView", 0}, {"componentType", 5126}, {"count", xyz.size() / 3}, {"type", "VEC3"}}})}};
    }
    json& view(size_t i = 0) { return doc["bufferViews"][i]; }
    json& accessor(size_t i = 0) { return doc["accessors"][i]; }
    json& primitive() { return doc["meshes"][0]["primitives"][0]; }
    // Adds a material with this baseColorFactor to the primitive.
    void material(const std::string& factorJson) {
        doc["materials"] = json::array({{{"name", "m"}, {"pbrMetallicRoughness", {{"baseColorFactor", json::parse(factorJson)}}}}});
        primitive()["material"] = 0;
    }

    // A .glb: JSON chunk, BIN chunk (buffer 0 has no uri).
    std::string glb() const {
        std::string j = doc.dump();
        while (j.size() % 4) j += ' ';
        std::string b = bin;
        while (b.size() % 4) b += '\0';
        std::string o = "glTF";
        auto put = [&](uint32_t v) { o.append(reinterpret_cast<const char*>(&v), 4); };
        put(2);
        put(uint32_t(12 + 8 + j.size() + 8 + b.size()));
        put(uint32_t(j.size()));
        put(0x4E4F534Au);
        o += j;
        put(uint32_t(b.size()));
        put(0x004E4942u);
        o += b;
        return o;
    }
    // The .glb in dir/name; returns its path.
    std::string writeGlb(const std::string& file) const {
        std::ofstream(file, std::ios::binary) << glb();
        return file;
    }
    // A .gltf whose buffer 0 is uri (the bytes written at binFile unless it is empty).
    std::string writeGltf(const std::string& file, const std::string& uri, const std::string& binFile = "") {
        doc["buffers"][0]["uri"] = uri;
        if (!binFile.empty()) std::ofstream(binFile, std::ios::binary) << bin;
        std::ofstream(file) << doc.dump();
        return file;
    }
};

// readModel must throw Error(Input), one line, mentioning `mention`, within a few seconds.
void expectRefused(const std::string& file, const std::string& mention, const std::string& allowDir = "") {
    const auto t0 = std::chrono::steady_clock::now();
    try {
        readModel(file, allowDir);
        ADD_FAILURE() << file << ": read without an error (wanted one mentioning '" << mention << "')";
    } catch (const Error& e) {
        const std::string w = e.what();
        EXPECT_EQ(e.phase, Phase::Input) << w;
        EXPECT_NE(w.find(mention), std::string::npos) << "wanted '" << mention << "' in: " << w;
        EXPECT_EQ(w.find('\n'), std::string::npos) << w;
    }
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0) << file;
}

// The felt binary on file: exit 3, one `felt: error:` line mentioning `mention`, nothing in the output folder.
void expectToolRefuses(const std::string& file, const std::string& mention, const TempDir& d) {
    const std::string out = d.file("out");
    fs::remove_all(out);
    fs::create_directory(out);
    std::string err;
    EXPECT_EQ(runTool("'" + file + "' -o '" + out + "' -q --max-memory 1", &err), 3) << file << ": " << err;
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find(mention), std::string::npos) << "wanted '" << mention << "' in: " << err;
    size_t files = 0;
    for ([[maybe_unused]] auto& e : fs::directory_iterator(out)) ++files;
    EXPECT_EQ(files, 0u) << file << " left a file behind";
}

// A meshopt-compressed bufferView 0 (the fallback buffer 0 holds `compressed` bytes of "encoded" data).
Gltf meshopt(const json& ext, size_t compressed = 64) {
    Gltf g;
    g.bin.assign(compressed, '\0');
    g.bin[0] = char(0xA0);  // the vertex codec's header byte
    g.doc["buffers"][0]["byteLength"] = g.bin.size();
    json e = {{"buffer", 0}, {"byteOffset", 0}, {"byteLength", compressed}, {"byteStride", 12}, {"count", 3}, {"mode", "ATTRIBUTES"}};
    for (auto it = ext.begin(); it != ext.end(); ++it) e[it.key()] = it.value();
    g.view() = {{"buffer", 0}, {"byteLength", 36}, {"extensions", {{"EXT_meshopt_compression", e}}}};
    g.doc["extensionsUsed"] = {"EXT_meshopt_compression"};
    return g;
}

constexpr uint64_t kNear64 = 18446744073709551608ull;  // 2^64 - 8

}  // namespace

// Item 1: count x byteStride wrapped (2^62 + 64 times 4 is 256) and the decoder wrote 1024 bytes past a
// 256-byte block. Refused before anything is allocated.
TEST(ModelSecurity, MeshoptCountThatWrapsIsRefused) {
    TempDir d;
    expectRefused(meshopt({{"count", (uint64_t(1) << 62) + 64}, {"byteStride", 4}}).writeGlb(d.file("wrap.glb")), "passes 2^64");
    expectToolRefuses(d.file("wrap.glb"), "passes 2^64", d);
}

// Item 2: the parameters libmeshoptimizer asserts on (exit 134 before), each refused naming the problem.
TEST(ModelSecurity, MeshoptParametersTheDecoderAssertsOnAreRefused) {
    TempDir d;
    struct Case { json ext; const char* mention; };
    const Case cases[] = {
        {{{"byteStride", 7}}, "multiple of 4 up to 256"},
        {{{"byteStride", 1024}}, "multiple of 4 up to 256"},
        {{{"byteStride", 0}}, "multiple of 4 up to 256"},
        {{{"mode", "TRIANGLES"}, {"byteStride", 3}}, "2 or 4"},
        {{{"mode", "INDICES"}, {"byteStride", 1}}, "2 or 4"},
        {{{"mode", "TRIANGLES"}, {"byteStride", 4}, {"count", 4}}, "multiple of 3"},
        {{{"filter", "OCTAHEDRAL"}, {"byteStride", 12}}, "OCTAHEDRAL needs byteStride 4 or 8"},
        {{{"filter", "QUATERNION"}, {"byteStride", 4}}, "QUATERNION needs byteStride 8"},
        {{{"mode", "INDICES"}, {"byteStride", 4}, {"filter", "EXPONENTIAL"}}, "for ATTRIBUTES only"},
        {{{"mode", "STRIPS"}}, "unknown mode 'STRIPS'"},
        {{{"filter", "ZIP"}}, "unknown filter 'ZIP'"},
        {{{"count", -3}}, "'count' is not a non-negative integer"},
        {{{"byteStride", "12"}}, "'byteStride' is not a non-negative integer"},
        {{{"count", 0}}, "count is 0"},
    };
    int n = 0;
    for (const Case& c : cases) {
        SCOPED_TRACE(c.ext.dump());
        expectRefused(meshopt(c.ext).writeGlb(d.file(std::to_string(n++).append(".glb"))), c.mention);
    }
    expectToolRefuses(d.file("0.glb"), "multiple of 4", d);
}

// Item 8: a count the compressed bytes cannot hold (8 KB file: 38 s, 4.0 GB before) is refused before
// the decoded block is allocated.
TEST(ModelSecurity, MeshoptCountPastWhatItsBytesHoldIsRefused) {
    TempDir d;
    expectRefused(meshopt({{"count", 1000000000}, {"byteStride", 4}}, 8192).writeGlb(d.file("big.glb")), "compressed bytes can hold");
    expectRefused(meshopt({{"mode", "TRIANGLES"}, {"byteStride", 4}, {"count", 3000000}}, 8192).writeGlb(d.file("tri.glb")), "compressed bytes can hold");
    expectRefused(meshopt({{"mode", "INDICES"}, {"byteStride", 4}, {"count", 9000}}, 8192).writeGlb(d.file("idx.glb")), "compressed bytes can hold");
    expectToolRefuses(d.file("big.glb"), "compressed bytes can hold", d);
}

// Item 3: offsets near 2^64 wrapped `off + len`: on the meshopt range, a bufferView, an accessor.
TEST(ModelSecurity, OffsetsNear2To64AreRefused) {
    TempDir d;
    expectRefused(meshopt({{"byteOffset", kNear64}, {"byteLength", 16}}).writeGlb(d.file("mo.glb")), "reaches past its buffer");
    {
        Gltf g;
        g.view()["byteOffset"] = kNear64;
        expectRefused(g.writeGlb(d.file("bv.glb")), "bv.glb");  // tinygltf's own check or felt's
    }
    {
        Gltf g;
        g.accessor()["byteOffset"] = kNear64;
        expectRefused(g.writeGlb(d.file("acc.glb")), "reaches past its bufferView");
        expectToolRefuses(d.file("acc.glb"), "reaches past its bufferView", d);
    }
    {
        Gltf g;  // indices as signed bytes: each was read as 4 bytes, the last 3 past the buffer
        g.bin.append("\0\1\2", 3);
        g.doc["buffers"][0]["byteLength"] = g.bin.size();
        g.doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 36}, {"byteLength", 3}});
        g.doc["accessors"].push_back({{"bufferView", 1}, {"componentType", 5120}, {"count", 3}, {"type", "SCALAR"}});
        g.primitive()["indices"] = 1;
        expectRefused(g.writeGlb(d.file("i8.glb")), "indices must be unsigned");
    }
    {
        Gltf g;  // a count that wraps (count - 1) x stride
        g.accessor()["count"] = kNear64;
        g.view()["byteStride"] = 12;
        expectRefused(g.writeGlb(d.file("count.glb")), "count.glb");
    }
}

// Item 9: a bad Draco bufferView or offset is the file's error (exit 3), not an internal one (exit 5).
TEST(ModelSecurity, BadDracoBufferViewsAreInputErrors) {
    TempDir d;
    auto draco = [](const json& bufferView, const json& viewPatch) {
        Gltf g;
        g.primitive()["extensions"] = {{"KHR_draco_mesh_compression", {{"bufferView", bufferView}, {"attributes", {{"POSITION", 0}}}}}};
        for (auto it = viewPatch.begin(); it != viewPatch.end(); ++it) g.view()[it.key()] = it.value();
        g.doc["extensionsUsed"] = {"KHR_draco_mesh_compression"};
        return g;
    };
    expectRefused(draco(99, json::object()).writeGlb(d.file("d99.glb")), "bufferView 99 does not exist");
    expectRefused(draco(0, {{"byteOffset", kNear64}}).writeGlb(d.file("doff.glb")), "reaches past its buffer");
    expectRefused(draco("zero", json::object()).writeGlb(d.file("dstr.glb")), "'bufferView' is not a non-negative integer");
    expectRefused(draco(0, json::object()).writeGlb(d.file("dbytes.glb")), "Draco");  // 36 bytes of floats are no Draco mesh
    expectToolRefuses(d.file("d99.glb"), "bufferView 99 does not exist", d);
    expectToolRefuses(d.file("doff.glb"), "reaches past its buffer", d);
}

// Item 6 and goal 3: a model reads only beside itself. The secret sits one folder up from the model.
TEST(ModelSecurity, UrisOutsideTheModelsFolderAreRefusedUnlessAllowed) {
    TempDir d;
    fs::create_directories(d.file("model/sub"));
    Gltf g;
    { std::ofstream(d.file("secret.bin"), std::ios::binary) << g.bin; }  // a valid buffer: allowed, it reads
    const std::string secret = fs::canonical(d.file("secret.bin")).string();
    for (const std::string& uri : std::vector<std::string>{"../secret.bin", "..%2fsecret.bin", "..%2Fsecret.bin", "%2e%2e/secret.bin", "sub/../../secret.bin", secret}) {
        SCOPED_TRACE(uri);
        const std::string file = g.writeGltf(d.file("model/m.gltf"), uri);
        expectRefused(file, "its buffer '" + uri + "' is outside the model's folder");
        if (uri == secret) continue;  // tinygltf joins even an absolute URI to the model's folder: not found there
        const Model m = readModel(file, d.path);  // --allow-dir
        EXPECT_EQ(m.triangles.size(), 1u);
    }
    expectToolRefuses(g.writeGltf(d.file("model/m.gltf"), "..%2fsecret.bin"), "..%2fsecret.bin", d);
    {
        std::string err;
        EXPECT_EQ(runTool("'" + d.file("model/m.gltf") + "' -o '" + d.file("ok") + "' -q --allow-dir '" + d.path +
                              "' --roots 200 --no-vdb --no-preview --undirected 1 --directed 0",
                          &err),
                  0)
            << err;
        EXPECT_TRUE(fs::exists(d.file("ok/m.glb")));
        EXPECT_EQ(runTool("'" + d.file("model/m.gltf") + "' -o '" + d.file("ok2") + "' -q --allow-dir '" + d.file("nowhere") + "'", &err), 2) << err;
    }
    // A link beside the model that points out of its folder is outside too.
    fs::create_symlink(secret, d.file("model/link.bin"));
    expectRefused(g.writeGltf(d.file("model/m.gltf"), "link.bin"), "its buffer 'link.bin' is outside");
    // An image: refused the same way, even one no material uses (its bytes would be read all the same).
    writePng(d.file("secret.png"), flatImage(4, 4, glm::vec3(0.5f)));
    g.doc["images"] = json::array({{{"uri", "../secret.png"}}});
    g.writeGltf(d.file("model/m.gltf"), "m.bin", d.file("model/m.bin"));
    expectRefused(d.file("model/m.gltf"), "its image '../secret.png' is outside the model's folder");
    // A data: URI buffer is fine; a buffer the GLB itself holds is fine.
    Gltf inlineBuffer;
    std::string b64;
    {
        static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        const std::string& s = inlineBuffer.bin;  // 36 bytes: a multiple of 3, no padding
        for (size_t i = 0; i < s.size(); i += 3) {
            const uint32_t v = uint32_t(uint8_t(s[i])) << 16 | uint32_t(uint8_t(s[i + 1])) << 8 | uint8_t(s[i + 2]);
            for (int sh : {18, 12, 6, 0}) b64 += k[v >> sh & 63];
        }
    }
    EXPECT_EQ(readModel(inlineBuffer.writeGltf(d.file("model/data.gltf"), "data:application/octet-stream;base64," + b64)).triangles.size(), 1u);
}

// Item 6: no device, FIFO or folder is read as a buffer (a FIFO blocked forever; a folder ended as
// "out of memory", exit 5).
TEST(ModelSecurity, FoldersFifosAndDevicesAreNotReadAsBuffers) {
    TempDir d;
    Gltf g;
    fs::create_directory(d.file("dir.bin"));
    expectRefused(g.writeGltf(d.file("dir.gltf"), "dir.bin"), "its buffer 'dir.bin' is a folder");
    expectToolRefuses(d.file("dir.gltf"), "is a folder", d);
    // /dev/zero, allowed as a folder: still not a regular file.
    expectRefused(g.writeGltf(d.file("zero.gltf"), "/dev/zero"), "its buffer '/dev/zero' is not a regular file", "/dev");
    ASSERT_EQ(mkfifo(d.file("pipe.bin").c_str(), 0600), 0);
    g.writeGltf(d.file("pipe.gltf"), "pipe.bin");
    // If the read blocks on the FIFO, a writer opened here releases it, so the test ends either way.
    auto f = std::async(std::launch::async, [&] { expectRefused(d.file("pipe.gltf"), "its buffer 'pipe.bin' is not a regular file"); });
    if (f.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
        ADD_FAILURE() << "reading a FIFO as a buffer blocked";
        const int w = ::open(d.file("pipe.bin").c_str(), O_WRONLY | O_NONBLOCK);
        if (w >= 0) ::close(w);
    }
    f.wait();
    // The model itself a FIFO: refused, not waited on.
    ASSERT_EQ(mkfifo(d.file("fifo.glb").c_str(), 0600), 0);
    expectRefused(d.file("fifo.glb"), "not a regular file");
    ASSERT_EQ(mkfifo(d.file("fifo.obj").c_str(), 0600), 0);
    expectRefused(d.file("fifo.obj"), "not a regular file");
}

// Item 6: an OBJ's MTL and its map_Kd read only beside the model, and only regular files ("map_Kd
// /dev/zero" ran 100 s to 8 GB).
TEST(ModelSecurity, ObjTexturesAndMaterialFilesOutsideTheFolderAreRefused) {
    TempDir d;
    fs::create_directory(d.file("model"));
    writePng(d.file("secret.png"), flatImage(4, 4, glm::vec3(0.5f)));
    writePng(d.file("model/ok.png"), flatImage(4, 4, glm::vec3(0.5f)));
    const std::string obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n";
    { std::ofstream(d.file("model/q.obj")) << obj; }
    auto mtl = [&](const std::string& map) { std::ofstream(d.file("model/m.mtl")) << "newmtl m\nKd 1 1 1\nmap_Kd " << map << "\n"; };
    mtl("ok.png");
    EXPECT_EQ(readModel(d.file("model/q.obj")).textures.size(), 1u);
    mtl("../secret.png");
    expectRefused(d.file("model/q.obj"), "its texture '../secret.png' is outside the model's folder");
    EXPECT_EQ(readModel(d.file("model/q.obj"), d.path).textures.size(), 1u);
    mtl(fs::canonical(d.file("secret.png")).string());
    expectRefused(d.file("model/q.obj"), "is outside the model's folder");
    mtl("/dev/zero");
    expectRefused(d.file("model/q.obj"), "its texture '/dev/zero' is outside the model's folder");
    expectToolRefuses(d.file("model/q.obj"), "/dev/zero", d);
    ASSERT_EQ(mkfifo(d.file("model/pipe.png").c_str(), 0600), 0);
    mtl("pipe.png");
    expectRefused(d.file("model/q.obj"), "its texture 'pipe.png' is not a regular file");
    // The material file itself, from outside: refused (Assimp alone only warns and reads it).
    { std::ofstream(d.file("outside.mtl")) << "newmtl m\nKd 1 0 0\n"; }
    { std::ofstream(d.file("model/r.obj")) << "mtllib ../outside.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n"; }
    expectRefused(d.file("model/r.obj"), "outside.mtl' is outside the model's folder");
    EXPECT_EQ(readModel(d.file("model/r.obj"), d.path).materials.size(), 1u);
}

// A texture an MTL names that the model's folder does not hold (the public spider.obj names five JPEGs,
// with Windows paths, and ships one): the material's own colour and one warning naming it, the run
// goes on. One outside the folder is still refused, and one that is there but will not decode is an
// error (Units.*'s broken.png).
TEST(ModelSecurity, AnMtlTextureMissingFromTheFolderIsTheMaterialsColourWithAWarning) {
    TempDir d;
    fs::create_directory(d.file("model"));
    fs::create_directory(d.file("out"));
    const std::string obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n";
    { std::ofstream(d.file("model/q.obj")) << obj; }
    auto mtl = [&](const std::string& map) { std::ofstream(d.file("model/m.mtl")) << "newmtl m\nKd 0.8 0.2 0.1\nmap_Kd " << map << "\n"; };
    mtl(".\\absent.png");
    const Model m = readModel(d.file("model/q.obj"));
    EXPECT_TRUE(m.textures.empty());
    ASSERT_FALSE(m.materials.empty());
    EXPECT_NEAR(m.materials[0].baseColor.r, 0.8f, 1e-6);
    EXPECT_NEAR(m.materials[0].baseColor.g, 0.2f, 1e-6);
    EXPECT_NEAR(m.materials[0].baseColor.b, 0.1f, 1e-6);
    ASSERT_EQ(m.warnings.size(), 1u);
    EXPECT_NE(m.warnings[0].find("its texture '.\\absent.png' is missing; its colour is used"), std::string::npos) << m.warnings[0];
    std::string err;
    EXPECT_EQ(runTool(d.file("model/q.obj") + " -o " + d.file("out") + " --roots 500 --no-vdb", &err), 0) << err;
    EXPECT_NE(err.find("felt: warning: "), std::string::npos) << err;
    EXPECT_NE(err.find("absent.png' is missing"), std::string::npos) << err;
    EXPECT_TRUE(fs::exists(d.file("out/q.glb")));
    // Outside the folder: refused, whether it exists or not.
    mtl("../nothere.png");
    expectRefused(d.file("model/q.obj"), "nothere.png");
}

// Item 7: a NaN or infinite vertex drops its triangles and is itself dropped, so that no NaN reaches
// the core's POSITION accessor (glTF, OBJ, PLY).
TEST(ModelSecurity, NonFiniteVerticesAreDroppedNotCarried) {
    TempDir d;
    // Assimp's OBJ gives each face its own vertices (6 here, 5 kept); glTF and PLY share them (3 kept).
    auto check = [](const Model& m, const std::string& what, size_t vertices) {
        EXPECT_EQ(m.triangles.size(), 1u) << what;
        EXPECT_EQ(m.positions.size(), vertices) << what;
        EXPECT_EQ(m.normals.size(), m.positions.size()) << what;
        for (const glm::vec3& p : m.positions) EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) << what;
        const size_t n = m.positions.size();
        for (const glm::uvec3& t : m.triangles) EXPECT_TRUE(t.x < n && t.y < n && t.z < n) << what;
        bool warned = false;
        for (const std::string& w : m.warnings) warned |= w.find("vertices with NaN") != std::string::npos;
        EXPECT_TRUE(warned) << what;
    };
    {
        // Vertex 1 NaN (first, so the kept ones are renumbered), then a whole triangle, indexed.
        const float nan = std::nanf("");
        Gltf g({0, nan, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0});
        g.accessor()["count"] = 4;
        const uint32_t idx[6] = {0, 1, 2, 1, 2, 3};
        const size_t at = g.bin.size();
        g.bin.append(reinterpret_cast<const char*>(idx), sizeof idx);
        g.doc["buffers"][0]["byteLength"] = g.bin.size();
        g.doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", at}, {"byteLength", sizeof idx}});
        g.doc["accessors"].push_back({{"bufferView", 1}, {"componentType", 5125}, {"count", 6}, {"type", "SCALAR"}});
        g.primitive()["indices"] = 1;
        check(readModel(g.writeGlb(d.file("nan.glb"))), "glb", 3);
        const Model m = readModel(d.file("nan.glb"));
        EXPECT_EQ(m.positions[0], glm::vec3(0, 0, 0));
        EXPECT_EQ(m.positions[2], glm::vec3(0, 1, 0));
    }
    { std::ofstream(d.file("nan.obj")) << "v 0 0 0\nv inf 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"; }
    check(readModel(d.file("nan.obj")), "obj", 5);
    {
        std::ofstream(d.file("nan.ply")) << "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                                            "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
                                            "0 0 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 3\n";
    }
    check(readModel(d.file("nan.ply")), "ply", 3);
    // Positions 3e38 and -3e38: an extent past a float, refused rather than felted as infinity.
    expectRefused(Gltf({-3e38f, 0, 0, -3e38f, 1, 0, -3e38f, 0, 1, 3e38f, 0, 0, 3e38f, 1, 0, 3e38f, 0, 1}).writeGlb(d.file("huge.glb")),
                  "spans more than a 32-bit float");
}

// Item 7: a baseColorFactor of 1e39 (a float's infinity) or below 0 is clamped to glTF's [0, 1] on
// read, and the output's JSON holds no "inf".
TEST(ModelSecurity, MaterialFactorsPastTheirRangeAreClamped) {
    TempDir d;
    Gltf g;
    g.material("[1e39, -5, 0.25, 1e308]");
    const Model m = readModel(g.writeGlb(d.file("inf.glb")));
    ASSERT_EQ(m.materials.size(), 1u);
    EXPECT_EQ(m.materials[0].baseColor, glm::vec4(1.0f, 0.0f, 0.25f, 1.0f));
    bool warned = false;
    for (const std::string& w : m.warnings) warned |= w.find("baseColorFactor") != std::string::npos;
    EXPECT_TRUE(warned);
    // An MTL's Kd of 1e39 (Assimp reads it as a float infinity): clamped the same.
    { std::ofstream(d.file("k.obj")) << "mtllib k.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl k\nf 1 2 3\n"; }
    { std::ofstream(d.file("k.mtl")) << "newmtl k\nKd 1e39 0.5 -2\n"; }
    const Model k = readModel(d.file("k.obj"));
    for (int c = 0; c < 4; ++c) EXPECT_TRUE(k.materials[0].baseColor[c] >= 0.0f && k.materials[0].baseColor[c] <= 1.0f) << c;
    // Through the felt binary: the .glb's JSON is JSON (no inf, no nan).
    std::string err;
    ASSERT_EQ(runTool("'" + d.file("inf.glb") + "' -o '" + d.file("o") + "' -q --roots 200 --no-vdb --no-preview --undirected 1 --directed 0", &err), 0) << err;
    const std::string out = readFile(d.file("o/inf.glb"));
    ASSERT_GT(out.size(), 20u);
    uint32_t jlen = 0;
    std::memcpy(&jlen, out.data() + 12, 4);
    const json j = json::parse(out.substr(20, jlen), nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << "the output's glTF JSON does not parse (an inf or nan in it?)";
    size_t factors = 0;
    for (const json& mat : j["materials"])
        if (mat.contains("pbrMetallicRoughness") && mat["pbrMetallicRoughness"].contains("baseColorFactor"))
            for (const json& v : mat["pbrMetallicRoughness"]["baseColorFactor"]) {
                EXPECT_TRUE(v.is_number() && v.get<double>() >= 0.0 && v.get<double>() <= 1.0) << v.dump();
                ++factors;
            }
    EXPECT_GT(factors, 0u);
}
