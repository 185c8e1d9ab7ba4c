// The command line: option parsing, validation, help, and whole-tool runs on bad input. Every failure
// must be one line `felt: error: ...` on stderr, a non-zero exit, and no output file left behind.
#include "cli.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <chrono>
#include <cstring>
#include <fstream>
#include <map>
#include <thread>

#include <set>

#include <signal.h>
#include <sys/inotify.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

Settings parse(std::vector<std::string> args) {
    std::vector<char*> argv;
    static std::string prog = "felt";
    argv.push_back(prog.data());
    for (auto& a : args) argv.push_back(a.data());
    bool h, v;
    return parseArgs(int(argv.size()), argv.data(), h, v);
}

size_t filesIn(const std::string& dir) {
    size_t n = 0;
    for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++n;
    return n;
}

std::string lower(std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

// Exactly one line, starting "felt: error: ".
void expectOneErrorLine(const std::string& err) {
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

}  // namespace

TEST(Options, StylePaperIsThePapersConfiguration) {
    Settings s = parse({"in.png", "--style", "paper"});
    EXPECT_EQ(s.fibers.undirectedLayers, 9);
    EXPECT_EQ(s.fibers.directedLayers, 3);
    EXPECT_EQ(s.fibers.segments, 10);
    EXPECT_FLOAT_EQ(s.fibers.sigma, 0.2f);
    EXPECT_FLOAT_EQ(s.fibers.opacity, 0.1f);
    EXPECT_EQ(s.fibers.scale, 4);
    EXPECT_EQ(s.fibers.denseLayers, 0) << "nothing beyond the paper";
    EXPECT_EQ(s.fibers.crimp, 0.0f);
    EXPECT_FALSE(s.fibers.isotropic);
    EXPECT_FALSE(s.fibers.edgeContrast);
    EXPECT_EQ(validate(s), "");
    Settings d;  // the core's defaults are the paper's
    d.input = "in.png";
    EXPECT_EQ(settingsList(s), settingsList(d));
}

TEST(Options, TheDefaultStyleIsPictureAndOptionsChangeItWhereverTheStyleStands) {
    Settings s = parse({"in.png"});
    EXPECT_EQ(s.style, "picture");
    EXPECT_GT(s.fibers.denseLayers, 0);
    EXPECT_GT(s.fibers.crimp, 0.0f);
    EXPECT_TRUE(s.fibers.isotropic);
    EXPECT_EQ(s.fibers.undirectedLayers, 9) << "picture keeps the paper's layers";
    EXPECT_EQ(s.fibers.segments, 10);
    EXPECT_EQ(validate(s), "");
    Settings before = parse({"in.png", "--crimp", "0", "--style", "paper"});
    Settings after = parse({"in.png", "--style", "paper", "--crimp=0"});
    EXPECT_EQ(settingsList(before), settingsList(after));
    EXPECT_EQ(before.style, "paper");
    Settings crimped = parse({"in.png", "--style=paper", "--crimp", "0.2"});
    EXPECT_FLOAT_EQ(crimped.fibers.crimp, 0.2f);
    EXPECT_EQ(crimped.fibers.denseLayers, 0);
}

TEST(Options, AFlatPiecesOpaqueBaseIsAQuadUnlessNoBaseQuad) {
    // planGlb draws the picture style's opaque base into one textured quad by default (docs/glb-size.md);
    // --no-base-quad keeps it strands, wherever the style stands, and the echo reproduces either.
    EXPECT_FALSE(parse({"in.png"}).exporter.strandBase);
    EXPECT_FALSE(parse({"in.png", "--base-quad"}).exporter.strandBase);
    const Settings strands = parse({"in.png", "--no-base-quad", "--style", "hat"});
    EXPECT_TRUE(strands.exporter.strandBase);
    const std::string echo = commandLine(strands);
    EXPECT_NE(echo.find(" --no-base-quad"), std::string::npos) << echo;
    EXPECT_EQ(echo.find(" --base-quad"), std::string::npos) << echo;
    std::vector<std::string> words;
    std::stringstream ss(echo);
    for (std::string w; ss >> w;) words.push_back(w);
    EXPECT_TRUE(parse(std::vector<std::string>(words.begin() + 1, words.end())).exporter.strandBase);
    EXPECT_EQ(commandLine(parse({"in.png"})).find(" --no-base-quad"), std::string::npos);
}

TEST(Options, ParsesEveryKind) {
    Settings s = parse({"in.png", "-o", "out", "--seed", "7", "--sigma=0.5", "--light", "1,2,3", "--no-shadow",
                        "--compress", "meshopt", "--geometry", "ribbons", "--background", "0.1,0.2,0.3,0", "--view", "30,20"});
    EXPECT_EQ(s.input, "in.png");
    EXPECT_EQ(s.outDir, "out");
    EXPECT_EQ(s.seed, 7u);
    EXPECT_FLOAT_EQ(s.fibers.sigma, 0.5f);
    EXPECT_EQ(s.shadow.lightDir, glm::vec3(1, 2, 3));
    EXPECT_FALSE(s.shadow.enabled);
    EXPECT_EQ(s.exporter.compress, Compression::Meshopt);
    EXPECT_EQ(s.exporter.geometry, Geometry::Ribbons);
    EXPECT_EQ(s.preview.background, glm::vec4(0.1f, 0.2f, 0.3f, 0.0f));
    EXPECT_FLOAT_EQ(s.preview.azimuth, 30);
    EXPECT_FLOAT_EQ(s.preview.elevation, 20);
}

TEST(Options, CommandLineEchoReproducesTheSettings) {
    Settings s = parse({"in.png", "-o", "out", "--seed", "9", "--segments", "5", "--no-shadow", "--compress", "none",
                        "--light", "0.25,0.5,1", "--view", "10,-5"});
    std::string echo = commandLine(s);
    std::vector<std::string> words;
    std::stringstream ss(echo);
    for (std::string w; ss >> w;) words.push_back(w);
    ASSERT_EQ(words.front(), "felt");
    Settings back = parse(std::vector<std::string>(words.begin() + 1, words.end()));
    EXPECT_EQ(commandLine(back), echo);
    EXPECT_EQ(back.fibers.segments, 5);
    EXPECT_FALSE(back.shadow.enabled);
    EXPECT_EQ(back.exporter.compress, Compression::None);
}

TEST(Options, AnInputThatLooksLikeAnOptionEchoesWithDashI) {
    // -i -x.png: echoed as a positional '-x.png' it no longer parsed (found by the fuzz).
    Settings s = parse({"-i", "-x.png", "-o", "out"});
    EXPECT_EQ(s.input, "-x.png");
    std::vector<std::string> words;
    std::stringstream ss(commandLine(s));
    for (std::string w; ss >> w;) words.push_back(w);
    const Settings back = parse(std::vector<std::string>(words.begin() + 1, words.end()));
    EXPECT_EQ(back.input, "-x.png");
    EXPECT_EQ(commandLine(back), commandLine(s));
}

TEST(Options, HelpPrintsTheDefaultsOfTheCode) {
    // Every option has a help line, and each that takes a value ends it with the value the CLI's
    // default holds (a default Settings in the picture style), in the form the option takes.
    const std::string h = helpText();
    Settings d;
    ASSERT_EQ(applyStyle(d, "picture"), "");
    size_t checked = 0;
    for (const Option& o : optionTable()) {
        const std::string head = std::string("  --").append(o.name).append(o.metavar[0] ? " " : "");  // append: GCC 12 -Wrestrict
        const size_t at = h.find(head.back() == ' ' ? head : head + " ");
        ASSERT_NE(at, std::string::npos) << o.name;
        if (o.kind == OptionKind::Flag) continue;
        const std::string line = h.substr(at, h.find('\n', at) - at);
        const size_t open = line.rfind('[');
        ASSERT_NE(open, std::string::npos) << line;
        const std::string shown = line.substr(open + 1, line.size() - open - 2);
        const std::string value = optionValue(d, o);
        EXPECT_EQ(shown, value.empty() ? "none" : value) << line;
        ++checked;
    }
    EXPECT_GT(checked, 25u);
    // Two read straight from the struct, not through the table.
    EXPECT_NE(h.find(std::string("[").append(std::to_string(d.fibers.segments)).append("]")), std::string::npos);
    EXPECT_NE(h.find(std::string("draco, meshopt, none [").append(d.exporter.compress == Compression::Draco ? "draco" : "?").append("]")),
              std::string::npos);
}

TEST(Options, InputByPositionOrByOptionAndOutputAsAFolderOrAGlb) {
    EXPECT_EQ(parse({"-i", "in.png"}).input, "in.png");
    EXPECT_EQ(parse({"--input=in.png", "-o", "out"}).input, "in.png");
    EXPECT_THROW(parse({"a.png", "-i", "b.png"}), Error);
    const Settings folder = parse({"in.png", "-o", "some/out"});
    EXPECT_EQ(folder.outDir, "some/out");
    EXPECT_EQ(folder.outStem, "");
    const Settings glb = parse({"in.png", "-o", "some/out/model.glb"});
    EXPECT_EQ(glb.outDir, "some/out");
    EXPECT_EQ(glb.outStem, "model");
    EXPECT_NE(commandLine(glb).find(" -o some/out/model.glb "), std::string::npos) << commandLine(glb);
    EXPECT_EQ(parse({"in.png", "-o", "model.GLB"}).outDir, ".");
    EXPECT_EQ(parse({"in.png", "-o", "model.GLB"}).outStem, "model");
}

TEST(Options, BadValuesNameTheOption) {
    auto err = [](std::vector<std::string> a) {
        try { parse(a); } catch (const Error& e) { EXPECT_EQ(e.phase, Phase::Usage); return std::string(e.what()); }
        return std::string("no error");
    };
    EXPECT_NE(err({"in.png", "--sigma", "abc"}).find("--sigma"), std::string::npos);
    EXPECT_NE(err({"in.png", "--segments", "1.5"}).find("--segments"), std::string::npos);
    EXPECT_NE(err({"in.png", "--light", "1,2"}).find("--light"), std::string::npos);
    EXPECT_NE(err({"in.png", "--compress", "zip"}).find("draco, meshopt, none"), std::string::npos);
    EXPECT_NE(err({"in.png", "--style", "tweed"}).find("unknown style 'tweed' (expected one of picture, paper"), std::string::npos);
    EXPECT_NE(err({"in.png", "--style", "paper", "--style=picture"}).find("--style given more than once"), std::string::npos);
    EXPECT_NE(err({"in.png", "--isotropic", "maybe"}).find("--isotropic"), std::string::npos);
    EXPECT_NE(err({"in.png", "--frobnicate"}).find("unknown option '--frobnicate'"), std::string::npos);
    EXPECT_NE(err({}).find("no input image"), std::string::npos);
    EXPECT_NE(err({"a.png", "b.png"}).find("more than one input"), std::string::npos);
    EXPECT_NE(err({"in.png", "--sigma"}).find("needs a value"), std::string::npos);
}

TEST(Options, ValidateRejectsAbsurdSettings) {
    auto bad = [](auto mutate) {
        Settings s;
        mutate(s);
        return validate(s);
    };
    EXPECT_NE(bad([](Settings& s) { s.fibers.segments = 0; }).find("--segments"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.sigma = -0.1f; }).find("--sigma"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.opacity = 0; }).find("--opacity"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.scale = 0; }).find("--scale"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.crimp = 2; }).find("--crimp"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.crimpPeriod = 1; }).find("--crimp-period"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.denseOpacity = 0; }).find("--dense-opacity"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.denseLayers = -1; }).find("--dense-layers"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.shadow.lightDir = glm::vec3(0); }).find("--light"), std::string::npos);
    EXPECT_NE(bad([](Settings& s) { s.fibers.undirectedLayers = s.fibers.directedLayers = 0; }).find("layer"), std::string::npos);
}

TEST(Options, ValuesPastTheirTypeAreRefusedWithTheReason) {
    auto err = [](std::vector<std::string> a) {
        try { parse(a); } catch (const Error& e) { EXPECT_EQ(e.phase, Phase::Usage); return std::string(e.what()); }
        return std::string("no error");
    };
    // A float option given a value a float cannot hold (it became infinity, accepted or refused for the
    // wrong reason).
    for (const char* opt : {"--ambient", "--background", "--diffuse", "--light"}) {
        const std::string m = err({"in.png", opt, "1e39,0,0"});
        EXPECT_NE(m.find(opt), std::string::npos) << m;
        EXPECT_NE(m.find("32-bit float"), std::string::npos) << m;
    }
    EXPECT_NE(err({"in.png", "--sigma", "1e39"}).find("32-bit float"), std::string::npos);
    EXPECT_NE(err({"in.png", "--view", "1e39,0"}).find("32-bit float"), std::string::npos);
    // Whole numbers say which range they take.
    EXPECT_NE(err({"in.png", "--seed", "1e39"}).find("from 0 to 18446744073709551615"), std::string::npos);
    EXPECT_NE(err({"in.png", "--seed", "18446744073709551616"}).find("from 0 to 18446744073709551615"), std::string::npos);
    EXPECT_NE(err({"in.png", "--segments", "1e39"}).find("from -2147483648 to 2147483647"), std::string::npos);
}

TEST(Options, GeometryThatWouldFailOnlyAtTheEndIsRefusedUpFront) {
    auto bad = [](auto mutate) {
        Settings s;
        mutate(s);
        return validate(s);
    };
    EXPECT_NE(bad([](Settings& s) { s.shadow.lightDir = {1e20f, 0, 0}; }).find("--light"), std::string::npos);
    EXPECT_EQ(bad([](Settings& s) { s.shadow.lightDir = {1e6f, 1, 1}; }), "");
    for (float size : {1e-4f, 1e-7f, 2e6f}) EXPECT_NE(bad([&](Settings& s) { s.fibers.size = size; }).find("--size"), std::string::npos);
    EXPECT_EQ(bad([](Settings& s) { s.fibers.size = 1e-3f; }), "");
    // Cells too small for OpenVDB depend on the input's size too: refused once its header is read.
    Settings s;
    s.fibers.size = 1e-3f;
    EXPECT_NO_THROW(checkGeometry({16, 16, 3, "png"}, s));
    try {
        checkGeometry({256, 256, 3, "png"}, s);
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Usage);
        EXPECT_NE(std::string(e.what()).find("--voxel"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("--no-vdb"), std::string::npos) << e.what();
    }
    s.exporter.vdb = false;
    EXPECT_NO_THROW(checkGeometry({256, 256, 3, "png"}, s));
}

// ---------------------------------------------------------------------------------------------
// Whole-tool runs.

TEST(Tool, HelpAndVersion) {
    std::string out, err;
    EXPECT_EQ(runTool("--help", &err, &out), 0);
    EXPECT_NE(out.find("usage: felt INPUT -o DIR"), std::string::npos);
    EXPECT_EQ(runTool("--version", &err, &out), 0);
    EXPECT_EQ(out, std::string("felt ") + kVersion + "\n");
}

TEST(Tool, WritesTheReportWithCountsAndFileSizes) {
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(20, 16));
    fs::create_directory(d.file("out"));
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " --no-glb --no-vdb --no-preview -q --seed 5", &err), 0) << err;
    std::string json = readFile(d.file("out/in.json"));
    EXPECT_NE(json.find("\"strands\": " + std::to_string(20 * 16 * 12)), std::string::npos) << json;
    EXPECT_NE(json.find("\"vertices\": " + std::to_string(20 * 16 * 12 * 11)), std::string::npos);
    EXPECT_NE(json.find("\"segments\": " + std::to_string(20 * 16 * 12 * 10)), std::string::npos);
    EXPECT_NE(json.find("\"undirected\": 9, \"directed\": 3"), std::string::npos);
    EXPECT_NE(json.find("\"seed\": 5"), std::string::npos);
    EXPECT_NE(json.find("\"total\": "), std::string::npos);
    EXPECT_NE(json.find(std::string("\"version\": \"") + kVersion + "\""), std::string::npos);
    // The report's own listed size is its real size.
    EXPECT_NE(json.find("\"bytes\": " + std::to_string(json.size()) + "}"), std::string::npos) << json;
    EXPECT_EQ(filesIn(d.file("out")), 1u);
}

struct BadInput { const char* name; std::string args; int code; const char* mention; };

TEST(Tool, BadInputEndsWithOneLineNonZeroExitAndNoFiles) {
    TempDir d;
    writePng(d.file("ok.png"), samples::photoLike(8, 8));
    { std::ofstream(d.file("junk.png")) << "this is not an image\n"; }
    { std::ofstream(d.file("empty.png")); }
    fs::create_directory(d.file("out"));
    fs::create_directory(d.file("ro"));
    fs::permissions(d.file("ro"), fs::perms::owner_read | fs::perms::owner_exec);
    const std::string ok = d.file("ok.png"), out = " -o " + d.file("out");
    std::vector<BadInput> cases = {
        {"missing file", d.file("nope.png") + out, 3, "nope.png"},
        {"not an image", d.file("junk.png") + out, 3, "junk.png"},
        {"empty file", d.file("empty.png") + out, 3, "empty.png"},
        {"segments 0", ok + out + " --segments 0", 2, "--segments"},
        {"negative sigma", ok + out + " --sigma -1", 2, "--sigma"},
        {"unknown option", ok + out + " --bogus", 2, "--bogus"},
        {"bad number", ok + out + " --opacity lots", 2, "--opacity"},
        {"output folder under a file", ok + " -o " + d.file("ok.png/sub"), 4, "is not a folder"},
        {"absurd size", ok + out + " --scale 4 --segments 1000 --undirected 1000 --max-memory 0.001", 3, "GiB"},
        // Values that once failed only at the end, in OpenVDB or Draco (exit 4 or 5).
        {"light past float", ok + out + " --light 1e20,0,0", 2, "--light"},
        {"tiny size", ok + out + " --size 1e-4", 2, "--size"},
        {"tinier size", ok + out + " --size 1e-7", 2, "--size"},
        {"vdb cells too small", ok + out + " --size 0.001 --scale 64", 2, "--no-vdb"},
        {"float overflow", ok + out + " --ambient 1e39,0,0", 2, "32-bit float"},
    };
    // Root ignores permission bits, so the read-only folder is a real case only for other users.
    if (geteuid() != 0) cases.push_back({"unwritable output folder", ok + " -o " + d.file("ro"), 4, "ro"});
    for (const BadInput& c : cases) {
        std::string err;
        int code = runTool(c.args, &err);
        EXPECT_EQ(code, c.code) << c.name << ": " << err;
        expectOneErrorLine(err);
        EXPECT_NE(err.find(c.mention), std::string::npos) << c.name << ": " << err;
        EXPECT_EQ(filesIn(d.file("out")), 0u) << c.name << " left a file behind";
    }
    fs::permissions(d.file("ro"), fs::perms::owner_all);
}

TEST(Tool, ZeroSizeAndHugeImagesAreRefusedUpFront) {
    TempDir d;
    fs::create_directory(d.file("out"));
    // A 60000 x 60000 PNG header (a few hundred bytes on disk, 3.6e9 pixels): refused with the memory
    // estimate from the header alone, before any pixel is read.
    writePng(d.file("big.png"), samples::flatImage(2, 2, glm::vec3(0.5f)));
    setPngSize(d.file("big.png"), 60000, 60000);
    std::string err;
    EXPECT_EQ(runTool(d.file("big.png") + " -o " + d.file("out"), &err), 3) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("60000x60000"), std::string::npos) << err;
    EXPECT_NE(err.find("GiB"), std::string::npos) << err;
    EXPECT_EQ(filesIn(d.file("out")), 0u);
}

TEST(Tool, FailedRunLeavesThePreviousOutputsAsTheyWere) {
    // A second run into the folder of a first one fails at the end (the report's name is now a
    // directory): exit 4, one line giving the real cause, and the first run's files byte for byte as
    // they were, with nothing else beside them.
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(8, 8));
    fs::create_directory(d.file("out"));
    std::string err;
    const std::string run = d.file("in.png") + " -o " + d.file("out") + " -q";
    ASSERT_EQ(runTool(run + " --seed 1", &err), 0) << err;
    std::map<std::string, std::string> before;
    for (const char* ext : {".glb", ".vdb", ".png"}) before[ext] = readFile(d.file(std::string("out/in") + ext));
    fs::remove(d.file("out/in.json"));
    fs::create_directory(d.file("out/in.json"));
    EXPECT_EQ(runTool(run + " --seed 2", &err), 4) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("in.json"), std::string::npos) << err;
    EXPECT_NE(lower(err).find("is a directory"), std::string::npos) << err;
    EXPECT_EQ(err.find("Success"), std::string::npos) << err;
    for (auto& [ext, bytes] : before) {
        ASSERT_FALSE(bytes.empty()) << ext;
        EXPECT_TRUE(readFile(d.file("out/in" + ext)) == bytes) << ext << " was lost or changed";
    }
    EXPECT_EQ(filesIn(d.file("out")), 4u) << "a temporary or moved-aside file was left behind";
}

TEST(Tool, AFailedWriteIsAnErrorNotATruncatedFile) {
    // Under a file-size limit (SIGXFSZ ignored, so a write past it fails with EFBIG) every writer reports
    // its failed write: exit 4, one line naming the output and the system's reason, nothing committed.
    // Each case lets the outputs before the one under test fit.
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(32, 32));
    struct Case { const char* flags; int limitKiB; const char* file; };
    for (const Case& c : {Case{"--no-vdb --no-preview", 100, "in.glb"}, Case{"--no-glb", 100, "in.vdb"},
                          Case{"--no-glb --no-vdb", 20, "in.png"}, Case{"--no-glb --no-vdb --preview-format exr", 20, "in.exr"},
                          Case{"--no-glb --no-vdb --no-preview", 1, "in.json"}}) {
        fs::remove_all(d.file("out"));
        fs::create_directory(d.file("out"));
        std::string err;
        const int code = runToolAfter("trap \"\" XFSZ; ulimit -f " + std::to_string(c.limitKiB),
                                      d.file("in.png") + " -o " + d.file("out") + " -q " + c.flags, &err);
        EXPECT_EQ(code, 4) << c.file << ": " << err;
        expectOneErrorLine(err);
        const std::string named = std::string("'").append(d.file("out/")).append(c.file).append("'");  // append: GCC 12 -Wrestrict
        EXPECT_NE(err.find(named), std::string::npos) << err;
        EXPECT_NE(err.find("File too large"), std::string::npos) << err;
        EXPECT_EQ(filesIn(d.file("out")), 0u) << c.file << ": a file was left behind";
    }
}

TEST(Tool, ASignalRemovesTheTemporariesAndExitsWith128PlusIt) {
    // SIGINT, SIGTERM and SIGHUP while outputs are being written (a temporary is already there): exit
    // 128 + the signal, one error line, no file left. SIGXFSZ (a file-size limit, the signal at its
    // default) the same.
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(96, 96));
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
        fs::remove_all(d.file("out"));
        fs::create_directory(d.file("out"));
        // Into a folder felt makes: it goes too.
        const pid_t pid = spawnTool({d.file("in.png"), "-o", d.file("out/made"), "-q"}, d.file("err.txt"));
        ASSERT_GT(pid, 0);
        bool sent = false;
        int status = 0;
        for (int i = 0; i < 20000 && !sent; ++i) {
            std::error_code ec;
            for (auto& e : fs::recursive_directory_iterator(d.file("out"), ec))
                if (e.path().filename().string().find(".tmp-") != std::string::npos) sent = kill(pid, sig) == 0;
            if (!sent) {
                if (waitpid(pid, &status, WNOHANG) == pid) break;  // finished before a temporary was seen
                std::this_thread::sleep_for(std::chrono::microseconds(500));
            }
        }
        ASSERT_TRUE(sent) << "no temporary file appeared while felt ran (signal " << sig << ")";
        ASSERT_EQ(waitpid(pid, &status, 0), pid);
        const std::string err = readFile(d.file("err.txt"));
        ASSERT_TRUE(WIFEXITED(status)) << "signal " << sig << " killed felt: " << err;
        EXPECT_EQ(WEXITSTATUS(status), 128 + sig) << err;
        expectOneErrorLine(err);
        EXPECT_EQ(filesIn(d.file("out")), 0u) << "signal " << sig << " left a file behind";
    }
    fs::remove_all(d.file("out"));
    fs::create_directory(d.file("out"));
    std::string err;
    EXPECT_EQ(runToolAfter("ulimit -f 100", d.file("in.png") + " -o " + d.file("out") + " -q --no-glb", &err), 128 + SIGXFSZ) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("SIGXFSZ"), std::string::npos) << err;
    EXPECT_EQ(filesIn(d.file("out")), 0u) << "SIGXFSZ left a file behind";
}

namespace {

// The names made in (IN_CREATE) or renamed into (IN_MOVED_TO) a folder while it lives (inotify).
class NamesMade {
public:
    explicit NamesMade(const std::string& dir) : fd_(inotify_init1(IN_NONBLOCK | IN_CLOEXEC)) {
        if (fd_ >= 0) inotify_add_watch(fd_, dir.c_str(), IN_CREATE | IN_MOVED_TO);
    }
    ~NamesMade() { if (fd_ >= 0) close(fd_); }
    bool ok() const { return fd_ >= 0; }
    std::vector<std::string> take() {
        std::vector<std::string> names;
        alignas(inotify_event) char buf[65536];
        for (ssize_t n; (n = read(fd_, buf, sizeof buf)) > 0;)
            for (char* p = buf; p < buf + n;) {
                const auto* e = reinterpret_cast<const inotify_event*>(p);
                if (e->len) names.emplace_back(e->name);
                p += sizeof(inotify_event) + e->len;
            }
        return names;
    }
private:
    int fd_;
};

// .in.<tag>-<16 lower-case hex digits><ext>: a temporary's (tmp) or a moved-aside file's (old) name.
bool randomHidden(const std::string& name, const std::string& tag, const std::string& ext) {
    const std::string head = ".in." + tag + "-";
    if (name.size() != head.size() + 16 + ext.size() || name.rfind(head, 0) != 0 ||
        name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
        return false;
    for (size_t i = head.size(); i < head.size() + 16; ++i)
        if (!std::isxdigit(static_cast<unsigned char>(name[i])) || std::isupper(static_cast<unsigned char>(name[i]))) return false;
    return true;
}

// Every name felt up to issue 26 used beside an output of stem "in", for the pids around this process's
// (felt runs a few pids above it, under popen's shell): .in.tmp-<pid><ext>, the glb's
// .in.tmp-<pid>.glb.spool and the moved-aside .in.old-<pid><ext>.
std::vector<std::string> oldPredictableNames() {
    std::vector<std::string> names;
    const long self = long(getpid());
    for (long pid = std::max(1L, self - 64); pid < self + 1536; ++pid)
        for (const char* ext : {".glb", ".vdb", ".png", ".exr", ".json", ".nvdb"}) {
            names.push_back(".in.tmp-" + std::to_string(pid) + ext);
            names.push_back(".in.old-" + std::to_string(pid) + ext);
        }
    for (long pid = std::max(1L, self - 64); pid < self + 1536; ++pid) names.push_back(".in.tmp-" + std::to_string(pid) + ".glb.spool");
    return names;
}

}  // namespace

TEST(Tool, LinksPlantedAtEveryNameFeltCouldUseAreNotFollowed) {
    // Issue 26 item 5: someone who can write in the output folder plants links, before the run, at every
    // name felt's temporaries had (pid-based), each kind of output and the glb's spool, pointing at
    // files outside the folder (existing ones, and ones that do not exist, which a writer following
    // the link would create), and at the outputs' final names. A run with every output (--nanovdb), and
    // one with the EXR preview: no victim changes or appears, every output is a regular file (a link at
    // a final name replaced, not written through), and the temporaries' names are random ones (each
    // run's its own) that no planted link holds.
    TempDir d, elsewhere;
    writePng(d.file("in.png"), samples::photoLike(16, 16));
    const std::string out = d.file("out");
    fs::create_directory(out);
    std::map<std::string, std::string> victims;  // path -> bytes; an empty string: must not exist
    auto victim = [&](const std::string& key, bool exists) {
        const std::string path = elsewhere.file(key);
        if (exists && !victims.count(path)) std::ofstream(path, std::ios::binary) << "victim " << key;
        victims[path] = exists ? "victim " + key : "";
        return path;
    };
    const std::vector<std::string> planted = oldPredictableNames();
    for (const std::string& n : planted) {
        const std::string kind = n.substr(n.find('.', 4));  // the extension(s) after the pid
        const bool exists = (n[n.find('-') + 1] - '0') % 2 == 0;  // by the pid's first digit: both kinds for each name
        fs::create_symlink(victim((n.find(".old-") != std::string::npos ? "old" : "tmp") + kind + (exists ? "" : ".absent"), exists),
                           out + "/" + n);
    }
    for (const char* ext : {".glb", ".vdb", ".png", ".exr", ".json", ".nvdb"})
        fs::create_symlink(victim(std::string("final") + ext, std::string(ext) != ".vdb"), out + "/in" + ext);

    std::set<std::string> earlier;  // the first run's temporaries
    for (const char* flags : {"--nanovdb", "--nanovdb --preview-format exr"}) {
        NamesMade made(out);
        ASSERT_TRUE(made.ok()) << "inotify: " << std::strerror(errno);
        std::string err;
        ASSERT_EQ(runTool(d.file("in.png") + " -o " + out + " -q --seed 3 " + flags, &err), 0) << flags << ": " << err;
        for (const auto& [path, bytes] : victims) {
            if (bytes.empty()) EXPECT_FALSE(fs::exists(fs::symlink_status(path))) << flags << ": " << path << " was made through a link";
            else EXPECT_EQ(readFile(path), bytes) << flags << ": " << path << " was written through a link";
        }
        const std::string preview = std::string(flags).find("exr") != std::string::npos ? ".exr" : ".png";
        for (const std::string ext : {".glb", ".vdb", ".json", ".nvdb", preview.c_str()}) {
            EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(out + "/in" + ext))) << flags << ": in" << ext << " is not a regular file";
            EXPECT_GT(fs::file_size(out + "/in" + ext), 0u) << flags << ": in" << ext;
        }
        size_t temporaries = 0;
        for (const std::string& n : made.take()) {
            if (n.rfind("in.", 0) == 0) continue;  // a final name, renamed into place
            const std::string ext = n.substr(n.rfind('.'));
            const bool temp = randomHidden(n, "tmp", ext), aside = randomHidden(n, "old", ext);
            EXPECT_TRUE(temp || aside) << flags << ": felt made '" << n << "'";
            if (!temp) continue;
            ++temporaries;
            EXPECT_TRUE(earlier.insert(n).second) << "two runs used the temporary name " << n;
        }
        EXPECT_EQ(temporaries, 5u) << flags << ": the glb, vdb, nvdb, preview and report each one temporary (the spool none)";
    }
    // Every planted link is still there, untouched (felt removes only what it made).
    for (const std::string& n : planted) EXPECT_TRUE(fs::is_symlink(fs::symlink_status(out + "/" + n))) << n;
    EXPECT_EQ(filesIn(out), planted.size() + 6) << "a temporary or moved-aside file was left";
}

TEST(Tool, FilesAtTheOldTemporaryNamesAreNotEmptied) {
    // The same names holding regular files (another program's, another run's): none is emptied,
    // rewritten or removed.
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(16, 16));
    const std::string out = d.file("out");
    fs::create_directory(out);
    const std::vector<std::string> planted = oldPredictableNames();
    for (const std::string& n : planted) std::ofstream(out + "/" + n, std::ios::binary) << "kept " << n;
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + out + " -q --nanovdb", &err), 0) << err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + out + " -q --nanovdb --seed 2", &err), 0) << err;  // over the first run's files
    for (const std::string& n : planted) EXPECT_EQ(readFile(out + "/" + n), "kept " + n) << n;
    EXPECT_EQ(filesIn(out), planted.size() + 5);
}

TEST(Tool, AMissingOutputFolderIsMadeAndAFailedRunRemovesItAgain) {
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(32, 32));
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + d.file("new/deeper") + " -q", &err), 0) << err;
    for (const char* ext : {".glb", ".vdb", ".png", ".json"})
        EXPECT_TRUE(fs::is_regular_file(d.file(std::string("new/deeper/in") + ext))) << ext;
    // A run that fails once it writes (the .vdb past a file-size limit) leaves no folder it made.
    EXPECT_EQ(runToolAfter("trap \"\" XFSZ; ulimit -f 100", d.file("in.png") + " -o " + d.file("fresh/a/b") + " -q --no-glb", &err), 4) << err;
    EXPECT_FALSE(fs::exists(d.file("fresh"))) << "a made folder was left behind";
}

TEST(Tool, OutputNamedAsAGlbPutsTheOthersBesideIt) {
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(16, 16));
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + d.file("out/model.glb") + " -q", &err), 0) << err;
    EXPECT_EQ(filesIn(d.file("out")), 4u);
    for (const char* ext : {".glb", ".vdb", ".png", ".json"})
        EXPECT_TRUE(fs::is_regular_file(d.file(std::string("out/model") + ext))) << ext;
    EXPECT_NE(readFile(d.file("out/model.json")).find(d.file("out/model.glb")), std::string::npos);
}

TEST(Tool, ABadInputIsReportedBeforeABadOutputFolder) {
    TempDir d;
    writePng(d.file("file.png"), samples::photoLike(4, 4));
    std::string err;
    EXPECT_EQ(runTool(d.file("missing.png") + " -o " + d.file("file.png/out"), &err), 3) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("missing.png"), std::string::npos) << err;
}

TEST(Tool, WritingIntoTheInputsFolderIsRefusedOnlyForARealClash) {
    // felt in.png -o <its folder>: the PNG preview would be in.png itself; with --no-preview or an EXR
    // preview nothing clashes (both were refused).
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(8, 8));
    const std::string input = readFile(d.file("in.png"));
    std::string err;
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.path + " -q", &err), 4) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("would overwrite"), std::string::npos) << err;
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.path + " -q --no-preview", &err), 0) << err;
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.path + " -q --preview-format exr", &err), 0) << err;
    EXPECT_TRUE(readFile(d.file("in.png")) == input) << "the input was overwritten";
    EXPECT_TRUE(fs::is_regular_file(d.file("in.exr")));
}

TEST(Tool, SameSeedSameBytesAtAnyThreadCount) {
    // Every output file but the report (which records timings and the thread count) is byte-identical
    // for the same seed at --threads 1 and --threads 2; another seed changes them.
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(24, 20));
    for (const char* sub : {"t1", "t2", "s2"}) fs::create_directory(d.file(sub));
    std::string err;
    const std::string common = d.file("in.png") + " -q --compress draco";
    ASSERT_EQ(runTool(common + " --threads 1 --seed 11 -o " + d.file("t1"), &err), 0) << err;
    ASSERT_EQ(runTool(common + " --threads 2 --seed 11 -o " + d.file("t2"), &err), 0) << err;
    ASSERT_EQ(runTool(common + " --threads 2 --seed 12 -o " + d.file("s2"), &err), 0) << err;
    for (const char* ext : {".glb", ".vdb", ".png"}) {
        std::string a = readFile(d.file(std::string("t1/in") + ext)), b = readFile(d.file(std::string("t2/in") + ext)),
                    c = readFile(d.file(std::string("s2/in") + ext));
        ASSERT_FALSE(a.empty()) << ext;
        EXPECT_TRUE(a == b) << ext << " differs between --threads 1 and --threads 2";
        EXPECT_FALSE(a == c) << ext << " does not depend on the seed";
    }
    // The EXR preview too. OpenImageIO stamps an EXR with the time of writing unless told otherwise: the
    // runs are more than a second apart, so a stamp would show.
    for (const char* sub : {"e1", "e2"}) fs::create_directory(d.file(sub));
    const std::string exr = d.file("in.png") + " -q --no-glb --no-vdb --preview-format exr --seed 11";
    ASSERT_EQ(runTool(exr + " --threads 1 -o " + d.file("e1"), &err), 0) << err;
    std::this_thread::sleep_for(std::chrono::milliseconds(1100));
    ASSERT_EQ(runTool(exr + " --threads 2 -o " + d.file("e2"), &err), 0) << err;
    const std::string e1 = readFile(d.file("e1/in.exr")), e2 = readFile(d.file("e2/in.exr"));
    ASSERT_FALSE(e1.empty());
    EXPECT_TRUE(e1 == e2) << ".exr differs between two runs with the same seed";
}
