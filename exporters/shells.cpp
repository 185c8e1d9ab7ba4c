// glTF 2.0 (.glb) export of the felt as shells (--geometry shells): the real-time technique for fur and
// moss (Lengyel, Praun, Finkelstein and Hoppe 2001, "Real-time fur over arbitrary surfaces"). Each shell
// is a quad at its layer group's height carrying what felt's own rasteriser drew of those layers
// (renderShells, src/preview.cpp): baked Eq. 5 lighting, straight alpha, an sRGB PNG.
//
//   nodes      "base" (an opaque quad in the preview's background colour, under every fibre), then one
//              node per shell, bottom to top: the order to draw them in ("over" is not commutative).
//              Their extras say so too: {"renderOrder": i} for clients that sort by it (three.js's
//              renderOrder, Babylon's alphaIndex), and the layers [first, end) each holds.
//   geometry   one quad (POSITION, NORMAL +Z, TEXCOORD_0, 6 indices) shared by every mesh; each node's
//              translation lifts it to its height. No COLOR_0: the texture carries the colour, so no
//              client's reading of vertex colours matters (Godot 3.2's is wrong, README).
//   materials  BLEND, double-sided, KHR_materials_unlit (not required: a client without it draws the
//              pbrMetallicRoughness fallback, metallic 0, roughness 1: lit, but the same texture);
//              linear filtering with mipmaps, clamped at the edges.
//
// --compress does not apply: the geometry is a few dozen bytes; the textures are PNG already.
#include "felt.h"
#include "json.h"

#include <cerrno>
#include <cstring>

namespace felt {

namespace {

constexpr int kFloat = 5126, kUnsignedShort = 5123, kTriangles = 4;
constexpr int kLinear = 9729, kLinearMipmapLinear = 9987, kClampToEdge = 33071;

size_t padded(size_t n) { return (n + 3) & ~size_t(3); }

std::string shellName(const Shell& s, size_t i) {
    char b[80];
    if (s.endLayer == s.firstLayer + 1) std::snprintf(b, sizeof b, "shell %02zu layer %u", i, s.firstLayer);
    else std::snprintf(b, sizeof b, "shell %02zu layers %u-%u", i, s.firstLayer, s.endLayer - 1);
    return b;
}

}  // namespace

GlbStats writeShellsGlb(const std::string& path, const ShellSet& set, const std::string& sourceName) {
    const size_t ns = set.shells.size();
    if (!ns) throw Error(Phase::Internal, "cannot write '" + path + "': no shells");
    // The textures, encoded in parallel (each PNG is independent).
    std::vector<std::string> png(ns);
    parallelFor(0, ns, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) png[i] = encodePng(set.shells[i].image);
    }, 1);

    // The quad at height 0, its corners counter-clockwise seen from +Z; v runs down the image (glTF), so
    // the top edge (+Y) has v = 0.
    const glm::vec2 lo = set.lo, hi = set.hi;
    const float pos[12] = {lo.x, lo.y, 0, hi.x, lo.y, 0, hi.x, hi.y, 0, lo.x, hi.y, 0};
    const float nrm[12] = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
    const float uv[8] = {0, 1, 1, 1, 1, 0, 0, 0};
    const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
    struct Run { const void* p; size_t n; };
    std::vector<Run> runs = {{pos, sizeof pos}, {nrm, sizeof nrm}, {uv, sizeof uv}, {idx, sizeof idx}};
    for (const std::string& p : png) runs.push_back({p.data(), p.size()});
    std::vector<size_t> at;
    size_t bin = 0;
    for (const Run& r : runs) {
        at.push_back(bin);
        bin += padded(r.n);
    }

    const bool base = set.base.a > 0.0f;
    JsonWriter j;
    j.beginObject();
    j.key("asset").beginObject().field("version", "2.0").field("generator", std::string("felt ") + kVersion);
    j.key("extras").beginObject().field("source", sourceName).field("geometry", "shells").endObject().endObject();
    j.key("extensionsUsed").beginArray().string("KHR_materials_unlit").endArray();
    j.field("scene", 0);
    const size_t first = base ? 1 : 0, root = first + ns;
    j.key("scenes").beginArray().beginObject().field("name", sourceName);
    j.key("nodes").beginArray().number(root).endArray().endObject().endArray();

    auto translation = [&](float z) {
        const double t[3] = {0.0, 0.0, double(z)};
        j.key("translation").vec3(t);
    };
    j.key("nodes").beginArray();
    if (base) {
        j.beginObject().field("name", "base").field("mesh", size_t(0));
        translation(set.baseHeight);
        j.key("extras").beginObject().field("renderOrder", 0).endObject().endObject();
    }
    for (size_t i = 0; i < ns; ++i) {
        const Shell& s = set.shells[i];
        j.beginObject().field("name", shellName(s, i)).field("mesh", first + i);
        translation(s.height);
        j.key("extras").beginObject().field("renderOrder", int(first + i));
        j.key("layers").beginArray().number(size_t(s.firstLayer)).number(size_t(s.endLayer)).endArray().endObject();
        j.endObject();
    }
    j.beginObject().field("name", "felt").key("children").beginArray();
    for (size_t i = 0; i < first + ns; ++i) j.number(i);
    j.endArray().endObject().endArray();

    j.key("meshes").beginArray();
    for (size_t m = 0; m < first + ns; ++m) {
        j.beginObject().field("name", m < first ? std::string("base") : shellName(set.shells[m - first], m - first));
        j.key("primitives").beginArray().beginObject();
        j.key("attributes").beginObject().field("POSITION", 0).field("NORMAL", 1).field("TEXCOORD_0", 2).endObject();
        j.field("indices", 3).field("material", m).field("mode", kTriangles).endObject().endArray().endObject();
    }
    j.endArray();

    const double pmin[3] = {lo.x, lo.y, 0.0}, pmax[3] = {hi.x, hi.y, 0.0};
    j.key("accessors").beginArray();
    j.beginObject().field("bufferView", 0).field("componentType", kFloat).field("count", 4).field("type", "VEC3");
    j.key("min").vec3(pmin).key("max").vec3(pmax).endObject();
    j.beginObject().field("bufferView", 1).field("componentType", kFloat).field("count", 4).field("type", "VEC3").endObject();
    j.beginObject().field("bufferView", 2).field("componentType", kFloat).field("count", 4).field("type", "VEC2").endObject();
    j.beginObject().field("bufferView", 3).field("componentType", kUnsignedShort).field("count", 6).field("type", "SCALAR").endObject();
    j.endArray();

    j.key("bufferViews").beginArray();
    const int strides[3] = {12, 12, 8};
    for (size_t r = 0; r < runs.size(); ++r) {
        j.beginObject().field("buffer", 0).field("byteOffset", at[r]).field("byteLength", runs[r].n);
        if (r < 3) j.field("byteStride", strides[r]).field("target", 34962);
        else if (r == 3) j.field("target", 34963);
        j.endObject();
    }
    j.endArray();

    j.key("samplers").beginArray().beginObject().field("magFilter", kLinear).field("minFilter", kLinearMipmapLinear);
    j.field("wrapS", kClampToEdge).field("wrapT", kClampToEdge).endObject().endArray();
    j.key("images").beginArray();
    for (size_t i = 0; i < ns; ++i) j.beginObject().field("bufferView", 4 + i).field("mimeType", "image/png").endObject();
    j.endArray();
    j.key("textures").beginArray();
    for (size_t i = 0; i < ns; ++i) j.beginObject().field("sampler", 0).field("source", i).endObject();
    j.endArray();

    j.key("materials").beginArray();
    if (base) {
        j.beginObject().field("name", "felt base").key("pbrMetallicRoughness").beginObject().key("baseColorFactor").beginArray();
        for (int k = 0; k < 4; ++k) j.number(double(set.base[k]));
        j.endArray().field("metallicFactor", 0).field("roughnessFactor", 1).endObject();
        if (set.base.a < 1.0f) j.field("alphaMode", "BLEND");
        j.field("doubleSided", true);
        j.key("extensions").beginObject().key("KHR_materials_unlit").beginObject().endObject().endObject();
        j.endObject();
    }
    for (size_t i = 0; i < ns; ++i) {
        j.beginObject().field("name", shellName(set.shells[i], i)).key("pbrMetallicRoughness").beginObject();
        j.key("baseColorTexture").beginObject().field("index", i).endObject();
        j.field("metallicFactor", 0).field("roughnessFactor", 1).endObject();
        j.field("alphaMode", "BLEND").field("doubleSided", true);
        j.key("extensions").beginObject().key("KHR_materials_unlit").beginObject().endObject().endObject();
        j.endObject();
    }
    j.endArray();
    j.key("buffers").beginArray().beginObject().field("byteLength", bin).endObject().endArray();
    j.endObject();

    // The GLB container: header, JSON chunk padded with spaces, BIN chunk, each run padded with zeros.
    std::string json = j.str();
    while (json.size() % 4) json += ' ';
    const uint64_t total = 12 + 8 + json.size() + 8 + bin;
    if (total > 0xFFFFFFFFull)
        throw Error(Phase::Output, "cannot write '" + path + "': " + std::to_string(total) + " bytes is past the 4 GiB a GLB can hold");
    std::string file;
    file.reserve(size_t(total));
    auto u32 = [&](uint32_t v) { file.append(reinterpret_cast<const char*>(&v), 4); };
    u32(0x46546C67u);  // "glTF"
    u32(2u);
    u32(uint32_t(total));
    u32(uint32_t(json.size()));
    u32(0x4E4F534Au);  // "JSON"
    file += json;
    u32(uint32_t(bin));
    u32(0x004E4942u);  // "BIN\0"
    for (const Run& r : runs) {
        file.append(static_cast<const char*>(r.p), r.n);
        file.append(padded(r.n) - r.n, '\0');
    }
    writeFileBytes(path, file.data(), file.size());

    GlbStats st;
    st.bytes = file.size();
    st.primitives = first + ns;
    st.vertices = 4 * (first + ns);   // what a client builds: one quad per mesh
    st.indices = 6 * (first + ns);
    st.shells.textures = ns;
    st.shells.width = size_t(set.shells[0].image.width);
    st.shells.height = size_t(set.shells[0].image.height);
    for (size_t i = 0; i < ns; ++i) {
        const Shell& s = set.shells[i];
        st.shells.imageBytes += png[i].size();
        st.shells.gpuBytes += 4.0 * s.image.width * s.image.height * 4.0 / 3.0;
        st.shells.layers.push_back({s.firstLayer, s.endLayer});
        st.shells.heights.push_back(s.height);
    }
    return st;
}

}  // namespace felt
