// Helpers shared by the tests: synthetic images, temporary folders, running the felt binary.
#pragma once
#include "felt.h"
#include "samples.h"

#include <string>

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

// Paper-like settings scaled down for fast tests.
Settings smallSettings();

std::string readFile(const std::string& path);

}  // namespace felt::test
