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

int runTool(const std::string& args, std::string* err, std::string* out) {
    static int n = 0;
    std::string errFile = fs::temp_directory_path() / ("felt-run-" + std::to_string(getpid()) + "-" + std::to_string(n++));
    std::string cmd = std::string(FELT_BINARY) + " " + args + " 2>" + errFile;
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

Settings smallSettings() {
    Settings s;
    s.quiet = true;
    return s;
}

std::string readFile(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

}  // namespace felt::test
