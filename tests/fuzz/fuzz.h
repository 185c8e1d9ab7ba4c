// Fuzz entry points, with libFuzzer's signature (any bytes in, 0 out), so the same targets can be built
// for libFuzzer. tests/fuzz/main.cpp is felt's own driver: a seeded mutation loop. For every input a
// target must return normally or after a felt::Error; a crash, a sanitizer report, another exception
// or a broken property (reported on stderr, then abort()) is a bug.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace felt::fuzz {

// The folder the targets write their files in; made and filled with the small images the option
// target runs on. Call once before either target.
void setWorkDir(const std::string& dir);

// data[0] picks the file's extension (so every OpenImageIO reader gets its share), the rest is the
// file. It is read as felt reads an input: the header, the memory estimate, the pixels (which must come
// out finite, alpha in [0, 1]), as a mask, then the surface, the strand plan and the fibers.
int image(const uint8_t* data, size_t size);
const std::vector<std::string>& imageExtensions();

// data split at NUL bytes into the arguments of one command line. What parses and validates must echo
// (--verbose) as a command line that parses back to the same settings, and then run whole on a tiny
// image, where a run that passed validate() may fail only up front (memory estimate, input size), never
// while writing or inside a stage.
int options(const uint8_t* data, size_t size);

// data[0] picks the kind of model (modelKinds: glb, gltf with its .bin, obj with its .mtl, ply), the
// rest is its files, the main one first, joined by kFileBreak: a glTF's m.bin or an OBJ's m.mtl, then a
// texture t.png. The model is read as felt reads it (readModel, its textures' decode held to a small
// --max-memory), its structure checked (indices within the vertices, one normal per vertex, ...), then,
// when its memory estimate passes, felted small: its surface, strands, shadow grid with its core and
// lighting.
int model(const uint8_t* data, size_t size);
const std::vector<std::string>& modelKinds();
inline constexpr const char* kFileBreak = "\n#felt-fuzz-next-file#\n";
// The seeds of the model target, made in code: felt's own glb (writeModel) with a texture, the same as
// .gltf + .bin, a meshopt-compressed and a Draco-compressed glb, OBJ + MTL + PNG, PLY in all three
// encodings. seeds.cpp.
std::vector<std::string> modelSeeds();

// How far the inputs got: a fuzz that never reaches a stage says nothing about it.
struct Reach { size_t decoded = 0, grown = 0, parsed = 0, validated = 0, ran = 0, models = 0, felted = 0; };
const Reach& reach();

}  // namespace felt::fuzz
