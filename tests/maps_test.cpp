// Parameter maps (--map) and the upright styles (moss, fur): properties from issue 14. A map is read as
// data and replaces its parameter at each root; the upright strands grow out of the surface.
#include "cli.h"
#include "settings.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

// A map made in code (the data a file would hold), its range given.
ParamMap mapOf(MapName name, const Image& data, float lo, float hi) {
    ParamMap m;
    m.spec.name = name;
    m.spec.file = "(test)";
    m.spec.range = true;
    m.spec.lo = lo;
    m.spec.hi = hi;
    m.data = data;
    return m;
}

FiberSettings paperFibers() { return FiberSettings{}; }

FiberSet growOn(const ImagePlane& plane, const FiberSettings& s, uint64_t seed = 3) {
    return growFibers(plane, planStrands(plane, s, seed), s, seed);
}

float strandLength(const FiberSet& f, size_t i) {
    float len = 0.0f;
    for (uint32_t v = f.fiberStart[i] + 1; v < f.fiberStart[i + 1]; ++v) len += glm::length(f.positions[v] - f.positions[v - 1]);
    return len;
}

size_t filesIn(const std::string& dir) {
    size_t n = 0;
    for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++n;
    return n;
}

}  // namespace

TEST(Maps, SegmentsMapOfFiveAndThirtyGivesStrandsSixTimesLonger) {
    // Left half black (5 segments), right half white (30): the mean strand length is in the ratio of the
    // segment counts, 30 / 5 = 6, within 5% (Eq. 2's noise changes every segment's length alike).
    const int w = 32, h = 16;
    const FiberSettings s = paperFibers();
    ImagePlane plane(samples::photoLike(w, h), {}, s);
    plane.maps.push_back(mapOf(MapName::Segments, samples::halves(w, h), 5.0f, 30.0f));
    const FiberSet f = growOn(plane, s);
    double left = 0, right = 0;
    size_t nl = 0, nr = 0;
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        const int x = plane.pixelOf(f.root[i]).x;
        const size_t segs = f.fiberStart[i + 1] - f.fiberStart[i] - 1;
        if (2 * x < w) { EXPECT_EQ(segs, 5u); left += strandLength(f, i); ++nl; }
        else { EXPECT_EQ(segs, 30u); right += strandLength(f, i); ++nr; }
    }
    ASSERT_GT(nl, 0u);
    ASSERT_GT(nr, 0u);
    const double ratio = (right / double(nr)) / (left / double(nl));
    std::printf("mean strand length, 30 over 5 segments: %.4f (6 within 5%%)\n", ratio);
    EXPECT_NEAR(ratio, 6.0, 0.3);
}

TEST(Maps, DensityMapOfZeroGrowsNothingThere) {
    const int w = 24, h = 12;
    const FiberSettings s = paperFibers();
    ImagePlane plane(samples::photoLike(w, h), {}, s);
    plane.maps.push_back(mapOf(MapName::Density, samples::halves(w, h), 0.0f, 1.0f));
    const FiberSet f = growOn(plane, s);
    size_t right = 0;
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        ASSERT_GE(2 * plane.pixelOf(f.root[i]).x, w) << "a strand grew where the density map is 0";
        ++right;
    }
    // Where it is 1 every strand grows, as on an opaque image.
    EXPECT_EQ(right, size_t(w / 2) * h * size_t(s.undirectedLayers + s.directedLayers));
}

TEST(Maps, DensityMapGrowsItsFractionLikePartialAlpha) {
    const int w = 32, h = 32;
    const FiberSettings s = paperFibers();
    ImagePlane plane(samples::flatImage(w, h, glm::vec3(0.5f)), {}, s);
    plane.maps.push_back(mapOf(MapName::Density, samples::flatImage(w, h, glm::vec3(1.0f)), 0.0f, 0.3f));
    const FiberSet f = growOn(plane, s);
    const double expected = 0.3 * w * h * (s.undirectedLayers + s.directedLayers);
    EXPECT_NEAR(double(f.fiberCount()), expected, 4.0 * std::sqrt(expected * 0.7)) << "binomial, 4 standard deviations";
}

TEST(Maps, LayersMapSetsHowManyLayersGrow) {
    const int w = 16, h = 8;
    const FiberSettings s = paperFibers();
    ImagePlane plane(samples::photoLike(w, h), {}, s);
    plane.maps.push_back(mapOf(MapName::Layers, samples::halves(w, h), 3.0f, 12.0f));
    const FiberSet f = growOn(plane, s);
    std::vector<int> perRoot(size_t(w) * h, 0);
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        ++perRoot[f.root[i]];
        if (2 * plane.pixelOf(f.root[i]).x < w) {
            EXPECT_LT(f.layerOf(i), 3u) << "the bottom 3 layers only";
        }
    }
    for (size_t r = 0; r < perRoot.size(); ++r) EXPECT_EQ(perRoot[r], 2 * plane.pixelOf(r).x < w ? 3 : 12);
}

TEST(Maps, OpacityAndSigmaMapsSetEachStrandsValue) {
    const int w = 16, h = 8;
    Settings st;
    ImagePlane plane(samples::photoLike(w, h), {}, st.fibers);
    plane.maps.push_back(mapOf(MapName::Opacity, samples::halves(w, h), 0.2f, 0.9f));
    plane.maps.push_back(mapOf(MapName::Sigma, samples::halves(w, h), 0.0f, 0.2f));
    const FiberSet f = growOn(plane, st.fibers);
    ASSERT_EQ(f.opacity.size(), f.fiberCount());
    for (size_t i = 0; i < f.fiberCount(); ++i) {
        const bool left = 2 * plane.pixelOf(f.root[i]).x < w;
        EXPECT_FLOAT_EQ(f.opacity[i], left ? 0.2f : 0.9f);
        if (left) {
            // Sigma 0: every segment of a strand has the same direction, so the strand is straight.
            const glm::vec3 a = f.positions[f.fiberStart[i]], b = f.positions[f.fiberStart[i + 1] - 1];
            EXPECT_NEAR(glm::length(b - a), strandLength(f, i), 1e-3f * strandLength(f, i));
        }
    }
    // The lighting carries each strand's alpha to its vertices, which every output draws.
    const ShadowGrid grid = buildShadowGrid(f, st.shadow);
    const LitFibers lit = bakeLighting(f, grid, st.light);
    for (size_t i = 0; i < f.fiberCount(); i += 7)
        EXPECT_EQ(lit.rgba(f, f.fiberStart[i], i, f.layerOf(i)).a, f.opacity[i]);
}

TEST(Maps, DirectionMapReplacesTheEdgeDirection) {
    // A flat picture has no edges: its directed strands go every way. A flow map pointing +X at full
    // weight makes them follow it, as a strong edge would (Eq. 4 with the map's direction).
    const int w = 24, h = 24;
    FiberSettings s = paperFibers();
    s.undirectedLayers = 0;
    s.directedLayers = 3;
    ImagePlane plane(samples::flatImage(w, h, glm::vec3(0.5f)), {}, s);
    auto meanAbsCosX = [&](const FiberSet& f) {
        double sum = 0;
        for (size_t i = 0; i < f.fiberCount(); ++i) {
            const glm::vec3 c = f.positions[f.fiberStart[i + 1] - 1] - f.positions[f.fiberStart[i]];
            sum += std::fabs(c.x) / std::max(1e-9f, glm::length(c));
        }
        return sum / double(f.fiberCount());
    };
    const double free = meanAbsCosX(growOn(plane, s));
    plane.maps.push_back(mapOf(MapName::Direction, samples::flatImage(w, h, glm::vec3(1.0f, 0.5f, 1.0f)), 0.0f, 1.0f));
    const double combed = meanAbsCosX(growOn(plane, s));
    EXPECT_LT(free, 0.75);
    EXPECT_GT(combed, 0.9);
}

TEST(Maps, AMapIsReadAsDataAndResampledBilinearly) {
    TempDir d;
    // 0.5 as stored: sRGB-decoded it would read 0.214.
    writePng(d.file("half.png"), samples::asData(samples::flatImage(4, 4, glm::vec3(0.5f))));
    MapSpec spec;
    spec.name = MapName::Sigma;
    spec.file = d.file("half.png");
    const ParamMap m = readParamMap(resolvedMap(spec, FiberSettings{}));
    EXPECT_NEAR(m.sample({0.5f, 0.5f}).r, 0.5f, 1.0f / 255.0f);
    EXPECT_NEAR(m.value({0.5f, 0.5f}), 0.1f, 0.002f) << "0..1 to the default range 0..--sigma (0.2)";
    // Bilinear across the halves' edge: a 2 x 1 map sampled between its texel centres.
    const ParamMap two = mapOf(MapName::Density, samples::halves(2, 1), 0.0f, 1.0f);
    EXPECT_FLOAT_EQ(two.value({0.5f, 0.5f}), 0.5f);
    EXPECT_FLOAT_EQ(two.value({0.25f, 0.5f}), 0.0f);
    EXPECT_FLOAT_EQ(two.value({0.375f, 0.5f}), 0.25f);
}

TEST(Maps, WithoutMapsTheFibersAreTodays) {
    // A white map with the option's own range changes nothing: the same strands, vertex for vertex.
    const int w = 16, h = 12;
    Settings st;
    applyStyle(st, "picture");
    ImagePlane plain(samples::photoLike(w, h), {}, st.fibers), mapped(samples::photoLike(w, h), {}, st.fibers);
    for (MapName n : {MapName::Segments, MapName::Sigma, MapName::Density}) {
        MapSpec spec;
        spec.name = n;
        ParamMap m = mapOf(n, samples::flatImage(2, 2, glm::vec3(1.0f)), 0, 0);
        m.spec = resolvedMap(spec, st.fibers);
        mapped.maps.push_back(m);
    }
    const FiberSet a = growOn(plain, st.fibers), b = growOn(mapped, st.fibers);
    ASSERT_EQ(a.vertexCount(), b.vertexCount());
    EXPECT_TRUE(std::equal(a.positions.begin(), a.positions.end(), b.positions.begin()));
    EXPECT_TRUE(a.color == b.color);
}

TEST(Styles, MossRisesAtLeastFiveTimesAsFarAlongTheNormalAsPicture) {
    // Mean |rise| of a strand's tip above its start along the surface normal: the picture's strands lie in
    // the plane (Eq. 3's beta term tilts them a little either way), moss grows out of it.
    const Image img = samples::photoLike(24, 24);
    auto meanRise = [&](const char* style, bool uprightOnly) {
        Settings st;
        applyStyle(st, style);
        const FiberSet f = grow(img, st.fibers, 5);
        double sum = 0;
        size_t n = 0;
        for (size_t i = 0; i < f.fiberCount(); ++i) {
            if (uprightOnly && f.layerKind[f.layerOf(i)] != StrandKind::Upright) continue;
            sum += std::fabs(glm::dot(f.positions[f.fiberStart[i + 1] - 1] - f.positions[f.fiberStart[i]], f.normalOf(i)));
            ++n;
        }
        EXPECT_GT(n, 0u) << style;
        return sum / double(std::max<size_t>(n, 1));
    };
    const double picture = meanRise("picture", false), moss = meanRise("moss", true), fur = meanRise("fur", true);
    std::printf("mean |rise| along the normal, mm: picture %.3f, moss %.3f (%.1fx), fur %.3f\n", picture * 1e3, moss * 1e3,
                moss / picture, fur * 1e3);
    EXPECT_GT(picture, 0.0);
    EXPECT_GE(moss, 5.0 * picture) << "moss " << moss << " picture " << picture;
    EXPECT_GT(fur, 2.0 * picture) << "fur rises too, less than moss";
    EXPECT_LT(fur, moss);
}

TEST(Styles, UprightLayersAreTheirOwnKindOnTopAndTheGridCoversThem) {
    Settings st;
    applyStyle(st, "moss");
    const Felt f = feltOf(samples::photoLike(16, 16), st, 2);
    const int flat = st.fibers.undirectedLayers + st.fibers.directedLayers;
    ASSERT_EQ(f.fibers.layerCount(), size_t(flat + st.fibers.uprightLayers));
    for (size_t L = 0; L < f.fibers.layerCount(); ++L)
        EXPECT_EQ(f.fibers.layerKind[L] == StrandKind::Upright, int(L) >= flat) << L;
    EXPECT_STREQ(kindName(StrandKind::Upright), "upright");
    // Every vertex lies inside the shadow grid's windows: its transmittance is looked up, not clamped
    // from outside (a vertex above the lattice would read T = 1).
    const glm::mat4 toIndex = glm::inverse(f.grid.worldFromIndex());
    size_t outside = 0;
    for (size_t v = 0; v < f.fibers.vertexCount(); v += 13) {
        const glm::vec3 q = glm::vec3(toIndex * glm::vec4(f.fibers.positions[v], 1.0f));
        const int i = int(std::floor(q.x)), j = int(std::floor(q.y)), K = int(std::floor(q.z));
        if (i < 0 || j < 0 || i >= f.grid.dims.x || j >= f.grid.dims.y) { ++outside; continue; }
        const ShadowGrid::Column& c = f.grid.columns[f.grid.column(i, j)];
        outside += K < c.lo || K > c.hi;
    }
    EXPECT_EQ(outside, 0u);
}

TEST(Styles, UprightFibersAreTheSameAtAnyThreadCount) {
    Settings st;
    applyStyle(st, "fur");
    const int w = 20, h = 14;
    ImagePlane plane(samples::photoLike(w, h), {}, st.fibers);
    plane.maps.push_back(mapOf(MapName::Direction, samples::swirl(w, h), 0.0f, 1.0f));
    plane.maps.push_back(mapOf(MapName::Segments, samples::halves(w, h), 8.0f, 30.0f));
    setThreadCount(1);
    const FiberSet a = growOn(plane, st.fibers, 9);
    setThreadCount(2);
    const FiberSet b = growOn(plane, st.fibers, 9);
    setThreadCount(0);
    ASSERT_EQ(a.vertexCount(), b.vertexCount());
    EXPECT_TRUE(std::equal(a.positions.begin(), a.positions.end(), b.positions.begin()));
}

TEST(Maps, OptionParsesNamesRangesAndEchoes) {
    Settings s;
    EXPECT_EQ(setOption(s, *std::find_if(optionTable().begin(), optionTable().end(), [](const Option& o) { return std::string(o.name) == "map"; }),
                        "segments=a:b.png:5:30"), "");
    ASSERT_EQ(s.maps.size(), 1u);
    EXPECT_EQ(s.maps[0].file, "a:b.png") << "a ':' in a file name stays in it";
    EXPECT_TRUE(s.maps[0].range);
    EXPECT_EQ(s.maps[0].lo, 5.0f);
    EXPECT_EQ(s.maps[0].hi, 30.0f);
    EXPECT_EQ(mapText(s.maps[0]), "segments=a:b.png:5:30");
}

TEST(Maps, TheVerboseEchoRepeatsEachMap) {
    std::vector<std::string> args = {"felt", "in.png", "--map", "segments=a.png:5:30", "--map=density=b.png", "--map", "segments=c.png"};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    bool help = false, version = false;
    const Settings s = parseArgs(int(argv.size()), argv.data(), help, version);
    ASSERT_EQ(s.maps.size(), 2u) << "a later map of a name replaces the earlier";
    const std::string echo = commandLine(s);
    EXPECT_NE(echo.find(" --map segments=c.png --map density=b.png "), std::string::npos) << echo;
    // The report's settings leave the maps to its own "maps" list.
    for (const auto& kv : settingsList(s)) EXPECT_NE(kv.first, "map");
}

TEST(MapsTool, BadMapsAndStylesEndWithOneErrorLineAndNoFile) {
    TempDir d;
    writePng(d.file("ok.png"), samples::photoLike(12, 12));
    writePng(d.file("grey.png"), samples::asData(samples::halves(8, 8)));
    { std::ofstream(d.file("junk.png")) << "not a png at all"; }
    { std::ofstream(d.file("grey.pgm")) << "P2\n2 2\n255\n0 255\n255 0\n"; }  // one channel
    fs::create_directory(d.file("out"));
    const std::string ok = d.file("ok.png") + " -o " + d.file("out") + " -q";
    struct Case { const char* name; std::string args; int code; std::string mention; };
    const std::vector<Case> cases = {
        {"unknown map name", ok + " --map fuzz=" + d.file("grey.png"), 2, "unknown map 'fuzz'"},
        {"missing map file", ok + " --map segments=" + d.file("nope.png"), 3, "nope.png"},
        {"map not an image", ok + " --map density=" + d.file("junk.png"), 3, "junk.png"},
        {"LO above HI", ok + " --map segments=" + d.file("grey.png") + ":30:5", 2, "LO 30 is above HI 5"},
        {"no file", ok + " --map segments=", 2, "--map segments needs a file name"},
        {"no name", ok + " --map " + d.file("grey.png"), 2, "NAME=FILE"},
        {"grey flow map", ok + " --map direction=" + d.file("grey.pgm"), 3, "flow map needs R, G"},
        {"unknown style", ok + " --style tweed", 2, "unknown style 'tweed'"},
        {"bad rise", ok + " --style moss --rise 2", 2, "--rise"},
    };
    for (const Case& c : cases) {
        std::string err;
        EXPECT_EQ(runTool(c.args, &err), c.code) << c.name << ": " << err;
        EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << c.name << ": " << err;
        EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << c.name << ": " << err;
        EXPECT_NE(err.find(c.mention), std::string::npos) << c.name << ": " << err;
        EXPECT_EQ(filesIn(d.file("out")), 0u) << c.name << " left a file behind";
    }
}

TEST(MapsTool, TheReportListsTheMapsAndMossRunsOnAnImageAndAModel) {
    TempDir d;
    writePng(d.file("in.png"), samples::photoLike(16, 16));
    writePng(d.file("halves.png"), samples::asData(samples::halves(7, 5)));
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " -q --style moss --map segments=" + d.file("halves.png") +
                          ":5:30 --map density=" + d.file("halves.png"), &err), 0) << err;
    const std::string json = readFile(d.file("out/in.json"));
    EXPECT_NE(json.find("\"maps\": [\n    {\"name\": \"segments\", \"file\": \"" + d.file("halves.png") + "\", \"lo\": 5, \"hi\": 30},\n"
                        "    {\"name\": \"density\", \"file\": \"" + d.file("halves.png") + "\", \"lo\": 0, \"hi\": 1}\n  ]"),
              std::string::npos) << json;
    EXPECT_NE(json.find("\"upright\": 4, \"total\": 16"), std::string::npos) << json;
    for (const char* ext : {".glb", ".vdb", ".png"}) EXPECT_TRUE(fs::is_regular_file(d.file(std::string("out/in") + ext))) << ext;
    // A model: its maps in UV space, like its colour texture.
    writeModel(d.file("ball.glb"), samples::sphere(8, 16, 0.05f, samples::stripes(64, 32, 4)));
    ASSERT_EQ(runTool(d.file("ball.glb") + " -o " + d.file("model") + " -q --style fur --roots 2000 --map height=" + d.file("halves.png"), &err), 0) << err;
    const std::string mj = readFile(d.file("model/ball.json"));
    EXPECT_NE(mj.find("\"name\": \"height\""), std::string::npos) << mj;
    EXPECT_NE(mj.find("\"upright\": 4"), std::string::npos) << mj;
}
