// Synthetic input images (samples.cpp).
#pragma once
#include "felt.h"

namespace felt::samples {

Image flatImage(int w, int h, glm::vec3 linearColor);
// Squares of `cell` pixels alternating between two linear colours (the paper's Fig. 8 test).
Image checkerboard(int w, int h, int cell, glm::vec3 a, glm::vec3 b);
// A smooth, colourful, photo-like picture with edges at several scales (a stand-in for the mandrill).
Image photoLike(int w, int h);
// A flower cut out on a transparent background, its edge anti-aliased (partial alpha): the commonest
// real use, a logo or a character on transparency. The background's colour is white at alpha 0, so a
// reader that ignored alpha would show it.
Image cutout(int w, int h);
// Parameter maps (--map), as data values: halves is black on the left half, white on the right; disc a
// white disc (0.3 of the shorter side in radius) on black; swirl a flow map (R, G = 0.5 + 0.5 direction,
// G up the picture; B = 1, full weight) that turns counter-clockwise about the centre.
Image halves(int w, int h);
Image disc(int w, int h);
Image swirl(int w, int h);
// The image to hand the sRGB writer (writeImage) so that the file holds these values as stored: felt reads
// a map as data, without a transfer curve.
Image asData(Image img);
// "photo", "checker", "flat", "cutout"; or the maps "halves", "disc", "swirl" (as data, for writeImage).
Image byName(const std::string& name, int w, int h);

// Test models (felt-sample writes them as .glb, so the repository ships no binary model). Sizes in metres.
// Vertical stripes of `count` colours across u, each two-toned: sharp edges along v for Eq. 4.
Image stripes(int w, int h, int count);
// nu x nv patches of wool colours, shifted row by row.
Image patches(int w, int h, int nu, int nv);
// A UV sphere (rings x segments quads, the seam's vertices doubled) with a texture.
Model sphere(int rings, int segments, float radius, const Image& texture);
// A torus (rings around the tube x segments around the axis) with a texture.
Model torus(int rings, int segments, float major, float minor, const Image& texture);
// A cube of six faces with hard normals (vertices split per face), the texture on every face.
Model cube(float side, const Image& texture);
// A UV sphere whose halves x > 0 and x < 0 share their UVs, mirrored (a grey checkerboard), their felt
// told apart by COLOR_0 (warm on x > 0, cool on x < 0): the shells' atlas test (buildAtlas).
Model mirrored(int rings, int segments, float radius);
// mirrored's fold over a yellow texture with one small eye (black pupil, white ring and highlight), so the
// sphere has an eye on each side sharing its texels: the shells' test of a small detail on mirrored UVs.
Model eyes(int rings, int segments, float radius);
// "sphere" (stripes), "torus" (patches of colour), "cube" (a checkerboard), "mirrored", "eyes"; detail: segments.
Model modelByName(const std::string& name, int detail);
bool isModelName(const std::string& name);
// A model's positions, UVs (v up, as these formats have it), normals and triangles as the bytes of one
// file: "ply" (ASCII), "ply-le", "ply-be" (binary little- and big-endian), "obj" (with "mtllib NAME.mtl"
// when mtl is not empty, that file's name), "stl" (ASCII), "stl-binary", "dae" (Collada 1.4). The
// readers' tests and the fuzz seeds (tests/fuzz) are made with it; no texture.
std::string modelFile(const Model& m, const std::string& format, const std::string& mtl = "");
// The model in another of felt's input formats, by path's extension (the readers' and the memory
// estimate's tests): .obj with a .mtl and its texture as a PNG beside it (<stem>.mtl, <stem>.png; v up the
// image, as OBJ has it), or .ply (binary, positions and triangles only); .glb: writeModel.
void writeModelAs(const std::string& path, const Model& m);

}  // namespace felt::samples
