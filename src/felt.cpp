// The pipeline, top to bottom: image -> fibers -> shadow grid -> lighting -> exporters -> report.
#include "felt.h"

#include "options.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

namespace fs = std::filesystem;

namespace felt {

std::string validate(const Settings& s) {
    const FiberSettings& f = s.fibers;
    auto finite = [](float v) { return std::isfinite(v); };
    if (f.undirectedLayers < 0 || f.undirectedLayers > 1000) return "--undirected must be 0..1000";
    if (f.directedLayers < 0 || f.directedLayers > 1000) return "--directed must be 0..1000";
    if (f.undirectedLayers + f.directedLayers < 1) return "at least one layer is needed (--undirected + --directed >= 1)";
    if (f.segments < 1 || f.segments > 1000) return "--segments must be 1..1000";
    if (!finite(f.sigma) || f.sigma < 0) return "--sigma must be >= 0";
    if (!finite(f.opacity) || f.opacity <= 0 || f.opacity > 1) return "--opacity must be in (0, 1]";
    if (!finite(f.alpha) || f.alpha < 0) return "--alpha must be >= 0";
    if (!finite(f.beta) || f.beta < 0) return "--beta must be >= 0";
    if (f.scale < 1 || f.scale > 64) return "--scale must be 1..64";
    if (!finite(f.segmentLength) || f.segmentLength <= 0) return "--segment-length must be > 0";
    if (!finite(f.layerSpacing) || f.layerSpacing < 0) return "--layer-spacing must be >= 0";
    if (!finite(f.size) || f.size <= 0) return "--size must be > 0 metres";
    if (s.threads < 0 || s.threads > 1024) return "--threads must be 0..1024";
    if (!(glm::length(s.shadow.lightDir) > 1e-6f)) return "--light must be a non-zero direction";
    for (int k = 0; k < 3; ++k) {
        if (!(s.light.ambient[k] >= 0)) return "--ambient components must be >= 0";
        if (!(s.light.diffuse[k] >= 0)) return "--diffuse components must be >= 0";
    }
    if (!finite(s.shadow.voxelSize) || s.shadow.voxelSize <= 0) return "--voxel must be > 0";
    if (!finite(s.shadow.densityScale) || s.shadow.densityScale < 0) return "--density-scale must be >= 0";
    if (s.exporter.positionBits < 8 || s.exporter.positionBits > 16) return "--position-bits must be 8..16";
    if (!finite(s.exporter.ribbonWidth) || s.exporter.ribbonWidth <= 0) return "--ribbon-width must be > 0";
    for (int k = 0; k < 4; ++k)
        if (!(s.preview.background[k] >= 0)) return "--background components must be >= 0";
    if (s.preview.background.a > 1) return "--background alpha must be <= 1";
    if (!std::isfinite(s.preview.azimuth) || !std::isfinite(s.preview.elevation) || std::fabs(s.preview.elevation) > 90)
        return "--view elevation must be -90..90 degrees";
    if (!(s.maxMemoryGiB > 0)) return "--max-memory must be > 0";
    return "";
}

double estimateMemoryBytes(int width, int height, const Settings& s) {
    const double pixels = double(width) * double(height);
    const double strands = pixels * (s.fibers.undirectedLayers + s.fibers.directedLayers);
    const double vertices = strands * (s.fibers.segments + 1);
    const double image = pixels * (16 + 4 * 4 + 8);             // linear RGBA, raw read, gradient
    const double fibers = vertices * 12 + strands * (4 + 12 + 2 + 8);
    const double lit = vertices * (16 + 4);
    // glTF: quantised copies and encoder working memory; ribbons write two vertices per fiber vertex and
    // hold about 54 bytes per fiber vertex until written (measured with --compress none).
    const double exportBytes = !s.exporter.glb ? 0 : vertices * (s.exporter.geometry == Geometry::Ribbons ? 56 : 24);
    const double outPixels = pixels * s.fibers.scale * s.fibers.scale;
    const double preview = s.preview.enabled ? outPixels * 16 * 2 : 0;
    return image + fibers + lit + exportBytes + preview;
}

namespace {

using Clock = std::chrono::steady_clock;

// Times one stage into the report. On a terminal (and not --quiet) it shows the stage while it runs;
// with --verbose it prints each stage's seconds.
struct Timer {
    RunReport& r;
    const char* name;
    bool verbose, live;
    Clock::time_point t0 = Clock::now();
    Timer(RunReport& rep, const char* n, const Settings& s)
        : r(rep), name(n), verbose(s.verbose), live(!s.quiet && isatty(2)) {
        if (live) std::fprintf(stderr, "felt: %-8s ...", name);
    }
    ~Timer() {
        double sec = std::chrono::duration<double>(Clock::now() - t0).count();
        r.seconds.push_back({name, sec});
        if (live) std::fprintf(stderr, "\r\033[K");
        if (verbose) std::fprintf(stderr, "felt: %-8s %.3f s\n", name, sec);
    }
};

std::string stemOf(const std::string& path) { return fs::path(path).stem().string(); }

}  // namespace

RunReport runFelt(const Settings& s) {
    if (std::string err = validate(s); !err.empty()) throw Error(Phase::Usage, err);
    const auto t0 = Clock::now();
    RunReport r;

    // Everything that can be checked cheaply is checked before the heavy work.
    std::error_code ec;
    if (!fs::is_directory(s.outDir, ec)) throw Error(Phase::Output, "output folder '" + s.outDir + "' does not exist");
    if (access(s.outDir.c_str(), W_OK) != 0) throw Error(Phase::Output, "output folder '" + s.outDir + "' is not writable");
    {
        const std::string stem = stemOf(s.input);
        const fs::path in = fs::weakly_canonical(s.input, ec);
        for (const char* ext : {".glb", ".vdb", ".png", ".exr", ".json"})
            if (fs::weakly_canonical(fs::path(s.outDir) / (stem + ext), ec) == in)
                throw Error(Phase::Output, "output '" + (fs::path(s.outDir) / (stem + ext)).string() +
                                               "' would overwrite the input; choose another -o folder");
    }
    r.input = probeImage(s.input);
    const double need = estimateMemoryBytes(r.input.width, r.input.height, s);
    const double verts = double(r.input.width) * r.input.height *
                         (s.fibers.undirectedLayers + s.fibers.directedLayers) * (s.fibers.segments + 1);
    if (need > s.maxMemoryGiB * 1073741824.0 || verts >= 4294967295.0) {
        char buf[256];
        std::snprintf(buf, sizeof buf, "%dx%d input would need about %.1f GiB (%.3g vertices); the limit is %.1f GiB (--max-memory)",
                      r.input.width, r.input.height, need / 1073741824.0, verts, s.maxMemoryGiB);
        throw Error(Phase::Input, "'" + s.input + "': " + buf);
    }
    setThreadCount(s.threads);
    setProgress(!s.quiet);

    const std::string stem = stemOf(s.input);
    OutputSet out(s.outDir);

    Image img;
    { Timer t(r, "read", s); img = readImage(s.input); }
    FiberSet fibers;
    { Timer t(r, "fibers", s); fibers = growFibers(img, s.fibers, s.seed); }
    ShadowGrid grid;
    { Timer t(r, "shadow", s); grid = buildShadowGrid(fibers, s.shadow); }
    LitFibers lit;
    { Timer t(r, "lighting", s); lit = bakeLighting(fibers, grid, s.shadow, s.light); }

    if (s.exporter.glb) {
        Timer t(r, "glb", s);
        r.glb = writeGlb(out.add(stem + ".glb"), fibers, lit, s.exporter, fs::path(s.input).filename().string());
    }
    if (s.exporter.vdb) {
        Timer t(r, "vdb", s);
        writeVdb(out.add(stem + ".vdb"), grid, fibers, s);
    }
    if (s.preview.enabled) {
        Timer t(r, "preview", s);
        writeImage(out.add(stem + "." + s.preview.format), renderPreview(fibers, lit, s.preview));
    }

    r.strands = fibers.fiberCount();
    r.vertices = fibers.vertexCount();
    r.segments = fibers.segmentCount();
    r.undirectedLayers = s.fibers.undirectedLayers;
    r.directedLayers = s.fibers.directedLayers;
    r.gridDims = grid.dims;

    // The report lists every file with its size, itself included: it is written last, then all
    // temporaries are renamed into place together.
    for (const OutputSet::File& f : out.files()) {
        std::string ext = fs::path(f.final).extension().string().substr(1);
        r.files.push_back({ext == "exr" || ext == "png" ? "preview" : ext, f.final, size_t(fs::file_size(f.temp, ec))});
    }
    const std::string jsonPath = out.add(stem + ".json");
    r.seconds.push_back({"total", std::chrono::duration<double>(Clock::now() - t0).count()});
    r.files.push_back({"report", (fs::path(s.outDir) / (stem + ".json")).string(), 0});
    std::string json = reportJson(s, r);
    // The report's own size is known only once written: iterate until the number is self-consistent.
    for (int i = 0; i < 3; ++i) {
        r.files.back().bytes = json.size();
        json = reportJson(s, r);
    }
    FILE* fp = std::fopen(jsonPath.c_str(), "wb");
    if (!fp || std::fwrite(json.data(), 1, json.size(), fp) != json.size() || std::fclose(fp) != 0)
        throw Error(Phase::Output, "cannot write '" + jsonPath + "'");
    out.commit();
    return r;
}

static std::string jsonString(const std::string& v) {
    std::string o = "\"";
    for (char c : v) {
        if (c == '"' || c == '\\') { o += '\\'; o += c; }
        else if (static_cast<unsigned char>(c) < 0x20) { char b[8]; std::snprintf(b, sizeof b, "\\u%04x", c); o += b; }
        else o += c;
    }
    return o + "\"";
}

static std::string jsonValue(const std::string& v) {
    char* end = nullptr;
    std::strtod(v.c_str(), &end);
    bool number = !v.empty() && end == v.c_str() + v.size() && v.find_first_of("xXnN") == std::string::npos;
    return number ? v : jsonString(v);
}

std::string reportJson(const Settings& s, const RunReport& r) {
    char buf[128];
    std::string o = "{\n";
    o += "  \"tool\": \"felt\",\n  \"version\": " + jsonString(kVersion) + ",\n";
    o += "  \"input\": {\"path\": " + jsonString(s.input) + ", \"width\": " + std::to_string(r.input.width) +
         ", \"height\": " + std::to_string(r.input.height) + ", \"channels\": " + std::to_string(r.input.channels) +
         ", \"format\": " + jsonString(r.input.format) + "},\n";
    o += "  \"seed\": " + std::to_string(s.seed) + ",\n";
    o += "  \"strands\": " + std::to_string(r.strands) + ",\n";
    o += "  \"vertices\": " + std::to_string(r.vertices) + ",\n";
    o += "  \"segments\": " + std::to_string(r.segments) + ",\n";
    o += "  \"layers\": {\"undirected\": " + std::to_string(r.undirectedLayers) + ", \"directed\": " +
         std::to_string(r.directedLayers) + ", \"total\": " + std::to_string(r.undirectedLayers + r.directedLayers) + "},\n";
    o += "  \"output_size\": [" + std::to_string(r.input.width * s.fibers.scale) + ", " +
         std::to_string(r.input.height * s.fibers.scale) + "],\n";
    o += "  \"shadow_grid\": [" + std::to_string(r.gridDims.x) + ", " + std::to_string(r.gridDims.y) + ", " +
         std::to_string(r.gridDims.z) + "],\n";
    if (s.exporter.glb)
        o += "  \"glb\": {\"primitives\": " + std::to_string(r.glb.primitives) + ", \"vertices\": " +
             std::to_string(r.glb.vertices) + ", \"indices\": " + std::to_string(r.glb.indices) + ", \"bytes\": " +
             std::to_string(r.glb.bytes) + "},\n";
    o += "  \"settings\": {";
    bool first = true;
    for (auto& [k, v] : settingsList(s)) {
        o += std::string(first ? "\n" : ",\n") + "    " + jsonString(k) + ": " + jsonValue(v);
        first = false;
    }
    o += "\n  },\n  \"seconds\": {";
    first = true;
    for (auto& t : r.seconds) {
        std::snprintf(buf, sizeof buf, "%.4f", t.seconds);
        o += std::string(first ? "" : ", ") + jsonString(t.name) + ": " + buf;
        first = false;
    }
    o += "},\n  \"files\": [";
    first = true;
    for (auto& f : r.files) {
        o += std::string(first ? "\n" : ",\n") + "    {\"kind\": " + jsonString(f.kind) + ", \"path\": " +
             jsonString(f.path) + ", \"bytes\": " + std::to_string(f.bytes) + "}";
        first = false;
    }
    o += "\n  ]\n}\n";
    return o;
}

}  // namespace felt
