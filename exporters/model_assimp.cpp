// OBJ (with its MTL textures), FBX, Collada, PLY and STL through Assimp (Debian's libassimp-dev). glTF
// goes through tinygltf instead (model.cpp), the design card's library.
#include "model_internal.h"

#include <assimp/DefaultIOSystem.h>
#include <assimp/Importer.hpp>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string_view>

namespace fs = std::filesystem;

namespace felt::detail {

namespace {

// Assimp's file access, guarded: what the model names (an OBJ's mtllib) is read only from the allowed
// folders and only as a regular file (a FIFO would block Assimp's fopen). The first refusal is kept, to
// be the run's one error line: Assimp itself only warns about a material file it cannot open.
std::string lowerExtension(const fs::path& p) {
    std::string e = p.extension().string();
    for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
    return e;
}

class GuardedIO : public Assimp::DefaultIOSystem {
public:
    GuardedIO(const ModelFolders& f, std::string& refused, bool objLike) : folders_(f), refused_(refused), objLike_(objLike) {}
    bool Exists(const char* file) const override { return allowed(file) && DefaultIOSystem::Exists(file); }
    Assimp::IOStream* Open(const char* file, const char* mode = "rb") override {
        if (!allowed(file)) return nullptr;
        if (sideFile(file)) {
            const std::string why = mtlRefusal(file);
            if (!why.empty()) {
                if (refused_.empty()) refused_ = "cannot read '" + folders_.model + "': " + why;
                return nullptr;
            }
        }
        return DefaultIOSystem::Open(file, mode);
    }

private:
    // A file the model names, read by Assimp's OBJ importer as its material library: any file ending .mtl,
    // and any other file when the model is an OBJ (or of a name Assimp will sniff by content: objLike_).
    bool sideFile(const char* file) const {
        std::error_code ec;
        if (fs::equivalent(file, folders_.model, ec)) return false;
        return objLike_ || lowerExtension(file) == ".mtl";
    }

    // Assimp 5.2's MTL reader dereferences its current material, null until a material is made, on
    // every texture statement (map_*, bump, refl, disp, norm: ObjFileMtlImporter::getTexture): a map_Kd
    // line before the first newmtl crashed felt (issue 26, felt_fuzz model). Its reader takes a statement
    // at every line end ('\n', '\r', '\f' or NUL) after spaces and tabs, and makes a material on any
    // statement beginning "ne" or "Ne". So before the first such statement only blank lines and '#'
    // comments are let through: a well-formed MTL begins with newmtl.
    static std::string mtlRefusal(const char* file) {
        std::ifstream f(file, std::ios::binary);
        std::string d((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
        auto lineEnd = [](char c) { return c == '\n' || c == '\r' || c == '\f' || c == '\0'; };
        size_t at = 0, line = 1;
        while (at < d.size()) {
            while (at < d.size() && (d[at] == ' ' || d[at] == '\t')) ++at;
            const size_t start = at;
            while (at < d.size() && !lineEnd(d[at])) ++at;
            if (at > start && d[start] != '#') {
                if ((d[start] == 'n' || d[start] == 'N') && at - start > 1 && d[start + 1] == 'e') return "";
                return "its material file '" + fs::path(file).filename().string() + "' has a statement before its first newmtl (line " +
                       std::to_string(line) + ")";
            }
            if (at < d.size() && d[at] == '\n') ++line;
            ++at;
        }
        return "";
    }

    bool allowed(const char* file) const {
        std::error_code ec;
        if (!fs::exists(fs::symlink_status(file, ec))) return true;  // Assimp's own "not found"
        const std::string why = folders_.refusal(file, file, "file");
        if (why.empty()) return true;
        if (refused_.empty()) refused_ = "cannot read '" + folders_.model + "': " + why;
        return false;
    }
    const ModelFolders& folders_;
    std::string& refused_;
    const bool objLike_;
};

// Assimp's PLY reader trusts the header: a file cut short crashed it (reading past its buffer), tripped
// an assertion in its triangulation or looped for minutes over counts it had no data for (issue 26). So
// a PLY file (by its magic, whatever its name: Assimp picks a reader by content too) is checked here
// first: its header parsed, and every element it declares walked over the bytes after it. Binary: the
// exact bytes its properties take, a list by its own count; ASCII: one token per value (a cheap bound,
// the numbers themselves are Assimp's to parse). Throws Error(Input), one line.
struct PlyProp { int size = 0, countSize = 0; bool list = false, signedCount = false, corners = false; };
struct PlyElement { std::string name; uint64_t count = 0; std::vector<PlyProp> props; };
enum class PlyFormat { None, Ascii, Little, Big };
struct PlyHeader {
    PlyFormat format = PlyFormat::None;
    std::vector<PlyElement> elements;
    size_t dataStart = 0;  // the first byte after end_header's line
};
using Refuse = std::function<void(const std::string&)>;  // throws: one line naming the file

int plyTypeSize(const std::string& t) {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    return 0;
}

// A "property" line of the last element: a scalar's size, or a list's count and item sizes.
PlyProp plyProperty(std::istringstream& ls, const PlyElement& element, const Refuse& refuse) {
    std::string type, countType, itemType;
    ls >> type;
    PlyProp p;
    if (type == "list") {
        ls >> countType >> itemType;
        p.list = true;
        p.countSize = plyTypeSize(countType);
        p.size = plyTypeSize(itemType);
        p.signedCount = countType == "char" || countType == "short" || countType == "int" || countType.rfind("int", 0) == 0;
        // A face's corners: fewer than 3 is no face (Assimp's PLY reader passed empty ones on, and its
        // triangulation died in an assertion on them: tests/fuzz/regressions/model).
        std::string name;
        ls >> name;
        p.corners = element.name == "face" && (name == "vertex_indices" || name == "vertex_index");
        if (p.countSize == 0 || countType.find("float") != std::string::npos || countType == "double")
            refuse("its PLY list count type '" + countType + "' is not an integer type");
    } else {
        p.size = plyTypeSize(type);
    }
    if (p.size == 0) refuse("its PLY property type '" + (p.list ? itemType : type) + "' is not a PLY type");
    return p;
}

PlyHeader parsePlyHeader(const std::string& d, const Refuse& refuse) {
    PlyHeader h;
    size_t at = 0;
    for (bool ended = false; !ended;) {
        const size_t nl = d.find('\n', at);
        if (nl == std::string::npos) refuse("its PLY header has no end_header line");
        std::string line = d.substr(at, nl - at);
        at = nl + 1;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        std::istringstream ls(line);
        std::string word;
        ls >> word;
        if (word == "format") {
            std::string kind;
            ls >> kind;
            h.format = kind == "ascii" ? PlyFormat::Ascii : kind == "binary_little_endian" ? PlyFormat::Little
                     : kind == "binary_big_endian" ? PlyFormat::Big : PlyFormat::None;
            if (h.format == PlyFormat::None) refuse("its PLY format '" + kind + "' is none of ascii, binary_little_endian, binary_big_endian");
        } else if (word == "element") {
            PlyElement e;
            std::string count;
            ls >> e.name >> count;
            char* end = nullptr;
            errno = 0;
            e.count = std::strtoull(count.c_str(), &end, 10);
            if (count.empty() || count[0] == '-' || *end != '\0' || errno == ERANGE) refuse("its PLY element '" + e.name + "' has a bad count '" + count + "'");
            h.elements.push_back(e);
        } else if (word == "property") {
            if (h.elements.empty()) refuse("its PLY header has a property before any element");
            h.elements.back().props.push_back(plyProperty(ls, h.elements.back(), refuse));
        } else if (word == "end_header") {
            ended = true;
        } else if (word != "ply" && word != "comment" && word != "obj_info" && !word.empty()) {
            refuse("its PLY header has an unknown line '" + printable(line.substr(0, 40)) + "'");
        }
    }
    if (h.format == PlyFormat::None) refuse("its PLY header has no format line");
    h.dataStart = at;
    return h;
}

// Element e's items over the bytes from at (moved past them): each takes at least one byte (a list's
// count) or one token, so the walk ends within the file's size whatever the count says; fixed-size binary
// items by one multiplication (no loop over a count the file may not hold).
void walkPlyElement(const std::string& d, size_t& at, const PlyElement& e, PlyFormat format, const Refuse& refuse) {
    auto cut = [&](uint64_t item) {
        refuse("it ends inside PLY element '" + e.name + "' " + std::to_string(item) + " of the " + std::to_string(e.count) +
               " its header declares (a cut file)");
    };
    if (e.count == 0) return;
    if (e.props.empty()) refuse("its PLY element '" + e.name + "' declares " + std::to_string(e.count) + " items without properties");
    bool lists = false;
    uint64_t fixed = 0;
    for (const PlyProp& p : e.props) lists |= p.list, fixed += uint64_t(p.size);
    if (format != PlyFormat::Ascii && !lists) {
        const uint64_t left = d.size() - at;
        if (e.count > left / fixed) cut(left / fixed);
        at += size_t(e.count * fixed);
        return;
    }
    for (uint64_t i = 0; i < e.count; ++i) {
        for (const PlyProp& p : e.props) {
            if (format == PlyFormat::Ascii) {
                auto token = [&]() -> std::string_view {
                    while (at < d.size() && std::isspace(static_cast<unsigned char>(d[at]))) ++at;
                    const size_t t0 = at;
                    while (at < d.size() && !std::isspace(static_cast<unsigned char>(d[at]))) ++at;
                    if (at == t0) cut(i);
                    return std::string_view(d).substr(t0, at - t0);
                };
                const std::string_view t = token();
                if (!p.list) continue;
                uint64_t n = 0;
                for (char c : t) {
                    if (c < '0' || c > '9' || n > (uint64_t(1) << 40)) refuse("its PLY element '" + e.name + "' " + std::to_string(i) +
                                                                         " has a list count '" + printable(std::string(t.substr(0, 20))) + "'");
                    n = n * 10 + uint64_t(c - '0');
                }
                if (p.corners && n < 3) refuse("its PLY face " + std::to_string(i) + " has " + std::to_string(n) + " corners (a face has 3 or more)");
                for (uint64_t k = 0; k < n; ++k) token();
            } else if (!p.list) {
                if (d.size() - at < size_t(p.size)) cut(i);
                at += size_t(p.size);
            } else {
                if (d.size() - at < size_t(p.countSize)) cut(i);
                uint64_t n = 0;
                for (int k = 0; k < p.countSize; ++k) {
                    const uint64_t b = static_cast<unsigned char>(d[at + size_t(format == PlyFormat::Big ? k : p.countSize - 1 - k)]);
                    n = n << 8 | b;
                }
                at += size_t(p.countSize);
                if (p.signedCount && (n >> (8 * p.countSize - 1)) != 0)
                    refuse("its PLY element '" + e.name + "' " + std::to_string(i) + " has a negative list count");
                if (p.corners && n < 3) refuse("its PLY face " + std::to_string(i) + " has " + std::to_string(n) + " corners (a face has 3 or more)");
                if (n > (d.size() - at) / uint64_t(p.size)) cut(i);
                at += size_t(n * uint64_t(p.size));
            }
        }
    }
}

// Assimp's PLY reader trusts the header: a file cut short crashed it (reading past its buffer), tripped
// an assertion in its triangulation or looped for minutes over counts it had no data for (issue 26). So
// a PLY file (by its magic, whatever its name: Assimp picks a reader by content too) is checked here
// first: its header parsed, and every element it declares walked over the bytes after it. Binary: the
// exact bytes its properties take, a list by its own count; ASCII: one token per value (a cheap bound,
// the numbers themselves are Assimp's to parse). Throws Error(Input), one line.
void checkPly(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    char magic[4] = {};
    if (!f.read(magic, 4)) return;
    // Assimp's PLY reader takes any first line that begins "ply" in either case ("plyt ..." too: felt_fuzz
    // model found one that reached the triangulation's assertion). By that test for a .ply file, by an
    // exact "ply" line for a file of another name that Assimp may still read as PLY.
    const std::string ext = lowerExtension(path);
    auto lower = [](char c) { return char(std::tolower(static_cast<unsigned char>(c))); };
    const bool plyMagic = lower(magic[0]) == 'p' && lower(magic[1]) == 'l' && lower(magic[2]) == 'y';
    const bool exact = std::memcmp(magic, "ply", 3) == 0 && (magic[3] == '\n' || magic[3] == '\r');
    if (!(exact || (plyMagic && ext == ".ply"))) return;
    f.seekg(0);
    const std::string d((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const Refuse refuse = [&](const std::string& why) { throw Error(Phase::Input, "cannot read '" + path + "': " + why); };
    const PlyHeader h = parsePlyHeader(d, refuse);
    size_t at = h.dataStart;
    if (h.format == PlyFormat::Ascii) {
        // Text only: Assimp's ASCII reader ends a line at a NUL, and the items after it were read out of
        // step (a face of no corners reached the triangulation's assertion: felt_fuzz model --seed 2).
        for (size_t i = at; i < d.size(); ++i) {
            const auto c = static_cast<unsigned char>(d[i]);
            if ((c < 0x20 && !std::isspace(c)) || c >= 0x7f)
                refuse("its ASCII PLY data has a byte " + std::to_string(c) + " that is not text, at offset " + std::to_string(i));
        }
    }
    for (const PlyElement& e : h.elements) walkPlyElement(d, at, e, h.format, refuse);
}

// A texture file's format by its first bytes: glTF embeds PNG and JPEG only, so a core's texture of any
// other format (a Collada model's TGA) is re-encoded as PNG (encodeCore), never passed on as "image/png".
std::string sniffMime(const std::string& b) {
    if (b.size() >= 8 && b.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0) return "image/png";
    if (b.size() >= 3 && uint8_t(b[0]) == 0xFF && uint8_t(b[1]) == 0xD8 && uint8_t(b[2]) == 0xFF) return "image/jpeg";
    return "";
}

}  // namespace

Model readAssimp(const std::string& path, const ModelFolders& folders, double limitBytes) {
    checkPly(path);
    Assimp::Importer imp;
    std::string refused;
    const std::string ext = lowerExtension(path);
    imp.SetIOHandler(new GuardedIO(folders, refused, ext == ".obj" || !imp.IsExtensionSupported(ext)));  // the importer owns it
    // Triangles only, every node's transform baked in, UVs with v down the image as glTF has them. The
    // importer's scene is validated (indices within the vertices, no empty face, ...) before any step
    // runs on it: a bad file is an error, not an assertion inside the triangulation (issue 26).
    const unsigned flags = aiProcess_ValidateDataStructure | aiProcess_Triangulate | aiProcess_PreTransformVertices |
                           aiProcess_SortByPType | aiProcess_FlipUVs;
    const aiScene* sc = imp.ReadFile(path, flags);
    if (!refused.empty()) throw Error(Phase::Input, refused);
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
                    tex.image = decodeImage("embedded." + (hint.empty() ? std::string("png") : hint), tex.bytes, limitBytes);
                } else {  // raw BGRA texels, sRGB
                    checkDecodedSize({int(std::min(emb->mWidth, 2147483647u)), int(std::min(emb->mHeight, 2147483647u)), 4, "raw"}, 4.0 * emb->mWidth * emb->mHeight, limitBytes, path);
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
                // Only beside the model, and only a regular file: "map_Kd /dev/zero" read for 100 s to 8 GB.
                tex.bytes = folders.read(f.string(), p, "texture");
                tex.mimeType = sniffMime(tex.bytes);
                tex.image = decodeImage(f.string(), tex.bytes, limitBytes);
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
