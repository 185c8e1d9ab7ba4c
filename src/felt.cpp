// The pipeline, top to bottom: image -> surface -> strand plan -> fibers -> shadow grid -> lighting ->
// exporters -> report.
#include "felt.h"

#include "settings.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <unistd.h>

namespace fs = std::filesystem;

namespace felt {

namespace {

// Measured (felt_bench --size 256,512,1024, peak RSS at each stage's end): the resident pages of the
// process before any work (its ~260 shared libraries' mapped code and data; OpenImageIO's alone hold 122 MB,
// 29 MB of it heap their static constructors fill). The outputs' own terms are their rows' (outputs.cpp).
constexpr double kProcessBytes = 150e6;

// What a run will grow, known before it grows: the basis of the memory estimate.
struct Extent {
    double roots = 0.0;             // per layer, at most (every root grows every strand)
    double inputBytes = 0.0;        // the input's own data while the run holds it
    double previewPixels = 0.0;
    double coreVertices = 0.0, coreTriangles = 0.0;
    glm::vec3 lo{0.0f}, hi{0.0f};   // the box the strands' roots lie in
    glm::vec3 normal{0, 0, 1};      // a flat piece's normal (its layers stack along it); 0: all ways
    float pitch = 0.0f;             // metres per output pixel
    double area = 0.0;              // a model's surface area, m^2
    // A model's: the read's peak (the reader's own copies beside the Model it makes) and the surface's
    // (MeshSurface while it is built: its triangles, the model, and its build's temporaries), each over
    // the process's own pages. runFelt hands freed memory back after each, so later stages start from
    // what is live (inputBytes).
    double readPeak = 0.0, surfacePeak = 0.0;
};

MemoryEstimate estimate(const Extent& x, const Settings& s) {
    const FiberSettings& f = s.fibers;
    const int flatLayers = f.undirectedLayers + f.directedLayers, layers = flatLayers + f.uprightLayers;
    // A segments map sets every strand's count at its root: at most its larger end. A sigma map's larger
    // end is the noise's.
    int flatSegs = f.segments, upSegs = f.uprightSegments;
    float sigma = f.sigma;
    for (const MapSpec& spec : s.maps) {
        const MapSpec m = resolvedMap(spec, f);
        if (m.name == MapName::Segments) flatSegs = upSegs = int(std::clamp(std::lround(std::max(m.lo, m.hi)), 1L, 1000L));
        if (m.name == MapName::Sigma) sigma = std::max(0.0f, std::max(m.lo, m.hi));
    }
    const double strands = x.roots * layers;
    const double vertices = f.uprightLayers == 0 ? strands * (flatSegs + 1)
                                                 : x.roots * (double(flatLayers) * (flatSegs + 1) + double(f.uprightLayers) * (upSegs + 1));
    const double plan = strands * 8;                                   // PlannedStrand
    // Positions; per strand its start, colour and root, and on a curved surface (a model) its root's normal.
    const double fibers = vertices * 12 + strands * (4 + 12 + 4 + (x.coreTriangles > 0 ? 12 : 0));
    // Each vertex's light (and the sheen's strength), per strand the wool's log absorption, the core's light.
    const double lit = vertices * (s.light.sheen > 0.0f ? 8 : 4) + (s.light.response == Response::Wool ? strands * 12 : 0) +
                       x.coreVertices * 12;
    // The shadow grid: density, transmittance (and the core's solid fraction) over the lattice of the
    // fibers' largest possible box (the roots' box, grown by a strand's reach and the layers' height),
    // plus the splat's per-fiber order, band and row scan.
    MemoryEstimate e;
    const float segLen = f.segmentLength * x.pitch;
    // Per axis a strand moves at most segments x segment length along its unit direction, plus Eq. 2's
    // noise: sigma sqrt(segments) standard deviations of a segment length, 6 of them at most in practice.
    // Upright strands reach further (their curl adds up to curl a segment).
    const int segs = std::max(flatSegs, f.uprightLayers > 0 ? upSegs : 0);
    const float reach = segLen * (float(segs) + 6.0f * sigma * std::sqrt(float(segs)) +
                                  (f.uprightLayers > 0 ? float(upSegs) * f.curl : 0.0f));
    const float top = float(std::max(layers - 1, 0)) * f.layerSpacing * x.pitch;
    // Layers stack along a flat piece's normal; on a model, every way.
    const glm::vec3 grow = glm::length(x.normal) > 0.0f ? glm::max(x.normal * top, glm::vec3(0.0f)) : glm::vec3(top);
    const glm::vec3 lo = x.lo - glm::vec3(reach) - (glm::length(x.normal) > 0.0f ? glm::vec3(0.0f) : glm::vec3(top));
    double cells = shadowGridCells(lo, x.hi + grow + glm::vec3(reach), s.shadow, x.pitch);
    if (x.area > 0.0) {
        // A sculpture's columns hold only the felt shell in front of the core, a few cells of it. Light
        // columns meet at most as much surface as it has facing the light (half of a closed surface), so
        // (area / voxel^2) columns of (shell + reach + the core's cells) each leave room for those that
        // graze the surface; measured at 3.4-4.2 times the grids built (run_test.cpp). Never more than
        // the box's row windows.
        const double voxel = double(s.shadow.voxelSize) * x.pitch;
        const double shellCells = (double(top) + 2.0 * double(reach)) / voxel + 8.0;
        cells = std::min(cells, x.area / (voxel * voxel) * shellCells);
    }
    e.shadowGrid = cells * (x.coreTriangles > 0 ? 9 : 8) + strands * 12;
    e.vertices = vertices;
    if (s.exporter.glb && s.exporter.compress == Compression::None)
        e.glbBytes = uncompressedGlbBytes(vertices, strands, layers, s.exporter) + x.coreVertices * 48 + x.coreTriangles * 12;
    // The peak is the largest stage's (runFelt frees what no later stage needs): every stage holds the
    // process's own pages, the input and the fibers; the plan lives while the fibers grow, the grid
    // until the lighting is baked (its density only until the .vdb is written), the colours from then on.
    const double held = kProcessBytes + x.inputBytes + fibers;
    e.phases.fibers = held + plan;
    e.phases.shadow = held + e.shadowGrid;
    // The lighting holds T alone of the grid (4 bytes a cell) and sorts the fibers into tiles (8 bytes
    // each); after it, the fibers' roots are gone (but for a sculpture's shells).
    const double lighting = cells * 4 + strands * 8;
    const double after = held - (x.coreTriangles > 0 && s.exporter.geometry == Geometry::Shells ? 0.0 : strands * 4);
    e.phases.lighting = held + lighting + lit;
    e.phases.read = x.readPeak > 0.0 ? kProcessBytes + x.readPeak : 0.0;
    e.phases.surface = x.surfacePeak > 0.0 ? kProcessBytes + x.surfacePeak : 0.0;
    e.total = std::max({e.phases.read, e.phases.surface, e.phases.fibers, e.phases.shadow, e.phases.lighting});
    // Each output (outputKinds): what the run holds after its stage (the grid is held until the lighting,
    // the colours from then on), and its writer's own memory when it is wanted.
    const RunSize size{vertices, strands, cells, layers, x.coreVertices, x.coreTriangles, x.previewPixels, x.area};
    for (const OutputKind& o : outputKinds()) {
        if (!o.memory) continue;
        const double resident = o.after == Stage::Shadow ? held + e.shadowGrid : after + lit;
        const double peak = resident + (o.wanted(s) ? o.memory(size, s) : 0.0);
        e.outputs.push_back({o.kind, peak});
        e.total = std::max(e.total, peak);
    }
    for (auto& [kind, peak] : e.outputs) {  // the stages' names the tests and the bench read
        if (kind == "vdb") e.phases.vdb = peak;
        if (kind == "glb") e.phases.glb = peak;
        if (kind == "preview") e.phases.preview = peak;
    }
    return e;
}

Extent imageExtent(int width, int height, const Settings& s) {
    const FiberSettings& f = s.fibers;
    Extent x;
    const double pixels = double(width) * double(height);
    x.roots = pixels;
    // The file's pixels as floats (up to 4 channels), the linear RGBA image, the plane's colour,
    // coverage and gradient, the Sobel luminance; a mask's own pixels and its resampled copy.
    x.inputBytes = pixels * (16 + 16 + 12 + 4 + 8 + 4) + (s.mask.empty() ? 0.0 : pixels * (16 + 4 + 4)) +
                   double(s.maps.size()) * pixels * (16 + 12);  // a map's pixels (at the input's size) and per-root values
    const float pitchIn = (f.size > 0.0f ? f.size : kImageSize) / float(std::max(width, height));
    x.pitch = pitchIn / float(f.scale);
    const float hw = 0.5f * float(width) * pitchIn, hh = 0.5f * float(height) * pitchIn;
    x.lo = {-hw, -hh, 0.0f};
    x.hi = {hw, hh, 0.0f};
    x.previewPixels = pixels * f.scale * f.scale;
    return x;
}

// The model reader's peak, from the Model it made and the file it read: the Model, and beside it the
// larger of the reader's own copy and finishModel's weld (a sort order, ids and a double normal sum a
// vertex). Measured (felt_bench on felt-sample spheres of 1 k to 2 M triangles): tinygltf holds the file
// and its buffers (a Draco or meshopt file's decoded ones too), about twice the geometry beside the file;
// Assimp the file, its scene (positions, normals, 3D UVs and RGBA colours a vertex, a face 48 bytes with
// its index block) and the textures' files.
double modelReadBytes(const Model& m, const std::string& path) {
    std::error_code ec;
    const double file = double(fs::file_size(path, ec));
    auto bytes = [](const auto& v) { return double(v.capacity()) * double(sizeof(v[0])); };
    double model = bytes(m.positions) + bytes(m.normals) + bytes(m.uvs) + bytes(m.colors) + bytes(m.triangles) + bytes(m.triangleMaterial),
           encoded = 0.0;
    for (const Texture& t : m.textures) {
        model += double(t.image.width) * t.image.height * 16 + double(t.bytes.capacity());
        encoded += double(t.bytes.size());
    }
    const double V = double(m.positions.size()), T = double(m.triangles.size());
    const std::string ext = fs::path(path).extension().string();
    const bool gltf = ext == ".glb" || ext == ".gltf" || ext == ".GLB" || ext == ".GLTF";
    const double geometry = V * (12 + 12 + (m.uvs.empty() ? 0 : 8) + (m.colors.empty() ? 0 : 16)) + T * 12;
    const double reader = gltf ? 2 * (ec ? 0.0 : file) + 2 * geometry + encoded
                               : (ec ? 0.0 : file) + V * (12 + 12 + (m.uvs.empty() ? 0 : 12) + (m.colors.empty() ? 0 : 16)) + T * 48 + encoded;
    return model + std::max(reader, V * 32);
}

Extent modelExtent(const Model& m, const Settings& s) {
    Extent x;
    x.roots = modelRoots(s.fibers);
    x.readPeak = modelReadBytes(m, s.input);
    // The Model as held (its arrays' capacity, as the readers grew them), its textures' pixels and files.
    auto bytes = [](const auto& v) { return double(v.capacity()) * double(sizeof(v[0])); };
    double model = bytes(m.positions) + bytes(m.normals) + bytes(m.uvs) + bytes(m.colors) + bytes(m.triangles) + bytes(m.triangleMaterial);
    double mips = 0.0;
    for (const Texture& t : m.textures) {
        const double texels = double(t.image.width) * t.image.height;
        model += texels * 16 + double(t.bytes.capacity());
        // MeshSurface's mip chain: linear RGBA and Eq. 4's gradient, 4/3 of the texels.
        mips += texels * 4.0 / 3.0 * (16 + 8);
    }
    const double V = double(m.positions.size()), T = double(m.triangles.size());
    // MeshSurface (mesh.cpp) keeps per triangle its Tri and HotTri (140 + 108 bytes), per vertex its
    // welded id and shell normal, the mips, and per root its RootData (88); while it is built, also the
    // welded edges (3 x 16 per triangle), the normal sums (12 a vertex), the roots' per-triangle
    // offsets, the weld's sort order, and the relaxation's copy of the roots, its cell grid (at most 64 M
    // cells) and neighbour lists.
    const double kept = T * (140 + 108) + V * (4 + 12) + mips + x.roots * 88;
    const glm::dvec3 ext = glm::dvec3(m.boundsMax - m.boundsMin) / (2.5 * std::sqrt(m.area / std::max(x.roots, 1.0)));
    const double cells = std::min((ext.x + 3) * (ext.y + 3) * (ext.z + 3), 64.0 * 1024 * 1024);
    const double build = T * (48 + 4) + V * (12 + 4) + x.roots * (88 + 4 + 4 + 4 * 40) + cells * 4;
    x.surfacePeak = model + kept + build;
    // What the run holds of the model from then on: the Model and MeshSurface, and 16 MB the readers'
    // libraries leave behind in the heap (measured: at 1 k triangles a model run's stages peak that much
    // above the same strands' image-side terms; ctest -R bench_model_memory).
    x.inputBytes = model + kept + 16e6;
    x.surfacePeak += 16e6;
    x.pitch = modelPitch(m.area, s.fibers);
    x.lo = m.boundsMin;
    x.hi = m.boundsMax;
    x.normal = glm::vec3(0.0f);
    const glm::ivec2 p = s.preview.size;
    x.previewPixels = double(p.x > 0 ? p.x : 1024) * double(p.y > 0 ? p.y : (p.x > 0 ? p.x : 1024));
    x.coreVertices = double(m.positions.size());
    x.coreTriangles = double(m.triangles.size());
    x.area = m.area;
    return x;
}

// Refuses, naming what and the option to change, when the estimate passes --max-memory or the 2^32 vertices
// 32-bit indices can name.
void refuseAbove(const MemoryEstimate& e, const std::string& what, const Settings& s) {
    const double limitGiB = memoryLimitGiB(s), limit = limitGiB * 1073741824.0, gib = 1073741824.0;
    char buf[320];
    if (!(e.total <= limit)) {
        // Name the part to change when the shadow grid (with its .vdb, as many cells) is most of it.
        const double gridBytes = e.shadowGrid + (e.phases.vdb - e.phases.shadow);
        char grid[160] = "";
        if (!std::isfinite(e.shadowGrid))
            std::snprintf(grid, sizeof grid, " (the shadow grid at --voxel %g would be absurdly large: use a larger --voxel)",
                          double(s.shadow.voxelSize));
        else if (gridBytes > 0.5 * e.total)
            std::snprintf(grid, sizeof grid, ", %.1f GiB of it the shadow grid and its .vdb at --voxel %g (a larger --voxel makes them smaller)",
                          gridBytes / gib, double(s.shadow.voxelSize));
        if (std::isfinite(e.total))
            std::snprintf(buf, sizeof buf, "%s would need about %.1f GiB%s; the limit is %.1f GiB (--max-memory%s)", what.c_str(),
                          e.total / gib, grid, limitGiB, s.maxMemoryGiB > 0 ? "" : ": by default 75% of this machine's memory");
        else
            std::snprintf(buf, sizeof buf, "%s cannot be felted%s", what.c_str(), grid);
        throw Error(Phase::Input, "'" + s.input + "': " + buf);
    }
    if (e.glbBytes > kGlbLimit) {
        const bool wide = resolvedColors(s.exporter.colors, s.exporter.compress) != ColorFormat::U8;
        std::snprintf(buf, sizeof buf, "%s would make a .glb of up to %.1f GiB with --compress none, past the 4 GiB a GLB can "
                      "hold; use --compress draco or meshopt%s (or --no-glb)", what.c_str(), e.glbBytes / gib,
                      wide ? ", or --colors u8" : "");
        throw Error(Phase::Input, "'" + s.input + "': " + buf);
    }
    if (e.vertices >= 4294967295.0) {
        std::snprintf(buf, sizeof buf, "%s would make %.3g vertices, past the 2^32 that 32-bit indices can name", what.c_str(), e.vertices);
        throw Error(Phase::Input, "'" + s.input + "': " + buf);
    }
}

}  // namespace

double memoryLimitGiB(const Settings& s) {
    if (s.maxMemoryGiB > 0) return s.maxMemoryGiB;
    // The machine's physical memory, or the limit of the cgroup this process runs in when it is less: v2's
    // memory.max ("max" when there is none), v1's memory.limit_in_bytes, its own or any parent's (as far up
    // as the mount shows: in a container, its root is the container's).
    double bytes = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGESIZE));
    auto lowest = [&](const fs::path& mount, const std::string& group, const char* file) {
        for (fs::path dir = mount / fs::path(group).relative_path();; dir = dir.parent_path()) {
            if (std::FILE* m = std::fopen((dir / file).c_str(), "r")) {
                double v = 0.0;
                if (std::fscanf(m, "%lf", &v) == 1 && v > 0.0) bytes = std::min(bytes, v);
                std::fclose(m);
            }
            if (dir == mount || !dir.has_relative_path() || dir == dir.parent_path()) break;
        }
    };
    if (std::FILE* f = std::fopen("/proc/self/cgroup", "r")) {
        char line[512];
        while (std::fgets(line, sizeof line, f)) {
            std::string l = line;
            l.erase(l.find_last_not_of("\n") + 1);
            if (l.rfind("0::", 0) == 0) {
                lowest("/sys/fs/cgroup", l.substr(3), "memory.max");
                lowest("/sys/fs/cgroup/unified", l.substr(3), "memory.max");
            } else if (const size_t k = l.find(":memory:"); k != std::string::npos) {
                lowest("/sys/fs/cgroup/memory", l.substr(k + 8), "memory.limit_in_bytes");
            }
        }
        std::fclose(f);
    }
    return bytes > 0.0 ? kMemoryShare * bytes / 1073741824.0 : 16.0;
}

MemoryEstimate estimateMemory(int width, int height, const Settings& s) { return estimate(imageExtent(width, height, s), s); }
MemoryEstimate estimateMemory(const Model& m, const Settings& s) { return estimate(modelExtent(m, s), s); }

void checkMemory(const ImageInfo& info, const Settings& s) {
    refuseAbove(estimateMemory(info.width, info.height, s), std::to_string(info.width) + "x" + std::to_string(info.height) + " input", s);
}

void checkMemory(const Model& m, const Settings& s) {
    char what[160];
    std::snprintf(what, sizeof what, "a model of %zu triangles and %.3g m^2, at %.0f roots per layer,", m.triangles.size(), m.area,
                  modelRoots(s.fibers));
    refuseAbove(estimateMemory(m, s), what, s);
}

void checkGeometry(const Model& m, const Settings& s) {
    // The felt's lengths are in output pixels (modelPitch): a model's size in its own units only moves
    // that unit, until 32-bit floats can no longer hold a fibre beside the model.
    const glm::vec3 ext = m.boundsMax - m.boundsMin;
    const double extent = std::max({double(ext.x), double(ext.y), double(ext.z)});
    const double pitch = std::isfinite(m.area) && m.area > 0.0 ? double(modelPitch(m.area, s.fibers)) : 0.0;
    char buf[400];
    if (!(std::isfinite(m.area) && m.area > 0.0 && std::isfinite(extent)))
        throw Error(Phase::Input, "'" + s.input + "' has no surface area a float can hold (its triangles' area is " +
                                      (std::isfinite(m.area) ? "0" : "infinite") + " in its own units)");
    if (!(pitch >= 1e-7 && pitch <= 1e7) || !(extent <= 1e6 * pitch)) {
        std::snprintf(buf, sizeof buf,
                      "'%s': a model of %.3g units^2 whose box spans %.3g units would take a felt of %.3g units a fibre "
                      "pixel, %s; use --size to give it a size in metres",
                      s.input.c_str(), m.area, extent, pitch,
                      !(pitch >= 1e-7 && pitch <= 1e7) ? "outside the 1e-7..1e7 that 32-bit floats hold its lengths in"
                                                        : "its box more than a million of them across (a vertex there would move by more than a sixteenth of one)");
        throw Error(Phase::Input, buf);
    }
    // OpenVDB's AffineMap refuses cells under 1.44e-5 (checkGeometry of an image).
    const double cell = double(s.shadow.voxelSize) * pitch;
    if (s.exporter.vdb && !(cell >= 1.5e-5)) {
        std::snprintf(buf, sizeof buf,
                      "'%s': a model of %.3g m^2 gives shadow-grid cells of %.3g m at --voxel %g; the .vdb needs 1.5e-05 m or "
                      "more (OpenVDB's transforms): use --size to give it a larger size, a larger --voxel, or --no-vdb",
                      s.input.c_str(), m.area, cell, double(s.shadow.voxelSize));
        throw Error(Phase::Input, buf);
    }
}

void checkGeometry(const ImageInfo& info, const Settings& s) {
    // OpenVDB's AffineMap refuses a matrix whose determinant (the cell's volume) is below 3e-15:
    // cells under 1.44e-5 m. The cell as the shadow grid computes it (ImagePlane's pitch x --voxel).
    constexpr float kMinVdbCell = 1.5e-5f;
    const float pitch = (s.fibers.size > 0.0f ? s.fibers.size : kImageSize) / float(std::max(info.width, info.height)) / float(s.fibers.scale);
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
    Timer(RunState& run, const char* n) : r(run.report), hooks(run.hooks), name(n) {
        if (hooks.started) hooks.started(name);
    }
    ~Timer() {
        r.seconds.push_back({name, std::chrono::duration<double>(Clock::now() - t0).count()});
        if (hooks.finished) hooks.finished(r.seconds.back());
    }
};

std::string stemOf(const std::string& path) { return fs::path(path).stem().string(); }

void warn(RunState& run, const std::string& w) {
    run.report.warnings.push_back(w);
    if (run.hooks.warning) run.hooks.warning(w);
}

// The output folder, or its nearest existing parent when it is still to be made (OutputSet makes it),
// is a writable folder; no name this run writes (outputKinds) is a directory, the input or the mask
// (writing into the input's own folder is fine otherwise).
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
    for (const OutputKind& o : outputKinds())
        if (o.wanted(s)) names.push_back(stem + "." + extensionOf(o, s));
    for (const std::string& name : names) {
        const fs::path target = fs::path(s.outDir) / name;
        if (fs::is_directory(target, ec)) throw Error(Phase::Output, "cannot write '" + target.string() + "': is a directory");
        std::vector<std::string> sources{s.input, s.mask};
        for (const MapSpec& m : s.maps) sources.push_back(m.file);
        for (const std::string& source : sources)
            if (!source.empty() && fs::weakly_canonical(target, ec) == fs::weakly_canonical(source, ec))
                throw Error(Phase::Output, "output '" + target.string() + "' would overwrite '" + source +
                                               "'; choose another -o folder or name");
    }
}

// The settings a model or an image resolves: a model keeps its own size and is seen from a three-quarter
// view unless told otherwise.
void resolveSettings(RunState& run) {
    if (std::string err = validate(run.given); !err.empty()) throw Error(Phase::Usage, err);
    run.report.memoryLimit = memoryLimitGiB(run.given) * 1073741824.0;
    run.sculpture = run.report.sculpture = isModelFile(run.given.input);
    Settings& s = run.s;
    s.fibers.paletteResponse = paletteResponse(s.light);
    if (run.sculpture && s.preview.autoView) {
        s.preview.azimuth = kModelAzimuth;
        s.preview.elevation = kModelElevation;
    }
}

// A mask's, a map's and a texture's decode against --max-memory (each alone: the run's estimate,
// checkMemory, counts them once they are read), and their headers against their files' sizes.
ImageInfo checkDecode(const RunState& run, const std::string& file) {
    const ImageInfo info = probeImage(file);
    std::error_code ec;
    const auto bytes = fs::file_size(file, ec);
    checkDecodedSize(info, ec ? kNoLimit : double(bytes), run.decodeLimit, file);
    return info;
}

// An image's header, before any pixel is read: its run's memory and geometry.
void checkImageInput(RunState& run) {
    const Settings& s = run.s;
    RunReport& r = run.report;
    r.input = probeImage(s.input);
    if (!s.mask.empty()) checkDecode(run, s.mask);
    checkMemory(r.input, s);
    checkGeometry(r.input, s);
    r.memoryEstimate = estimateMemory(r.input.width, r.input.height, s).total;
    if (run.hooks.note) {
        char n[160];
        std::snprintf(n, sizeof n, "memory estimate %.2f GiB (limit %.2f GiB)", estimateMemory(r.input.width, r.input.height, s).total / 1073741824.0,
                      memoryLimitGiB(s));
        run.hooks.note(n);
    }
}

// Everything that can be checked cheaply is checked before the heavy work, the input first.
void checkInputs(RunState& run) {
    const Settings& s = run.s;
    if (run.sculpture && !s.mask.empty()) throw Error(Phase::Usage, "--mask is for images; a model's texture alpha says where felt grows");
    run.decodeLimit = memoryLimitGiB(s) * 1073741824.0;
    for (const MapSpec& m : s.maps) {
        const ImageInfo info = checkDecode(run, m.file);
        if (m.name == MapName::Direction && info.channels < 3)
            throw Error(Phase::Input, "--map direction: '" + m.file + "' is grey; a flow map needs R, G (its direction) and B or alpha (its weight)");
    }
    if (!run.sculpture) checkImageInput(run);
    run.stem = s.outStem.empty() ? stemOf(s.input) : s.outStem;
    checkOutputs(s, run.stem);
}

// What chose a model's roots per layer, and their spacing; the note --verbose prints.
void describeDensity(RunState& run) {
    const Settings& s = run.s;
    const Model& model = run.model;
    RunReport& r = run.report;
    const double roots = modelRoots(s.fibers);
    r.rootPitch = std::sqrt(model.area / roots);
    char d[200];
    if (s.fibers.roots > 0)
        std::snprintf(d, sizeof d, "--roots %d: %.0f roots per layer over the model's %.4g m^2", s.fibers.roots, roots, model.area);
    else
        std::snprintf(d, sizeof d, "auto: %.0f roots per layer (a 256x256 image's) over the model's %.4g m^2, whatever its units",
                      roots, model.area);
    r.density = d;
    const MemoryEstimate e = estimateMemory(model, s);
    r.memoryEstimate = e.total;
    if (run.hooks.note) {
        char n[400];
        std::snprintf(n, sizeof n, "density %s: a root every %.4g m; memory estimate %.2f GiB (limit %.2f GiB)", d,
                      r.rootPitch, e.total / 1073741824.0, memoryLimitGiB(s));
        run.hooks.note(n);
    }
}

void readModelInput(RunState& run) {
    const Settings& s = run.s;
    Model& model = run.model;
    model = readModel(s.input, s.allowDir, run.decodeLimit);
    for (const std::string& w : model.warnings) warn(run, "'" + s.input + "': " + w);
    if (s.fibers.size > 0.0f) scaleModel(model, s.fibers.size);
    run.report.input = {0, 0, 0, fs::path(s.input).extension().string().substr(1)};
    run.report.model = {model.triangles.size(), model.positions.size(), model.textures.size(), model.area};
    // Checked as soon as the model is read, before anything is made of it (MeshSurface, the maps, the UV
    // overlap): its size, then the memory the whole run will take.
    checkGeometry(model, s);
    describeDensity(run);
    checkMemory(model, s);
    // The reader's copies are gone: their heap goes back to the kernel, so that what the run holds from
    // here on is what is live (the estimate's phases count it so).
    releaseFreedMemory();
    if (!s.maps.empty() && model.uvs.size() != model.positions.size())
        throw Error(Phase::Input, "--map: '" + s.input + "' has no UVs, and a model's maps are looked up in UV space");
    if (s.exporter.glb && s.exporter.geometry == Geometry::Shells) {
        // A sculpture's shells are textured in its UV space (Lengyel et al. 2001).
        if (model.uvs.size() != model.positions.size())
            throw Error(Phase::Input, "--geometry shells: '" + s.input + "' has no UVs, and a model's shells are textured in its UV space; "
                                      "use --geometry lines or ribbons");
        if (const double shared = uvOverlap(model); shared > 0.02 && s.exporter.shellUVs == ShellUVs::Model) {
            char b[64];
            std::snprintf(b, sizeof b, "%.0f%%", 100.0 * shared);
            warn(run, "'" + s.input + "': " + b + " of its UV area is mapped from more than one part of the surface (mirrored, tiled or "
                 "overlapping UVs), so there its shells show each other's felt (--shell-uvs auto or atlas: an atlas of their own)");
        }
    }
}

// The surface: an image's plane, or a model's surface (which is also the felt's solid core).
void buildSurface(RunState& run, std::vector<ParamMap> maps) {
    const Settings& s = run.s;
    Surface* surface = nullptr;
    if (run.sculpture) {
        Timer t(run, "roots");
        run.mesh = std::make_unique<MeshSurface>(run.model, s.fibers, s.seed);
        releaseFreedMemory();  // the surface's build temporaries, likewise
        if (!run.mesh->directedEdges() && s.fibers.directedLayers > 0)
            warn(run, "'" + s.input + "' has no " + (run.model.uvs.empty() ? "UVs" : "texture") + ": its directed layers grow undirected (Eq. 3)");
        surface = run.mesh.get();
    } else if (run.piece) {
        // A tile: its own pixels and its halo's, in the whole image's frame, at the whole picture's edge gain.
        run.plane = std::make_unique<ImagePlane>(run.image, run.mask, s.fibers, run.piece->window(run.tile), run.piece->edgeGain);
        surface = run.plane.get();
    } else {
        run.plane = std::make_unique<ImagePlane>(run.image, run.mask, s.fibers);
        if (!(run.plane->coverageSum() > 0.0))
            throw Error(Phase::Input, "nothing to grow: " +
                                          (s.mask.empty() ? "every pixel of '" + s.input + "' is transparent (alpha 0)"
                                                          : "'" + s.mask + "' masks out every visible pixel of '" + s.input + "'"));
        surface = run.plane.get();
    }
    surface->maps = std::move(maps);
}

}  // namespace

RunState::RunState(const Settings& g, const RunHooks& h) : given(g), s(g), hooks(h), out(g.outDir), t0(Clock::now()) {}

const Surface& RunState::surface() const {
    if (plane) return *plane;
    return *mesh;
}

const OutputPath* RunState::writtenAs(const std::string& kind) const {
    for (const auto& [k, path] : written)
        if (k == kind) return &path;
    return nullptr;
}

void prepare(RunState& run) {
    resolveSettings(run);
    checkInputs(run);
    const Settings& s = run.s;
    std::vector<ParamMap> maps;
    {
        Timer t(run, "read");
        if (run.sculpture) {
            readModelInput(run);
        } else {
            run.image = readImage(s.input);
            if (!s.mask.empty()) run.mask = readMask(s.mask, run.image.width, run.image.height, run.decodeLimit);
        }
        for (const MapSpec& m : s.maps) {
            maps.push_back(readParamMap(resolvedMap(m, s.fibers), run.decodeLimit));
            run.report.maps.push_back(maps.back().spec);
        }
    }
    buildSurface(run, std::move(maps));
}

void grow(RunState& run) {
    const Settings& s = run.s;
    Timer t(run, "fibers");
    // A tile's wools are the whole picture's (the plan's).
    const StrandPlan plan = planStrands(run.surface(), s.fibers, s.seed, run.piece ? &run.piece->palette : nullptr);
    if (plan.strands.empty())
        throw Error(Phase::Input, "nothing to grow: no strand of '" + s.input + "' grew (its alpha" +
                                      (run.sculpture ? std::string(" is") : std::string(" or mask is")) + " nearly 0 everywhere" +
                                      (s.maps.empty() ? "" : ", or its density or layers map 0") + ")");
    run.report.candidates = plan.candidates;
    run.report.roots = run.surface().rootCount();
    run.fibers = growFibers(run.surface(), plan, s.fibers, s.seed);
}

// The .vdb (emit(Shadow)) needs the grid and the fibers, not the light: written before the lighting, its
// OpenVDB trees are gone before the baked colours are made, and the grid is freed once the lighting has
// looked it up, before the glb's and the preview's working memory is taken. Each stage's peak is then
// the fibers, the colours and its own memory (the estimate's phases).
void shade(RunState& run) {
    Timer t(run, "shadow");
    run.grid = buildShadowGrid(run.fibers, run.s.shadow, run.core(), run.piece ? &run.piece->bounds : nullptr);
    // From here a tile's fibres carry the whole piece's box: the .glb's quantisation grid is the whole
    // run's, so its positions are too.
    if (run.piece) run.fibers.boundsMin = run.piece->bounds.lo, run.fibers.boundsMax = run.piece->bounds.hi;
}

void light(RunState& run) {
    const Settings& s = run.s;
    // The lighting looks up T alone: the density (the .vdb's), the core's solid fractions and the
    // splat's fibre order go now, and the heap OpenVDB's trees were built in is handed back, so the
    // baked colours do not come on top of them.
    run.grid.density = BigArray<float>();
    run.grid.solid = BigArray<uint8_t>();
    run.grid.fiberOrder = BigArray<uint32_t>();
    releaseFreedMemory();
    {
        Timer t(run, "lighting");
        LightSettings light = s.light;
        light.toViewer = viewerDirection(s.preview.azimuth, s.preview.elevation);  // the sheen's viewer
        run.lit = bakeLighting(run.fibers, run.grid, light, run.core());
    }
    run.report.gridDims = run.grid.dims;
    run.grid = ShadowGrid{};
    run.frame = run.plane ? run.plane->framing(run.fibers) : run.mesh->framing(run.fibers, s.preview);
    if (run.piece) {
        // A tile's preview: its own pixels of the whole preview, in the whole preview's view.
        run.frame = run.piece->frame;
        const glm::ivec4 own = run.piece->tile(run.tile);
        const int f = run.plane->footprint;
        const int x0 = std::clamp(own.x * f - run.frame.origin.x, 0, run.frame.width), x1 = std::clamp((own.x + own.z) * f - run.frame.origin.x, 0, run.frame.width);
        const int y0 = std::clamp(own.y * f - run.frame.origin.y, 0, run.frame.height), y1 = std::clamp((own.y + own.w) * f - run.frame.origin.y, 0, run.frame.height);
        run.frame.crop = {x0, y0, std::max(x1 - x0, 1), std::max(y1 - y0, 1)};
        // Its own strands: those the .glb holds.
        size_t own_ = 0;
        for (uint32_t r : run.fibers.root) {
            const glm::ivec2 p = run.plane->pixelOf(r);
            own_ += p.x >= own.x && p.x < own.x + own.z && p.y >= own.y && p.y < own.y + own.w;
        }
        run.ownStrands = own_;
    }
    // Past the framing, the strands' roots only a sculpture's shells look up (their colours stay: a
    // vertex's lit colour is its strand's under its light, LitFibers::colorOf).
    // A tile's .glb looks them up too: it holds its own strands.
    if (!(run.sculpture && s.exporter.glb && s.exporter.geometry == Geometry::Shells) && !run.piece) run.fibers.root = BigArray<uint32_t>();
    releaseFreedMemory();  // the grid, and the lighting's tiles
}

void emit(RunState& run, Stage after) {
    for (const OutputKind& o : outputKinds()) {
        if (o.after != after || !o.wanted(run.s)) continue;
        {
            std::optional<Timer> t;
            if (o.stage) t.emplace(run, o.stage);
            run.out.write(run.stem + "." + extensionOf(o, run.s), [&](const OutputPath& path) {
                run.written.push_back({o.kind, path});
                o.write(path, run);
            });
        }
        // The writer's buffers are freed: their heap goes back to the kernel, so that the next stage's
        // memory does not come on top of the blocks it does not fit in.
        releaseFreedMemory();
    }
}

void tally(RunState& run) {
    const Settings& s = run.s;
    const FiberSet& fibers = run.fibers;
    RunReport& r = run.report;
    r.strands = fibers.fiberCount();
    r.vertices = fibers.vertexCount();
    r.segments = fibers.segmentCount();
    r.undirectedLayers = s.fibers.undirectedLayers;
    r.directedLayers = s.fibers.directedLayers;
    r.uprightLayers = s.fibers.uprightLayers;
    for (size_t L = 0; L < fibers.layerCount(); ++L) r.grownLayers += fibers.layerStart[L + 1] > fibers.layerStart[L];
    r.layerOpacity = fibers.layerOpacity;
    r.palette = fibers.palette;
    r.paletteCount = fibers.paletteCount;
    r.outputSize = {run.frame.width, run.frame.height};
    r.outputOrigin = run.frame.origin;
    r.view = {s.preview.azimuth, s.preview.elevation};
    r.viewLo = run.frame.lo;
    r.viewHi = run.frame.hi;
    // The report lists every file with its size, itself included: it is written last (emit(Report)), then
    // all temporaries are renamed into place together.
    const auto& files = run.out.files();
    for (size_t i = 0; i < files.size(); ++i) r.files.push_back({run.written[i].first, files[i].final, size_t(files[i].bytes())});
    r.seconds.push_back({"total", std::chrono::duration<double>(Clock::now() - run.t0).count()});
    for (const OutputKind& o : outputKinds())
        if (o.after == Stage::Report && o.wanted(s))
            r.files.push_back({o.kind, (fs::path(s.outDir) / (run.stem + "." + extensionOf(o, s))).string(), 0});
}

RunReport runFelt(const Settings& given, const RunHooks& hooks) {
    RunState run(given, hooks);
    return runPhases(run);
}

RunReport runPhases(RunState& run) {
    prepare(run);
    grow(run);
    shade(run);
    emit(run, Stage::Shadow);
    light(run);
    emit(run, Stage::Lighting);
    tally(run);
    emit(run, Stage::Report);
    run.out.commit();
    return std::move(run.report);
}

}  // namespace felt
