// Between the model readers (exporters/model*.cpp) and the mesh code (src/mesh.cpp).
#pragma once
#include "felt.h"

namespace felt::detail {

Model readAssimp(const std::string& path, double limitBytes);        // model_assimp.cpp: OBJ (+MTL), FBX, Collada, PLY, STL
// After any reader: drops non-finite and degenerate triangles (a warning each), computes the normals a
// reader left zero (smooth: area-weighted over vertices at one position), bounds and area. Throws
// Error(Input) when no triangle is left.
void finishModel(Model& m, const std::string& path);
// Vertices at exactly the same position get one id (UV seams and hard edges split vertices, the surface
// they describe is one). Returns the id per vertex; count receives how many ids there are.
std::vector<uint32_t> weldPositions(const std::vector<glm::vec3>& positions, uint32_t& count);

}  // namespace felt::detail
