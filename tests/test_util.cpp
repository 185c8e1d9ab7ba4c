#include "test_util.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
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

pid_t spawnTool(const std::vector<std::string>& args, const std::string& errFile) {
    std::vector<std::string> a = {FELT_BINARY};
    a.insert(a.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& s : a) argv.push_back(s.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t files;
    posix_spawn_file_actions_init(&files);
    posix_spawn_file_actions_addopen(&files, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&files, 2, errFile.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    sigset_t defaults;
    sigemptyset(&defaults);
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGXFSZ}) sigaddset(&defaults, sig);
    posix_spawnattr_setsigdefault(&attr, &defaults);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF);
    pid_t pid = -1;
    if (posix_spawn(&pid, argv[0], &files, &attr, argv.data(), environ) != 0) pid = -1;
    posix_spawnattr_destroy(&attr);
    posix_spawn_file_actions_destroy(&files);
    return pid;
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
    FiberSettings fs = s.fibers;
    fs.paletteResponse = paletteResponse(s.light);  // as runFelt sets it
    f.fibers = growFibers(f.plane, planStrands(f.plane, fs, seed), fs, seed);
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

void setPngSize(const std::string& path, uint32_t width, uint32_t height) {
    std::string png = readFile(path);
    // IHDR width/height live at bytes 16..23; patch them and fix the chunk CRC.
    auto put32 = [&](size_t at, uint32_t v) { for (int k = 0; k < 4; ++k) png[at + k] = char((v >> (24 - 8 * k)) & 0xff); };
    put32(16, width);
    put32(20, height);
    uint32_t crc = 0xffffffffu;
    for (size_t i = 12; i < 29; ++i) {
        crc ^= uint8_t(png[i]);
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    put32(29, crc ^ 0xffffffffu);
    std::ofstream(path, std::ios::binary) << png;
}

std::vector<glm::vec3> litColors(const FiberSet& f, const LitFibers& lit) {
    std::vector<glm::vec3> c(f.vertexCount());
    for (size_t fi = 0; fi < f.fiberCount(); ++fi)
        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) c[v] = lit.colorOf(f, v, fi);
    return c;
}

double correlation(const std::vector<double>& a, const std::vector<double>& b) {
    double ma = 0, mb = 0;
    for (size_t i = 0; i < a.size(); ++i) { ma += a[i]; mb += b[i]; }
    ma /= double(a.size());
    mb /= double(b.size());
    double sab = 0, saa = 0, sbb = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        sab += (a[i] - ma) * (b[i] - mb);
        saa += (a[i] - ma) * (a[i] - ma);
        sbb += (b[i] - mb) * (b[i] - mb);
    }
    return sab / std::sqrt(saa * sbb);
}

}  // namespace felt::test
