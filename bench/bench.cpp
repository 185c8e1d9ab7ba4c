// felt_bench: stage timings for the paper's configuration (256x256 input, 9 + 3 layers, 10 segments:
// 786,432 strands, 8.65 million vertices, 1024x1024 preview), then for a sculpture of the same strand
// count on a 100k-triangle textured model. Speed lives here, not in the tests.
//
//   felt_bench [--size N] [--repeat N] [--threads N] [--out DIR] [--image-only | --sculpture-only]
//
// Each stage runs --repeat times; the minimum and median wall times are printed, with file sizes.
//
//   felt_bench --size 256,512,1024 [--repeat N] [--input PATTERN] [--style NAME] [--threads N] [--out DIR] [-- FELT ARGS]
//
// Scaling: several sizes (a comma in --size), or any --input, run the whole default pipeline (runFelt, as the CLI does)
// once per size, each in a child process of its own so that its peak RSS (VmHWM) is its own; with
// --repeat N, N rounds of all the sizes (interleaved, so the VM's drift touches every size alike), each
// stage's time the minimum of its N and its peak the largest; a second table gives each round's own
// ratios (a size against the first size in the same round) and their median. The first table
// gives each stage's wall and CPU seconds, its ratio to the first size's, the peak RSS when the stage
// ended, and the up-front memory estimate beside the measured peak. PATTERN names the input, %d for the
// size (e.g. baboon%d.png, or a model: sphere%d.glb, the size then only its name); without it a felt-sample
// photo of each size is made.
#include "felt.h"
#include "samples.h"
#include "settings.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <map>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

extern char** environ;

namespace fs = std::filesystem;
using namespace felt;

namespace {

struct Timing { double min = 0, median = 0; };

// The middle of v (the upper one of an even count); NAN when empty.
double medianOf(std::vector<double> v) {
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

Timing timeIt(int repeat, const std::function<void()>& fn) {
    std::vector<double> t;
    for (int i = 0; i < repeat; ++i) {
        auto t0 = std::chrono::steady_clock::now();
        fn();
        t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    return {*std::min_element(t.begin(), t.end()), medianOf(t)};
}

void row(const char* stage, Timing t, const std::string& extra = "") {
    std::printf("%-26s %8.3f s  %8.3f s  %s\n", stage, t.min, t.median, extra.c_str());
    std::fflush(stdout);
}

// ---------------------------------------------------------------------------------------------
// Scaling over input sizes.

// Peak resident set of this process so far, in bytes (VmHWM).
double peakRss() {
    std::FILE* f = std::fopen("/proc/self/status", "r");
    if (!f) return 0.0;
    char line[256];
    double kb = 0.0;
    while (std::fgets(line, sizeof line, f))
        if (!std::strncmp(line, "VmHWM:", 6)) kb = std::atof(line + 6);
    std::fclose(f);
    return kb * 1024.0;
}

double cpuSeconds() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

struct ScaleArgs {
    std::string input, style = "picture", outDir;
    std::vector<std::string> feltArgs;  // after --: more felt options, as the CLI takes them
};

Settings scaleSettings(int size, const ScaleArgs& a) {
    Settings s;
    if (std::string err = applyStyle(s, a.style); !err.empty()) throw Error(Phase::Usage, "--style: " + err);
    for (size_t i = 0; i < a.feltArgs.size(); ++i) {
        const std::string name = a.feltArgs[i].substr(a.feltArgs[i].find_first_not_of('-'));
        const Option* o = nullptr;
        for (const Option& opt : optionTable())
            if (name == opt.name) o = &opt;
        if (!o) throw Error(Phase::Usage, "unknown felt option " + a.feltArgs[i]);
        const std::string value = o->kind == OptionKind::Flag ? "" : i + 1 < a.feltArgs.size() ? a.feltArgs[++i] : "";
        if (std::string err = setOption(s, *o, value); !err.empty()) throw Error(Phase::Usage, err);
    }
    s.quiet = true;
    s.outDir = a.outDir + "/scale" + std::to_string(size);
    if (a.input.empty()) {
        s.input = a.outDir + "/photo" + std::to_string(size) + ".png";
        writeImage(s.input, samples::photoLike(size, size));
    } else {
        char buf[1024];
        std::snprintf(buf, sizeof buf, a.input.c_str(), size);
        s.input = buf;
    }
    return s;
}

// The child: one run, its stages printed one a line for the parent ("stage NAME WALL CPU PEAK").
int scaleChild(int size, const ScaleArgs& a) {
    const Settings s = scaleSettings(size, a);
    // A model's estimate is made by the run, from the model it reads (the report's); an image's from its header.
    const bool model = isModelFile(s.input);
    const ImageInfo info = model ? ImageInfo{size, size, 0, ""} : probeImage(s.input);
    std::printf("input %d %d\n", info.width, info.height);
    if (!model) std::printf("estimate %.0f\n", estimateMemory(info.width, info.height, s).total);
    double cpu0 = 0.0;
    RunHooks hooks;
    hooks.started = [&](const char*) { cpu0 = cpuSeconds(); };
    hooks.finished = [&](const StageTime& t) {
        std::printf("stage %s %.4f %.4f %.0f\n", t.name.c_str(), t.seconds, cpuSeconds() - cpu0, peakRss());
    };
    const double cpuStart = cpuSeconds();
    const RunReport r = runFelt(s, hooks);
    std::printf("stage total %.4f %.4f %.0f\n", r.seconds.back().seconds, cpuSeconds() - cpuStart, peakRss());
    std::printf("strands %zu\nvertices %zu\nglb %zu\n", r.strands, r.vertices, r.glb.bytes);
    if (model) std::printf("estimate %.0f\n", r.memoryEstimate);
    return 0;
}

struct ScaleRun {
    int size = 0;
    std::vector<std::string> order;
    std::map<std::string, std::array<double, 3>> stage;  // wall, cpu, peak RSS at its end
    std::map<std::string, double> facts;
};

ScaleRun runChild(int size, const std::vector<std::string>& childArgs) {
    int fd[2];
    if (pipe(fd) != 0) throw Error(Phase::Internal, "pipe failed");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addclose(&fa, fd[0]);
    std::vector<std::string> args = {"felt_bench", "--child", std::to_string(size)};
    args.insert(args.end(), childArgs.begin(), childArgs.end());
    std::vector<char*> argv;
    for (std::string& x : args) argv.push_back(x.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    if (posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, argv.data(), environ) != 0)
        throw Error(Phase::Internal, "cannot start a child felt_bench");
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    ScaleRun run;
    run.size = size;
    std::FILE* in = fdopen(fd[0], "r");
    char line[512], name[64];
    while (std::fgets(line, sizeof line, in)) {
        double w = 0, c = 0, m = 0;
        if (std::sscanf(line, "stage %63s %lf %lf %lf", name, &w, &c, &m) == 4) {
            run.order.push_back(name);
            run.stage[name] = {w, c, m};
        } else if (std::sscanf(line, "%63s %lf", name, &w) == 2) {
            run.facts[name] = w;
        }
    }
    std::fclose(in);
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        throw Error(Phase::Internal, "the run at size " + std::to_string(size) + " failed");
    return run;
}

int benchScaling(const std::vector<int>& sizes, int repeat, const std::vector<std::string>& childArgs) {
    std::vector<std::vector<ScaleRun>> rounds(static_cast<size_t>(repeat));  // every run: round, then size
    for (int round = 0; round < repeat; ++round)
        for (size_t k = 0; k < sizes.size(); ++k) {
            std::fprintf(stderr, "felt_bench: %d (round %d of %d) ...\n", sizes[k], round + 1, repeat);
            rounds[size_t(round)].push_back(runChild(sizes[k], childArgs));
        }
    // Per size: each stage's least wall and CPU time over the rounds, and its largest peak.
    std::vector<ScaleRun> runs = rounds.front();
    for (size_t round = 1; round < rounds.size(); ++round)
        for (size_t k = 0; k < runs.size(); ++k)
            for (auto& [name, t] : runs[k].stage) {
                auto it = rounds[round][k].stage.find(name);
                if (it == rounds[round][k].stage.end()) continue;
                t[0] = std::min(t[0], it->second[0]);
                t[1] = std::min(t[1], it->second[1]);
                t[2] = std::max(t[2], it->second[2]);
            }
    const ScaleRun& base = runs.front();
    std::printf("felt %s scaling: the default pipeline (runFelt), one child process per size, %u hardware threads\n", kVersion,
                std::thread::hardware_concurrency());
    if (repeat > 1)
        std::printf("wall seconds (ratio to %d) and CPU seconds, each the minimum of %d runs; the largest peak RSS at the stage's end\n\n",
                    base.size, repeat);
    else
        std::printf("wall seconds (ratio to %d), CPU seconds, peak RSS at the stage's end\n\n", base.size);
    std::printf("| stage |");
    for (const ScaleRun& r : runs) std::printf(" %dx%d wall | cpu | peak |", int(r.facts.at("input")), int(r.facts.at("input")));
    std::printf("\n|---|");
    for (size_t i = 0; i < runs.size(); ++i) std::printf("---|---|---|");
    std::printf("\n");
    for (const std::string& st : base.order) {
        std::printf("| %s |", st.c_str());
        for (const ScaleRun& r : runs) {
            auto it = r.stage.find(st);
            if (it == r.stage.end()) { std::printf(" - | - | - |"); continue; }
            const double ratio = it->second[0] / std::max(base.stage.at(st)[0], 1e-9);
            if (&r == &base) std::printf(" %.2f s | %.2f s | %.2f GB |", it->second[0], it->second[1], it->second[2] / 1e9);
            else std::printf(" %.2f s (%.1fx) | %.2f s | %.2f GB |", it->second[0], ratio, it->second[1], it->second[2] / 1e9);
        }
        std::printf("\n");
    }
    if (repeat > 1 && runs.size() > 1) {
        // The same ratios taken within each round (a size's run against the first size's run of the same
        // round, minutes apart rather than across the whole bench) and their median: a machine's speed drifts
        // between runs, and the minimum of a 0.1 s stage's few runs is luckier than that of a 2 s stage's.
        std::printf("\nwall-time ratio to %d within each round, and the median over the %d rounds\n\n| stage |", base.size, repeat);
        for (size_t k = 1; k < runs.size(); ++k) std::printf(" %d: per round | median |", runs[k].size);
        std::printf("\n|---|");
        for (size_t k = 1; k < runs.size(); ++k) std::printf("---|---|");
        std::printf("\n");
        for (const std::string& st : base.order) {
            std::printf("| %s |", st.c_str());
            for (size_t k = 1; k < runs.size(); ++k) {
                std::vector<double> q;
                for (const std::vector<ScaleRun>& rr : rounds) {
                    auto a = rr[k].stage.find(st), b = rr[0].stage.find(st);
                    if (a != rr[k].stage.end() && b != rr[0].stage.end()) q.push_back(a->second[0] / std::max(b->second[0], 1e-9));
                }
                std::string each;
                for (double x : q) {
                    char b[32];
                    std::snprintf(b, sizeof b, "%s%.1f", each.empty() ? "" : ", ", x);
                    each += b;
                }
                std::printf(" %s | %.1fx |", each.c_str(), medianOf(q));
            }
            std::printf("\n");
        }
    }
    std::printf("\n| size | strands | vertices | glb bytes | peak RSS | estimate | estimate / peak |\n|---|---|---|---|---|---|---|\n");
    for (const ScaleRun& r : runs) {
        const double peak = r.stage.at("total")[2], est = r.facts.at("estimate");
        std::printf("| %d | %.0f | %.0f | %.0f | %.2f GB | %.2f GB | %.2f |\n", r.size, r.facts.at("strands"), r.facts.at("vertices"),
                    r.facts.at("glb"), peak / 1e9, est / 1e9, est / peak);
    }
    return 0;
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
    {
        // --geometry shells on the model: the textures drawn in its UV space, then encoded and written.
        ShellSet shells;
        const Timing drawn = timeIt(repeat, [&] { shells = renderShells(fibers, lit, *surface, model, s.exporter); });
        row("shells render (UV space)", drawn, std::to_string(shells.shells.size()) + " x " + std::to_string(shells.shells[0].image.width) +
                                                   "x" + std::to_string(shells.shells[0].image.height));
        const std::string path = outDir + "/bench-sculpture-shells.glb";
        GlbStats st;
        const Timing t = timeIt(repeat, [&] { st = writeShellsGlb(path, shells, "bench", &model, &lit); });
        row("glb shells (PNG encode)", t, std::to_string(st.bytes) + " bytes");
    }
}

int main(int argc, char** argv) {
    int size = 256, repeat = 3, threads = 0, child = 0;
    bool repeatGiven = false;
    bool sculpture = true, image = true;
    std::string outDir = fs::temp_directory_path() / "felt-bench";
    std::vector<int> sizes;
    ScaleArgs scale;
    std::vector<std::string> childArgs;  // what every child of a scaling run is given
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--")) {
            for (int k = i + 1; k < argc; ++k) scale.feltArgs.push_back(argv[k]);
            break;
        }
        if (!std::strcmp(argv[i], "--image-only")) { sculpture = false; continue; }
        if (!std::strcmp(argv[i], "--sculpture-only")) { image = false; continue; }
        if (i + 1 >= argc) { std::fprintf(stderr, "felt_bench: %s needs a value\n", argv[i]); return 2; }
        if (!std::strcmp(argv[i], "--size")) {
            for (const char* p = argv[i + 1]; *p;) {
                sizes.push_back(std::atoi(p));
                while (*p && *p != ',') ++p;
                if (*p == ',') ++p;
            }
            size = sizes.empty() ? 0 : sizes.front();
        }
        else if (!std::strcmp(argv[i], "--child")) child = std::atoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--input")) scale.input = argv[i + 1];
        else if (!std::strcmp(argv[i], "--style")) scale.style = argv[i + 1];
        else if (!std::strcmp(argv[i], "--repeat")) repeat = std::max(1, std::atoi(argv[i + 1])), repeatGiven = true;
        else if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--out")) outDir = argv[i + 1];
        else {
            std::fprintf(stderr, "usage: felt_bench [--size N] [--repeat N] [--threads N] [--out DIR] [--image-only | --sculpture-only]\n"
                                 "       felt_bench --size N,N,... [--repeat N] [--input PATTERN] [--style NAME] [--threads N] [--out DIR] [-- FELT OPTIONS]\n");
            return 2;
        }
        ++i;
    }
    fs::create_directories(outDir);
    setThreadCount(threads);
    keepFreedMemory();  // as the CLI does, so the glb timings are the CLI's
    scale.outDir = outDir;
    try {
      if (child > 0) return scaleChild(child, scale);
      if (sizes.size() > 1 || !scale.input.empty()) {  // several sizes, or a given input: the scaling runs
        childArgs = {"--out", outDir, "--threads", std::to_string(threads), "--style", scale.style};
        if (!scale.input.empty()) childArgs.insert(childArgs.end(), {"--input", scale.input});
        if (!scale.feltArgs.empty()) {
            childArgs.push_back("--");
            childArgs.insert(childArgs.end(), scale.feltArgs.begin(), scale.feltArgs.end());
        }
        return benchScaling(sizes, repeatGiven ? repeat : 1, childArgs);
      }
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
            // (Timed first: a call's arguments are evaluated in no set order, and the label reads the result.)
            ShellSet shells;
            const Timing drawn = timeIt(repeat, [&] { shells = renderShells(fibers, lit, frame, s.exporter, s.preview.background); });
            row("shells render", drawn, std::to_string(shells.shells.size()) + " x " + std::to_string(shells.shells[0].image.width) + "x" +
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
