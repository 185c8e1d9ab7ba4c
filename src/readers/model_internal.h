// Between the model readers (src/readers/model*.cpp) and the mesh code (src/mesh.cpp).
#pragma once
#include "felt.h"

#include <string>
#include <vector>

namespace felt::detail {

// The folders a model may read the files it names from (buffers, images, MTL textures): its own folder
// (and the folders under it) and --allow-dir's, as canonical paths. A file a downloaded model names
// ends up in the .glb the user shares, so "../../.ssh/id_rsa" or "/dev/zero" must not be read.
struct ModelFolders {
    std::string model;                 // the model file, for messages
    std::vector<std::string> allowed;  // canonical
    ModelFolders(const std::string& modelPath, const std::string& allowDir);
    // The bytes of the file at `file` that the model names `ref` (its URI or path as written), a `what`
    // ("buffer", "image", "texture"): only a regular file inside an allowed folder after links and ".."
    // are resolved; never a device, FIFO, socket or folder. Throws Error(Input), one line naming ref.
    std::string read(const std::string& file, const std::string& ref, const std::string& what) const;
    // "" when file may be read, else why not (the same checks, without reading).
    std::string refusal(const std::string& file, const std::string& ref, const std::string& what) const;
    // Whether a path, as far as it exists resolved (links, ".."), lies inside an allowed folder.
    bool insideAllowed(const std::string& file) const;
};
// The whole of a regular file, opened without blocking (a FIFO would wait for a writer) and checked
// with fstat before a byte is read. Throws Error(Input) "cannot open 'label': why".
std::string readRegularFile(const std::string& path, const std::string& label);
void checkRegularFile(const std::string& path, const std::string& label);  // the same checks, nothing read
// A URI's %XX escapes (and '+', as tinygltf reads them) decoded: "..%2f" is "../".
std::string percentDecoded(const std::string& uri);

Model readAssimp(const std::string& path, const ModelFolders& folders, double limitBytes);  // model_assimp.cpp: OBJ (+MTL), FBX, Collada, PLY, STL
// After any reader: drops non-finite and degenerate triangles (a warning each), computes the normals a
// reader left zero (smooth: area-weighted over vertices at one position), bounds and area. Throws
// Error(Input) when no triangle is left.
void finishModel(Model& m, const std::string& path);
// Vertices at exactly the same position get one id (UV seams and hard edges split vertices, the surface
// they describe is one). Returns the id per vertex; count receives how many ids there are.
std::vector<uint32_t> weldPositions(const std::vector<glm::vec3>& positions, uint32_t& count);

}  // namespace felt::detail
