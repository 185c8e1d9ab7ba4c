// USD export (exporters/usd.cpp): the .usda parsed back here, without any USD library, so its counts are
// checked where TinyUSDZ (tests/js/usd_check.mjs) is not installed; and the CLI's errors for --usd.
#include "test_util.h"

#include <gtest/gtest.h>

#include <charconv>
#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

// One BasisCurves prim as the file has it: its arrays' values (a tuple's components flattened).
struct Curves {
    std::string name;
    std::vector<double> counts, points, widths, colors, opacity;
    std::string widthsInterpolation, colorInterpolation, opacityInterpolation;
};

std::vector<double> numbers(const std::string& t) {
    std::vector<double> out;
    for (size_t i = 0; i < t.size();) {
        const char c = t[i];
        if (c == '-' || c == '+' || c == '.' || (c >= '0' && c <= '9')) {
            double v = 0;
            const auto r = std::from_chars(t.data() + i, t.data() + t.size(), v);
            if (r.ec != std::errc()) { ++i; continue; }
            out.push_back(v);
            i = size_t(r.ptr - t.data());
        } else {
            ++i;
        }
    }
    return out;
}

// The values of `decl = [...]` in body, and the interpolation written after it ("" if none).
std::vector<double> arrayOf(const std::string& body, const std::string& decl, std::string* interpolation = nullptr) {
    const size_t i = body.find(decl + " = [");
    if (i == std::string::npos) return {};
    const size_t at = i + decl.size() + 4, j = body.find(']', at);
    if (interpolation) {
        const std::string after = body.substr(j + 1, 80), key = "interpolation = \"";
        const size_t k = after.find(key);
        *interpolation = after.rfind(" (", 0) == 0 && k != std::string::npos ? after.substr(k + key.size(), after.find('"', k + key.size()) - k - key.size()) : "";
    }
    return numbers(body.substr(at, j - at));
}

std::vector<Curves> parseCurves(const std::string& text) {
    std::vector<Curves> out;
    const std::string head = "def BasisCurves \"";
    for (size_t i = text.find(head); i != std::string::npos;) {
        const size_t next = text.find(head, i + 1);
        const size_t end = text.find("\n        }\n", i);  // the prim's closing brace, at its indent
        const std::string body = text.substr(i, std::min(next, end) - i);
        Curves c;
        c.name = body.substr(head.size(), body.find('"', head.size()) - head.size());
        c.counts = arrayOf(body, "int[] curveVertexCounts");
        c.points = arrayOf(body, "point3f[] points");
        c.widths = arrayOf(body, "float[] widths", &c.widthsInterpolation);
        c.colors = arrayOf(body, "color3f[] primvars:displayColor", &c.colorInterpolation);
        c.opacity = arrayOf(body, "float[] primvars:displayOpacity", &c.opacityInterpolation);
        out.push_back(std::move(c));
        i = next;
    }
    return out;
}

double sum(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s;
}

Felt smallFelt(int size = 12) {
    Settings s = smallSettings();
    return feltOf(photoLike(size, size), s, 3);
}

size_t filesIn(const std::string& dir) {
    size_t n = 0;
    for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++n;
    return n;
}

void expectOneErrorLine(const std::string& err) {
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

}  // namespace

TEST(Usd, EveryStrandIsACurveWhoseCountsSumToItsPoints) {
    // Without a selection every fiber is one curve of all its vertices: per layer, the counts sum to the
    // points, and every vertex has its colour and opacity; over the layers, the fibers' own counts.
    const Felt f = smallFelt();
    TempDir d;
    ExportSettings e;
    const UsdStats st = writeUsd(d.file("a.usda"), f.fibers, f.lit, e, "in.png", nullptr, nullptr, {}, "");
    const std::string text = readFile(d.file("a.usda"));
    EXPECT_EQ(st.bytes, text.size());
    EXPECT_EQ(text.rfind("#usda 1.0\n", 0), 0u);
    EXPECT_NE(text.find("metersPerUnit = 1\n"), std::string::npos);
    EXPECT_NE(text.find("upAxis = \"Y\"\n"), std::string::npos);
    EXPECT_NE(text.find("prepend apiSchemas = [\"GroomAPI\"]"), std::string::npos);
    EXPECT_EQ(text.find("def Volume"), std::string::npos) << "no .vdb named: no Volume";
    const std::vector<Curves> layers = parseCurves(text);
    size_t layersGrown = 0;
    for (size_t L = 0; L < f.fibers.layerCount(); ++L) layersGrown += f.fibers.layerStart[L + 1] > f.fibers.layerStart[L];
    ASSERT_EQ(layers.size(), layersGrown);
    double curves = 0, points = 0;
    for (const Curves& c : layers) {
        SCOPED_TRACE(c.name);
        ASSERT_EQ(c.points.size() % 3, 0u);
        const double n = double(c.points.size() / 3);
        EXPECT_EQ(sum(c.counts), n);
        for (double k : c.counts) EXPECT_GE(k, 2.0) << "a linear curve needs two points";
        EXPECT_EQ(double(c.colors.size()), 3 * n);
        EXPECT_EQ(double(c.opacity.size()), n);
        EXPECT_EQ(c.colorInterpolation, "vertex");
        EXPECT_EQ(c.opacityInterpolation, "vertex");
        ASSERT_EQ(c.widths.size(), 1u);
        EXPECT_EQ(c.widthsInterpolation, "constant");
        EXPECT_EQ(float(c.widths[0]), e.ribbonWidth * f.fibers.pitch) << "the .glb ribbons' width";
        curves += double(c.counts.size());
        points += n;
    }
    EXPECT_EQ(curves, double(f.fibers.fiberCount()));
    EXPECT_EQ(points, double(f.fibers.vertexCount()));
    EXPECT_EQ(st.curves, f.fibers.fiberCount());
    EXPECT_EQ(st.points, f.fibers.vertexCount());
    EXPECT_EQ(st.segments, f.fibers.segmentCount());
}

TEST(Usd, PointsAndColoursReadBackAsTheSameFloats) {
    // Shortest round-trip decimals: every point and colour parses back to the float written, in the
    // FiberSet's order (the first layer's first fiber first).
    const Felt f = smallFelt();
    TempDir d;
    writeUsd(d.file("a.usda"), f.fibers, f.lit, ExportSettings{}, "in.png", nullptr, nullptr, {}, "");
    const std::vector<Curves> layers = parseCurves(readFile(d.file("a.usda")));
    std::vector<double> P, C;
    for (const Curves& c : layers) {
        P.insert(P.end(), c.points.begin(), c.points.end());
        C.insert(C.end(), c.colors.begin(), c.colors.end());
    }
    ASSERT_EQ(P.size(), 3 * f.fibers.vertexCount());
    for (size_t fi = 0; fi < f.fibers.fiberCount(); ++fi)
        for (uint32_t v = f.fibers.fiberStart[fi]; v < f.fibers.fiberStart[fi + 1]; ++v) {
            const glm::vec3 c = glm::clamp(f.lit.colorOf(f.fibers, v, fi), 0.0f, 1.0f);
            for (int k = 0; k < 3; ++k) {
                ASSERT_EQ(float(P[3 * v + k]), f.fibers.positions[v][k]) << "vertex " << v;
                ASSERT_EQ(float(C[3 * v + k]), c[k]) << "vertex " << v;
            }
        }
}

TEST(Usd, WoolColoursAreTheStrandsOwnUnlit) {
    // --usd-color wool: each vertex takes its strand's colour, not Eq. 5's light (which the baked file's
    // shadowed vertices show darker).
    const Felt f = smallFelt();
    TempDir d;
    ExportSettings e;
    e.usdColor = UsdColor::Wool;
    writeUsd(d.file("w.usda"), f.fibers, f.lit, e, "in.png", nullptr, nullptr, {}, "");
    writeUsd(d.file("b.usda"), f.fibers, f.lit, ExportSettings{}, "in.png", nullptr, nullptr, {}, "");
    std::vector<double> W, B;
    for (const Curves& c : parseCurves(readFile(d.file("w.usda")))) W.insert(W.end(), c.colors.begin(), c.colors.end());
    for (const Curves& c : parseCurves(readFile(d.file("b.usda")))) B.insert(B.end(), c.colors.begin(), c.colors.end());
    ASSERT_EQ(W.size(), 3 * f.fibers.vertexCount());
    ASSERT_EQ(B.size(), W.size());
    size_t darker = 0;
    for (size_t fi = 0; fi < f.fibers.fiberCount(); ++fi)
        for (uint32_t v = f.fibers.fiberStart[fi]; v < f.fibers.fiberStart[fi + 1]; ++v) {
            for (int k = 0; k < 3; ++k) ASSERT_EQ(float(W[3 * v + k]), std::clamp(f.fibers.color[fi][k], 0.0f, 1.0f));
            darker += B[3 * v] + B[3 * v + 1] + B[3 * v + 2] < W[3 * v] + W[3 * v + 1] + W[3 * v + 2];
        }
    EXPECT_GT(darker, f.fibers.vertexCount() / 2) << "the baked light (ambient 0.3 + T x 0.7) darkens most vertices";
}

TEST(Usd, ASelectionsRunsAreItsCurves) {
    // With the .glb's selection (planGlb), a curve is a run of joined written vertices: the curves'
    // segments are the selection's joined vertices, their points its written ones.
    Settings s = smallSettings();
    s.exporter.simplify = 0.25f;
    const Felt f = feltOf(photoLike(16, 16), s, 5);
    const GlbPlan plan = planGlb(f.fibers, f.lit, f.frame(), s.exporter);
    ASSERT_FALSE(plan.sel.all());
    size_t written = 0, joined = 0;
    for (uint8_t fl : plan.sel.flags) {
        written += (fl & GlbSelection::kWritten) != 0;
        joined += (fl & GlbSelection::kJoined) != 0;
    }
    ASSERT_LT(written, f.fibers.vertexCount()) << "the selection leaves vertices out";
    TempDir d;
    const UsdStats st = writeUsd(d.file("s.usda"), f.fibers, f.lit, s.exporter, "in.png", nullptr, &plan.sel, {}, "");
    double points = 0, segments = 0;
    for (const Curves& c : parseCurves(readFile(d.file("s.usda")))) {
        points += double(c.points.size() / 3);
        segments += sum(c.counts) - double(c.counts.size());
        EXPECT_EQ(sum(c.counts), double(c.points.size() / 3)) << c.name;
    }
    EXPECT_EQ(segments, double(joined));
    EXPECT_EQ(points, double(written)) << "every written vertex is in a segment";
    EXPECT_EQ(st.segments, joined);
}

TEST(Usd, SameBytesAtAnyThreadCount) {
    const Felt f = smallFelt(24);
    TempDir d;
    setThreadCount(1);
    writeUsd(d.file("t1.usda"), f.fibers, f.lit, ExportSettings{}, "in.png", nullptr, nullptr, {}, "in.vdb");
    setThreadCount(2);
    writeUsd(d.file("t2.usda"), f.fibers, f.lit, ExportSettings{}, "in.png", nullptr, nullptr, {}, "in.vdb");
    setThreadCount(0);
    const std::string a = readFile(d.file("t1.usda"));
    EXPECT_GT(a.size(), 65536u * 8) << "more than one chunk of points";
    EXPECT_TRUE(a == readFile(d.file("t2.usda")));
    EXPECT_NE(a.find("asset filePath = @./in.vdb@"), std::string::npos);
}

TEST(Usd, ToolWritesTheUsdaBesideTheOthers) {
    TempDir d;
    writePng(d.file("in.png"), photoLike(8, 8));
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " -q --usd", &err), 0) << err;
    const std::string text = readFile(d.file("out/in.usda"));
    EXPECT_NE(text.find("asset filePath = @./in.vdb@"), std::string::npos);
    const std::string report = readFile(d.file("out/in.json"));
    EXPECT_NE(report.find("\"kind\": \"usd\""), std::string::npos) << report;
    // The picture style's opaque base is the .glb's textured quad and the .usda's core Mesh, its texture
    // a file beside it.
    EXPECT_NE(text.find("def Mesh"), std::string::npos);
    EXPECT_TRUE(fs::exists(d.file("out/in.usd0.png")));
    EXPECT_NE(report.find("\"kind\": \"usd-texture\""), std::string::npos) << report;
    EXPECT_EQ(filesIn(d.file("out")), 6u) << "glb, vdb, png, json, usda, usd0.png";
}

TEST(Usd, ColorWithoutUsdIsAUsageError) {
    TempDir d;
    writePng(d.file("in.png"), photoLike(8, 8));
    std::string err;
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " -q --usd-color wool", &err), 2) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("--usd-color"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(d.file("out"))) << "nothing written";
}

TEST(Usd, AUsdaPathThatIsADirectoryWritesNothing) {
    TempDir d;
    writePng(d.file("in.png"), photoLike(8, 8));
    fs::create_directories(d.file("out/in.usda"));
    std::string err;
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " -q --usd", &err), 4) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("in.usda"), std::string::npos) << err;
    EXPECT_NE(err.find("is a directory"), std::string::npos) << err;
    EXPECT_EQ(filesIn(d.file("out")), 1u) << "only the directory that was there";
}

TEST(Usd, ATexturePathThatIsADirectoryWritesNothing) {
    // A sculpture's core texture goes beside the .usda as <stem>.usd0.png: a directory there fails the
    // run before anything is renamed into place.
    TempDir d;
    const Model m = samples::modelByName("torus", 16);
    writeModel(d.file("t.glb"), m);
    fs::create_directories(d.file("out/t.usd0.png"));
    std::string err;
    EXPECT_EQ(runTool(d.file("t.glb") + " -o " + d.file("out") + " -q --usd --roots 500 --no-vdb --preview-size 64", &err), 4) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("t.usd0.png"), std::string::npos) << err;
    EXPECT_EQ(filesIn(d.file("out")), 1u) << "only the directory that was there";
}
