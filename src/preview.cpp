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
#include <cstdint>

namespace felt {

namespace {

constexpr int kBandRows = 32;       // rows per band: a 512 KB float RGBA band at 1024 px stays in L2
constexpr size_t kChunkFibers = 4096;

// Screen position of a world point: sx = dot(ax, p) + ox, sy = dot(ay, p) + oy, in output pixels with
// (0, 0) the top-left corner of the picture and pixel (x, y) centred at (x + 0.5, y + 0.5).
struct View {
    glm::vec3 ax{0.0f}, ay{0.0f};
    glm::vec3 az{0.0f};             // toward the viewer: depth(p) grows as p comes nearer
    float ox = 0.0f, oy = 0.0f;
    bool reverseLayers = false;     // seen from behind: the top layer is the farthest
    // A crop's top-left pixel (Framing::crop), subtracted after the whole raster's projection: whole
    // pixels, so inside the crop the same bits as the whole picture's, shifted (0: no crop).
    float sx = 0.0f, sy = 0.0f;
    glm::vec2 project(const glm::vec3& p) const {
        return {ax.x * p.x + ax.y * p.y + ax.z * p.z + ox - sx, ay.x * p.x + ay.y * p.y + ay.z * p.z + oy - sy};
    }
    float depth(const glm::vec3& p) const { return glm::dot(az, p); }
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
    v.az = r2;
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
//
// Depth (a sculpture): a pixel is drawn only where the segment's depth there, interpolated from d0 to d1,
// is in front of the core's (zbuf, same layout as px, minus a tolerance for strands lying on it).
template <bool Depth>
inline void drawSegment(glm::vec4* px, int W, int rowLo, int rowHi, glm::vec2 p0, glm::vec2 p1, const glm::vec4& c0,
                        const glm::vec4& c1, const float* zbuf = nullptr, float d0 = 0.0f, float d1 = 0.0f, float tol = 0.0f) {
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
            bool inside = (t >= 0.0f) & (t < 1.0f) & (cov > 0.0f);
            if constexpr (Depth) inside &= d0 + (d1 - d0) * t >= zbuf[size_t(y) * W + x] - tol;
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

// The core of a sculpture, rows [rowLo, rowHi): every triangle in `tris` rasterised with a depth test,
// opaque, its colour the model's (base colour x texture x vertex colour) times its baked light.
void drawCore(glm::vec4* px, float* zbuf, int W, int rowLo, int rowHi, const Model& m, const std::vector<glm::vec3>& light,
              const View& view, const uint32_t* tris, size_t n) {
    const bool uvs = m.uvs.size() == m.positions.size(), colors = m.colors.size() == m.positions.size();
    for (size_t k = 0; k < n; ++k) {
        const uint32_t t = tris[k];
        const glm::uvec3 tri = m.triangles[t];
        const uint32_t vi[3] = {tri.x, tri.y, tri.z};
        glm::vec2 q[3];
        float z[3];
        for (int c = 0; c < 3; ++c) {
            q[c] = view.project(m.positions[vi[c]]);
            z[c] = view.depth(m.positions[vi[c]]);
        }
        const float area = (q[1].x - q[0].x) * (q[2].y - q[0].y) - (q[1].y - q[0].y) * (q[2].x - q[0].x);
        if (!(std::fabs(area) > 1e-12f)) continue;
        const int y0 = std::max(rowLo, ceilClamped(std::min({q[0].y, q[1].y, q[2].y}) - 0.5f, float(rowHi)));
        const int y1 = std::min(rowHi - 1, floorClamped(std::max({q[0].y, q[1].y, q[2].y}) - 0.5f, float(rowHi)));
        const int x0 = std::max(0, ceilClamped(std::min({q[0].x, q[1].x, q[2].x}) - 0.5f, float(W)));
        const int x1 = std::min(W - 1, floorClamped(std::max({q[0].x, q[1].x, q[2].x}) - 0.5f, float(W)));
        const float inv = 1.0f / area;
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                const glm::vec2 p(float(x) + 0.5f, float(y) + 0.5f);
                const float w0 = ((q[1].x - p.x) * (q[2].y - p.y) - (q[1].y - p.y) * (q[2].x - p.x)) * inv;
                const float w1 = ((q[2].x - p.x) * (q[0].y - p.y) - (q[2].y - p.y) * (q[0].x - p.x)) * inv;
                const float w2 = 1.0f - w0 - w1;
                if (w0 < 0.0f || w1 < 0.0f || w2 < 0.0f) continue;
                const float d = w0 * z[0] + w1 * z[1] + w2 * z[2];
                float& zb = zbuf[size_t(y) * W + x];
                if (!(d > zb)) continue;
                zb = d;
                const glm::vec2 uv = uvs ? w0 * m.uvs[vi[0]] + w1 * m.uvs[vi[1]] + w2 * m.uvs[vi[2]] : glm::vec2(0.0f);
                const glm::vec4 vc = colors ? w0 * m.colors[vi[0]] + w1 * m.colors[vi[1]] + w2 * m.colors[vi[2]] : glm::vec4(1.0f);
                const glm::vec3 l = w0 * light[vi[0]] + w1 * light[vi[1]] + w2 * light[vi[2]];
                const glm::vec4 c = coreColor(m, m.triangleMaterial[t], uv, vc);
                px[size_t(y) * W + x] = glm::vec4(glm::vec3(c) * l, 1.0f);  // opaque, premultiplied
            }
    }
}

// Bins items to bands of rows: count per (chunk, band), prefix-sum in (band, chunk) order, fill, so each
// band's list holds its items in the chunks' order whatever the schedule. rows(item, lo, hi) gives the
// rows an item touches (lo > hi: none).
template <class Rows>
void binToBands(size_t items, int nb, int H, Rows rows, std::vector<size_t>& bandStart, std::vector<uint32_t>& list) {
    const size_t nc = (items + kChunkFibers - 1) / kChunkFibers;
    std::vector<BandRange> range(items);
    std::vector<uint32_t> count(nc * size_t(nb), 0);
    parallelFor(0, nc, [&](size_t cb, size_t ce) {
        for (size_t c = cb; c < ce; ++c) {
            uint32_t* cnt = &count[c * size_t(nb)];
            for (size_t i = c * kChunkFibers; i < std::min(items, (c + 1) * kChunkFibers); ++i) {
                int rlo, rhi;
                rows(i, rlo, rhi);
                BandRange r{1, 0};
                rlo = std::max(rlo, 0);
                rhi = std::min(rhi, H - 1);
                if (rlo <= rhi) {
                    r = {uint16_t(rlo / kBandRows), uint16_t(rhi / kBandRows)};
                    for (int b = r.lo; b <= r.hi; ++b) ++cnt[b];
                }
                range[i] = r;
            }
        }
    }, 1);
    bandStart.assign(size_t(nb) + 1, 0);
    std::vector<size_t> cursor(nc * size_t(nb));
    size_t total = 0;
    for (int b = 0; b < nb; ++b) {
        bandStart[size_t(b)] = total;
        for (size_t c = 0; c < nc; ++c) {
            cursor[c * size_t(nb) + size_t(b)] = total;
            total += count[c * size_t(nb) + size_t(b)];
        }
    }
    bandStart[size_t(nb)] = total;
    list.resize(total);
    parallelFor(0, nc, [&](size_t cb, size_t ce) {
        for (size_t c = cb; c < ce; ++c) {
            size_t* cur = &cursor[c * size_t(nb)];
            for (size_t i = c * kChunkFibers; i < std::min(items, (c + 1) * kChunkFibers); ++i)
                for (int b = range[i].lo; b <= range[i].hi; ++b) list[cur[b]++] = uint32_t(i);
        }
    }, 1);
}

}  // namespace

namespace {

// The preview of layers [layerLo, layerHi) (a flat piece's; a sculpture's strands are depth-sorted and
// all drawn).
Picture render(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, const PreviewSettings& s, const Model* core,
               size_t layerLo, size_t layerHi, const char* stage) {
    Picture pic;
    const bool crop = frame.crop.z > 0;
    const int W = crop ? frame.crop.z : frame.width, H = crop ? frame.crop.w : frame.height;
    pic.width = W;
    pic.height = H;
    if (W <= 0 || H <= 0) return pic;
    if (lit.vertexCount() != fibers.vertexCount())
        throw Error(Phase::Internal, "preview: lit colours do not match the fibers");
    if (core && lit.coreLight.size() != core->positions.size())
        throw Error(Phase::Internal, "preview: the core's light does not match its vertices");
    pic.pixels.resize(size_t(W) * H);
    View view = makeView(frame, s);
    if (crop) view.sx = float(frame.crop.x), view.sy = float(frame.crop.y);

    // The strands in the order they are composited, back to front. A flat piece: layers in depth order
    // (reversed when seen from behind), fibers in order within one. A sculpture: every strand by the view
    // depth of its middle vertex, so "over" composites farther strands first; the core's depth buffer hides
    // those behind it.
    const size_t nf = fibers.fiberCount();
    std::vector<uint32_t> order;
    order.reserve(nf);
    if (!frame.depthSort) {
        std::vector<std::pair<uint32_t, uint32_t>> layers;
        if (fibers.layerStart.size() >= 2) {
            for (size_t L = layerLo; L < std::min(fibers.layerStart.size() - 1, layerHi); ++L)
                layers.push_back({fibers.layerStart[L], fibers.layerStart[L + 1]});
        } else {
            layers.push_back({0u, uint32_t(nf)});
        }
        if (view.reverseLayers) std::reverse(layers.begin(), layers.end());
        for (auto [b, e] : layers)
            for (uint32_t f = b; f < e; ++f) order.push_back(f);
    } else {
        // Depth in steps of one output pixel (a strand's width), then fiber order: strands within a step
        // composite in the felt's own order, which keeps neighbours together (and the band's pixels in
        // cache) where a sort by exact depth would scatter them.
        std::vector<std::pair<int64_t, uint32_t>> key(nf);
        const float step = 1.0f / std::max(fibers.pitch, 1e-12f);
        parallelFor(0, nf, [&](size_t b, size_t e) {
            for (size_t f = b; f < e; ++f) {
                const uint32_t v0 = fibers.fiberStart[f], v1 = fibers.fiberStart[f + 1];
                const float d = v1 > v0 ? view.depth(fibers.positions[(v0 + v1) / 2]) : 0.0f;
                key[f] = {int64_t(std::floor(d * step)), uint32_t(f)};
            }
        }, 8192);
        std::sort(key.begin(), key.end());
        for (const auto& k : key) order.push_back(k.second);
    }

    const int nb = (H + kBandRows - 1) / kBandRows;
    // Fibers to bands: a pixel row y is touched when its centre is within 1 px of the fiber's extent.
    std::vector<size_t> bandStart;
    std::vector<uint32_t> list;
    binToBands(order.size(), nb, H, [&](size_t i, int& rlo, int& rhi) {
        const uint32_t f = order[i];
        float ylo = INFINITY, yhi = -INFINITY, xlo = INFINITY, xhi = -INFINITY;
        for (uint32_t v = fibers.fiberStart[f]; v < fibers.fiberStart[f + 1]; ++v) {
            const glm::vec2 q = view.project(fibers.positions[v]);
            ylo = std::min(ylo, q.y); yhi = std::max(yhi, q.y);
            xlo = std::min(xlo, q.x); xhi = std::max(xhi, q.x);
        }
        rlo = 1;
        rhi = 0;
        if (yhi + 0.5f >= 0.0f && ylo - 1.5f < float(H) && xhi + 0.5f >= 0.0f && xlo - 1.5f < float(W)) {
            rlo = int(std::floor(std::max(ylo - 1.5f, -2.0f))) + 1;
            rhi = int(std::floor(std::min(yhi + 0.5f, float(H))));
        }
    }, bandStart, list);
    for (uint32_t& i : list) i = order[i];
    // The core's triangles to bands, by the rows their pixel centres can cover.
    std::vector<size_t> coreStart;
    std::vector<uint32_t> coreList;
    std::vector<float> zbuf;
    if (core) {
        binToBands(core->triangles.size(), nb, H, [&](size_t t, int& rlo, int& rhi) {
            const glm::uvec3 tri = core->triangles[t];
            const float a = view.project(core->positions[tri.x]).y, b = view.project(core->positions[tri.y]).y,
                        c = view.project(core->positions[tri.z]).y;
            rlo = ceilClamped(std::min({a, b, c}) - 0.5f, float(H));
            rhi = floorClamped(std::max({a, b, c}) - 0.5f, float(H));
        }, coreStart, coreList);
        zbuf.assign(size_t(W) * H, -INFINITY);
    }
    // Each fiber's layer, for its alpha.
    std::vector<uint16_t> layerOfFiber(nf);
    for (size_t L = 0; L + 1 < fibers.layerStart.size(); ++L)
        std::fill(layerOfFiber.begin() + fibers.layerStart[L], layerOfFiber.begin() + fibers.layerStart[L + 1], uint16_t(L));
    // A strand on the core's surface must not hide behind it: half an output pixel of tolerance.
    const float tol = 0.5f * fibers.pitch;

    // Draw: each band owns rows [b * kBandRows, ...) and composites its fibers in order.
    const glm::vec4 bg = s.background;
    const glm::vec4 bgPremul(glm::vec3(bg) * bg.a, bg.a);
    const bool opaque = bg.a >= 1.0f;
    glm::vec4* px = pic.pixels.data();
    Progress progress(stage, size_t(nb));
    parallelFor(0, size_t(nb), [&](size_t bb, size_t be) {
        for (size_t b = bb; b < be; ++b) {
            const int rowLo = int(b) * kBandRows, rowHi = std::min(H, rowLo + kBandRows);
            std::fill(px + size_t(rowLo) * W, px + size_t(rowHi) * W, bgPremul);
            if (core) drawCore(px, zbuf.data(), W, rowLo, rowHi, *core, lit.coreLight, view, coreList.data() + coreStart[b], coreStart[b + 1] - coreStart[b]);
            for (size_t i = bandStart[b]; i < bandStart[b + 1]; ++i) {
                const uint32_t f = list[i];
                const uint32_t v0 = fibers.fiberStart[f], v1 = fibers.fiberStart[f + 1];
                const size_t L = layerOfFiber[f];
                glm::vec2 q0 = view.project(fibers.positions[v0]);
                float d0 = core ? view.depth(fibers.positions[v0]) : 0.0f;
                glm::vec4 c0 = lit.rgba(fibers, v0, f, L);
                for (uint32_t v = v0 + 1; v < v1; ++v) {
                    const glm::vec2 q1 = view.project(fibers.positions[v]);
                    const glm::vec4 c1 = lit.rgba(fibers, v, f, L);
                    if (core) {
                        const float d1 = view.depth(fibers.positions[v]);
                        drawSegment<true>(px, W, rowLo, rowHi, q0, q1, c0, c1, zbuf.data(), d0, d1, tol);
                        d0 = d1;
                    } else {
                        drawSegment<false>(px, W, rowLo, rowHi, q0, q1, c0, c1);
                    }
                    q0 = q1;
                    c0 = c1;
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

}  // namespace

Picture renderPreview(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, const PreviewSettings& s,
                      const Model* core) {
    return render(fibers, lit, frame, s, core, 0, SIZE_MAX, "preview");
}

// Box-filters a straight-alpha picture to w x h (area weights, in premultiplied light), covering the same
// rectangle: a texture smaller than the output raster keeps the strands' coverage, not their pixel width.
static Picture downsample(const Picture& src, int w, int h) {
    if (w == src.width && h == src.height) return src;
    Picture out;
    out.width = w;
    out.height = h;
    out.pixels.assign(size_t(w) * h, glm::vec4(0.0f));
    // Per axis, the source pixels each target pixel covers and their weights.
    struct Tap { int i; float w; };
    auto taps = [](int n, int m) {
        std::vector<std::vector<Tap>> t(static_cast<size_t>(m));
        const double r = double(n) / m;
        for (int j = 0; j < m; ++j) {
            const double a = j * r, b = (j + 1) * r;
            for (int i = int(a); i < std::min(n, int(std::ceil(b))); ++i) {
                const double wt = std::min(b, double(i + 1)) - std::max(a, double(i));
                if (wt > 0) t[size_t(j)].push_back({i, float(wt / r)});
            }
        }
        return t;
    };
    const auto tx = taps(src.width, w), ty = taps(src.height, h);
    parallelFor(0, size_t(h), [&](size_t yb, size_t ye) {
        for (size_t y = yb; y < ye; ++y)
            for (int x = 0; x < w; ++x) {
                glm::vec4 acc(0.0f);
                for (const Tap& a : ty[y])
                    for (const Tap& b : tx[size_t(x)]) {
                        const glm::vec4 c = src.at(b.i, a.i);
                        acc += a.w * b.w * glm::vec4(glm::vec3(c) * c.a, c.a);
                    }
                out.at(x, int(y)) = acc.a > 0.0f ? glm::vec4(glm::vec3(acc) / acc.a, acc.a) : glm::vec4(0.0f);
            }
    }, 16);
    return out;
}

// Gives the transparent texels of a straight-alpha texture the colour around them (pull-push over a
// pyramid of alpha-weighted means): a client's bilinear and mipmap filters average a texel's colour with
// its neighbours' whatever their alpha, and black there would darken every strand's edge and every
// minified shell. Only texels of alpha 0 change (so the shells still composite to the preview exactly);
// alpha never does.
void bleedColours(Picture& pic) {
    struct Level { int w, h; std::vector<glm::vec4> c; };  // pulled: alpha-weighted RGB sum, weight
    std::vector<Level> L;
    L.push_back({pic.width, pic.height, std::vector<glm::vec4>(pic.pixels.size())});
    for (size_t i = 0; i < pic.pixels.size(); ++i) {
        const glm::vec4 p = pic.pixels[i];
        L[0].c[i] = glm::vec4(glm::vec3(p) * p.a, p.a);
    }
    while (L.back().w > 1 || L.back().h > 1) {
        const Level& f = L.back();
        Level g{(f.w + 1) / 2, (f.h + 1) / 2, {}};
        g.c.assign(size_t(g.w) * g.h, glm::vec4(0.0f));
        for (int y = 0; y < f.h; ++y)
            for (int x = 0; x < f.w; ++x) g.c[size_t(y / 2) * g.w + size_t(x / 2)] += f.c[size_t(y) * f.w + x];
        L.push_back(std::move(g));
    }
    // Push, coarse to fine: every texel becomes its mean colour (weight 1), or its parent's where it has
    // no weight of its own.
    for (size_t l = L.size(); l-- > 0;) {
        Level& f = L[l];
        for (int y = 0; y < f.h; ++y)
            for (int x = 0; x < f.w; ++x) {
                glm::vec4& c = f.c[size_t(y) * f.w + x];
                if (c.a > 0.0f) c = glm::vec4(glm::vec3(c) / c.a, 1.0f);
                else if (l + 1 < L.size()) c = L[l + 1].c[size_t(y / 2) * L[l + 1].w + size_t(x / 2)];
            }
    }
    for (size_t i = 0; i < pic.pixels.size(); ++i)
        if (!(pic.pixels[i].a > 0.0f)) pic.pixels[i] = glm::vec4(glm::vec3(L[0].c[i]), 0.0f);
}

float shellThreshold(uint32_t x, uint32_t y, uint32_t shell) {
    // splitmix64's finaliser of the texel's and the shell's key: 24 bits, centred in their step.
    uint64_t z = (uint64_t(shell) << 48) ^ (uint64_t(y) << 24) ^ uint64_t(x);
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (float(z >> 40) + 0.5f) / 16777216.0f;
}

// A shell's texture as its writer takes it: colours bled into the empty texels (for filtering), and with
// hashed alpha each texel kept whole or dropped (shellThreshold).
static void finishShell(Picture& pic, uint32_t shell, const ExportSettings& s) {
    bleedColours(pic);
    if (resolvedShellAlpha(s) != ShellAlpha::Hashed) return;
    for (int y = 0; y < pic.height; ++y)
        for (int x = 0; x < pic.width; ++x) {
            float& a = pic.pixels[size_t(y) * pic.width + x].a;
            a = a > shellThreshold(uint32_t(x), uint32_t(y), shell) ? 1.0f : 0.0f;
        }
}

// --material lit: a shell's normal map, the relief of its felt. hs holds per texel r, the height its
// strands are seen at over the surface (their heights composited as their colours are, so a texel's is
// what its light came from) over hScale metres; g, metres per texel over mScale (a sculpture's varies
// over its UVs; a flat piece's is 1); a, their coverage. The slope by central differences where both
// neighbours hold felt (one-sided where one does, flat where none or the texel itself is bare), in
// tangent space as glTF's normalTexture has it: +X along the texture's columns, +Y up its rows (v runs
// down the image), +Z off the surface; stored (n + 1) / 2.
Picture reliefNormals(const Picture& hs, float hScale, float mScale) {
    constexpr float kBare = 1.0f / 255.0f;  // coverage below this holds no felt
    Picture n;
    n.width = hs.width;
    n.height = hs.height;
    n.pixels.assign(hs.pixels.size(), glm::vec4(0.5f, 0.5f, 1.0f, 1.0f));
    const int W = hs.width, H = hs.height;
    auto held = [&](int x, int y) { return x >= 0 && y >= 0 && x < W && y < H && hs.pixels[size_t(y) * W + x].a > kBare; };
    auto height = [&](int x, int y) { return hs.pixels[size_t(y) * W + x].r * hScale; };
    // dh per texel along one axis at (x, y), from the neighbours (x - dx, y - dy) and (x + dx, y + dy).
    auto slope = [&](int x, int y, int dx, int dy) {
        const bool lo = held(x - dx, y - dy), hi = held(x + dx, y + dy);
        if (lo && hi) return 0.5f * (height(x + dx, y + dy) - height(x - dx, y - dy));
        if (hi) return height(x + dx, y + dy) - height(x, y);
        if (lo) return height(x, y) - height(x - dx, y - dy);
        return 0.0f;
    };
    parallelFor(0, size_t(H), [&](size_t yb, size_t ye) {
        for (int y = int(yb); y < int(ye); ++y)
            for (int x = 0; x < W; ++x) {
                const glm::vec4 c = hs.pixels[size_t(y) * W + x];
                const float m = c.g * mScale;  // metres per texel
                if (!(c.a > kBare) || !(m > 0.0f)) continue;
                const float sx = slope(x, y, 1, 0) / m, sup = -slope(x, y, 0, 1) / m;  // rows run down
                const glm::vec3 v = glm::normalize(glm::vec3(-sx, -sup, 1.0f));
                n.pixels[size_t(y) * W + x] = glm::vec4(0.5f * v + 0.5f, 1.0f);
            }
    }, 64);
    return n;
}

// --material lit: the strands in their wool's own colour c, no light baked. Eq. 5 with ambient 1,
// diffuse 0 and the linear response is c exactly (LitFibers::colorOf); the alphas are the strands'.
static LitFibers woolColours(const LitFibers& lit) {
    LitFibers w;
    w.light = lit.light;
    w.layerOpacity = lit.layerOpacity;
    w.alpha = lit.alpha;
    w.color = lit.color;  // hand-made sets keep their colours
    w.settings.ambient = glm::vec3(1.0f);
    w.settings.diffuse = glm::vec3(0.0f);
    w.settings.response = Response::Linear;
    w.coreLight.assign(lit.coreLight.size(), glm::vec3(1.0f));
    return w;
}

// The shells' material, as the textures were baked.
static void shellMaterial(ShellSet& set, const LitFibers& lit, const ExportSettings& s) {
    set.alpha = resolvedShellAlpha(s);
    set.material = s.material;
    set.sheen = sheenOf(lit.settings);
}

// The layer groups of --shells N: the layers split as evenly as they go, the lower groups taking the
// remainder (0: one per layer).
static std::vector<std::pair<uint32_t, uint32_t>> shellGroups(size_t nl, int shells) {
    std::vector<std::pair<uint32_t, uint32_t>> g;
    const size_t groups = shells > 0 ? std::min(size_t(shells), nl) : nl;
    for (size_t i = 0, L = 0; i < groups; ++i) {
        const size_t count = nl / groups + (i < nl % groups ? 1 : 0);
        g.push_back({uint32_t(L), uint32_t(L + count)});
        L += count;
    }
    return g;
}

ShellSet renderShells(const FiberSet& fibers, const LitFibers& baked, const Framing& frame, const ExportSettings& s,
                      glm::vec4 background) {
    ShellSet set;
    shellMaterial(set, baked, s);
    const LitFibers wool = s.material == MaterialKind::Lit ? woolColours(baked) : LitFibers();
    const LitFibers& lit = s.material == MaterialKind::Lit ? wool : baked;
    const size_t nl = fibers.layerCount();
    const glm::vec3 n = glm::normalize(frame.stackNormal);
    if (frame.depthSort || !(std::fabs(n.z) > 0.999f))
        throw Error(Phase::Internal, "shells: only a flat piece facing +Z has them");
    // The front view over nothing: each shell holds its own layers' light and alpha only.
    PreviewSettings ps;
    ps.autoView = false;
    ps.azimuth = ps.elevation = 0.0f;
    ps.background = glm::vec4(0.0f);
    // The texture's size: its longer side shellSize (never above the raster, which has every detail).
    const int W = frame.width, H = frame.height;
    const int longer = std::max(W, H);
    const double f = s.shellSize > 0 && s.shellSize < longer ? double(s.shellSize) / longer : 1.0;
    const int tw = std::max(1, int(std::lround(W * f))), th = std::max(1, int(std::lround(H * f)));
    // What the raster covers (makeView's fit of the framed box, front view): its centre, pitch k.
    const float ex = std::max(frame.hi.x - frame.lo.x, 1e-12f), ey = std::max(frame.hi.y - frame.lo.y, 1e-12f);
    const float k = std::min(float(W) / ex, float(H) / ey);
    const glm::vec2 c = 0.5f * (glm::vec2(frame.lo) + glm::vec2(frame.hi));
    set.lo = c - 0.5f * glm::vec2(float(W), float(H)) / k;
    set.hi = c + 0.5f * glm::vec2(float(W), float(H)) / k;
    set.base = background;
    // --material lit: every vertex's height over the lowest, for the shells' relief (reliefNormals).
    LitFibers relief;
    float zLo = INFINITY, zHi = -INFINITY;
    if (s.material == MaterialKind::Lit) {
        for (size_t v = 0; v < fibers.vertexCount(); ++v) {
            zLo = std::min(zLo, fibers.positions[v].z);
            zHi = std::max(zHi, fibers.positions[v].z);
        }
        const float range = zHi > zLo ? zHi - zLo : 1.0f;
        relief.layerOpacity = lit.layerOpacity;
        relief.alpha = lit.alpha;
        relief.color.resize(fibers.vertexCount());
        for (size_t v = 0; v < fibers.vertexCount(); ++v) relief.color[v] = glm::vec3((fibers.positions[v].z - zLo) / range, 1.0f, 0.0f);
    }
    float lowest = INFINITY;
    for (const auto& [first, end] : shellGroups(nl, s.shells)) {
        Shell sh;
        sh.firstLayer = first;
        sh.endLayer = end;
        const uint32_t v0 = fibers.fiberStart[fibers.layerStart[sh.firstLayer]], v1 = fibers.fiberStart[fibers.layerStart[sh.endLayer]];
        double sum = 0.0;
        for (uint32_t v = v0; v < v1; ++v) {
            sum += double(fibers.positions[v].z);
            lowest = std::min(lowest, fibers.positions[v].z);
        }
        sh.height = v1 > v0 ? float(sum / double(v1 - v0)) : (set.shells.empty() ? 0.0f : set.shells.back().height);
        sh.image = downsample(render(fibers, lit, frame, ps, nullptr, sh.firstLayer, sh.endLayer, "shells"), tw, th);
        if (!relief.color.empty())
            sh.normal = reliefNormals(downsample(render(fibers, relief, frame, ps, nullptr, sh.firstLayer, sh.endLayer, "shells"), tw, th),
                                      zHi > zLo ? zHi - zLo : 1.0f, (set.hi.x - set.lo.x) / float(tw));
        finishShell(sh.image, uint32_t(set.shells.size()), s);
        set.shells.push_back(std::move(sh));
    }
    // The base lies a strand's width under the lowest vertex: under everything, from any side.
    set.baseHeight = (std::isfinite(lowest) ? lowest : 0.0f) - fibers.pitch;
    return set;
}

// A sculpture's shells. Each group's strands become polylines in texel space (x = u T, y = v T: glTF's v
// runs down the image, as a picture's rows do), drawn by render() over nothing as a front view of the
// plane z = 0 whose box is the texture: so the shells get the preview's lines, painter's order and bands.
// The steps: the shells' UVs (the model's, or an atlas of their own where they overlap), then per layer
// group its strands cut into texel pieces, joined, drawn, stood at their height, and (lit) their relief.
class SculptureShells {
public:
    SculptureShells(const FiberSet& fibers, const LitFibers& lit, const MeshSurface& surface, const Model& model,
                    const ExportSettings& s, ShellSet& set)
        : fibers_(fibers), lit_(lit), surface_(surface), model_(model), s_(s), set_(set),
          T_(s.shellSize > 0 ? s.shellSize : 1024), Tf_(float(T_)),
          atlas_(s.shellUVs == ShellUVs::Atlas || (s.shellUVs == ShellUVs::Auto && uvOverlap(model) > kAtlasOverlap)),
          relief_(s.material == MaterialKind::Lit), rootHeight_(fibers.fiberCount(), 0.0f) {
        if (!atlas_ && model.uvs.size() != model.positions.size()) throw Error(Phase::Internal, "shells: the model has no UVs");
        if (atlas_) buildShellAtlas();
        ps_.autoView = false;
        ps_.background = glm::vec4(0.0f);
        frame_.width = frame_.height = T_;
        frame_.lo = glm::vec3(0.0f, -Tf_, 0.0f);
        frame_.hi = glm::vec3(Tf_, 0.0f, 0.0f);
    }
    Shell shell(uint32_t first, uint32_t end);

private:
    // Polylines of one chunk of fibres, in fibre order: texel positions (x, -y, 0), RGBA per vertex.
    struct Pieces {
        std::vector<glm::vec3> pos;
        std::vector<glm::vec4> rgba;
        std::vector<uint32_t> start;    // per piece, into pos
        std::vector<float> heights;     // per fibre vertex: its height above the surface (locate)
        std::vector<glm::vec2> relief;  // --material lit, per piece vertex: its height, metres per UV unit
    };
    // One fibre's polyline under construction (per thread).
    struct Scratch {
        std::vector<MeshSurface::SurfacePoint> sp;
        std::vector<glm::vec3> line;
        std::vector<glm::vec4> col;
        std::vector<glm::vec2> rel;
    };
    void buildShellAtlas();
    // Where a foot lies in the texture, what a step moves it by, metres per UV unit: the atlas's, or the
    // model's own UVs.
    glm::vec2 footUV(const MeshSurface::SurfacePoint& p) const;
    glm::vec2 uvStep(uint32_t tri, glm::vec3 d) const;
    float uvScale(uint32_t tri) const { return atlas_ ? atlasScale_[tri] : surface_.uvScale(tri); }
    void cutFibre(uint32_t f, Pieces& P, Scratch& w);
    void emit(Pieces& P, Scratch& w) const;
    float height(const std::vector<Pieces>& chunk, uint32_t end, size_t hn) const;
    Picture reliefOf(const std::vector<Pieces>& chunk, const FiberSet& uv, const LitFibers& ul, size_t nv) const;

    const FiberSet& fibers_;
    const LitFibers& lit_;
    const MeshSurface& surface_;
    const Model& model_;
    const ExportSettings& s_;
    ShellSet& set_;
    const int T_;
    const float Tf_;
    const bool atlas_, relief_;
    // The atlas's maps per triangle: UV per metre along the surface (gU, gV: a step d moves the UV by
    // (gU . d, gV . d), its part along the normal dropped) and metres per UV unit, as the model's
    // (MeshSurface::uvStep, uvScale).
    std::vector<std::array<glm::vec3, 2>> atlasGrad_;
    std::vector<float> atlasScale_;
    float overshoot_ = 0.0f;  // texels a strand may run past a chart's border (into its gutter)
    PreviewSettings ps_;
    Framing frame_;
    // Per fibre, its root's height above the surface (its layer's start; a root off a vertex sits a
    // little above a curved surface, one in a crease is held at 0, so a layer's is its roots' median).
    std::vector<float> rootHeight_;
};

void SculptureShells::buildShellAtlas() {
    // The gutter holds the step a strand is drawn past a chart's border (a segment, emit): a few texels,
    // more where a segment is longer, then the atlas again at that gutter.
    float seg = 0.0f;
    for (size_t f = 0; f < fibers_.fiberCount(); ++f)
        for (uint32_t v = fibers_.fiberStart[f] + 1; v < fibers_.fiberStart[f + 1]; ++v)
            seg = std::max(seg, glm::length(fibers_.positions[v] - fibers_.positions[v - 1]));
    int gutter = 4;
    set_.atlas = buildAtlas(model_, T_, gutter);
    const int need = int(std::ceil(seg * set_.atlas.texelsPerMetre)) + 3;
    if (need > set_.atlas.gutter && set_.atlas.gutter == gutter) set_.atlas = buildAtlas(model_, T_, gutter = std::min(need, 16));
    overshoot_ = float(std::max(set_.atlas.gutter - 2, 1));
    const UvAtlas& A = set_.atlas;
    atlasGrad_.resize(model_.triangles.size());
    atlasScale_.resize(model_.triangles.size());
    for (size_t t = 0; t < model_.triangles.size(); ++t) {
        const glm::uvec3 M = model_.triangles[t], Q = A.triangles[t];
        const glm::vec3 e1 = model_.positions[M.y] - model_.positions[M.x], e2 = model_.positions[M.z] - model_.positions[M.x];
        const glm::vec2 t1 = A.uv[Q.y] - A.uv[Q.x], t2 = A.uv[Q.z] - A.uv[Q.x];
        // d = a e1 + b e2 in the plane: (a, b) from the Gram matrix of e1, e2.
        const float g11 = glm::dot(e1, e1), g12 = glm::dot(e1, e2), g22 = glm::dot(e2, e2), det = g11 * g22 - g12 * g12;
        const float uvArea = std::fabs(t1.x * t2.y - t1.y * t2.x);
        if (!(det > 0.0f) || !(uvArea > 0.0f)) { atlasGrad_[t] = {glm::vec3(0.0f), glm::vec3(0.0f)}; atlasScale_[t] = 0.0f; continue; }
        const glm::vec3 ga = (g22 * e1 - g12 * e2) / det, gb = (g11 * e2 - g12 * e1) / det;
        atlasGrad_[t] = {t1.x * ga + t2.x * gb, t1.y * ga + t2.y * gb};
        atlasScale_[t] = std::sqrt(std::sqrt(det) / uvArea);  // |e1 x e2| = sqrt(det)
    }
}

glm::vec2 SculptureShells::footUV(const MeshSurface::SurfacePoint& p) const {
    if (!atlas_) return p.uv;
    const glm::uvec3 Q = set_.atlas.triangles[p.tri];
    return set_.atlas.uv[Q.x] * p.bary.x + set_.atlas.uv[Q.y] * p.bary.y + set_.atlas.uv[Q.z] * p.bary.z;
}

glm::vec2 SculptureShells::uvStep(uint32_t tri, glm::vec3 d) const {
    if (!atlas_) return surface_.uvStep(tri, d);
    return glm::vec2(glm::dot(atlasGrad_[tri][0], d), glm::dot(atlasGrad_[tri][1], d));
}

// A finished piece into the texture's tile of its first vertex, then copies for the tiles its box reaches
// into (repeat wrap; an atlas lies inside the texture, its gutters too).
void SculptureShells::emit(Pieces& P, Scratch& w) const {
    if (w.line.size() < 2) { w.line.clear(); w.col.clear(); w.rel.clear(); return; }
    const glm::vec2 tile = glm::floor(glm::vec2(w.line[0]) / Tf_);
    glm::vec2 lo(INFINITY), hi(-INFINITY);
    for (glm::vec3& q : w.line) {
        q.x -= tile.x * Tf_;
        q.y -= tile.y * Tf_;
        lo = glm::min(lo, glm::vec2(q));
        hi = glm::max(hi, glm::vec2(q));
    }
    for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
            const glm::vec2 o(float(dx) * Tf_, float(dy) * Tf_);
            if (atlas_ && (dx || dy)) continue;
            if (hi.x + o.x < -2.0f || lo.x + o.x > Tf_ + 2.0f || hi.y + o.y < -2.0f || lo.y + o.y > Tf_ + 2.0f) continue;
            P.start.push_back(uint32_t(P.pos.size()));
            for (size_t k = 0; k < w.line.size(); ++k) {
                P.pos.push_back(glm::vec3(w.line[k].x + o.x, -(w.line[k].y + o.y), 0.0f));
                P.rgba.push_back(w.col[k]);
                if (relief_) P.relief.push_back(w.rel[k]);
            }
        }
    w.line.clear();
    w.col.clear();
    w.rel.clear();
}

// Fibre f as texel polylines, cut into pieces at UV seams: where the next foot is not where this
// triangle's UV mapping carries the step (by more than a texel), each side gets the segment in its own
// chart.
void SculptureShells::cutFibre(uint32_t f, Pieces& P, Scratch& w) {
    const uint32_t v0 = fibers_.fiberStart[f], v1 = fibers_.fiberStart[f + 1];
    const size_t n = v1 - v0;
    if (n < 2) return;
    const size_t L = fibers_.layerOf(f);
    std::vector<MeshSurface::SurfacePoint>& sp = w.sp;
    sp.resize(n);
    surface_.locate(fibers_.root[f], &fibers_.positions[v0], n, sp.data());
    for (size_t k = 0; k < n; ++k) P.heights.push_back(sp[k].height);
    rootHeight_[f] = sp[0].height;
    // The strand is an output pixel wide: a texel of side texel metres holds w of it across.
    const float scale = uvScale(sp[0].tri);
    if (!(scale > 0.0f)) return;  // no UV mapping here: nowhere to draw it
    const float width = fibers_.pitch * Tf_ / scale;
    auto rgba = [&](size_t k) {
        glm::vec4 q = lit_.rgba(fibers_, v0 + k, f, L);
        q.a = width <= 1.0f ? q.a * width : 1.0f - std::pow(1.0f - q.a, width);
        return q;
    };
    auto texel = [&](glm::vec2 uv) { return glm::vec2(uv.x * Tf_, uv.y * Tf_); };
    auto vertexColour = [&](size_t k) {
        w.col.push_back(rgba(k));
        if (relief_) w.rel.push_back(glm::vec2(sp[k].height, scale));
    };
    // A step past a chart's border, drawn into its gutter: at most overshoot texels.
    auto past = [&](glm::vec2 step) {
        const float l = glm::length(step);
        return l > overshoot_ ? step * (overshoot_ / l) : step;
    };
    w.line.push_back(glm::vec3(texel(footUV(sp[0])), 0.0f));
    vertexColour(0);
    for (size_t k = 1; k < n; ++k) {
        const glm::vec3 d = fibers_.positions[v0 + k] - fibers_.positions[v0 + k - 1];
        const glm::vec2 here = texel(footUV(sp[k]));
        const glm::vec2 carried = glm::vec2(w.line.back()) + texel(uvStep(sp[k - 1].tri, d));
        if (sp[k].tri != sp[k - 1].tri && glm::length(here - carried) > 1.0f) {
            w.line.push_back(glm::vec3(atlas_ ? glm::vec2(w.line.back()) + past(carried - glm::vec2(w.line.back())) : carried, 0.0f));
            vertexColour(k);
            emit(P, w);
            const glm::vec2 back = texel(uvStep(sp[k].tri, d));
            w.line.push_back(glm::vec3(here - (atlas_ ? past(back) : back), 0.0f));
            vertexColour(k - 1);
        }
        w.line.push_back(glm::vec3(here, 0.0f));
        vertexColour(k);
    }
    emit(P, w);
}

// The shell stands at its group's upper envelope, the 99th percentile of its vertices' heights (the
// highest would follow one stray strand), at most its band's top, not at their mean: seen obliquely,
// felt shows its outermost strands (its outline; at a grazing angle the long path through the felt is
// opaque near its top), and a shell at the mean height drew it lower. Measured in three.js against the
// preview (docs/sculptures.md): felt-sample eyes from 20,10, r 0.9921, 0.9926, 0.9888 at the mean, 0.9965,
// 0.9965, 0.9961 here; the duck 0.9947, 0.9943, 0.9932 and 0.9980, 0.9974, 0.9959.
// The group's band ends half a layer spacing over its top layer's start: layer L starts L spacings up
// (FiberSettings::layerSpacing), so that is (end - 1/2) / (end - 1) of it.
float SculptureShells::height(const std::vector<Pieces>& chunk, uint32_t end, size_t hn) const {
    float bandTop = INFINITY;
    if (end >= 2 && fibers_.layerStart[end] > fibers_.layerStart[end - 1]) {
        std::vector<float> r(rootHeight_.begin() + fibers_.layerStart[end - 1], rootHeight_.begin() + fibers_.layerStart[end]);
        std::nth_element(r.begin(), r.begin() + std::ptrdiff_t(r.size() / 2), r.end());
        bandTop = r[r.size() / 2] * (float(end) - 0.5f) / float(end - 1);
    }
    if (!hn) return set_.shells.empty() ? 0.0f : set_.shells.back().height;
    std::vector<float> h;
    h.reserve(hn);
    for (const Pieces& P : chunk) h.insert(h.end(), P.heights.begin(), P.heights.end());
    const size_t q = size_t(0.99 * double(hn - 1));
    std::nth_element(h.begin(), h.begin() + std::ptrdiff_t(q), h.end());
    return std::min(h[q], bandTop);
}

// The relief (--material lit): each piece vertex's height and metres per UV unit, over their ranges, as
// colours, drawn as the shell's colours are (reliefNormals).
Picture SculptureShells::reliefOf(const std::vector<Pieces>& chunk, const FiberSet& uv, const LitFibers& ul, size_t nv) const {
    glm::vec2 lo(INFINITY), hi(-INFINITY);
    for (const Pieces& P : chunk)
        for (const glm::vec2& r : P.relief) {
            lo = glm::min(lo, r);
            hi = glm::max(hi, r);
        }
    const float hRange = hi.x > lo.x ? hi.x - lo.x : 1.0f, mMax = hi.y > 0.0f ? hi.y : 1.0f;
    LitFibers ur;
    ur.layerOpacity = ul.layerOpacity;
    ur.alpha = ul.alpha;
    ur.color.resize(nv);
    size_t i = 0;
    for (const Pieces& P : chunk)
        for (const glm::vec2& r : P.relief) ur.color[i++] = glm::vec3((r.x - lo.x) / hRange, r.y / mMax, 0.0f);
    return reliefNormals(render(uv, ur, frame_, ps_, nullptr, 0, SIZE_MAX, "shells"), hRange, mMax / Tf_);
}

// The shell of layers [first, end): its strands cut into texel pieces chunk by chunk of fibres (in
// parallel), joined in order as one FiberSet of one layer and its colours, and drawn.
Shell SculptureShells::shell(uint32_t first, uint32_t end) {
    const uint32_t f0 = fibers_.layerStart[first], f1 = fibers_.layerStart[end];
    const size_t nChunks = (size_t(f1 - f0) + kChunkFibers - 1) / kChunkFibers;
    std::vector<Pieces> chunk(nChunks);
    parallelFor(0, nChunks, [&](size_t cb, size_t ce) {
        Scratch w;
        for (size_t c = cb; c < ce; ++c) {
            const uint32_t fa = f0 + uint32_t(c * kChunkFibers), fb = std::min<uint32_t>(f1, fa + uint32_t(kChunkFibers));
            for (uint32_t f = fa; f < fb; ++f) cutFibre(f, chunk[c], w);
        }
    }, 1);
    FiberSet uv;
    LitFibers ul;
    size_t nv = 0, np = 0, hn = 0;
    for (const Pieces& P : chunk) {
        nv += P.pos.size();
        np += P.start.size();
        hn += P.heights.size();
    }
    uv.positions.resize(nv);
    ul.color.resize(nv);
    ul.alpha.resize(nv);
    uv.fiberStart.reserve(np + 1);
    size_t at = 0;
    for (const Pieces& P : chunk) {
        for (uint32_t st : P.start) uv.fiberStart.push_back(uint32_t(at + st));
        for (size_t k = 0; k < P.pos.size(); ++k, ++at) {
            uv.positions[at] = P.pos[k];
            ul.color[at] = glm::vec3(P.rgba[k]);
            ul.alpha[at] = P.rgba[k].a;
        }
    }
    uv.fiberStart.push_back(uint32_t(nv));
    uv.color.assign(np, glm::vec3(0.0f));
    uv.layerStart = {0u, uint32_t(np)};
    uv.layerKind = {StrandKind::Undirected};
    uv.layerOpacity = {1.0f};
    ul.layerOpacity = {1.0f};
    uv.pitch = 1.0f;
    Shell sh;
    sh.firstLayer = first;
    sh.endLayer = end;
    sh.height = height(chunk, end, hn);
    sh.image = render(uv, ul, frame_, ps_, nullptr, 0, SIZE_MAX, "shells");
    if (relief_ && nv) sh.normal = reliefOf(chunk, uv, ul, nv);
    finishShell(sh.image, uint32_t(set_.shells.size()), s_);
    return sh;
}

ShellSet renderShells(const FiberSet& fibers, const LitFibers& baked, const MeshSurface& surface, const Model& model,
                      const ExportSettings& given) {
    // --shell-alpha auto on a sculpture is hashed: no one order of blended shells is right from every
    // view of a model (a beak's upper shells painted over the duck's eye beside it, issue 25: its eye
    // crop r 0.62 in blue blended, 0.91 hashed, docs/sculptures.md); a flat piece's, bottom to top, is.
    ExportSettings s = given;
    if (s.shellAlpha == ShellAlpha::Auto) s.shellAlpha = ShellAlpha::Hashed;
    ShellSet set;
    shellMaterial(set, baked, s);
    const LitFibers wool = s.material == MaterialKind::Lit ? woolColours(baked) : LitFibers();
    set.base = glm::vec4(0.0f);  // the core is the base
    set.offsetNormals.resize(model.positions.size());
    for (size_t v = 0; v < model.positions.size(); ++v) set.offsetNormals[v] = surface.offsetNormal(uint32_t(v));
    SculptureShells shells(fibers, s.material == MaterialKind::Lit ? wool : baked, surface, model, s, set);
    for (const auto& [first, end] : shellGroups(fibers.layerCount(), s.shells)) set.shells.push_back(shells.shell(first, end));
    return set;
}

double uvOverlap(const Model& m) {
    if (m.uvs.size() != m.positions.size()) return 0.0;
    constexpr int G = 256;
    std::vector<uint16_t> count(size_t(G) * G, 0);
    for (const glm::uvec3& t : m.triangles) {
        // Wrapped into the unit square by the triangle's first corner's tile (repeat); a triangle reaching
        // past the square's edge is counted where it lies, its part beyond ignored.
        glm::vec2 q[3] = {m.uvs[t.x], m.uvs[t.y], m.uvs[t.z]};
        const glm::vec2 tile = glm::floor(q[0]);
        for (glm::vec2& p : q) p = (p - tile) * float(G);
        const float area = (q[1].x - q[0].x) * (q[2].y - q[0].y) - (q[1].y - q[0].y) * (q[2].x - q[0].x);
        if (!(std::fabs(area) > 1e-9f)) continue;
        const int x0 = std::max(0, int(std::floor(std::min({q[0].x, q[1].x, q[2].x})))), x1 = std::min(G - 1, int(std::ceil(std::max({q[0].x, q[1].x, q[2].x}))));
        const int y0 = std::max(0, int(std::floor(std::min({q[0].y, q[1].y, q[2].y})))), y1 = std::min(G - 1, int(std::ceil(std::max({q[0].y, q[1].y, q[2].y}))));
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                const glm::vec2 p(float(x) + 0.5f, float(y) + 0.5f);
                float w[3];
                for (int k = 0; k < 3; ++k) {
                    const glm::vec2 a = q[(k + 1) % 3], b = q[(k + 2) % 3];
                    w[k] = ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)) / area;
                }
                if (w[0] >= 0.0f && w[1] >= 0.0f && w[2] >= 0.0f) {
                    uint16_t& c = count[size_t(y) * G + x];
                    if (c < 0xffff) ++c;
                }
            }
    }
    size_t covered = 0, shared = 0;
    for (uint16_t c : count) {
        covered += c > 0;
        shared += c > 1;
    }
    return covered ? double(shared) / double(covered) : 0.0;
}

}  // namespace felt
