// Properties of --geometry shells (renderShells, src/preview.cpp; writeShellsGlb, exporters/shells.cpp):
// the shells composited bottom to top over their base are felt's own preview; their textures keep the
// strands' coverage at any size; the .glb holds what a client needs to draw them in order.
#include "settings.h"
#include "test_util.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

using namespace felt;
using namespace felt::test;

namespace {

Settings shellSettings() {
    Settings s;
    s.shadow.enabled = true;
    return s;
}

// "over", straight alpha in and out.
glm::vec4 over(glm::vec4 top, glm::vec4 under) {
    const float a = top.a + under.a * (1.0f - top.a);
    if (!(a > 0.0f)) return glm::vec4(0.0f);
    const glm::vec3 c = (glm::vec3(top) * top.a + glm::vec3(under) * under.a * (1.0f - top.a)) / a;
    return glm::vec4(c, a);
}

}  // namespace

TEST(Shells, CompositedBottomToTopOverTheBaseTheyAreThePreview) {
    const Image img = photoLike(20, 16);
    const Settings s = shellSettings();
    const Felt f = feltOf(img, s, 7);
    const Framing frame = f.frame();
    PreviewSettings ps;
    ps.background = {0.1f, 0.2f, 0.05f, 1.0f};
    const Picture preview = renderPreview(f.fibers, f.lit, frame, ps);
    for (int groups : {0, 1, 4, 5}) {
        ExportSettings e;
        e.shells = groups;
        e.shellSize = 0;  // the raster itself: the composite must be the preview up to float rounding
        const ShellSet set = renderShells(f.fibers, f.lit, frame, e, ps.background);
        const size_t want = groups == 0 ? f.fibers.layerCount() : size_t(groups);
        ASSERT_EQ(set.shells.size(), want);
        // The groups cover every layer once, in order, bottom to top, and rise.
        EXPECT_EQ(set.shells.front().firstLayer, 0u);
        EXPECT_EQ(set.shells.back().endLayer, f.fibers.layerCount());
        for (size_t i = 1; i < set.shells.size(); ++i) {
            EXPECT_EQ(set.shells[i].firstLayer, set.shells[i - 1].endLayer);
            EXPECT_GT(set.shells[i].height, set.shells[i - 1].height);
        }
        EXPECT_LT(set.baseHeight, set.shells.front().height);
        double worst = 0.0;
        for (int y = 0; y < preview.height; ++y)
            for (int x = 0; x < preview.width; ++x) {
                glm::vec4 c = set.base;
                for (const Shell& sh : set.shells) {
                    ASSERT_EQ(sh.image.width, preview.width);
                    c = over(sh.image.at(x, y), c);
                }
                for (int k = 0; k < 4; ++k) worst = std::max(worst, double(std::fabs(c[k] - preview.at(x, y)[k])));
            }
        EXPECT_LT(worst, 1e-4) << groups << " groups";
    }
}

TEST(Shells, ASmallerTextureKeepsTheStrandsCoverageAndCoversTheSameRectangle) {
    const Image img = photoLike(32, 32);
    const Felt f = feltOf(img, shellSettings(), 3);
    const Framing frame = f.frame();
    ExportSettings full, half;
    full.shellSize = 0;
    half.shellSize = frame.width / 2 + 3;  // not a whole ratio: area weights
    const ShellSet a = renderShells(f.fibers, f.lit, frame, full, glm::vec4(0, 0, 0, 1));
    const ShellSet b = renderShells(f.fibers, f.lit, frame, half, glm::vec4(0, 0, 0, 1));
    ASSERT_EQ(a.shells.size(), b.shells.size());
    EXPECT_EQ(b.shells[0].image.width, half.shellSize);
    EXPECT_EQ(a.lo, b.lo);
    EXPECT_EQ(a.hi, b.hi);
    // The quads span the raster: its width in pixels times the pitch.
    EXPECT_NEAR(a.hi.x - a.lo.x, frame.width * f.fibers.pitch, 1e-3 * f.fibers.pitch * frame.width);
    for (size_t i = 0; i < a.shells.size(); ++i) {
        // The mean premultiplied colour and alpha (what the felt looks like from afar) are the same at both sizes.
        auto mean = [](const Picture& p) {
            glm::dvec4 m(0.0);
            for (const glm::vec4& c : p.pixels) m += glm::dvec4(glm::dvec3(glm::vec3(c) * c.a), c.a);
            return m / double(p.pixels.size());
        };
        const glm::dvec4 ma = mean(a.shells[i].image), mb = mean(b.shells[i].image);
        EXPECT_GT(ma.a, 0.01);
        for (int k = 0; k < 4; ++k) EXPECT_NEAR(mb[k], ma[k], 1e-3 + 1e-3 * ma[k]) << "shell " << i << " channel " << k;
    }
}

TEST(Shells, TheGlbDrawsTexturedBlendedDoubleSidedUnlitQuadsBottomToTop) {
    const Image img = photoLike(24, 20);
    const Felt f = feltOf(img, shellSettings(), 1);
    ExportSettings e;
    e.shells = 3;
    e.shellSize = 40;
    const ShellSet set = renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1));
    TempDir dir;
    const std::string path = dir.file("s.glb");
    const GlbStats st = writeShellsGlb(path, set, "in.png");
    EXPECT_EQ(st.shells.textures, 3u);
    EXPECT_EQ(st.shells.width, 40u);
    EXPECT_EQ(st.shells.height, 33u);  // 96 x 80 raster: 40 x 33.3
    EXPECT_NEAR(st.shells.gpuBytes, 3 * 40 * 33 * 4 * 4.0 / 3.0, 1.0);

    tinygltf::Model m;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
    EXPECT_EQ(size_t(st.bytes), readFile(path).size());
    ASSERT_EQ(m.images.size(), 3u);
    ASSERT_EQ(m.materials.size(), 4u);  // the base, then one per shell
    ASSERT_EQ(m.nodes.size(), 5u);      // base, 3 shells, the root
    const tinygltf::Node& root = m.nodes[4];
    ASSERT_EQ(root.children, (std::vector<int>{0, 1, 2, 3}));
    double lastZ = -1e9;
    for (int n = 0; n < 4; ++n) {
        const tinygltf::Node& node = m.nodes[size_t(n)];
        ASSERT_EQ(node.translation.size(), 3u);
        EXPECT_GT(node.translation[2], lastZ) << "node " << n << " is not above the one before it";
        lastZ = node.translation[2];
        const tinygltf::Material& mat = m.materials[size_t(m.meshes[size_t(node.mesh)].primitives[0].material)];
        EXPECT_TRUE(mat.doubleSided);
        EXPECT_TRUE(mat.extensions.count("KHR_materials_unlit"));
        if (n == 0) {
            EXPECT_EQ(mat.alphaMode, "OPAQUE");
            continue;
        }
        EXPECT_NEAR(node.translation[2], set.shells[size_t(n - 1)].height, 1e-7);
        EXPECT_EQ(mat.alphaMode, "BLEND");
        const int tex = mat.pbrMetallicRoughness.baseColorTexture.index;
        ASSERT_GE(tex, 0);
        // The image decodes to the shell's picture: 8-bit sRGB, straight alpha.
        const tinygltf::Image& im = m.images[size_t(m.textures[size_t(tex)].source)];
        const Picture& want = set.shells[size_t(n - 1)].image;
        ASSERT_EQ(im.width, want.width);
        ASSERT_EQ(im.height, want.height);
        ASSERT_EQ(im.component, 4);
        double worstAlpha = 0.0, worstColour = 0.0;
        for (int y = 0; y < im.height; ++y)
            for (int x = 0; x < im.width; ++x) {
                const unsigned char* p = &im.image[(size_t(y) * im.width + x) * 4];
                const glm::vec4 c = want.at(x, y);
                worstAlpha = std::max(worstAlpha, std::fabs(p[3] / 255.0 - c.a));
                if (c.a > 0.02f)
                    for (int k = 0; k < 3; ++k)
                        worstColour = std::max(worstColour, std::fabs(p[k] / 255.0 - linearToSrgb(std::min(c[k], 1.0f))));
            }
        EXPECT_LE(worstAlpha, 0.5 / 255 + 1e-6);
        EXPECT_LE(worstColour, 0.5 / 255 + 1e-5);
    }
    // One shared quad: its UVs put the image's top row (v = 0) at the top (+Y).
    const tinygltf::Accessor& uvAcc = m.accessors[size_t(m.meshes[1].primitives[0].attributes.at("TEXCOORD_0"))];
    const tinygltf::Accessor& posAcc = m.accessors[size_t(m.meshes[1].primitives[0].attributes.at("POSITION"))];
    const auto& buf = m.buffers[0].data;
    const float* uv = reinterpret_cast<const float*>(&buf[m.bufferViews[size_t(uvAcc.bufferView)].byteOffset]);
    const float* pos = reinterpret_cast<const float*>(&buf[m.bufferViews[size_t(posAcc.bufferView)].byteOffset]);
    for (int v = 0; v < 4; ++v) {
        EXPECT_EQ(uv[2 * v + 1] == 0.0f, pos[3 * v + 1] == set.hi.y) << "vertex " << v;
        EXPECT_EQ(uv[2 * v] == 0.0f, pos[3 * v] == set.lo.x) << "vertex " << v;
    }
}

TEST(Shells, TheToolWritesThemAndReportsTheTextures) {
    TempDir dir;
    writePng(dir.file("in.png"), photoLike(16, 16));
    std::string err;
    ASSERT_EQ(runTool("'" + dir.file("in.png") + "' -o '" + dir.file("out") + "' --geometry shells --shells 3 --shell-size 32 --no-vdb --quiet", &err), 0) << err;
    const std::string report = readFile(dir.file("out/in.json"));
    EXPECT_NE(report.find("\"shells\": {\"textures\": 3, \"width\": 32, \"height\": 32, \"format\": \"image/png\""), std::string::npos) << report;
    EXPECT_NE(report.find("\"layers\": [[0, 4], [4, 8], [8, 12]]"), std::string::npos) << report;
    EXPECT_NE(report.find("\"geometry\": \"shells\""), std::string::npos);

    ASSERT_EQ(runTool("'" + dir.file("in.png") + "' -o '" + dir.file("bad") + "' --geometry shells --shell-size 8", &err), 2);
    EXPECT_NE(err.find("--shell-size"), std::string::npos) << err;
    // A model's shells (and its refusal without UVs): SculptureShells, sculpture_test.cpp.
}

TEST(Targets, EachPresetChoosesWhatItsClientDrawsAndLaterOptionsWin) {
    const Option* target = nullptr;
    const Option* compress = nullptr;
    for (const Option& o : optionTable()) {
        if (std::string(o.name) == "target") target = &o;
        if (std::string(o.name) == "compress") compress = &o;
    }
    ASSERT_TRUE(target && compress);
    struct Want { const char* name; Geometry g; Compression c; ColorFormat colors = ColorFormat::Auto; };
    // The family names (issue 12) are aliases: web = three, engine = shells, archive = plain lines, float colours.
    for (Want w : {Want{"three", Geometry::Lines, Compression::Draco}, Want{"babylon", Geometry::Shells, Compression::None},
                   Want{"godot", Geometry::Shells, Compression::None}, Want{"blender", Geometry::Ribbons, Compression::None},
                   Want{"web", Geometry::Lines, Compression::Draco}, Want{"engine", Geometry::Shells, Compression::None},
                   Want{"archive", Geometry::Lines, Compression::None, ColorFormat::Float}}) {
        Settings s;
        ASSERT_EQ(setOption(s, *target, w.name), "");
        EXPECT_EQ(s.exporter.geometry, w.g) << w.name;
        EXPECT_EQ(s.exporter.compress, w.c) << w.name;
        EXPECT_EQ(s.exporter.colors, w.colors) << w.name;
        EXPECT_EQ(optionValue(s, *target), w.name);
        EXPECT_EQ(validate(s), "");
    }
    Settings s;
    ASSERT_EQ(setOption(s, *target, "blender"), "");
    ASSERT_EQ(setOption(s, *compress, "meshopt"), "");
    EXPECT_EQ(s.exporter.compress, Compression::Meshopt);
    EXPECT_EQ(s.exporter.geometry, Geometry::Ribbons);
    EXPECT_NE(setOption(s, *target, "unigine"), "");  // no such target (unreal is one since issue 30)
}

// --shell-alpha hashed (issue 30): every texel kept whole or dropped, a texel kept with the probability its
// blended alpha is (so the texture's mean alpha is the blended one's, to a few standard errors), the kept
// texels' colours the blended ones', and the thresholds of two shells independent.
TEST(ShellsHashed, EveryTexelIsWholeOrEmptyAndTheCoverageHoldsInTheMean) {
    const Image img = photoLike(32, 32);
    const Felt f = feltOf(img, shellSettings(), 3);
    ExportSettings e;
    e.shells = 4;
    e.shellSize = 0;
    const ShellSet blend = renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1));
    e.shellAlpha = ShellAlpha::Hashed;
    const ShellSet hashed = renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1));
    EXPECT_EQ(blend.alpha, ShellAlpha::Blend);
    EXPECT_EQ(hashed.alpha, ShellAlpha::Hashed);
    ASSERT_EQ(hashed.shells.size(), blend.shells.size());
    for (size_t i = 0; i < hashed.shells.size(); ++i) {
        const Picture &h = hashed.shells[i].image, &b = blend.shells[i].image;
        ASSERT_EQ(h.pixels.size(), b.pixels.size());
        double sumH = 0.0, sumB = 0.0, var = 0.0;
        for (size_t p = 0; p < h.pixels.size(); ++p) {
            const float a = h.pixels[p].a;
            ASSERT_TRUE(a == 0.0f || a == 1.0f) << "shell " << i << " texel " << p << " alpha " << a;
            if (b.pixels[p].a == 0.0f) {
                EXPECT_EQ(a, 0.0f);
            }
            if (a == 1.0f) {
                for (int k = 0; k < 3; ++k) EXPECT_EQ(h.pixels[p][k], b.pixels[p][k]);
            }
            sumH += a;
            sumB += b.pixels[p].a;
            var += b.pixels[p].a * (1.0 - b.pixels[p].a);
        }
        // The sum of independent Bernoulli(alpha) texels: its mean the blended sum, its variance sum a(1 - a).
        EXPECT_LE(std::fabs(sumH - sumB), 4.0 * std::sqrt(var) + 1.0) << "shell " << i << ": " << sumH << " kept, blended alpha sums to " << sumB;
    }
    // The thresholds: uniform in (0, 1), and two shells' uncorrelated over the texels.
    std::vector<double> t0, t1;
    double mean = 0.0;
    for (uint32_t y = 0; y < 64; ++y)
        for (uint32_t x = 0; x < 64; ++x) {
            t0.push_back(shellThreshold(x, y, 0));
            t1.push_back(shellThreshold(x, y, 1));
            ASSERT_GT(t0.back(), 0.0);
            ASSERT_LT(t0.back(), 1.0);
            mean += t0.back();
        }
    EXPECT_NEAR(mean / double(t0.size()), 0.5, 4.0 * std::sqrt(1.0 / 12.0 / double(t0.size())));
    EXPECT_LT(std::fabs(correlation(t0, t1)), 4.0 / std::sqrt(double(t0.size())));
}

namespace {

// The .glb of these shells, read back with tinygltf.
tinygltf::Model writtenShells(const ShellSet& set, TempDir& dir) {
    const std::string path = dir.file("s.glb");
    writeShellsGlb(path, set, "in.png");
    tinygltf::Model m;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    EXPECT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
    return m;
}

bool uses(const tinygltf::Model& m, const std::string& ext) {
    return std::find(m.extensionsUsed.begin(), m.extensionsUsed.end(), ext) != m.extensionsUsed.end();
}

}  // namespace

TEST(ShellsHashed, TheGlbMasksEachShellAtHalfWithoutMipmaps) {
    const Felt f = feltOf(photoLike(24, 20), shellSettings(), 1);
    ExportSettings e;
    e.shells = 3;
    e.shellAlpha = ShellAlpha::Hashed;
    TempDir dir;
    const tinygltf::Model m = writtenShells(renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1)), dir);
    ASSERT_EQ(m.materials.size(), 4u);  // the base, then one per shell
    EXPECT_EQ(m.materials[0].alphaMode, "OPAQUE");
    for (size_t i = 1; i < 4; ++i) {
        EXPECT_EQ(m.materials[i].alphaMode, "MASK") << i;
        EXPECT_EQ(m.materials[i].alphaCutoff, 0.5) << i;
        EXPECT_TRUE(m.materials[i].extensions.count("KHR_materials_unlit")) << i;
        // Its texture: every alpha 0 or 255 in the PNG too.
        const tinygltf::Image& im = m.images[size_t(m.textures[size_t(m.materials[i].pbrMetallicRoughness.baseColorTexture.index)].source)];
        for (size_t p = 3; p < im.image.size(); p += 4) ASSERT_TRUE(im.image[p] == 0 || im.image[p] == 255) << "material " << i;
    }
    EXPECT_EQ(m.extensionsUsed, std::vector<std::string>{"KHR_materials_unlit"});
    ASSERT_GE(m.samplers.size(), 1u);
    EXPECT_EQ(m.samplers[0].minFilter, 9729);  // LINEAR: a mip level's mean of 0s and 1s would be cut by majority
}

// --material lit: the shells hold the wool's own colour (a uniform picture's colour, no shadow or light in
// it), their materials are lit with KHR_materials_sheen of the style's factors, silk and mohair shinier than
// wool; the baked shells of the same felt are darker (self-shadowed) and unlit.
TEST(ShellsLit, TheTexturesHoldTheWoolsColourAndTheMaterialsTheStylesSheen) {
    const glm::vec3 wool(0.45f, 0.3f, 0.15f);
    Image img;
    img.width = img.height = 16;
    img.pixels.assign(256, glm::vec4(wool, 1.0f));
    const Felt f = feltOf(img, shellSettings(), 2);
    ExportSettings e;
    e.shells = 2;
    e.shellSize = 0;
    const ShellSet baked = renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1));
    e.material = MaterialKind::Lit;
    const ShellSet lit = renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1));
    EXPECT_EQ(lit.material, MaterialKind::Lit);
    double worst = 0.0, bakedMean = 0.0;
    size_t n = 0;
    for (size_t i = 0; i < lit.shells.size(); ++i)
        for (size_t p = 0; p < lit.shells[i].image.pixels.size(); ++p) {
            const glm::vec4 c = lit.shells[i].image.pixels[p], b = baked.shells[i].image.pixels[p];
            if (c.a < 0.05f) continue;
            for (int k = 0; k < 3; ++k) worst = std::max(worst, double(std::fabs(c[k] - wool[k])));
            bakedMean += b.r / wool.r;
            ++n;
        }
    ASSERT_GT(n, 100u);
    EXPECT_LT(worst, 1e-4);               // the wool's colour, up to the rasteriser's blending of equal colours
    EXPECT_LT(bakedMean / double(n), 0.95);  // the baked ones hold Eq. 5's light: the felt's self-shadow

    TempDir dir;
    const tinygltf::Model m = writtenShells(lit, dir);
    EXPECT_TRUE(uses(m, "KHR_materials_sheen"));
    EXPECT_TRUE(uses(m, "KHR_materials_unlit"));  // the image's base quad: the background, not felt
    ASSERT_EQ(m.materials.size(), 3u);
    EXPECT_TRUE(m.materials[0].extensions.count("KHR_materials_unlit"));
    const SheenFactors want = sheenOf(f.lit.settings);
    for (size_t i = 1; i < 3; ++i) {
        const tinygltf::Material& mat = m.materials[i];
        EXPECT_FALSE(mat.extensions.count("KHR_materials_unlit")) << i;
        EXPECT_EQ(mat.alphaMode, "BLEND");
        ASSERT_TRUE(mat.extensions.count("KHR_materials_sheen")) << i;
        const tinygltf::Value& sh = mat.extensions.at("KHR_materials_sheen");
        ASSERT_TRUE(sh.Has("sheenColorFactor") && sh.Has("sheenRoughnessFactor"));
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(sh.Get("sheenColorFactor").Get(k).GetNumberAsDouble(), want.color[k], 1e-6);
        EXPECT_NEAR(sh.Get("sheenRoughnessFactor").GetNumberAsDouble(), want.roughness, 1e-6);
    }
    // The styles' sheen: silk and mohair shinier (a brighter sheen colour) than wool, silk the narrowest.
    auto styleSheen = [](const char* style) {
        Settings s;
        EXPECT_EQ(applyStyle(s, style), "");
        return sheenOf(s.light);
    };
    const SheenFactors picture = styleSheen("picture"), silk = styleSheen("silk"), mohair = styleSheen("mohair");
    EXPECT_GT(silk.color.r, mohair.color.r);
    EXPECT_GT(mohair.color.r, picture.color.r);
    EXPECT_LT(silk.roughness, mohair.roughness);
    EXPECT_LT(mohair.roughness, picture.roughness);
    EXPECT_NEAR(silk.roughness, std::sqrt(2.0f / 152.0f), 1e-6);  // Walter et al.'s match of the exponent 150
}

// The relief of lit shells (reliefNormals): a height ramp's normal is its slope's, in glTF's tangent
// space (+X along the columns, +Y up the rows, which run down the image), one-sided beside bare texels
// and flat on them.
TEST(ShellsLit, ReliefNormalsOfARampAreItsSlope) {
    const int W = 12, H = 8;
    const float m = 2e-4f, hScale = 0.01f, s = 0.3f;  // metres per texel, the heights' range, the slope
    auto ramp = [&](bool alongRows) {
        Picture hs;
        hs.width = W;
        hs.height = H;
        hs.pixels.resize(size_t(W) * H);
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) hs.at(x, y) = glm::vec4(s * float(alongRows ? y : x) * m / hScale, 1.0f, 0.0f, 1.0f);
        return hs;
    };
    auto decoded = [](const Picture& n, int x, int y) { return 2.0f * glm::vec3(n.at(x, y)) - 1.0f; };
    // Rising along +X: the normal leans back along -X.
    Picture hx = ramp(false);
    hx.at(0, 3).a = 0.0f;  // a bare texel: flat, and its neighbour's slope one-sided
    const Picture nx = reliefNormals(hx, hScale, m);
    const glm::vec3 wantX = glm::normalize(glm::vec3(-s, 0.0f, 1.0f));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (x == 0 && y == 3) continue;
            const glm::vec3 n = decoded(nx, x, y);
            for (int k = 0; k < 3; ++k) ASSERT_NEAR(n[k], wantX[k], 1e-5) << x << "," << y;
        }
    EXPECT_EQ(nx.at(0, 3), glm::vec4(0.5f, 0.5f, 1.0f, 1.0f));
    // Rising down the rows (toward -Y on the texture): the normal leans up, +Y.
    const Picture ny = reliefNormals(ramp(true), hScale, m);
    const glm::vec3 wantY = glm::normalize(glm::vec3(0.0f, s, 1.0f));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const glm::vec3 n = decoded(ny, x, y);
            for (int k = 0; k < 3; ++k) ASSERT_NEAR(n[k], wantY[k], 1e-5) << x << "," << y;
        }
    // Metres per texel from the picture's g (a sculpture's varies): twice the texel, half the slope.
    Picture hg = ramp(false);
    for (glm::vec4& p : hg.pixels) p.g = 0.5f;
    const glm::vec3 half = decoded(reliefNormals(hg, hScale, 4.0f * m), 5, 4);
    const glm::vec3 wantHalf = glm::normalize(glm::vec3(-0.5f * s, 0.0f, 1.0f));
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(half[k], wantHalf[k], 1e-5);
}

// Lit shells carry their felt's relief: a normal map of the texture's size per shell, not flat where
// strands lie, written as each shell material's normalTexture (an RGB PNG, the map's bytes as they are).
// Baked shells have none (their light already holds it).
TEST(ShellsLit, EachShellCarriesItsFeltsReliefAsANormalTexture) {
    Image img;
    img.width = img.height = 16;
    img.pixels.assign(256, glm::vec4(0.6f, 0.5f, 0.3f, 1.0f));
    const Felt f = feltOf(img, shellSettings(), 2);
    ExportSettings e;
    e.shells = 2;
    e.shellSize = 0;
    for (const Shell& sh : renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1)).shells) EXPECT_TRUE(sh.normal.pixels.empty());
    e.material = MaterialKind::Lit;
    const ShellSet lit = renderShells(f.fibers, f.lit, f.frame(), e, glm::vec4(0, 0, 0, 1));
    for (size_t i = 0; i < lit.shells.size(); ++i) {
        const Shell& sh = lit.shells[i];
        ASSERT_EQ(sh.normal.width, sh.image.width);
        ASSERT_EQ(sh.normal.height, sh.image.height);
        double sx = 0.0, sxx = 0.0, nz = 0.0;
        size_t n = 0;
        for (size_t p = 0; p < sh.normal.pixels.size(); ++p) {
            const glm::vec3 v = 2.0f * glm::vec3(sh.normal.pixels[p]) - 1.0f;
            ASSERT_NEAR(glm::length(v), 1.0f, 1e-4);
            if (sh.image.pixels[p].a < 0.2f) continue;
            sx += v.x;
            sxx += double(v.x) * v.x;
            nz += v.z;
            ++n;
        }
        ASSERT_GT(n, 100u) << i;
        const double mean = sx / double(n), sd = std::sqrt(std::max(0.0, sxx / double(n) - mean * mean));
        EXPECT_GT(sd, 0.05) << "shell " << i << ": the strands' relief shows";
        EXPECT_GT(nz / double(n), 0.7) << "shell " << i << ": the felt still faces out";
    }
    TempDir dir;
    const tinygltf::Model m = writtenShells(lit, dir);
    ASSERT_EQ(m.materials.size(), 3u);
    for (size_t i = 1; i < 3; ++i) {
        const tinygltf::Material& mat = m.materials[i];
        ASSERT_GE(mat.normalTexture.index, 0) << i;
        const tinygltf::Image& im = m.images[size_t(m.textures[size_t(mat.normalTexture.index)].source)];
        const Picture& want = lit.shells[i - 1].normal;
        ASSERT_EQ(im.width, want.width);
        ASSERT_EQ(im.height, want.height);
        const size_t c = size_t(im.component);  // tinygltf expands the RGB PNG to RGBA
        ASSERT_GE(c, 3u);
        for (size_t p = 0; p < want.pixels.size(); ++p)
            for (size_t k = 0; k < 3; ++k)
                ASSERT_NEAR(im.image[p * c + k] / 255.0, want.pixels[p][int(k)], 0.5 / 255.0 + 1e-6) << "texel " << p;
    }
}

// Conflicting options: one error line, exit 2, nothing written; the report names the choices.
TEST(ShellsOptions, HashedOrLitNeedShellsAndTheReportSaysWhichWasWritten) {
    TempDir dir;
    writePng(dir.file("in.png"), photoLike(16, 16));
    for (const char* bad : {"--shell-alpha hashed", "--material lit", "--geometry ribbons --material lit", "--target three --shell-alpha hashed"}) {
        std::string err;
        EXPECT_EQ(runTool("'" + dir.file("in.png") + "' -o '" + dir.file("bad") + "' " + bad, &err), 2) << bad;
        EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
        EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
        EXPECT_NE(err.find("--geometry shells"), std::string::npos) << err;
        EXPECT_FALSE(std::filesystem::exists(dir.file("bad"))) << bad;
    }
    std::string err;
    ASSERT_EQ(runTool("'" + dir.file("in.png") + "' -o '" + dir.file("out") + "' --geometry shells --shell-alpha hashed --material lit --no-vdb --quiet", &err), 0) << err;
    const std::string report = readFile(dir.file("out/in.json"));
    EXPECT_NE(report.find("\"shell-alpha\": \"hashed\""), std::string::npos) << report;
    EXPECT_NE(report.find("\"material\": \"lit\""), std::string::npos) << report;
}

// The engine targets take hashed shells (they hold the look: docs/engines.md); --shell-alpha after the
// target wins; auto is never an error, also when a later --geometry leaves shells.
TEST(Targets, EngineTargetsTakeHashedShellsAndLaterOptionsWin) {
    auto option = [](const char* name) {
        for (const Option& o : optionTable())
            if (std::string(o.name) == name) return &o;
        return static_cast<const Option*>(nullptr);
    };
    const Option *target = option("target"), *alpha = option("shell-alpha"), *geometry = option("geometry");
    ASSERT_TRUE(target && alpha && geometry);
    for (const char* t : {"babylon", "godot", "engine", "unity", "unreal"}) {
        Settings s;
        ASSERT_EQ(setOption(s, *target, t), "");
        EXPECT_EQ(s.exporter.geometry, Geometry::Shells) << t;
        EXPECT_EQ(s.exporter.compress, Compression::None) << t;
        EXPECT_EQ(resolvedShellAlpha(s.exporter), ShellAlpha::Hashed) << t;
        EXPECT_EQ(validate(s), "") << t;
        ASSERT_EQ(setOption(s, *geometry, "lines"), "");
        EXPECT_EQ(validate(s), "") << t << " then --geometry lines";
        ASSERT_EQ(setOption(s, *geometry, "shells"), "");
        ASSERT_EQ(setOption(s, *alpha, "blend"), "");
        EXPECT_EQ(resolvedShellAlpha(s.exporter), ShellAlpha::Blend) << t << " then --shell-alpha blend";
    }
    for (const char* t : {"any", "three", "web", "blender", "archive"}) {
        Settings s;
        ASSERT_EQ(setOption(s, *target, t), "");
        ASSERT_EQ(setOption(s, *geometry, "shells"), "");
        EXPECT_EQ(resolvedShellAlpha(s.exporter), ShellAlpha::Blend) << t;
    }
    // The defaults: blended, baked shells, as before issue 30.
    EXPECT_EQ(resolvedShellAlpha(ExportSettings{}), ShellAlpha::Blend);
    EXPECT_EQ(ExportSettings{}.material, MaterialKind::Baked);
}
