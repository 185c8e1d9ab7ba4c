// Preview renderer: the felt picture the paper's figures show (Figs. 1, 2, 8, 14).
//
// An orthographic software rasteriser at the output resolution. Every segment is drawn as an
// anti-aliased line one output pixel wide (the paper drew its strands as 1-pixel lines) and its two
// vertex colours interpolated; coverage times the baked alpha (the strand opacity) is composited "over"
// back to front: layers in depth order, within a layer in fiber order. Lighting is never recomputed here:
// LitFibers.color carries Eq. 5 already.
//
// Parallelism: the picture is cut into row bands; each band owns its pixels and draws, in the fixed
// painter's order, every fiber that touches it. Fibers are binned to bands by a deterministic count /
// prefix-sum / fill, so the band lists, and therefore the pixels, never depend on the thread count.
//
// The returned Picture is linear RGBA with straight (unassociated) alpha, like every other Image in
// felt; writeImage encodes it for PNG (straight, sRGB) or EXR (premultiplied, linear).
#include "felt.h"

#include <algorithm>
#include <cmath>

namespace felt {

namespace {

constexpr int kBandRows = 32;       // rows per band: a 512 KB float RGBA band at 1024 px stays in L2
constexpr size_t kChunkFibers = 4096;

// Screen position of a world point: sx = dot(ax, p) + ox, sy = dot(ay, p) + oy, in output pixels with
// (0, 0) the top-left corner of the picture and pixel (x, y) centred at (x + 0.5, y + 0.5).
struct View {
    glm::vec3 ax{0.0f}, ay{0.0f};
    float ox = 0.0f, oy = 0.0f;
    bool reverseLayers = false;     // seen from behind: the top layer is the farthest
    glm::vec2 project(const glm::vec3& p) const {
        return {ax.x * p.x + ax.y * p.y + ax.z * p.z + ox, ay.x * p.x + ay.y * p.y + ay.z * p.z + oy};
    }
};

View makeView(const Framing& fr, const PreviewSettings& s) {
    // The felt is rotated by the azimuth about +Y, then by the elevation about +X (paper, Fig. 3), and
    // looked at down -Z. Positive elevation tips the top toward the viewer: a view from above.
    const int W = fr.width, H = fr.height;
    const float az = glm::radians(s.azimuth), el = glm::radians(s.elevation);
    const float ca = std::cos(az), sa = std::sin(az), ce = std::cos(el), se = std::sin(el);
    // R = Rx(el) * Ry(az), rows of R:
    const glm::vec3 r0(ca, 0.0f, sa);
    const glm::vec3 r1(sa * se, ce, -ca * se);
    const glm::vec3 r2(-sa * ce, se, ca * ce);
    const float depthOfNormal = glm::dot(r2, fr.stackNormal);  // > 0 when the layers stack toward the viewer

    // Fit the framed box in the picture. For the front view of an image this is exactly the image plane
    // at its output pitch, so preview pixel (x, y) lies over output cell (x, y).
    float lox = INFINITY, hix = -INFINITY, loy = INFINITY, hiy = -INFINITY;
    for (int c = 0; c < 8; ++c) {
        const glm::vec3 p(c & 1 ? fr.hi.x : fr.lo.x, c & 2 ? fr.hi.y : fr.lo.y, c & 4 ? fr.hi.z : fr.lo.z);
        const float vx = glm::dot(r0, p), vy = glm::dot(r1, p);
        lox = std::min(lox, vx); hix = std::max(hix, vx);
        loy = std::min(loy, vy); hiy = std::max(hiy, vy);
    }
    const float ex = std::max(hix - lox, 1e-12f), ey = std::max(hiy - loy, 1e-12f);
    const float k = std::min(float(W) / ex, float(H) / ey);  // pixels per metre
    const float cx = 0.5f * (lox + hix), cy = 0.5f * (loy + hiy);

    View v;
    v.ax = r0 * k;
    v.ay = -r1 * k;                 // image rows run down, world +Y up
    v.ox = 0.5f * float(W) - cx * k;
    v.oy = 0.5f * float(H) + cy * k;
    v.reverseLayers = depthOfNormal < 0.0f;
    return v;
}

// floor() for values clamped to [-2, limit]: baseline x86-64 (SSE2) has no rounding instruction, and a
// libm call per row and pixel span was the renderer's largest cost.
inline int floorClamped(float v, float limit) { return int(std::clamp(v, -2.0f, limit) + 16.0f) - 16; }
inline int ceilClamped(float v, float limit) {
    v = std::clamp(v, -2.0f, limit);
    const int f = int(v + 16.0f) - 16;
    return float(f) < v ? f + 1 : f;
}

// A fiber's rows, as the band range [lo, hi] it touches; lo > hi when it misses the picture.
struct BandRange { uint16_t lo, hi; };

// Composite one segment into rows [rowLo, rowHi) of `px` (premultiplied RGBA, row-major, width W).
// Coverage is a tent across the line, 1 - distance (a 1-pixel-wide line box-filtered by the pixel),
// so a line deposits one pixel of coverage per pixel of length. Along the line a pixel belongs to the
// segment whose projection parameter t lies in [0, 1): consecutive segments of a strand share their
// joint without drawing it twice.
inline void drawSegment(glm::vec4* px, int W, int rowLo, int rowHi, glm::vec2 p0, glm::vec2 p1, const glm::vec4& c0,
                        const glm::vec4& c1) {
    // Rows whose centres lie within distance 1 of the segment. Clamp before converting: a stray vertex
    // far off screen must not overflow int. A fiber crossing bands sends its other segments here too.
    const int ya = std::max(rowLo, floorClamped(std::min(p0.y, p1.y) - 1.5f, float(rowHi)) + 1);
    const int yb = std::min(rowHi - 1, floorClamped(std::max(p0.y, p1.y) + 0.5f, float(rowHi)));
    if (ya > yb) return;
    const float dx = p1.x - p0.x, dy = p1.y - p0.y;
    const float len2 = dx * dx + dy * dy;
    if (!(len2 > 1e-12f)) return;  // seen end-on: no length on screen
    const float invLen2 = 1.0f / len2, len = std::sqrt(len2), invLen = 1.0f / len;
    // Each row's pixels are found from the two slabs that bound the footprint, 0 <= t < 1 and
    // |distance| < 1, both linear in x: no pixel outside the footprint is visited (a segment covers about
    // 2 pixels, its bounding box about 7). In qx = x + 0.5 - p0.x and py, the slabs' edges on a row are
    // qx = base + slope * py, their order fixed by the signs of dx and dy. A slab parallel to the rows
    // bounds no x; the per-pixel test below decides exactly in every case.
    const float big = 1e30f;
    float tLo = -big, tHi = big, tSlope = 0.0f, dLo = -big, dHi = big, dSlope = 0.0f;
    if (std::fabs(dx) > 1e-6f) {
        const float idx = 1.0f / dx;
        tSlope = -dy * idx;
        tLo = 0.0f;
        tHi = len2 * idx;
        if (dx < 0.0f) std::swap(tLo, tHi);
    }
    if (std::fabs(dy) > 1e-6f) {
        const float idy = 1.0f / dy;
        dSlope = dx * idy;
        dLo = -len * idy;
        dHi = len * idy;
        if (dy < 0.0f) std::swap(dLo, dHi);
    }
    const float xMin = std::min(p0.x, p1.x) - 1.0f - p0.x, xMax = std::max(p0.x, p1.x) + 1.0f - p0.x;
    const glm::vec4 dc = c1 - c0;
    for (int y = ya; y <= yb; ++y) {
        const float py = float(y) + 0.5f - p0.y;
        const float lo = std::max(xMin, std::max(tLo + tSlope * py, dLo + dSlope * py));
        const float hi = std::min(xMax, std::min(tHi + tSlope * py, dHi + dSlope * py));
        // Pixel x is in the span when lo <= x + 0.5 - p0.x <= hi; widened by 1e-3 px so rounding in the
        // span never drops a pixel the exact test would take.
        const int xa = std::max(0, ceilClamped(lo + p0.x - 0.5f - 1e-3f, float(W)));
        const int xb = std::min(W - 1, floorClamped(hi + p0.x - 0.5f + 1e-3f, float(W)));
        glm::vec4* row = px + size_t(y) * W;
        for (int x = xa; x <= xb; ++x) {
            const float qx = float(x) + 0.5f - p0.x;
            const float t = (qx * dx + py * dy) * invLen2;
            const float cov = 1.0f - std::fabs(qx * dy - py * dx) * invLen;
            const bool inside = (t >= 0.0f) & (t < 1.0f) & (cov > 0.0f);
            const float a = inside ? cov * (c0.a + dc.a * t) : 0.0f;  // a = 0 leaves the pixel exactly as is
            const float k = 1.0f - a;
            glm::vec4& d = row[x];
            d.r = (c0.r + dc.r * t) * a + d.r * k;  // "over", premultiplied
            d.g = (c0.g + dc.g * t) * a + d.g * k;
            d.b = (c0.b + dc.b * t) * a + d.b * k;
            d.a = a + d.a * k;
        }
    }
}

}  // namespace

Picture renderPreview(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, const PreviewSettings& s) {
    Picture pic;
    const int W = frame.width, H = frame.height;
    pic.width = W;
    pic.height = H;
    if (W <= 0 || H <= 0) return pic;
    if (lit.color.size() != fibers.vertexCount())
        throw Error(Phase::Internal, "preview: lit colours do not match the fibers");
    pic.pixels.resize(size_t(W) * H);
    const View view = makeView(frame, s);

    // Painter's order: layers back to front (reversed when seen from behind), fibers in order within one.
    const size_t nf = fibers.fiberCount();
    std::vector<std::pair<uint32_t, uint32_t>> layers;
    if (fibers.layerStart.size() >= 2) {
        for (size_t L = 0; L + 1 < fibers.layerStart.size(); ++L) layers.push_back({fibers.layerStart[L], fibers.layerStart[L + 1]});
    } else {
        layers.push_back({0u, uint32_t(nf)});
    }
    if (view.reverseLayers) std::reverse(layers.begin(), layers.end());
    std::vector<std::pair<uint32_t, uint32_t>> chunks;  // fiber ranges in painter's order
    for (auto [b, e] : layers)
        for (uint32_t c = b; c < e; c += uint32_t(std::min<size_t>(kChunkFibers, e - c)))
            chunks.push_back({c, uint32_t(std::min<size_t>(size_t(c) + kChunkFibers, e))});

    const int nb = (H + kBandRows - 1) / kBandRows;
    const size_t nc = chunks.size();

    // Bin fibers to bands: count per (chunk, band), prefix-sum in (band, chunk) order, fill. Each band's
    // list then holds its fibers in painter's order whatever the schedule.
    std::vector<BandRange> range(nf);
    std::vector<uint32_t> count(nc * nb, 0);
    parallelFor(0, nc, [&](size_t cb, size_t ce) {
        for (size_t c = cb; c < ce; ++c) {
            uint32_t* cnt = &count[c * nb];
            for (uint32_t f = chunks[c].first; f < chunks[c].second; ++f) {
                float ylo = INFINITY, yhi = -INFINITY, xlo = INFINITY, xhi = -INFINITY;
                for (uint32_t v = fibers.fiberStart[f]; v < fibers.fiberStart[f + 1]; ++v) {
                    const glm::vec2 q = view.project(fibers.positions[v]);
                    ylo = std::min(ylo, q.y); yhi = std::max(yhi, q.y);
                    xlo = std::min(xlo, q.x); xhi = std::max(xhi, q.x);
                }
                BandRange r{1, 0};
                // A pixel row y is touched when its centre is within 1 px of the fiber's extent.
                if (yhi + 0.5f >= 0.0f && ylo - 1.5f < float(H) && xhi + 0.5f >= 0.0f && xlo - 1.5f < float(W)) {
                    const int rlo = std::max(0, int(std::floor(std::max(ylo - 1.5f, -2.0f))) + 1);
                    const int rhi = std::min(H - 1, int(std::floor(std::min(yhi + 0.5f, float(H)))));
                    if (rlo <= rhi) {
                        r = {uint16_t(rlo / kBandRows), uint16_t(rhi / kBandRows)};
                        for (int b = r.lo; b <= r.hi; ++b) ++cnt[b];
                    }
                }
                range[f] = r;
            }
        }
    }, 1);
    std::vector<size_t> bandStart(nb + 1, 0), cursor(nc * nb);
    size_t total = 0;
    for (int b = 0; b < nb; ++b) {
        bandStart[b] = total;
        for (size_t c = 0; c < nc; ++c) {
            cursor[c * nb + b] = total;
            total += count[c * nb + b];
        }
    }
    bandStart[nb] = total;
    std::vector<uint32_t> list(total);
    parallelFor(0, nc, [&](size_t cb, size_t ce) {
        for (size_t c = cb; c < ce; ++c) {
            size_t* cur = &cursor[c * nb];
            for (uint32_t f = chunks[c].first; f < chunks[c].second; ++f)
                for (int b = range[f].lo; b <= range[f].hi; ++b) list[cur[b]++] = f;
        }
    }, 1);

    // Draw: each band owns rows [b * kBandRows, ...) and composites its fibers in order.
    const glm::vec4 bg = s.background;
    const glm::vec4 bgPremul(glm::vec3(bg) * bg.a, bg.a);
    const bool opaque = bg.a >= 1.0f;
    glm::vec4* px = pic.pixels.data();
    Progress progress("preview", size_t(nb));
    parallelFor(0, size_t(nb), [&](size_t bb, size_t be) {
        for (size_t b = bb; b < be; ++b) {
            const int rowLo = int(b) * kBandRows, rowHi = std::min(H, rowLo + kBandRows);
            std::fill(px + size_t(rowLo) * W, px + size_t(rowHi) * W, bgPremul);
            for (size_t i = bandStart[b]; i < bandStart[b + 1]; ++i) {
                const uint32_t f = list[i];
                const uint32_t v0 = fibers.fiberStart[f], v1 = fibers.fiberStart[f + 1];
                glm::vec2 q0 = view.project(fibers.positions[v0]);
                for (uint32_t v = v0 + 1; v < v1; ++v) {
                    const glm::vec2 q1 = view.project(fibers.positions[v]);
                    drawSegment(px, W, rowLo, rowHi, q0, q1, lit.rgba(v - 1), lit.rgba(v));
                    q0 = q1;
                }
            }
            // Back to straight alpha. Over an opaque background every pixel is opaque: keep alpha exactly
            // 1 and the composited colour exactly as it is.
            for (size_t p = size_t(rowLo) * W; p < size_t(rowHi) * W; ++p) {
                glm::vec4& c = px[p];
                if (opaque) c.a = 1.0f;
                else if (c.a > 0.0f) c = glm::vec4(glm::vec3(c) / c.a, c.a);
                else c = glm::vec4(glm::vec3(bg), 0.0f);
            }
            progress.add(1);
        }
    }, 1);
    return pic;
}

}  // namespace felt
