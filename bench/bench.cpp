// felt_bench: stage timings for the paper's configuration (256x256 input, 9 + 3 layers, 10 segments:
// 786,432 strands, 8.65 million vertices, 1024x1024 preview), then for a sculpture of the same strand
// count on a 100k-triangle textured model. Speed lives here, not in the tests.
//
//   felt_bench [--size N] [--repeat N] [--threads N] [--out DIR] [--image-only | --sculpture-only]
//
// Each stage runs --repeat times; the minimum and median wall times are printed, with file sizes.
#include "felt.h"
#include "samples.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>

namespace fs = std::filesystem;
using namespace felt;

namespace {

struct Timing { double min = 0, median = 0; };

Timing timeIt(int repeat, const std::function<void()>& fn) {
    std::vector<double> t;
    for (int i = 0; i < repeat; ++i) {
        auto t0 = std::chrono::steady_clock::now();
        fn();
        t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(t.begin(), t.end());
    return {t.front(), t[t.size() / 2]};
}

void row(const char* stage, Timing t, const std::string& extra = "") {
    std::printf("%-26s %8.3f s  %8.3f s  %s\n", stage, t.min, t.median, extra.c_str());
    std::fflush(stdout);
}

}  // namespace

// A sculpture: a UV sphere of about 100,000 triangles with a 1024 x 512 striped texture, 65,536 roots
// per layer and the paper's 12 layers (786,432 strands, as the image case has), a 1024 x 1024 preview.
void benchSculpture(int repeat, const std::string& outDir) {
    Settings s;
    s.fibers.roots = 65536;
    s.preview.autoView = false;
    s.preview.azimuth = kModelAzimuth;
    s.preview.elevation = kModelElevation;
    Model model = samples::sphere(158, 316, 0.1f, samples::stripes(1024, 512, 12));
    {
        // Through a .glb, as a user's model comes (and so through finishModel).
        const std::string path = outDir + "/bench-sphere.glb";
        writeModel(path, model);
        model = readModel(path);
    }
    std::printf("\nsculpture: a sphere of %zu triangles, %d roots per layer, %d+%d layers\n", model.triangles.size(),
                s.fibers.roots, s.fibers.undirectedLayers, s.fibers.directedLayers);
    std::unique_ptr<MeshSurface> surface;
    row("roots (MeshSurface)", timeIt(repeat, [&] { surface = std::make_unique<MeshSurface>(model, s.fibers, s.seed); }));
    FiberSet fibers;
    row("fibers (plan + Eq. 2-4)", timeIt(repeat, [&] { fibers = growFibers(*surface, planStrands(*surface, s.fibers, s.seed), s.fibers, s.seed); }));
    std::printf("  %zu strands, %zu vertices\n", fibers.fiberCount(), fibers.vertexCount());
    ShadowGrid grid;
    LitFibers lit;
    row("shadow grid with core", timeIt(repeat, [&] { grid = buildShadowGrid(fibers, s.shadow, &model); }));
    std::printf("  grid %d x %d columns, %zu cells\n", grid.dims.x, grid.dims.y, grid.cellCount());
    row("lighting (fibres + core)", timeIt(repeat, [&] { lit = bakeLighting(fibers, grid, s.light, &model); }));
    row("shadow + lighting", timeIt(repeat, [&] {
        grid = buildShadowGrid(fibers, s.shadow, &model);
        lit = bakeLighting(fibers, grid, s.light, &model);
    }));
    Picture pic;
    const Framing frame = surface->framing(fibers, s.preview);
    const Timing previewTime = timeIt(repeat, [&] { pic = renderPreview(fibers, lit, frame, s.preview, &model); });
    row("preview render", previewTime, std::to_string(pic.width) + "x" + std::to_string(pic.height));
    {
        const std::string path = outDir + "/bench-sculpture.glb";
        GlbStats st;
        const Timing t = timeIt(repeat, [&] { st = writeGlb(path, fibers, lit, s.exporter, "bench", &model); });
        row("glb draco", t, std::to_string(st.bytes) + " bytes");
    }
}

int main(int argc, char** argv) {
    int size = 256, repeat = 3, threads = 0;
    bool sculpture = true, image = true;
    std::string outDir = fs::temp_directory_path() / "felt-bench";
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--image-only")) { sculpture = false; continue; }
        if (!std::strcmp(argv[i], "--sculpture-only")) { image = false; continue; }
        if (i + 1 >= argc) { std::fprintf(stderr, "felt_bench: %s needs a value\n", argv[i]); return 2; }
        if (!std::strcmp(argv[i], "--size")) size = std::atoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--repeat")) repeat = std::max(1, std::atoi(argv[i + 1]));
        else if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--out")) outDir = argv[i + 1];
        else {
            std::fprintf(stderr, "usage: felt_bench [--size N] [--repeat N] [--threads N] [--out DIR] [--image-only | --sculpture-only]\n");
            return 2;
        }
        ++i;
    }
    fs::create_directories(outDir);
    setThreadCount(threads);
    keepFreedMemory();  // as the CLI does, so the glb timings are the CLI's
    try {
      if (image) {
        Settings s;
        Image img = samples::photoLike(size, size);
        std::printf("felt %s bench: %dx%d input, %d+%d layers, %d segments, scale %d, %u hardware threads%s\n", kVersion,
                    size, size, s.fibers.undirectedLayers, s.fibers.directedLayers, s.fibers.segments, s.fibers.scale,
                    std::thread::hardware_concurrency(), threads ? (", --threads " + std::to_string(threads)).c_str() : "");
        std::printf("%-26s %10s  %10s\n", "stage", "min", "median");

        const ImagePlane plane(img, {}, s.fibers);
        StrandPlan plan;
        row("strand plan", timeIt(repeat, [&] { plan = planStrands(plane, s.fibers, s.seed); }));
        FiberSet fibers;
        row("fibers (Eq. 2-4)", timeIt(repeat, [&] { fibers = growFibers(plane, plan, s.fibers, s.seed); }));
        std::printf("  %zu strands, %zu vertices, %zu segments\n", fibers.fiberCount(), fibers.vertexCount(), fibers.segmentCount());

        ShadowGrid grid;
        row("shadow grid (Eq. 1)", timeIt(repeat, [&] { grid = buildShadowGrid(fibers, s.shadow); }));
        std::printf("  grid %d x %d x %d = %zu cells\n", grid.dims.x, grid.dims.y, grid.dims.z, size_t(grid.dims.x) * grid.dims.y * grid.dims.z);
        LitFibers lit;
        row("lighting (Eq. 5)", timeIt(repeat, [&] { lit = bakeLighting(fibers, grid, s.light); }));
        Timing shadowPlusLight = timeIt(repeat, [&] {
            grid = buildShadowGrid(fibers, s.shadow);
            lit = bakeLighting(fibers, grid, s.light);
        });
        row("shadow + lighting", shadowPlusLight);

        struct Mode { const char* name; Compression c; Geometry g; };
        for (Mode m : {Mode{"glb draco", Compression::Draco, Geometry::Lines}, Mode{"glb meshopt", Compression::Meshopt, Geometry::Lines},
                       Mode{"glb none", Compression::None, Geometry::Lines}, Mode{"glb draco ribbons", Compression::Draco, Geometry::Ribbons}}) {
            ExportSettings e = s.exporter;
            e.compress = m.c;
            e.geometry = m.g;
            std::string path = outDir + "/bench-" + std::string(m.name).substr(4) + ".glb";
            for (char& c : path) if (c == ' ') c = '-';
            GlbStats st;
            Timing t = timeIt(repeat, [&] { st = writeGlb(path, fibers, lit, e, "bench"); });
            char extra[128];
            std::snprintf(extra, sizeof extra, "%zu bytes, %.2f bytes/vertex", st.bytes, double(st.bytes) / double(fibers.vertexCount()));
            row(m.name, t, extra);
        }
        {
            std::string path = outDir + "/bench.vdb";
            Timing t = timeIt(repeat, [&] { writeVdb(path, grid, fibers, s); });
            row("vdb", t, std::to_string(fs::file_size(path)) + " bytes");
        }
        Picture pic;
        const Framing frame = plane.framing(fibers);
        Timing previewTime = timeIt(repeat, [&] { pic = renderPreview(fibers, lit, frame, s.preview); });
        row("preview render", previewTime, std::to_string(pic.width) + "x" + std::to_string(pic.height));
        {
            std::string path = outDir + "/bench.png";
            Timing t = timeIt(repeat, [&] { writeImage(path, pic); });
            row("preview png write", t, std::to_string(fs::file_size(path)) + " bytes");
        }
        {
            // --geometry shells at its defaults: the textures drawn, then encoded and written.
            ShellSet shells;
            row("shells render", timeIt(repeat, [&] { shells = renderShells(fibers, lit, frame, s.exporter, s.preview.background); }),
                std::to_string(shells.shells.size()) + " x " + std::to_string(shells.shells[0].image.width) + "x" +
                    std::to_string(shells.shells[0].image.height));
            GlbStats st;
            const std::string path = outDir + "/bench-shells.glb";
            Timing t = timeIt(repeat, [&] { st = writeShellsGlb(path, shells, "bench"); });
            char extra[128];
            std::snprintf(extra, sizeof extra, "%zu bytes, %.1f MB of GPU textures", st.bytes, st.shells.gpuBytes / 1e6);
            row("glb shells (PNG encode)", t, extra);
        }
      }
      if (sculpture) benchSculpture(repeat, outDir);
    } catch (const Error& e) {
        std::fprintf(stderr, "felt_bench: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
