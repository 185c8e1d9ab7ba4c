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

#include <algorithm>
#include <array>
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

// The writer, one glTF object at a time: the textures encoded and the BIN's runs laid out first (their
// positions are what every bufferView, accessor and image refers to), then the JSON's objects in the order
// glTF lists them, then the container and the stats.
class ShellsGlb {
public:
    ShellsGlb(const ShellSet& set, const Model* core, const LitFibers* lit, const std::string& path)
        : set_(set), core_(core), lit_(lit), path_(path), ns_(set.shells.size()), surface_(!set.offsetNormals.empty()),
          atlas_(surface_ && !set.atlas.empty()), lit_material_(set.material == MaterialKind::Lit),
          hashed_(set.alpha == ShellAlpha::Hashed), base_(surface_ || set.base.a > 0.0f) {
        check();
        encodeTextures();
        if (surface_) layOutSculpture();
        else layOutImage();
        for (const std::string& p : png_) runs_.push_back({p.data(), p.size(), 0, 0});
        for (const Run& r : runs_) {
            at_.push_back(bin_);
            bin_ += padded(r.n);
        }
    }
    // The file's bytes: the JSON chunk of every object, then the BIN.
    std::string bytes(const std::string& sourceName);
    GlbStats stats(size_t bytes) const;

private:
    struct Run { const void* p; size_t n; int stride; int target; };
    void check() const;
    void encodeTextures();
    void layOutImage();
    void layOutSculpture();
    void header(JsonWriter& j, const std::string& sourceName) const;
    void nodes(JsonWriter& j) const;
    void accessors(JsonWriter& j);
    void meshes(JsonWriter& j) const;
    void bufferViews(JsonWriter& j) const;
    void textures(JsonWriter& j) const;
    void materials(JsonWriter& j) const;
    std::string container(std::string json) const;

    const ShellSet& set_;
    const Model* core_;
    const LitFibers* lit_;
    const std::string& path_;
    const size_t ns_;
    const bool surface_, atlas_, lit_material_, hashed_, base_;
    size_t nn_ = 0;                                  // normal maps (--material lit): one per shell or none
    std::vector<std::string> png_;                   // the shells' textures, then their normal maps
    std::vector<Run> runs_;                          // the BIN's runs, each a bufferView
    std::vector<size_t> at_;                         // each run's offset in the BIN
    size_t bin_ = 0;
    size_t firstPng_ = 0;                            // the first texture's run
    // An image's geometry: the quad at height 0, its corners counter-clockwise seen from +Z; v runs down the
    // image (glTF), so the top edge (+Y) has v = 0.
    float pos_[12] = {}, plo_[3] = {}, phi_[3] = {};
    static constexpr float kNormals[12] = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
    static constexpr float kUvs[8] = {0, 1, 1, 1, 1, 0, 0, 0};
    static constexpr uint16_t kIndices[6] = {0, 1, 2, 0, 2, 3};
    // A sculpture's: the core as writeGlb writes it, every triangle of the shells, with an atlas their own
    // NORMAL, and per shell the moved positions and their box.
    detail::CoreOut co_;
    std::vector<uint32_t> tris_;
    std::vector<glm::vec3> atlasNormals_;
    std::vector<std::vector<glm::vec3>> moved_;
    std::vector<std::array<double, 6>> shellBox_;
    size_t nv_ = 4, ni_ = 6;                         // the shells' vertices and indices (each)
    size_t shellRun_ = 0;                            // a sculpture: where the shells' runs start
    // Accessor indices the meshes refer to (accessors()).
    size_t coreIdx0_ = 0, shellIdx_ = 3, shellPos0_ = 0, shellNormal_ = 1, shellUv_ = 2;
};

void ShellsGlb::check() const {
    if (!ns_) throw Error(Phase::Internal, "cannot write '" + path_ + "': no shells");
    if (surface_ && (!core_ || !lit_ || set_.offsetNormals.size() != core_->positions.size() || core_->uvs.size() != core_->positions.size()))
        throw Error(Phase::Internal, "cannot write '" + path_ + "': a sculpture's shells need its model, with UVs, and its light");
    if (atlas_ && (set_.atlas.triangles.size() != core_->triangles.size() || set_.atlas.uv.size() != set_.atlas.vertex.size()))
        throw Error(Phase::Internal, "cannot write '" + path_ + "': the shells' atlas is not of this model");
}

// The textures, encoded in parallel (each PNG is independent); --material lit: the shells' normal maps
// after them (data PNGs, RGB as is).
void ShellsGlb::encodeTextures() {
    for (const Shell& sh : set_.shells) nn_ += !sh.normal.pixels.empty();
    if (nn_ && (nn_ != ns_ || !lit_material_))
        throw Error(Phase::Internal, "cannot write '" + path_ + "': normal maps are for every shell of a lit set or none");
    png_.resize(ns_ + nn_);
    parallelFor(0, ns_ + nn_, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) png_[i] = i < ns_ ? encodePng(set_.shells[i].image) : encodeDataPng(set_.shells[i - ns_].normal);
    }, 1);
}

void ShellsGlb::layOutImage() {
    const glm::vec2 lo = set_.lo, hi = set_.hi;
    const float pos[12] = {lo.x, lo.y, 0, hi.x, lo.y, 0, hi.x, hi.y, 0, lo.x, hi.y, 0};
    std::copy(pos, pos + 12, pos_);
    plo_[0] = lo.x, plo_[1] = lo.y, phi_[0] = hi.x, phi_[1] = hi.y;
    runs_ = {{pos_, sizeof pos_, 12, 34962}, {kNormals, sizeof kNormals, 12, 34962}, {kUvs, sizeof kUvs, 8, 34962},
             {kIndices, sizeof kIndices, 0, 34963}};
    firstPng_ = runs_.size();
}

void ShellsGlb::layOutSculpture() {
    const Model& core = *core_;
    co_ = detail::encodeCore(core, *lit_, !lit_material_);
    for (const detail::CoreOut::Run& r : co_.runs) runs_.push_back({r.p, r.n, 0, 0});
    const size_t vertexRuns = co_.uvs ? 4 : 3;
    const int strides[4] = {12, 12, 8, 4};
    for (size_t r = 0; r < runs_.size(); ++r) {
        const bool image = r >= runs_.size() - co_.images;
        runs_[r].stride = r < vertexRuns ? strides[r] : 0;
        runs_[r].target = r < vertexRuns ? 34962 : image ? 0 : 34963;
    }
    nv_ = atlas_ ? set_.atlas.vertex.size() : core.positions.size();
    auto modelVertex = [&](size_t v) { return atlas_ ? size_t(set_.atlas.vertex[v]) : v; };
    tris_.reserve(core.triangles.size() * 3);
    for (const glm::uvec3& t : atlas_ ? set_.atlas.triangles : core.triangles) tris_.insert(tris_.end(), {t.x, t.y, t.z});
    ni_ = tris_.size();
    shellRun_ = runs_.size();
    runs_.push_back({tris_.data(), tris_.size() * 4, 0, 34963});
    if (atlas_) {
        atlasNormals_.resize(nv_);
        for (size_t v = 0; v < nv_; ++v) atlasNormals_[v] = core.normals[modelVertex(v)];
        runs_.push_back({atlasNormals_.data(), nv_ * 12, 12, 34962});
        runs_.push_back({set_.atlas.uv.data(), nv_ * 8, 8, 34962});
    }
    moved_.resize(ns_);
    for (size_t i = 0; i < ns_; ++i) {
        moved_[i].resize(nv_);
        std::array<double, 6> b = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
        for (size_t v = 0; v < nv_; ++v) {
            const size_t mv = modelVertex(v);
            moved_[i][v] = core.positions[mv] + set_.offsetNormals[mv] * set_.shells[i].height;
            for (int k = 0; k < 3; ++k) {
                b[size_t(k)] = std::min(b[size_t(k)], double(moved_[i][v][k]));
                b[size_t(k) + 3] = std::max(b[size_t(k) + 3], double(moved_[i][v][k]));
            }
        }
        shellBox_.push_back(b);
        runs_.push_back({moved_[i].data(), nv_ * 12, 12, 34962});
    }
    firstPng_ = runs_.size();
}

void ShellsGlb::header(JsonWriter& j, const std::string& sourceName) const {
    j.key("asset").beginObject().field("version", "2.0").field("generator", std::string("felt ") + kVersion);
    j.key("extras").beginObject().field("source", sourceName).field("geometry", "shells").endObject().endObject();
    // Unlit: the baked shells and core, and an image's base quad (the preview's background, not felt).
    const bool anyUnlit = !lit_material_ || (!surface_ && base_);
    j.key("extensionsUsed").beginArray();
    if (anyUnlit) j.string("KHR_materials_unlit");
    if (lit_material_) j.string("KHR_materials_sheen");
    j.endArray();
    j.field("scene", 0);
    const size_t root = (base_ ? 1 : 0) + ns_;
    j.key("scenes").beginArray().beginObject().field("name", sourceName);
    j.key("nodes").beginArray().number(root).endArray().endObject().endArray();
}

// Nodes: the base (an image's quad, a sculpture's core) first, then the shells, under one root.
void ShellsGlb::nodes(JsonWriter& j) const {
    const size_t first = base_ ? 1 : 0;
    auto translation = [&](float z) {
        if (surface_) return;  // a sculpture's shells carry their offsets in their positions
        const double t[3] = {0.0, 0.0, double(z)};
        j.key("translation").vec3(t);
    };
    j.key("nodes").beginArray();
    if (base_) {
        j.beginObject().field("name", surface_ ? "core" : "base").field("mesh", size_t(0));
        translation(set_.baseHeight);
        j.key("extras").beginObject().field("renderOrder", 0).endObject().endObject();
    }
    for (size_t i = 0; i < ns_; ++i) {
        const Shell& s = set_.shells[i];
        j.beginObject().field("name", shellName(s, i)).field("mesh", first + i);
        translation(s.height);
        j.key("extras").beginObject().field("renderOrder", int(first + i));
        j.key("layers").beginArray().number(size_t(s.firstLayer)).number(size_t(s.endLayer)).endArray().endObject();
        j.endObject();
    }
    j.beginObject().field("name", "felt").key("children").beginArray();
    for (size_t i = 0; i < first + ns_; ++i) j.number(i);
    j.endArray().endObject().endArray();
}

// Accessors. An image's: 0 POSITION, 1 NORMAL, 2 TEXCOORD_0, 3 indices, one per run. A sculpture's: the
// core's (POSITION, NORMAL, TEXCOORD_0, COLOR_0, one index list per material used), the shells' indices
// (with an atlas: then their NORMAL and TEXCOORD_0), then each shell's POSITION.
void ShellsGlb::accessors(JsonWriter& j) {
    j.key("accessors").beginArray();
    if (surface_) {
        detail::coreAccessors(j, *core_, co_, 0);
        coreIdx0_ = 4;
        size_t view = shellRun_;
        shellIdx_ = coreIdx0_ + (view - 4 - co_.images);
        j.beginObject().field("bufferView", view++).field("componentType", kUnsignedInt).field("count", ni_).field("type", "SCALAR").endObject();
        shellPos0_ = shellIdx_ + 1;
        if (atlas_) {
            shellNormal_ = shellIdx_ + 1;
            shellUv_ = shellIdx_ + 2;
            shellPos0_ = shellIdx_ + 3;
            j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv_).field("type", "VEC3").endObject();
            j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv_).field("type", "VEC2").endObject();
        }
        for (size_t i = 0; i < ns_; ++i) {
            const double* b = shellBox_[i].data();
            j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv_).field("type", "VEC3");
            j.key("min").vec3(b).key("max").vec3(b + 3).endObject();
        }
    } else {
        const double lo[3] = {plo_[0], plo_[1], 0.0}, hi[3] = {phi_[0], phi_[1], 0.0};
        j.beginObject().field("bufferView", 0).field("componentType", kFloat).field("count", 4).field("type", "VEC3");
        j.key("min").vec3(lo).key("max").vec3(hi).endObject();
        j.beginObject().field("bufferView", 1).field("componentType", kFloat).field("count", 4).field("type", "VEC3").endObject();
        j.beginObject().field("bufferView", 2).field("componentType", kFloat).field("count", 4).field("type", "VEC2").endObject();
        j.beginObject().field("bufferView", 3).field("componentType", kUnsignedShort).field("count", 6).field("type", "SCALAR").endObject();
    }
    j.endArray();
}

// Meshes: the base's (a sculpture's core: a primitive per material used), then one per shell. Materials:
// the base's first (a sculpture's: one per model material), then one per shell.
void ShellsGlb::meshes(JsonWriter& j) const {
    const size_t baseMaterials = surface_ ? core_->materials.size() : base_ ? 1 : 0;
    j.key("meshes").beginArray();
    if (base_) {
        j.beginObject().field("name", surface_ ? "core" : "base").key("primitives").beginArray();
        if (surface_) {
            size_t a = coreIdx0_;
            for (size_t mat = 0; mat < co_.indices.size(); ++mat) {
                if (co_.indices[mat].empty()) continue;
                j.beginObject().key("attributes").beginObject().field("POSITION", 0).field("NORMAL", 1).field("TEXCOORD_0", 2);
                j.field("COLOR_0", 3).endObject().field("indices", a++).field("material", mat).field("mode", kTriangles).endObject();
            }
        } else {
            j.beginObject().key("attributes").beginObject().field("POSITION", 0).field("NORMAL", 1).field("TEXCOORD_0", 2).endObject();
            j.field("indices", 3).field("material", size_t(0)).field("mode", kTriangles).endObject();
        }
        j.endArray().endObject();
    }
    for (size_t i = 0; i < ns_; ++i) {
        j.beginObject().field("name", shellName(set_.shells[i], i)).key("primitives").beginArray().beginObject();
        j.key("attributes").beginObject().field("POSITION", surface_ ? shellPos0_ + i : 0).field("NORMAL", shellNormal_).field("TEXCOORD_0", shellUv_).endObject();
        j.field("indices", shellIdx_).field("material", baseMaterials + i).field("mode", kTriangles).endObject().endArray().endObject();
    }
    j.endArray();
}

void ShellsGlb::bufferViews(JsonWriter& j) const {
    j.key("bufferViews").beginArray();
    for (size_t r = 0; r < runs_.size(); ++r) {
        j.beginObject().field("buffer", 0).field("byteOffset", at_[r]).field("byteLength", runs_[r].n);
        if (runs_[r].stride) j.field("byteStride", runs_[r].stride);
        if (runs_[r].target) j.field("target", runs_[r].target);
        j.endObject();
    }
    j.endArray();
}

// Samplers: 0 the shells' (an image's and an atlas's clamped at its edges, a sculpture's repeating over
// its UVs), then the core textures' own. Images and textures: the shells', then the core's, then the
// shells' normal maps.
void ShellsGlb::textures(JsonWriter& j) const {
    const size_t coreImages = surface_ ? co_.images : 0;
    // Hashed shells are sampled without mipmaps: a mip level's texel is the mean of 0s and 1s, which the
    // cutoff would turn back into 0 or 1 by majority, thinning sparse strands and filling dense ones from
    // afar; the level-0 texels keep each its own coverage at any distance (at the cost of shimmer).
    j.key("samplers").beginArray().beginObject().field("magFilter", kLinear).field("minFilter", hashed_ ? kLinear : kLinearMipmapLinear);
    if (!surface_ || atlas_) j.field("wrapS", kClampToEdge).field("wrapT", kClampToEdge);
    j.endObject();
    if (surface_) detail::coreSamplers(j, *core_);
    j.endArray();
    j.key("images").beginArray();
    for (size_t i = 0; i < ns_; ++i) j.beginObject().field("bufferView", firstPng_ + i).field("mimeType", "image/png").endObject();
    for (size_t i = 0; i < coreImages; ++i)
        j.beginObject().field("bufferView", shellRun_ - coreImages + i).field("mimeType", co_.mime[i]).endObject();
    for (size_t i = 0; i < nn_; ++i) j.beginObject().field("bufferView", firstPng_ + ns_ + i).field("mimeType", "image/png").endObject();
    j.endArray();
    j.key("textures").beginArray();
    for (size_t i = 0; i < ns_; ++i) j.beginObject().field("sampler", 0).field("source", i).endObject();
    for (size_t i = 0; i < coreImages; ++i) j.beginObject().field("sampler", 1 + i).field("source", ns_ + i).endObject();
    for (size_t i = 0; i < nn_; ++i) j.beginObject().field("sampler", 0).field("source", ns_ + coreImages + i).endObject();
    j.endArray();
}

void ShellsGlb::materials(JsonWriter& j) const {
    const size_t coreImages = surface_ ? co_.images : 0;
    j.key("materials").beginArray();
    if (surface_) {
        detail::coreMaterials(j, *core_, ns_, lit_material_ ? &set_.sheen : nullptr);  // the core's textures follow the shells'
    } else if (base_) {
        j.beginObject().field("name", "felt base").key("pbrMetallicRoughness").beginObject().key("baseColorFactor").beginArray();
        for (int k = 0; k < 4; ++k) j.number(double(set_.base[k]));
        j.endArray().field("metallicFactor", 0).field("roughnessFactor", 1).endObject();
        if (set_.base.a < 1.0f) j.field("alphaMode", "BLEND");
        j.field("doubleSided", true);
        j.key("extensions").beginObject().key("KHR_materials_unlit").beginObject().endObject().endObject();
        j.endObject();
    }
    for (size_t i = 0; i < ns_; ++i) {
        j.beginObject().field("name", shellName(set_.shells[i], i)).key("pbrMetallicRoughness").beginObject();
        j.key("baseColorTexture").beginObject().field("index", i).endObject();
        j.field("metallicFactor", 0).field("roughnessFactor", 1).endObject();
        if (nn_) j.key("normalTexture").beginObject().field("index", ns_ + coreImages + i).endObject();
        if (hashed_) j.field("alphaMode", "MASK").field("alphaCutoff", 0.5);  // every texel's alpha is 0 or 1
        else j.field("alphaMode", "BLEND");
        j.field("doubleSided", true);
        j.key("extensions").beginObject();
        if (lit_material_) detail::sheenExtension(j, set_.sheen, long(i));
        else j.key("KHR_materials_unlit").beginObject().endObject();
        j.endObject();
        j.endObject();
    }
    j.endArray();
}

// The GLB container: header, JSON chunk padded with spaces, BIN chunk, each run padded with zeros.
std::string ShellsGlb::container(std::string json) const {
    while (json.size() % 4) json += ' ';
    const uint64_t total = 12 + 8 + json.size() + 8 + bin_;
    if (total > 0xFFFFFFFFull)
        throw Error(Phase::Output, "cannot write '" + path_ + "': " + std::to_string(total) + " bytes is past the 4 GiB a GLB can hold");
    std::string file;
    file.reserve(size_t(total));
    auto u32 = [&](uint32_t v) { file.append(reinterpret_cast<const char*>(&v), 4); };
    u32(0x46546C67u);  // "glTF"
    u32(2u);
    u32(uint32_t(total));
    u32(uint32_t(json.size()));
    u32(0x4E4F534Au);  // "JSON"
    file += json;
    u32(uint32_t(bin_));
    u32(0x004E4942u);  // "BIN\0"
    for (const Run& r : runs_) {
        file.append(static_cast<const char*>(r.p), r.n);
        file.append(padded(r.n) - r.n, '\0');
    }
    return file;
}

std::string ShellsGlb::bytes(const std::string& sourceName) {
    JsonWriter j;
    j.beginObject();
    header(j, sourceName);
    nodes(j);
    accessors(j);
    meshes(j);
    bufferViews(j);
    textures(j);
    materials(j);
    j.key("buffers").beginArray().beginObject().field("byteLength", bin_).endObject().endArray();
    j.endObject();
    return container(j.str());
}

GlbStats ShellsGlb::stats(size_t bytes) const {
    GlbStats st;
    st.bytes = bytes;
    if (surface_) {
        // The felt's (the shells'), and the core apart, as writeGlb counts them.
        st.primitives = ns_;
        st.vertices = nv_ * ns_;
        st.indices = ni_ * ns_;
        st.core.vertices = core_->positions.size();
        st.core.triangles = core_->triangles.size();
        for (const std::vector<uint32_t>& list : co_.indices) st.core.primitives += !list.empty();
    } else {
        const size_t first = base_ ? 1 : 0;
        st.primitives = first + ns_;
        st.vertices = 4 * (first + ns_);   // what a client builds: one quad per mesh
        st.indices = 6 * (first + ns_);
    }
    st.shells.textures = ns_;
    st.shells.width = size_t(set_.shells[0].image.width);
    st.shells.height = size_t(set_.shells[0].image.height);
    for (size_t i = 0; i < ns_; ++i) {
        const Shell& s = set_.shells[i];
        st.shells.imageBytes += png_[i].size() + (nn_ ? png_[ns_ + i].size() : 0);
        st.shells.gpuBytes += (nn_ ? 2.0 : 1.0) * 4.0 * s.image.width * s.image.height * 4.0 / 3.0;
        st.shells.layers.push_back({s.firstLayer, s.endLayer});
        st.shells.heights.push_back(s.height);
    }
    return st;
}

}  // namespace

GlbStats writeShellsGlb(const OutputPath& out, const ShellSet& set, const std::string& sourceName, const Model* core,
                        const LitFibers* lit) {
    ShellsGlb glb(set, core, lit, out.path);
    const std::string file = glb.bytes(sourceName);
    writeFileBytes(out, file.data(), file.size());
    return glb.stats(file.size());
}

}  // namespace felt
