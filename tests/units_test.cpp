// A model of any size, in any units (issue 25): the default density is a paper-size image's roots per
// layer over the model's area, and every length follows their spacing, so the same model at 1 cm, 1 m and
// 100 m grows the same felt; a model whose size no float can hold, one with no area and a texture that
// does not read each end in one error line before any work; the memory limit follows the machine.
#include "model_internal.h"
#include "settings.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

constexpr double kPaperStrands = 256.0 * 256.0 * 12.0;  // the paper's 256 x 256 input, 9 + 3 layers

// `felt MODEL` as the CLI runs it (felt's default style), writing only the preview, at a small size so
// that three runs stay quick (the preview's size does not change what grows).
RunReport feltModel(const std::string& path, const std::string& out) {
    Settings s;
    EXPECT_EQ(applyStyle(s, "picture"), "");
    s.input = path;
    s.outDir = out;
    s.quiet = true;
    s.exporter.glb = false;
    s.exporter.vdb = false;
    s.preview.size = {192, 192};
    return runFelt(s);
}

std::vector<double> channel(const Image& im, int c) {
    std::vector<double> v;
    for (const glm::vec4& p : im.pixels) v.push_back(p[c]);
    return v;
}

// A model written by hand as an OBJ: vertices and triangles (1-based in the file).
void writeObj(const std::string& path, const std::vector<glm::dvec3>& v, const std::vector<glm::uvec3>& t,
              const std::string& mtl = "") {
    std::ofstream f(path);
    if (!mtl.empty()) f << "mtllib " << mtl << "\nusemtl wool\n";
    f.precision(17);
    for (const glm::dvec3& p : v) f << "v " << p.x << " " << p.y << " " << p.z << "\n";
    if (!mtl.empty())
        for (size_t k = 0; k < v.size(); ++k) f << "vt " << (k % 2) << " " << (k / 2 % 2) << "\n";
    for (const glm::uvec3& x : t) {
        if (mtl.empty()) f << "f " << x.x + 1 << " " << x.y + 1 << " " << x.z + 1 << "\n";
        else f << "f " << x.x + 1 << "/" << x.x + 1 << " " << x.y + 1 << "/" << x.y + 1 << " " << x.z + 1 << "/" << x.z + 1 << "\n";
    }
}

// Runs felt on path into a fresh folder; expects exit 3 with one `felt: error:` line and no file written.
void expectRefused(const std::string& path, const TempDir& d, const std::string& words) {
    const std::string out = d.file("out");
    std::string err;
    const int code = runTool("'" + path + "' -o '" + out + "' --quiet", &err);
    EXPECT_EQ(code, 3) << err;
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find(words), std::string::npos) << err;
    size_t files = 0;
    std::error_code ec;
    if (fs::exists(out, ec))
        for (const auto& e : fs::recursive_directory_iterator(out)) files += e.is_regular_file();
    EXPECT_EQ(files, 0u) << "a refused run writes nothing";
}

}  // namespace

TEST(ModelUnits, TheSameModelAt1cm1mAnd100mGrowsTheSameFelt) {
    // The torus (felt-sample's, 0.22 m across) at 1 cm, 1 m and 100 m: the default density is 65,536
    // roots per layer whatever the size, so the strand count is the paper's 786,432 (the torus's texture is
    // opaque) at all three; the lengths follow the roots' spacing, so the previews are the same picture up
    // to float rounding (a few roots change triangle where the cumulative area rounds the other way).
    TempDir d;
    const Model base = samples::modelByName("torus", 48);
    std::vector<RunReport> runs;
    std::vector<Image> previews;
    for (float size : {0.01f, 1.0f, 100.0f}) {
        Model m = base;
        detail::finishModel(m, "torus");
        scaleModel(m, size);
        const std::string dir = d.file("s" + std::to_string(int(size * 100)));
        fs::create_directories(dir);
        writeModel(dir + "/torus.glb", m);
        runs.push_back(feltModel(dir + "/torus.glb", dir));
        previews.push_back(readImage(dir + "/torus.png"));
        std::printf("[ %g m ] %zu roots, %zu strands, a root every %.4g m, estimate %.2f GiB\n", double(size), runs.back().roots,
                    runs.back().strands, runs.back().rootPitch, runs.back().memoryEstimate / 1073741824.0);
        EXPECT_NEAR(runs.back().rootPitch / double(size), runs.front().rootPitch / 0.01, 1e-4 * runs.front().rootPitch / 0.01);
        EXPECT_NE(runs.back().density.find("auto: 65536 roots per layer"), std::string::npos) << runs.back().density;
    }
    for (const RunReport& r : runs) {
        EXPECT_GE(double(r.strands), 0.5 * kPaperStrands);
        EXPECT_LE(double(r.strands), 2.0 * kPaperStrands);
        EXPECT_LT(r.memoryEstimate, 2.0 * 1073741824.0) << "under 2 GiB by default";
        EXPECT_NEAR(double(r.strands), double(runs[1].strands), 1e-4 * double(runs[1].strands));
        EXPECT_EQ(r.roots, runs[1].roots);
    }
    for (size_t k : {size_t(0), size_t(2)}) {
        ASSERT_EQ(previews[k].pixels.size(), previews[1].pixels.size());
        double diff = 0.0;
        for (size_t i = 0; i < previews[k].pixels.size(); ++i) diff += glm::length(glm::vec3(previews[k].pixels[i] - previews[1].pixels[i]));
        diff /= double(previews[k].pixels.size());
        for (int c = 0; c < 3; ++c) {
            const double r = correlation(channel(previews[k], c), channel(previews[1], c));
            std::printf("[ %s vs 1 m ] channel %d correlation %.5f, mean |difference| %.5f\n", k ? "100 m" : "1 cm", c, r, diff);
            EXPECT_GT(r, 0.99) << "channel " << c;
        }
        EXPECT_LT(diff, 0.01);
    }
}

TEST(ModelUnits, ACentimetreObjGrowsThePapersWork) {
    // The sphere 20 units across as an OBJ (its .mtl and texture beside it): 20 m read as metres, 2000
    // times the area of the same sphere in metres, which the old density (one root per (0.3 m / 256)^2)
    // would have felted with 3.7e10 strands. Now the paper's count, well under 2 GiB.
    TempDir d;
    Model m = samples::modelByName("sphere", 64);
    detail::finishModel(m, "sphere");
    scaleModel(m, 20.0f);
    samples::writeModelAs(d.file("sphere.obj"), m);
    ASSERT_TRUE(fs::exists(d.file("sphere.mtl")));
    const RunReport r = feltModel(d.file("sphere.obj"), d.file("out"));
    std::printf("[ cm obj ] %zu strands over %.4g units^2, a root every %.4g, estimate %.2f GiB\n", r.strands, r.model.area, r.rootPitch,
                r.memoryEstimate / 1073741824.0);
    EXPECT_GE(double(r.strands), 0.5 * kPaperStrands);
    EXPECT_LE(double(r.strands), 2.0 * kPaperStrands);
    EXPECT_LT(r.memoryEstimate, 2.0 * 1073741824.0);
    EXPECT_GT(r.model.area, 1000.0);
}

TEST(ModelUnits, UVsOutsideTheUnitSquareChangeNothingOfTheDensity) {
    // A 3 x 2 plane whose UVs run from -2 to 5 (a texture tiled seven times across, repeat wrapping): the
    // roots are spread by area, not UV, so the strand count is still the paper's, and the felt takes the
    // texture's colours (its preview is not the bare background).
    TempDir d;
    Model m;
    const int n = 24;
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) {
            m.positions.push_back({3.0f * float(i) / n, 2.0f * float(j) / n, 0.0f});
            m.uvs.push_back({-2.0f + 7.0f * float(i) / n, -2.0f + 7.0f * float(j) / n});
        }
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            const uint32_t a = uint32_t(j * (n + 1) + i), b = a + 1, c = a + uint32_t(n + 1), e = c + 1;
            m.triangles.push_back({a, b, e});
            m.triangles.push_back({a, e, c});
        }
    m.normals.assign(m.positions.size(), glm::vec3(0, 0, 1));
    m.textures.push_back(Texture{samples::checkerboard(64, 64, 8, glm::vec3(0.7f, 0.1f, 0.1f), glm::vec3(0.1f, 0.6f, 0.2f)), "checker", "", "", Texture::Repeat, Texture::Repeat});
    m.materials.push_back(Material{glm::vec4(1.0f), 0, "tiled"});
    detail::finishModel(m, "plane");
    writeModel(d.file("plane.glb"), m);
    const RunReport r = feltModel(d.file("plane.glb"), d.file("out"));
    EXPECT_GE(double(r.strands), 0.5 * kPaperStrands);
    EXPECT_LE(double(r.strands), 2.0 * kPaperStrands);
    const Image pic = readImage(d.file("out/plane.png"));
    double red = 0.0, green = 0.0;
    for (const glm::vec4& p : pic.pixels) red += p.r > 2.0f * p.g ? 1.0 : 0.0, green += p.g > 2.0f * p.r ? 1.0 : 0.0;
    EXPECT_GT(red, 0.02 * double(pic.pixels.size()));
    EXPECT_GT(green, 0.02 * double(pic.pixels.size()));
}

TEST(ModelUnits, LengthsFollowTheModelsSize) {
    // The lengths' unit (Surface::pitch) is the default density's root spacing over --scale: ten times
    // the model, ten times the pitch; --roots changes how many roots grow (their spacing), not the strands'
    // length.
    Model m = samples::modelByName("cube", 8);
    detail::finishModel(m, "cube");
    FiberSettings f;
    f.roots = 4000;
    const MeshSurface a(m, f, 1);
    EXPECT_NEAR(double(a.rootPitch()), std::sqrt(m.area / 4000.0), 1e-4 * double(a.rootPitch()));
    EXPECT_NEAR(double(a.pitch), std::sqrt(m.area / 65536.0) / f.scale, 1e-4 * double(a.pitch));
    f.roots = 1000;
    const MeshSurface b(m, f, 1);
    EXPECT_NEAR(b.rootPitch() / a.rootPitch(), 2.0f, 0.01f);
    EXPECT_EQ(b.pitch, a.pitch);
    scaleModel(m, 10.0f * (m.boundsMax.x - m.boundsMin.x));
    const MeshSurface c(m, f, 1);
    EXPECT_NEAR(c.pitch / b.pitch, 10.0f, 1e-3f);
}

TEST(ModelUnits, AModelWithNoAreaIsRefused) {
    TempDir d;
    // Every triangle has a repeated corner or three corners on a line.
    writeObj(d.file("flat.obj"), {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 0, 3}, {3, 3, 3}});
    expectRefused(d.file("flat.obj"), d, "no triangles to grow felt on");
}

TEST(ModelUnits, UnitsNoFloatCanHoldAreRefused) {
    // Area 1e-30 (a triangle 1.4e-15 across: its cross product's square underflows, so the read finds no
    // area), area 1e-18 (1.4e-9 across), area 1e30 (1.4e15 across), and a box 1e20 across (two small
    // triangles that far apart): the felt's pitch, or its box in pitches, is past what 32-bit floats
    // hold. One line, before any work, that names --size where --size is the way out.
    TempDir d;
    const std::vector<glm::uvec3> one{{0, 1, 2}}, two{{0, 1, 2}, {3, 4, 5}};
    writeObj(d.file("tiny.obj"), {{0, 0, 0}, {1.4e-15, 0, 0}, {0, 1.4e-15, 0}}, one);
    writeObj(d.file("small.obj"), {{0, 0, 0}, {1.4e-9, 0, 0}, {0, 1.4e-9, 0}}, one);
    writeObj(d.file("huge.obj"), {{0, 0, 0}, {1.4e15, 0, 0}, {0, 1.4e15, 0}}, one);
    writeObj(d.file("far.obj"), {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1e20, 0, 0}, {1e20, 1, 0}, {1e20, 0, 1}}, two);
    expectRefused(d.file("tiny.obj"), d, "no triangles to grow felt on");
    for (const char* name : {"small.obj", "huge.obj", "far.obj"}) {
        SCOPED_TRACE(name);
        expectRefused(d.file(name), d, "--size");
    }
    // The way out works: --size gives the small one a size in metres.
    std::string err;
    EXPECT_EQ(runTool("'" + d.file("small.obj") + "' -o '" + d.file("sized") + "' --size 0.2 --roots 2000 --no-glb --no-preview --quiet", &err), 0) << err;
}

TEST(ModelUnits, ATextureThatWillNotReadIsRefused) {
    TempDir d;
    {
        std::ofstream(d.file("wool.mtl")) << "newmtl wool\nKd 1 1 1\nmap_Kd broken.png\n";
        std::ofstream(d.file("broken.png")) << "\x89PNG\r\n\x1a\nthis is not a picture";
    }
    writeObj(d.file("quad.obj"), {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}, {{0, 1, 2}, {1, 3, 2}}, "wool.mtl");
    expectRefused(d.file("quad.obj"), d, "broken.png");
}

TEST(ModelUnits, MaxMemoryStopsAModelRunBeforeAnyWork) {
    // A limit under the estimate refuses the run right after the read, before the surface is built: one
    // line naming --max-memory, nothing written.
    TempDir d;
    writeModel(d.file("sphere.glb"), samples::modelByName("sphere", 64));
    const std::string out = d.file("out");
    std::string err;
    EXPECT_EQ(runTool("'" + d.file("sphere.glb") + "' -o '" + out + "' --max-memory 0.2 --quiet", &err), 3) << err;
    EXPECT_NE(err.find("--max-memory"), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    std::error_code ec;
    EXPECT_FALSE(fs::exists(out + "/sphere.glb", ec) || fs::exists(out + "/sphere.json", ec));
}

TEST(ModelUnits, TheDefaultMemoryLimitIsAShareOfTheMachine) {
    Settings s;
    const double phys = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGESIZE)) / 1073741824.0;
    EXPECT_GT(memoryLimitGiB(s), 0.0);
    EXPECT_LE(memoryLimitGiB(s), kMemoryShare * phys * (1 + 1e-9));
    s.maxMemoryGiB = 3.5;
    EXPECT_EQ(memoryLimitGiB(s), 3.5);
    EXPECT_EQ(validate(s), "");
    s.maxMemoryGiB = -1;
    EXPECT_NE(validate(s), "");
}
