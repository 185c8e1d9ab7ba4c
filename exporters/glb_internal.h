// Between the two .glb writers (gltf.cpp: lines and ribbons; shells.cpp): a sculpture's core, written
// the same way under either.
#pragma once
#include "felt.h"
#include "json.h"

#include <string>
#include <vector>

namespace felt::detail {

// A sculpture's core: the model as plain, opaque, unlit triangles under the fibres (uncompressed in every
// mode: it is small beside the felt). POSITION, NORMAL, TEXCOORD_0 when the model has them, COLOR_0 the
// model's vertex colour times its baked light (Eq. 5's ambient + T diffuse), one primitive per material,
// each with its base colour texture as the model had it (the encoded file, embedded).
struct CoreOut {
    std::vector<glm::vec4> color;              // per vertex, quantised on write
    std::vector<uint32_t> rgba;
    std::vector<std::vector<uint32_t>> indices; // per material (empty: none)
    struct Run { const void* p; size_t n; };
    std::vector<Run> runs;                     // BIN order: positions, normals, uvs?, colours, indices..., images...
    std::vector<std::string> png;              // textures that came without an encoded file, as PNG
    std::vector<std::string> mime;             // per image
    bool uvs = false;
    size_t images = 0;
};

// baked false (--material lit): COLOR_0 is the model's own colour, no light in it.
CoreOut encodeCore(const Model& m, const LitFibers& lit, bool baked = true);  // gltf.cpp
// The core's glTF objects, in each array at the place the caller has reached: its accessors (POSITION with
// bounds, NORMAL, TEXCOORD_0?, COLOR_0, one index list per material used; bufferViews from firstView, in
// CoreOut::runs' order), a sampler per texture (its wrap modes), and a material per model material
// (opaque, unlit, double-sided; its texture firstTexture + the model's index).
void coreAccessors(JsonWriter& j, const Model& core, const CoreOut& co, size_t firstView);
void coreSamplers(JsonWriter& j, const Model& core);
// sheen (--material lit): lit materials with KHR_materials_sheen of these factors instead of unlit ones.
void coreMaterials(JsonWriter& j, const Model& core, size_t firstTexture, const SheenFactors* sheen = nullptr);
// KHR_materials_sheen's object of a material's "extensions", with these factors.
void sheenExtension(JsonWriter& j, const SheenFactors& sheen, long colourTexture = -1);  // colourTexture: sheenColorTexture (-1: none)

}  // namespace felt::detail
