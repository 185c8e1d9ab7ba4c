// The fuzz targets (fuzz.h): the image reader and the option parser, each followed as far into felt as a
// fuzz run can afford.
#include "fuzz.h"

#include "cli.h"
#include "felt.h"
#include "samples.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

namespace fs = std::filesystem;

namespace felt::fuzz {

namespace {

std::string gDir;
Reach gReach;

[[noreturn]] void broken(const std::string& what) {
    std::fprintf(stderr, "felt_fuzz: property broken: %s\n", printable(what).c_str());  // never inside a capture
    std::fflush(stderr);
    std::abort();
}

// Small enough that a fuzz run stays fast: images that claim more are refused as felt refuses them.
constexpr double kMaxMemoryGiB = 0.25;

}  // namespace

const Reach& reach() { return gReach; }

void setWorkDir(const std::string& dir) {
    gDir = dir;
    fs::create_directories(gDir);
    writeImage(gDir + "/tiny.png", samples::photoLike(6, 5));
    writeImage(gDir + "/mask.png", samples::cutout(4, 4));
}

const std::vector<std::string>& imageExtensions() {
    // The formats felt's users pass; OpenImageIO picks the reader from the extension and falls back to
    // trying the others on the content.
    static const std::vector<std::string> e = {"png", "jpg", "gif", "tif", "exr", "bmp", "tga", "hdr", "ppm", "webp"};
    return e;
}

// A run small enough to try thousands of times: one layer of each kind, two segments a strand.
static Settings smallRun(const std::string& input) {
    Settings s;
    s.input = input;
    s.maxMemoryGiB = kMaxMemoryGiB;
    s.fibers.undirectedLayers = 1;
    s.fibers.directedLayers = 1;
    s.fibers.segments = 2;
    return s;
}

int image(const uint8_t* data, size_t size) {
    if (size < 1) return 0;
    const auto& ext = imageExtensions();
    const std::string path = gDir + "/input." + ext[data[0] % ext.size()];
    writeFileBytes(path, data + 1, size - 1);
    try {
        Settings s = smallRun(path);
        s.fibers.scale = 1;
        const ImageInfo info = probeImage(path);
        checkMemory(info, s);
        const Image img = readImage(path);
        ++gReach.decoded;
        if (img.width != info.width || img.height != info.height || img.pixels.size() != size_t(img.width) * size_t(img.height))
            broken("readImage's size differs from the header's");
        for (const glm::vec4& p : img.pixels) {
            for (int k = 0; k < 4; ++k)
                if (!std::isfinite(p[k])) broken("readImage gave a value that is not finite");
            if (!(p.a >= 0.0f && p.a <= 1.0f)) broken("readImage gave an alpha outside [0, 1]");
        }
        const std::vector<float> mask = readMask(path, img.width, img.height);
        for (float m : mask)
            if (!(m >= 0.0f && m <= 1.0f)) broken("readMask gave a value outside [0, 1]");
        const ImagePlane plane(img, mask, s.fibers);
        if (plane.coverageSum() > 0.0) {
            const StrandPlan plan = planStrands(plane, s.fibers, s.seed);
            const FiberSet fibers = growFibers(plane, plan, s.fibers, s.seed);
            ++gReach.grown;
            for (const glm::vec3& p : fibers.positions)
                if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) broken("a fiber vertex is not finite");
        }
    } catch (const Error&) {
        // A refusal, one line: what felt does with a bad file.
    }
    return 0;
}

int options(const uint8_t* data, size_t size) {
    std::vector<std::string> args = {"felt"};
    std::string arg;
    for (size_t i = 0; i < size && args.size() < 64; ++i) {
        if (data[i] == 0) {
            args.push_back(arg);
            arg.clear();
        } else {
            arg += char(data[i]);
        }
    }
    if (!arg.empty()) args.push_back(arg);
    auto parse = [](std::vector<std::string> a, bool& help, bool& version) {
        std::vector<char*> argv;
        for (std::string& x : a) argv.push_back(x.data());
        return parseArgs(int(argv.size()), argv.data(), help, version);
    };

    Settings s;
    bool help = false, version = false;
    try {
        s = parse(args, help, version);
    } catch (const Error& e) {
        if (e.phase != Phase::Usage) broken(std::string("parseArgs threw a non-usage error: ") + e.what());
        return 0;
    }
    ++gReach.parsed;
    if (help) {
        if (helpText().empty()) broken("empty help");
        return 0;
    }
    if (version || !validate(s).empty()) return 0;
    ++gReach.validated;

    // The --verbose echo reproduces the settings (when no path holds white space, which it does not quote).
    auto spaced = [](const std::string& t) {
        return std::any_of(t.begin(), t.end(), [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; });
    };
    if (!spaced(s.input) && !spaced(s.outDir) && !spaced(s.outStem) && !spaced(s.mask)) {
        const std::string echo = commandLine(s);
        std::vector<std::string> words;
        std::istringstream ws(echo);
        for (std::string w; ws >> w;) words.push_back(w);
        try {
            bool h2 = false, v2 = false;
            const Settings back = parse(words, h2, v2);
            if (commandLine(back) != echo) broken("the echo '" + echo + "' parses back as '" + commandLine(back) + "'");
        } catch (const Error& e) {
            broken("the echo '" + echo + "' does not parse: " + e.what());
        }
    }

    // The whole run on a tiny image, into the work folder: validated settings fail only up front.
    s.input = gDir + "/tiny.png";
    if (!s.mask.empty()) s.mask = gDir + "/mask.png";
    s.outDir = gDir + "/out";
    s.outStem.clear();
    s.quiet = true;
    s.verbose = false;
    s.maxMemoryGiB = s.maxMemoryGiB > 0 ? std::min(s.maxMemoryGiB, kMaxMemoryGiB) : kMaxMemoryGiB;  // 0: the machine's share, capped too
    std::error_code ec;
    fs::remove_all(s.outDir, ec);
    try {
        runFelt(s);
        ++gReach.ran;
    } catch (const Error& e) {
        if (e.phase == Phase::Output || e.phase == Phase::Internal)
            broken("validated settings failed in the run: " + std::string(e.what()) + " (" + commandLine(s) + ")");
    } catch (const std::bad_alloc&) {
        broken("out of memory under the memory estimate (" + commandLine(s) + ")");
    }
    return 0;
}

const std::vector<std::string>& modelKinds() {
    static const std::vector<std::string> k = {"glb", "gltf", "obj", "ply"};
    return k;
}

int model(const uint8_t* data, size_t size) {
    if (size < 1) return 0;
    const std::string kind = modelKinds()[data[0] % modelKinds().size()];
    const std::string dir = gDir + "/model";
    std::error_code ec;
    fs::remove_all(dir, ec);  // no file of an earlier input stays beside this one
    fs::create_directories(dir);
    std::vector<std::string> parts;
    const std::string all(reinterpret_cast<const char*>(data + 1), size - 1), brk = kFileBreak;
    for (size_t at = 0;;) {
        const size_t next = all.find(brk, at);
        parts.push_back(all.substr(at, next == std::string::npos ? std::string::npos : next - at));
        if (next == std::string::npos || parts.size() == 3) break;
        at = next + brk.size();
    }
    const std::string path = dir + "/m." + kind;
    writeFileBytes(path, parts[0].data(), parts[0].size());
    if (parts.size() > 1) {
        const std::string side = dir + (kind == "obj" ? "/m.mtl" : "/m.bin");
        writeFileBytes(side, parts[1].data(), parts[1].size());
    }
    if (parts.size() > 2) writeFileBytes(dir + "/t.png", parts[2].data(), parts[2].size());
    try {
        Settings s = smallRun(path);
        s.fibers.roots = 40;
        const Model m = readModel(path, "", kMaxMemoryGiB * 1073741824.0);
        ++gReach.models;
        const size_t nv = m.positions.size();
        if (m.triangles.empty()) broken("readModel gave a model without triangles");
        if (m.normals.size() != nv || (!m.uvs.empty() && m.uvs.size() != nv) || (!m.colors.empty() && m.colors.size() != nv))
            broken("readModel's vertex attributes differ in count");
        if (m.triangleMaterial.size() != m.triangles.size() || m.materials.empty()) broken("readModel's materials do not match its triangles");
        for (size_t t = 0; t < m.triangles.size(); ++t) {
            for (int k = 0; k < 3; ++k)
                if (m.triangles[t][k] >= nv) broken("a triangle's index is past the vertices");
            if (m.triangleMaterial[t] >= m.materials.size()) broken("a triangle's material does not exist");
        }
        for (const Material& mat : m.materials)
            if (mat.texture >= int(m.textures.size())) broken("a material's texture does not exist");
        for (const Texture& t : m.textures)
            if (t.image.pixels.size() != size_t(t.image.width) * size_t(t.image.height)) broken("a texture's size differs from its pixels");
        checkMemory(m, s);
        const MeshSurface surface(m, s.fibers, s.seed);
        const StrandPlan plan = planStrands(surface, s.fibers, s.seed);
        const FiberSet fibers = growFibers(surface, plan, s.fibers, s.seed);
        const ShadowGrid grid = buildShadowGrid(fibers, s.shadow, &m);
        const LitFibers lit = bakeLighting(fibers, grid, s.light, &m);
        if (lit.light.size() != fibers.positions.size()) broken("the lighting's vertices differ from the fibers'");
        ++gReach.felted;
    } catch (const Error&) {
        // A refusal, one line: what felt does with a bad model.
    }
    return 0;
}

}  // namespace felt::fuzz
