// Properties of the surface and the strand plan (src/surface.cpp, planStrands in src/fibers.cpp), and of
// felt on cut-outs: alpha and masks decide where strands grow.
#include "test_util.h"

#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

Image withAlpha(Image img, float a) {
    for (glm::vec4& p : img.pixels) p.a = a;
    return img;
}

// A grey PNG of w x h, 8-bit, one channel, values v(x, y) in [0, 1] stored as they are (no transfer).
template <class F> void writeGreyPng(const std::string& path, int w, int h, F v) {
    std::vector<uint8_t> px(size_t(w) * h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) px[size_t(y) * w + x] = uint8_t(std::lround(std::clamp(v(x, y), 0.0f, 1.0f) * 255.0f));
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(w, h, 1, OIIO::TypeDesc::UINT8);
    ASSERT_TRUE(out->open(path, spec) && out->write_image(OIIO::TypeDesc::UINT8, px.data()) && out->close());
}

size_t filesIn(const std::string& dir) {
    size_t n = 0;
    for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++n;
    return n;
}

}  // namespace

TEST(Surface, ImagePlaneRootsArePixelsWithTheirColourAndAlpha) {
    Image img = photoLike(12, 9);
    img.at(3, 4).a = 0.25f;
    const ImagePlane plane(img, {}, FiberSettings{});
    ASSERT_EQ(plane.rootCount(), 12u * 9u);
    for (size_t r = 0; r < plane.rootCount(); ++r) {
        const glm::ivec2 p = plane.pixelOf(r);
        const Root root = plane.root(r);
        ASSERT_EQ(root.color, glm::vec3(img.at(p.x, p.y)));
        ASSERT_EQ(root.coverage, img.at(p.x, p.y).a);
        ASSERT_EQ(root.N, glm::vec3(0, 0, 1));
        // The start of the footprint's corner is the pixel's top-left corner in the world frame.
        const glm::vec3 c = plane.start(r, {0.0f, 0.0f});
        ASSERT_NEAR(c.x, (p.x - 6.0f) * plane.pitchIn, 1e-7f);
        ASSERT_NEAR(c.y, (4.5f - p.y) * plane.pitchIn, 1e-7f);
    }
    EXPECT_TRUE(plane.flat());
}

TEST(Surface, HalfTransparentImageGrowsHalfTheStrands) {
    // Alpha 0.5 everywhere: each strand grows with probability 1/2. 64 x 64 x 12 = 49152 candidates:
    // the binomial's standard deviation is 0.23% of the mean, so 1% is a 4-sigma bound.
    const FiberSettings s;
    const Image img = withAlpha(photoLike(64, 64), 0.5f);
    const ImagePlane plane(img, {}, s);
    const StrandPlan plan = planStrands(plane, s, 5);
    ASSERT_EQ(plan.candidates, 64u * 64u * 12u);
    EXPECT_NEAR(double(plan.strands.size()) / double(plan.candidates), 0.5, 0.01);
    // Each layer too, and the plan is in (layer, root) order.
    for (size_t L = 0; L + 1 < plan.layerStart.size(); ++L) {
        const double n = plan.layerStart[L + 1] - plan.layerStart[L];
        EXPECT_NEAR(n / 4096.0, 0.5, 0.04) << "layer " << L;
        for (uint32_t i = plan.layerStart[L]; i < plan.layerStart[L + 1]; ++i) {
            ASSERT_EQ(plan.strands[i].layer, L);
            if (i > plan.layerStart[L]) {
                ASSERT_LT(plan.strands[i - 1].root, plan.strands[i].root);
            }
        }
    }
    // Partial alpha fades: a ramp 0..1 across the image grows, column by column, what its alpha says.
    Image ramp = photoLike(64, 64);
    for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 64; ++x) ramp.at(x, y).a = (x + 0.5f) / 64.0f;
    const ImagePlane rp(ramp, {}, s);
    const StrandPlan rplan = planStrands(rp, s, 5);
    std::vector<double> perColumn(64, 0.0);
    for (const PlannedStrand& ps : rplan.strands) perColumn[rp.pixelOf(ps.root).x] += 1.0;
    for (int x = 0; x < 64; x += 8) {
        const double want = (x + 0.5) / 64.0 * 64 * 12;  // alpha x (64 rows x 12 layers)
        EXPECT_NEAR(perColumn[x], want, 4.0 * std::sqrt(want) + 1) << "column " << x;
    }
}

TEST(Surface, TransparentPixelsGrowNothingAndAlphaOneGrowsEverything) {
    const FiberSettings s;
    Image img = samples::cutout(48, 40);
    const ImagePlane plane(img, {}, s);
    const StrandPlan plan = planStrands(plane, s, 2);
    size_t opaqueRoots = 0;
    std::vector<int> grown(img.pixels.size(), 0);
    for (const PlannedStrand& ps : plan.strands) {
        const glm::ivec2 p = plane.pixelOf(ps.root);
        ASSERT_GT(img.at(p.x, p.y).a, 0.0f) << "a strand grew on a transparent pixel";
        ++grown[ps.root];
    }
    for (size_t r = 0; r < img.pixels.size(); ++r)
        if (img.pixels[r].a >= 1.0f) {
            ++opaqueRoots;
            ASSERT_EQ(grown[r], 12) << "an opaque pixel lost a strand";
        }
    EXPECT_GT(opaqueRoots, 100u);
}

TEST(Surface, StrandsAreTheSameWhateverElseGrows) {
    // The random stream of a strand is keyed by (seed, layer, root): thinning the image with alpha leaves
    // every strand that still grows exactly as it was. (Undirected layers: a directed strand follows the
    // edges of the picture as composited, luminance times coverage, which alpha changes.)
    FiberSettings s;
    s.undirectedLayers = 6;
    s.directedLayers = 0;
    const Image opaque = photoLike(32, 24);
    const Image half = withAlpha(opaque, 0.5f);
    const FiberSet a = grow(opaque, s, 9), b = grow(half, s, 9);
    ASSERT_LT(b.fiberCount(), a.fiberCount());
    size_t L = 0;
    for (size_t i = 0; i < b.fiberCount(); ++i) {
        while (i >= b.layerStart[L + 1]) ++L;
        const size_t j = a.layerStart[L] + b.root[i];  // the opaque felt has every root in every layer
        ASSERT_EQ(a.root[j], b.root[i]);
        ASSERT_EQ(a.fiberStart[j + 1] - a.fiberStart[j], b.fiberStart[i + 1] - b.fiberStart[i]);
        for (uint32_t k = 0; k < b.fiberStart[i + 1] - b.fiberStart[i]; ++k)
            ASSERT_EQ(a.positions[a.fiberStart[j] + k], b.positions[b.fiberStart[i] + k]);
    }
}

TEST(Surface, MaskIsReadAsDataResampledAndMultipliesAlpha) {
    TempDir d;
    // A 10 x 6 mask, left half 0, right half 128/255 (about 0.5 as data; as sRGB it would be 0.22).
    writeGreyPng(d.file("mask.png"), 10, 6, [](int x, int) { return x < 5 ? 0.0f : 128.0f / 255.0f; });
    const std::vector<float> m = readMask(d.file("mask.png"), 40, 24);
    ASSERT_EQ(m.size(), 40u * 24u);
    for (int y = 0; y < 24; ++y) {
        EXPECT_EQ(m[size_t(y) * 40 + 0], 0.0f);
        EXPECT_EQ(m[size_t(y) * 40 + 17], 0.0f);                   // left of the mask's edge
        EXPECT_NEAR(m[size_t(y) * 40 + 39], 128.0f / 255.0f, 1e-6f);
        EXPECT_GT(m[size_t(y) * 40 + 20], 0.0f);                   // the edge, bilinear
        EXPECT_LT(m[size_t(y) * 40 + 20], 128.0f / 255.0f);
    }
    const FiberSettings s;
    Image img = photoLike(40, 24);
    img.at(38, 3).a = 0.0f;  // alpha still counts where the mask is on
    const ImagePlane plane(img, m, s);
    const StrandPlan plan = planStrands(plane, s, 4);
    size_t right = 0;
    for (const PlannedStrand& ps : plan.strands) {
        const glm::ivec2 p = plane.pixelOf(ps.root);
        ASSERT_GT(m[ps.root], 0.0f) << "a root outside the mask grew, at " << p.x << "," << p.y;
        ASSERT_FALSE(p.x == 38 && p.y == 3) << "a transparent pixel grew";
        right += p.x >= 22;
    }
    // Where the mask is 0.502 half the strands grow (18 x 24 - 1 pixels x 12 layers).
    EXPECT_NEAR(double(right) / ((18 * 24 - 1) * 12), 128.0 / 255.0, 0.03);
}

TEST(Surface, PremultipliedFilesGiveTheWoolsOwnColour) {
    // An EXR holds premultiplied linear colour: (0.25, 0.1, 0.05) at alpha 0.5 is wool of colour
    // (0.5, 0.2, 0.1). A PNG holds straight sRGB: its colour is decoded as it is, not darkened by alpha.
    TempDir d;
    {
        auto out = OIIO::ImageOutput::create(d.file("a.exr"));
        OIIO::ImageSpec spec(2, 1, 4, OIIO::TypeDesc::FLOAT);
        spec.alpha_channel = 3;
        const float px[8] = {0.25f, 0.1f, 0.05f, 0.5f, 0.6f, 0.3f, 0.2f, 1.0f};
        ASSERT_TRUE(out->open(d.file("a.exr"), spec) && out->write_image(OIIO::TypeDesc::FLOAT, px) && out->close());
    }
    const Image e = readImage(d.file("a.exr"));
    EXPECT_NEAR(e.pixels[0].r, 0.5f, 1e-6f);
    EXPECT_NEAR(e.pixels[0].g, 0.2f, 1e-6f);
    EXPECT_NEAR(e.pixels[0].b, 0.1f, 1e-6f);
    EXPECT_EQ(e.pixels[0].a, 0.5f);
    EXPECT_NEAR(e.pixels[1].r, 0.6f, 1e-6f);
    Image cut = samples::cutout(16, 16);
    writePng(d.file("c.png"), cut);
    const Image c = readImage(d.file("c.png"));
    for (size_t p = 0; p < c.pixels.size(); ++p) {
        if (cut.pixels[p].a < 0.1f) continue;
        ASSERT_NEAR(c.pixels[p].a, cut.pixels[p].a, 1.0f / 255.0f);
        for (int k = 0; k < 3; ++k) ASSERT_NEAR(linearToSrgb(c.pixels[p][k]), linearToSrgb(cut.pixels[p][k]), 0.6f / 255.0f);
    }
}

TEST(Surface, GifAlphaIsItsFourthChannel) {
    // OpenImageIO's GIF reader names channel 4 of 4 as alpha; felt reads the fourth. A flat opaque GIF
    // grows every strand in the GIF's colour (reading past the pixel gave the next pixel's red as alpha).
    TempDir d;
    writePng(d.file("flat.png"), flatImage(8, 8, glm::vec3(0.2f, 0.5f, 0.8f)));
    {
        auto in = OIIO::ImageInput::open(d.file("flat.png"));
        ASSERT_TRUE(in);
        std::vector<uint8_t> px(8 * 8 * 4);
        ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data()));
        auto out = OIIO::ImageOutput::create(d.file("flat.gif"));
        ASSERT_TRUE(out);
        OIIO::ImageSpec spec(8, 8, 4, OIIO::TypeDesc::UINT8);
        ASSERT_TRUE(out->open(d.file("flat.gif"), spec) && out->write_image(OIIO::TypeDesc::UINT8, px.data()) && out->close());
    }
    const Image g = readImage(d.file("flat.gif"));
    ASSERT_EQ(g.width, 8);
    for (const glm::vec4& p : g.pixels) {
        ASSERT_EQ(p.a, 1.0f);
        ASSERT_NEAR(linearToSrgb(p.b), linearToSrgb(0.8f), 1.0f / 255.0f);
    }
}

// --- whole tool ---------------------------------------------------------------------------------

TEST(Cutout, AlphaOneEverywhereGivesTodaysBytes) {
    // An RGBA file whose alpha is 1 everywhere grows exactly what the RGB file grows: every output but
    // the report (which names the input) is byte-identical.
    TempDir d;
    writePng(d.file("rgb.png"), photoLike(20, 16));
    {
        auto in = OIIO::ImageInput::open(d.file("rgb.png"));
        std::vector<uint8_t> px(20 * 16 * 4);
        ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data()));
        std::vector<uint8_t> rgb(20 * 16 * 3);
        for (size_t i = 0; i < 20 * 16; ++i)
            for (int k = 0; k < 3; ++k) rgb[i * 3 + k] = px[i * 4 + k];
        auto out = OIIO::ImageOutput::create(d.file("rgb3.png"));
        OIIO::ImageSpec spec(20, 16, 3, OIIO::TypeDesc::UINT8);
        ASSERT_TRUE(out->open(d.file("rgb3.png"), spec) && out->write_image(OIIO::TypeDesc::UINT8, rgb.data()) && out->close());
    }
    fs::create_directory(d.file("a"));
    fs::create_directory(d.file("b"));
    fs::copy_file(d.file("rgb3.png"), d.file("a/in.png"));
    fs::copy_file(d.file("rgb.png"), d.file("b/in.png"));  // RGBA, alpha 255
    std::string err;
    fs::create_directory(d.file("a/out"));
    fs::create_directory(d.file("b/out"));
    ASSERT_EQ(runTool(d.file("a/in.png") + " -o " + d.file("a/out") + " -q", &err), 0) << err;
    ASSERT_EQ(runTool(d.file("b/in.png") + " -o " + d.file("b/out") + " -q", &err), 0) << err;
    for (const char* f : {"in.glb", "in.vdb", "in.png"}) {
        const std::string a = readFile(d.file(std::string("a/out/") + f)), b = readFile(d.file(std::string("b/out/") + f));
        ASSERT_FALSE(a.empty()) << f;
        EXPECT_TRUE(a == b) << f << " differs between the RGB and the alpha-1 RGBA input";
    }
    EXPECT_NE(readFile(d.file("b/out/in.json")).find("\"fraction\": 1.000000"), std::string::npos);
}

TEST(Cutout, PreviewIsTransparentOutsideTheShapeAndCoversOnlyWhatGrew) {
    TempDir d;
    // The flower on a 64 x 48 canvas with a wide transparent margin on the left.
    Image canvas = flatImage(64, 48, glm::vec3(1.0f));
    for (glm::vec4& p : canvas.pixels) p.a = 0.0f;
    const Image flower = samples::cutout(40, 40);
    for (int y = 0; y < 40; ++y)
        for (int x = 0; x < 40; ++x) canvas.at(x + 22, y + 4) = flower.at(x, y);
    int x0 = 64, x1 = -1, y0 = 48, y1 = -1;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x)
            if (canvas.at(x, y).a > 0.0f) { x0 = std::min(x0, x); x1 = std::max(x1, x); y0 = std::min(y0, y); y1 = std::max(y1, y); }
    writePng(d.file("logo.png"), canvas);
    fs::create_directory(d.file("out"));
    std::string err;
    ASSERT_EQ(runTool(d.file("logo.png") + " -o " + d.file("out") + " -q --background 0,0,0,0", &err), 0) << err;
    const std::string json = readFile(d.file("out/logo.json"));
    // The preview frames the pixels that grew: the shape's bounding box at the output scale.
    const int W = (x1 - x0 + 1) * 4, H = (y1 - y0 + 1) * 4;
    EXPECT_NE(json.find("\"output_size\": [" + std::to_string(W) + ", " + std::to_string(H) + "]"), std::string::npos) << json;
    EXPECT_NE(json.find("\"output_origin\": [" + std::to_string(x0 * 4) + ", " + std::to_string(y0 * 4) + "]"), std::string::npos) << json;
    const Image p = readImage(d.file("out/logo.png"));
    ASSERT_EQ(p.width, W);
    ASSERT_EQ(p.height, H);
    // Far from the shape (more than a strand's reach, ~3 input pixels) the preview is transparent; well
    // inside it, covered.
    size_t outside = 0, clear = 0, inside = 0, covered = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const int ix = x0 + x / 4, iy = y0 + y / 4;
            float nearest = 1e9f;  // distance in input pixels to the nearest pixel that grew
            bool core = true;
            for (int yy = std::max(0, iy - 6); yy <= std::min(47, iy + 6); ++yy)
                for (int xx = std::max(0, ix - 6); xx <= std::min(63, ix + 6); ++xx) {
                    const float dist = std::hypot(float(xx - ix), float(yy - iy));
                    if (canvas.at(xx, yy).a > 0.0f) nearest = std::min(nearest, dist);
                    else if (dist <= 3.0f) core = false;
                }
            if (nearest > 4.0f) { ++outside; clear += p.at(x, y).a == 0.0f; }
            if (core && canvas.at(ix, iy).a >= 1.0f) { ++inside; covered += p.at(x, y).a > 0.2f; }
        }
    ASSERT_GT(outside, 500u);
    ASSERT_GT(inside, 500u);
    EXPECT_EQ(clear, outside) << "strands drawn far outside the shape";
    EXPECT_GT(double(covered) / inside, 0.98);
    const size_t at = json.find("\"fraction\": ");
    ASSERT_NE(at, std::string::npos);
    EXPECT_LT(std::stod(json.substr(at + 12)), 0.75) << "the transparent margin grew strands";
}

TEST(Cutout, NothingToGrowIsOneErrorLineAndNoFile) {
    TempDir d;
    writePng(d.file("clear.png"), withAlpha(photoLike(16, 16), 0.0f));
    writePng(d.file("ok.png"), photoLike(16, 16));
    writeGreyPng(d.file("black.png"), 8, 8, [](int, int) { return 0.0f; });
    fs::create_directory(d.file("out"));
    struct Case { std::string args, mention; };
    for (const Case& c : {Case{d.file("clear.png"), "transparent"}, Case{d.file("ok.png") + " --mask " + d.file("black.png"), "black.png"},
                          Case{d.file("ok.png") + " --mask " + d.file("nope.png"), "nope.png"}}) {
        std::string err;
        EXPECT_EQ(runTool(c.args + " -o " + d.file("out"), &err), 3) << err;
        EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
        EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
        EXPECT_NE(err.find(c.mention), std::string::npos) << err;
        EXPECT_EQ(filesIn(d.file("out")), 0u);
    }
}

TEST(Cutout, MaskedRunReportsItsMaskAndGrownFraction) {
    TempDir d;
    writePng(d.file("in.png"), photoLike(32, 32));
    writeGreyPng(d.file("m.png"), 16, 16, [](int x, int) { return x < 8 ? 1.0f : 0.0f; });
    fs::create_directory(d.file("out"));
    std::string err;
    ASSERT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " -q --no-glb --no-vdb --mask " + d.file("m.png"), &err), 0) << err;
    const std::string json = readFile(d.file("out/in.json"));
    EXPECT_NE(json.find("\"mask\": \"" + d.file("m.png") + "\""), std::string::npos) << json;
    // Mask columns 0..7 of 16 cover input columns 0..15 fully and column 16 at the bilinear edge.
    const size_t at = json.find("\"fraction\": ");
    ASSERT_NE(at, std::string::npos);
    const double frac = std::stod(json.substr(at + 12));
    EXPECT_GT(frac, 0.5);
    EXPECT_LT(frac, 0.5 + 1.5 / 32);
}
