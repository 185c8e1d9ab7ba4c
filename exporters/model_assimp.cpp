// OBJ (with its MTL textures), FBX, Collada, PLY and STL through Assimp (Debian's libassimp-dev). glTF
// goes through tinygltf instead (model.cpp), the design card's library.
#include "model_internal.h"

#include <assimp/Importer.hpp>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace felt::detail {

// A texture file's format by its first bytes: glTF embeds PNG and JPEG only, so a core's texture of any
// other format (a Collada model's TGA) is re-encoded as PNG (encodeCore), never passed on as "image/png".
static std::string sniffMime(const std::string& b) {
    if (b.size() >= 8 && b.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0) return "image/png";
    if (b.size() >= 3 && uint8_t(b[0]) == 0xFF && uint8_t(b[1]) == 0xD8 && uint8_t(b[2]) == 0xFF) return "image/jpeg";
    return "";
}

Model readAssimp(const std::string& path) {
    Assimp::Importer imp;
    // Triangles only, every node's transform baked in, UVs with v down the image as glTF has them.
    const unsigned flags = aiProcess_Triangulate | aiProcess_PreTransformVertices | aiProcess_SortByPType | aiProcess_FlipUVs;
    const aiScene* sc = imp.ReadFile(path, flags);
    if (!sc || (sc->mFlags & AI_SCENE_FLAGS_INCOMPLETE) || !sc->mRootNode) {
        std::string e = imp.GetErrorString();
        if (auto nl = e.find('\n'); nl != std::string::npos) e.resize(nl);
        throw Error(Phase::Input, "cannot read '" + path + "': " + (e.empty() ? std::string("not a readable model") : e));
    }
    Model out;
    const fs::path dir = fs::path(path).parent_path();
    // Materials: the diffuse (or base) colour and its texture.
    std::vector<int> textureOfMaterial(sc->mNumMaterials, -1);
    for (unsigned i = 0; i < sc->mNumMaterials; ++i) {
        const aiMaterial* mat = sc->mMaterials[i];
        Material mm;
        aiString name;
        if (mat->Get(AI_MATKEY_NAME, name) == AI_SUCCESS) mm.name = name.C_Str();
        aiColor4D c(1, 1, 1, 1);
        if (mat->Get(AI_MATKEY_BASE_COLOR, c) == AI_SUCCESS || mat->Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS)
            mm.baseColor = glm::vec4(c.r, c.g, c.b, c.a);
        float opacity = 1.0f;
        if (mat->Get(AI_MATKEY_OPACITY, opacity) == AI_SUCCESS) mm.baseColor.a *= opacity;
        aiString tpath;
        if (mat->GetTexture(aiTextureType_BASE_COLOR, 0, &tpath) == AI_SUCCESS || mat->GetTexture(aiTextureType_DIFFUSE, 0, &tpath) == AI_SUCCESS) {
            Texture tex;
            const std::string p = tpath.C_Str();
            tex.name = p;
            if (const aiTexture* emb = sc->GetEmbeddedTexture(tpath.C_Str())) {
                if (emb->mHeight == 0) {  // a compressed file (PNG, JPEG) in memory
                    tex.bytes.assign(reinterpret_cast<const char*>(emb->pcData), emb->mWidth);
                    const std::string hint = emb->achFormatHint;
                    tex.mimeType = sniffMime(tex.bytes);
                    tex.image = decodeImage("embedded." + (hint.empty() ? std::string("png") : hint), tex.bytes);
                } else {  // raw BGRA texels, sRGB
                    tex.image.width = int(emb->mWidth);
                    tex.image.height = int(emb->mHeight);
                    tex.image.pixels.resize(size_t(emb->mWidth) * emb->mHeight);
                    for (size_t k = 0; k < tex.image.pixels.size(); ++k) {
                        const aiTexel& t = emb->pcData[k];
                        tex.image.pixels[k] = glm::vec4(srgbToLinear(t.r / 255.0f), srgbToLinear(t.g / 255.0f), srgbToLinear(t.b / 255.0f), t.a / 255.0f);
                    }
                }
            } else {
                std::string file = p;
                for (char& ch : file) if (ch == '\\') ch = '/';
                const fs::path f = fs::path(file).is_absolute() ? fs::path(file) : dir / file;
                std::ifstream in(f, std::ios::binary);
                if (!in) throw Error(Phase::Input, "cannot read '" + path + "': its texture '" + f.string() + "' is missing");
                tex.bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
                tex.mimeType = sniffMime(tex.bytes);
                tex.image = decodeImage(f.string(), tex.bytes);
            }
            out.textures.push_back(std::move(tex));
            mm.texture = int(out.textures.size() - 1);
        }
        out.materials.push_back(mm);
    }
    if (out.materials.empty()) out.materials.push_back(Material{glm::vec4(1.0f), -1, "default"});

    bool anyUv = false, anyColor = false, skipped = false;
    for (unsigned i = 0; i < sc->mNumMeshes; ++i) {
        anyUv |= sc->mMeshes[i]->HasTextureCoords(0);
        anyColor |= sc->mMeshes[i]->HasVertexColors(0);
    }
    for (unsigned i = 0; i < sc->mNumMeshes; ++i) {
        const aiMesh* mesh = sc->mMeshes[i];
        if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) { skipped = true; continue; }
        const uint32_t base = uint32_t(out.positions.size());
        for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
            const aiVector3D& p = mesh->mVertices[v];
            out.positions.push_back({p.x, p.y, p.z});
            out.normals.push_back(mesh->HasNormals() ? glm::vec3(mesh->mNormals[v].x, mesh->mNormals[v].y, mesh->mNormals[v].z) : glm::vec3(0.0f));
            if (anyUv) out.uvs.push_back(mesh->HasTextureCoords(0) ? glm::vec2(mesh->mTextureCoords[0][v].x, mesh->mTextureCoords[0][v].y) : glm::vec2(0.0f));
            if (anyColor) {
                const aiColor4D c = mesh->HasVertexColors(0) ? mesh->mColors[0][v] : aiColor4D(1, 1, 1, 1);
                out.colors.push_back({c.r, c.g, c.b, c.a});
            }
        }
        const uint32_t mat = mesh->mMaterialIndex < out.materials.size() ? mesh->mMaterialIndex : 0;
        for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
            const aiFace& face = mesh->mFaces[f];
            if (face.mNumIndices != 3) { skipped = true; continue; }
            out.triangles.push_back({base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]});
            out.triangleMaterial.push_back(mat);
        }
    }
    if (skipped) out.warnings.push_back("skipped the points and lines: felt grows on triangles");
    return out;
}

}  // namespace felt::detail
