// Reading a textured triangle model: glTF 2.0 through tinygltf (Draco- and meshopt-compressed too), and
// OBJ, FBX, Collada, PLY, STL through Assimp (model_assimp.cpp). Every node's transform is applied; what
// felt needs comes out as one Model: positions, smooth normals, TEXCOORD_0 (KHR_texture_transform
// applied), COLOR_0, triangles with their material, base colour textures decoded to linear RGBA.
#include "felt.h"
#include "model_internal.h"

#include <draco/compression/decode.h>
#include <meshoptimizer.h>
#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

namespace fs = std::filesystem;

namespace felt {

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

std::string readBytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw Error(Phase::Input, "cannot open '" + path + "': " + (fs::exists(path) ? "not readable" : "no such file"));
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// ------------------------------------------------------------------------------------------------
// EXT_meshopt_compression: tinygltf does not decode it, and a GLB's uri-less fallback buffer is not one it
// loads. Before tinygltf sees the file, every compressed bufferView is decoded into a new binary buffer
// and the fallback buffers are replaced by empty ones.

using nlohmann::json;

std::string base64(const uint8_t* p, size_t n) {
    static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string o;
    o.reserve((n + 2) / 3 * 4);
    for (size_t i = 0; i < n; i += 3) {
        const uint32_t v = uint32_t(p[i]) << 16 | (i + 1 < n ? uint32_t(p[i + 1]) << 8 : 0) | (i + 2 < n ? p[i + 2] : 0);
        o += k[v >> 18 & 63];
        o += k[v >> 12 & 63];
        o += i + 1 < n ? k[v >> 6 & 63] : '=';
        o += i + 2 < n ? k[v & 63] : '=';
    }
    return o;
}

struct Glb { json doc; std::string bin; bool binary = false; };

Glb splitContainer(const std::string& bytes, const std::string& path) {
    Glb g;
    auto bad = [&](const std::string& what) { return Error(Phase::Input, "cannot read '" + path + "': " + what); };
    if (bytes.size() >= 12 && bytes.compare(0, 4, "glTF") == 0) {
        g.binary = true;
        uint32_t len = 0, jlen = 0, jtype = 0;
        std::memcpy(&len, bytes.data() + 8, 4);
        if (len > bytes.size() || bytes.size() < 20) throw bad("truncated GLB");
        std::memcpy(&jlen, bytes.data() + 12, 4);
        std::memcpy(&jtype, bytes.data() + 16, 4);
        if (jtype != 0x4E4F534Au || 20 + size_t(jlen) > len) throw bad("truncated GLB (its JSON chunk)");
        g.doc = json::parse(bytes.begin() + 20, bytes.begin() + 20 + jlen, nullptr, false);
        size_t at = 20 + ((size_t(jlen) + 3) & ~size_t(3));
        if (at + 8 <= len) {
            uint32_t blen = 0, btype = 0;
            std::memcpy(&blen, bytes.data() + at, 4);
            std::memcpy(&btype, bytes.data() + at + 4, 4);
            if (btype == 0x004E4942u) {
                if (at + 8 + size_t(blen) > len) throw bad("truncated GLB (its BIN chunk)");
                g.bin = bytes.substr(at + 8, blen);
            }
        }
    } else {
        g.doc = json::parse(bytes, nullptr, false);
    }
    if (g.doc.is_discarded() || !g.doc.is_object()) throw bad("not glTF JSON");
    return g;
}

std::string joinContainer(const Glb& g) {
    std::string j = g.doc.dump();
    if (!g.binary) return j;
    while (j.size() % 4) j += ' ';
    std::string bin = g.bin;
    while (bin.size() % 4) bin += '\0';
    const uint32_t total = uint32_t(12 + 8 + j.size() + (bin.empty() ? 0 : 8 + bin.size()));
    std::string o;
    auto put = [&](uint32_t v) { o.append(reinterpret_cast<const char*>(&v), 4); };
    o += "glTF";
    put(2);
    put(total);
    put(uint32_t(j.size()));
    put(0x4E4F534Au);
    o += j;
    if (!bin.empty()) {
        put(uint32_t(bin.size()));
        put(0x004E4942u);
        o += bin;
    }
    return o;
}

// Decodes the compressed parts of a glTF document in place, before tinygltf sees it: every
// EXT_meshopt_compression bufferView and every KHR_draco_mesh_compression primitive become plain data in
// one new buffer (a data: URI), the fallback buffers empty ones, and the extensions leave the document.
// Returns true when anything was decoded.
struct Decompressor {
    Glb& g;
    const std::string& path;
    fs::path dir;
    std::vector<std::string> data;  // per buffer, loaded on demand
    std::string decoded;            // the new buffer
    size_t newBuffer = 0;
    std::set<std::string> skipped;  // compressed primitives of other modes than triangles, dropped

    Decompressor(Glb& glb, const std::string& p) : g(glb), path(p), dir(fs::path(p).parent_path()) {
        data.resize(g.doc.contains("buffers") ? g.doc["buffers"].size() : 0);
        newBuffer = data.size();
    }
    Error bad(const std::string& what) const { return Error(Phase::Input, "cannot read '" + path + "': " + what); }

    // The bytes of buffer b: the GLB's BIN for a uri-less buffer 0, else its file or data: URI.
    const std::string& bufferBytes(size_t b) {
        if (b == newBuffer) return decoded;
        if (b >= data.size()) throw bad("buffer " + std::to_string(b) + " does not exist");
        if (!data[b].empty()) return data[b];
        const json& B = g.doc["buffers"][b];
        if (!B.contains("uri")) {
            if (g.binary && b == 0) return g.bin;
            throw bad("buffer " + std::to_string(b) + " has no data");
        }
        const std::string uri = B["uri"].get<std::string>();
        if (uri.rfind("data:", 0) == 0) throw bad("compressed data in a data: URI buffer is not supported");
        data[b] = readBytes((dir / uri).string());
        return data[b];
    }
    // The bytes of bufferView v.
    std::string_view viewBytes(size_t v) {
        const json& bv = g.doc["bufferViews"].at(v);
        const std::string& src = bufferBytes(bv.value("buffer", size_t(0)));
        const size_t off = bv.value("byteOffset", size_t(0)), len = bv.value("byteLength", size_t(0));
        if (off + len > src.size()) throw bad("bufferView " + std::to_string(v) + " reaches past its buffer");
        return std::string_view(src).substr(off, len);
    }
    // Appends bytes to the new buffer as a new bufferView; returns its index.
    size_t appendView(const std::string& bytes) {
        while (decoded.size() % 16) decoded += '\0';
        json bv = {{"buffer", newBuffer}, {"byteOffset", decoded.size()}, {"byteLength", bytes.size()}};
        decoded += bytes;
        g.doc["bufferViews"].push_back(bv);
        return g.doc["bufferViews"].size() - 1;
    }

    bool meshopt() {
        json& d = g.doc;
        bool any = false;
        if (!d.contains("bufferViews")) return false;
        for (json& bv : d["bufferViews"]) {
            if (!(bv.contains("extensions") && bv["extensions"].contains("EXT_meshopt_compression"))) continue;
            any = true;
            const json e = bv["extensions"]["EXT_meshopt_compression"];
            const std::string& src = bufferBytes(e.value("buffer", size_t(0)));
            const size_t off = e.value("byteOffset", size_t(0)), len = e.value("byteLength", size_t(0));
            const size_t stride = e.value("byteStride", size_t(0)), count = e.value("count", size_t(0));
            const std::string mode = e.value("mode", std::string("ATTRIBUTES")), filter = e.value("filter", std::string("NONE"));
            if (off + len > src.size() || stride == 0 || count == 0) throw bad("meshopt: a bufferView's compressed range is out of bounds");
            std::string out(count * stride, '\0');
            const auto* in = reinterpret_cast<const unsigned char*>(src.data() + off);
            int rc = -1;
            if (mode == "ATTRIBUTES") rc = meshopt_decodeVertexBuffer(out.data(), count, stride, in, len);
            else if (mode == "TRIANGLES") rc = meshopt_decodeIndexBuffer(out.data(), count, stride, in, len);
            else if (mode == "INDICES") rc = meshopt_decodeIndexSequence(out.data(), count, stride, in, len);
            if (rc != 0) throw bad("meshopt: a bufferView does not decode (mode " + mode + ")");
            if (filter == "OCTAHEDRAL") meshopt_decodeFilterOct(out.data(), count, stride);
            else if (filter == "QUATERNION") meshopt_decodeFilterQuat(out.data(), count, stride);
            else if (filter == "EXPONENTIAL") meshopt_decodeFilterExp(out.data(), count, stride);
            while (decoded.size() % 16) decoded += '\0';
            bv["buffer"] = newBuffer;
            bv["byteOffset"] = decoded.size();
            bv["byteLength"] = out.size();
            decoded += out;
            bv["extensions"].erase("EXT_meshopt_compression");
            if (bv["extensions"].empty()) bv.erase("extensions");
        }
        return any;
    }

    bool draco() {
        json& d = g.doc;
        bool any = false;
        if (!d.contains("meshes")) return false;
        for (json& mesh : d["meshes"]) {
            // Compressed points and lines are dropped here (felt grows on triangles): tinygltf would refuse
            // their accessors, which have no buffer view.
            json kept = json::array();
            for (json& prim : mesh["primitives"]) {
                const bool compressed = prim.contains("extensions") && prim["extensions"].contains("KHR_draco_mesh_compression");
                const int mode = prim.value("mode", 4);
                if (compressed && mode != 4 && mode != 5 && mode != 6) {
                    skipped.insert(mode == 0 ? "points" : "lines");
                    any = true;
                    continue;
                }
                kept.push_back(std::move(prim));
            }
            mesh["primitives"] = std::move(kept);
            for (json& prim : mesh["primitives"]) {
                if (!(prim.contains("extensions") && prim["extensions"].contains("KHR_draco_mesh_compression"))) continue;
                any = true;
                const json e = prim["extensions"]["KHR_draco_mesh_compression"];
                const std::string_view bytes = viewBytes(e.value("bufferView", size_t(0)));
                draco::DecoderBuffer db;
                db.Init(bytes.data(), bytes.size());
                draco::Decoder dec;
                auto res = dec.DecodeMeshFromBuffer(&db);
                if (!res.ok()) throw bad(std::string("Draco: ") + res.status().error_msg());
                const std::unique_ptr<draco::Mesh> m = std::move(res).value();
                const size_t n = m->num_points();
                // Each attribute into its accessor's own component type and count.
                for (auto it = e["attributes"].begin(); it != e["attributes"].end(); ++it) {
                    if (!prim["attributes"].contains(it.key())) continue;
                    const draco::PointAttribute* a = m->GetAttributeByUniqueId(it.value().get<uint32_t>());
                    if (!a) throw bad("Draco: attribute " + it.key() + " is missing");
                    json& acc = d["accessors"].at(prim["attributes"][it.key()].get<size_t>());
                    const int ct = acc.value("componentType", 5126), comps = componentsOf(acc.value("type", std::string("VEC3")));
                    const int csize = ct == 5126 || ct == 5125 ? 4 : ct == 5123 || ct == 5122 ? 2 : 1;
                    std::string out(n * size_t(comps * csize), '\0');
                    for (size_t v = 0; v < n; ++v) {
                        const draco::AttributeValueIndex av = a->mapped_index(draco::PointIndex(uint32_t(v)));
                        char* dst = out.data() + v * size_t(comps * csize);
                        bool ok;
                        switch (ct) {
                            case 5126: ok = a->ConvertValue<float>(av, int8_t(comps), reinterpret_cast<float*>(dst)); break;
                            case 5125: ok = a->ConvertValue<uint32_t>(av, int8_t(comps), reinterpret_cast<uint32_t*>(dst)); break;
                            case 5123: ok = a->ConvertValue<uint16_t>(av, int8_t(comps), reinterpret_cast<uint16_t*>(dst)); break;
                            case 5122: ok = a->ConvertValue<int16_t>(av, int8_t(comps), reinterpret_cast<int16_t*>(dst)); break;
                            case 5121: ok = a->ConvertValue<uint8_t>(av, int8_t(comps), reinterpret_cast<uint8_t*>(dst)); break;
                            default: ok = a->ConvertValue<int8_t>(av, int8_t(comps), reinterpret_cast<int8_t*>(dst)); break;
                        }
                        if (!ok) throw bad("Draco: attribute " + it.key() + " does not convert to its accessor's type");
                    }
                    acc["bufferView"] = appendView(out);
                    acc["byteOffset"] = 0;
                    acc["count"] = n;
                }
                std::string idx(size_t(m->num_faces()) * 3 * 4, '\0');
                for (uint32_t f = 0; f < m->num_faces(); ++f)
                    for (int k = 0; k < 3; ++k) {
                        const uint32_t v = m->face(draco::FaceIndex(f))[k].value();
                        std::memcpy(idx.data() + (size_t(f) * 3 + size_t(k)) * 4, &v, 4);
                    }
                json acc = {{"bufferView", appendView(idx)}, {"componentType", 5125}, {"count", size_t(m->num_faces()) * 3}, {"type", "SCALAR"}};
                d["accessors"].push_back(acc);
                prim["indices"] = d["accessors"].size() - 1;
                prim["mode"] = 4;  // Draco stores triangle lists
                prim["extensions"].erase("KHR_draco_mesh_compression");
                if (prim["extensions"].empty()) prim.erase("extensions");
            }
        }
        return any;
    }

    static int componentsOf(const std::string& type) {
        return type == "SCALAR" ? 1 : type == "VEC2" ? 2 : type == "VEC3" ? 3 : type == "VEC4" ? 4 : 0;
    }

    bool run() {
        const bool m = meshopt(), dr = draco();
        if (!m && !dr) return false;
        json& d = g.doc;
        // Fallback buffers held only what was decoded: make them empty and valid.
        for (json& B : d["buffers"])
            if (B.contains("extensions") && B["extensions"].contains("EXT_meshopt_compression"))
                B = json{{"byteLength", 1}, {"uri", "data:application/octet-stream;base64,AA=="}};
        d["buffers"].push_back(json{{"byteLength", std::max<size_t>(decoded.size(), 1)},
                                    {"uri", "data:application/octet-stream;base64," +
                                                base64(reinterpret_cast<const uint8_t*>(decoded.data()), std::max<size_t>(decoded.size(), 1))}});
        for (const char* key : {"extensionsUsed", "extensionsRequired"})
            if (d.contains(key)) {
                json kept = json::array();
                for (const json& x : d[key])
                    if (x != "EXT_meshopt_compression" && x != "KHR_draco_mesh_compression") kept.push_back(x);
                d[key] = kept;
            }
        return true;
    }
};

// ------------------------------------------------------------------------------------------------
// Accessors.

struct Accessed {
    const uint8_t* data = nullptr;
    size_t count = 0, stride = 0;
    int componentType = 0, components = 0;
    bool normalized = false;
};

int componentsOf(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR: return 1;
        case TINYGLTF_TYPE_VEC2: return 2;
        case TINYGLTF_TYPE_VEC3: return 3;
        case TINYGLTF_TYPE_VEC4: return 4;
        default: return 0;
    }
}

Accessed access(const tinygltf::Model& m, int index, const std::string& path) {
    auto bad = [&](const std::string& what) { return Error(Phase::Input, "cannot read '" + path + "': accessor " + std::to_string(index) + ": " + what); };
    if (index < 0 || size_t(index) >= m.accessors.size()) throw bad("does not exist");
    const tinygltf::Accessor& a = m.accessors[size_t(index)];
    if (a.sparse.isSparse) throw bad("sparse accessors are not supported");
    Accessed r;
    r.count = a.count;
    r.componentType = a.componentType;
    r.components = componentsOf(a.type);
    r.normalized = a.normalized;
    const int csize = tinygltf::GetComponentSizeInBytes(uint32_t(a.componentType));
    if (r.components == 0 || csize <= 0) throw bad("unsupported type");
    if (a.bufferView < 0 || size_t(a.bufferView) >= m.bufferViews.size()) throw bad("has no buffer view");
    const tinygltf::BufferView& bv = m.bufferViews[size_t(a.bufferView)];
    if (bv.buffer < 0 || size_t(bv.buffer) >= m.buffers.size()) throw bad("has no buffer");
    const tinygltf::Buffer& b = m.buffers[size_t(bv.buffer)];
    r.stride = bv.byteStride ? bv.byteStride : size_t(csize * r.components);
    const size_t start = bv.byteOffset + a.byteOffset, need = r.count ? (r.count - 1) * r.stride + size_t(csize * r.components) : 0;
    if (start + need > b.data.size() || a.byteOffset + need > bv.byteLength) throw bad("reaches past its buffer");
    r.data = b.data.data() + start;
    return r;
}

float component(const uint8_t* p, int type, bool normalized) {
    switch (type) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: { float v; std::memcpy(&v, p, 4); return v; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? float(*p) / 255.0f : float(*p);
        case TINYGLTF_COMPONENT_TYPE_BYTE: { const float v = float(int8_t(*p)); return normalized ? std::max(v / 127.0f, -1.0f) : v; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { uint16_t v; std::memcpy(&v, p, 2); return normalized ? float(v) / 65535.0f : float(v); }
        case TINYGLTF_COMPONENT_TYPE_SHORT: { int16_t v; std::memcpy(&v, p, 2); return normalized ? std::max(float(v) / 32767.0f, -1.0f) : float(v); }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { uint32_t v; std::memcpy(&v, p, 4); return float(v); }
        default: return 0.0f;
    }
}

template <int N> std::vector<glm::vec<N, float>> readVec(const Accessed& a, float fill = 0.0f) {
    std::vector<glm::vec<N, float>> out(a.count, glm::vec<N, float>(fill));
    const int csize = tinygltf::GetComponentSizeInBytes(uint32_t(a.componentType));
    for (size_t i = 0; i < a.count; ++i)
        for (int k = 0; k < std::min(N, a.components); ++k)
            out[i][k] = component(a.data + i * a.stride + size_t(k * csize), a.componentType, a.normalized);
    return out;
}

std::vector<uint32_t> readIndices(const Accessed& a) {
    std::vector<uint32_t> out(a.count);
    for (size_t i = 0; i < a.count; ++i) {
        const uint8_t* p = a.data + i * a.stride;
        switch (a.componentType) {
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: out[i] = *p; break;
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { uint16_t v; std::memcpy(&v, p, 2); out[i] = v; break; }
            default: { uint32_t v; std::memcpy(&v, p, 4); out[i] = v; break; }
        }
    }
    return out;
}

// ------------------------------------------------------------------------------------------------
// One primitive's vertex data, from accessors or from its Draco buffer.

struct Prim {
    std::vector<glm::vec3> pos, nrm;
    std::vector<glm::vec2> uv;
    std::vector<glm::vec4> col;
    std::vector<uint32_t> idx;
    bool hasIdx = false;
};

// The node's local matrix (matrix, or translation x rotation x scale).
glm::dmat4 localMatrix(const tinygltf::Node& n) {
    if (n.matrix.size() == 16) return glm::make_mat4(n.matrix.data());
    glm::dmat4 M(1.0);
    if (n.translation.size() == 3) M = glm::translate(M, glm::dvec3(n.translation[0], n.translation[1], n.translation[2]));
    if (n.rotation.size() == 4) M = M * glm::mat4_cast(glm::dquat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]));
    if (n.scale.size() == 3) M = glm::scale(M, glm::dvec3(n.scale[0], n.scale[1], n.scale[2]));
    return M;
}

// KHR_texture_transform of a texture reference, as a matrix on (u, v, 1).
glm::dmat3 textureTransform(const tinygltf::ExtensionMap& ext) {
    auto it = ext.find("KHR_texture_transform");
    glm::dmat3 M(1.0);
    if (it == ext.end()) return M;
    const tinygltf::Value& v = it->second;
    auto num = [](const tinygltf::Value& x) { return x.IsNumber() ? x.GetNumberAsDouble() : 0.0; };
    double ox = 0, oy = 0, rot = 0, sx = 1, sy = 1;
    if (v.Has("offset") && v.Get("offset").ArrayLen() == 2) { ox = num(v.Get("offset").Get(0)); oy = num(v.Get("offset").Get(1)); }
    if (v.Has("rotation")) rot = num(v.Get("rotation"));
    if (v.Has("scale") && v.Get("scale").ArrayLen() == 2) { sx = num(v.Get("scale").Get(0)); sy = num(v.Get("scale").Get(1)); }
    // glm is column-major: T * R * S of the extension's spec.
    const glm::dmat3 T(1, 0, 0, 0, 1, 0, ox, oy, 1);
    const glm::dmat3 R(std::cos(rot), -std::sin(rot), 0, std::sin(rot), std::cos(rot), 0, 0, 0, 1);
    const glm::dmat3 S(sx, 0, 0, 0, sy, 0, 0, 0, 1);
    return T * R * S;
}

std::string mimeExtension(const std::string& mime, const std::string& uri) {
    if (mime == "image/png") return ".png";
    if (mime == "image/jpeg") return ".jpg";
    if (mime == "image/webp") return ".webp";
    const std::string e = lower(fs::path(uri).extension().string());
    return e.empty() ? ".png" : e;
}

// tinygltf's image loader, replaced: keep the encoded bytes, decode later with OpenImageIO (the same
// colour handling as an input image).
bool keepEncoded(tinygltf::Image* image, const int, std::string*, std::string*, int, int, const unsigned char* bytes, int size, void*) {
    image->image.assign(bytes, bytes + size);
    image->width = image->height = -1;  // marks "encoded, not decoded"
    return true;
}

Model readGltf(const std::string& path, double limitBytes) {
    const std::string bytes = readBytes(path);
    Glb g = splitContainer(bytes, path);
    Decompressor decompress(g, path);
    const bool decoded = decompress.run();
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(keepEncoded, nullptr);
    loader.SetStoreOriginalJSONForExtrasAndExtensions(false);
    tinygltf::Model m;
    std::string err, warn;
    const std::string base = fs::path(path).parent_path().string();
    bool ok;
    if (decoded) {
        const std::string doc = joinContainer(g);
        ok = g.binary ? loader.LoadBinaryFromMemory(&m, &err, &warn, reinterpret_cast<const unsigned char*>(doc.data()), unsigned(doc.size()), base)
                      : loader.LoadASCIIFromString(&m, &err, &warn, doc.data(), unsigned(doc.size()), base);
    } else {
        ok = g.binary ? loader.LoadBinaryFromMemory(&m, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()), unsigned(bytes.size()), base)
                      : loader.LoadASCIIFromString(&m, &err, &warn, bytes.data(), unsigned(bytes.size()), base);
    }
    auto firstLine = [](std::string e) {
        if (auto nl = e.find('\n'); nl != std::string::npos) e.resize(nl);
        return e;
    };
    if (!ok) throw Error(Phase::Input, "cannot read '" + path + "': " + (err.empty() ? std::string("not a readable glTF file") : firstLine(err)));

    Model out;
    // Textures: one per glTF image that a material's baseColorTexture names.
    std::vector<int> textureOfImage(m.images.size(), -1);
    auto texture = [&](int texIndex) -> int {
        if (texIndex < 0 || size_t(texIndex) >= m.textures.size()) return -1;
        const tinygltf::Texture& t = m.textures[size_t(texIndex)];
        const int src = t.source;
        if (src < 0 || size_t(src) >= m.images.size()) return -1;
        if (textureOfImage[size_t(src)] >= 0) return textureOfImage[size_t(src)];
        const tinygltf::Image& im = m.images[size_t(src)];
        Texture tex;
        tex.name = !im.uri.empty() && im.uri.rfind("data:", 0) != 0 ? im.uri : (im.name.empty() ? "image " + std::to_string(src) : im.name);
        if (im.image.empty()) {
            const std::string file = im.uri.empty() ? tex.name : (fs::path(base) / im.uri).string();
            throw Error(Phase::Input, "cannot read '" + path + "': its texture '" + file + "' is missing or empty");
        }
        tex.bytes.assign(im.image.begin(), im.image.end());
        tex.mimeType = im.mimeType.empty() ? (mimeExtension("", im.uri) == ".jpg" ? "image/jpeg" : "image/png") : im.mimeType;
        tex.image = decodeImage(tex.name + mimeExtension(im.mimeType, im.uri), tex.bytes, limitBytes);
        if (t.sampler >= 0 && size_t(t.sampler) < m.samplers.size()) {
            auto wrap = [](int w) { return w == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE ? Texture::Clamp : w == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? Texture::Mirror : Texture::Repeat; };
            tex.wrapU = wrap(m.samplers[size_t(t.sampler)].wrapS);
            tex.wrapV = wrap(m.samplers[size_t(t.sampler)].wrapT);
        }
        out.textures.push_back(std::move(tex));
        return textureOfImage[size_t(src)] = int(out.textures.size() - 1);
    };
    std::vector<glm::dmat3> uvTransform;
    for (const tinygltf::Material& mat : m.materials) {
        Material mm;
        mm.name = mat.name;
        const auto& f = mat.pbrMetallicRoughness.baseColorFactor;
        if (f.size() == 4) mm.baseColor = glm::vec4(float(f[0]), float(f[1]), float(f[2]), float(f[3]));
        mm.texture = texture(mat.pbrMetallicRoughness.baseColorTexture.index);
        if (mat.pbrMetallicRoughness.baseColorTexture.texCoord != 0 && mm.texture >= 0)
            out.warnings.push_back("material '" + mat.name + "' maps its texture with TEXCOORD_" +
                                   std::to_string(mat.pbrMetallicRoughness.baseColorTexture.texCoord) + "; felt reads TEXCOORD_0");
        uvTransform.push_back(textureTransform(mat.pbrMetallicRoughness.baseColorTexture.extensions));
        out.materials.push_back(mm);
    }
    const uint32_t defaultMaterial = uint32_t(out.materials.size());
    out.materials.push_back(Material{glm::vec4(1.0f), -1, "default"});
    uvTransform.push_back(glm::dmat3(1.0));

    bool anyUv = false, anyColor = false;
    std::set<std::string> skipped = decompress.skipped;
    std::vector<Prim> prims;
    std::vector<uint32_t> primMaterial;
    auto addMesh = [&](int meshIndex, const glm::dmat4& M) {
        if (meshIndex < 0 || size_t(meshIndex) >= m.meshes.size()) return;
        const glm::dmat3 normalM = glm::transpose(glm::inverse(glm::dmat3(M)));
        const bool flip = glm::determinant(glm::dmat3(M)) < 0.0;
        for (const tinygltf::Primitive& p : m.meshes[size_t(meshIndex)].primitives) {
            const int mode = p.mode < 0 ? TINYGLTF_MODE_TRIANGLES : p.mode;
            if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN) {
                skipped.insert(mode == TINYGLTF_MODE_POINTS ? "points" : "lines");
                continue;
            }
            Prim q;
            auto attr = [&](const char* name) { auto it = p.attributes.find(name); return it == p.attributes.end() ? -1 : it->second; };
            if (attr("POSITION") < 0) throw Error(Phase::Input, "cannot read '" + path + "': a primitive has no POSITION");
            q.pos = readVec<3>(access(m, attr("POSITION"), path));
            if (attr("NORMAL") >= 0) q.nrm = readVec<3>(access(m, attr("NORMAL"), path));
            if (attr("TEXCOORD_0") >= 0) q.uv = readVec<2>(access(m, attr("TEXCOORD_0"), path));
            if (attr("COLOR_0") >= 0) q.col = readVec<4>(access(m, attr("COLOR_0"), path), 1.0f);
            if (p.indices >= 0) { q.idx = readIndices(access(m, p.indices, path)); q.hasIdx = true; }
            if (!q.hasIdx) {
                q.idx.resize(q.pos.size());
                for (size_t i = 0; i < q.idx.size(); ++i) q.idx[i] = uint32_t(i);
            }
            // Strips and fans to lists (every other strip triangle flips its winding back).
            if (mode == TINYGLTF_MODE_TRIANGLE_STRIP || mode == TINYGLTF_MODE_TRIANGLE_FAN) {
                std::vector<uint32_t> list;
                for (size_t i = 2; i < q.idx.size(); ++i) {
                    if (mode == TINYGLTF_MODE_TRIANGLE_FAN) list.insert(list.end(), {q.idx[0], q.idx[i - 1], q.idx[i]});
                    else if (i % 2 == 0) list.insert(list.end(), {q.idx[i - 2], q.idx[i - 1], q.idx[i]});
                    else list.insert(list.end(), {q.idx[i - 1], q.idx[i - 2], q.idx[i]});
                }
                q.idx = std::move(list);
            }
            for (uint32_t i : q.idx)
                if (i >= q.pos.size()) throw Error(Phase::Input, "cannot read '" + path + "': an index points past the vertices");
            for (glm::vec3& v : q.pos) v = glm::vec3(M * glm::dvec4(v, 1.0));
            for (glm::vec3& n : q.nrm) {
                const glm::dvec3 t = normalM * glm::dvec3(n);
                n = glm::length(t) > 0 ? glm::vec3(glm::normalize(t)) : glm::vec3(0.0f);
            }
            if (flip)
                for (size_t t = 0; t + 2 < q.idx.size(); t += 3) std::swap(q.idx[t + 1], q.idx[t + 2]);
            const uint32_t mat = p.material >= 0 && size_t(p.material) < m.materials.size() ? uint32_t(p.material) : defaultMaterial;
            if (!q.uv.empty()) {
                const glm::dmat3& T = uvTransform[mat];
                for (glm::vec2& uv : q.uv) uv = glm::vec2(T * glm::dvec3(uv, 1.0));
            }
            anyUv |= !q.uv.empty();
            anyColor |= !q.col.empty();
            prims.push_back(std::move(q));
            primMaterial.push_back(mat);
        }
    };
    // The default scene (or the first, or every root node when there is no scene), depth first.
    std::function<void(int, const glm::dmat4&, int)> visit = [&](int node, const glm::dmat4& parent, int depth) {
        if (node < 0 || size_t(node) >= m.nodes.size() || depth > 256) return;
        const glm::dmat4 M = parent * localMatrix(m.nodes[size_t(node)]);
        addMesh(m.nodes[size_t(node)].mesh, M);
        for (int c : m.nodes[size_t(node)].children) visit(c, M, depth + 1);
    };
    const int scene = m.defaultScene >= 0 ? m.defaultScene : (m.scenes.empty() ? -1 : 0);
    if (scene >= 0 && size_t(scene) < m.scenes.size()) {
        for (int n : m.scenes[size_t(scene)].nodes) visit(n, glm::dmat4(1.0), 0);
    } else {
        std::vector<bool> isChild(m.nodes.size(), false);
        for (const tinygltf::Node& n : m.nodes)
            for (int c : n.children)
                if (c >= 0 && size_t(c) < isChild.size()) isChild[size_t(c)] = true;
        for (size_t n = 0; n < m.nodes.size(); ++n)
            if (!isChild[n]) visit(int(n), glm::dmat4(1.0), 0);
    }
    for (const std::string& k : skipped) out.warnings.push_back("skipped the " + k + " primitives: felt grows on triangles");

    for (size_t i = 0; i < prims.size(); ++i) {
        Prim& q = prims[i];
        const uint32_t base0 = uint32_t(out.positions.size());
        out.positions.insert(out.positions.end(), q.pos.begin(), q.pos.end());
        if (q.nrm.size() != q.pos.size()) q.nrm.assign(q.pos.size(), glm::vec3(0.0f));  // computed below
        out.normals.insert(out.normals.end(), q.nrm.begin(), q.nrm.end());
        if (anyUv) {
            if (q.uv.size() != q.pos.size()) q.uv.assign(q.pos.size(), glm::vec2(0.0f));
            out.uvs.insert(out.uvs.end(), q.uv.begin(), q.uv.end());
        }
        if (anyColor) {
            if (q.col.size() != q.pos.size()) q.col.assign(q.pos.size(), glm::vec4(1.0f));
            out.colors.insert(out.colors.end(), q.col.begin(), q.col.end());
        }
        for (size_t t = 0; t + 2 < q.idx.size(); t += 3) {
            out.triangles.push_back({base0 + q.idx[t], base0 + q.idx[t + 1], base0 + q.idx[t + 2]});
            out.triangleMaterial.push_back(primMaterial[i]);
        }
    }
    return out;
}

}  // namespace

bool isModelFile(const std::string& path) {
    const std::string e = lower(fs::path(path).extension().string());
    return e == ".glb" || e == ".gltf" || e == ".obj" || e == ".fbx" || e == ".dae" || e == ".ply" || e == ".stl";
}

Model readModel(const std::string& path, double limitBytes) {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': no such file");
    if (fs::is_directory(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': is a directory");
    const std::string e = lower(fs::path(path).extension().string());
    Model m = e == ".glb" || e == ".gltf" ? readGltf(path, limitBytes) : detail::readAssimp(path, limitBytes);
    detail::finishModel(m, path);
    return m;
}

}  // namespace felt

namespace felt {

void writeModel(const std::string& path, const Model& m) {
    tinygltf::Model g;
    g.asset.version = "2.0";
    g.asset.generator = std::string("felt-sample ") + kVersion;
    tinygltf::Buffer buf;
    auto view = [&](const void* p, size_t n, int target) {
        while (buf.data.size() % 4) buf.data.push_back(0);
        tinygltf::BufferView bv;
        bv.buffer = 0;
        bv.byteOffset = buf.data.size();
        bv.byteLength = n;
        bv.target = target;
        const auto* b = static_cast<const unsigned char*>(p);
        buf.data.insert(buf.data.end(), b, b + n);
        g.bufferViews.push_back(bv);
        return int(g.bufferViews.size() - 1);
    };
    auto accessor = [&](int bv, int componentType, int type, size_t count) {
        tinygltf::Accessor a;
        a.bufferView = bv;
        a.componentType = componentType;
        a.type = type;
        a.count = count;
        g.accessors.push_back(a);
        return int(g.accessors.size() - 1);
    };
    for (const Texture& t : m.textures) {
        tinygltf::Image im;
        im.name = t.name;
        im.mimeType = "image/png";
        const std::string png = t.bytes.empty() || t.mimeType != "image/png" ? encodePng(t.image) : t.bytes;
        im.bufferView = view(png.data(), png.size(), 0);
        g.images.push_back(im);
        tinygltf::Texture tex;
        tex.source = int(g.images.size() - 1);
        g.textures.push_back(tex);
    }
    for (const Material& mat : m.materials) {
        tinygltf::Material gm;
        gm.name = mat.name;
        gm.pbrMetallicRoughness.baseColorFactor = {mat.baseColor.r, mat.baseColor.g, mat.baseColor.b, mat.baseColor.a};
        gm.pbrMetallicRoughness.baseColorTexture.index = mat.texture;
        gm.pbrMetallicRoughness.metallicFactor = 0.0;
        gm.pbrMetallicRoughness.roughnessFactor = 1.0;
        g.materials.push_back(gm);
    }
    const int pos = view(m.positions.data(), m.positions.size() * 12, TINYGLTF_TARGET_ARRAY_BUFFER);
    const int nrm = view(m.normals.data(), m.normals.size() * 12, TINYGLTF_TARGET_ARRAY_BUFFER);
    const int uv = m.uvs.empty() ? -1 : view(m.uvs.data(), m.uvs.size() * 8, TINYGLTF_TARGET_ARRAY_BUFFER);
    const int col = m.colors.empty() ? -1 : view(m.colors.data(), m.colors.size() * 16, TINYGLTF_TARGET_ARRAY_BUFFER);
    tinygltf::Mesh mesh;
    const int posAcc = accessor(pos, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, m.positions.size());
    g.accessors[size_t(posAcc)].minValues = {m.boundsMin.x, m.boundsMin.y, m.boundsMin.z};
    g.accessors[size_t(posAcc)].maxValues = {m.boundsMax.x, m.boundsMax.y, m.boundsMax.z};
    const int nrmAcc = accessor(nrm, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, m.normals.size());
    const int uvAcc = uv < 0 ? -1 : accessor(uv, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, m.uvs.size());
    const int colAcc = col < 0 ? -1 : accessor(col, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, m.colors.size());
    // One primitive per material, sharing the vertex accessors.
    for (uint32_t mat = 0; mat < m.materials.size(); ++mat) {
        std::vector<uint32_t> idx;
        for (size_t t = 0; t < m.triangles.size(); ++t)
            if (m.triangleMaterial[t] == mat) idx.insert(idx.end(), {m.triangles[t].x, m.triangles[t].y, m.triangles[t].z});
        if (idx.empty()) continue;
        tinygltf::Primitive p;
        p.mode = TINYGLTF_MODE_TRIANGLES;
        p.material = int(mat);
        p.attributes["POSITION"] = posAcc;
        p.attributes["NORMAL"] = nrmAcc;
        if (uvAcc >= 0) p.attributes["TEXCOORD_0"] = uvAcc;
        if (colAcc >= 0) p.attributes["COLOR_0"] = colAcc;
        p.indices = accessor(view(idx.data(), idx.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER), TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                             TINYGLTF_TYPE_SCALAR, idx.size());
        mesh.primitives.push_back(p);
    }
    g.meshes.push_back(mesh);
    g.buffers.push_back(buf);
    tinygltf::Node node;
    node.mesh = 0;
    g.nodes.push_back(node);
    tinygltf::Scene scene;
    scene.nodes = {0};
    g.scenes.push_back(scene);
    g.defaultScene = 0;
    tinygltf::TinyGLTF w;
    if (!w.WriteGltfSceneToFile(&g, path, true, true, false, true))
        throw Error(Phase::Output, "cannot write '" + path + "'");
}

}  // namespace felt
