#include "test_util.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;

namespace felt::test {

TempDir::TempDir() {
    char tmpl[] = "/tmp/felt-test-XXXXXX";
    path = mkdtemp(tmpl);
}

TempDir::~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
}

void writePng(const std::string& path, const Image& img) { writeImage(path, img); }

namespace {

int runCommand(const std::string& command, std::string* err, std::string* out) {
    static int n = 0;
    std::string errFile = fs::temp_directory_path() / ("felt-run-" + std::to_string(getpid()) + "-" + std::to_string(n++));
    std::string cmd = command + " 2>" + errFile;
    FILE* p = popen(cmd.c_str(), "r");
    std::string o;
    char buf[4096];
    size_t k;
    while ((k = fread(buf, 1, sizeof buf, p)) > 0) o.append(buf, k);
    int status = pclose(p);
    if (out) *out = o;
    if (err) *err = readFile(errFile);
    fs::remove(errFile);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

}  // namespace

int runTool(const std::string& args, std::string* err, std::string* out) {
    return runCommand(std::string(FELT_BINARY) + " " + args, err, out);
}

int runToolAfter(const std::string& setup, const std::string& args, std::string* err) {
    return runCommand("bash -c '" + setup + "; exec " + FELT_BINARY + " " + args + "'", err, nullptr);
}

Settings smallSettings() {
    Settings s;
    s.quiet = true;
    return s;
}

FiberSet grow(const Image& img, const FiberSettings& s, uint64_t seed) {
    const ImagePlane plane(img, {}, s);
    return growFibers(plane, planStrands(plane, s, seed), s, seed);
}

Felt feltOf(const Image& img, const Settings& s, uint64_t seed) {
    Felt f{ImagePlane(img, {}, s.fibers), {}, {}, {}};
    f.fibers = growFibers(f.plane, planStrands(f.plane, s.fibers, seed), s.fibers, seed);
    f.grid = buildShadowGrid(f.fibers, s.shadow);
    f.lit = bakeLighting(f.fibers, f.grid, s.light);
    return f;
}

Framing rasterFraming(int W, int H, float pitch, const FiberSet& f) {
    Framing fr;
    fr.width = W;
    fr.height = H;
    const float hw = 0.5f * float(W) * pitch, hh = 0.5f * float(H) * pitch;
    fr.lo = {-hw, -hh, f.vertexCount() ? f.boundsMin.z : 0.0f};
    fr.hi = {hw, hh, f.vertexCount() ? f.boundsMax.z : 0.0f};
    return fr;
}

std::string readFile(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

}  // namespace felt::test
