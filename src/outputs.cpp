// The outputs, one row each: what runFelt checks, writes, reports and counts in its memory estimate
// (felt.h, OutputKind, says how to add one). A row's write function is the glue between the RunState and its
// exporter (exporters/): it picks what the exporter needs and may fill the report.
#include "felt.h"

#include <filesystem>

namespace fs = std::filesystem;

namespace felt {

namespace {

// Measured (felt_bench --size 256,512,1024, peak RSS at each stage's end): OpenVDB's trees and write
// buffers per shadow-grid cell (7.4 bytes at all three sizes), and a glb worker's buffers per vertex of
// its chunk (Draco's mesh, its int32 copies of every component, symbols, the encoded buffer and the
// decode check: about 160 bytes).
constexpr double kVdbBytesPerCell = 10.0, kGlbBytesPerChunkVertex = 200.0;

std::string sourceName(const RunState& run) { return fs::path(run.s.input).filename().string(); }

// A tile's .glb: of the selection (what the front sees, simplified), only the strands whose root is the
// tile's own; the halo's are its neighbours'.
void ownStrandsOnly(GlbSelection& sel, const RunState& run) {
    const FiberSet& f = run.fibers;
    const glm::ivec4 own = run.piece->tile(run.tile);
    const size_t nf = f.fiberCount();
    if (sel.all()) {
        sel.flags.assign(f.vertexCount(), 0);
        sel.fiberVertices.assign(nf, 0);
        for (size_t i = 0; i < nf; ++i) {
            const uint32_t a = f.fiberStart[i], z = f.fiberStart[i + 1];
            for (uint32_t v = a; v < z; ++v) sel.flags[v] = uint8_t(GlbSelection::kWritten | (v + 1 < z ? GlbSelection::kJoined : 0));
            sel.fiberVertices[i] = z - a;
        }
    }
    parallelFor(0, nf, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) {
            const glm::ivec2 p = run.plane->pixelOf(f.root[i]);
            if (p.x >= own.x && p.x < own.x + own.z && p.y >= own.y && p.y < own.y + own.w) continue;
            for (uint32_t v = f.fiberStart[i]; v < f.fiberStart[i + 1]; ++v) sel.flags[v] = 0;
            sel.fiberVertices[i] = 0;
        }
    }, 4096);
}

// .glb: the strands as lines or ribbons (gltf.cpp), or the shells (shells.cpp).
void writeGlbOutput(const OutputPath& path, RunState& run) {
    const Settings& s = run.s;
    if (s.exporter.geometry == Geometry::Shells) {
        // The shells' textures drawn and encoded, and the file.
        const ShellSet shells = run.mesh ? renderShells(run.fibers, run.lit, *run.mesh, run.model, s.exporter)
                                         : renderShells(run.fibers, run.lit, run.frame, s.exporter, s.preview.background);
        run.report.glb = writeShellsGlb(path, shells, sourceName(run), run.core(), &run.lit);
        return;
    }
    // The .glb's strands alone leave out what the front cannot see and where a strand is straight
    // (visibility.cpp); the preview draws every one.
    // A flat piece's opaque base is one textured quad (planGlb; --no-base-quad keeps its strands), written as its core.
    auto plan = std::make_unique<GlbPlan>(planGlb(run.fibers, run.lit, run.frame, s.exporter));
    if (run.piece) ownStrandsOnly(plan->sel, run);
    run.report.glb = writeGlb(path, run.fibers, run.lit, s.exporter, sourceName(run),
                              plan->base.positions.empty() ? run.core() : &plan->base, &plan->sel);
    if (s.exporter.usd) run.glbPlan = std::move(plan);  // the .usda's strands, written next
}

// glTF: each worker's chunk being built, encoded and checked (the encoded chunks wait in a spool file,
// not in memory), and the core's geometry. Ribbons' chunks (two vertices a fibre vertex) take 1.7 times a
// line chunk's: by felt_bench, a 316-triangle sphere's ribbons 0.44 GB at peak for 0.49 estimated, a 512 px
// image's 0.97 for 1.00 (twice a line chunk's had put the sphere 16% over, past the bound's 15%).
double glbMemory(const RunSize& x, const Settings& s) {
    const double vertices = x.vertices, strands = x.strands;
    const int layers = x.layers;
    // A chunk never spans layers: at most a layer's vertices (every layer has the same roots).
    const double chunk = double(std::min<size_t>(s.exporter.chunkVertices, size_t(vertices / std::max(layers, 1)) + 1));
    const double groups = s.exporter.shells > 0 ? std::min(s.exporter.shells, layers) : layers;
    // Shells: a float raster (and its straight-alpha copy) per group at a time, every texture kept (float,
    // then PNG). A sculpture's textures are shellSize square; a group's strands are copied into texel
    // space twice (its chunks' pieces, then one list: 28 + 44 bytes a vertex, with seam and tile cuts),
    // and every shell's moved positions are written.
    const FiberSettings& f = s.fibers;
    const bool opaqueBase = !s.exporter.keepHidden && !s.exporter.strandBase && f.denseLayers > 0 && f.denseOpacity >= 1.0f;
    const double shellSide = s.exporter.shellSize > 0 ? s.exporter.shellSize : 1024;
    const double shellBytes = x.coreTriangles > 0 ? shellSide * shellSide * (16 * 2 + groups * 24) + vertices / groups * 1.1 * 72 +
                                                        x.coreVertices * 12 * groups
                                                  : x.previewPixels * (16 * 2 + groups * 24);
    // --material lit: the wool's colours (a copy of the per-vertex light, 4 bytes a vertex) and the relief
    // (reliefNormals): an image's per-vertex heights (12), a sculpture's per piece vertex (8 + 12, as the
    // pieces), its render (16 x 2 a texel at a time) and every shell's normal map kept (16 a texel).
    const double litBytes = s.exporter.material != MaterialKind::Lit ? 0.0
                            : x.coreTriangles > 0 ? vertices * 4 + vertices / groups * 1.1 * 20 + shellSide * shellSide * (16 * 2 + groups * 16)
                                                  : vertices * (4 + 12) + x.previewPixels * (16 * 2 + groups * 16);
    return s.exporter.geometry == Geometry::Shells
               ? shellBytes + litBytes
               : double(std::max(threadCount(), 1)) * chunk * kGlbBytesPerChunkVertex * (s.exporter.geometry == Geometry::Ribbons ? 1.7 : 1) +
                     x.coreVertices * 4 + x.coreTriangles * 24 +  // the core's packed colours and its indices per material (grown)
                     // the selection (visibility.cpp): per vertex seen and written, per fiber its count;
                     // an image's cull raster, 4 bytes an output pixel, then its opaque base's picture
                     // (16), its 8-bit copies and PNG (planGlb; 25 in all was 0.99 of
                     // bench_memory_estimate's 512 peak)
                     vertices * 2 + strands * 4 + (x.area > 0.0 ? 0.0 : x.previewPixels * (opaqueBase ? 32.0 : 4.4));
}

// .vdb: the shadow grid's density and T (vdb.cpp).
void writeVdbOutput(const OutputPath& path, RunState& run) {
    if (!run.piece) return writeVdb(path, run.grid, run.fibers, run.s);
    // A tile's: the cells whose centres lie over its own pixels (the border tiles' reach past the image).
    const PiecePlan& p = *run.piece;
    const glm::ivec4 own = p.tile(run.tile);
    const float pitchIn = run.plane->pitchIn, w = float(p.width), h = float(p.height);
    CellBox box;
    if (own.x > 0) box.lo.x = (float(own.x) - 0.5f * w) * pitchIn;
    if (own.x + own.z < p.width) box.hi.x = (float(own.x + own.z) - 0.5f * w) * pitchIn;
    if (own.y + own.w < p.height) box.lo.y = (0.5f * h - float(own.y + own.w)) * pitchIn;
    if (own.y > 0) box.hi.y = (0.5f * h - float(own.y)) * pitchIn;
    writeVdb(path, run.grid, run.fibers, run.s, &box);
}

// OpenVDB's float trees of density and T over the grid's cells, and its write buffers.
double vdbMemory(const RunSize& x, const Settings&) { return x.cells * kVdbBytesPerCell; }

// .nvdb: the .vdb written, read back and converted (nanovdb.cpp).
void writeNanoVdbOutput(const OutputPath& path, RunState& run) {
    const OutputPath* vdb = run.writtenAs("vdb");
    writeNanoVdb(path, vdb ? *vdb : OutputPath(""));
}

// The preview: the felt drawn from the view (preview.cpp), as PNG or EXR (image.cpp).
void writePreviewOutput(const OutputPath& path, RunState& run) {
    const Picture pic = renderPreview(run.fibers, run.lit, run.frame, run.s.preview, run.core());
    writeImage(path, pic);
}

// The picture and its straight-alpha copy; a model's also a depth buffer, and the strands' order (a depth
// key and an index, 16 bytes with padding).
double previewMemory(const RunSize& x, const Settings&) {
    return x.previewPixels * (x.coreTriangles > 0 ? 16 * 2 + 8 : 16 * 2) + (x.coreTriangles > 0 ? x.strands * 16 : 0);
}

// A tile's record (tiles.cpp): its plan, its own pixels and strands; written with the rest, so a tile
// folder with one is a whole tile.
void writeTileOutput(const OutputPath& path, RunState& run) {
    const std::string json = tileRecord(run);
    writeFileBytes(path, json.data(), json.size());
}

// .usda: the strands as BasisCurves, the core as a Mesh, the .vdb as a Volume (usd.cpp). Of the strands
// it holds what the .glb's lines hold (planGlb's selection), and a flat piece's base quad, when planGlb
// makes one, is its core as in the .glb. The core's textures are files beside it, <stem>.usd<i>.png (or
// .jpg, a model's JPEG as read), written in the same output set (listed in the report as usd-texture).
void writeUsdOutput(const OutputPath& path, RunState& run) {
    const Settings& s = run.s;
    // The .glb's lines' plan when they were written just before (the same selection: planGlb is a function
    // of the fibers, the light, the framing and the settings), else made here.
    const std::unique_ptr<GlbPlan> kept = std::move(run.glbPlan);
    const GlbPlan plan = kept ? std::move(*kept) : planGlb(run.fibers, run.lit, run.frame, s.exporter);
    const Model* core = plan.base.positions.empty() ? run.core() : &plan.base;
    std::vector<std::string> textures;
    for (size_t i = 0; core && i < core->textures.size(); ++i) {
        const Texture& t = core->textures[i];
        const bool asRead = !t.bytes.empty() && (t.mimeType == "image/png" || t.mimeType == "image/jpeg");
        const std::string name = run.stem + ".usd" + std::to_string(i) + (asRead && t.mimeType == "image/jpeg" ? ".jpg" : ".png");
        const fs::path target = fs::path(s.outDir) / name;
        std::error_code ec;
        if (fs::is_directory(target, ec)) throw Error(Phase::Output, "cannot write '" + target.string() + "': is a directory");
        if (fs::weakly_canonical(target, ec) == fs::weakly_canonical(s.input, ec))
            throw Error(Phase::Output, "output '" + target.string() + "' would overwrite '" + s.input + "'; choose another -o folder or name");
        run.out.write(name, [&](const OutputPath& p) {
            run.written.push_back({"usd-texture", p});
            if (asRead) {
                writeFileBytes(p, t.bytes.data(), t.bytes.size());
            } else {
                const std::string png = encodePng(t.image);
                writeFileBytes(p, png.data(), png.size());
            }
        });
        textures.push_back(name);
    }
    const std::string vdb = s.exporter.vdb ? run.stem + ".vdb" : "";
    run.report.usd = writeUsd(path, run.fibers, run.lit, s.exporter, sourceName(run), core, &plan.sel, textures, vdb);
}

// The selection as the .glb's (glbMemory's terms), a layer's curves (its written vertices, their
// fibers and counts: 12 bytes a vertex), and the text of a few chunks per worker.
double usdMemory(const RunSize& x, const Settings&) {
    const double layerVertices = x.vertices / std::max(x.layers, 1);
    return x.vertices * 2 + x.strands * 4 + (x.area > 0.0 ? 0.0 : x.previewPixels * 4.4) + layerVertices * 12 +
           double(std::max(threadCount(), 1)) * 4 * 32768 * 64;
}

// The report (report.cpp), last: it lists every file with its size, itself included, and its own size is
// known only once written, so it is made until the number is self-consistent.
void writeReportOutput(const OutputPath& path, RunState& run) {
    RunReport& r = run.report;
    OutputFile* self = nullptr;
    for (OutputFile& f : r.files)
        if (f.kind == "report") self = &f;
    std::string json = reportJson(run.given, r);
    for (int i = 0; self && i < 3; ++i) {
        self->bytes = json.size();
        json = reportJson(run.given, r);
    }
    writeFileBytes(path, json.data(), json.size());
}

}  // namespace

// The table: in the order the overwrite check names them and, within a stage, they are written.
const std::vector<OutputKind>& outputKinds() {
    static const std::vector<OutputKind> kOutputs = {
        // kind      extensions  extension  wanted                                               after           stage      write                memory
        {"glb",      "glb",      nullptr,   [](const Settings& s) { return s.exporter.glb; },     Stage::Lighting, "glb",     writeGlbOutput,      glbMemory},
        {"usd",      "usda",     nullptr,   [](const Settings& s) { return s.exporter.usd; },     Stage::Lighting, "usd",     writeUsdOutput,      usdMemory},
        {"vdb",      "vdb",      nullptr,   [](const Settings& s) { return s.exporter.vdb; },     Stage::Shadow,   "vdb",     writeVdbOutput,      vdbMemory},
        {"nvdb",     "nvdb",     nullptr,   [](const Settings& s) { return s.exporter.nanovdb; }, Stage::Lighting, "nanovdb", writeNanoVdbOutput,  nullptr},
        {"preview",  "png exr",  [](const Settings& s) { return s.preview.format; },
                                            [](const Settings& s) { return s.preview.enabled; },  Stage::Lighting, "preview", writePreviewOutput,  previewMemory},
        {"tile",     "tile.json", nullptr, [](const Settings& s) { return s.tiles.index >= 0; }, Stage::Report,  nullptr,   writeTileOutput,     nullptr},
        {"report",   "json",     nullptr,   [](const Settings&) { return true; },                 Stage::Report,   nullptr,   writeReportOutput,   nullptr},
    };
    return kOutputs;
}

std::string extensionOf(const OutputKind& o, const Settings& s) {
    if (o.extension) return o.extension(s);
    const std::string all = o.extensions;
    return all.substr(0, all.find(' '));
}

}  // namespace felt
