// The model target's seeds (fuzz.h, modelSeeds), made in code: every reader felt has for a model, and
// both compressed glTF forms, each small so that a mutation run stays fast.
#include "fuzz.h"

#include "felt.h"
#include "samples.h"

#include <draco/compression/expert_encode.h>
#include <draco/mesh/mesh.h>
#include <meshoptimizer.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <unistd.h>

namespace fs = std::filesystem;

namespace felt::fuzz {

namespace {

std::string fileBytes(const std::string& path) {
    std::string o;
    std::FILE* fp = std::fopen(path.c_str(), "rb");
    char buf[4096];
    for (size_t n; fp && (n = std::fread(buf, 1, sizeof buf, fp)) > 0;) o.append(buf, n);
    if (fp) std::fclose(fp);
    return o;
}

// A seed: the kind's byte, then its files joined by kFileBreak.
std::string seed(const std::string& kind, const std::vector<std::string>& files) {
    const auto& kinds = modelKinds();
    std::string o(1, char(std::find(kinds.begin(), kinds.end(), kind) - kinds.begin()));
    for (size_t i = 0; i < files.size(); ++i) o += (i ? kFileBreak : "") + files[i];
    return o;
}

void put32(std::string& o, uint32_t v) { o.append(reinterpret_cast<const char*>(&v), 4); }

// A GLB of a JSON document and its BIN chunk (the spec's layout: 4-byte aligned chunks).
std::string glb(std::string json, std::string bin) {
    while (json.size() % 4) json += ' ';
    while (bin.size() % 4) bin += '\0';
    std::string o = "glTF";
    put32(o, 2);
    put32(o, uint32_t(12 + 8 + json.size() + 8 + bin.size()));
    put32(o, uint32_t(json.size()));
    put32(o, 0x4E4F534Au);
    o += json;
    put32(o, uint32_t(bin.size()));
    put32(o, 0x004E4942u);
    return o + bin;
}

// The JSON and BIN chunks of a GLB as written (writeModel's).
void splitGlb(const std::string& g, std::string& json, std::string& bin) {
    uint32_t jlen = 0, blen = 0;
    std::memcpy(&jlen, g.data() + 12, 4);
    json = g.substr(20, jlen);
    const size_t at = 20 + jlen;
    std::memcpy(&blen, g.data() + at, 4);
    bin = g.substr(at + 8, blen);
}


std::string bounds(const Model& m) {
    char b[256];
    std::snprintf(b, sizeof b, "\"min\":[%.9g,%.9g,%.9g],\"max\":[%.9g,%.9g,%.9g]", double(m.boundsMin.x), double(m.boundsMin.y),
                  double(m.boundsMin.z), double(m.boundsMax.x), double(m.boundsMax.y), double(m.boundsMax.z));
    return b;
}

std::vector<uint32_t> indices(const Model& m) {
    std::vector<uint32_t> idx;
    for (const glm::uvec3& t : m.triangles) idx.insert(idx.end(), {t.x, t.y, t.z});
    return idx;
}

// EXT_meshopt_compression: positions and UVs as ATTRIBUTES streams, indices as TRIANGLES, in the GLB's
// BIN; the uncompressed data's buffer is a uri-less fallback, as gltfpack writes it.
std::string meshoptGlb(const Model& m) {
    const size_t nv = m.positions.size();
    const std::vector<uint32_t> idx = indices(m);
    std::string bin;
    auto encodeVertices = [&](const void* v, size_t stride) {
        std::string e(meshopt_encodeVertexBufferBound(nv, stride), '\0');
        e.resize(meshopt_encodeVertexBuffer(reinterpret_cast<unsigned char*>(e.data()), e.size(), v, nv, stride));
        const size_t off = bin.size();
        bin += e;
        while (bin.size() % 4) bin += '\0';
        return std::make_pair(off, e.size());
    };
    const auto pos = encodeVertices(m.positions.data(), 12);
    const auto uv = encodeVertices(m.uvs.data(), 8);
    std::string ie(meshopt_encodeIndexBufferBound(idx.size(), nv), '\0');
    ie.resize(meshopt_encodeIndexBuffer(reinterpret_cast<unsigned char*>(ie.data()), ie.size(), idx.data(), idx.size()));
    const size_t ioff = bin.size();
    bin += ie;
    char j[2048];
    std::snprintf(j, sizeof j,
                  R"({"asset":{"version":"2.0"},"extensionsUsed":["EXT_meshopt_compression"],"extensionsRequired":["EXT_meshopt_compression"],)"
                  R"("buffers":[{"byteLength":%zu},{"byteLength":%zu,"extensions":{"EXT_meshopt_compression":{"fallback":true}}}],"bufferViews":[)"
                  R"({"buffer":1,"byteOffset":0,"byteLength":%zu,"byteStride":12,"target":34962,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteOffset":%zu,"byteLength":%zu,"byteStride":12,"count":%zu,"mode":"ATTRIBUTES"}}},)"
                  R"({"buffer":1,"byteOffset":%zu,"byteLength":%zu,"byteStride":8,"target":34962,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteOffset":%zu,"byteLength":%zu,"byteStride":8,"count":%zu,"mode":"ATTRIBUTES"}}},)"
                  R"({"buffer":1,"byteOffset":%zu,"byteLength":%zu,"target":34963,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteOffset":%zu,"byteLength":%zu,"byteStride":4,"count":%zu,"mode":"TRIANGLES"}}}],)"
                  R"("accessors":[{"bufferView":0,"componentType":5126,"count":%zu,"type":"VEC3",%s},{"bufferView":1,"componentType":5126,"count":%zu,"type":"VEC2"},)"
                  R"({"bufferView":2,"componentType":5125,"count":%zu,"type":"SCALAR"}],)"
                  R"("materials":[{"pbrMetallicRoughness":{"baseColorFactor":[0.8,0.5,0.3,1],"metallicFactor":0}}],)"
                  R"("meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"indices":2,"material":0}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0})",
                  bin.size(), nv * 20 + idx.size() * 4, nv * 12, pos.first, pos.second, nv, nv * 12, nv * 8, uv.first, uv.second, nv, nv * 20,
                  idx.size() * 4, ioff, ie.size(), idx.size(), nv, bounds(m).c_str(), nv, idx.size());
    return glb(j, bin);
}

// KHR_draco_mesh_compression: positions and UVs, edgebreaker connectivity, the accessors without views.
std::string dracoGlb(const Model& m) {
    const size_t nv = m.positions.size();
    draco::Mesh mesh;
    mesh.set_num_points(uint32_t(nv));
    draco::GeometryAttribute pa, ta;
    pa.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
    ta.Init(draco::GeometryAttribute::TEX_COORD, nullptr, 2, draco::DT_FLOAT32, false, 8, 0);
    const int posId = mesh.AddAttribute(pa, true, uint32_t(nv)), uvId = mesh.AddAttribute(ta, true, uint32_t(nv));
    mesh.attribute(posId)->buffer()->Write(0, m.positions.data(), nv * 12);
    mesh.attribute(uvId)->buffer()->Write(0, m.uvs.data(), nv * 8);
    mesh.SetNumFaces(m.triangles.size());
    for (size_t t = 0; t < m.triangles.size(); ++t)
        mesh.SetFace(draco::FaceIndex(uint32_t(t)), {draco::PointIndex(m.triangles[t].x), draco::PointIndex(m.triangles[t].y),
                                                     draco::PointIndex(m.triangles[t].z)});
    draco::ExpertEncoder enc(mesh);
    enc.SetAttributeQuantization(posId, 14);
    enc.SetAttributeQuantization(uvId, 12);
    draco::EncoderBuffer eb;
    if (!enc.EncodeToBuffer(&eb).ok()) return {};
    const std::string bin(eb.data(), eb.size());
    char j[1536];
    std::snprintf(j, sizeof j,
                  R"({"asset":{"version":"2.0"},"extensionsUsed":["KHR_draco_mesh_compression"],"extensionsRequired":["KHR_draco_mesh_compression"],)"
                  R"("buffers":[{"byteLength":%zu}],"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":%zu}],)"
                  R"("accessors":[{"componentType":5126,"count":%zu,"type":"VEC3",%s},{"componentType":5126,"count":%zu,"type":"VEC2"},)"
                  R"({"componentType":5125,"count":%zu,"type":"SCALAR"}],)"
                  R"("meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"indices":2,"extensions":{"KHR_draco_mesh_compression":)"
                  R"({"bufferView":0,"attributes":{"POSITION":%u,"TEXCOORD_0":%u}}}}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0})",
                  bin.size(), bin.size(), nv, bounds(m).c_str(), nv, m.triangles.size() * 3, mesh.attribute(posId)->unique_id(),
                  mesh.attribute(uvId)->unique_id());
    return glb(j, bin);
}

}  // namespace

std::vector<std::string> modelSeeds() {
    std::vector<std::string> seeds;
    const std::string dir = fs::temp_directory_path().string() + "/felt-fuzz-seeds-" + std::to_string(::getpid());
    fs::create_directories(dir);
    // A cube with a small texture (its PNG inside the glb), a coarse sphere without one.
    const Image tex = samples::checkerboard(4, 4, 2, glm::vec3(0.6f, 0.1f, 0.1f), glm::vec3(0.9f, 0.8f, 0.3f));
    const Model cube = samples::cube(0.1f, tex);
    Model sphere = samples::sphere(3, 6, 0.1f, tex);
    writeModel(dir + "/cube.glb", cube);
    const std::string cubeGlb = fileBytes(dir + "/cube.glb");
    seeds.push_back(seed("glb", {cubeGlb}));
    // The same as .gltf + .bin: the BIN chunk as the buffer's file.
    std::string json, bin;
    splitGlb(cubeGlb, json, bin);
    while (!json.empty() && json.back() == ' ') json.pop_back();
    if (const size_t at = json.find("\"buffers\":[{"); at != std::string::npos) json.insert(at + 12, "\"uri\":\"m.bin\",");
    seeds.push_back(seed("gltf", {json, bin}));
    seeds.push_back(seed("glb", {meshoptGlb(sphere)}));
    if (std::string d = dracoGlb(sphere); !d.empty()) seeds.push_back(seed("glb", {d}));
    // OBJ + MTL + its PNG texture.
    seeds.push_back(seed("obj", {samples::modelFile(cube, "obj", "m.mtl"), "newmtl " + cube.materials[0].name + "\nKd 0.8 0.6 0.4\nd 1\nmap_Kd t.png\n",
                                 encodePng(tex)}));
    seeds.push_back(seed("obj", {samples::modelFile(sphere, "obj")}));
    for (const char* f : {"ply", "ply-le", "ply-be"}) seeds.push_back(seed("ply", {samples::modelFile(sphere, f)}));
    std::error_code ec;
    fs::remove_all(dir, ec);
    return seeds;
}

}  // namespace felt::fuzz
