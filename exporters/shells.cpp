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
//              client's reading of vertex colours matters (Godot 3.2's is wrong, docs/clients.md).
//   materials  BLEND, double-sided, KHR_materials_unlit (not required: a client without it draws the
//              pbrMetallicRoughness fallback, metallic 0, roughness 1: lit, but the same texture);
//              linear filtering with mipmaps, clamped at the edges. Hashed shells (ShellSet::alpha,
//              --shell-alpha hashed: every texel's alpha 0 or 1): MASK, alphaCutoff 0.5, no mipmaps,
//              so any draw order gives the same picture. Lit (--material lit: the wool's own colours
//              baked): no unlit, KHR_materials_sheen (ShellSet::sheen), on the shells and a sculpture's
//              core (its COLOR_0 then the model's colour alone); an image's base quad stays unlit.
//              A lit shell also has a normalTexture, its felt's relief (Shell::normal: tangent space,
//              an RGB PNG read as data), so an engine's light shows the strands' texture.
//
// A sculpture (ShellSet::offsetNormals): node "core" first, the model as writeGlb writes it (opaque, its
// baked light in COLOR_0, its own textures), then one node per shell: the model's triangles, its NORMAL
// and TEXCOORD_0 shared, and per shell a POSITION of every vertex moved by the shell's height along its
// offset normal; the textures lie in the model's UV space, so their sampler repeats as glTF's default.
// Where the shells have an atlas of their own (ShellSet::atlas: the model's UVs overlap), the shells'
// vertices are the atlas's (a model vertex split per chart): their own indices, NORMAL (the model's, per
// atlas vertex), TEXCOORD_0 (the atlas, so every client reads it) and POSITION, a clamped sampler; the
// core keeps the model's UVs for its own texture.
//
// --compress does not apply: the geometry is a few dozen bytes (a sculpture's: the model's, once per
// shell); the textures are PNG already.
#include "felt.h"
#include "glb_internal.h"
#include "json.h"

#include <cerrno>
#include <cstring>

namespace felt {

namespace {

constexpr int kFloat = 5126, kUnsignedShort = 5123, kUnsignedInt = 5125, kTriangles = 4;
constexpr int kLinear = 9729, kLinearMipmapLinear = 9987, kClampToEdge = 33071;

size_t padded(size_t n) { return (n + 3) & ~size_t(3); }

std::string shellName(const Shell& s, size_t i) {
    char b[80];
    if (s.endLayer == s.firstLayer + 1) std::snprintf(b, sizeof b, "shell %02zu layer %u", i, s.firstLayer);
    else std::snprintf(b, sizeof b, "shell %02zu layers %u-%u", i, s.firstLayer, s.endLayer - 1);
    return b;
}

}  // namespace

GlbStats writeShellsGlb(const OutputPath& out, const ShellSet& set, const std::string& sourceName, const Model* core,
                        const LitFibers* lit) {
    const std::string& path = out.path;
    const size_t ns = set.shells.size();
    if (!ns) throw Error(Phase::Internal, "cannot write '" + path + "': no shells");
    const bool surface = !set.offsetNormals.empty();
    const bool atlas = surface && !set.atlas.empty();
    if (surface && (!core || !lit || set.offsetNormals.size() != core->positions.size() || core->uvs.size() != core->positions.size()))
        throw Error(Phase::Internal, "cannot write '" + path + "': a sculpture's shells need its model, with UVs, and its light");
    if (atlas && (set.atlas.triangles.size() != core->triangles.size() || set.atlas.uv.size() != set.atlas.vertex.size()))
        throw Error(Phase::Internal, "cannot write '" + path + "': the shells' atlas is not of this model");
    // The textures, encoded in parallel (each PNG is independent).
    // --material lit: the shells' normal maps after them (data PNGs, RGB as is).
    size_t nn = 0;
    for (const Shell& sh : set.shells) nn += !sh.normal.pixels.empty();
    if (nn && (nn != ns || set.material != MaterialKind::Lit))
        throw Error(Phase::Internal, "cannot write '" + path + "': normal maps are for every shell of a lit set or none");
    std::vector<std::string> png(ns + nn);
    parallelFor(0, ns + nn, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) png[i] = i < ns ? encodePng(set.shells[i].image) : encodeDataPng(set.shells[i - ns].normal);
    }, 1);

    // The BIN: runs, each a bufferView. An image's: the quad at height 0, its corners counter-clockwise
    // seen from +Z; v runs down the image (glTF), so the top edge (+Y) has v = 0.
    struct Run { const void* p; size_t n; int stride; int target; };
    std::vector<Run> runs;
    const glm::vec2 lo = set.lo, hi = set.hi;
    const float pos[12] = {lo.x, lo.y, 0, hi.x, lo.y, 0, hi.x, hi.y, 0, lo.x, hi.y, 0};
    const float nrm[12] = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
    const float uv[8] = {0, 1, 1, 1, 1, 0, 0, 0};
    const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
    detail::CoreOut co;
    std::vector<uint32_t> tris;                      // a sculpture's shells: every triangle
    std::vector<glm::vec3> atlasNormals;             // the shells' own NORMAL, with an atlas
    std::vector<std::vector<glm::vec3>> moved(surface ? ns : 0);
    size_t nv = 4, ni = 6;
    double plo[3] = {lo.x, lo.y, 0.0}, phi[3] = {hi.x, hi.y, 0.0};
    std::vector<std::array<double, 6>> shellBox;     // per shell: min, max of its POSITION
    size_t shellRun = 0;                             // a sculpture: where the shells' runs start
    const bool litMaterial = set.material == MaterialKind::Lit, hashed = set.alpha == ShellAlpha::Hashed;
    if (surface) {
        co = detail::encodeCore(*core, *lit, !litMaterial);
        for (const detail::CoreOut::Run& r : co.runs) runs.push_back({r.p, r.n, 0, 0});
        const size_t vertexRuns = co.uvs ? 4 : 3;
        const int strides[4] = {12, 12, 8, 4};
        for (size_t r = 0; r < runs.size(); ++r) {
            const bool image = r >= runs.size() - co.images;
            runs[r].stride = r < vertexRuns ? strides[r] : 0;
            runs[r].target = r < vertexRuns ? 34962 : image ? 0 : 34963;
        }
        nv = atlas ? set.atlas.vertex.size() : core->positions.size();
        auto modelVertex = [&](size_t v) { return atlas ? size_t(set.atlas.vertex[v]) : v; };
        tris.reserve(core->triangles.size() * 3);
        for (const glm::uvec3& t : atlas ? set.atlas.triangles : core->triangles) tris.insert(tris.end(), {t.x, t.y, t.z});
        ni = tris.size();
        shellRun = runs.size();
        runs.push_back({tris.data(), tris.size() * 4, 0, 34963});
        if (atlas) {
            atlasNormals.resize(nv);
            for (size_t v = 0; v < nv; ++v) atlasNormals[v] = core->normals[modelVertex(v)];
            runs.push_back({atlasNormals.data(), nv * 12, 12, 34962});
            runs.push_back({set.atlas.uv.data(), nv * 8, 8, 34962});
        }
        for (size_t i = 0; i < ns; ++i) {
            moved[i].resize(nv);
            std::array<double, 6> b = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
            for (size_t v = 0; v < nv; ++v) {
                const size_t mv = modelVertex(v);
                moved[i][v] = core->positions[mv] + set.offsetNormals[mv] * set.shells[i].height;
                for (int k = 0; k < 3; ++k) {
                    b[size_t(k)] = std::min(b[size_t(k)], double(moved[i][v][k]));
                    b[size_t(k) + 3] = std::max(b[size_t(k) + 3], double(moved[i][v][k]));
                }
            }
            shellBox.push_back(b);
            runs.push_back({moved[i].data(), nv * 12, 12, 34962});
        }
    } else {
        runs = {{pos, sizeof pos, 12, 34962}, {nrm, sizeof nrm, 12, 34962}, {uv, sizeof uv, 8, 34962}, {idx, sizeof idx, 0, 34963}};
    }
    const size_t firstPng = runs.size();
    for (const std::string& p : png) runs.push_back({p.data(), p.size(), 0, 0});
    std::vector<size_t> at;
    size_t bin = 0;
    for (const Run& r : runs) {
        at.push_back(bin);
        bin += padded(r.n);
    }

    // Nodes: the base (an image's quad, a sculpture's core) first, then the shells, under one root.
    const bool base = surface || set.base.a > 0.0f;
    JsonWriter j;
    j.beginObject();
    j.key("asset").beginObject().field("version", "2.0").field("generator", std::string("felt ") + kVersion);
    j.key("extras").beginObject().field("source", sourceName).field("geometry", "shells").endObject().endObject();
    // Unlit: the baked shells and core, and an image's base quad (the preview's background, not felt).
    const bool anyUnlit = !litMaterial || (!surface && base);
    j.key("extensionsUsed").beginArray();
    if (anyUnlit) j.string("KHR_materials_unlit");
    if (litMaterial) j.string("KHR_materials_sheen");
    j.endArray();
    j.field("scene", 0);
    const size_t first = base ? 1 : 0, root = first + ns;
    j.key("scenes").beginArray().beginObject().field("name", sourceName);
    j.key("nodes").beginArray().number(root).endArray().endObject().endArray();

    auto translation = [&](float z) {
        if (surface) return;  // a sculpture's shells carry their offsets in their positions
        const double t[3] = {0.0, 0.0, double(z)};
        j.key("translation").vec3(t);
    };
    j.key("nodes").beginArray();
    if (base) {
        j.beginObject().field("name", surface ? "core" : "base").field("mesh", size_t(0));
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

    // Accessors. An image's: 0 POSITION, 1 NORMAL, 2 TEXCOORD_0, 3 indices, one per run. A sculpture's:
    // the core's (POSITION, NORMAL, TEXCOORD_0, COLOR_0, one index list per material used), the shells'
    // indices (with an atlas: then their NORMAL and TEXCOORD_0), then each shell's POSITION.
    size_t coreIdx0 = 0, shellIdx = 3, shellPos0 = 0, shellNormal = 1, shellUv = 2;
    j.key("accessors").beginArray();
    if (surface) {
        detail::coreAccessors(j, *core, co, 0);
        coreIdx0 = 4;
        size_t view = shellRun;
        shellIdx = coreIdx0 + (view - 4 - co.images);
        j.beginObject().field("bufferView", view++).field("componentType", kUnsignedInt).field("count", ni).field("type", "SCALAR").endObject();
        shellPos0 = shellIdx + 1;
        if (atlas) {
            shellNormal = shellIdx + 1;
            shellUv = shellIdx + 2;
            shellPos0 = shellIdx + 3;
            j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv).field("type", "VEC3").endObject();
            j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv).field("type", "VEC2").endObject();
        }
        for (size_t i = 0; i < ns; ++i) {
            const double* b = shellBox[i].data();
            j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv).field("type", "VEC3");
            j.key("min").vec3(b).key("max").vec3(b + 3).endObject();
        }
    } else {
        j.beginObject().field("bufferView", 0).field("componentType", kFloat).field("count", 4).field("type", "VEC3");
        j.key("min").vec3(plo).key("max").vec3(phi).endObject();
        j.beginObject().field("bufferView", 1).field("componentType", kFloat).field("count", 4).field("type", "VEC3").endObject();
        j.beginObject().field("bufferView", 2).field("componentType", kFloat).field("count", 4).field("type", "VEC2").endObject();
        j.beginObject().field("bufferView", 3).field("componentType", kUnsignedShort).field("count", 6).field("type", "SCALAR").endObject();
    }
    j.endArray();

    // Meshes: the base's (a sculpture's core: a primitive per material used), then one per shell.
    // Materials: the base's first (a sculpture's: one per model material), then one per shell.
    const size_t baseMaterials = surface ? core->materials.size() : base ? 1 : 0;
    j.key("meshes").beginArray();
    if (base) {
        j.beginObject().field("name", surface ? "core" : "base").key("primitives").beginArray();
        if (surface) {
            size_t a = coreIdx0;
            for (size_t mat = 0; mat < co.indices.size(); ++mat) {
                if (co.indices[mat].empty()) continue;
                j.beginObject().key("attributes").beginObject().field("POSITION", 0).field("NORMAL", 1).field("TEXCOORD_0", 2);
                j.field("COLOR_0", 3).endObject().field("indices", a++).field("material", mat).field("mode", kTriangles).endObject();
            }
        } else {
            j.beginObject().key("attributes").beginObject().field("POSITION", 0).field("NORMAL", 1).field("TEXCOORD_0", 2).endObject();
            j.field("indices", 3).field("material", size_t(0)).field("mode", kTriangles).endObject();
        }
        j.endArray().endObject();
    }
    for (size_t i = 0; i < ns; ++i) {
        j.beginObject().field("name", shellName(set.shells[i], i)).key("primitives").beginArray().beginObject();
        j.key("attributes").beginObject().field("POSITION", surface ? shellPos0 + i : 0).field("NORMAL", shellNormal).field("TEXCOORD_0", shellUv).endObject();
        j.field("indices", shellIdx).field("material", baseMaterials + i).field("mode", kTriangles).endObject().endArray().endObject();
    }
    j.endArray();

    j.key("bufferViews").beginArray();
    for (size_t r = 0; r < runs.size(); ++r) {
        j.beginObject().field("buffer", 0).field("byteOffset", at[r]).field("byteLength", runs[r].n);
        if (runs[r].stride) j.field("byteStride", runs[r].stride);
        if (runs[r].target) j.field("target", runs[r].target);
        j.endObject();
    }
    j.endArray();

    // Samplers: 0 the shells' (an image's and an atlas's clamped at its edges, a sculpture's repeating over its UVs),
    // then the core textures' own. Images and textures: the shells', then the core's.
    const size_t coreImages = surface ? co.images : 0;
    // Hashed shells are sampled without mipmaps: a mip level's texel is the mean of 0s and 1s, which the
    // cutoff would turn back into 0 or 1 by majority, thinning sparse strands and filling dense ones from
    // afar; the level-0 texels keep each its own coverage at any distance (at the cost of shimmer).
    j.key("samplers").beginArray().beginObject().field("magFilter", kLinear).field("minFilter", hashed ? kLinear : kLinearMipmapLinear);
    if (!surface || atlas) j.field("wrapS", kClampToEdge).field("wrapT", kClampToEdge);
    j.endObject();
    if (surface) detail::coreSamplers(j, *core);
    j.endArray();
    j.key("images").beginArray();
    for (size_t i = 0; i < ns; ++i) j.beginObject().field("bufferView", firstPng + i).field("mimeType", "image/png").endObject();
    for (size_t i = 0; i < coreImages; ++i)
        j.beginObject().field("bufferView", shellRun - coreImages + i).field("mimeType", co.mime[i]).endObject();
    for (size_t i = 0; i < nn; ++i) j.beginObject().field("bufferView", firstPng + ns + i).field("mimeType", "image/png").endObject();
    j.endArray();
    j.key("textures").beginArray();
    for (size_t i = 0; i < ns; ++i) j.beginObject().field("sampler", 0).field("source", i).endObject();
    for (size_t i = 0; i < coreImages; ++i) j.beginObject().field("sampler", 1 + i).field("source", ns + i).endObject();
    for (size_t i = 0; i < nn; ++i) j.beginObject().field("sampler", 0).field("source", ns + coreImages + i).endObject();
    j.endArray();

    j.key("materials").beginArray();
    if (surface) {
        detail::coreMaterials(j, *core, ns, litMaterial ? &set.sheen : nullptr);  // the core's textures follow the shells'
    } else if (base) {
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
        if (nn) j.key("normalTexture").beginObject().field("index", ns + coreImages + i).endObject();
        if (hashed) j.field("alphaMode", "MASK").field("alphaCutoff", 0.5);  // every texel's alpha is 0 or 1
        else j.field("alphaMode", "BLEND");
        j.field("doubleSided", true);
        j.key("extensions").beginObject();
        if (litMaterial) detail::sheenExtension(j, set.sheen, long(i));
        else j.key("KHR_materials_unlit").beginObject().endObject();
        j.endObject();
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
    writeFileBytes(out, file.data(), file.size());

    GlbStats st;
    st.bytes = file.size();
    if (surface) {
        // The felt's (the shells'), and the core apart, as writeGlb counts them.
        st.primitives = ns;
        st.vertices = nv * ns;
        st.indices = ni * ns;
        st.core.vertices = core->positions.size();
        st.core.triangles = core->triangles.size();
        for (const std::vector<uint32_t>& list : co.indices) st.core.primitives += !list.empty();
    } else {
        st.primitives = first + ns;
        st.vertices = 4 * (first + ns);   // what a client builds: one quad per mesh
        st.indices = 6 * (first + ns);
    }
    st.shells.textures = ns;
    st.shells.width = size_t(set.shells[0].image.width);
    st.shells.height = size_t(set.shells[0].image.height);
    for (size_t i = 0; i < ns; ++i) {
        const Shell& s = set.shells[i];
        st.shells.imageBytes += png[i].size() + (nn ? png[ns + i].size() : 0);
        st.shells.gpuBytes += (nn ? 2.0 : 1.0) * 4.0 * s.image.width * s.image.height * 4.0 / 3.0;
        st.shells.layers.push_back({s.firstLayer, s.endLayer});
        st.shells.heights.push_back(s.height);
    }
    return st;
}

}  // namespace felt
