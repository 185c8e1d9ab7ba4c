// felt_fuzz: a bounded, seeded mutation fuzz of the targets in fuzz.h (felt's own loop, no libFuzzer:
// GCC's -fsanitize=address,undefined does the finding, FELT_SANITIZE=ON).
//
//   felt_fuzz image|options|model [--seconds S | --runs N] [--seed N] [--run K] [--work DIR] [--regressions DIR]
//
// Run k's input is a pure function of (seed, k): the seed inputs first, unchanged, then each a stack of
// mutations of one of them. So a failure at run k is reproduced with --seed N --run K. The loop stops
// after S seconds (default 30). The regression inputs, DIR/<target>/*.b64 (tests/fuzz/regressions: each
// an input that once broke felt, base64, after '#' comment lines that say what it broke), come first
// among the seeds, so every run replays them before anything else.
#include "fuzz.h"

#include "felt.h"
#include "samples.h"
#include "settings.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/common_interface_defs.h>
#endif

namespace fs = std::filesystem;
using namespace felt;

namespace {

using Input = std::string;

// ---- Seeds -------------------------------------------------------------------------------------------

// Small images in every format the image target picks, written by OpenImageIO: RGB, RGBA with partial
// alpha (a GIF's alpha is its fourth of four channels: the heap overflow this fuzz found), grey, float.
std::vector<Input> imageSeeds(const std::string& dir) {
    std::vector<Input> seeds;
    const Image photo = samples::photoLike(12, 10), cut = samples::cutout(9, 9);
    const auto& exts = fuzz::imageExtensions();
    for (size_t e = 0; e < exts.size(); ++e) {
        for (int variant = 0; variant < 3; ++variant) {
            const std::string path = dir + "/seed." + exts[e];
            const Image& img = variant == 1 ? cut : photo;
            const int channels = variant == 2 ? 1 : 4;
            const OIIO::TypeDesc type = exts[e] == "exr" || exts[e] == "hdr" ? OIIO::TypeDesc::FLOAT
                                        : variant == 2                       ? OIIO::TypeDesc::UINT16
                                                                             : OIIO::TypeDesc::UINT8;
            std::vector<float> px;
            for (const glm::vec4& p : img.pixels)
                for (int k = 0; k < channels; ++k) px.push_back(k == 3 ? p.a : linearToSrgb(p[k]));
            auto out = OIIO::ImageOutput::create(path);
            if (!out) continue;
            OIIO::ImageSpec spec(img.width, img.height, channels, type);
            if (channels == 4) spec.alpha_channel = 3;
            if (!out->open(path, spec) || !out->write_image(OIIO::TypeDesc::FLOAT, px.data()) || !out->close()) continue;
            out.reset();
            std::FILE* fp = std::fopen(path.c_str(), "rb");
            Input bytes(1, char(e));  // the target's extension byte
            char buf[4096];
            for (size_t n; fp && (n = std::fread(buf, 1, sizeof buf, fp)) > 0;) bytes.append(buf, n);
            if (fp) std::fclose(fp);
            if (bytes.size() > 1) seeds.push_back(bytes);
        }
    }
    return seeds;
}

Input joined(const std::vector<std::string>& args) {
    Input d;
    for (const std::string& a : args) d.append(a).push_back('\0');
    return d;
}

std::vector<Input> optionSeeds() {
    const std::vector<std::vector<std::string>> lines = {
        {"in.png"},
        {"in.png", "-o", "out", "-q"},
        {"-i", "in.png", "-o", "out/model.glb", "--compress", "meshopt", "--geometry", "ribbons"},
        {"in.png", "--seed", "7", "--light", "1,2,3", "--no-shadow", "--compress", "none"},
        {"in.png", "--preview-format", "exr", "--background", "0,0,0,0", "--view", "35,25", "--half"},
        {"in.png", "--mask", "m.png", "--voxel", "2", "--extinction", "0.2", "--no-vdb"},
        {"in.png", "--undirected", "2", "--directed", "1", "--segments", "3", "--scale", "2", "--sigma=0.5"},
        {"in.png", "--size", "0.01", "--segment-length", "2", "--layer-spacing", "0", "--ribbon-width", "1"},
        {"in.png", "--ambient", "0.5,0.4,0.3", "--diffuse", "1,1,1", "--opacity", "1", "--alpha", "2", "--beta", "0"},
        {"in.png", "--position-bits", "8", "--max-memory", "0.01", "--no-glb", "--no-preview"},
        {"--help"},
    };
    std::vector<Input> seeds;
    for (const auto& l : lines) seeds.push_back(joined(l));
    return seeds;
}

// Regression inputs: base64 after '#' comment lines (white space ignored), in the order of their names.
std::vector<Input> regressionInputs(const std::string& dir) {
    std::vector<Input> in;
    std::error_code ec;
    if (dir.empty() || !fs::is_directory(dir, ec)) return in;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().extension() == ".b64") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) {
        std::FILE* fp = std::fopen(f.c_str(), "rb");
        std::string text;
        char buf[4096];
        for (size_t n; fp && (n = std::fread(buf, 1, sizeof buf, fp)) > 0;) text.append(buf, n);
        if (fp) std::fclose(fp);
        Input d;
        uint32_t acc = 0;
        int bits = 0;
        bool comment = false, lineStart = true;
        for (char c : text) {
            if (lineStart && c == '#') comment = true;
            lineStart = c == '\n';
            if (comment) { comment = c != '\n'; continue; }
            const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
            const char* at = c ? std::strchr(k, c) : nullptr;
            if (!at) continue;  // white space, '=' padding
            acc = acc << 6 | uint32_t(at - k);
            bits += 6;
            if (bits >= 8) { bits -= 8; d.push_back(char(acc >> bits & 0xff)); }
        }
        in.push_back(d);
    }
    return in;
}

// ---- Mutations ---------------------------------------------------------------------------------------

struct Mutator {
    Rng rng;
    const std::vector<Input>& seeds;
    size_t below(size_t n) { return n ? size_t(rng.next() % n) : 0; }
    // Headers decide most of a reader's paths: half the positions fall in the first 64 bytes.
    size_t position(const Input& d) { return rng.next() & 1 ? below(std::min<size_t>(d.size(), 64)) : below(d.size()); }

    void bytes(Input& d) {
        static const uint32_t interesting[] = {0, 1, 0x7f, 0x80, 0xff, 0x7fff, 0x8000, 0xffff, 0x7fffffff, 0x80000000u,
                                               0xffffffffu, 16, 32, 64, 100, 1000, 4096, 65536};
        switch (below(9)) {
            case 0: if (!d.empty()) d[position(d)] ^= char(1u << below(8)); break;
            case 1: if (!d.empty()) d[position(d)] = char(rng.next()); break;
            case 2: case 3: {  // an interesting value, 1, 2 or 4 bytes, either byte order
                if (d.empty()) break;
                const uint32_t v = interesting[below(sizeof interesting / sizeof interesting[0])];
                const size_t width = size_t(1) << below(3), at = position(d);
                const bool big = rng.next() & 1;
                for (size_t k = 0; k < width && at + k < d.size(); ++k)
                    d[at + k] = char(v >> (8 * (big ? width - 1 - k : k)));
                break;
            }
            case 4: if (!d.empty()) { const size_t at = position(d); d.erase(at, 1 + below(std::min<size_t>(d.size() - at, 64))); } break;
            case 5: { Input r(1 + below(16), '\0'); for (char& c : r) c = char(rng.next()); d.insert(position(d), r); break; }
            case 6: if (!d.empty()) { const size_t at = below(d.size()); d.insert(position(d), d.substr(at, 1 + below(32))); } break;
            case 7: { const Input& o = seeds[below(seeds.size())]; if (!o.empty()) { const size_t at = below(o.size()); d.insert(position(d), o.substr(at, 1 + below(256))); } break; }
            case 8: if (d.size() > 1) d.resize(1 + below(d.size() - 1)); break;
        }
    }

    // Option lines: whole arguments swapped for option names and values that sit on a range's edge.
    void words(Input& d) {
        std::vector<std::string> a;
        std::string w;
        for (char c : d) {
            if (c == '\0') { a.push_back(w); w.clear(); } else w += c;
        }
        if (!w.empty()) a.push_back(w);
        static const char* values[] = {"0", "1", "-1", "2", "1000", "1001", "65", "1e39", "-1e39", "3.4e38", "1e-45", "nan", "inf",
                                       "1e20,0,0", "0,0,0", "1,2", "1,2,3,4,5", "0.001", "1e6", "1e-4", "4294967296", "",
                                       "-0", "0x10", "1,,2", "90", "-91", "out.glb", "dir/", "-o", "--", "in.png"};
        const auto& table = optionTable();
        const size_t at = below(a.size() + 1);
        switch (below(5)) {
            case 0: a.insert(a.begin() + std::ptrdiff_t(at), std::string("--") + table[below(table.size())].name); break;
            case 1: a.insert(a.begin() + std::ptrdiff_t(at), values[below(sizeof values / sizeof values[0])]); break;
            case 2: if (at < a.size()) a[at] = values[below(sizeof values / sizeof values[0])]; break;
            case 3: if (at < a.size()) a.erase(a.begin() + std::ptrdiff_t(at)); break;
            case 4: {
                std::string opt = std::string("--") + table[below(table.size())].name + "=" + values[below(sizeof values / sizeof values[0])];
                a.insert(a.begin() + std::ptrdiff_t(at), opt);
                break;
            }
        }
        d = joined(a);
    }
};

Input inputFor(uint64_t seed, uint64_t k, const std::vector<Input>& seeds, bool options) {
    if (k < seeds.size()) return seeds[k];
    Mutator m{Rng(seed, k, 0x66757a7a), seeds};
    Input d = seeds[m.below(seeds.size())];
    const size_t n = 1 + m.below(6);
    for (size_t i = 0; i < n; ++i) {
        if (options && (m.rng.next() & 7) != 0) m.words(d);  // bytes too, now and then
        else m.bytes(d);
    }
    if (d.size() > (size_t(1) << 20)) d.resize(size_t(1) << 20);
    return d;
}

// What a crash leaves: which run, and how to reproduce it.
// Plain arrays: a sanitizer's death callback can run after static destructors.
char gTarget[16], gWork[4096], gRegressions[4096];
uint64_t gSeed = 1, gRun = 0;

int gStderr = 2;  // a copy of the real stderr: felt may be capturing fd 2 when a run dies

void onDeath() {
    // The run's input depends on the seed inputs, the regression inputs among them: the same --regressions.
    dprintf(gStderr, "felt_fuzz: %s died on run %llu; reproduce: felt_fuzz %s --seed %llu --run %llu%s%s (input kept in %s/current; "
            "keep it as a regression input: base64 %s/current > tests/fuzz/regressions/%s/NAME.b64, a '#' line first saying what broke)\n",
            gTarget, (unsigned long long)gRun, gTarget, (unsigned long long)gSeed, (unsigned long long)gRun,
            gRegressions[0] ? " --regressions " : "", gRegressions, gWork, gWork, gTarget);
}

// A broken property aborts; a crash outside the sanitizers' view is a SIGSEGV or SIGBUS: say which run,
// then die of the signal as before (a test tool, so printing here is acceptable).
extern "C" void onFatalSignal(int sig) {
    onDeath();
    std::signal(sig, SIG_DFL);
    std::raise(sig);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2 || (std::strcmp(argv[1], "image") != 0 && std::strcmp(argv[1], "options") != 0 && std::strcmp(argv[1], "model") != 0)) {
        std::fprintf(stderr, "usage: felt_fuzz image|options|model [--seconds S | --runs N] [--seed N] [--run K] [--work DIR] [--regressions DIR]\n");
        return 2;
    }
    std::snprintf(gTarget, sizeof gTarget, "%s", argv[1]);
    std::string work, regressions;
    double seconds = 30;
    long long only = -1, runs = -1;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--seconds")) seconds = std::atof(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--seed")) gSeed = std::strtoull(argv[i + 1], nullptr, 10);
        else if (!std::strcmp(argv[i], "--run")) only = std::atoll(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--runs")) runs = std::atoll(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--work")) work = argv[i + 1];
        else if (!std::strcmp(argv[i], "--regressions")) regressions = argv[i + 1];
        else { std::fprintf(stderr, "felt_fuzz: unknown option %s\n", argv[i]); return 2; }
    }
    const bool ownWork = work.empty();
    if (ownWork) {
        char tmpl[] = "/tmp/felt-fuzz-XXXXXX";
        if (!mkdtemp(tmpl)) { std::perror("felt_fuzz: mkdtemp"); return 2; }
        work = tmpl;
    }
    std::snprintf(gWork, sizeof gWork, "%s", work.c_str());
    std::snprintf(gRegressions, sizeof gRegressions, "%s", regressions.c_str());
    gStderr = dup(2);
#if defined(__SANITIZE_ADDRESS__)
    // A report must reach the real stderr even while felt captures what libraries print (CaptureStderr).
    __sanitizer_set_report_fd(reinterpret_cast<void*>(intptr_t(gStderr)));
    __sanitizer_set_death_callback(onDeath);
#endif
    for (int sig : {SIGABRT, SIGSEGV, SIGBUS, SIGFPE}) std::signal(sig, onFatalSignal);
    setWarningSink([](const std::string&) {});  // warnings are expected here; only failures are news
    fuzz::setWorkDir(work);
    const bool options = std::strcmp(gTarget, "options") == 0, model = std::strcmp(gTarget, "model") == 0;
    std::vector<Input> seeds = regressionInputs(regressions.empty() ? std::string() : regressions + "/" + gTarget);
    const size_t replayed = seeds.size();
    for (Input& in : options ? optionSeeds() : model ? fuzz::modelSeeds() : imageSeeds(work)) seeds.push_back(std::move(in));
    auto run = [&](uint64_t k) {
        gRun = k;
        const Input in = inputFor(gSeed, k, seeds, options);
        writeFileBytes(work + "/current", in.data(), in.size());
        const auto* data = reinterpret_cast<const uint8_t*>(in.data());
        options ? fuzz::options(data, in.size()) : model ? fuzz::model(data, in.size()) : fuzz::image(data, in.size());
    };
    if (only >= 0) {
        run(uint64_t(only));
        std::printf("felt_fuzz: %s run %lld (seed %llu) passed\n", gTarget, only, (unsigned long long)gSeed);
        return 0;
    }
    const auto t0 = std::chrono::steady_clock::now();
    uint64_t k = 0;
    size_t modelsBefore = 0;  // models read from the regression inputs
    // --runs N: runs 0..N-1 exactly, whatever the machine's speed (the CTest entries: what passes here
    // passes in CI); else as many as fit in --seconds.
    auto more = [&] {
        if (k < seeds.size()) return true;
        if (runs >= 0) return k < uint64_t(runs);
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds;
    };
    for (; more(); ++k) {
        if (k == replayed) modelsBefore = fuzz::reach().models;
        run(k);
        // Every model seed reads as a model: mutations of one that does not start nowhere.
        if (model && k + 1 == seeds.size() && fuzz::reach().models - modelsBefore < seeds.size() - replayed) {
            std::fprintf(stderr, "felt_fuzz: model: only %zu of the %zu seeds read as models\n", fuzz::reach().models - modelsBefore,
                         seeds.size() - replayed);
            return 1;
        }
    }
    const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const fuzz::Reach& r = fuzz::reach();
    std::printf("felt_fuzz: %s: %llu runs in %.1f s (seed %llu, %zu seed inputs, %zu of them regression inputs), no failure; ", gTarget,
                (unsigned long long)k, took, (unsigned long long)gSeed, seeds.size(), replayed);
    if (options) std::printf("%zu parsed, %zu validated, %zu ran whole\n", r.parsed, r.validated, r.ran);
    else if (model) std::printf("%zu read as models, %zu felted\n", r.models, r.felted);
    else std::printf("%zu decoded, %zu grew fibers\n", r.decoded, r.grown);
    if (ownWork) fs::remove_all(work);
    return 0;
}
