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
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <set>
#include <sys/stat.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace felt {

// ------------------------------------------------------------------------------------------------
// The files a model names: read only beside it (docs/usage.md), and only regular files.

namespace detail {

namespace {
// A regular file opened for reading, its size in st. O_NONBLOCK: opening a FIFO for reading would
// otherwise wait for a writer, forever; fstat then refuses it, a device, a socket or a folder.
int openRegular(const std::string& path, const std::string& label, struct stat& st) {
    auto bad = [&](const std::string& why) { return Error(Phase::Input, "cannot open '" + label + "': " + why); };
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
    if (fd < 0) throw bad(errno == ENOENT || errno == ENOTDIR ? "no such file" : std::strerror(errno));
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        const bool dir = S_ISDIR(st.st_mode);
        ::close(fd);
        throw bad(dir ? "is a folder" : "is not a regular file (a device, FIFO or socket)");
    }
    return fd;
}
}  // namespace

void checkRegularFile(const std::string& path, const std::string& label) {
    struct stat st {};
    ::close(openRegular(path, label, st));
}

std::string readRegularFile(const std::string& path, const std::string& label) {
    struct stat st {};
    const int fd = openRegular(path, label, st);
    std::string out(size_t(st.st_size), '\0');
    size_t got = 0;
    while (got < out.size()) {
        const ssize_t n = ::read(fd, out.data() + got, out.size() - got);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        got += size_t(n);
    }
    ::close(fd);
    out.resize(got);
    return out;
}

std::string percentDecoded(const std::string& uri) {
    auto hex = [](char c) { return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1; };
    std::string o;
    for (size_t i = 0; i < uri.size(); ++i) {
        if (uri[i] == '+') { o += ' '; continue; }  // as tinygltf decodes it, so both name one file
        if (uri[i] == '%' && i + 2 < uri.size() && hex(uri[i + 1]) >= 0 && hex(uri[i + 2]) >= 0) {
            o += char(hex(uri[i + 1]) * 16 + hex(uri[i + 2]));
            i += 2;
            continue;
        }
        o += uri[i];
    }
    return o;
}

namespace {
// Is canonical path f dir itself or under it?
bool inside(const fs::path& f, const fs::path& dir) {
    auto a = f.begin();
    for (auto b = dir.begin(); b != dir.end(); ++b, ++a) {
        if (b->empty()) continue;  // a trailing separator
        if (a == f.end() || *a != *b) return false;
    }
    return true;
}
}  // namespace

ModelFolders::ModelFolders(const std::string& modelPath, const std::string& allowDir) : model(modelPath) {
    std::error_code ec;
    const fs::path dir = fs::path(modelPath).parent_path();
    const fs::path own = fs::weakly_canonical(dir.empty() ? fs::path(".") : dir, ec);
    if (!ec) allowed.push_back(own.string());
    if (!allowDir.empty()) {
        const fs::path extra = fs::canonical(allowDir, ec);
        if (!ec) allowed.push_back(extra.string());
    }
}

std::string ModelFolders::refusal(const std::string& file, const std::string& ref, const std::string& what) const {
    const std::string named = "its " + what + " '" + ref + "'";
    std::error_code ec;
    const fs::path real = fs::canonical(file, ec);  // links and ".." resolved, nothing opened
    if (ec) return named + " is missing";
    bool ok = false;
    for (const std::string& d : allowed) ok = ok || inside(real, d);
    if (!ok)
        return named + " is outside the model's folder (felt reads only files beside a model; --allow-dir DIR allows another folder)";
    struct stat st {};
    if (::stat(real.c_str(), &st) != 0) return named + " is missing";
    if (!S_ISREG(st.st_mode)) return named + (S_ISDIR(st.st_mode) ? " is a folder" : " is not a regular file (a device, FIFO or socket)");
    return "";
}

std::string ModelFolders::read(const std::string& file, const std::string& ref, const std::string& what) const {
    if (std::string why = refusal(file, ref, what); !why.empty()) throw Error(Phase::Input, "cannot read '" + model + "': " + why);
    std::error_code ec;
    const fs::path real = fs::canonical(file, ec);
    try {
        return readRegularFile(real.string(), ref);  // the canonical path checked above; opened without blocking
    } catch (const Error&) {
        throw Error(Phase::Input, "cannot read '" + model + "': its " + what + " '" + ref + "' cannot be read as a regular file");
    }
}

}  // namespace detail

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

// A glTF document's non-negative integer property (an index, offset, length, count): a negative number,
// a fraction, a string or a number past 2^64 is the file's error, named, not an exception of the JSON
// library (which felt would report as internal).
size_t uintOf(const nlohmann::json& o, const char* key, size_t def, const std::string& path, bool required = false) {
    auto bad = [&](const std::string& what) { return Error(Phase::Input, "cannot read '" + path + "': '" + key + "' " + what); };
    if (!o.is_object() || !o.contains(key)) {
        if (required) throw bad("is missing");
        return def;
    }
    const nlohmann::json& v = o[key];
    if (v.is_number_unsigned()) return v.get<size_t>();
    if (v.is_number_integer() && v.get<int64_t>() >= 0) return size_t(v.get<int64_t>());
    throw bad("is not a non-negative integer");
}

// a * b and a + b, or false when they pass size_t (a count of 2^62 + 64 times a stride of 4 is 256).
bool mulFits(size_t a, size_t b, size_t& r) { return !__builtin_mul_overflow(a, b, &r); }
bool addFits(size_t a, size_t b, size_t& r) { return !__builtin_add_overflow(a, b, &r); }
// [off, off + len) within size bytes, without forming off + len (which wraps for an off near 2^64).
bool within(size_t off, size_t len, size_t size) { return len <= size && off <= size - len; }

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
        uint32_t version = 0, len = 0, jlen = 0, jtype = 0;
        std::memcpy(&version, bytes.data() + 4, 4);
        // A glTF 1.0 binary (KHR_binary_glTF, version 1) has another layout: say so, not "truncated".
        if (version != 2)
            throw bad("a GLB of version " + std::to_string(version) + "; felt reads glTF 2.0 (convert a glTF 1.0 file first, e.g. with Blender or gltf-pipeline)");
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
    const detail::ModelFolders& folders;
    fs::path dir;
    std::vector<std::string> data;  // per buffer, loaded on demand
    std::vector<bool> loaded;
    std::string decoded;            // the new buffer
    size_t newBuffer = 0;
    std::set<std::string> skipped;  // compressed primitives of other modes than triangles, dropped

    Decompressor(Glb& glb, const std::string& p, const detail::ModelFolders& f) : g(glb), path(p), folders(f), dir(fs::path(p).parent_path()) {
        data.resize(g.doc.contains("buffers") && g.doc["buffers"].is_array() ? g.doc["buffers"].size() : 0);
        loaded.assign(data.size(), false);
        newBuffer = data.size();
    }
    Error bad(const std::string& what) const { return Error(Phase::Input, "cannot read '" + path + "': " + what); }
    size_t uint(const json& o, const char* key, size_t def, bool required = false) const { return uintOf(o, key, def, path, required); }

    // The bytes of buffer b: the GLB's BIN for a uri-less buffer 0, else its file (beside the model) or
    // data: URI.
    const std::string& bufferBytes(size_t b) {
        if (b == newBuffer) return decoded;
        if (b >= data.size()) throw bad("buffer " + std::to_string(b) + " does not exist");
        if (loaded[b]) return data[b];
        const json& B = g.doc["buffers"][b];
        if (!B.is_object() || !B.contains("uri")) {
            if (g.binary && b == 0) return g.bin;
            throw bad("buffer " + std::to_string(b) + " has no data");
        }
        if (!B["uri"].is_string()) throw bad("buffer " + std::to_string(b) + "'s uri is not a string");
        const std::string uri = B["uri"].get<std::string>();
        if (uri.rfind("data:", 0) == 0) throw bad("compressed data in a data: URI buffer is not supported");
        data[b] = folders.read((dir / detail::percentDecoded(uri)).string(), uri, "buffer");
        loaded[b] = true;
        return data[b];
    }
    // The bytes of bufferView v.
    std::string_view viewBytes(size_t v) {
        const json& views = g.doc.contains("bufferViews") ? g.doc["bufferViews"] : json();
        if (!views.is_array() || v >= views.size()) throw bad("bufferView " + std::to_string(v) + " does not exist");
        const json& bv = views[v];
        const std::string& src = bufferBytes(uint(bv, "buffer", 0, true));
        const size_t off = uint(bv, "byteOffset", 0), len = uint(bv, "byteLength", 0, true);
        if (!within(off, len, src.size())) throw bad("bufferView " + std::to_string(v) + " reaches past its buffer");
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

    // libmeshoptimizer asserts its preconditions (an abort, or a write past the block when the
    // assertions are compiled out), so every one is checked here first (meshoptimizer 0.18:
    // vertexcodec.cpp, indexcodec.cpp, vertexfilter.cpp; the EXT_meshopt_compression spec), and the
    // decoded size count x stride against what len compressed bytes can hold, before it is allocated.
    void checkMeshopt(const std::string& mode, const std::string& filter, size_t stride, size_t count, size_t len) const {
        auto no = [&](const std::string& what) { return bad("meshopt: " + what); };
        if (mode != "ATTRIBUTES" && mode != "TRIANGLES" && mode != "INDICES") throw no("unknown mode '" + mode + "'");
        if (filter != "NONE" && filter != "OCTAHEDRAL" && filter != "QUATERNION" && filter != "EXPONENTIAL") throw no("unknown filter '" + filter + "'");
        const std::string at = " (mode " + mode + ", byteStride " + std::to_string(stride) + ")";
        if (mode == "ATTRIBUTES" && (stride == 0 || stride > 256 || stride % 4 != 0)) throw no("byteStride must be a multiple of 4 up to 256" + at);
        if (mode != "ATTRIBUTES" && stride != 2 && stride != 4) throw no("byteStride must be 2 or 4" + at);
        if (mode == "TRIANGLES" && count % 3 != 0) throw no("a TRIANGLES count must be a multiple of 3" + at);
        if (filter != "NONE" && mode != "ATTRIBUTES") throw no("filter " + filter + " is for ATTRIBUTES only" + at);
        if (filter == "OCTAHEDRAL" && stride != 4 && stride != 8) throw no("filter OCTAHEDRAL needs byteStride 4 or 8" + at);
        if (filter == "QUATERNION" && stride != 8) throw no("filter QUATERNION needs byteStride 8" + at);
        if (count == 0) throw no("count is 0");
        size_t bytes = 0;
        if (!mulFits(count, stride, bytes)) throw no("count x byteStride passes 2^64" + at);
        // The most len bytes can decode to. ATTRIBUTES: each 16 bytes of a byte column cost at least 2
        // header bits (64x); TRIANGLES: header, a code byte per triangle and 16 bytes of table; INDICES:
        // header, a byte per index and a 4-byte tail (the decoders' own first checks, made before the
        // output is allocated instead of after).
        size_t most = 0;
        if (mode == "ATTRIBUTES") most = mulFits(len, 64, most) ? most : SIZE_MAX;
        else if (mode == "TRIANGLES") most = len < 17 ? 0 : (len - 17) * 3;
        else most = len < 5 ? 0 : len - 5;
        if (mode != "ATTRIBUTES") most = mulFits(most, stride, most) ? most : SIZE_MAX;
        if (bytes > most)
            throw no("count " + std::to_string(count) + " x byteStride " + std::to_string(stride) + " is more than " +
                     std::to_string(len) + " compressed bytes can hold");
    }

    bool meshopt() {
        json& d = g.doc;
        bool any = false;
        if (!d.contains("bufferViews") || !d["bufferViews"].is_array()) return false;
        for (json& bv : d["bufferViews"]) {
            if (!(bv.is_object() && bv.contains("extensions") && bv["extensions"].is_object() &&
                  bv["extensions"].contains("EXT_meshopt_compression")))
                continue;
            any = true;
            const json e = bv["extensions"]["EXT_meshopt_compression"];
            const size_t off = uint(e, "byteOffset", 0), len = uint(e, "byteLength", 0, true);
            const size_t stride = uint(e, "byteStride", 0, true), count = uint(e, "count", 0, true);
            const std::string mode = e.value("mode", std::string("ATTRIBUTES")), filter = e.value("filter", std::string("NONE"));
            checkMeshopt(mode, filter, stride, count, len);
            const std::string& src = bufferBytes(uint(e, "buffer", 0, true));
            if (!within(off, len, src.size())) throw bad("meshopt: a bufferView's compressed range reaches past its buffer");
            std::string out(count * stride, '\0');  // checkMeshopt: no wrap, and bounded by len
            const auto* in = reinterpret_cast<const unsigned char*>(src.data() + off);
            int rc = -1;
            if (mode == "ATTRIBUTES") rc = meshopt_decodeVertexBuffer(out.data(), count, stride, in, len);
            else if (mode == "TRIANGLES") rc = meshopt_decodeIndexBuffer(out.data(), count, stride, in, len);
            else rc = meshopt_decodeIndexSequence(out.data(), count, stride, in, len);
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
                const size_t mode = uint(prim, "mode", 4);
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
                const std::string_view bytes = viewBytes(uint(e, "bufferView", 0, true));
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
                    const size_t id = it.value().is_number_unsigned() ? it.value().get<size_t>() : SIZE_MAX;
                    const draco::PointAttribute* a = id <= UINT32_MAX ? m->GetAttributeByUniqueId(uint32_t(id)) : nullptr;
                    if (!a) throw bad("Draco: attribute " + it.key() + " is missing");
                    const size_t ai = uintOf(prim["attributes"], it.key().c_str(), 0, path, true);
                    if (!d.contains("accessors") || !d["accessors"].is_array() || ai >= d["accessors"].size())
                        throw bad("Draco: attribute " + it.key() + "'s accessor does not exist");
                    json& acc = d["accessors"][ai];
                    const size_t ct = uint(acc, "componentType", 5126);
                    const int comps = componentsOf(acc.is_object() && acc.contains("type") && acc["type"].is_string() ? acc["type"].get<std::string>() : "");
                    if (comps == 0) throw bad("Draco: attribute " + it.key() + "'s accessor has no known type");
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
    const size_t element = size_t(csize * r.components);
    r.stride = bv.byteStride ? bv.byteStride : element;
    // The last element's end, and every bound, without a sum that could wrap (offsets near 2^64).
    size_t need = 0;
    if (r.count && !(mulFits(r.count - 1, r.stride, need) && addFits(need, element, need))) throw bad("count x byteStride passes 2^64");
    if (!within(bv.byteOffset, bv.byteLength, b.data.size())) throw bad("its bufferView reaches past its buffer");
    if (!within(a.byteOffset, need, bv.byteLength)) throw bad("reaches past its bufferView");
    r.data = b.data.data() + bv.byteOffset + a.byteOffset;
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

// tinygltf's file access, replaced: every file it would read (a buffer's or an image's URI, already
// percent-decoded and joined to the model's folder) goes through ModelFolders, and nothing is looked
// for in the working directory (tinygltf's fallback when a file is not beside the model).
struct GuardedFiles {
    const detail::ModelFolders* folders = nullptr;
    std::string base;     // the model's folder as tinygltf joins it
    std::string refused;  // the first refusal, thrown once tinygltf returns
};
bool guardedExists(const std::string& file, void* user) {
    // The model's own folder comes first in tinygltf's search; a file missing there is missing (no
    // fallback to the working directory).
    const auto* g = static_cast<const GuardedFiles*>(user);
    return g->base.empty() || file.rfind(g->base, 0) == 0;
}
std::string guardedExpand(const std::string& file, void*) { return file; }
bool guardedRead(std::vector<unsigned char>* out, std::string* err, const std::string& file, void* user) {
    auto* g = static_cast<GuardedFiles*>(user);
    std::string ref = file;
    if (!g->base.empty() && ref.rfind(g->base + "/", 0) == 0) ref = ref.substr(g->base.size() + 1);
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(file, ec))) {
        if (err) *err += "no such file";
        return false;
    }
    try {
        const std::string bytes = g->folders->read(file, ref, "file");
        out->assign(bytes.begin(), bytes.end());
        return true;
    } catch (const Error& e) {
        if (g->refused.empty()) g->refused = e.what();
        if (err) *err += e.what();
        return false;
    }
}
bool guardedWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
    if (err) *err += "felt writes no file while reading a model";
    return false;
}

// Every buffer and image URI of the document that is not a data: URI, checked before tinygltf reads
// any: outside the model's folder (after percent-decoding), or not a regular file, is refused naming the
// URI as the file writes it. A missing file is left to the readers (an unused image may be missing).
void checkUris(const nlohmann::json& doc, const std::string& path, const detail::ModelFolders& folders) {
    const fs::path dir = fs::path(path).parent_path();
    for (const char* key : {"buffers", "images"}) {
        if (!doc.contains(key) || !doc[key].is_array()) continue;
        for (const nlohmann::json& o : doc[key]) {
            if (!o.is_object() || !o.contains("uri") || !o["uri"].is_string()) continue;
            const std::string uri = o["uri"].get<std::string>();
            if (uri.rfind("data:", 0) == 0) continue;
            const fs::path file = dir / detail::percentDecoded(uri);
            std::error_code ec;
            if (!fs::exists(fs::symlink_status(file, ec))) continue;
            if (std::string why = folders.refusal(file.string(), uri, std::string(key) == "buffers" ? "buffer" : "image"); !why.empty())
                throw Error(Phase::Input, "cannot read '" + path + "': " + why);
        }
    }
}

// A material factor glTF bounds to [0, 1] (baseColorFactor): clamped, NaN to the default 1, so that
// 1e39 (a float's infinity) never reaches the output's JSON as "inf". Returns whether it was changed.
bool unitFactor(double given, float& to) {
    const double v = std::isnan(given) ? 1.0 : std::clamp(given, 0.0, 1.0);
    to = float(v);
    return v != given;
}

// The file through felt's own decoding (Draco, meshopt, the URIs checked) into tinygltf, which reads
// buffers and images only through the guarded callbacks. Returns the folder URIs resolve against.
std::string loadGltf(const std::string& path, const detail::ModelFolders& folders, tinygltf::Model& m, std::set<std::string>& skipped) {
    const std::string bytes = detail::readRegularFile(path, path);
    Glb g = splitContainer(bytes, path);
    Decompressor decompress(g, path, folders);
    bool decoded = false;
    std::string doc;
    try {
        decoded = decompress.run();
        checkUris(g.doc, path, folders);
        if (decoded) doc = joinContainer(g);
    } catch (const nlohmann::json::exception& e) {
        // A property of the wrong kind (a string for an index, an object for an array) in the parts felt
        // decodes itself: the file's error.
        throw Error(Phase::Input, "cannot read '" + path + "': not valid glTF (" + std::string(e.what()) + ")");
    }
    skipped = decompress.skipped;
    const std::string& given = decoded ? doc : bytes;
    if (given.size() > UINT32_MAX) throw Error(Phase::Input, "cannot read '" + path + "': its decoded glTF is past 4 GiB");
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(keepEncoded, nullptr);
    loader.SetStoreOriginalJSONForExtrasAndExtensions(false);
    GuardedFiles guard;
    guard.folders = &folders;
    guard.base = fs::path(path).parent_path().string();
    loader.SetFsCallbacks(tinygltf::FsCallbacks{guardedExists, guardedExpand, guardedRead, guardedWrite, &guard});
    std::string err, warn;
    const std::string& base = guard.base;
    const bool ok = g.binary ? loader.LoadBinaryFromMemory(&m, &err, &warn, reinterpret_cast<const unsigned char*>(given.data()), unsigned(given.size()), base)
                             : loader.LoadASCIIFromString(&m, &err, &warn, given.data(), unsigned(given.size()), base);
    if (!guard.refused.empty()) throw Error(Phase::Input, guard.refused);
    auto firstLine = [](std::string e) {
        if (auto nl = e.find('\n'); nl != std::string::npos) e.resize(nl);
        return e;
    };
    if (!ok) throw Error(Phase::Input, "cannot read '" + path + "': " + (err.empty() ? std::string("not a readable glTF file") : firstLine(err)));
    return base;
}

// A loaded glTF into felt's Model: its materials and their base colour textures, then every triangle
// primitive of the scene's meshes in world space, joined.
class GltfToModel {
public:
    GltfToModel(const tinygltf::Model& m, const std::string& path, const std::string& base, double limitBytes, std::set<std::string> skipped)
        : m_(m), path_(path), base_(base), limitBytes_(limitBytes), skipped_(std::move(skipped)), textureOfImage_(m.images.size(), -1) {}
    Model run();

private:
    int texture(int texIndex);
    void materials();
    void primitive(const tinygltf::Primitive& p, const glm::dmat4& M, const glm::dmat3& normalM, bool flip);
    void mesh(int meshIndex, const glm::dmat4& M);
    void scene();
    void join();

    const tinygltf::Model& m_;
    const std::string& path_;
    const std::string& base_;
    const double limitBytes_;
    std::set<std::string> skipped_;     // primitive kinds left out, for one warning each
    Model out_;
    std::vector<int> textureOfImage_;   // per glTF image, its texture in out_ (-1: none yet)
    std::vector<glm::dmat3> uvTransform_;  // per material (KHR_texture_transform)
    uint32_t defaultMaterial_ = 0;
    bool anyUv_ = false, anyColor_ = false;
    std::vector<Prim> prims_;
    std::vector<uint32_t> primMaterial_;
};

// Textures: one per glTF image that a material's baseColorTexture names.
int GltfToModel::texture(int texIndex) {
    if (texIndex < 0 || size_t(texIndex) >= m_.textures.size()) return -1;
    const tinygltf::Texture& t = m_.textures[size_t(texIndex)];
    const int src = t.source;
    if (src < 0 || size_t(src) >= m_.images.size()) return -1;
    if (textureOfImage_[size_t(src)] >= 0) return textureOfImage_[size_t(src)];
    const tinygltf::Image& im = m_.images[size_t(src)];
    Texture tex;
    tex.name = !im.uri.empty() && im.uri.rfind("data:", 0) != 0 ? im.uri : (im.name.empty() ? "image " + std::to_string(src) : im.name);
    if (im.image.empty()) {
        const std::string file = im.uri.empty() ? tex.name : (fs::path(base_) / im.uri).string();
        throw Error(Phase::Input, "cannot read '" + path_ + "': its texture '" + file + "' is missing or empty");
    }
    tex.bytes.assign(im.image.begin(), im.image.end());
    tex.mimeType = im.mimeType.empty() ? (mimeExtension("", im.uri) == ".jpg" ? "image/jpeg" : "image/png") : im.mimeType;
    tex.image = decodeImage(tex.name + mimeExtension(im.mimeType, im.uri), tex.bytes, limitBytes_);
    if (t.sampler >= 0 && size_t(t.sampler) < m_.samplers.size()) {
        auto wrap = [](int w) { return w == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE ? Texture::Clamp : w == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? Texture::Mirror : Texture::Repeat; };
        tex.wrapU = wrap(m_.samplers[size_t(t.sampler)].wrapS);
        tex.wrapV = wrap(m_.samplers[size_t(t.sampler)].wrapT);
    }
    out_.textures.push_back(std::move(tex));
    return textureOfImage_[size_t(src)] = int(out_.textures.size() - 1);
}

void GltfToModel::materials() {
    for (const tinygltf::Material& mat : m_.materials) {
        Material mm;
        mm.name = mat.name;
        const auto& f = mat.pbrMetallicRoughness.baseColorFactor;
        if (f.size() == 4) {
            bool changed = false;
            for (int k = 0; k < 4; ++k) changed |= unitFactor(f[size_t(k)], mm.baseColor[k]);
            if (changed) out_.warnings.push_back("material '" + mat.name + "': its baseColorFactor is past [0, 1] (glTF's range), clamped");
        }
        mm.texture = texture(mat.pbrMetallicRoughness.baseColorTexture.index);
        if (mat.pbrMetallicRoughness.baseColorTexture.texCoord != 0 && mm.texture >= 0)
            out_.warnings.push_back("material '" + mat.name + "' maps its texture with TEXCOORD_" +
                                    std::to_string(mat.pbrMetallicRoughness.baseColorTexture.texCoord) + "; felt reads TEXCOORD_0");
        uvTransform_.push_back(textureTransform(mat.pbrMetallicRoughness.baseColorTexture.extensions));
        out_.materials.push_back(mm);
    }
    defaultMaterial_ = uint32_t(out_.materials.size());
    out_.materials.push_back(Material{glm::vec4(1.0f), -1, "default"});
    uvTransform_.push_back(glm::dmat3(1.0));
}

// One primitive's triangles (strips and fans as lists), its attributes, in world space by M.
void GltfToModel::primitive(const tinygltf::Primitive& p, const glm::dmat4& M, const glm::dmat3& normalM, bool flip) {
    const int mode = p.mode < 0 ? TINYGLTF_MODE_TRIANGLES : p.mode;
    if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN) {
        skipped_.insert(mode == TINYGLTF_MODE_POINTS ? "points" : "lines");
        return;
    }
    Prim q;
    auto attr = [&](const char* name) { auto it = p.attributes.find(name); return it == p.attributes.end() ? -1 : it->second; };
    if (attr("POSITION") < 0) throw Error(Phase::Input, "cannot read '" + path_ + "': a primitive has no POSITION");
    q.pos = readVec<3>(access(m_, attr("POSITION"), path_));
    if (attr("NORMAL") >= 0) q.nrm = readVec<3>(access(m_, attr("NORMAL"), path_));
    if (attr("TEXCOORD_0") >= 0) q.uv = readVec<2>(access(m_, attr("TEXCOORD_0"), path_));
    if (attr("COLOR_0") >= 0) q.col = readVec<4>(access(m_, attr("COLOR_0"), path_), 1.0f);
    if (p.indices >= 0) {
        const Accessed ia = access(m_, p.indices, path_);
        // glTF's index types; a signed byte or short would be read as 4 bytes, past the buffer's end.
        if ((ia.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && ia.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
             ia.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) || ia.components != 1)
            throw Error(Phase::Input, "cannot read '" + path_ + "': accessor " + std::to_string(p.indices) +
                                          ": indices must be unsigned bytes, shorts or ints (SCALAR)");
        q.idx = readIndices(ia);
        q.hasIdx = true;
    }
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
        if (i >= q.pos.size()) throw Error(Phase::Input, "cannot read '" + path_ + "': an index points past the vertices");
    for (glm::vec3& v : q.pos) v = glm::vec3(M * glm::dvec4(v, 1.0));
    for (glm::vec3& n : q.nrm) {
        const glm::dvec3 t = normalM * glm::dvec3(n);
        n = glm::length(t) > 0 ? glm::vec3(glm::normalize(t)) : glm::vec3(0.0f);
    }
    if (flip)
        for (size_t t = 0; t + 2 < q.idx.size(); t += 3) std::swap(q.idx[t + 1], q.idx[t + 2]);
    const uint32_t mat = p.material >= 0 && size_t(p.material) < m_.materials.size() ? uint32_t(p.material) : defaultMaterial_;
    if (!q.uv.empty()) {
        const glm::dmat3& T = uvTransform_[mat];
        for (glm::vec2& uv : q.uv) uv = glm::vec2(T * glm::dvec3(uv, 1.0));
    }
    anyUv_ |= !q.uv.empty();
    anyColor_ |= !q.col.empty();
    prims_.push_back(std::move(q));
    primMaterial_.push_back(mat);
}

void GltfToModel::mesh(int meshIndex, const glm::dmat4& M) {
    if (meshIndex < 0 || size_t(meshIndex) >= m_.meshes.size()) return;
    const glm::dmat3 normalM = glm::transpose(glm::inverse(glm::dmat3(M)));
    const bool flip = glm::determinant(glm::dmat3(M)) < 0.0;
    for (const tinygltf::Primitive& p : m_.meshes[size_t(meshIndex)].primitives) primitive(p, M, normalM, flip);
}

// The default scene (or the first, or every root node when there is no scene), depth first.
void GltfToModel::scene() {
    std::function<void(int, const glm::dmat4&, int)> visit = [&](int node, const glm::dmat4& parent, int depth) {
        if (node < 0 || size_t(node) >= m_.nodes.size() || depth > 256) return;
        const glm::dmat4 M = parent * localMatrix(m_.nodes[size_t(node)]);
        mesh(m_.nodes[size_t(node)].mesh, M);
        for (int c : m_.nodes[size_t(node)].children) visit(c, M, depth + 1);
    };
    const int scene = m_.defaultScene >= 0 ? m_.defaultScene : (m_.scenes.empty() ? -1 : 0);
    if (scene >= 0 && size_t(scene) < m_.scenes.size()) {
        for (int n : m_.scenes[size_t(scene)].nodes) visit(n, glm::dmat4(1.0), 0);
    } else {
        std::vector<bool> isChild(m_.nodes.size(), false);
        for (const tinygltf::Node& n : m_.nodes)
            for (int c : n.children)
                if (c >= 0 && size_t(c) < isChild.size()) isChild[size_t(c)] = true;
        for (size_t n = 0; n < m_.nodes.size(); ++n)
            if (!isChild[n]) visit(int(n), glm::dmat4(1.0), 0);
    }
    for (const std::string& k : skipped_) out_.warnings.push_back("skipped the " + k + " primitives: felt grows on triangles");
}

// The primitives as one vertex list (missing normals computed later, missing UVs and colours filled when
// any primitive has them) and one triangle list with each triangle's material.
void GltfToModel::join() {
    for (size_t i = 0; i < prims_.size(); ++i) {
        Prim& q = prims_[i];
        const uint32_t base0 = uint32_t(out_.positions.size());
        out_.positions.insert(out_.positions.end(), q.pos.begin(), q.pos.end());
        if (q.nrm.size() != q.pos.size()) q.nrm.assign(q.pos.size(), glm::vec3(0.0f));  // computed below
        out_.normals.insert(out_.normals.end(), q.nrm.begin(), q.nrm.end());
        if (anyUv_) {
            if (q.uv.size() != q.pos.size()) q.uv.assign(q.pos.size(), glm::vec2(0.0f));
            out_.uvs.insert(out_.uvs.end(), q.uv.begin(), q.uv.end());
        }
        if (anyColor_) {
            if (q.col.size() != q.pos.size()) q.col.assign(q.pos.size(), glm::vec4(1.0f));
            out_.colors.insert(out_.colors.end(), q.col.begin(), q.col.end());
        }
        for (size_t t = 0; t + 2 < q.idx.size(); t += 3) {
            out_.triangles.push_back({base0 + q.idx[t], base0 + q.idx[t + 1], base0 + q.idx[t + 2]});
            out_.triangleMaterial.push_back(primMaterial_[i]);
        }
    }
}

Model GltfToModel::run() {
    materials();
    scene();
    join();
    return std::move(out_);
}

Model readGltf(const std::string& path, const detail::ModelFolders& folders, double limitBytes) {
    tinygltf::Model m;
    std::set<std::string> skipped;
    const std::string base = loadGltf(path, folders, m, skipped);
    return GltfToModel(m, path, base, limitBytes, std::move(skipped)).run();
}

}  // namespace

bool isModelFile(const std::string& path) {
    const std::string e = lower(fs::path(path).extension().string());
    return e == ".glb" || e == ".gltf" || e == ".obj" || e == ".fbx" || e == ".dae" || e == ".ply" || e == ".stl";
}

namespace {

// What no reader may hand on, whatever the file holds (after finishModel, which has dropped the
// triangles with a non-finite corner):
// - a non-finite vertex: dropped, and the vertices after it renumbered. Dropped rather than the model
//   refused, as its triangles are: one bad vertex of a scan should not cost the whole model, and once
//   no triangle uses it the vertex is just bytes, but bytes the core's POSITION accessor would carry as
//   NaN (and its min/max as null) into the output;
// - a colour outside [0, 1] (glTF's range for baseColorFactor and COLOR_0): clamped, NaN to 1, so that
//   1e39 (a float's infinity) never reaches the output as "inf";
// - a model whose extent passes a float (1e38 and -1e38 in one model): refused, nothing can be grown on it.
void sanitize(Model& m, const std::string& path) {
    auto finite3 = [](const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
    size_t bad = 0;
    for (const glm::vec3& p : m.positions) bad += finite3(p) ? 0 : 1;
    if (bad) {
        std::vector<uint32_t> to(m.positions.size(), UINT32_MAX);
        size_t kept = 0;
        for (size_t v = 0; v < m.positions.size(); ++v) {
            if (!finite3(m.positions[v])) continue;
            to[v] = uint32_t(kept);
            m.positions[kept] = m.positions[v];
            if (v < m.normals.size()) m.normals[kept] = m.normals[v];
            if (v < m.uvs.size()) m.uvs[kept] = m.uvs[v];
            if (v < m.colors.size()) m.colors[kept] = m.colors[v];
            ++kept;
        }
        m.positions.resize(kept);
        if (m.normals.size() > kept) m.normals.resize(kept);
        if (m.uvs.size() > kept) m.uvs.resize(kept);
        if (m.colors.size() > kept) m.colors.resize(kept);
        for (glm::uvec3& t : m.triangles) t = glm::uvec3(to[t.x], to[t.y], to[t.z]);  // finishModel kept finite corners only
        m.warnings.push_back("dropped " + std::to_string(bad) + " vertices with NaN or infinite positions");
    }
    auto unit = [](float x) { return std::isnan(x) ? 1.0f : std::clamp(x, 0.0f, 1.0f); };
    size_t colours = 0;
    for (glm::vec4& c : m.colors)
        for (int k = 0; k < 4; ++k)
            if (unit(c[k]) != c[k]) { c[k] = unit(c[k]); ++colours; }
    if (colours) m.warnings.push_back("clamped " + std::to_string(colours) + " vertex colour values to [0, 1]");
    for (Material& mat : m.materials) {
        bool changed = false;
        for (int k = 0; k < 4; ++k)
            if (unit(mat.baseColor[k]) != mat.baseColor[k]) { mat.baseColor[k] = unit(mat.baseColor[k]); changed = true; }
        if (changed) m.warnings.push_back("material '" + mat.name + "': its base colour is past [0, 1], clamped");
    }
    const glm::vec3 ext = m.boundsMax - m.boundsMin;
    if (!finite3(ext) || !std::isfinite(m.area))
        throw Error(Phase::Input, "'" + path + "' spans more than a 32-bit float holds (its positions reach +-3.4e38)");
}

}  // namespace

Model readModel(const std::string& path, const std::string& allowDir, double limitBytes) {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': no such file");
    if (fs::is_directory(path, ec)) throw Error(Phase::Input, "cannot open '" + path + "': is a directory");
    const detail::ModelFolders folders(path, allowDir);
    const std::string e = lower(fs::path(path).extension().string());
    Model m;
    if (e == ".glb" || e == ".gltf") {
        m = readGltf(path, folders, limitBytes);
    } else {
        detail::checkRegularFile(path, path);  // not a FIFO or a device: Assimp would block on one
        m = detail::readAssimp(path, folders, limitBytes);
    }
    detail::finishModel(m, path);
    sanitize(m, path);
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
