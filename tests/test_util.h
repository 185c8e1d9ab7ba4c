// Helpers shared by the tests: synthetic images, temporary folders, running the felt binary.
#pragma once
#include "felt.h"
#include "samples.h"

#include <string>
#include <sys/types.h>
#include <vector>

namespace felt::test {

using samples::flatImage;
using samples::checkerboard;
using samples::photoLike;

// A fresh folder under the system temp dir, removed with everything in it at destruction.
struct TempDir {
    std::string path;
    TempDir();
    ~TempDir();
    std::string file(const std::string& name) const { return path + "/" + name; }
};

// Writes an 8-bit sRGB PNG (through the exporter used for previews).
void writePng(const std::string& path, const Image& img);

// Runs the felt binary with args (a shell-quoted string), returns the exit code; stderr into *err.
int runTool(const std::string& args, std::string* err = nullptr, std::string* out = nullptr);
// The same, in a bash that first runs setup (e.g. "trap '' XFSZ; ulimit -f 100"); args without single quotes.
int runToolAfter(const std::string& setup, const std::string& args, std::string* err = nullptr);

// Starts the felt binary with args (no shell), stderr into errFile, the signals felt handles at their
// defaults; returns its pid (waitpid it).
pid_t spawnTool(const std::vector<std::string>& args, const std::string& errFile);

// Paper-like settings scaled down for fast tests.
Settings smallSettings();

// The pipeline on an image, stage by stage as runFelt runs it: for the tests of one stage on real felt.
struct Felt {
    ImagePlane plane;
    FiberSet fibers;
    ShadowGrid grid;
    LitFibers lit;
    Framing frame() const { return plane.framing(fibers); }
};
// The image's plane, its plan and its fibers (no mask).
FiberSet grow(const Image& img, const FiberSettings& s, uint64_t seed);
// Fibers, shadow grid (s.shadow, --no-shadow included) and lighting.
Felt feltOf(const Image& img, const Settings& s, uint64_t seed);

// The front-view framing of a W x H output raster at pitch metres per pixel centred on the origin, as an
// ImagePlane frames a whole image (for hand-made fibers).
Framing rasterFraming(int W, int H, float pitch, const FiberSet& f);

std::string readFile(const std::string& path);

// Every vertex's baked colour (LitFibers::colorOf), in vertex order.
std::vector<glm::vec3> litColors(const FiberSet& f, const LitFibers& lit);

// Pearson's correlation of two series of the same length.
double correlation(const std::vector<double>& a, const std::vector<double>& b);

// Rewrites the width and height in a PNG file's header (and the header chunk's CRC): a file that claims
// any size, a few hundred bytes long.
void setPngSize(const std::string& path, uint32_t width, uint32_t height);

}  // namespace felt::test
