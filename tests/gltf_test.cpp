// glTF export: every mode is read back by an independent reader (tinygltf for plain glTF, Draco's and
// meshopt's own decoders for the compressed payloads) and compared with the source fibers.
#include "test_util.h"

#include <draco/compression/decode.h>
#include <gtest/gtest.h>
#include <meshoptimizer.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>

namespace felt {
namespace {

// ---- A minimal JSON reader (tinygltf cannot load meshopt's data-less fallback buffer). ---------------
struct Json {
    enum Kind { Null, Bool, Number, String, Array, Object } kind = Null;
    bool b = false;
    double n = 0;
    std::string s;
    std::vector<Json> a;
    std::map<std::string, Json> o;
    bool has(const std::string& k) const { return kind == Object && o.count(k); }
    const Json& operator[](const std::string& k) const {
        static const Json none;
        auto it = o.find(k);
        return it == o.end() ? none : it->second;
    }
    const Json& operator[](size_t i) const { return a.at(i); }
    size_t size() const { return kind == Array ? a.size() : o.size(); }
    size_t u() const { return size_t(n); }
};

struct JsonParser {
    const std::string& t;
    size_t i = 0;
    void ws() { while (i < t.size() && std::isspace(static_cast<unsigned char>(t[i]))) ++i; }
    Json value() {
        ws();
        Json j;
        if (t[i] == '{') {
            j.kind = Json::Object;
            ++i;
            ws();
            if (t[i] == '}') { ++i; return j; }
            for (;;) {
                ws();
                std::string k = value().s;
                ws();
                ++i;  // ':'
                j.o[k] = value();
                ws();
                if (t[i++] == '}') return j;
            }
        }
        if (t[i] == '[') {
            j.kind = Json::Array;
            ++i;
            ws();
            if (t[i] == ']') { ++i; return j; }
            for (;;) {
                j.a.push_back(value());
                ws();
                if (t[i++] == ']') return j;
            }
        }
        if (t[i] == '"') {
            j.kind = Json::String;
            for (++i; t[i] != '"'; ++i) {
                if (t[i] == '\\') ++i;
                j.s += t[i];
            }
            ++i;
            return j;
        }
        if (t.compare(i, 4, "true") == 0) { j.kind = Json::Bool; j.b = true; i += 4; return j; }
        if (t.compare(i, 5, "false") == 0) { j.kind = Json::Bool; i += 5; return j; }
        if (t.compare(i, 4, "null") == 0) { i += 4; return j; }
        j.kind = Json::Number;
        size_t used = 0;
        j.n = std::stod(t.substr(i, 40), &used);
        i += used;
        return j;
    }
};

struct Glb {
    Json json;
    std::string bin;
    size_t fileBytes = 0;
};

Glb readGlb(const std::string& path) {
    const std::string f = test::readFile(path);
    Glb g;
    g.fileBytes = f.size();
    uint32_t h[5];
    EXPECT_GE(f.size(), 20u);
    std::memcpy(h, f.data(), 20);
    EXPECT_EQ(h[0], 0x46546C67u);
    EXPECT_EQ(h[1], 2u);
    EXPECT_EQ(h[2], f.size());
    EXPECT_EQ(h[4], 0x4E4F534Au);
    EXPECT_EQ(h[3] % 4, 0u);
    const std::string js = f.substr(20, h[3]);
    JsonParser p{js};
    g.json = p.value();
    const size_t at = 20 + h[3];
    if (at < f.size()) {
        uint32_t c[2];
        std::memcpy(c, f.data() + at, 8);
        EXPECT_EQ(c[1], 0x004E4942u);
        EXPECT_EQ(at + 8 + c[0], f.size());
        EXPECT_EQ(c[0] % 4, 0u);
        g.bin = f.substr(at + 8, c[0]);
    }
    return g;
}

// ---- The source, and what the exporter should have written for it. ---------------------------------
struct Source {
    FiberSet fibers;
    LitFibers lit;
};

Source makeSource(int size, int undirected, int directed) {
    Settings s = test::smallSettings();
    s.fibers.undirectedLayers = undirected;
    s.fibers.directedLayers = directed;
    test::Felt f = test::feltOf(test::photoLike(size, size), s, 7);
    return {std::move(f.fibers), std::move(f.lit)};
}

uint8_t unorm8(float v) { return uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); }

// Layer L as the exporter's contract describes it (lines): vertices [v0, v1) of the FiberSet in order,
// segment (v, v+1) within each fiber.
struct Expected {
    std::vector<glm::vec3> pos;
    std::vector<std::array<uint8_t, 4>> rgba;
    std::vector<uint32_t> idx;
    int mode = 1;
};

Expected expectedLayer(const Source& src, size_t L, bool ribbons) {
    const FiberSet& f = src.fibers;
    Expected e;
    const uint32_t fb = f.layerStart[L], fe = f.layerStart[L + 1], v0 = f.fiberStart[fb];
    for (uint32_t fi = fb; fi < fe; ++fi) {
        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) {
            const glm::vec4 c = src.lit.rgba(src.fibers, v, fi, L);
            const std::array<uint8_t, 4> rgba = {unorm8(c.r), unorm8(c.g), unorm8(c.b), unorm8(c.a)};
            const int copies = ribbons ? 2 : 1;
            for (int k = 0; k < copies; ++k) {
                e.pos.push_back(f.positions[v]);  // ribbons: the centre line, checked separately
                e.rgba.push_back(rgba);
            }
            if (v + 1 < f.fiberStart[fi + 1]) {
                const uint32_t l = v - v0;
                if (ribbons) {
                    const uint32_t o = 2 * l;
                    for (uint32_t t : {o, o + 2, o + 1, o + 1, o + 2, o + 3}) e.idx.push_back(t);
                } else {
                    e.idx.push_back(l);
                    e.idx.push_back(l + 1);
                }
            }
        }
    }
    e.mode = ribbons ? 4 : 1;
    return e;
}

const char* bufferViewBytes(const Glb& g, size_t view) {
    const Json& bv = g.json["bufferViews"][view];
    EXPECT_EQ(bv["buffer"].u(), 0u);
    EXPECT_LE(bv["byteOffset"].u() + bv["byteLength"].u(), g.bin.size());
    return g.bin.data() + bv["byteOffset"].u();
}

// Decodes a primitive's KHR_draco_mesh_compression buffer with Draco's own decoder; null (and *err the
// decoder's message) when it fails.
std::unique_ptr<draco::Mesh> decodeDraco(const Glb& g, const Json& ext, std::string* err) {
    draco::DecoderBuffer db;
    db.Init(bufferViewBytes(g, ext["bufferView"].u()), g.json["bufferViews"][ext["bufferView"].u()]["byteLength"].u());
    draco::Decoder dec;
    auto res = dec.DecodeMeshFromBuffer(&db);
    if (!res.ok()) {
        *err = res.status().error_msg();
        return nullptr;
    }
    return std::move(res).value();
}

// The decoded attribute a primitive's KHR_draco_mesh_compression extension maps `name` to (null: none).
const draco::PointAttribute* dracoAttribute(const draco::Mesh& mesh, const Json& ext, const char* name) {
    return mesh.GetAttributeByUniqueId(uint32_t(ext["attributes"][name].u()));
}

// The primitives layer L is cut into: its fibers in order, a new primitive wherever the next fiber would
// take the current one past maxVertices fibre vertices (ExportSettings::chunkVertices).
size_t expectedChunks(const FiberSet& f, size_t L, size_t maxVertices) {
    size_t chunks = 0, inChunk = 0;
    for (uint32_t fi = f.layerStart[L]; fi < f.layerStart[L + 1]; ++fi) {
        const size_t n = f.fiberStart[fi + 1] - f.fiberStart[fi];
        if (chunks == 0 || inChunk + n > maxVertices) { ++chunks; inChunk = 0; }
        inChunk += n;
    }
    return chunks;
}

// Checks the structure every mode shares; returns the layer index of each layer node.
// colors: the COLOR_0 encoding the file must have (ExportSettings::colors as resolved for its compression).
// alphaInMaterial (Draco ribbons): each layer's material has its strand opacity as alpha, COLOR_0 is RGB.
std::vector<size_t> checkCommon(const Glb& g, const Source& src, const GlbStats& st, size_t chunkVertices,
                                ColorFormat colors = ColorFormat::U8, bool alphaInMaterial = false,
                                const std::vector<float>* opacity = nullptr) {
    const Json& j = g.json;
    EXPECT_EQ(j["asset"]["version"].s, "2.0");
    EXPECT_EQ(j["asset"]["generator"].s, std::string("felt ") + kVersion);
    EXPECT_EQ(st.bytes, g.fileBytes);
    const Json& mat = j["materials"][0];
    EXPECT_EQ(mat["alphaMode"].s, "BLEND");
    EXPECT_TRUE(mat["doubleSided"].b);
    EXPECT_TRUE(mat["extensions"].has("KHR_materials_unlit"));
    // The scene's root lists the layer nodes bottom to top, each naming its layer and kind.
    const Json& root = j["nodes"][j["scenes"][0]["nodes"][0].u()];
    std::vector<size_t> layers;
    size_t vertices = 0, indices = 0, primitives = 0;
    EXPECT_EQ(root["children"].size(), src.fibers.layerCount());
    for (size_t c = 0; c < root["children"].size(); ++c) {
        const Json& node = j["nodes"][root["children"][c].u()];
        const size_t L = node["extras"]["layer"].u();
        layers.push_back(L);
        if (c) {
            EXPECT_GT(L, layers[c - 1]);
        }
        char name[64];
        std::snprintf(name, sizeof name, "layer %02zu %s", L, kindName(src.fibers.layerKind[L]));
        EXPECT_EQ(node["name"].s, name);
        const Json& prims = j["meshes"][node["mesh"].u()]["primitives"];
        EXPECT_EQ(prims.size(), expectedChunks(src.fibers, L, chunkVertices)) << node["name"].s;
        primitives += prims.size();
        for (const Json& p : prims.a) {
            if (alphaInMaterial) {
                const Json& m = j["materials"][p["material"].u()];
                EXPECT_EQ(float(m["pbrMetallicRoughness"]["baseColorFactor"][3].n), (opacity ? *opacity : src.lit.layerOpacity)[L]) << name;
                EXPECT_EQ(m["alphaMode"].s, "BLEND");
            } else {
                EXPECT_EQ(p["material"].u(), 0u);
            }
            vertices += j["accessors"][p["attributes"]["POSITION"].u()]["count"].u();
            indices += j["accessors"][p["indices"].u()]["count"].u();
            const Json& col = j["accessors"][p["attributes"]["COLOR_0"].u()];
            EXPECT_EQ(col["componentType"].u(), colors == ColorFormat::U8 ? 5121u : colors == ColorFormat::U16 ? 5123u : 5126u);
            EXPECT_EQ(col["normalized"].b, colors != ColorFormat::Float);
            EXPECT_EQ(col["type"].s, alphaInMaterial ? "VEC3" : "VEC4");
        }
    }
    EXPECT_EQ(st.primitives, primitives);
    EXPECT_EQ(st.vertices, vertices);
    EXPECT_EQ(st.indices, indices);
    return layers;
}

// Writes src with e to path, reads the file back and checks what every mode shares.
struct Written {
    GlbStats st;
    Glb g;
    std::vector<size_t> layers;  // checkCommon's: the layer of each primitive
};
Written writeAndRead(const Source& src, const ExportSettings& e, const std::string& path,
                     const std::string& sourceName = "photo.png") {
    Written w;
    w.st = writeGlb(path, src.fibers, src.lit, e, sourceName);
    w.g = readGlb(path);
    w.layers = checkCommon(w.g, src, w.st, e.chunkVertices, resolvedColors(e.colors, e.compress),
                           e.compress == Compression::Draco && e.geometry == Geometry::Ribbons && src.lit.alpha.empty());
    return w;
}

uint32_t readIndex(const char* p, int type, size_t i) {
    if (type == 5123) { uint16_t v; std::memcpy(&v, p + 2 * i, 2); return v; }
    uint32_t v;
    std::memcpy(&v, p + 4 * i, 4);
    return v;
}

// The quantisation step of the shared grid: the longest extent of the written geometry over 2^bits - 1.
double gridStep(const BigArray<glm::vec3>& all, int bits) {
    glm::vec3 lo(FLT_MAX), hi(-FLT_MAX);
    for (const glm::vec3& p : all) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
    const glm::vec3 e = hi - lo;
    return double(std::max({e.x, e.y, e.z})) / double((1 << bits) - 1);
}

// ---- Tests ----------------------------------------------------------------------------------------

class GltfTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        small = new Source(makeSource(20, 2, 1));   // < 65536 vertices per layer: 16-bit indices
        large = new Source(makeSource(80, 1, 1));   // 70400 vertices per layer: 32-bit indices
    }
    static void TearDownTestSuite() { delete small; delete large; }
    static Source* small;
    static Source* large;
    test::TempDir dir;
};
Source* GltfTest::small = nullptr;
Source* GltfTest::large = nullptr;

TEST_F(GltfTest, NoneReadsBackWithTinygltfExactly) {
    for (const Source* src : {small, large}) {
        ExportSettings e;
        e.compress = Compression::None;
        e.colors = ColorFormat::U8;  // the byte layout (the default for none is float: NoneWideColours...)
        const std::string path = dir.file("none.glb");
        const auto [st, g, layers] = writeAndRead(*src, e, path, "photo \"q\".png");
        EXPECT_EQ(g.json["asset"]["extras"]["source"].s, "photo \"q\".png");
        EXPECT_FALSE(g.json.has("extensionsRequired"));

        tinygltf::Model m;
        tinygltf::TinyGLTF loader;
        std::string err, warn;
        ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
        ASSERT_EQ(m.meshes.size(), layers.size());
        size_t vertices = 0;
        for (size_t i = 0; i < layers.size(); ++i) {
            const Expected ex = expectedLayer(*src, layers[i], false);
            const tinygltf::Primitive& p = m.meshes[i].primitives.at(0);
            EXPECT_EQ(p.mode, TINYGLTF_MODE_LINE);
            auto data = [&](int acc) {
                const tinygltf::Accessor& a = m.accessors[acc];
                const tinygltf::BufferView& bv = m.bufferViews[a.bufferView];
                return m.buffers[bv.buffer].data.data() + bv.byteOffset + a.byteOffset;
            };
            const tinygltf::Accessor& pa = m.accessors[p.attributes.at("POSITION")];
            const tinygltf::Accessor& ca = m.accessors[p.attributes.at("COLOR_0")];
            const tinygltf::Accessor& ia = m.accessors[p.indices];
            ASSERT_EQ(pa.count, ex.pos.size());
            ASSERT_EQ(ca.count, ex.pos.size());
            ASSERT_EQ(ia.count, ex.idx.size());
            EXPECT_EQ(pa.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
            EXPECT_EQ(ia.componentType, ex.pos.size() <= 65535 ? TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT : TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
            EXPECT_EQ(std::memcmp(data(p.attributes.at("POSITION")), ex.pos.data(), ex.pos.size() * 12), 0);
            EXPECT_EQ(std::memcmp(data(p.attributes.at("COLOR_0")), ex.rgba.data(), ex.rgba.size() * 4), 0);
            const char* ip = reinterpret_cast<const char*>(data(p.indices));
            size_t bad = 0;
            for (size_t k = 0; k < ex.idx.size(); ++k) bad += readIndex(ip, ia.componentType, k) != ex.idx[k];
            EXPECT_EQ(bad, 0u);
            // min/max are exactly the data's (glTF requires them for POSITION).
            for (int k = 0; k < 3; ++k) {
                float lo = FLT_MAX, hi = -FLT_MAX;
                for (const glm::vec3& q : ex.pos) { lo = std::min(lo, q[k]); hi = std::max(hi, q[k]); }
                EXPECT_EQ(pa.minValues.at(k), double(lo));
                EXPECT_EQ(pa.maxValues.at(k), double(hi));
            }
            vertices += pa.count;
        }
        EXPECT_EQ(vertices, src->fibers.vertexCount());
    }
}

TEST_F(GltfTest, DracoDecodesBackWithinHalfAStep) {
    for (const Source* src : {small, large}) {
        for (int bits : {14, 8}) {
            ExportSettings e;
            e.compress = Compression::Draco;
            e.positionBits = bits;
            const std::string path = dir.file("draco.glb");
            const auto [st, g, layers] = writeAndRead(*src, e, path);
            const Json& j = g.json;
            EXPECT_EQ(j["extensionsRequired"][0].s, "KHR_draco_mesh_compression");
            const double halfStep = 0.5 * gridStep(src->fibers.positions, bits);
            for (size_t i = 0; i < layers.size(); ++i) {
                const Expected ex = expectedLayer(*src, layers[i], false);
                const Json& p = j["meshes"][i]["primitives"][0];
                EXPECT_EQ(p["mode"].u(), 1u);
                const Json& ext = p["extensions"]["KHR_draco_mesh_compression"];
                std::string err;
                std::unique_ptr<draco::Mesh> mesh = decodeDraco(g, ext, &err);
                ASSERT_TRUE(mesh) << err;
                const Json& pa = j["accessors"][p["attributes"]["POSITION"].u()];
                const Json& ca = j["accessors"][p["attributes"]["COLOR_0"].u()];
                const Json& ia = j["accessors"][p["indices"].u()];
                EXPECT_FALSE(pa.has("bufferView"));
                EXPECT_FALSE(ia.has("bufferView"));
                // Accessor counts describe the decoded data.
                ASSERT_EQ(mesh->num_points(), ex.pos.size());
                EXPECT_EQ(pa["count"].u(), mesh->num_points());
                EXPECT_EQ(ca["count"].u(), mesh->num_points());
                EXPECT_EQ(ia["count"].u(), 3 * size_t(mesh->num_faces()));
                // Faces are the LINES list three at a time, padded with zero-length segments.
                ASSERT_EQ(3 * size_t(mesh->num_faces()), ex.idx.size() + 2 * (ex.idx.size() % 3));
                size_t badIdx = 0;
                for (uint32_t t = 0; t < mesh->num_faces(); ++t)
                    for (int c = 0; c < 3; ++c) {
                        const size_t k = 3 * size_t(t) + c;
                        badIdx += mesh->face(draco::FaceIndex(t))[c].value() != (k < ex.idx.size() ? ex.idx[k] : 0u);
                    }
                EXPECT_EQ(badIdx, 0u);
                const draco::PointAttribute* dp = dracoAttribute(*mesh, ext, "POSITION");
                const draco::PointAttribute* dc = dracoAttribute(*mesh, ext, "COLOR_0");
                ASSERT_TRUE(dp && dc);
                ASSERT_EQ(dc->data_type(), draco::DT_UINT8);
                double worst = 0;
                size_t badCol = 0;
                float lo[3] = {FLT_MAX, FLT_MAX, FLT_MAX}, hi[3] = {-FLT_MAX, -FLT_MAX, -FLT_MAX};
                for (uint32_t v = 0; v < mesh->num_points(); ++v) {
                    float q[3];
                    uint8_t c[4];
                    dp->GetMappedValue(draco::PointIndex(v), q);
                    dc->GetMappedValue(draco::PointIndex(v), c);
                    for (int k = 0; k < 3; ++k) {
                        worst = std::max(worst, std::fabs(double(q[k]) - double(ex.pos[v][k])));
                        lo[k] = std::min(lo[k], q[k]);
                        hi[k] = std::max(hi[k], q[k]);
                    }
                    badCol += std::memcmp(c, ex.rgba[v].data(), 4) != 0;
                }
                // Half a step of the grid, plus float rounding of the dequantised value (~1e-8 m here).
                EXPECT_LE(worst, halfStep * (1 + 1e-5) + 1e-7) << "bits " << bits;
                EXPECT_EQ(badCol, 0u);  // colours are lossless
                for (int k = 0; k < 3; ++k) {
                    EXPECT_EQ(pa["min"][k].n, double(lo[k]));
                    EXPECT_EQ(pa["max"][k].n, double(hi[k]));
                }
            }
        }
    }
}

TEST_F(GltfTest, MeshoptDecodesBackToTheQuantisedSource) {
    for (const Source* src : {small, large}) {
        ExportSettings e;
        e.compress = Compression::Meshopt;
        const std::string path = dir.file("meshopt.glb");
        const auto [st, g, layers] = writeAndRead(*src, e, path);
        const Json& j = g.json;
        ASSERT_EQ(j["extensionsRequired"].size(), 2u);
        EXPECT_EQ(j["extensionsRequired"][0].s, "EXT_meshopt_compression");
        EXPECT_EQ(j["extensionsRequired"][1].s, "KHR_mesh_quantization");
        const Json& fb = j["buffers"][1];
        EXPECT_FALSE(fb.has("uri"));
        EXPECT_TRUE(fb["extensions"]["EXT_meshopt_compression"]["fallback"].b);
        const double step = gridStep(src->fibers.positions, e.positionBits);
        const Json& root = j["nodes"][j["scenes"][0]["nodes"][0].u()];
        for (size_t i = 0; i < layers.size(); ++i) {
            const Expected ex = expectedLayer(*src, layers[i], false);
            const Json& node = j["nodes"][root["children"][i].u()];
            const Json& p = j["meshes"][node["mesh"].u()]["primitives"][0];
            // Decodes the bufferView behind an accessor into its uncompressed layout.
            auto decode = [&](const Json& acc, size_t& stride) {
                const Json& bv = j["bufferViews"][acc["bufferView"].u()];
                EXPECT_EQ(bv["buffer"].u(), 1u);
                const Json& mx = bv["extensions"]["EXT_meshopt_compression"];
                stride = mx["byteStride"].u();
                const size_t count = mx["count"].u();
                EXPECT_EQ(count, acc["count"].u());
                EXPECT_EQ(bv["byteLength"].u(), count * stride);
                std::vector<uint8_t> out(count * stride);
                const auto* in = reinterpret_cast<const unsigned char*>(g.bin.data() + mx["byteOffset"].u());
                const int rc = mx["mode"].s == "INDICES"
                                   ? meshopt_decodeIndexSequence(out.data(), count, stride, in, mx["byteLength"].u())
                                   : meshopt_decodeVertexBuffer(out.data(), count, stride, in, mx["byteLength"].u());
                EXPECT_EQ(rc, 0) << mx["mode"].s;
                // The stream's header byte: EXT_meshopt_compression asks 0xd1 of INDICES (codec version 1)
                // and 0xa0 of ATTRIBUTES.
                EXPECT_EQ(int(in[0]), mx["mode"].s == "INDICES" ? 0xd1 : 0xa0) << mx["mode"].s;
                return out;
            };
            const Json& pa = j["accessors"][p["attributes"]["POSITION"].u()];
            const Json& ia = j["accessors"][p["indices"].u()];
            EXPECT_EQ(pa["componentType"].u(), 5123u);  // KHR_mesh_quantization: unsigned short
            EXPECT_EQ(j["bufferViews"][ia["bufferView"].u()]["extensions"]["EXT_meshopt_compression"]["mode"].s, "INDICES");
            size_t ps, cs, is;
            const std::vector<uint8_t> pos = decode(pa, ps), col = decode(j["accessors"][p["attributes"]["COLOR_0"].u()], cs),
                                       idx = decode(ia, is);
            ASSERT_EQ(pa["count"].u(), ex.pos.size());
            ASSERT_EQ(ia["count"].u(), ex.idx.size());
            EXPECT_EQ(ps, 8u);
            EXPECT_EQ(cs, 4u);
            // The node's transform maps the integers back to metres; the integers are the source on that
            // grid, exactly, and the dequantised positions lie within half a step of the source.
            const double scale = node["scale"][0].n;
            EXPECT_NEAR(scale, step, step * 1e-5);
            EXPECT_EQ(node["scale"][1].n, scale);
            EXPECT_EQ(node["scale"][2].n, scale);
            size_t badQ = 0, badCol = 0, badIdx = 0;
            double worst = 0;
            int lo[3] = {1 << 30, 1 << 30, 1 << 30}, hi[3] = {-1, -1, -1};
            for (size_t v = 0; v < ex.pos.size(); ++v) {
                uint16_t q[4];
                std::memcpy(q, pos.data() + 8 * v, 8);
                for (int k = 0; k < 3; ++k) {
                    const double t = node["translation"][k].n;
                    const long want = std::lround((double(ex.pos[v][k]) - t) / scale);
                    badQ += q[k] != want;
                    worst = std::max(worst, std::fabs(t + q[k] * scale - double(ex.pos[v][k])));
                    lo[k] = std::min(lo[k], int(q[k]));
                    hi[k] = std::max(hi[k], int(q[k]));
                    EXPECT_LT(q[k], 1 << e.positionBits);
                }
                badCol += std::memcmp(col.data() + 4 * v, ex.rgba[v].data(), 4) != 0;
            }
            for (size_t k = 0; k < ex.idx.size(); ++k) badIdx += readIndex(reinterpret_cast<const char*>(idx.data()), int(ia["componentType"].u()), k) != ex.idx[k];
            EXPECT_EQ(is, ia["componentType"].u() == 5123u ? 2u : 4u);
            EXPECT_EQ(badQ, 0u);
            EXPECT_EQ(badCol, 0u);
            EXPECT_EQ(badIdx, 0u);
            EXPECT_LE(worst, 0.5 * scale * (1 + 1e-6));
            for (int k = 0; k < 3; ++k) {
                EXPECT_EQ(pa["min"][k].n, lo[k]);
                EXPECT_EQ(pa["max"][k].n, hi[k]);
            }
        }
    }
}

// Ribbons: each vertex becomes a pair straddling the strand, ribbonWidth output pixels apart in the XY
// plane at the strand's depth, two counter-clockwise triangles (seen from +Z) per segment.
// --colors u16 and float (float is what --compress none writes by default): COLOR_0 holds the lit colour
// itself, clamped to [0, 1] (float: exactly; u16: rounded to 1/65535), for lines and ribbons, plain and
// meshopt; Draco keeps bytes whatever is asked.
TEST_F(GltfTest, NoneAndMeshoptWideColoursAreTheLitColours) {
    const Source& src = *small;
    EXPECT_EQ(resolvedColors(ColorFormat::Auto, Compression::None), ColorFormat::Float);
    EXPECT_EQ(resolvedColors(ColorFormat::Auto, Compression::Meshopt), ColorFormat::U8);
    EXPECT_EQ(resolvedColors(ColorFormat::Float, Compression::Draco), ColorFormat::U8);
    for (ColorFormat cf : {ColorFormat::Auto, ColorFormat::U16, ColorFormat::Float})
        for (Compression c : {Compression::None, Compression::Meshopt})
            for (Geometry geo : {Geometry::Lines, Geometry::Ribbons}) {
                ExportSettings e;
                e.compress = c;
                e.geometry = geo;
                e.colors = cf;
                const ColorFormat want = resolvedColors(cf, c);
                if (want == ColorFormat::U8) continue;  // the byte paths: the tests above
                const std::string path = dir.file("wide.glb");
                const auto [st, g, layers] = writeAndRead(src, e, path);
                tinygltf::Model m;
                tinygltf::TinyGLTF loader;
                std::string err, warn;
                if (c == Compression::None) {
                    ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
                }
                const size_t stride = want == ColorFormat::U16 ? 8 : 16;
                for (size_t i = 0; i < layers.size(); ++i) {
                    const size_t L = layers[i];
                    const uint32_t fb = src.fibers.layerStart[L], fe = src.fibers.layerStart[L + 1];
                    const uint32_t v0 = src.fibers.fiberStart[fb], v1 = src.fibers.fiberStart[fe];
                    const int copies = geo == Geometry::Ribbons ? 2 : 1;
                    std::vector<uint8_t> bytes;
                    if (c == Compression::None) {
                        const tinygltf::Accessor& ca = m.accessors[size_t(m.meshes[i].primitives.at(0).attributes.at("COLOR_0"))];
                        const tinygltf::BufferView& bv = m.bufferViews[size_t(ca.bufferView)];
                        ASSERT_EQ(ca.count, size_t(v1 - v0) * copies);
                        ASSERT_EQ(bv.byteStride, stride);
                        const uint8_t* d = m.buffers[0].data.data() + bv.byteOffset + ca.byteOffset;
                        bytes.assign(d, d + ca.count * stride);
                    } else {
                        const Json& j = g.json;
                        const Json& view = j["bufferViews"][j["accessors"][j["meshes"][i]["primitives"][0]["attributes"]["COLOR_0"].u()]["bufferView"].u()];
                        const Json& mx = view["extensions"]["EXT_meshopt_compression"];
                        ASSERT_EQ(mx["byteStride"].u(), stride);
                        bytes.resize(mx["count"].u() * stride);
                        ASSERT_EQ(meshopt_decodeVertexBuffer(bytes.data(), mx["count"].u(), stride,
                                                             reinterpret_cast<const unsigned char*>(g.bin.data()) + mx["byteOffset"].u(),
                                                             mx["byteLength"].u()), 0);
                    }
                    size_t bad = 0;
                    for (uint32_t v = v0, fi = fb; v < v1; ++v)
                        for (int k = 0; k < copies; ++k) {
                            while (v >= src.fibers.fiberStart[fi + 1]) ++fi;
                            const glm::vec4 c4 = glm::clamp(src.lit.rgba(src.fibers, v, fi, L), 0.0f, 1.0f);
                            const uint8_t* d = bytes.data() + (size_t(v - v0) * copies + k) * stride;
                            for (int ch = 0; ch < 4; ++ch) {
                                if (want == ColorFormat::Float) {
                                    float f;
                                    std::memcpy(&f, d + 4 * ch, 4);
                                    bad += f != c4[ch];
                                } else {
                                    uint16_t q;
                                    std::memcpy(&q, d + 2 * ch, 2);
                                    bad += q != uint16_t(std::lround(c4[ch] * 65535.0f));
                                }
                            }
                        }
                    EXPECT_EQ(bad, 0u) << "layer " << L;
                }
            }
}

TEST_F(GltfTest, RibbonsStraddleTheStrandAndFacePlusZ) {
    const Source& src = *small;
    ExportSettings e;
    e.compress = Compression::None;
    e.colors = ColorFormat::U8;
    e.geometry = Geometry::Ribbons;
    e.ribbonWidth = 0.8f;
    const std::string path = dir.file("ribbons.glb");
    const auto [st, g, layers] = writeAndRead(src, e, path);
    EXPECT_EQ(st.vertices, 2 * src.fibers.vertexCount());
    EXPECT_EQ(st.indices, 6 * src.fibers.segmentCount());
    const double width = double(e.ribbonWidth) * src.fibers.pitch;
    const Json& j = g.json;
    for (size_t i = 0; i < layers.size(); ++i) {
        const Expected ex = expectedLayer(src, layers[i], true);
        const Json& p = j["meshes"][i]["primitives"][0];
        EXPECT_EQ(p["mode"].u(), 4u);
        const Json& pa = j["accessors"][p["attributes"]["POSITION"].u()];
        const Json& ia = j["accessors"][p["indices"].u()];
        ASSERT_EQ(pa["count"].u(), ex.pos.size());
        ASSERT_EQ(ia["count"].u(), ex.idx.size());
        const float* pos = reinterpret_cast<const float*>(bufferViewBytes(g, pa["bufferView"].u()));
        const char* ip = bufferViewBytes(g, ia["bufferView"].u());
        size_t badCentre = 0, badWidth = 0, badIdx = 0, clockwise = 0;
        for (size_t v = 0; v < ex.pos.size(); v += 2) {
            const glm::vec3 a(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]), b(pos[3 * v + 3], pos[3 * v + 4], pos[3 * v + 5]);
            badCentre += glm::length(0.5f * (a + b) - ex.pos[v]) > 1e-6f;
            badWidth += std::fabs(glm::length(b - a) - width) > 1e-3 * width || a.z != b.z;
        }
        for (size_t k = 0; k < ex.idx.size(); ++k) badIdx += readIndex(ip, int(ia["componentType"].u()), k) != ex.idx[k];
        // A quad can fold (harmless: the material is double-sided) where the strand's XY projection is
        // shorter than the ribbon is wide, or zigzags across the segment. Where the segment is at least a
        // width long and both ends' sides stand within 60 degrees of square to it, it must not.
        size_t folded = 0;
        for (size_t t = 0; t < ex.idx.size(); t += 3) {
            auto P = [&](uint32_t v) { return glm::vec2(pos[3 * v], pos[3 * v + 1]); };
            auto cross2 = [](glm::vec2 x, glm::vec2 y) { return x.x * y.y - x.y * y.x; };
            const bool cw = cross2(P(ex.idx[t + 1]) - P(ex.idx[t]), P(ex.idx[t + 2]) - P(ex.idx[t])) < 0.0f;
            const uint32_t s0 = ex.idx[t] & ~1u, s1 = s0 + 2;  // the segment's two vertex pairs
            const glm::vec2 d = 0.5f * (P(s1) + P(s1 + 1) - P(s0) - P(s0 + 1));
            const glm::vec2 side0 = glm::normalize(P(s0 + 1) - P(s0)), side1 = glm::normalize(P(s1 + 1) - P(s1));
            const bool square = glm::length(d) >= width && cross2(glm::normalize(d), side0) > 0.5f &&
                                cross2(glm::normalize(d), side1) > 0.5f;
            clockwise += cw && square;
            folded += cw;
        }
        EXPECT_LE(folded, ex.idx.size() / 3 / 100);
        EXPECT_EQ(badCentre, 0u);
        EXPECT_EQ(badWidth, 0u);
        EXPECT_EQ(badIdx, 0u);
        EXPECT_EQ(clockwise, 0u);
    }

    // Draco ribbons (spec-conformant TRIANGLES) decode back too. At 8 bits their regular connectivity
    // compresses below the 3 bytes per face that Draco's sequential decoder insists on: the exporter pads.
    e.compress = Compression::Draco;
    e.positionBits = 8;
    const GlbStats sd = writeGlb(path, src.fibers, src.lit, e, "photo.png");
    EXPECT_EQ(sd.vertices, st.vertices);
    EXPECT_EQ(sd.indices, st.indices);
    const Glb d = readGlb(path);
    for (size_t i = 0; i < layers.size(); ++i) {
        const Json& p = d.json["meshes"][i]["primitives"][0];
        EXPECT_EQ(p["mode"].u(), 4u);
        const Json& ext = p["extensions"]["KHR_draco_mesh_compression"];
        std::string err;
        const std::unique_ptr<draco::Mesh> mesh = decodeDraco(d, ext, &err);
        ASSERT_TRUE(mesh) << err;
        EXPECT_GE(d.json["bufferViews"][ext["bufferView"].u()]["byteLength"].u(), 3 * size_t(mesh->num_faces()));
        EXPECT_EQ(mesh->num_points(), d.json["accessors"][p["attributes"]["POSITION"].u()]["count"].u());
        EXPECT_EQ(3 * size_t(mesh->num_faces()), d.json["accessors"][p["indices"].u()]["count"].u());
    }
}

// Draco ribbons: Babylon.js (9.28) never turns on hasVertexAlpha for a Draco-decoded mesh, so their strand
// alpha is in the layer's material (one per distinct opacity, bottom first) and COLOR_0 is RGB: what the
// decoder gives back is each vertex's lit colour bytes, and material alpha x 1 is the layer's opacity.
TEST_F(GltfTest, DracoRibbonsCarryTheStrandAlphaInTheirMaterials) {
    const Source& src = *small;
    LitFibers lit = src.lit;
    ASSERT_GE(lit.layerOpacity.size(), 3u);
    lit.layerOpacity[0] = 0.25f;  // a denser bottom layer, as the picture style's: a second material
    ExportSettings e;
    e.compress = Compression::Draco;
    e.geometry = Geometry::Ribbons;
    const std::string path = dir.file("draco_ribbons.glb");
    const GlbStats st = writeGlb(path, src.fibers, lit, e, "photo.png");
    const Glb g = readGlb(path);
    const std::vector<size_t> layers = checkCommon(g, src, st, e.chunkVertices, ColorFormat::U8, true, &lit.layerOpacity);
    const Json& j = g.json;
    std::vector<float> distinct;
    for (float a : lit.layerOpacity)
        if (std::find(distinct.begin(), distinct.end(), a) == distinct.end()) distinct.push_back(a);
    EXPECT_EQ(j["materials"].size(), distinct.size());
    for (size_t i = 0; i < layers.size(); ++i) {
        const Json& p = j["meshes"][i]["primitives"][0];
        const Json& ext = p["extensions"]["KHR_draco_mesh_compression"];
        std::string err;
        const std::unique_ptr<draco::Mesh> mesh = decodeDraco(g, ext, &err);
        ASSERT_TRUE(mesh) << err;
        const draco::PointAttribute* dc = dracoAttribute(*mesh, ext, "COLOR_0");
        ASSERT_TRUE(dc);
        EXPECT_EQ(dc->num_components(), 3);
        const size_t L = layers[i];
        size_t bad = 0, v = 0;
        for (uint32_t f = src.fibers.layerStart[L]; f < src.fibers.layerStart[L + 1]; ++f)
            for (uint32_t k = src.fibers.fiberStart[f]; k < src.fibers.fiberStart[f + 1]; ++k)
                for (int side = 0; side < 2; ++side, ++v) {
                    uint8_t c[3];
                    dc->GetMappedValue(draco::PointIndex(uint32_t(v)), c);
                    const glm::vec3 want = glm::clamp(lit.colorOf(src.fibers, k, f), 0.0f, 1.0f) * 255.0f + 0.5f;
                    bad += c[0] != uint8_t(want.r) || c[1] != uint8_t(want.g) || c[2] != uint8_t(want.b);
                }
        EXPECT_EQ(v, mesh->num_points());
        EXPECT_EQ(bad, 0u) << "layer " << L;
    }
}

TEST_F(GltfTest, DracoRibbonsKeepAnOpacityMapsAlphaInTheirColours) {
    // An opacity map gives each strand its own alpha, which no per-layer material holds: COLOR_0 stays
    // RGBA, one material, and every vertex's alpha is its own.
    const Source& src = *small;
    LitFibers lit = src.lit;
    lit.alpha.resize(lit.vertexCount());
    for (size_t v = 0; v < lit.alpha.size(); ++v) lit.alpha[v] = (v / 11) % 2 ? 0.8f : 0.2f;
    ExportSettings e;
    e.compress = Compression::Draco;
    e.geometry = Geometry::Ribbons;
    const std::string path = dir.file("draco_ribbons_map.glb");
    const GlbStats st = writeGlb(path, src.fibers, lit, e, "photo.png");
    const Glb g = readGlb(path);
    Source withMap{src.fibers, lit};
    checkCommon(g, withMap, st, e.chunkVertices, ColorFormat::U8, false);
    EXPECT_EQ(g.json["materials"].size(), 1u);
    const Json& p = g.json["meshes"][0]["primitives"][0];
    const Json& ext = p["extensions"]["KHR_draco_mesh_compression"];
    std::string err;
    const std::unique_ptr<draco::Mesh> mesh = decodeDraco(g, ext, &err);
    ASSERT_TRUE(mesh) << err;
    const draco::PointAttribute* dc = dracoAttribute(*mesh, ext, "COLOR_0");
    ASSERT_TRUE(dc);
    ASSERT_EQ(dc->num_components(), 4);
    size_t bad = 0, v = 0;
    for (uint32_t f = src.fibers.layerStart[0]; f < src.fibers.layerStart[1]; ++f)
        for (uint32_t k = src.fibers.fiberStart[f]; k < src.fibers.fiberStart[f + 1]; ++k)
            for (int side = 0; side < 2; ++side, ++v) {
                uint8_t c[4];
                dc->GetMappedValue(draco::PointIndex(uint32_t(v)), c);
                bad += c[3] != uint8_t(lit.alpha[k] * 255.0f + 0.5f);
            }
    EXPECT_EQ(bad, 0u);
}

// Meshopt ribbons' indices in the TRIANGLES codec (gltfpack's choice): each decodes to its source triangle
// up to a rotation (the codec may rotate one; the winding stays), and a strip's triangle, which shares an
// edge with the one before, costs about a byte (a fibre's first one more, its vertices coded in full): at
// most 1.3 bytes per triangle (1.25 measured on a 128 px felt; gltfpack -c, which reorders the vertices,
// 1.0; the INDICES codec 3.0).
TEST_F(GltfTest, MeshoptRibbonsUseTheTriangleCodecAtAboutAByteATriangle) {
    for (const Source* src : {small, large}) {
        ExportSettings e;
        e.compress = Compression::Meshopt;
        e.geometry = Geometry::Ribbons;
        const std::string path = dir.file("meshopt_ribbons.glb");
        const auto [st, g, layers] = writeAndRead(*src, e, path);
        const Json& j = g.json;
        for (size_t i = 0; i < layers.size(); ++i) {
            const Expected ex = expectedLayer(*src, layers[i], true);
            const Json& ia = j["accessors"][j["meshes"][i]["primitives"][0]["indices"].u()];
            const Json& mx = j["bufferViews"][ia["bufferView"].u()]["extensions"]["EXT_meshopt_compression"];
            EXPECT_EQ(mx["mode"].s, "TRIANGLES");
            const size_t count = ia["count"].u(), stride = mx["byteStride"].u();
            ASSERT_EQ(count, ex.idx.size());
            std::vector<uint8_t> out(count * stride);
            ASSERT_EQ(meshopt_decodeIndexBuffer(out.data(), count, stride,
                                                reinterpret_cast<const unsigned char*>(g.bin.data() + mx["byteOffset"].u()),
                                                mx["byteLength"].u()), 0);
            size_t bad = 0;
            for (size_t t = 0; t < count; t += 3) {
                uint32_t d[3];
                for (int k = 0; k < 3; ++k) d[k] = readIndex(reinterpret_cast<const char*>(out.data()), int(ia["componentType"].u()), t + k);
                bool same = false;
                for (int r = 0; r < 3; ++r)
                    same = same || (d[r] == ex.idx[t] && d[(r + 1) % 3] == ex.idx[t + 1] && d[(r + 2) % 3] == ex.idx[t + 2]);
                bad += !same;
            }
            EXPECT_EQ(bad, 0u) << "layer " << layers[i];
            EXPECT_LE(double(mx["byteLength"].u()), 1.3 * double(count / 3) + 32.0) << "layer " << layers[i];
        }
    }
}

// One primitive's data as a reader gets it: world positions (dequantised), RGBA8 colours, indices.
struct Decoded {
    std::vector<glm::vec3> pos;
    std::vector<std::array<uint8_t, 4>> rgba;
    std::vector<uint32_t> idx;
};

Decoded decodePrimitive(const Glb& g, const Json& node, const Json& p) {
    const Json& j = g.json;
    Decoded d;
    const Json& pa = j["accessors"][p["attributes"]["POSITION"].u()];
    const Json& ia = j["accessors"][p["indices"].u()];
    if (p["extensions"].has("KHR_draco_mesh_compression")) {
        const Json& ext = p["extensions"]["KHR_draco_mesh_compression"];
        std::string err;
        const std::unique_ptr<draco::Mesh> mesh = decodeDraco(g, ext, &err);
        EXPECT_TRUE(mesh) << err;
        if (!mesh) return d;
        const draco::PointAttribute* dp = dracoAttribute(*mesh, ext, "POSITION");
        const draco::PointAttribute* dc = dracoAttribute(*mesh, ext, "COLOR_0");
        EXPECT_TRUE(dp && dc);
        if (!dp || !dc) return d;
        for (uint32_t v = 0; v < mesh->num_points(); ++v) {
            glm::vec3 q;
            std::array<uint8_t, 4> c;
            dp->GetMappedValue(draco::PointIndex(v), &q.x);
            dc->GetMappedValue(draco::PointIndex(v), c.data());
            d.pos.push_back(q);
            d.rgba.push_back(c);
        }
        for (uint32_t t = 0; t < mesh->num_faces(); ++t)
            for (int c = 0; c < 3; ++c) d.idx.push_back(mesh->face(draco::FaceIndex(t))[c].value());
        EXPECT_EQ(pa["count"].u(), d.pos.size());
        EXPECT_EQ(ia["count"].u(), d.idx.size());
        return d;
    }
    // Plain or meshopt: the bufferView behind an accessor in its uncompressed layout.
    auto view = [&](const Json& acc, size_t stride) {
        const Json& bv = j["bufferViews"][acc["bufferView"].u()];
        const size_t count = acc["count"].u();
        std::vector<uint8_t> out(count * stride);
        if (bv.has("extensions")) {
            const Json& mx = bv["extensions"]["EXT_meshopt_compression"];
            const auto* in = reinterpret_cast<const unsigned char*>(g.bin.data() + mx["byteOffset"].u());
            const int rc = mx["mode"].s == "INDICES" ? meshopt_decodeIndexSequence(out.data(), count, stride, in, mx["byteLength"].u())
                                                     : meshopt_decodeVertexBuffer(out.data(), count, stride, in, mx["byteLength"].u());
            EXPECT_EQ(rc, 0);
        } else {
            std::memcpy(out.data(), bufferViewBytes(g, acc["bufferView"].u()), out.size());
        }
        return out;
    };
    const bool quantised = pa["componentType"].u() == 5123u;
    const std::vector<uint8_t> pos = view(pa, quantised ? 8 : 12);
    const std::vector<uint8_t> col = view(j["accessors"][p["attributes"]["COLOR_0"].u()], 4);
    const int itype = int(ia["componentType"].u());
    const std::vector<uint8_t> idx = view(ia, itype == 5123 ? 2 : 4);
    for (size_t v = 0; v < pa["count"].u(); ++v) {
        glm::vec3 q;
        if (quantised) {
            uint16_t u[4];
            std::memcpy(u, pos.data() + 8 * v, 8);
            for (int k = 0; k < 3; ++k) q[k] = float(node["translation"][k].n + u[k] * node["scale"][k].n);
        } else {
            std::memcpy(&q.x, pos.data() + 12 * v, 12);
        }
        // POSITION's min / max bound this primitive's own data (exact for float, the integers for meshopt).
        for (int k = 0; k < 3; ++k) {
            const double raw = quantised ? double(reinterpret_cast<const uint16_t*>(pos.data())[4 * v + k]) : double(q[k]);
            EXPECT_GE(raw, pa["min"][k].n);
            EXPECT_LE(raw, pa["max"][k].n);
        }
        std::array<uint8_t, 4> c;
        std::memcpy(c.data(), col.data() + 4 * v, 4);
        d.pos.push_back(q);
        d.rgba.push_back(c);
    }
    for (size_t k = 0; k < ia["count"].u(); ++k) d.idx.push_back(readIndex(reinterpret_cast<const char*>(idx.data()), itype, k));
    return d;
}

// A layer cut into several primitives (a small chunkVertices here, 2^17 by default) is still the whole
// layer: its primitives, each within the bound and under the layer's own node and mesh, decode in order
// to the layer's vertices, colours and segments, in every mode.
TEST_F(GltfTest, ChunkedLayersDecodeToTheWholeLayer) {
    const Source& src = *large;
    for (Compression c : {Compression::None, Compression::Meshopt, Compression::Draco}) {
        ExportSettings e;
        e.compress = c;
        e.chunkVertices = 5000;
        e.colors = ColorFormat::U8;  // decodePrimitive reads RGBA8; the wider encodings: NoneWideColours...
        const std::string path = dir.file("chunks.glb");
        const auto [st, g, layers] = writeAndRead(src, e, path);
        const Json& j = g.json;
        const double halfStep = 0.5 * gridStep(src.fibers.positions, e.positionBits);
        const Json& root = j["nodes"][j["scenes"][0]["nodes"][0].u()];
        EXPECT_GT(st.primitives, 2 * layers.size());
        size_t longest = 0;
        for (size_t f = 0; f < src.fibers.fiberCount(); ++f)
            longest = std::max<size_t>(longest, src.fibers.fiberStart[f + 1] - src.fibers.fiberStart[f]);
        for (size_t i = 0; i < layers.size(); ++i) {
            const Expected ex = expectedLayer(src, layers[i], false);
            const Json& node = j["nodes"][root["children"][i].u()];
            const Json& prims = j["meshes"][node["mesh"].u()]["primitives"];
            ASSERT_GT(prims.size(), 1u);
            std::vector<glm::vec3> pos;
            std::vector<std::array<uint8_t, 4>> rgba;
            std::vector<uint32_t> idx;
            for (const Json& p : prims.a) {
                const Decoded d = decodePrimitive(g, node, p);
                EXPECT_LE(d.pos.size(), e.chunkVertices);
                // Full but for the fiber that did not fit; the layer's last may be short.
                if (&p != &prims.a.back()) {
                    EXPECT_GT(d.pos.size() + longest, e.chunkVertices);
                }
                const uint32_t base = uint32_t(pos.size());
                pos.insert(pos.end(), d.pos.begin(), d.pos.end());
                rgba.insert(rgba.end(), d.rgba.begin(), d.rgba.end());
                // Draco's padding: zero-length (0, 0) segments after the chunk's own.
                size_t n = d.idx.size();
                if (c == Compression::Draco)
                    while (n >= 2 && d.idx[n - 1] == 0 && d.idx[n - 2] == 0) n -= 2;
                for (size_t k = 0; k < n; ++k) idx.push_back(base + d.idx[k]);
            }
            ASSERT_EQ(pos.size(), ex.pos.size()) << node["name"].s;
            EXPECT_TRUE(rgba == ex.rgba) << node["name"].s;
            EXPECT_TRUE(idx == ex.idx) << node["name"].s;
            double worst = 0;
            for (size_t v = 0; v < pos.size(); ++v)
                for (int k = 0; k < 3; ++k) worst = std::max(worst, std::fabs(double(pos[v][k]) - double(ex.pos[v][k])));
            if (c == Compression::None) {
                EXPECT_EQ(worst, 0.0);
            } else {
                EXPECT_LE(worst, halfStep * (1 + 1e-5) + 1e-7) << "compress " << int(c);
            }
        }
    }
}

TEST_F(GltfTest, SameBytesAtOneAndTwoThreads) {
    for (Compression c : {Compression::Draco, Compression::Meshopt, Compression::None})
        for (Geometry geo : {Geometry::Lines, Geometry::Ribbons})
          for (size_t chunk : {ExportSettings{}.chunkVertices, size_t(5000)}) {
            ExportSettings e;
            e.compress = c;
            e.geometry = geo;
            e.chunkVertices = chunk;
            setThreadCount(1);
            writeGlb(dir.file("t1.glb"), large->fibers, large->lit, e, "photo.png");
            setThreadCount(2);
            writeGlb(dir.file("t2.glb"), large->fibers, large->lit, e, "photo.png");
            setThreadCount(0);
            const std::string a = test::readFile(dir.file("t1.glb")), b = test::readFile(dir.file("t2.glb"));
            EXPECT_GT(a.size(), 0u);
            EXPECT_TRUE(a == b) << "compress " << int(c) << " geometry " << int(geo) << " chunk " << chunk;
        }
}

TEST_F(GltfTest, UnwritablePathIsAnOutputError) {
    ExportSettings e;
    e.compress = Compression::None;
    try {
        writeGlb(dir.file("no/such/folder/x.glb"), small->fibers, small->lit, e, "photo.png");
        FAIL() << "expected an error";
    } catch (const Error& err) {
        EXPECT_EQ(err.phase, Phase::Output);
        EXPECT_NE(std::string(err.what()).find("x.glb"), std::string::npos);
    }
}

}  // namespace
}  // namespace felt
