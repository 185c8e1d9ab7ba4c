// The pipeline, top to bottom: image -> surface -> strand plan -> fibers -> shadow grid -> lighting ->
// exporters -> report.
#include "felt.h"

#include "settings.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <unistd.h>

namespace fs = std::filesystem;

namespace felt {

namespace {

// Measured (felt_bench --size 256,512,1024, peak RSS at each stage's end): the resident pages of the
// process before any work (its ~260 shared libraries' mapped code and data; OpenImageIO's alone hold 122 MB,
// 29 MB of it heap their static constructors fill), OpenVDB's trees and write buffers per shadow-grid cell
// (7.4 bytes at all three sizes), and a glb worker's buffers per vertex of its chunk (Draco's mesh, its
// int32 copies of every component, symbols, the encoded buffer and the decode check: about 160 bytes).
constexpr double kProcessBytes = 150e6, kVdbBytesPerCell = 10.0, kGlbBytesPerChunkVertex = 200.0;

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
    // The .vdb: OpenVDB's float trees of density and T over the grid's cells, and its write buffers.
    const double vdb = !s.exporter.vdb ? 0 : cells * kVdbBytesPerCell;
    // glTF: each worker's chunk being built, encoded and checked (the encoded chunks wait in a spool
    // file, not in memory), and the core's geometry.
    // Shells: one float raster per group at a time, its texture and encoded copy, every texture kept.
    // A chunk never spans layers: at most a layer's vertices (every layer has the same roots).
    const double chunk = double(std::min<size_t>(s.exporter.chunkVertices, size_t(vertices / std::max(layers, 1)) + 1));
    const double groups = s.exporter.shells > 0 ? std::min(s.exporter.shells, layers) : layers;
    // Shells: a float raster (and its straight-alpha copy) per group at a time, every texture kept (float,
    // then PNG). A sculpture's textures are shellSize square; a group's strands are copied into texel
    // space twice (its chunks' pieces, then one list: 28 + 44 bytes a vertex, with seam and tile cuts),
    // and every shell's moved positions are written.
    const bool opaqueBase = !s.exporter.keepHidden && !s.exporter.strandBase && f.denseLayers > 0 && f.denseOpacity >= 1.0f;
    const double shellSide = s.exporter.shellSize > 0 ? s.exporter.shellSize : 1024;
    const double shellBytes = x.coreTriangles > 0 ? shellSide * shellSide * (16 * 2 + groups * 24) + vertices / groups * 1.1 * 72 +
                                                        x.coreVertices * 12 * groups
                                                  : x.previewPixels * (16 * 2 + groups * 24);
    const double exportBytes = !s.exporter.glb ? 0
                               : s.exporter.geometry == Geometry::Shells
                                   ? shellBytes
                                   : double(std::max(threadCount(), 1)) * chunk * kGlbBytesPerChunkVertex * (s.exporter.geometry == Geometry::Ribbons ? 2 : 1) +
                                         x.coreVertices * 4 + x.coreTriangles * 24 +  // the core's packed colours and its indices per material (grown)
                                         // the selection (visibility.cpp): per vertex seen and written, per
                                         // fiber its count; an image's cull raster, 4 bytes an output pixel,
                                         // then its opaque base's picture (16), its 8-bit copies and PNG
                                         // (planGlb; 25 in all was 0.99 of bench_memory_estimate's 512 peak)
                                         vertices * 2 + strands * 4 + (x.area > 0.0 ? 0.0 : x.previewPixels * (opaqueBase ? 32.0 : 4.4));
    // The picture and its straight-alpha copy; a model's also a depth buffer, and the strands' order (a
    // depth key and an index, 16 bytes with padding).
    const double preview = !s.preview.enabled ? 0 : x.previewPixels * (x.coreTriangles > 0 ? 16 * 2 + 8 : 16 * 2) +
                                                         (x.coreTriangles > 0 ? strands * 16 : 0);
    e.vertices = vertices;
    if (s.exporter.glb && s.exporter.compress == Compression::None)
        e.glbBytes = uncompressedGlbBytes(vertices, strands, layers, s.exporter) + x.coreVertices * 48 + x.coreTriangles * 12;
    // The peak is the largest stage's (runFelt frees what no later stage needs): every stage holds the
    // process's own pages, the input and the fibers; the plan lives while the fibers grow, the grid
    // until the lighting is baked (its density only until the .vdb is written), the colours from then on.
    const double held = kProcessBytes + x.inputBytes + fibers;
    e.phases.fibers = held + plan;
    e.phases.shadow = held + e.shadowGrid;
    e.phases.vdb = held + e.shadowGrid + vdb;
    // The lighting holds T alone of the grid (4 bytes a cell) and sorts the fibers into tiles (8 bytes
    // each); after it, the fibers' roots are gone (but for a sculpture's shells).
    const double lighting = cells * 4 + strands * 8;
    const double after = held - (x.coreTriangles > 0 && s.exporter.geometry == Geometry::Shells ? 0.0 : strands * 4);
    e.phases.lighting = held + lighting + lit;
    e.phases.glb = after + lit + exportBytes;
    e.phases.preview = after + lit + preview;
    e.phases.read = x.readPeak > 0.0 ? kProcessBytes + x.readPeak : 0.0;
    e.phases.surface = x.surfacePeak > 0.0 ? kProcessBytes + x.surfacePeak : 0.0;
    e.total = std::max({e.phases.read, e.phases.surface, e.phases.fibers, e.phases.shadow, e.phases.vdb, e.phases.lighting, e.phases.glb,
                        e.phases.preview});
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
    if (s.exporter.nanovdb) names.push_back(stem + ".nvdb");
    if (s.preview.enabled) names.push_back(stem + "." + s.preview.format);
    names.push_back(stem + ".json");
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

}  // namespace

RunReport runFelt(const Settings& given, const RunHooks& hooks) {
    if (std::string err = validate(given); !err.empty()) throw Error(Phase::Usage, err);
    const auto t0 = Clock::now();
    RunReport r;
    r.memoryLimit = memoryLimitGiB(given) * 1073741824.0;
    const bool sculpture = isModelFile(given.input);
    r.sculpture = sculpture;
    // The settings a model or an image resolves: a model keeps its own size and is seen from a
    // three-quarter view unless told otherwise.
    Settings s = given;
    s.fibers.paletteResponse = paletteResponse(s.light);
    if (sculpture && s.preview.autoView) {
        s.preview.azimuth = kModelAzimuth;
        s.preview.elevation = kModelElevation;
    }
    auto warn = [&](const std::string& w) {
        r.warnings.push_back(w);
        if (hooks.warning) hooks.warning(w);
    };

    // Everything that can be checked cheaply is checked before the heavy work, the input first.
    if (sculpture && !s.mask.empty()) throw Error(Phase::Usage, "--mask is for images; a model's texture alpha says where felt grows");
    // A mask's, a map's and a texture's decode against --max-memory (each alone: the run's estimate,
    // checkMemory, counts them once they are read), and their headers against their files' sizes.
    const double decodeLimit = memoryLimitGiB(s) * 1073741824.0;
    auto checkDecode = [&](const std::string& file) {
        const ImageInfo info = probeImage(file);
        std::error_code ec;
        const auto bytes = fs::file_size(file, ec);
        checkDecodedSize(info, ec ? kNoLimit : double(bytes), decodeLimit, file);
        return info;
    };
    for (const MapSpec& m : s.maps) {
        const ImageInfo info = checkDecode(m.file);
        if (m.name == MapName::Direction && info.channels < 3)
            throw Error(Phase::Input, "--map direction: '" + m.file + "' is grey; a flow map needs R, G (its direction) and B or alpha (its weight)");
    }
    if (!sculpture) {
        r.input = probeImage(s.input);
        if (!s.mask.empty()) checkDecode(s.mask);
        checkMemory(r.input, s);
        checkGeometry(r.input, s);
        r.memoryEstimate = estimateMemory(r.input.width, r.input.height, s).total;
        if (hooks.note) {
            char n[160];
            std::snprintf(n, sizeof n, "memory estimate %.2f GiB (limit %.2f GiB)", estimateMemory(r.input.width, r.input.height, s).total / 1073741824.0,
                          memoryLimitGiB(s));
            hooks.note(n);
        }
    }
    const std::string stem = s.outStem.empty() ? stemOf(s.input) : s.outStem;
    checkOutputs(s, stem);

    OutputSet out(s.outDir);

    // The surface: an image's plane, or a model's surface (which is also the felt's solid core).
    Image img;
    std::vector<float> mask;
    std::vector<ParamMap> maps;
    Model model;
    std::unique_ptr<Surface> surface;
    {
        Timer t(r, hooks, "read");
        if (sculpture) {
            model = readModel(s.input, s.allowDir, decodeLimit);
            for (const std::string& w : model.warnings) warn("'" + s.input + "': " + w);
            if (s.fibers.size > 0.0f) scaleModel(model, s.fibers.size);
            r.input = {0, 0, 0, fs::path(s.input).extension().string().substr(1)};
            r.model = {model.triangles.size(), model.positions.size(), model.textures.size(), model.area};
            // Checked as soon as the model is read, before anything is made of it (MeshSurface, the
            // maps, the UV overlap): its size, then the memory the whole run will take.
            checkGeometry(model, s);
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
            if (hooks.note) {
                char n[400];
                std::snprintf(n, sizeof n, "density %s: a root every %.4g m; memory estimate %.2f GiB (limit %.2f GiB)", d,
                              r.rootPitch, e.total / 1073741824.0, memoryLimitGiB(s));
                hooks.note(n);
            }
            checkMemory(model, s);
            // The reader's copies are gone: their heap goes back to the kernel, so that what the run holds
            // from here on is what is live (the estimate's phases count it so).
            releaseFreedMemory();
        } else {
            img = readImage(s.input);
            if (!s.mask.empty()) mask = readMask(s.mask, img.width, img.height, decodeLimit);
        }
        if (sculpture && !s.maps.empty() && model.uvs.size() != model.positions.size())
            throw Error(Phase::Input, "--map: '" + s.input + "' has no UVs, and a model's maps are looked up in UV space");
        if (sculpture && s.exporter.glb && s.exporter.geometry == Geometry::Shells) {
            // A sculpture's shells are textured in its UV space (Lengyel et al. 2001).
            if (model.uvs.size() != model.positions.size())
                throw Error(Phase::Input, "--geometry shells: '" + s.input + "' has no UVs, and a model's shells are textured in its UV space; "
                                          "use --geometry lines or ribbons");
            if (const double shared = uvOverlap(model); shared > 0.02 && s.exporter.shellUVs == ShellUVs::Model) {
                char b[64];
                std::snprintf(b, sizeof b, "%.0f%%", 100.0 * shared);
                warn("'" + s.input + "': " + b + " of its UV area is mapped from more than one part of the surface (mirrored, tiled or "
                     "overlapping UVs), so there its shells show each other's felt (--shell-uvs auto or atlas: an atlas of their own)");
            }
        }
        for (const MapSpec& m : s.maps) {
            maps.push_back(readParamMap(resolvedMap(m, s.fibers), decodeLimit));
            r.maps.push_back(maps.back().spec);
        }
    }
    if (sculpture) {
        Timer t(r, hooks, "roots");
        auto mesh = std::make_unique<MeshSurface>(model, s.fibers, s.seed);
        releaseFreedMemory();  // the surface's build temporaries, likewise
        if (!mesh->directedEdges() && s.fibers.directedLayers > 0)
            warn("'" + s.input + "' has no " + (model.uvs.empty() ? "UVs" : "texture") + ": its directed layers grow undirected (Eq. 3)");
        surface = std::move(mesh);
    } else {
        auto plane = std::make_unique<ImagePlane>(img, mask, s.fibers);
        if (!(plane->coverageSum() > 0.0))
            throw Error(Phase::Input, "nothing to grow: " +
                                          (s.mask.empty() ? "every pixel of '" + s.input + "' is transparent (alpha 0)"
                                                          : "'" + s.mask + "' masks out every visible pixel of '" + s.input + "'"));
        surface = std::move(plane);
    }
    surface->maps = std::move(maps);
    const Model* core = sculpture ? &model : nullptr;
    FiberSet fibers;
    {
        Timer t(r, hooks, "fibers");
        const StrandPlan plan = planStrands(*surface, s.fibers, s.seed);
        if (plan.strands.empty())
            throw Error(Phase::Input, "nothing to grow: no strand of '" + s.input + "' grew (its alpha" +
                                          (sculpture ? std::string(" is") : std::string(" or mask is")) + " nearly 0 everywhere" +
                                          (s.maps.empty() ? "" : ", or its density or layers map 0") + ")");
        r.candidates = plan.candidates;
        r.roots = surface->rootCount();
        fibers = growFibers(*surface, plan, s.fibers, s.seed);
    }
    ShadowGrid grid;
    { Timer t(r, hooks, "shadow"); grid = buildShadowGrid(fibers, s.shadow, core); }
    // The .vdb needs the grid and the fibers, not the light: written before the lighting, its OpenVDB
    // trees are gone before the baked colours are made, and the grid is freed once the lighting has
    // looked it up, before the glb's and the preview's working memory is taken. Each stage's peak is
    // then the fibers, the colours and its own memory (memoryPhases).
    OutputPath vdbTemp("");
    if (s.exporter.vdb) {
        Timer t(r, hooks, "vdb");
        out.write(stem + ".vdb", [&](const OutputPath& path) {
            vdbTemp = path;
            writeVdb(path, grid, fibers, s);
        });
    }
    // The lighting looks up T alone: the density (the .vdb's), the core's solid fractions and the
    // splat's fibre order go now, and the heap OpenVDB's trees were built in is handed back, so the
    // baked colours do not come on top of them.
    grid.density = BigArray<float>();
    grid.solid = BigArray<uint8_t>();
    grid.fiberOrder = BigArray<uint32_t>();
    releaseFreedMemory();
    LitFibers lit;
    {
        Timer t(r, hooks, "lighting");
        LightSettings light = s.light;
        light.toViewer = viewerDirection(s.preview.azimuth, s.preview.elevation);  // the sheen's viewer
        lit = bakeLighting(fibers, grid, light, core);
    }
    r.gridDims = grid.dims;
    grid = ShadowGrid{};
    const Framing frame = sculpture ? static_cast<const MeshSurface&>(*surface).framing(fibers, s.preview)
                                    : static_cast<const ImagePlane&>(*surface).framing(fibers);
    // Past the framing, the strands' roots only a sculpture's shells look up (their colours stay: a
    // vertex's lit colour is its strand's under its light, LitFibers::colorOf).
    if (!(sculpture && s.exporter.glb && s.exporter.geometry == Geometry::Shells)) fibers.root = BigArray<uint32_t>();
    if (s.exporter.glb && s.exporter.geometry == Geometry::Shells) {
        Timer t(r, hooks, "glb");  // the shells' textures drawn and encoded, and the file
        const ShellSet shells = sculpture ? renderShells(fibers, lit, static_cast<const MeshSurface&>(*surface), model, s.exporter)
                                          : renderShells(fibers, lit, frame, s.exporter, s.preview.background);
        r.glb = out.write(stem + ".glb", [&](const OutputPath& path) {
            return writeShellsGlb(path, shells, fs::path(s.input).filename().string(), core, &lit);
        });
    } else if (s.exporter.glb) {
        Timer t(r, hooks, "glb");
        // The .glb's strands alone leave out what the front cannot see and where a strand is straight
        // (visibility.cpp); the preview below draws every one.
        const GlbPlan plan = planGlb(fibers, lit, frame, s.exporter);
        r.glb = out.write(stem + ".glb", [&](const OutputPath& path) {
            return writeGlb(path, fibers, lit, s.exporter, fs::path(s.input).filename().string(),
                            plan.base.positions.empty() ? core : &plan.base, &plan.sel);
        });
    }
    // The glb's chunks are freed: their heap goes back to the kernel, so that the preview's picture does
    // not come on top of the blocks it does not fit in.
    releaseFreedMemory();
    if (s.exporter.nanovdb) {
        Timer t(r, hooks, "nanovdb");
        out.write(stem + ".nvdb", [&](const OutputPath& path) { writeNanoVdb(path, vdbTemp); });
    }
    if (s.preview.enabled) {
        Timer t(r, hooks, "preview");
        const Picture pic = renderPreview(fibers, lit, frame, s.preview, core);
        out.write(stem + "." + s.preview.format, [&](const OutputPath& path) { writeImage(path, pic); });
    }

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
    r.outputSize = {frame.width, frame.height};
    r.outputOrigin = frame.origin;
    r.view = {s.preview.azimuth, s.preview.elevation};
    r.viewLo = frame.lo;
    r.viewHi = frame.hi;

    // The report lists every file with its size, itself included: it is written last, then all
    // temporaries are renamed into place together.
    for (const OutputSet::File& f : out.files()) {
        std::string ext = fs::path(f.final).extension().string().substr(1);
        r.files.push_back({ext == "exr" || ext == "png" ? "preview" : ext, f.final, size_t(f.bytes())});
    }

    r.seconds.push_back({"total", std::chrono::duration<double>(Clock::now() - t0).count()});
    r.files.push_back({"report", (fs::path(s.outDir) / (stem + ".json")).string(), 0});
    std::string json = reportJson(given, r);
    // The report's own size is known only once written: iterate until the number is self-consistent.
    for (int i = 0; i < 3; ++i) {
        r.files.back().bytes = json.size();
        json = reportJson(given, r);
    }
    out.write(stem + ".json", [&](const OutputPath& path) { writeFileBytes(path, json.data(), json.size()); });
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
    if (r.sculpture) {
        std::snprintf(buf, sizeof buf, "%.6g", r.model.area);
        o += "  \"input\": {\"path\": " + jsonQuote(s.input) + ", \"format\": " + jsonQuote(r.input.format) + ", \"triangles\": " +
             std::to_string(r.model.triangles) + ", \"vertices\": " + std::to_string(r.model.vertices) + ", \"textures\": " +
             std::to_string(r.model.textures) + ", \"area_m2\": " + buf + "},\n";
    } else {
        o += "  \"input\": {\"path\": " + jsonQuote(s.input) + ", \"width\": " + std::to_string(r.input.width) +
             ", \"height\": " + std::to_string(r.input.height) + ", \"channels\": " + std::to_string(r.input.channels) +
             ", \"format\": " + jsonQuote(r.input.format) + "},\n";
    }
    if (!s.mask.empty()) o += "  \"mask\": " + jsonQuote(s.mask) + ",\n";
    if (!r.maps.empty()) {
        // The parameter maps used, each with the range its 0..1 became.
        o += "  \"maps\": [";
        for (size_t i = 0; i < r.maps.size(); ++i) {
            const MapSpec& m = r.maps[i];
            std::snprintf(buf, sizeof buf, ", \"lo\": %g, \"hi\": %g}", double(m.lo), double(m.hi));
            o += std::string(i ? ",\n" : "\n") + "    {\"name\": " + jsonQuote(kMapNames[size_t(m.name)]) + ", \"file\": " + jsonQuote(m.file) + buf;
        }
        o += "\n  ],\n";
    }
    o += "  \"seed\": " + std::to_string(s.seed) + ",\n";
    o += "  \"kind\": " + std::string(r.sculpture ? "\"sculpture\"" : "\"image\"") + ",\n";
    o += "  \"roots\": " + std::to_string(r.roots) + ",\n";
    if (r.sculpture) {
        // What chose the roots per layer, and their spacing.
        std::snprintf(buf, sizeof buf, "%.6g", r.rootPitch);
        o += "  \"root_pitch_m\": " + std::string(buf) + ",\n  \"density\": " + jsonQuote(r.density) + ",\n";
    }
    o += "  \"strands\": " + std::to_string(r.strands) + ",\n";
    o += "  \"vertices\": " + std::to_string(r.vertices) + ",\n";
    o += "  \"segments\": " + std::to_string(r.segments) + ",\n";
    // What grew of what could: alpha and the mask thin the strands out.
    std::snprintf(buf, sizeof buf, "%.6f", r.candidates ? double(r.strands) / double(r.candidates) : 0.0);
    o += "  \"grown\": {\"strands\": " + std::to_string(r.strands) + ", \"of\": " + std::to_string(r.candidates) +
         ", \"fraction\": " + buf + "},\n";
    std::string opacity;
    for (float a : r.layerOpacity) {
        std::snprintf(buf, sizeof buf, "%g", double(a));
        opacity += (opacity.empty() ? "" : ", ") + std::string(buf);
    }
    o += "  \"layers\": {\"undirected\": " + std::to_string(r.undirectedLayers) + ", \"directed\": " +
         std::to_string(r.directedLayers) + ", \"upright\": " + std::to_string(r.uprightLayers) + ", \"total\": " +
         std::to_string(r.undirectedLayers + r.directedLayers + r.uprightLayers) + ", \"grown\": " + std::to_string(r.grownLayers) +
         ", \"opacity\": [" + opacity + "]},\n";
    if (!r.palette.empty()) {
        // The wool palette (linear RGB and its sRGB hex, as a felter would pick it) and each colour's
        // share of the strands.
        o += "  \"palette\": [";
        size_t all = 0;
        for (size_t n : r.paletteCount) all += n;
        for (size_t k = 0; k < r.palette.size(); ++k) {
            const glm::vec3 c = r.palette[k];
            auto hex = [](float v) { return int(std::lround(255.0f * linearToSrgb(std::clamp(v, 0.0f, 1.0f)))); };
            std::snprintf(buf, sizeof buf, "%s\n    {\"linear\": [%.5f, %.5f, %.5f], \"srgb\": \"#%02x%02x%02x\", \"share\": %.5f}",
                          k ? "," : "", double(c.r), double(c.g), double(c.b), hex(c.r), hex(c.g), hex(c.b),
                          all ? double(r.paletteCount[k]) / double(all) : 0.0);
            o += buf;
        }
        o += "\n  ],\n";
    }
    // The preview covers what grew: output_size pixels from output_origin of the whole output raster
    // (input size x --scale).
    o += "  \"output_size\": [" + std::to_string(r.outputSize.x) + ", " + std::to_string(r.outputSize.y) + "],\n";
    o += "  \"output_origin\": [" + std::to_string(r.outputOrigin.x) + ", " + std::to_string(r.outputOrigin.y) + "],\n";
    std::snprintf(buf, sizeof buf, "[%g, %g]", double(r.view.x), double(r.view.y));
    o += std::string("  \"view\": ") + buf + ",\n";
    // The world box the preview fits to its raster, as a client must to draw the same picture.
    std::snprintf(buf, sizeof buf, "[[%.9g, %.9g, %.9g], [%.9g, %.9g, %.9g]]", double(r.viewLo.x), double(r.viewLo.y), double(r.viewLo.z),
                  double(r.viewHi.x), double(r.viewHi.y), double(r.viewHi.z));
    o += std::string("  \"view_box\": ") + buf + ",\n";
    if (!r.warnings.empty()) {
        o += "  \"warnings\": [";
        for (size_t i = 0; i < r.warnings.size(); ++i) o += (i ? ", " : "") + jsonQuote(r.warnings[i]);
        o += "],\n";
    }
    // The up-front estimate of the run's peak memory and the limit it was held to (--max-memory).
    std::snprintf(buf, sizeof buf, "  \"memory\": {\"estimate_bytes\": %.0f, \"limit_bytes\": %.0f},\n", r.memoryEstimate, r.memoryLimit);
    o += buf;
    o += "  \"shadow_grid\": [" + std::to_string(r.gridDims.x) + ", " + std::to_string(r.gridDims.y) + ", " +
         std::to_string(r.gridDims.z) + "],\n";
    if (s.exporter.glb) {
        o += "  \"glb\": {\"primitives\": " + std::to_string(r.glb.primitives) + ", \"vertices\": " +
             std::to_string(r.glb.vertices) + ", \"indices\": " + std::to_string(r.glb.indices) + ", \"bytes\": " +
             std::to_string(r.glb.bytes);
        if (s.exporter.geometry != Geometry::Shells)  // what the strands' primitives hold (visibility.cpp may leave some out)
            o += ", \"segments\": " + std::to_string(r.glb.segments) + ", \"layers\": " + std::to_string(r.glb.layers);
        if (s.exporter.geometry == Geometry::Shells) {
            // What the shells hold: textures (sRGB PNG, straight alpha), their size, the GPU memory they
            // take with mipmaps, and each one's layers and height.
            const auto& sh = r.glb.shells;
            std::string layers, heights;
            for (size_t i = 0; i < sh.layers.size(); ++i) {
                layers += (i ? ", [" : "[") + std::to_string(sh.layers[i][0]) + ", " + std::to_string(sh.layers[i][1]) + "]";
                std::snprintf(buf, sizeof buf, "%s%.6g", i ? ", " : "", double(sh.heights[i]));
                heights += buf;
            }
            std::snprintf(buf, sizeof buf, "%.0f", sh.gpuBytes);
            o += ", \"shells\": {\"textures\": " + std::to_string(sh.textures) + ", \"width\": " + std::to_string(sh.width) +
                 ", \"height\": " + std::to_string(sh.height) + ", \"format\": \"image/png\", \"image_bytes\": " +
                 std::to_string(sh.imageBytes) + ", \"gpu_bytes\": " + buf + ", \"layers\": [" + layers +
                 "], \"heights_m\": [" + heights + "]}";
        }
        if (r.sculpture || r.glb.core.primitives > 0)  // an image's: its opaque base's quad (planGlb)
            o += ", \"core\": {\"primitives\": " + std::to_string(r.glb.core.primitives) + ", \"vertices\": " +
                 std::to_string(r.glb.core.vertices) + ", \"triangles\": " + std::to_string(r.glb.core.triangles) + "}";
        o += "},\n";
    }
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
