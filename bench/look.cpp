// felt_look: how the felt looks, measured (issue "the felt looks like real felt"). For each input image
// it runs the pipeline in-process with the given style and prints:
//   dL*     the preview's mean L* minus the input's, both at the input's resolution (the preview box-
//           filtered down by --scale), over the background
//   R G B   each channel's mean (linear) in the preview over the input's, as a ratio
//   specks  the fraction of preview pixels darker than half the mean of their 9 x 9 neighbourhood where
//           the background shows through (the felt covers under half the pixel) and the input is not
//           itself that dark beside its neighbours: black holes
//   fine    fine texture: the luminance's standard deviation over its mean in 4 x 4 blocks, averaged
//   |cos|   directed strands rooted on the top 10% of the input's gradient where wool grows (coverage > 0):
//           mean |cos| of their chord to the edge's direction (the gradient turned 90 degrees)
//   spill   on the synthetic checkerboard: the 10-90% width of the step across a cell border, output px
//   glint   the sheen follows the strands: of the brightest 1% of pixels (each over its 9 x 9 mean, over the
//           input's own such ratio), the share whose main strand (the one giving it most of its colour) lies within 20 degrees of the highlight's
//           direction (the front view's in-plane direction across Kajiya-Kay's half vector H); (all) that
//           share over every pixel a strand lies on, 0.22 for directions that ignore H
//   heather colour variation at 4-16 output pixels inside flat patches (ratio to the input's), and the
//           patches' mean colour difference (CIE76 dE) from the input
//
//   felt_look [--style NAME] [--seed N] [--compare STYLE] [--OPTION VALUE]... IMAGE... [--synthetic]
// (--compare STYLE: each input's dL* and channel means against STYLE's on the same input; --model
// cube|white-cube|yellow-sphere|PATH, repeatable: a sculpture's figures, measureSculpture)
// (any of felt's options that take a value, applied after the style). In the environment:
// FELT_LOOK_BANDS=1 also prints the fine texture by the input's luminance (its 4 x 4 blocks' own, at
// the output's resolution); FELT_LOOK_LAYERS=1 each layer's shading; FELT_LOOK_PATCHES=1 (with
// --palette) each flat patch.
#include "felt.h"
#include "samples.h"
#include "settings.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;
using namespace felt;

namespace {

float luminance(glm::vec3 c) { return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b; }
float lstar(float Y) { return Y > 0.008856f ? 116.0f * std::cbrt(Y) - 16.0f : 903.3f * Y; }

glm::vec3 lab(glm::vec3 c) { return linearToLab(c); }

struct Metrics {
    double dL, ratio[3], cover, specks, fine, cosTop, cosAllPixels = NAN, heather, patchDE, spill = NAN, spillStd = NAN;
    size_t patches;
    std::vector<glm::vec3> patchLab;  // each flat patch's mean colour in the preview (Lab), in patch order
    std::vector<glm::vec3> patchIn;   // its input's (Lab)
    std::vector<double> patchHeather; // its heather
    double fineBand[5] = {}, bandShare[5] = {};  // fine texture by the input's luminance (kBandEdges), and each band's share
    // The sheen's direction (front view): of the brightest 1% of pixels (by their brightness over their 9 x 9
    // mean, over the input's own there), the share whose main strand (the one giving it most of its colour) lies within 20 degrees of the highlight's
    // direction, and that share over every pixel a strand lies on (a control: 40/180 for any direction).
    double glintShare = NAN, glintAll = NAN;
};

// Input luminance bands for fine texture by lightness (FELT_LOOK_BANDS): [edge i, edge i + 1).
constexpr double kBandEdges[6] = {0.0, 0.1, 0.3, 0.5, 0.8, 1.01};

Metrics measure(const Image& in, const Settings& s, const ImagePlane& plane, const FiberSet& f, const Picture& p, int cell) {
    Metrics m{};
    const Framing frame = plane.framing(f);
    const glm::vec3 half = glm::normalize(glm::normalize(s.shadow.lightDir) + glm::normalize(s.light.toViewer));  // Kajiya-Kay's H
    const int k = s.fibers.scale, w = in.width, h = in.height;
    // 1. Lightness and channel means, at the input's resolution, over the input's opaque pixels.
    double Lin = 0, Lout = 0, cin[3] = {0, 0, 0}, cout[3] = {0, 0, 0};
    size_t opaque = 0;
    std::vector<glm::vec3> down(size_t(w) * h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            glm::vec3 a(0.0f);
            for (int dy = 0; dy < k; ++dy)
                for (int dx = 0; dx < k; ++dx) {
                    const glm::vec4 c = p.at(x * k + dx, y * k + dy);
                    a += glm::vec3(c) * c.a;  // over black
                }
            a /= float(k * k);
            down[size_t(y) * w + x] = a;
            if (in.at(x, y).a < 0.999f) continue;
            const glm::vec3 src(in.at(x, y));
            Lin += lstar(luminance(src));
            Lout += lstar(luminance(a));
            for (int c = 0; c < 3; ++c) { cin[c] += src[c]; cout[c] += a[c]; }
            ++opaque;
        }
    m.dL = (Lout - Lin) / double(std::max<size_t>(opaque, 1));
    for (int c = 0; c < 3; ++c) m.ratio[c] = cin[c] > 1e-6 * double(opaque) ? cout[c] / cin[c] : NAN;
    double cover = 0;  // mean alpha of the preview over a transparent background, where the input is opaque
    for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x)
            if (in.at(std::min(x / k, w - 1), std::min(y / k, h - 1)).a >= 0.999f) cover += p.at(x, y).a;
    m.cover = cover / double(std::max<size_t>(opaque, 1) * k * k);
    // 2. Dark specks and 3. fine texture, on the full preview, where the input is opaque. A speck is a
    // pixel darker than half the mean of its 9 x 9 neighbourhood where the input (nearest, at the output's
    // resolution) is not itself so dark beside its own neighbourhood: holes the felt made, not the picture's.
    const int W = p.width, H = p.height;
    std::vector<float> lum(size_t(W) * H), lumIn(size_t(W) * H);
    std::vector<uint8_t> inside(size_t(W) * H);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            lum[i] = luminance(glm::vec3(p.pixels[i]) * p.pixels[i].a);
            const glm::vec4 q = in.at(std::min(x / k, w - 1), std::min(y / k, h - 1));
            lumIn[i] = luminance(glm::vec3(q));
            inside[i] = q.a >= 0.999f;
        }
    auto integralOf = [&](const std::vector<float>& v) {
        std::vector<double> t(size_t(W + 1) * (H + 1), 0.0);
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x)
                t[size_t(y + 1) * (W + 1) + x + 1] = v[size_t(y) * W + x] + t[size_t(y) * (W + 1) + x + 1] +
                                                     t[size_t(y + 1) * (W + 1) + x] - t[size_t(y) * (W + 1) + x];
        return t;
    };
    const std::vector<double> integral = integralOf(lum), integralIn = integralOf(lumIn);
    auto boxMeanOf = [&](const std::vector<double>& t, int x0, int y0, int x1, int y1) {  // [x0, x1) x [y0, y1)
        x0 = std::max(x0, 0); y0 = std::max(y0, 0); x1 = std::min(x1, W); y1 = std::min(y1, H);
        const double sum = t[size_t(y1) * (W + 1) + x1] - t[size_t(y0) * (W + 1) + x1] - t[size_t(y1) * (W + 1) + x0] + t[size_t(y0) * (W + 1) + x0];
        return sum / double((x1 - x0) * (y1 - y0));
    };
    auto boxMean = [&](int x0, int y0, int x1, int y1) { return boxMeanOf(integral, x0, y0, x1, y1); };
    size_t specks = 0, counted = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            if (!inside[i]) continue;
            ++counted;
            if (lumIn[i] < 0.5 * boxMeanOf(integralIn, x - 4, y - 4, x + 5, y + 5)) continue;  // the picture's own
            specks += lum[i] < 0.5 * boxMean(x - 4, y - 4, x + 5, y + 5) && p.pixels[i].a < 0.5f;
        }
    m.specks = counted ? double(specks) / double(counted) : 0.0;
    double fine = 0, bandFine[5] = {};
    size_t blocks = 0, bandBlocks[5] = {};
    for (int y = 0; y + 4 <= H; y += 4)
        for (int x = 0; x + 4 <= W; x += 4) {
            const double mean = boxMean(x, y, x + 4, y + 4);
            if (!(mean > 1e-4) || !inside[size_t(y) * W + x]) continue;
            double var = 0;
            for (int dy = 0; dy < 4; ++dy)
                for (int dx = 0; dx < 4; ++dx) var += std::pow(lum[size_t(y + dy) * W + x + dx] - mean, 2);
            const double blockFine = std::sqrt(var / 16.0) / mean;
            fine += blockFine;
            ++blocks;
            const double yIn = boxMeanOf(integralIn, x, y, x + 4, y + 4);
            for (int b = 0; b < 5; ++b)
                if (yIn >= kBandEdges[b] && yIn < kBandEdges[b + 1]) bandFine[b] += blockFine, ++bandBlocks[b];
        }
    m.fine = blocks ? fine / double(blocks) : 0.0;
    for (int b = 0; b < 5; ++b) {
        m.fineBand[b] = bandBlocks[b] ? bandFine[b] / double(bandBlocks[b]) : NAN;
        m.bandShare[b] = blocks ? double(bandBlocks[b]) / double(blocks) : 0.0;
    }
    // 5. The sheen follows the strands: Kajiya and Kay's highlight peaks on strands across the half vector
    // H of the light and the viewer (sin(t, H)^p), so in the front view on strands along the picture's
    // direction perpendicular to H's in-plane part. Each pixel takes the segment direction of the strand
    // that gives it most of its colour (the fibre array is the painter's order; a segment is sampled
    // every quarter pixel along it).
    if (frame.width > 0 && glm::length(glm::vec2(half)) > 1e-3f) {
        std::vector<float> ang(size_t(W) * H, NAN), weight(size_t(W) * H, 0.0f), theta(size_t(W) * H, 0.0f);
        std::vector<uint32_t> seen(size_t(W) * H, UINT32_MAX);  // the last strand that touched the pixel
        std::vector<size_t> touched;
        const glm::vec3 lo = frame.lo, hi = frame.hi;
        const float sx = float(W) / std::max(hi.x - lo.x, 1e-12f), sy = float(H) / std::max(hi.y - lo.y, 1e-12f);
        size_t layer = 0;
        for (size_t fi = 0; fi < f.fiberCount(); ++fi) {
            while (fi >= f.layerStart[layer + 1]) ++layer;
            const float alpha = f.opacity.empty() ? f.layerOpacity[layer] : f.opacity[fi];
            touched.clear();
            for (uint32_t v = f.fiberStart[fi]; v + 1 < f.fiberStart[fi + 1]; ++v) {
                const glm::vec3 a = f.positions[v], b = f.positions[v + 1];
                const glm::vec2 pa((a.x - lo.x) * sx, (hi.y - a.y) * sy), pb((b.x - lo.x) * sx, (hi.y - b.y) * sy);
                const float len = glm::length(pb - pa);
                if (!(len > 1e-6f)) continue;
                const float th = std::atan2(b.y - a.y, b.x - a.x);  // in the world's plane
                const int n = std::max(1, int(std::ceil(len * 4.0f)));
                for (int j = 0; j <= n; ++j) {
                    const glm::vec2 q = pa + (pb - pa) * (float(j) / float(n));
                    const int x = int(std::floor(q.x)), y = int(std::floor(q.y));
                    if (x < 0 || y < 0 || x >= W || y >= H) continue;
                    const size_t i = size_t(y) * W + x;
                    if (seen[i] != uint32_t(fi)) seen[i] = uint32_t(fi), touched.push_back(i);
                    theta[i] = th;
                }
            }
            // Composited "over", a strand drawn later takes alpha of a pixel and leaves 1 - alpha of what
            // was there: the pixel's largest contribution stays the largest of those before, or is this one.
            for (size_t i : touched) {
                weight[i] *= 1.0f - alpha;
                if (alpha >= weight[i]) weight[i] = alpha, ang[i] = theta[i];
            }
        }
        const float want = std::atan2(half.x, -half.y);  // the in-plane direction perpendicular to H's
        auto near = [&](float a) {
            float d = std::fmod(std::fabs(a - want), float(M_PI));  // undirected: modulo 180 degrees
            d = std::min(d, float(M_PI) - d);
            return d <= glm::radians(20.0f);
        };
        std::vector<std::pair<float, size_t>> bright;
        size_t all = 0, allNear = 0;
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                const size_t i = size_t(y) * W + x;
                if (!inside[i] || std::isnan(ang[i]) || !(lum[i] > 0.0f)) continue;
                ++all;
                allNear += near(ang[i]);
                const double ref = std::getenv("FELT_LOOK_GLINT_ABS") ? boxMeanOf(integralIn, x - 4, y - 4, x + 5, y + 5) : boxMean(x - 4, y - 4, x + 5, y + 5) * lumIn[i] / std::max(boxMeanOf(integralIn, x - 4, y - 4, x + 5, y + 5), 1e-6);
                bright.push_back({float(lum[i] / std::max(ref, 1e-6)), i});
            }
        if (!bright.empty()) {
            const size_t top = std::max<size_t>(1, bright.size() / 100);
            std::nth_element(bright.begin(), bright.begin() + top, bright.end(), [](const auto& u, const auto& w2) { return u.first > w2.first; });
            size_t n = 0;
            for (size_t j = 0; j < top; ++j) n += near(ang[bright[j].second]);
            m.glintShare = double(n) / double(top);
            if (std::getenv("FELT_LOOK_GLINT")) {  // the brightest 1% and all pixels by their strand's angle from the highlight's
                int hb[9] = {}, ha[9] = {};
                auto bin = [&](float a) { float d = std::fmod(std::fabs(a - want), float(M_PI)); d = std::min(d, float(M_PI) - d); return std::min(8, int(d / glm::radians(10.0f))); };
                for (size_t j = 0; j < top; ++j) ++hb[bin(ang[bright[j].second])];
                for (const auto& q : bright) ++ha[bin(ang[q.second])];
                std::printf("  glint by 10-degree bins from the highlight's direction (brightest 1%% / all):");
                for (int j = 0; j < 9; ++j) std::printf(" %.3f/%.3f", hb[j] / double(top), ha[j] / double(bright.size()));
                std::printf("\n");
            }
            m.glintAll = double(allNear) / double(all);
        }
    }
    // 4. Edge following: the input's Sobel gradient (display luminance times coverage, as Eq. 4 has it
    // in felt: a cut-out's visible edge is its alpha's).
    std::vector<float> L(size_t(w) * h);
    for (size_t i = 0; i < L.size(); ++i) L[i] = linearToSrgb(luminance(glm::vec3(in.pixels[i]))) * plane.root(i).coverage;
    auto at = [&](int x, int y) { return L[size_t(std::clamp(y, 0, h - 1)) * w + std::clamp(x, 0, w - 1)]; };
    std::vector<glm::vec2> g(L.size());
    std::vector<float> mag(L.size());
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float gx = (at(x + 1, y - 1) + 2 * at(x + 1, y) + at(x + 1, y + 1)) - (at(x - 1, y - 1) + 2 * at(x - 1, y) + at(x - 1, y + 1));
            const float gy = -((at(x - 1, y + 1) + 2 * at(x, y + 1) + at(x + 1, y + 1)) - (at(x - 1, y - 1) + 2 * at(x, y - 1) + at(x + 1, y - 1)));
            g[size_t(y) * w + x] = {gx, gy};
            mag[size_t(y) * w + x] = std::hypot(gx, gy);
        }
    // The top 10% of the pixels where wool grows (coverage > 0), as felt's edge gain takes its percentile:
    // a cut-out's transparent pixels have no strands and no gradient, and counted in would pull the
    // threshold down into its flat colours (the OpenCV logo's to |G| 0.033). Over all pixels as well, for
    // an input with transparency (cosAllPixels).
    auto cosAbove = [&](bool coveredOnly) {
        std::vector<float> sorted;
        for (size_t i = 0; i < mag.size(); ++i)
            if (!coveredOnly || plane.root(i).coverage > 0.0f) sorted.push_back(mag[i]);
        if (sorted.empty()) return 0.0;
        std::sort(sorted.begin(), sorted.end());
        const float top = sorted[size_t(0.9 * double(sorted.size() - 1))];
        double cs = 0;
        size_t cn = 0, L0 = 0;
        for (size_t i = 0; i < f.fiberCount(); ++i) {
            while (i >= f.layerStart[L0 + 1]) ++L0;
            if (f.layerKind[L0] != StrandKind::Directed) continue;
            const size_t r = f.root[i];
            if (!(mag[r] >= top) || !(mag[r] > 0.0f)) continue;
            const glm::vec2 e = glm::normalize(glm::vec2(-g[r].y, g[r].x));
            const glm::vec2 chord = glm::vec2(f.positions[f.fiberStart[i + 1] - 1] - f.positions[f.fiberStart[i]]);
            if (!(glm::length(chord) > 0.0f)) continue;
            cs += std::fabs(glm::dot(glm::normalize(chord), e));
            ++cn;
        }
        return cn ? cs / double(cn) : 0.0;
    };
    m.cosTop = cosAbove(true);
    bool transparent = false;
    for (size_t i = 0; i < mag.size() && !transparent; ++i) transparent = plane.root(i).coverage < 1.0f;
    if (transparent) m.cosAllPixels = cosAbove(false);
    // 6. Heather: in flat patches of the input (16 x 16 input pixels whose Lab spread is under 3), the
    // preview's colour variation between 4 x 4 output-pixel blocks (mean |dLab| to the patch mean), over
    // the input's own (which is at most its spread), and the patch means' difference from the input's.
    double varOut = 0, varIn = 0, dE = 0;
    size_t np = 0;
    const int P = 16;
    for (int y0 = 0; y0 + P <= h; y0 += P)
        for (int x0 = 0; x0 + P <= w; x0 += P) {
            glm::vec3 mean(0.0f), lo(INFINITY), hi(-INFINITY);
            for (int y = y0; y < y0 + P; ++y)
                for (int x = x0; x < x0 + P; ++x) {
                    const glm::vec3 q = lab(glm::vec3(in.at(x, y)));
                    mean += q;
                    lo = glm::min(lo, q);
                    hi = glm::max(hi, q);
                }
            mean /= float(P * P);
            if (glm::length(hi - lo) > 3.0f || plane.root(size_t(y0) * w + x0).coverage < 1.0f) continue;
            // Blocks of 4 x 4 output pixels, inset by a strand's reach from the patch's edge.
            std::vector<glm::vec3> blocksLab;
            glm::vec3 bmean(0.0f);
            for (int by = y0 * k + 8; by + 4 <= (y0 + P) * k - 8; by += 4)
                for (int bx = x0 * k + 8; bx + 4 <= (x0 + P) * k - 8; bx += 4) {
                    glm::vec3 a(0.0f);
                    for (int dy = 0; dy < 4; ++dy)
                        for (int dx = 0; dx < 4; ++dx) {
                            const glm::vec4 c = p.at(bx + dx, by + dy);
                            a += glm::vec3(c) * c.a;
                        }
                    blocksLab.push_back(lab(a / 16.0f));
                    bmean += blocksLab.back();
                }
            if (blocksLab.empty()) continue;
            bmean /= float(blocksLab.size());
            double v = 0;
            for (const glm::vec3& q : blocksLab) v += glm::length(q - bmean);
            varOut += v / double(blocksLab.size());
            m.patchHeather.push_back(v / double(blocksLab.size()));
            m.patchIn.push_back(mean);
            varIn += glm::length(hi - lo) / 2.0 + 0.1;
            glm::vec3 dmean(0.0f);
            for (int y = y0; y < y0 + P; ++y)
                for (int x = x0; x < x0 + P; ++x) dmean += down[size_t(y) * w + x];
            m.patchLab.push_back(lab(dmean / float(P * P)));
            dE += glm::length(m.patchLab.back() - mean);
            ++np;
        }
    m.patches = np;
    // 7. Colour spill across a border, on the checkerboard (cells of `cell` input pixels): the 10-90%
    // width, in output pixels, of the luminance step across every vertical border, averaged over the rows
    // of a cell away from its horizontal borders.
    if (cell > 0) {
        const int C = cell * k, m0 = C / 5;
        std::vector<double> widths;
        for (int xb = C; xb + C / 2 <= W; xb += C)
            for (int y0 = 0; y0 + C <= H; y0 += C) {
                std::vector<double> prof(size_t(2 * m0));
                for (int x = xb - m0; x < xb + m0; ++x) {
                    double a = 0;
                    for (int y = y0 + m0; y < y0 + C - m0; ++y) a += lum[size_t(y) * W + x];
                    prof[size_t(x - xb + m0)] = a / double(C - 2 * m0);
                }
                double A = 0, B = 0;
                const int far = m0 / 3;
                for (int i = 0; i < far; ++i) A += prof[size_t(i)], B += prof[prof.size() - 1 - size_t(i)];
                A /= far, B /= far;
                if (std::fabs(B - A) < 1e-6) continue;
                auto crossing = [&](double level) -> double {  // the first crossing of the level, interpolated
                    for (size_t i = 1; i < prof.size(); ++i) {
                        const double s0 = (prof[i - 1] - A) / (B - A), s1 = (prof[i] - A) / (B - A);
                        if (s0 < level && s1 >= level) return double(i - 1) + (level - s0) / (s1 - s0);
                    }
                    return NAN;
                };
                const double wdt = crossing(0.9) - crossing(0.1);
                if (std::isfinite(wdt)) widths.push_back(wdt);
            }
        double sum = 0, sq = 0;
        for (double x : widths) sum += x, sq += x * x;
        if (!widths.empty()) {
            m.spill = sum / double(widths.size());
            m.spillStd = std::sqrt(std::max(0.0, sq / double(widths.size()) - m.spill * m.spill));
        }
    }
    m.heather = np ? varOut / double(np) : 0.0;
    m.patchDE = np ? dE / double(np) : 0.0;
    (void)varIn;
    return m;
}

// Sculptures (issue 28, goal 5): a model lit from one side. Each face-on view (the cube's six faces at
// azimuths 0, 90, 180, -90 and elevations +-90) gives the mean linear luminance of the middle of the
// preview, over the brightest; the default three-quarter view gives the hue (CIE Lab) of its darkest and
// lightest 10% of model pixels, the strands' median length in preview pixels and the fine texture (4 x 4
// blocks inside the model).
void measureSculpture(const std::string& name, const Model& model, const Settings& s) {
    const MeshSurface surface(model, s.fibers, s.seed);
    const FiberSet f = growFibers(surface, planStrands(surface, s.fibers, s.seed), s.fibers, s.seed);
    const ShadowGrid grid = buildShadowGrid(f, s.shadow, &model);
    LightSettings light = s.light;
    light.toViewer = viewerDirection(kModelAzimuth, kModelElevation);
    const LitFibers lit = bakeLighting(f, grid, light, &model);
    auto preview = [&](float az, float el, int size) {
        PreviewSettings p = s.preview;
        p.autoView = false;
        p.azimuth = az, p.elevation = el;
        p.size = {size, size};
        p.background = glm::vec4(0.0f);
        return std::make_pair(renderPreview(f, lit, surface.framing(f, p), p, &model), surface.framing(f, p));
    };
    std::printf("%s: %zu strands, light %.2f,%.2f,%.2f\n", name.c_str(), f.fiberCount(), s.shadow.lightDir.x, s.shadow.lightDir.y, s.shadow.lightDir.z);
    const glm::vec2 views[6] = {{0, 0}, {90, 0}, {180, 0}, {-90, 0}, {0, 89.9f}, {0, -89.9f}};
    const char* faces[6] = {"+z", "-x", "-z", "+x", "+y", "-y"};
    double Y[6], hi = 0;
    for (int i = 0; i < 6; ++i) {
        const Picture p = preview(views[i].x, views[i].y, 256).first;
        double sum = 0;
        size_t n = 0;
        for (int y = p.height * 3 / 8; y < p.height * 5 / 8; ++y)
            for (int x = p.width * 3 / 8; x < p.width * 5 / 8; ++x) {
                const glm::vec4 c = p.at(x, y);
                if (c.a < 0.5f) continue;
                sum += luminance(glm::vec3(c) * c.a), ++n;
            }
        Y[i] = n ? sum / double(n) : 0.0;
        hi = std::max(hi, Y[i]);
    }
    std::printf("  face luminance (linear, over the brightest):");
    for (int i = 0; i < 6; ++i) std::printf("  %s %.4f (%.2f)", faces[i], Y[i], Y[i] / std::max(hi, 1e-12));
    std::printf("\n");
    // The three-quarter view at the default preview size.
    const auto [p, fr] = preview(kModelAzimuth, kModelElevation, 1024);
    std::vector<std::pair<float, glm::vec3>> px;
    for (const glm::vec4& c : p.pixels)
        if (c.a > 0.99f) px.push_back({luminance(glm::vec3(c)), glm::vec3(c)});
    std::sort(px.begin(), px.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    auto hueOf = [&](size_t b, size_t e) {
        glm::vec3 m(0.0f);
        for (size_t i = b; i < e; ++i) m += px[i].second;
        const glm::vec3 q = lab(m / float(std::max<size_t>(e - b, 1)));
        return std::make_pair(glm::degrees(std::atan2(q.z, q.y)), std::hypot(q.y, q.z));
    };
    const size_t tenth = px.size() / 10;
    const auto [hueDark, chromaDark] = hueOf(0, tenth);
    const auto [hueLight, chromaLight] = hueOf(px.size() - tenth, px.size());
    float dh = std::fabs(hueLight - hueDark);
    dh = std::min(dh, 360.0f - dh);
    if (chromaDark < 2.0f || chromaLight < 2.0f) dh = NAN;  // grey: no hue
    // Strand lengths on screen: the preview's rotation (preview.cpp, makeView) and its pixels per metre.
    const float az = glm::radians(kModelAzimuth), el = glm::radians(kModelElevation);
    const glm::vec3 r0(std::cos(az), 0.0f, std::sin(az)), r1(std::sin(az) * std::sin(el), std::cos(el), -std::cos(az) * std::sin(el));
    float lox = INFINITY, hix = -INFINITY, loy = INFINITY, hiy = -INFINITY;
    for (int c = 0; c < 8; ++c) {
        const glm::vec3 q(c & 1 ? fr.hi.x : fr.lo.x, c & 2 ? fr.hi.y : fr.lo.y, c & 4 ? fr.hi.z : fr.lo.z);
        lox = std::min(lox, glm::dot(r0, q)), hix = std::max(hix, glm::dot(r0, q));
        loy = std::min(loy, glm::dot(r1, q)), hiy = std::max(hiy, glm::dot(r1, q));
    }
    const float k = std::min(float(p.width) / (hix - lox), float(p.height) / (hiy - loy));
    std::vector<float> len;
    for (size_t i = 0; i < f.fiberCount(); i += 7) {
        float l = 0.0f;
        for (uint32_t v = f.fiberStart[i]; v + 1 < f.fiberStart[i + 1]; ++v) {
            const glm::vec3 d = f.positions[v + 1] - f.positions[v];
            l += k * std::hypot(glm::dot(r0, d), glm::dot(r1, d));
        }
        len.push_back(l);
    }
    std::sort(len.begin(), len.end());
    double fine = 0;
    size_t blocks = 0;
    for (int y = 0; y + 4 <= p.height; y += 4)
        for (int x = 0; x + 4 <= p.width; x += 4) {
            double mean = 0, sq = 0;
            bool in = true;
            for (int dy = 0; dy < 4 && in; ++dy)
                for (int dx = 0; dx < 4; ++dx) {
                    const glm::vec4 c = p.at(x + dx, y + dy);
                    if (c.a < 0.99f) { in = false; break; }
                    const double l = luminance(glm::vec3(c));
                    mean += l, sq += l * l;
                }
            if (!in || !(mean > 1e-4)) continue;
            mean /= 16.0;
            fine += std::sqrt(std::max(0.0, sq / 16.0 - mean * mean)) / mean, ++blocks;
        }
    std::printf("  view %g,%g at %dx%d: hue darkest 10%% %.1f (C* %.1f), lightest 10%% %.1f (C* %.1f): %.1f degrees apart; strands %.1f px long (median; 10%%: %.1f), fine %.3f\n",
                double(kModelAzimuth), double(kModelElevation), p.width, p.height, hueDark, chromaDark, hueLight, chromaLight, dh,
                len.empty() ? 0.0 : len[len.size() / 2], len.empty() ? 0.0 : len[len.size() / 10], blocks ? fine / double(blocks) : 0.0);
}

}  // namespace

int main(int argc, char** argv) {
    std::string style;
    uint64_t seed = 1;
    std::vector<std::string> inputs;
    bool synthetic = false;
    std::vector<std::string> models;  // --model cube|white-cube|yellow-sphere|PATH: the sculpture figures
    std::string compare;  // --compare STYLE: also each input's lightness and channels against that style's
    std::vector<std::pair<std::string, std::string>> options;  // any of felt's options, after the style
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--style") && i + 1 < argc) style = argv[++i];
        else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
        else if (!std::strcmp(argv[i], "--synthetic")) synthetic = true;
        else if (!std::strcmp(argv[i], "--compare") && i + 1 < argc) compare = argv[++i];
        else if (!std::strcmp(argv[i], "--model") && i + 1 < argc) models.push_back(argv[++i]);
        else if (!std::strncmp(argv[i], "--", 2) && i + 1 < argc) options.push_back({argv[i] + 2, argv[i + 1]}), ++i;
        else inputs.push_back(argv[i]);
    }
    try {
        Settings s;
        if (!style.empty()) {
            const std::string err = applyStyle(s, style);
            if (!err.empty()) throw Error(Phase::Usage, err);
        }
        for (const auto& [name, value] : options) {
            const Option* opt = nullptr;
            for (const Option& o : optionTable())
                if (name == o.name) opt = &o;
            if (!opt) throw Error(Phase::Usage, "unknown option '--" + name + "'");
            if (std::string err = setOption(s, *opt, value); !err.empty()) throw Error(Phase::Usage, err);
        }
        if (std::string err = validate(s); !err.empty()) throw Error(Phase::Usage, err);
        s.seed = seed;
        s.fibers.paletteResponse = paletteResponse(s.light);  // as runFelt does
        s.preview.background = glm::vec4(0.0f);  // transparent: its alpha is the strands' coverage; measured over black
        std::printf("felt_look: style %s, seed %llu\n", style.empty() ? "(library defaults: paper)" : style.c_str(), (unsigned long long)seed);
        for (const std::string& mname : models) {
            Model model;
            if (mname == "cube" || mname == "white-cube" || mname == "yellow-sphere") {
                const fs::path tmp = fs::temp_directory_path() / ("felt_look_" + std::to_string(::getpid()) + ".glb");
                writeModel(tmp.string(), mname == "cube" ? samples::modelByName("cube", 8)
                                         : mname == "white-cube" ? samples::cube(0.15f, samples::flatImage(64, 64, glm::vec3(0.9f)))
                                                                 : samples::sphere(24, 48, 0.1f, samples::flatImage(64, 64, glm::vec3(0.9f, 0.65f, 0.05f))));
                model = readModel(tmp.string());
                fs::remove(tmp);
            } else {
                model = readModel(mname);
            }
            measureSculpture(mname, model, s);
        }
        if (inputs.empty() && !synthetic) return 0;
        std::printf("%-22s %7s %6s %6s %6s %6s %7s %6s %6s %8s %6s %5s %11s %6s %6s\n", "input", "dL*", "R", "G", "B", "cover", "specks", "fine", "|cos|", "heather", "dE", "n", "spill px", "glint", "(all)");
        std::vector<std::pair<std::string, Image>> images;
        for (const std::string& path : inputs) images.push_back({fs::path(path).filename().string(), readImage(path)});
        if (synthetic)
            for (const char* n : {"photo", "checker", "flat"}) images.push_back({std::string("(") + n + ")", samples::byName(n, 256, 256)});
        struct Felt { FiberSet f; LitFibers lit; Picture p; };
        auto feltOf = [](const ImagePlane& plane, const Settings& st) {  // the pipeline, in process, to the preview
            Felt r;
            r.f = growFibers(plane, planStrands(plane, st.fibers, st.seed), st.fibers, st.seed);
            r.lit = bakeLighting(r.f, buildShadowGrid(r.f, st.shadow), st.light);
            r.p = renderPreview(r.f, r.lit, plane.framing(r.f), st.preview);
            return r;
        };
        for (auto& [name, img] : images) {
            const ImagePlane plane(img, {}, s.fibers);
            const Felt run = feltOf(plane, s);
            const FiberSet& f = run.f;
            const LitFibers& lit = run.lit;
            const Picture& p = run.p;
            // With a palette, the same run without one: goal 6 compares the heather with it, and its
            // flat patches' means (the same patches: they depend on the input alone).
            Metrics m0{};
            if (s.fibers.palette > 0) {
                Settings s0 = s;
                s0.fibers.palette = 0;
                const Felt run0 = feltOf(plane, s0);
                m0 = measure(img, s0, plane, run0.f, run0.p, 0);
            }
            if (std::getenv("FELT_LOOK_GLINT") && !lit.highlight.empty()) {  // the sheen's gain by the strand's angle from the highlight's
                const glm::vec3 Hh = glm::normalize(glm::normalize(s.shadow.lightDir) + glm::normalize(s.light.toViewer));
                const float want = std::atan2(Hh.x, -Hh.y);
                double g[9] = {}, n[9] = {};
                for (size_t fi = 0; fi < f.fiberCount(); ++fi)
                    for (uint32_t v = f.fiberStart[fi]; v + 1 < f.fiberStart[fi + 1]; ++v) {
                        const glm::vec3 d = f.positions[v + 1] - f.positions[v];
                        float a = std::fmod(std::fabs(std::atan2(d.y, d.x) - want), float(M_PI));
                        a = std::min(a, float(M_PI) - a);
                        const int b = std::min(8, int(a / glm::radians(10.0f)));
                        g[b] += lit.highlight[v], n[b] += 1;
                    }
                std::printf("  sheen gain by 10-degree bins:");
                for (int b = 0; b < 9; ++b) std::printf(" %.2f (%.0f%%)", g[b] / std::max(n[b], 1.0), 100.0 * n[b] / double(f.vertexCount()));
                std::printf("\n");
            }
            if (std::getenv("FELT_LOOK_LAYERS")) {  // each layer's mean shading: lit over strand luminance
                for (size_t L = 0; L < f.layerCount(); ++L) {
                    double sh = 0, lo = INFINITY, hi = 0;
                    size_t n = 0;
                    for (uint32_t fi = f.layerStart[L]; fi < f.layerStart[L + 1]; ++fi) {
                        const float c = luminance(f.color[fi]);
                        if (!(c > 1e-3f)) continue;
                        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) {
                            const double x = luminance(lit.colorOf(f, v, fi)) / c;
                            sh += x, lo = std::min(lo, x), hi = std::max(hi, x), ++n;
                        }
                    }
                    std::printf("  layer %2zu  opacity %.2f  shading %.3f (%.3f..%.3f)\n", L, double(f.layerOpacity[L]), sh / double(std::max<size_t>(n, 1)), lo, hi);
                }
            }
            const Metrics m = measure(img, s, plane, f, p, name == "(checker)" ? std::max(1, img.width / 8) : 0);
            char spill[32] = "-";
            if (std::isfinite(m.spill)) std::snprintf(spill, sizeof spill, "%.1f +- %.1f", m.spill, m.spillStd);
            std::printf("%-22s %+7.2f %6.3f %6.3f %6.3f %6.3f %6.3f%% %6.3f %6.3f %8.3f %6.2f %5zu %11s %6.3f %6.3f\n", name.c_str(), m.dL, m.ratio[0], m.ratio[1],
                        m.ratio[2], m.cover, 100.0 * m.specks, m.fine, m.cosTop, m.heather, m.patchDE, m.patches, spill, m.glintShare, m.glintAll);
            if (!compare.empty()) {  // the same input in another style (goal: silk within +3 L* and 10% of the picture style)
                Settings sc;
                if (std::string err = applyStyle(sc, compare); !err.empty()) throw Error(Phase::Usage, err);
                sc.seed = s.seed;
                sc.fibers.paletteResponse = paletteResponse(sc.light);
                sc.preview.background = s.preview.background;
                const ImagePlane planeC(img, {}, sc.fibers);
                const Felt runC = feltOf(planeC, sc);
                const Metrics mc = measure(img, sc, planeC, runC.f, runC.p, 0);
                std::printf("%-22s against --style %s: dL* %+.2f  R %.3f  G %.3f  B %.3f  (its glint %.3f)\n", "", compare.c_str(), m.dL - mc.dL,
                            m.ratio[0] / mc.ratio[0], m.ratio[1] / mc.ratio[1], m.ratio[2] / mc.ratio[2], mc.glintShare);
            }
            if (std::getenv("FELT_LOOK_BANDS")) {  // fine texture by the input's luminance Y: band share, fine
                std::printf("%-22s fine by input Y:", "");
                for (int b = 0; b < 5; ++b)
                    if (m.bandShare[b] > 0.0) std::printf("  %.1f-%.1f %2.0f%% %.3f", kBandEdges[b], std::min(kBandEdges[b + 1], 1.0), 100.0 * m.bandShare[b], m.fineBand[b]);
                std::printf("\n");
            }
            if (std::isfinite(m.cosAllPixels))
                std::printf("%-22s |cos| with the top 10%% taken over all pixels, transparent ones too: %.3f\n", "", m.cosAllPixels);
            if (s.fibers.palette > 0 && m.patches) {
                double d = 0;
                for (size_t i = 0; i < m.patchLab.size(); ++i) {
                    d += glm::length(m.patchLab[i] - m0.patchLab[i]);
                    if (std::getenv("FELT_LOOK_PATCHES"))  // each flat patch: input Lab, heather without / with, dE between
                        std::printf("  patch %3zu  Lab %5.1f %6.1f %6.1f  d %+.2f %+.2f %+.2f heather %.2f -> %.2f  dE %.2f\n", i, m.patchIn[i].x, m.patchIn[i].y, m.patchIn[i].z,
                                    m.patchLab[i].x - m0.patchLab[i].x, m.patchLab[i].y - m0.patchLab[i].y, m.patchLab[i].z - m0.patchLab[i].z, m0.patchHeather[i], m.patchHeather[i], glm::length(m.patchLab[i] - m0.patchLab[i]));
                }
                std::printf("%-22s without the palette: heather %.3f (%.2fx with it), patch means dE %.2f from it\n", "", m0.heather,
                            m.heather / std::max(m0.heather, 1e-9), d / double(m.patchLab.size()));
            }
            std::fflush(stdout);
        }
    } catch (const Error& e) {
        std::fprintf(stderr, "felt_look: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
