// The pipeline, top to bottom: image -> surface -> strand plan -> fibers -> shadow grid -> lighting ->
// exporters -> report.
#include "felt.h"

#include "settings.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

namespace fs = std::filesystem;

namespace felt {

MemoryEstimate estimateMemory(int width, int height, const Settings& s) {
    const FiberSettings& f = s.fibers;
    const double pixels = double(width) * double(height);
    const int layers = f.undirectedLayers + f.directedLayers;
    const double strands = pixels * layers;  // every root grows every strand: the most a run can need
    const double vertices = strands * (f.segments + 1);
    // Input: the file's pixels as floats (up to 4 channels), the linear RGBA image, the plane's colour,
    // coverage and gradient, the Sobel luminance; a mask's own pixels and its resampled copy.
    const double image = pixels * (16 + 16 + 12 + 4 + 8 + 4) + (s.mask.empty() ? 0.0 : pixels * (16 + 4 + 4));
    const double plan = strands * 8;                                   // PlannedStrand
    const double fibers = vertices * 12 + strands * (4 + 12 + 4);      // positions; start, colour, root
    const double lit = vertices * 12;
    // The shadow grid: density and transmittance over the lattice of the fibers' largest possible box
    // (the image's rectangle, grown by a strand's reach, over the layers), plus the splat's per-fiber
    // order, band and row scan.
    MemoryEstimate e;
    const float pitchIn = f.size / float(std::max(width, height)), pitch = pitchIn / float(f.scale);
    const float segLen = f.segmentLength * pitch;
    // Per axis a strand moves at most segments x segment length along its unit direction, plus Eq. 2's
    // noise: sigma sqrt(segments) standard deviations of a segment length, 6 of them at most in practice.
    const float reach = segLen * (float(f.segments) + 6.0f * f.sigma * std::sqrt(float(f.segments)));
    const float hw = 0.5f * float(width) * pitchIn + reach, hh = 0.5f * float(height) * pitchIn + reach;
    const float top = float(std::max(layers - 1, 0)) * f.layerSpacing * pitch + reach;
    const double cells = shadowGridCells({-hw, -hh, -reach}, {hw, hh, top}, s.shadow, pitch);
    e.shadowGrid = cells * 8 + strands * 12;
    // glTF: quantised copies and encoder working memory; ribbons write two vertices per fiber vertex and
    // hold about 54 bytes per fiber vertex until written (measured with --compress none).
    const double exportBytes = !s.exporter.glb ? 0 : vertices * (s.exporter.geometry == Geometry::Ribbons ? 56 : 24);
    const double preview = s.preview.enabled ? pixels * f.scale * f.scale * 16 * 2 : 0;
    e.vertices = vertices;
    e.total = image + plan + fibers + e.shadowGrid + lit + exportBytes + preview;
    return e;
}

void checkMemory(const ImageInfo& info, const Settings& s) {
    const MemoryEstimate e = estimateMemory(info.width, info.height, s);
    const double limit = s.maxMemoryGiB * 1073741824.0, gib = 1073741824.0;
    char buf[320];
    if (!(e.total <= limit)) {
        // Name the part to change when the shadow grid is most of it.
        char grid[160] = "";
        if (!std::isfinite(e.shadowGrid))
            std::snprintf(grid, sizeof grid, " (the shadow grid at --voxel %g would be absurdly large: use a larger --voxel)",
                          double(s.shadow.voxelSize));
        else if (e.shadowGrid > 0.5 * e.total)
            std::snprintf(grid, sizeof grid, ", %.1f GiB of it the shadow grid at --voxel %g (a larger --voxel makes it smaller)",
                          e.shadowGrid / gib, double(s.shadow.voxelSize));
        if (std::isfinite(e.total))
            std::snprintf(buf, sizeof buf, "%dx%d input would need about %.1f GiB%s; the limit is %.1f GiB (--max-memory)",
                          info.width, info.height, e.total / gib, grid, s.maxMemoryGiB);
        else
            std::snprintf(buf, sizeof buf, "%dx%d input cannot be felted%s", info.width, info.height, grid);
        throw Error(Phase::Input, "'" + s.input + "': " + buf);
    }
    if (e.vertices >= 4294967295.0) {
        std::snprintf(buf, sizeof buf, "%dx%d input would make %.3g vertices, past the 2^32 that 32-bit indices can name",
                      info.width, info.height, e.vertices);
        throw Error(Phase::Input, "'" + s.input + "': " + buf);
    }
}

void checkGeometry(const ImageInfo& info, const Settings& s) {
    // OpenVDB's AffineMap refuses a matrix whose determinant (the cell's volume) is below 3e-15:
    // cells under 1.44e-5 m. The cell as the shadow grid computes it (ImagePlane's pitch x --voxel).
    constexpr float kMinVdbCell = 1.5e-5f;
    const float pitch = s.fibers.size / float(std::max(info.width, info.height)) / float(s.fibers.scale);
    const float cell = s.shadow.voxelSize * pitch;
    if (s.exporter.vdb && !(cell >= kMinVdbCell)) {
        char buf[320];
        std::snprintf(buf, sizeof buf,
                      "--voxel %g at --size %g gives this %dx%d input shadow-grid cells of %.3g m; the .vdb needs %.3g m "
                      "or more (OpenVDB's transforms): use a larger --voxel or --size, or --no-vdb",
                      double(s.shadow.voxelSize), double(s.fibers.size), info.width, info.height, double(cell),
                      double(kMinVdbCell));
        throw Error(Phase::Usage, buf);
    }
}

namespace {

using Clock = std::chrono::steady_clock;

// Times one stage into the report, and tells the caller's hooks.
struct Timer {
    RunReport& r;
    const RunHooks& hooks;
    const char* name;
    Clock::time_point t0 = Clock::now();
    Timer(RunReport& rep, const RunHooks& h, const char* n) : r(rep), hooks(h), name(n) {
        if (hooks.started) hooks.started(name);
    }
    ~Timer() {
        r.seconds.push_back({name, std::chrono::duration<double>(Clock::now() - t0).count()});
        if (hooks.finished) hooks.finished(r.seconds.back());
    }
};

std::string stemOf(const std::string& path) { return fs::path(path).stem().string(); }

// The output folder, or its nearest existing parent when it is still to be made (OutputSet makes it),
// is a writable folder; no name this run writes is a directory, the input or the mask (writing into the
// input's own folder is fine otherwise).
void checkOutputs(const Settings& s, const std::string& stem) {
    std::error_code ec;
    fs::path existing = s.outDir;
    while (!existing.empty() && !fs::exists(existing, ec)) existing = existing.parent_path();
    if (existing.empty()) existing = ".";
    if (!fs::is_directory(existing, ec))
        throw Error(Phase::Output, existing == fs::path(s.outDir) ? "output folder '" + s.outDir + "' is not a folder"
                                                                  : "cannot make output folder '" + s.outDir + "': '" +
                                                                        existing.string() + "' is not a folder");
    if (access(existing.c_str(), W_OK) != 0) throw Error(Phase::Output, "output folder '" + existing.string() + "' is not writable");
    std::vector<std::string> names;
    if (s.exporter.glb) names.push_back(stem + ".glb");
    if (s.exporter.vdb) names.push_back(stem + ".vdb");
    if (s.preview.enabled) names.push_back(stem + "." + s.preview.format);
    names.push_back(stem + ".json");
    for (const std::string& name : names) {
        const fs::path target = fs::path(s.outDir) / name;
        if (fs::is_directory(target, ec)) throw Error(Phase::Output, "cannot write '" + target.string() + "': is a directory");
        for (const std::string& source : {s.input, s.mask})
            if (!source.empty() && fs::weakly_canonical(target, ec) == fs::weakly_canonical(source, ec))
                throw Error(Phase::Output, "output '" + target.string() + "' would overwrite '" + source +
                                               "'; choose another -o folder or name");
    }
}

}  // namespace

RunReport runFelt(const Settings& s, const RunHooks& hooks) {
    if (std::string err = validate(s); !err.empty()) throw Error(Phase::Usage, err);
    const auto t0 = Clock::now();
    RunReport r;

    // Everything that can be checked cheaply is checked before the heavy work, the input first.
    r.input = probeImage(s.input);
    if (!s.mask.empty()) probeImage(s.mask);
    checkMemory(r.input, s);
    checkGeometry(r.input, s);
    const std::string stem = s.outStem.empty() ? stemOf(s.input) : s.outStem;
    checkOutputs(s, stem);

    OutputSet out(s.outDir);

    Image img;
    std::vector<float> mask;
    {
        Timer t(r, hooks, "read");
        img = readImage(s.input);
        if (!s.mask.empty()) mask = readMask(s.mask, img.width, img.height);
    }
    const ImagePlane plane(img, mask, s.fibers);
    if (!(plane.coverageSum() > 0.0))
        throw Error(Phase::Input, "nothing to grow: " +
                                      (s.mask.empty() ? "every pixel of '" + s.input + "' is transparent (alpha 0)"
                                                      : "'" + s.mask + "' masks out every visible pixel of '" + s.input + "'"));
    FiberSet fibers;
    {
        Timer t(r, hooks, "fibers");
        const StrandPlan plan = planStrands(plane, s.fibers, s.seed);
        if (plan.strands.empty())
            throw Error(Phase::Input, "nothing to grow: no strand of '" + s.input + "' grew (its alpha or mask is nearly 0 everywhere)");
        r.candidates = plan.candidates;
        fibers = growFibers(plane, plan, s.fibers, s.seed);
    }
    ShadowGrid grid;
    { Timer t(r, hooks, "shadow"); grid = buildShadowGrid(fibers, s.shadow); }
    LitFibers lit;
    { Timer t(r, hooks, "lighting"); lit = bakeLighting(fibers, grid, s.light); }

    if (s.exporter.glb) {
        Timer t(r, hooks, "glb");
        r.glb = out.write(stem + ".glb", [&](const std::string& path) {
            return writeGlb(path, fibers, lit, s.exporter, fs::path(s.input).filename().string());
        });
    }
    if (s.exporter.vdb) {
        Timer t(r, hooks, "vdb");
        out.write(stem + ".vdb", [&](const std::string& path) { writeVdb(path, grid, fibers, s); });
    }
    const Framing frame = plane.framing(fibers);
    if (s.preview.enabled) {
        Timer t(r, hooks, "preview");
        const Picture pic = renderPreview(fibers, lit, frame, s.preview);
        out.write(stem + "." + s.preview.format, [&](const std::string& path) { writeImage(path, pic); });
    }

    r.strands = fibers.fiberCount();
    r.vertices = fibers.vertexCount();
    r.segments = fibers.segmentCount();
    r.undirectedLayers = s.fibers.undirectedLayers;
    r.directedLayers = s.fibers.directedLayers;
    r.outputSize = {frame.width, frame.height};
    r.outputOrigin = frame.origin;
    r.gridDims = grid.dims;

    // The report lists every file with its size, itself included: it is written last, then all
    // temporaries are renamed into place together.
    std::error_code ec;
    for (const OutputSet::File& f : out.files()) {
        std::string ext = fs::path(f.final).extension().string().substr(1);
        r.files.push_back({ext == "exr" || ext == "png" ? "preview" : ext, f.final, size_t(fs::file_size(f.temp, ec))});
    }

    r.seconds.push_back({"total", std::chrono::duration<double>(Clock::now() - t0).count()});
    r.files.push_back({"report", (fs::path(s.outDir) / (stem + ".json")).string(), 0});
    std::string json = reportJson(s, r);
    // The report's own size is known only once written: iterate until the number is self-consistent.
    for (int i = 0; i < 3; ++i) {
        r.files.back().bytes = json.size();
        json = reportJson(s, r);
    }
    out.write(stem + ".json", [&](const std::string& path) { writeFileBytes(path, json.data(), json.size()); });
    out.commit();
    return r;
}

static std::string jsonValue(const std::string& v) {
    char* end = nullptr;
    std::strtod(v.c_str(), &end);
    bool number = !v.empty() && end == v.c_str() + v.size() && v.find_first_of("xXnN") == std::string::npos;
    return number ? v : jsonQuote(v);
}

std::string reportJson(const Settings& s, const RunReport& r) {
    char buf[128];
    std::string o = "{\n";
    o += "  \"tool\": \"felt\",\n  \"version\": " + jsonQuote(kVersion) + ",\n";
    o += "  \"input\": {\"path\": " + jsonQuote(s.input) + ", \"width\": " + std::to_string(r.input.width) +
         ", \"height\": " + std::to_string(r.input.height) + ", \"channels\": " + std::to_string(r.input.channels) +
         ", \"format\": " + jsonQuote(r.input.format) + "},\n";
    if (!s.mask.empty()) o += "  \"mask\": " + jsonQuote(s.mask) + ",\n";
    o += "  \"seed\": " + std::to_string(s.seed) + ",\n";
    o += "  \"strands\": " + std::to_string(r.strands) + ",\n";
    o += "  \"vertices\": " + std::to_string(r.vertices) + ",\n";
    o += "  \"segments\": " + std::to_string(r.segments) + ",\n";
    // What grew of what could: alpha and the mask thin the strands out.
    std::snprintf(buf, sizeof buf, "%.6f", r.candidates ? double(r.strands) / double(r.candidates) : 0.0);
    o += "  \"grown\": {\"strands\": " + std::to_string(r.strands) + ", \"of\": " + std::to_string(r.candidates) +
         ", \"fraction\": " + buf + "},\n";
    o += "  \"layers\": {\"undirected\": " + std::to_string(r.undirectedLayers) + ", \"directed\": " +
         std::to_string(r.directedLayers) + ", \"total\": " + std::to_string(r.undirectedLayers + r.directedLayers) + "},\n";
    // The preview covers what grew: output_size pixels from output_origin of the whole output raster
    // (input size x --scale).
    o += "  \"output_size\": [" + std::to_string(r.outputSize.x) + ", " + std::to_string(r.outputSize.y) + "],\n";
    o += "  \"output_origin\": [" + std::to_string(r.outputOrigin.x) + ", " + std::to_string(r.outputOrigin.y) + "],\n";
    o += "  \"shadow_grid\": [" + std::to_string(r.gridDims.x) + ", " + std::to_string(r.gridDims.y) + ", " +
         std::to_string(r.gridDims.z) + "],\n";
    if (s.exporter.glb)
        o += "  \"glb\": {\"primitives\": " + std::to_string(r.glb.primitives) + ", \"vertices\": " +
             std::to_string(r.glb.vertices) + ", \"indices\": " + std::to_string(r.glb.indices) + ", \"bytes\": " +
             std::to_string(r.glb.bytes) + "},\n";
    o += "  \"settings\": {";
    bool first = true;
    for (auto& [k, v] : settingsList(s)) {
        o += std::string(first ? "\n" : ",\n") + "    " + jsonQuote(k) + ": " + jsonValue(v);
        first = false;
    }
    o += "\n  },\n  \"seconds\": {";
    first = true;
    for (auto& t : r.seconds) {
        std::snprintf(buf, sizeof buf, "%.4f", t.seconds);
        o += std::string(first ? "" : ", ") + jsonQuote(t.name) + ": " + buf;
        first = false;
    }
    o += "},\n  \"files\": [";
    first = true;
    for (auto& f : r.files) {
        o += std::string(first ? "\n" : ",\n") + "    {\"kind\": " + jsonQuote(f.kind) + ", \"path\": " +
             jsonQuote(f.path) + ", \"bytes\": " + std::to_string(f.bytes) + "}";
        first = false;
    }
    o += "\n  ]\n}\n";
    return o;
}

}  // namespace felt
