// Properties of the preview renderer (src/preview.cpp) and the image writer (exporters/image.cpp): the
// felt pictures of the paper's Figs. 1, 8 and 14, on generated inputs.
#include "test_util.h"

#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

using namespace felt;
using namespace felt::test;

namespace {

// What the preview draws: lit fibers and their framing (and the shadow grid that lit them).
struct Piece {
    FiberSet fibers;
    LitFibers lit;
    Framing frame;
    ShadowGrid grid;
};

// The pipeline up to the lit fibers, with the self-shadow on or off (--no-shadow).
Piece makeFelt(const Image& img, const FiberSettings& fs = {}, bool shadow = false, uint64_t seed = 1) {
    Settings s;
    s.fibers = fs;
    s.shadow.enabled = shadow;
    Felt f = feltOf(img, s, seed);
    const Framing frame = f.frame();
    return {std::move(f.fibers), std::move(f.lit), frame, std::move(f.grid)};
}

PreviewSettings transparent() {
    PreviewSettings p;
    p.background = glm::vec4(0.0f);
    return p;
}

float luminance(glm::vec4 c) { return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b; }

// Lit colour of a strand with T = 1 (Eq. 5): phi_strand * (ambient + diffuse).
glm::vec3 litUnshadowed(glm::vec3 strand) {
    LightSettings l;
    return strand * l.ambient + strand * l.diffuse;
}

// Box-filtered thumbnail, tw x th, of one channel (0..3: r, g, b, alpha) or luminance (4).
std::vector<double> thumbnail(const Image& img, int tw, int th, int channel) {
    std::vector<double> t(size_t(tw) * th, 0.0);
    std::vector<int> n(t.size(), 0);
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            size_t i = size_t(y * th / img.height) * tw + size_t(x * tw / img.width);
            const glm::vec4& c = img.at(x, y);
            t[i] += channel < 4 ? c[channel] : luminance(c);
            ++n[i];
        }
    for (size_t i = 0; i < t.size(); ++i) t[i] /= std::max(1, n[i]);
    return t;
}

double meanOf(const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x;
    return m / v.size();
}

double stddevOf(const std::vector<double>& v) {
    double m = meanOf(v), s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / v.size());
}

// A hand-made felt: straight fibers in the XY plane, one per layer, given in output pixels of a W x H
// picture (x right, y down, as the preview draws them), with the colour of every vertex and its layer's alpha.
struct Strand { glm::vec2 a, b; int segments; glm::vec4 color; };
Piece handMade(int W, int H, const std::vector<Strand>& strands) {
    Piece f;
    FiberSet& fs = f.fibers;
    fs.pitch = 0.001f;
    fs.normal = {glm::vec3(0, 0, 1)};
    for (size_t L = 0; L < strands.size(); ++L) {
        const Strand& s = strands[L];
        // One alpha per layer, as LitFibers has it (the layer's strand opacity).
        fs.layerOpacity.push_back(s.color.a);
        f.lit.layerOpacity.push_back(s.color.a);
        fs.layerStart.push_back(uint32_t(L));
        fs.layerKind.push_back(StrandKind::Undirected);
        fs.fiberStart.push_back(uint32_t(fs.positions.size()));
        fs.color.push_back(glm::vec3(s.color));
        fs.root.push_back(0);
        for (int i = 0; i <= s.segments; ++i) {
            glm::vec2 p = s.a + (s.b - s.a) * (float(i) / float(s.segments));
            fs.positions.push_back({(p.x - 0.5f * W) * fs.pitch, (0.5f * H - p.y) * fs.pitch, float(L) * fs.pitch});
            f.lit.color.push_back(glm::vec3(s.color));
        }
    }
    fs.layerStart.push_back(uint32_t(strands.size()));
    fs.fiberStart.push_back(uint32_t(fs.positions.size()));
    fs.boundsMin = glm::vec3(INFINITY);
    fs.boundsMax = glm::vec3(-INFINITY);
    for (const glm::vec3& p : fs.positions) {
        fs.boundsMin = glm::min(fs.boundsMin, p);
        fs.boundsMax = glm::max(fs.boundsMax, p);
    }
    f.frame = rasterFraming(W, H, fs.pitch, fs);
    return f;
}

double alphaSum(const Picture& p) {
    double s = 0;
    for (const glm::vec4& c : p.pixels) s += c.a;
    return s;
}

}  // namespace

// --- the renderer's own contract, on hand-made fibers -----------------------------------------------

TEST(Preview, FrontViewMapsTheImagePlaneToThePicture) {
    // One opaque horizontal strand through the centres of row 5, from x = 2 to x = 12: the pixels it
    // passes through are fully covered (tent coverage 1 on the line), rows 2 away are untouched.
    Piece f = handMade(16, 12, {{{2.0f, 5.5f}, {12.0f, 5.5f}, 10, {1, 1, 1, 1}}});
    Picture p = renderPreview(f.fibers, f.lit, f.frame, transparent());
    ASSERT_EQ(p.width, 16);
    ASSERT_EQ(p.height, 12);
    for (int x = 3; x <= 10; ++x) {
        EXPECT_NEAR(p.at(x, 5).a, 1.0f, 1e-5f) << "x " << x;
        EXPECT_EQ(p.at(x, 3).a, 0.0f);
        EXPECT_EQ(p.at(x, 7).a, 0.0f);
    }
    EXPECT_EQ(p.at(0, 5).a, 0.0f);
    EXPECT_EQ(p.at(14, 5).a, 0.0f);
}

TEST(Preview, ALineDepositsItsLengthOnceAcrossJoints) {
    // A 1-pixel-wide line box-filtered by the pixel covers one pixel per pixel of length: a strand of
    // length 10 at alpha 0.25 (no self-overlap) sums to 2.5 in alpha, whether drawn as 1 segment or as
    // 10 joined ones (a joint drawn twice would add about 0.25 per joint). Sampling at pixel centres
    // makes the discrete sum approximate: 4%.
    const glm::vec2 a(5.2f, 6.7f), b = a + 10.0f * glm::vec2(std::cos(0.5f), std::sin(0.5f));
    Piece one = handMade(24, 24, {{a, b, 1, {1, 1, 1, 0.25f}}});
    Piece ten = handMade(24, 24, {{a, b, 10, {1, 1, 1, 0.25f}}});
    const double s1 = alphaSum(renderPreview(one.fibers, one.lit, one.frame, transparent()));
    const double s10 = alphaSum(renderPreview(ten.fibers, ten.lit, ten.frame, transparent()));
    EXPECT_NEAR(s1, 2.5, 0.1);
    EXPECT_NEAR(s10, 2.5, 0.1);
    EXPECT_NEAR(s10, s1, 0.02);
}

TEST(Preview, LayerOrderFollowsTheView) {
    // Two opaque strands over the same pixels: layer 0 red, layer 1 (nearer the front viewer) green.
    // From the front green is on top; from behind (azimuth 180) red is.
    Piece f = handMade(16, 16, {{{2.0f, 8.5f}, {14.0f, 8.5f}, 6, {1, 0, 0, 1}}, {{2.0f, 8.5f}, {14.0f, 8.5f}, 6, {0, 1, 0, 1}}});
    PreviewSettings s = transparent();
    Picture front = renderPreview(f.fibers, f.lit, f.frame, s);
    EXPECT_NEAR(front.at(8, 8).g, 1.0f, 1e-4f);
    EXPECT_NEAR(front.at(8, 8).r, 0.0f, 1e-4f);
    s.azimuth = 180.0f;
    Picture back = renderPreview(f.fibers, f.lit, f.frame, s);
    EXPECT_NEAR(back.at(8, 8).r, 1.0f, 1e-4f);
    EXPECT_NEAR(back.at(8, 8).g, 0.0f, 1e-4f);
    // Seen from above, the strands no longer project onto the same pixels exactly; the nearer one still
    // shows more of its colour wherever they overlap: green from the front side, red from behind.
    auto weight = [](const Picture& p, int k) {
        double w = 0;
        for (const glm::vec4& c : p.pixels) w += c[k] * c.a;
        return w;
    };
    s.azimuth = 0.0f;
    s.elevation = 30.0f;
    Picture above = renderPreview(f.fibers, f.lit, f.frame, s);
    EXPECT_GT(weight(above, 1), weight(above, 0));
    s.azimuth = 180.0f;
    Picture aboveBehind = renderPreview(f.fibers, f.lit, f.frame, s);
    EXPECT_GT(weight(aboveBehind, 0), weight(aboveBehind, 1));
}

TEST(Preview, BackgroundAndAlphaAreStraight) {
    // Straight alpha out: an untouched pixel is the background; under a half-transparent strand on a
    // transparent background the colour is the strand's own, alpha the strand's; on an opaque background
    // alpha is exactly 1 and the colour the "over" composite.
    Piece f = handMade(16, 16, {{{2.0f, 8.5f}, {14.0f, 8.5f}, 6, {0.8f, 0.4f, 0.2f, 0.5f}}});
    Picture clear = renderPreview(f.fibers, f.lit, f.frame, transparent());
    EXPECT_EQ(clear.at(1, 1), glm::vec4(0.0f));
    EXPECT_NEAR(clear.at(8, 8).a, 0.5f, 1e-5f);
    EXPECT_NEAR(clear.at(8, 8).r, 0.8f, 1e-5f);
    EXPECT_NEAR(clear.at(8, 8).b, 0.2f, 1e-5f);
    PreviewSettings blue;
    blue.background = {0.0f, 0.0f, 1.0f, 1.0f};
    Picture opaque = renderPreview(f.fibers, f.lit, f.frame, blue);
    EXPECT_EQ(opaque.at(1, 1), glm::vec4(0, 0, 1, 1));
    EXPECT_EQ(opaque.at(8, 8).a, 1.0f);
    EXPECT_NEAR(opaque.at(8, 8).r, 0.4f, 1e-5f);
    EXPECT_NEAR(opaque.at(8, 8).b, 0.1f + 0.5f, 1e-5f);
}

// --- the felt of the paper -------------------------------------------------------------------------

TEST(Preview, FlatColourCoversThePictureWithFibrousTexture) {
    // Paper defaults (scale 4, 9 + 3 layers, opacity 0.1) on a flat input.
    const glm::vec3 colour(0.5f, 0.3f, 0.2f);
    Piece f = makeFelt(flatImage(64, 64, colour));
    Picture p = renderPreview(f.fibers, f.lit, f.frame, transparent());
    ASSERT_EQ(p.width, 256);
    ASSERT_EQ(p.height, 256);

    // Covered: at least one strand's opacity (0.1) of fiber over the pixel. All strands share one colour,
    // so with straight alpha every covered pixel shows exactly the lit colour.
    const glm::vec3 lit = litUnshadowed(colour);
    size_t covered = 0;
    std::vector<double> alpha(p.pixels.size());
    for (size_t i = 0; i < p.pixels.size(); ++i) {
        alpha[i] = p.pixels[i].a;
        if (p.pixels[i].a >= 0.1f) ++covered;
        if (p.pixels[i].a > 0.0f) {
            ASSERT_LT(glm::length(glm::vec3(p.pixels[i]) - lit), 1e-4f) << "pixel " << i;
        }
    }
    const double coverage = double(covered) / double(p.pixels.size());
    std::printf("[ flat ] coverage (alpha >= 0.1) %.4f, mean alpha %.3f\n", coverage, meanOf(alpha));
    EXPECT_GE(coverage, 0.99);

    // Strand-scale variation: alpha varies visibly from pixel to pixel, but averages out over 16 x 16
    // pixel blocks (a texture of strands, not blotches).
    const double pixelStd = stddevOf(alpha);
    std::vector<double> blocks = thumbnail(p, 16, 16, 3);
    std::printf("[ flat ] alpha std %.3f (relative %.3f), 16px block std %.4f\n", pixelStd, pixelStd / meanOf(alpha),
                stddevOf(blocks));
    EXPECT_GT(pixelStd / meanOf(alpha), 0.05);
    EXPECT_LT(stddevOf(blocks), 0.25 * pixelStd);

    // No seams: every row and column mean (away from the felt's frayed outer edge) is within 0.05 of
    // the interior mean (a row's mean of 256 pixels has a noise of about pixelStd / 16 = 0.01), and no
    // phase of the 4-pixel input grid is denser than another.
    const int m = 16;
    double interior = 0;
    size_t ni = 0;
    std::vector<double> rowMean(256, 0), colMean(256, 0), phaseX(4, 0), phaseY(4, 0);
    for (int y = m; y < 256 - m; ++y)
        for (int x = m; x < 256 - m; ++x) {
            double a = p.at(x, y).a;
            interior += a;
            ++ni;
            rowMean[y] += a / (256 - 2 * m);
            colMean[x] += a / (256 - 2 * m);
            phaseX[x % 4] += a;
            phaseY[y % 4] += a;
        }
    interior /= ni;
    for (int i = m; i < 256 - m; ++i) {
        EXPECT_NEAR(rowMean[i], interior, 0.05) << "row " << i;
        EXPECT_NEAR(colMean[i], interior, 0.05) << "column " << i;
    }
    for (int k = 0; k < 4; ++k) {
        EXPECT_NEAR(phaseX[k] / (ni / 4.0), interior, 0.01 * interior) << "x phase " << k;
        EXPECT_NEAR(phaseY[k] / (ni / 4.0), interior, 0.01 * interior) << "y phase " << k;
    }
}

TEST(Preview, CheckerboardKeepsItsSquaresWithAFewPixelsOfSpill) {
    // The paper's Fig. 8: 64 x 64 input, 16-pixel cells, so 64-pixel squares in the 256 x 256 felt.
    const glm::vec3 ca(0.8f, 0.1f, 0.1f), cb(0.1f, 0.2f, 0.8f);
    const int cell = 16 * 4;
    Piece f = makeFelt(checkerboard(64, 64, 16, ca, cb));
    Picture p = renderPreview(f.fibers, f.lit, f.frame, transparent());
    const glm::vec3 la = litUnshadowed(ca), lb = litUnshadowed(cb);

    // Distance of a pixel centre to the nearest interior border between squares, in output pixels.
    auto borderDistance = [&](int x, int y) {
        float cx = float(x) + 0.5f, cy = float(y) + 0.5f;
        float dx = std::fabs(cx - std::round(cx / cell) * cell), dy = std::fabs(cy - std::round(cy / cell) * cell);
        if (std::round(cx / cell) <= 0 || std::round(cx / cell) >= 256 / cell) dx = 1e9f;  // the felt's outer edge
        if (std::round(cy / cell) <= 0 || std::round(cy / cell) >= 256 / cell) dy = 1e9f;
        return std::min(dx, dy);
    };
    // A pixel is "pure" when its colour is its own square's lit colour (no strand of the other colour
    // over it). Spill profile: the fraction of impure covered pixels per distance from the border.
    std::vector<double> impure(40, 0), count(40, 0);
    double interiorImpure = 0, interiorCount = 0;
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
            const glm::vec4 c = p.at(x, y);
            if (c.a <= 0.0f) continue;
            const bool inA = ((x / cell) + (y / cell)) % 2 == 0;
            const bool pure = glm::length(glm::vec3(c) - (inA ? la : lb)) < 0.01f;
            const float d = borderDistance(x, y);
            if (d < 40) {
                impure[int(d)] += !pure;
                count[int(d)] += 1;
            } else {
                interiorImpure += !pure;
                interiorCount += 1;
            }
        }
    int spill = 0;  // first distance at which under 5% of pixels show the other colour
    while (spill < 40 && impure[spill] > 0.05 * count[spill]) ++spill;
    std::printf("[ checker ] impure at d=0: %.2f, d=4: %.2f, d=8: %.2f, d=12: %.3f, d=16: %.4f; spill width %d px; interior impure %.5f\n",
                impure[0] / count[0], impure[4] / count[4], impure[8] / count[8], impure[12] / count[12], impure[16] / count[16],
                spill, interiorImpure / interiorCount);
    // Colour spills across the border (strands from the other square reach over it) ...
    EXPECT_GT(impure[0] / count[0], 0.3);
    // ... but only a few pixels: a 10-segment strand is about 10 output pixels long, a quarter of a square.
    EXPECT_GE(spill, 2);
    EXPECT_LE(spill, 14);
    // Beyond the reach of any strand every pixel has its own square's colour.
    for (int d = 18; d < 40; ++d) EXPECT_EQ(impure[d], 0.0) << "distance " << d;
    EXPECT_EQ(interiorImpure, 0.0);
}

TEST(Preview, DirectedStrandsRunAlongTheBorders) {
    // Eq. 4 turns the directed layers along the edges: in a strip along the vertical borders, the alpha
    // texture of directed strands varies more across the border (x) than along it (y); undirected strands
    // (Eq. 3) leave it isotropic. Three layers of each kind, so the directed ones are not diluted by the
    // nine undirected layers below them (at the paper's 9 + 3 the same ratio is about 1.14).
    auto anisotropy = [](const FiberSettings& fs) {
        const int cell = 64;
        // Light yellow against dark blue: a strong luminance edge (|G| about 2.8 in Eq. 4's units, so the
        // edge term, |G|^2 ~ 8, dominates the uniform term of weight 1).
        Piece f = makeFelt(checkerboard(64, 64, 16, glm::vec3(0.9f, 0.8f, 0.2f), glm::vec3(0.02f, 0.03f, 0.3f)), fs);
        Picture p = renderPreview(f.fibers, f.lit, f.frame, transparent());
        double gx = 0, gy = 0;
        for (int bx = cell; bx < 256; bx += cell)
            for (int x = bx - 4; x < bx + 4; ++x)
                for (int y = 0; y < 255; ++y) {
                    int dy = y % cell;
                    if (dy < 12 || dy > cell - 12) continue;  // away from the horizontal borders
                    gx += std::fabs(p.at(x + 1, y).a - p.at(x, y).a);
                    gy += std::fabs(p.at(x, y + 1).a - p.at(x, y).a);
                }
        return gx / gy;
    };
    FiberSettings directedOnly, undirected;
    directedOnly.undirectedLayers = 0;
    directedOnly.directedLayers = 3;
    undirected.undirectedLayers = 3;
    undirected.directedLayers = 0;
    const double directed = anisotropy(directedOnly), isotropic = anisotropy(undirected);
    std::printf("[ checker ] border strip |dA/dx| / |dA/dy|: directed %.3f, undirected only %.3f\n", directed, isotropic);
    EXPECT_NEAR(isotropic, 1.0, 0.1);
    EXPECT_GT(directed, 1.3);
}

TEST(Preview, PhotoStaysRecognisable) {
    // A 32 x 32 thumbnail of the felt correlates with the input's, per channel (default black background).
    Image img = photoLike(128, 128);
    Piece f = makeFelt(img);
    Picture p = renderPreview(f.fibers, f.lit, f.frame, PreviewSettings{});
    for (int c = 0; c < 3; ++c) {
        const double r = correlation(thumbnail(img, 32, 32, c), thumbnail(p, 32, 32, c));
        std::printf("[ photo ] channel %d thumbnail correlation %.4f\n", c, r);
        EXPECT_GE(r, 0.9) << "channel " << c;
    }
}

TEST(Preview, SelfShadowChangesTheTexture) {
    // Fig. 14: the same felt with and without self-shadowing. Without it every strand of a flat input has
    // one lit colour, so the straight colour of every covered pixel is the same; with it strands deep in
    // the felt are darker than the ones on top, so colour varies from strand to strand and the picture is
    // darker on average.
    Image img = flatImage(64, 64, glm::vec3(0.6f, 0.5f, 0.4f));
    Piece lit = makeFelt(img, {}, true);
    bool shadowed = false;
    for (const glm::vec3& p : lit.fibers.positions) shadowed |= sampleTransmittance(lit.grid, p) < 0.999f;
    ASSERT_TRUE(shadowed) << "the shadow stage gives T = 1 everywhere";
    Piece flat = makeFelt(img, {}, false);
    Picture ps = renderPreview(lit.fibers, lit.lit, lit.frame, transparent());
    Picture pn = renderPreview(flat.fibers, flat.lit, flat.frame, transparent());
    std::vector<double> ls, ln, cs, cn;
    for (int y = 16; y < 240; ++y)
        for (int x = 16; x < 240; ++x) {
            ls.push_back(luminance(ps.at(x, y)));
            ln.push_back(luminance(pn.at(x, y)));
            cs.push_back(luminance(ps.at(x, y)) * ps.at(x, y).a);  // composited over black
            cn.push_back(luminance(pn.at(x, y)) * pn.at(x, y).a);
        }
    std::printf("[ shadow ] over black: mean luminance %.4f (shadow) vs %.4f (no shadow); relative std %.3f vs %.3f\n",
                meanOf(cs), meanOf(cn), stddevOf(cs) / meanOf(cs), stddevOf(cn) / meanOf(cn));
    std::printf("[ shadow ] strand colour: relative std %.4f (shadow) vs %.6f (no shadow)\n", stddevOf(ls) / meanOf(ls),
                stddevOf(ln) / meanOf(ln));
    EXPECT_LT(stddevOf(ln) / meanOf(ln), 1e-4);
    EXPECT_GT(stddevOf(ls) / meanOf(ls), 0.02);
    EXPECT_LT(meanOf(cs), 0.95 * meanOf(cn));
}

TEST(Preview, SamePixelsAtAnyThreadCount) {
    Piece f = makeFelt(photoLike(48, 40));
    for (glm::vec2 view : {glm::vec2(0, 0), glm::vec2(35, 25), glm::vec2(180, 0), glm::vec2(-120, -60)}) {
        PreviewSettings s = transparent();
        s.azimuth = view.x;
        s.elevation = view.y;
        setThreadCount(1);
        Picture one = renderPreview(f.fibers, f.lit, f.frame, s);
        setThreadCount(2);
        Picture two = renderPreview(f.fibers, f.lit, f.frame, s);
        setThreadCount(0);
        ASSERT_EQ(one.pixels.size(), two.pixels.size());
        EXPECT_EQ(std::memcmp(one.pixels.data(), two.pixels.data(), one.pixels.size() * sizeof(glm::vec4)), 0)
            << "view " << view.x << "," << view.y;
    }
}

TEST(Preview, OtherViewsShowTheFeltFitInTheFrame) {
    // Seen from above-left the felt is foreshortened and fit back into the frame. The image square maps to
    // the parallelogram spanned by (cos az, sin az sin el) and (0, cos el): area cos az cos el, bounding box
    // cos az by sin az sin el + cos el, scaled up to the frame by the larger side. The covered fraction
    // matches that within a few percent (strands fray past the square's edges; the felt has depth).
    Piece f = makeFelt(flatImage(48, 48, glm::vec3(0.5f)));
    for (glm::vec2 view : {glm::vec2(40, 30), glm::vec2(-55, 15), glm::vec2(150, -45)}) {
        PreviewSettings s = transparent();
        s.azimuth = view.x;
        s.elevation = view.y;
        Picture p = renderPreview(f.fibers, f.lit, f.frame, s);
        ASSERT_EQ(p.width, 192);
        size_t covered = 0;
        for (const glm::vec4& c : p.pixels) covered += c.a >= 0.1f;
        const double frac = double(covered) / p.pixels.size();
        const double az = glm::radians(view.x), el = glm::radians(view.y);
        const double area = std::fabs(std::cos(az) * std::cos(el));
        const double k = 1.0 / std::max(std::fabs(std::cos(az)), std::fabs(std::sin(az) * std::sin(el)) + std::cos(el));
        std::printf("[ view %g,%g ] covered %.3f, expected %.3f\n", view.x, view.y, frac, area * k * k);
        EXPECT_NEAR(frac, area * k * k, 0.05) << "view " << view.x << "," << view.y;
    }
}

// --- writing the picture ---------------------------------------------------------------------------

TEST(Preview, PngIsSrgbWithStraightAlphaAndExrLinearPremultiplied) {
    Picture pic;
    pic.width = 7;
    pic.height = 5;
    pic.pixels.assign(35, glm::vec4(0.5f, 0.25f, 1.0f, 0.2f));
    pic.at(3, 2) = glm::vec4(0.2f, 0.6f, 0.04f, 1.0f);
    pic.at(0, 0) = glm::vec4(0.0f);
    TempDir dir;
    writeImage(dir.file("p.png"), pic);
    writeImage(dir.file("p.exr"), pic);

    // PNG: read the stored bytes as they are (no premultiplication on read).
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(dir.file("p.png"), &config);
    ASSERT_TRUE(in);
    ASSERT_EQ(in->spec().width, 7);
    ASSERT_EQ(in->spec().height, 5);
    ASSERT_EQ(in->spec().nchannels, 4);
    EXPECT_EQ(in->spec().format, OIIO::TypeDesc::UINT8);
    std::vector<uint8_t> px(35 * 4);
    ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data()));
    in->close();
    auto enc = [](float v) { return int(std::lround(linearToSrgb(v) * 255.0f)); };
    const size_t i = 1 * 4;  // a half-transparent pixel keeps its own colour, not colour / alpha
    EXPECT_EQ(px[i + 0], enc(0.5f));
    EXPECT_EQ(px[i + 1], enc(0.25f));
    EXPECT_EQ(px[i + 2], 255);
    EXPECT_EQ(px[i + 3], 51);
    const size_t o = (2 * 7 + 3) * 4;  // an opaque pixel is exactly the encoded colour
    EXPECT_EQ(px[o + 0], enc(0.2f));
    EXPECT_EQ(px[o + 1], enc(0.6f));
    EXPECT_EQ(px[o + 2], enc(0.04f));
    EXPECT_EQ(px[o + 3], 255);
    EXPECT_EQ(px[3], 0);

    // EXR: linear half, associated alpha.
    auto ex = OIIO::ImageInput::open(dir.file("p.exr"));
    ASSERT_TRUE(ex);
    ASSERT_EQ(ex->spec().nchannels, 4);
    EXPECT_EQ(ex->spec().format, OIIO::TypeDesc::HALF);
    std::vector<float> fx(35 * 4);
    ASSERT_TRUE(ex->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, fx.data()));
    ex->close();
    EXPECT_NEAR(fx[4 + 0], 0.5f * 0.2f, 1e-3f);
    EXPECT_NEAR(fx[4 + 2], 1.0f * 0.2f, 1e-3f);
    EXPECT_NEAR(fx[4 + 3], 0.2f, 1e-3f);
    EXPECT_NEAR(fx[(2 * 7 + 3) * 4 + 1], 0.6f, 1e-3f);
}

TEST(Preview, RenderedPngReadsBackAtTheOutputSize) {
    Piece f = makeFelt(photoLike(40, 24));
    TempDir dir;
    writeImage(dir.file("felt.png"), renderPreview(f.fibers, f.lit, f.frame, transparent()));
    auto in = OIIO::ImageInput::open(dir.file("felt.png"));
    ASSERT_TRUE(in);
    EXPECT_EQ(in->spec().width, 160);
    EXPECT_EQ(in->spec().height, 96);
    EXPECT_EQ(in->spec().nchannels, 4);
    EXPECT_EQ(in->spec().alpha_channel, 3);
    in->close();
}
