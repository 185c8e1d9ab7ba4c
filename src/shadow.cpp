// Self-shadowing: a light-aligned voxel grid of fiber density, swept into transmittance along the light
// (Bertails et al. 2005; paper Section 3, Eq. 1).
//
// Eq. 1 as printed, T_ijk = sum_m exp(-d_mjk f ds), is a typo: a sum of exponentials is not a
// transmittance (it grows with depth and exceeds 1). Beer-Lambert along the row gives the product of the
// per-cell factors, i.e. the exponential of the sum:
//     T_ijk = exp(-f ds sum_{m = m_min}^{k} d_mij)            (Eq. 1, corrected)
// Cell values are taken at cell centres, so the light reaching cell k has crossed the cells before it and
// half of cell k itself: the sum counts d_k with weight 1/2. With that, a uniform slab of density rho gives
// exactly exp(-f rho depth) at every cell centre, whatever the light's angle (tests/shadow_test.cpp).
//
// Density: each segment deposits its length with trilinear weights. Segments longer than 3/4 cell are
// integrated exactly against the trilinear kernel (cut at the dual-cell planes, Simpson per piece); runs
// of shorter ones (the felt's own, ~0.35 cell) go in as one sample per run at the run's centroid. Either
// way a fiber deposits its whole length, however many vertices it has.
#include "felt.h"

#include "shadow_lookup.h"

#include <algorithm>
#include <atomic>
#include <climits>
#include <cmath>
#include <cstdio>

namespace felt {

namespace {

using detail::LatticeMap;

// Light frame: axisW along the light's travel, axisV a reference axis made orthogonal to it, axisU = V x W.
void setFrame(ShadowGrid& g, glm::vec3 lightDir, glm::vec3 ref) {
    const glm::vec3 w = -glm::normalize(lightDir);
    const glm::vec3 v = glm::normalize(ref - glm::dot(ref, w) * w);
    g.axisW = w;
    g.axisV = v;
    g.axisU = glm::cross(v, w);  // right-handed: U x V = W
}

glm::vec3 fallbackReference(glm::vec3 lightDir) {
    return std::fabs(glm::normalize(lightDir).z) > 0.999f ? glm::vec3(0, 1, 0) : glm::vec3(0, 0, 1);
}

// A core cell's optical depth: T falls by e^-8 through one full cell, so the body is opaque.
constexpr float kCoreDepth = 8.0f;
// The core is voxelised one cell inside its surface (a shadow bias: the felt's lowest layers lie on the
// surface and must not sample the body's own darkness), and an open mesh as a layer this many cells thick
// under the surface.
constexpr float kCoreBias = 1.0f, kOpenLayer = 2.0f;

// Beyond these the lattice is not built (its row tables alone would not fit in memory); the run's memory
// estimate refuses such grids up front, with the option to change.
constexpr double kMaxCellsPerAxis = double(1 << 24), kMaxCells = 68719476736.0;  // 2^36

// What one pass over the fibers learns for the band partition: each fiber's world y (image row direction)
// at its first vertex, and how far its vertices reach from it in y. Max reductions: independent of the
// schedule.
struct RowScan {
    BigArray<float> fiberY;                 // per fiber: world y of its first vertex
    float reachDown = 0.0f, reachUp = 0.0f; // max over fibers of yFirst - ymin, ymax - yFirst (metres)
    bool outside = false;                   // a vertex lies outside the bounds the lattice was built from
};

void atomicMax(std::atomic<float>& a, float v) {
    float cur = a.load(std::memory_order_relaxed);
    while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {}
}

RowScan scanRows(const FiberSet& fibers, glm::vec3 lo, glm::vec3 hi) {
    const size_t nf = fibers.fiberCount();
    std::atomic<float> reachDown{0.0f}, reachUp{0.0f};
    std::atomic<bool> outside{false};
    RowScan out;
    out.fiberY.resize(nf);
    const glm::vec3* P = fibers.positions.data();
    parallelFor(0, nf, [&](size_t b, size_t e) {
        float down = 0.0f, up = 0.0f;
        bool out_ = false;
        for (size_t f = b; f < e; ++f) {
            const uint32_t v0 = fibers.fiberStart[f], v1 = fibers.fiberStart[f + 1];
            if (v0 == v1) { out.fiberY[f] = lo.y; continue; }
            float ymin = INFINITY, ymax = -INFINITY;
            for (uint32_t k = v0; k < v1; ++k) {
                const glm::vec3 p = P[k];
                out_ |= !(p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z);
                ymin = std::min(ymin, p.y);
                ymax = std::max(ymax, p.y);
            }
            if (out_) break;
            out.fiberY[f] = P[v0].y;
            down = std::max(down, P[v0].y - ymin);
            up = std::max(up, ymax - P[v0].y);
        }
        if (out_) { outside = true; return; }
        atomicMax(reachDown, down);
        atomicMax(reachUp, up);
    }, 2048);
    out.outside = outside;
    out.reachDown = reachDown;
    out.reachUp = reachUp;
    return out;
}

// Per row j the lattice window of K that the splat can touch: row j receives samples with lattice
// coordinate y in (j - 1, j + 1), and a sample at K touches K and K + 1. Over the fiber bounds box, the
// K range of {y in [j - 1, j + 1]} is a small linear programme: its extremes lie at box corners inside the
// band or where box edges cross the band's two planes. Conservative, exact for the felt's slab, and it
// needs no pass over the vertices.
struct RowWindows { std::vector<int> lo; int depth = 0; };  // per row j: lattice K of its first cell; cells per column

RowWindows rowWindows(const ShadowGrid& g, glm::vec3 lo, glm::vec3 hi) {
    const LatticeMap m(g);
    glm::vec3 corner[8];
    for (int c = 0; c < 8; ++c) corner[c] = m(glm::vec3((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z));
    const int ny = g.dims.y;
    std::vector<int> kmin(size_t(std::max(ny, 0)), INT_MAX), kmax(size_t(std::max(ny, 0)), INT_MIN);
    for (int j = 0; j < ny; ++j) {
        const float y0 = float(j + g.offset.y) - 1.0f, y1 = float(j + g.offset.y) + 1.0f;  // the whole lattice's row
        float zlo = INFINITY, zhi = -INFINITY;
        auto take = [&](float z) { zlo = std::min(zlo, z); zhi = std::max(zhi, z); };
        for (int c = 0; c < 8; ++c)
            if (corner[c].y >= y0 && corner[c].y <= y1) take(corner[c].z);
        for (int a = 0; a < 8; ++a)
            for (int bit = 1; bit < 8; bit <<= 1) {
                if (a & bit) continue;  // each of the 12 edges once: a -> a | bit
                const glm::vec3 p = corner[a], q = corner[a | bit];
                for (float y : {y0, y1}) {
                    if ((p.y - y) * (q.y - y) > 0.0f || p.y == q.y) continue;
                    take(p.z + (q.z - p.z) * ((y - p.y) / (q.y - p.y)));
                }
            }
        if (zlo > zhi) continue;
        // A little slack for rounding in the lattice map.
        kmin[j] = int(std::floor(zlo - 1e-3f));
        kmax[j] = int(std::floor(zhi + 1e-3f)) + 1;
    }
    // Each row's window: the touchable cells plus one empty cell before (T = 1 there) and after (T of the
    // whole column), so clamping K at lookup is exact. Every column of the row, and every row, stores the
    // same number of cells (the deepest row's).
    int depth = 1;
    RowWindows w;
    w.lo.assign(size_t(std::max(ny, 0)), 0);
    for (int j = 0; j < ny; ++j) {
        if (kmin[j] > kmax[j]) { w.lo[j] = j > 0 ? w.lo[j - 1] : 0; continue; }  // empty: T = 1
        depth = std::max(depth, kmax[j] - kmin[j] + 1);
        w.lo[j] = kmin[j] - 1;
    }
    w.depth = depth + 2;
    return w;
}

// The row windows as the grid's columns: every column of row j stores cells lo[j] .. lo[j] + depth - 1.
void setRowColumns(ShadowGrid& g, const RowWindows& w) {
    const int nx = g.dims.x, ny = g.dims.y;
    g.dims.z = w.depth;
    g.columns.resize(size_t(nx) * size_t(std::max(ny, 0)));
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
            const size_t c = g.column(i, j);
            g.columns[c] = {int64_t(c) * w.depth - w.lo[j], w.lo[j], w.lo[j] + w.depth - 1};
        }
}

// The cells the windows hold.
size_t windowCells(const ShadowGrid& g) {
    return g.columns.empty() ? 0 : size_t(g.columns.back().base + g.columns.back().hi + 1);
}

// Runs of segments spanning less than this (cells, per axis) are deposited as one centroid sample;
// longer segments exactly.
constexpr float kShort = 0.75f;

// The splat's write side: trilinear deposits into the column windows of g.density (lattice coordinates).
// A flat piece's windows hold every deposit by construction (unchecked). A sculpture's end where its core
// makes the column opaque: deposits past a window are dropped (checked), since nothing there is lit.
struct Splatter {
    LatticeMap m;
    float* D;
    const ShadowGrid::Column* col;
    int nx, ny;
    int ox, oy;  // a tile's offset in the whole lattice: subtracted from whole cell numbers, never from coordinates
    float invVoxel2;
    bool checked;

    Splatter(ShadowGrid& g, bool check)
        : m(g), D(g.density.data()), col(g.columns.data()), nx(g.dims.x), ny(g.dims.y), ox(g.offset.x), oy(g.offset.y),
          invVoxel2(1.0f / (g.voxel * g.voxel)), checked(check) {}

    float* at(size_t c, int K) const { return D + col[c].base + K; }
    void deposit(size_t c, int K, float w) const {
        if (K >= col[c].lo && K <= col[c].hi) D[col[c].base + K] += w;
    }

    // The cache lines point(q) will write (a hint: prefetching never faults).
    void prefetch(glm::vec3 q) const {
        const size_t c0 = size_t(int(q.x) - ox) + size_t(nx) * size_t(int(q.y) - oy);
        const int K = int(q.z);
        __builtin_prefetch(D + col[c0].base + K, 1);
        __builtin_prefetch(D + col[c0 + 1].base + K, 1);
        __builtin_prefetch(D + col[c0 + nx].base + K, 1);
        __builtin_prefetch(D + col[c0 + nx + 1].base + K, 1);
    }

    // Trilinear deposit of weight w at lattice point q, unclamped: q must lie within the bounds the
    // windows came from (the hot path: millions of samples at the paper's size).
    void point(glm::vec3 q, float w) const {
        const int i = int(q.x), j = int(q.y), K = int(q.z);  // all >= 1: int() is floor
        const float fx = q.x - float(i), fy = q.y - float(j), fz = q.z - float(K);
        const float w00 = w * (1 - fy) * (1 - fz), w01 = w * (1 - fy) * fz;
        const float w10 = w * fy * (1 - fz), w11 = w * fy * fz;
        const size_t c0 = size_t(i - ox) + size_t(nx) * size_t(j - oy), c1 = c0 + size_t(nx);
        if (checked) {
            deposit(c0, K, w00 * (1 - fx)); deposit(c0 + 1, K, w00 * fx); deposit(c0, K + 1, w01 * (1 - fx)); deposit(c0 + 1, K + 1, w01 * fx);
            deposit(c1, K, w10 * (1 - fx)); deposit(c1 + 1, K, w10 * fx); deposit(c1, K + 1, w11 * (1 - fx)); deposit(c1 + 1, K + 1, w11 * fx);
            return;
        }
        float* a0 = at(c0, K);
        float* a1 = at(c0 + 1, K);
        float* b0 = at(c1, K);
        float* b1 = at(c1 + 1, K);
        a0[0] += w00 * (1 - fx);
        a1[0] += w00 * fx;
        a0[1] += w01 * (1 - fx);
        a1[1] += w01 * fx;
        b0[0] += w10 * (1 - fx);
        b1[0] += w10 * fx;
        b0[1] += w11 * (1 - fx);
        b1[1] += w11 * fx;
    }

    // One straight piece [p0, p1] of a segment inside one dual cell (between 8 cell centres): there each
    // trilinear weight is a product of three linear functions of the arc length, a cubic, so Simpson's
    // rule integrates it exactly. lo / hi: the segment's box (clamps the midpoint against rounding).
    void piece(glm::vec3 p0, glm::vec3 p1, glm::vec3 lo, glm::vec3 hi, float w) const {
        const glm::vec3 mid = glm::clamp(0.5f * (p0 + p1), lo, hi);
        const int i = int(mid.x), j = int(mid.y), K = int(mid.z);  // all >= 1.5: int() is floor
        const glm::vec3 base = glm::vec3(float(i), float(j), float(K));
        float W[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        auto add = [&](glm::vec3 q, float sw) {
            const glm::vec3 f = glm::clamp(q - base, glm::vec3(0.0f), glm::vec3(1.0f));
            const float y0z0 = sw * (1 - f.y) * (1 - f.z), y1z0 = sw * f.y * (1 - f.z);
            const float y0z1 = sw * (1 - f.y) * f.z, y1z1 = sw * f.y * f.z;
            W[0] += y0z0 * (1 - f.x); W[1] += y0z0 * f.x;
            W[2] += y0z1 * (1 - f.x); W[3] += y0z1 * f.x;
            W[4] += y1z0 * (1 - f.x); W[5] += y1z0 * f.x;
            W[6] += y1z1 * (1 - f.x); W[7] += y1z1 * f.x;
        };
        add(p0, w * (1.0f / 6.0f));
        add(mid, w * (4.0f / 6.0f));
        add(p1, w * (1.0f / 6.0f));
        for (int r = 0; r < 2; ++r) {
            // The clamps never bind for fibers inside the bounds the windows came from; they only keep a
            // wrong caller in memory.
            const int ii = std::min(i - ox, nx - 2), jj = std::min(j - oy + r, ny - 1);
            const size_t c = size_t(ii) + size_t(nx) * size_t(jj);
            if (checked) {
                deposit(c, K, W[4 * r + 0]); deposit(c + 1, K, W[4 * r + 1]); deposit(c, K + 1, W[4 * r + 2]); deposit(c + 1, K + 1, W[4 * r + 3]);
                continue;
            }
            const int kk = std::clamp(K, col[c].lo, col[c].hi - 1);
            float* a0 = at(c, kk);
            float* a1 = at(c + 1, kk);
            a0[0] += W[4 * r + 0];
            a1[0] += W[4 * r + 1];
            a0[1] += W[4 * r + 2];
            a1[1] += W[4 * r + 3];
        }
    }

    // A segment a -> c (lattice coordinates, len cells long) deposited exactly against the trilinear
    // kernel: walk the dual cells it crosses (3D DDA over the integer planes through cell centres), one
    // exact piece per cell. No aliasing for fibers aligned with the grid, and a fiber deposits the same
    // field whether it is cut into 1 segment or 100. Out of line: rare in the felt (segments ~0.35 cell).
    [[gnu::noinline]] void exactSegment(glm::vec3 a, glm::vec3 c, float len, glm::vec3 lo, glm::vec3 hi) const {
        // Length in metres over a cell volume, lenCells * voxel / voxel^3 per unit t.
        const float w = len * invVoxel2;
        const glm::vec3 d = c - a;
        float tNext[3], tStep[3];
        for (int ax = 0; ax < 3; ++ax) {
            if (d[ax] > 0.0f) {
                tStep[ax] = 1.0f / d[ax];
                tNext[ax] = (std::floor(a[ax]) + 1.0f - a[ax]) * tStep[ax];
            } else if (d[ax] < 0.0f) {
                tStep[ax] = -1.0f / d[ax];
                tNext[ax] = (a[ax] - std::floor(a[ax])) * tStep[ax];
            } else {
                tStep[ax] = INFINITY;
                tNext[ax] = INFINITY;
            }
        }
        float t0 = 0.0f;
        glm::vec3 p0 = a;
        for (;;) {
            const int ax = tNext[0] < tNext[1] ? (tNext[0] < tNext[2] ? 0 : 2) : (tNext[1] < tNext[2] ? 1 : 2);
            const float t1 = std::min(tNext[ax], 1.0f);
            if (t1 > t0) {
                const glm::vec3 p1 = t1 < 1.0f ? a + d * t1 : c;
                piece(p0, p1, lo, hi, w * (t1 - t0));
                p0 = p1;
                t0 = t1;
            }
            if (t1 >= 1.0f) break;
            tNext[ax] += tStep[ax];
        }
    }
};

// The splat, deterministic at any thread count. Fibers are cut into bands of world y (a stable counting
// sort, so a band keeps fiber order: one sequential run of the fiber array per layer, and a few rows of
// cells that stay in cache), tall enough that no cell is reachable from two bands of the same parity;
// even bands run in parallel, then odd bands. Each cell therefore receives its additions in one fixed
// order (band, then fiber index, then position along the fiber): the same float sums on 1 thread or 64.
void splatDensity(const FiberSet& fibers, ShadowGrid& g, const RowScan& scan, bool checked, const PieceBounds* piece = nullptr) {
    const size_t cells = windowCells(g);
    g.density.resize(cells);
    // Zeroed by one thread, which is also the first touch of the fresh pages (with 4 KB pages, faults
    // from two threads at once can be several times slower, felt_touch shows it; with huge pages a
    // parallel fill measures the same).
    float* D = g.density.data();
    std::fill(D, D + cells, 0.0f);

    // Bands of world y (the image's rows), so that a band's fibers are runs of the fiber array (one per
    // layer, read in order). A fiber whose first vertex has world y = y0 has its points within
    // [y0 - reachDown, y0 + reachUp], and a point touches only cells whose centres lie within
    // voxel * (|U.y| + |V.y| + |W.y|) of it in y. Bands b and b + 2 then touch disjoint cells when the
    // band height exceeds reachDown + reachUp + 2 * that (1% margin for rounding in the lattice map).
    const size_t nf = fibers.fiberCount();
    const float spread = g.voxel * (std::fabs(g.axisU.y) + std::fabs(g.axisV.y) + std::fabs(g.axisW.y));
    // A tile's bands are the whole piece's (PieceBounds): the same partition, so every cell's deposits
    // come in the same order.
    const float reachDown = piece ? piece->reachDown : scan.reachDown, reachUp = piece ? piece->reachUp : scan.reachUp;
    const float bandH = (reachDown + reachUp + 2.0f * spread) * 1.01f + 1e-9f;
    float ylo = INFINITY, yhi = -INFINITY;
    for (size_t f = 0; f < nf; ++f) {
        ylo = std::min(ylo, scan.fiberY[f]);
        yhi = std::max(yhi, scan.fiberY[f]);
    }
    if (piece) ylo = std::min(ylo, piece->firstY);
    const int nb = nf ? std::min(int((yhi - ylo) / bandH) + 1, 1 << 20) : 0;
    BigArray<uint32_t> bandOf(nf);
    parallelFor(0, nf, [&](size_t b, size_t e) {
        for (size_t f = b; f < e; ++f) bandOf[f] = uint32_t(std::min(int((scan.fiberY[f] - ylo) / bandH), nb - 1));
    }, 8192);
    std::vector<uint32_t> start(size_t(nb) + 1, 0);
    for (size_t f = 0; f < nf; ++f) ++start[bandOf[f] + 1];
    for (int b = 0; b < nb; ++b) start[b + 1] += start[b];
    g.fiberOrder.resize(nf);
    {
        std::vector<uint32_t> fill(start.begin(), start.end() - 1);
        for (size_t f = 0; f < nf; ++f) g.fiberOrder[fill[bandOf[f]]++] = uint32_t(f);
    }
    const uint32_t* order = g.fiberOrder.data();

    const Splatter sp(g, checked);
    const glm::vec3* P = fibers.positions.data();
    const uint32_t* fs = fibers.fiberStart.data();
    // Runs of short segments (the felt's own are ~0.35 cell at the default voxel) are deposited as one
    // sample per run, at most kShort cells across per axis: the run's whole length at its length-weighted
    // centroid. Mass and first moment are exact; what differs from the exact integral is second order in
    // a run's extent (< 0.75 cell), small beside the trilinear kernel's own spread. The centroid of points
    // lies in their box, clamped against rounding.
    //
    // Two passes per batch of runs: the walk along the fibers decides where runs end without branching
    // on it (a run ends after one, two or three segments, which no branch predictor guesses), queueing
    // the finished runs; the queue is then deposited in order. Same deposits, same order as one pass.
    using simd::f4;
    struct Run { f4 moment, lo, hi; };  // moment: lanes x, y, z the first moment, w the run's length
    constexpr int kQueue = 256;
    const f4 shortV = simd::splat(kShort);
    auto splatBand = [&](int band) {
        Run queue[kQueue];
        int n = 0;
        glm::vec3 at[kQueue];
        auto drain = [&] {
            // The clamped centroids first, so that each deposit's cells can be fetched a few runs ahead:
            // the deposits were the stage's superlinear part (at a 1024 x 1024 input 25x the perf samples
            // of a 256 x 256 one, for 16x the deposits; the walk 16x). Same deposits, same order, same
            // bits; the stage 8% faster at 1024 (median of 6 interleaved runs 1.83 s against 2.00).
            for (int r = 0; r < n; ++r) {
                const Run& q = queue[r];
                at[r] = simd::xyz(simd::min(simd::max(q.moment / q.moment[3], q.lo), q.hi));
            }
            constexpr int kAhead = 8;
            for (int r = 0; r < std::min(n, kAhead); ++r) sp.prefetch(at[r]);
            for (int r = 0; r < n; ++r) {
                if (r + kAhead < n) sp.prefetch(at[r + kAhead]);
                sp.point(at[r], queue[r].moment[3] * sp.invVoxel2);
            }
            n = 0;
        };
        for (uint32_t o = start[band]; o < start[band + 1]; ++o) {
            const uint32_t f = order[o];
            const uint32_t v0 = fs[f], v1 = fs[f + 1];
            if (v1 - v0 < 2) continue;
            f4 a = sp.m(simd::load3(P[v0]));
            f4 run = simd::splat(0.0f), runLo = a, runHi = a;
            for (uint32_t v = v0 + 1; v < v1; ++v) {
                const f4 c = sp.m(simd::load3(P[v]));
                const f4 d = c - a, dd = d * d;
                const float len = std::sqrt((dd[0] + dd[1]) + dd[2]);  // cells: the lattice map is a rotation / voxel
                f4 h = len * (0.5f * (a + c));                          // the segment's first moment, and
                h[3] = len;                                             // its length
                const f4 rlo = simd::min(runLo, c), rhi = simd::max(runHi, c);
                const f4 slo = simd::min(a, c), shi = simd::max(a, c);
                const bool extend = simd::all3(rhi - rlo < shortV), isShort = simd::all3(shi - slo < shortV);
                // The open run ends here unless this segment extends it: queued (kept only if non-empty).
                queue[n] = Run{run, runLo, runHi};
                n += int(!extend & (run[3] > 0.0f));
                if (!extend & !isShort) [[unlikely]] {
                    // Long: exactly, after the runs before it (deposit order fixed), and no run open after it.
                    drain();
                    sp.exactSegment(simd::xyz(a), simd::xyz(c), len, simd::xyz(slo), simd::xyz(shi));
                    run = simd::splat(0.0f);
                    runLo = runHi = c;
                } else {
                    run = (extend ? 1.0f : 0.0f) * run + h;  // extend the run, or start a new one here
                    runLo = simd::select(extend, rlo, slo);
                    runHi = simd::select(extend, rhi, shi);
                }
                a = c;
                if (n == kQueue) drain();
            }
            queue[n] = Run{run, runLo, runHi};
            n += int(run[3] > 0.0f);
            if (n == kQueue) drain();
        }
        drain();
    };
    for (int parity = 0; parity < 2; ++parity) {
        const int count = (nb - parity + 1) / 2;
        parallelFor(0, size_t(std::max(count, 0)), [&](size_t b, size_t e) {
            for (size_t t = b; t < e; ++t) splatBand(int(2 * t) + parity);
        }, 1);
    }
}

// Lateral lattice (i, j) and the global K range from world-space bounds; two empty cells of margin on each
// side, so the trilinear footprint of any fiber point stays one cell inside the border. False when the
// lattice would be absurdly large (see kMaxCells).
bool setLattice(ShadowGrid& g, glm::vec3 lo, glm::vec3 hi) {
    glm::vec3 fmin(INFINITY), fmax(-INFINITY);
    for (int c = 0; c < 8; ++c) {
        const glm::vec3 p((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z);
        const glm::vec3 q(glm::dot(p, g.axisU), glm::dot(p, g.axisV), glm::dot(p, g.axisW));
        fmin = glm::min(fmin, q);
        fmax = glm::max(fmax, q);
    }
    const double ext[3] = {double(fmax.x - fmin.x) / g.voxel, double(fmax.y - fmin.y) / g.voxel,
                           double(fmax.z - fmin.z) / g.voxel};
    const double nx = std::ceil(ext[0]) + 4, ny = std::ceil(ext[1]) + 4, nk = std::ceil(ext[2]) + 4;
    // Even the thinnest possible window (3 cells) must fit.
    if (!(nx <= kMaxCellsPerAxis && ny <= kMaxCellsPerAxis && nk <= kMaxCellsPerAxis && nx * ny * 3.0 <= kMaxCells))
        return false;
    g.dims = glm::ivec3(int(nx), int(ny), 0);
    const glm::vec3 o = fmin - 2.0f * g.voxel;
    g.origin = o.x * g.axisU + o.y * g.axisV + o.z * g.axisW;
    return true;
}

// The frame is the light's; of its reference axes (world z, y, x, in that order of preference, unless
// within 2.6 degrees of the light) the one whose lattice over [lo, hi] has the fewest cells. For a flat
// piece that is its normal: along a light column's row j the felt's depth then does not change with i,
// which keeps each row's window of non-empty cells short. Returns the cells (infinity: none fits).
double chooseFrame(ShadowGrid& g, glm::vec3 lo, glm::vec3 hi, glm::vec3 lightDir, RowWindows* windows = nullptr) {
    const glm::vec3 w = -glm::normalize(lightDir);
    double best = INFINITY;
    ShadowGrid b = g;
    RowWindows bw;
    for (glm::vec3 ref : {glm::vec3(0, 0, 1), glm::vec3(0, 1, 0), glm::vec3(1, 0, 0)}) {
        if (std::fabs(glm::dot(ref, w)) > 0.999f) continue;
        ShadowGrid c = g;
        setFrame(c, lightDir, ref);
        if (!setLattice(c, lo, hi)) continue;
        RowWindows cw = rowWindows(c, lo, hi);
        const double cells = double(c.dims.x) * double(c.dims.y) * double(cw.depth);
        if (cells < best) {
            best = cells;
            b = std::move(c);
            bw = std::move(cw);
        }
    }
    g = std::move(b);
    if (!(best < INFINITY)) setFrame(g, lightDir, fallbackReference(lightDir));
    if (windows) *windows = std::move(bw);
    return best;
}

// The core's cells: for each light column, where it enters and leaves the model. Each triangle, projected
// along the light onto the lattice's (i, j) plane, meets the columns whose centres it covers at a lattice
// depth K; a face toward the light is an entry, a face away an exit. Per column the hits sorted by depth
// pair up into inside intervals (nested bodies count up and down); an entry without its exit, or an exit
// without its entry (an open mesh), marks a layer kOpenLayer cells thick under the surface. Each interval
// is shrunk by kCoreBias at both ends.
struct CoreSpan { int i; float k0, k1; };            // column (i, j): lattice depths [k0, k1] inside the core
using CoreRows = std::vector<std::vector<CoreSpan>>;  // per row j, by column then depth

CoreRows coreSpans(const ShadowGrid& g, const Model& m) {
    const int nx = g.dims.x, ny = g.dims.y;
    const LatticeMap map(g);
    const size_t nt = m.triangles.size();
    std::vector<glm::vec3> q(m.positions.size());
    parallelFor(0, q.size(), [&](size_t b, size_t e) {
        for (size_t v = b; v < e; ++v) q[v] = map(m.positions[v]);
    }, 4096);
    // Triangles binned to the rows j whose column centres they can cover (a counting sort: row lists in
    // triangle order, so the hits do not depend on the schedule).
    std::vector<uint32_t> start(size_t(ny) + 1, 0);
    auto rowsOf = [&](size_t t, int& j0, int& j1) {
        const glm::uvec3 tri = m.triangles[t];
        const float lo = std::min({q[tri.x].y, q[tri.y].y, q[tri.z].y}), hi = std::max({q[tri.x].y, q[tri.y].y, q[tri.z].y});
        j0 = std::max(0, int(std::ceil(lo)));
        j1 = std::min(ny - 1, int(std::floor(hi)));
    };
    for (size_t t = 0; t < nt; ++t) {
        int j0, j1;
        rowsOf(t, j0, j1);
        for (int j = j0; j <= j1; ++j) ++start[size_t(j) + 1];
    }
    for (int j = 0; j < ny; ++j) start[size_t(j) + 1] += start[size_t(j)];
    std::vector<uint32_t> list(start[size_t(ny)]);
    {
        std::vector<uint32_t> fill(start.begin(), start.end() - 1);
        for (size_t t = 0; t < nt; ++t) {
            int j0, j1;
            rowsOf(t, j0, j1);
            for (int j = j0; j <= j1; ++j) list[fill[size_t(j)]++] = uint32_t(t);
        }
    }
    CoreRows rows(size_t(std::max(ny, 0)));
    parallelFor(0, size_t(ny), [&](size_t b, size_t e) {
        struct Hit { int i; float K; int enter; };
        std::vector<Hit> hits;
        for (size_t jj = b; jj < e; ++jj) {
            const float fy = float(jj);
            hits.clear();
            for (uint32_t k = start[jj]; k < start[jj + 1]; ++k) {
                const glm::uvec3 tri = m.triangles[list[k]];
                const glm::vec3 a = q[tri.x], bb = q[tri.y], c = q[tri.z];
                // Facing, in the lattice (the map is a rotation and a scale): the light travels along +K.
                const float nK = (bb.x - a.x) * (c.y - a.y) - (bb.y - a.y) * (c.x - a.x);
                if (nK == 0.0f) continue;  // seen edge-on by the light
                const int enter = nK < 0.0f ? 1 : -1;
                const float i0f = std::min({a.x, bb.x, c.x}), i1f = std::max({a.x, bb.x, c.x});
                for (int i = std::max(0, int(std::ceil(i0f))); i <= std::min(nx - 1, int(std::floor(i1f))); ++i) {
                    // Barycentrics of (i, j) in the projected triangle, strictly inside: a column exactly
                    // through an edge (which float lattice coordinates make rare) meets neither triangle,
                    // never both.
                    const float fx = float(i);
                    const float w0 = (bb.x - fx) * (c.y - fy) - (bb.y - fy) * (c.x - fx);
                    const float w1 = (c.x - fx) * (a.y - fy) - (c.y - fy) * (a.x - fx);
                    const float w2 = (a.x - fx) * (bb.y - fy) - (a.y - fy) * (bb.x - fx);
                    const bool inside = nK > 0.0f ? (w0 > 0.0f && w1 > 0.0f && w2 > 0.0f) : (w0 < 0.0f && w1 < 0.0f && w2 < 0.0f);
                    if (!inside) continue;
                    hits.push_back({i, (w0 * a.z + w1 * bb.z + w2 * c.z) / nK, enter});
                }
            }
            std::sort(hits.begin(), hits.end(), [](const Hit& x, const Hit& y) {
                return x.i != y.i ? x.i < y.i : x.K != y.K ? x.K < y.K : x.enter > y.enter;
            });
            std::vector<CoreSpan>& out = rows[jj];
            auto span = [&](int i, float k0, float k1) { if (k1 > k0) out.push_back({i, k0, k1}); };
            for (size_t h = 0; h < hits.size();) {
                size_t h1 = h;
                while (h1 < hits.size() && hits[h1].i == hits[h].i) ++h1;
                const int i = hits[h].i;
                int depth = 0;
                float open = 0.0f;
                for (size_t x = h; x < h1; ++x) {
                    if (hits[x].enter > 0) {
                        if (depth++ == 0) open = hits[x].K;
                    } else if (depth > 0) {
                        if (--depth == 0) {
                            const float bias = std::min(kCoreBias, 0.25f * (hits[x].K - open));
                            span(i, open + bias, hits[x].K - bias);
                        }
                    } else {
                        span(i, hits[x].K - kOpenLayer - kCoreBias, hits[x].K - kCoreBias);  // an exit with no entry
                    }
                }
                if (depth > 0) span(i, open + kCoreBias, open + kCoreBias + kOpenLayer);  // an entry with no exit
                h = h1;
            }
            std::sort(out.begin(), out.end(), [](const CoreSpan& x, const CoreSpan& y) { return x.i != y.i ? x.i < y.i : x.k0 < y.k0; });
        }
    }, 4);
    return rows;
}

// The core's spans into g.solid, within the columns' windows.
void markCore(ShadowGrid& g, const CoreRows& rows) {
    g.solid.resize(g.density.size());
    std::fill(g.solid.begin(), g.solid.end(), uint8_t(0));
    uint8_t* S = g.solid.data();
    parallelFor(0, rows.size(), [&](size_t b, size_t e) {
        for (size_t j = b; j < e; ++j)
            for (const CoreSpan& sp : rows[j]) {
                const ShadowGrid::Column& col = g.columns[g.column(sp.i, int(j))];
                for (int K = std::max(col.lo, int(std::floor(sp.k0 + 0.5f))); K <= std::min(col.hi, int(std::floor(sp.k1 + 0.5f))); ++K) {
                    const float cover = std::min(sp.k1, float(K) + 0.5f) - std::max(sp.k0, float(K) - 0.5f);
                    if (cover <= 0.0f) continue;
                    uint8_t& cell = S[col.base + K];
                    cell = uint8_t(std::min(255, int(cell) + int(std::lround(cover * 255.0f))));
                }
            }
    }, 4);
}

// A sculpture's windows, column by column: from the first cell its fibres or its core reach to the last
// fibre deposit, or, where the core is in the way, to the cell where the core's optical depth has made
// the column opaque (e^-16: nothing after it is lit). One empty cell before and after.
void setColumnWindows(ShadowGrid& g, const FiberSet& fibers, const CoreRows& core) {
    const int nx = g.dims.x, ny = g.dims.y;
    const size_t nc = size_t(nx) * size_t(ny);
    std::vector<std::atomic<int>> kmin(nc), kmax(nc);
    for (size_t c = 0; c < nc; ++c) {
        kmin[c].store(INT_MAX, std::memory_order_relaxed);
        kmax[c].store(INT_MIN, std::memory_order_relaxed);
    }
    auto lower = [](std::atomic<int>& a, int v) { int cur = a.load(std::memory_order_relaxed); while (v < cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {} };
    auto raise = [](std::atomic<int>& a, int v) { int cur = a.load(std::memory_order_relaxed); while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {} };
    const LatticeMap map(g);
    const glm::vec3* P = fibers.positions.data();
    // Every fibre's lattice box: its deposits (trilinear, at points inside the box) touch the columns
    // and the K range of the box grown by one cell.
    parallelFor(0, fibers.fiberCount(), [&](size_t b, size_t e) {
        for (size_t f = b; f < e; ++f) {
            glm::vec3 lo(INFINITY), hi(-INFINITY);
            for (uint32_t v = fibers.fiberStart[f]; v < fibers.fiberStart[f + 1]; ++v) {
                const glm::vec3 q = map(P[v]);
                lo = glm::min(lo, q);
                hi = glm::max(hi, q);
            }
            if (!(lo.x <= hi.x)) continue;
            const int i0 = std::max(0, int(std::floor(lo.x))), i1 = std::min(nx - 1, int(std::floor(hi.x)) + 1);
            const int j0 = std::max(0, int(std::floor(lo.y))), j1 = std::min(ny - 1, int(std::floor(hi.y)) + 1);
            const int k0 = int(std::floor(lo.z)), k1 = int(std::floor(hi.z)) + 1;
            for (int j = j0; j <= j1; ++j)
                for (int i = i0; i <= i1; ++i) {
                    lower(kmin[g.column(i, j)], k0);
                    raise(kmax[g.column(i, j)], k1);
                }
        }
    }, 256);
    constexpr float kOpaque = 16.0f;  // optical depth after which a column is dark
    g.columns.resize(nc);
    int64_t at = 0;
    int depth = 0;
    std::vector<int> coreLo(nc, INT_MAX), coreEnd(nc, INT_MAX);
    for (size_t j = 0; j < core.size(); ++j) {
        float tau = 0.0f;
        int last = -1;
        for (const CoreSpan& sp : core[j]) {
            const size_t c = g.column(sp.i, int(j));
            if (sp.i != last) { tau = 0.0f; last = sp.i; }
            coreLo[c] = std::min(coreLo[c], int(std::floor(sp.k0 + 0.5f)));
            if (coreEnd[c] != INT_MAX) continue;
            if (tau + kCoreDepth * (sp.k1 - sp.k0) >= kOpaque)
                coreEnd[c] = int(std::floor(sp.k0 + (kOpaque - tau) / kCoreDepth + 0.5f)) + 1;
            tau += kCoreDepth * (sp.k1 - sp.k0);
        }
    }
    for (size_t c = 0; c < nc; ++c) {
        ShadowGrid::Column& col = g.columns[c];
        const int fLo = kmin[c].load(std::memory_order_relaxed), fHi = kmax[c].load(std::memory_order_relaxed);
        int lo = std::min(fLo, coreLo[c]), hi = fLo <= fHi ? fHi : INT_MIN;
        if (coreEnd[c] != INT_MAX) hi = coreEnd[c];
        else if (coreLo[c] != INT_MAX) hi = std::max(hi, coreLo[c] + int(kOpenLayer + kCoreBias) + 1);
        if (lo == INT_MAX || hi == INT_MIN || lo > hi) { col = {at, 0, -1}; continue; }  // empty: T = 1
        col.lo = lo - 1;
        col.hi = hi + 1;
        col.base = at - col.lo;
        at += col.hi - col.lo + 1;
        depth = std::max(depth, col.hi - col.lo + 1);
    }
    g.dims.z = depth;
}

}  // namespace

glm::mat4 ShadowGrid::worldFromIndex() const {
    glm::mat4 M(1.0f);
    M[0] = glm::vec4(axisU * voxel, 0.0f);
    M[1] = glm::vec4(axisV * voxel, 0.0f);
    M[2] = glm::vec4(axisW * voxel, 0.0f);
    M[3] = glm::vec4(origin, 1.0f);
    return M;
}

// A tile's grid: the whole lattice's columns that these fibers' box [lo, hi] reaches (a point touches
// the cells of floor(c) and floor(c) + 1; two more of margin, empty, so T = 1 there as at the lattice's
// border), and the whole lattice's row windows over them. A column's T is its own cells' (it runs along the light), so the cut
// changes no cell it keeps.
void cropLattice(ShadowGrid& g, glm::vec3 lo, glm::vec3 hi, RowWindows& rows) {
    const LatticeMap m(g);
    glm::vec3 cmin(INFINITY), cmax(-INFINITY);
    for (int c = 0; c < 8; ++c) {
        const glm::vec3 q = m(glm::vec3((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z));
        cmin = glm::min(cmin, q);
        cmax = glm::max(cmax, q);
    }
    const int i0 = std::clamp(int(std::floor(cmin.x)) - 2, 0, g.dims.x), i1 = std::clamp(int(std::floor(cmax.x)) + 4, i0, g.dims.x);
    const int j0 = std::clamp(int(std::floor(cmin.y)) - 2, 0, g.dims.y), j1 = std::clamp(int(std::floor(cmax.y)) + 4, j0, g.dims.y);
    g.offset = {i0, j0};
    g.dims.x = i1 - i0;
    g.dims.y = j1 - j0;
    // The whole lattice's row windows (rows: chosen on the whole box), the tile's rows of them: the
    // same cells per column as the whole run's, so the shadow past the felt is stored as far as there.
    rows.lo = std::vector<int>(rows.lo.begin() + j0, rows.lo.begin() + j1);
}

ShadowGrid buildShadowGrid(const FiberSet& fibers, const ShadowSettings& s, const Model* core, const PieceBounds* piece) {
    ShadowGrid g;
    g.voxel = s.voxelSize * fibers.pitch;
    // f is given in output pixels (an absorbing strand width); the grid keeps it in metres. Without
    // self-shadowing it is 0: the density is still there (the VDB shows the felt) and T = 1 everywhere.
    g.extinction = s.enabled ? s.extinction * fibers.pitch : 0.0f;
    if (fibers.segmentCount() == 0 || !(g.voxel > 0.0f)) {
        setFrame(g, s.lightDir, fallbackReference(s.lightDir));
        return g;
    }

    glm::vec3 lo = fibers.boundsMin, hi = fibers.boundsMax;
    // Recomputed when the FiberSet's own bounds are unset (hand-made fibers) or stale.
    if (!(hi.x > lo.x || hi.y > lo.y || hi.z > lo.z)) positionBounds(fibers, lo, hi);
    RowScan scan = scanRows(fibers, lo, hi);
    if (scan.outside) {  // the FiberSet's bounds did not hold all its vertices
        positionBounds(fibers, lo, hi);
        scan = scanRows(fibers, lo, hi);
    }
    if (core) {  // the lattice covers the core as well as the fibres
        lo = glm::min(lo, core->boundsMin);
        hi = glm::max(hi, core->boundsMax);
    }
    RowWindows rows;
    // A tile: the whole piece's frame and lattice (chosen on its bounds, as its own run does), cut to this
    // tile's fibers.
    double cells = chooseFrame(g, piece ? piece->lo : lo, piece ? piece->hi : hi, s.lightDir, &rows);
    if (piece && !core && cells <= kMaxCells) {
        cropLattice(g, lo, hi, rows);
        cells = double(g.dims.x) * double(g.dims.y) * double(rows.depth);
    }
    if (!(cells <= kMaxCells))
        throw Error(Phase::Input, "the shadow grid at --voxel " + std::to_string(s.voxelSize) +
                                      " would have more than 2^36 cells: use a larger --voxel");
    if (!core) {
        setRowColumns(g, rows);
        splatDensity(fibers, g, scan, false, piece);
    } else {
        const CoreRows spans = coreSpans(g, *core);
        setColumnWindows(g, fibers, spans);
        splatDensity(fibers, g, scan, true);
        markCore(g, spans);
    }
    sweepTransmittance(g);
    return g;
}

PieceBounds pieceBounds(const FiberSet& fibers) {
    PieceBounds b;
    positionBounds(fibers, b.lo, b.hi);
    const RowScan scan = scanRows(fibers, b.lo, b.hi);
    b.firstY = INFINITY;
    for (size_t f = 0; f < fibers.fiberCount(); ++f) b.firstY = std::min(b.firstY, scan.fiberY[f]);
    b.reachDown = scan.reachDown;
    b.reachUp = scan.reachUp;
    return b;
}

void include(PieceBounds& into, const PieceBounds& b) {
    into.lo = glm::min(into.lo, b.lo);
    into.hi = glm::max(into.hi, b.hi);
    into.firstY = std::min(into.firstY, b.firstY);
    into.reachDown = std::max(into.reachDown, b.reachDown);
    into.reachUp = std::max(into.reachUp, b.reachUp);
}

double shadowGridCells(glm::vec3 lo, glm::vec3 hi, const ShadowSettings& s, float pitch) {
    ShadowGrid g;
    g.voxel = s.voxelSize * pitch;
    if (!(g.voxel > 0.0f)) return INFINITY;
    return chooseFrame(g, lo, hi, s.lightDir);
}

void sweepTransmittance(ShadowGrid& g) {
    g.transmittance.resize(g.density.size());
    // Every cell is written once by the sweep below, which is also the first touch of the fresh pages.
    const float fds = g.extinction * g.voxel;  // f ds of Eq. 1
    const float* D = g.density.data();
    const uint8_t* S = g.solid.size() == g.density.size() && fds > 0.0f ? g.solid.data() : nullptr;
    float* T = g.transmittance.data();
    const int nx = g.dims.x;
    // Rows in parallel; each light column is contiguous in storage, walked from the light.
    parallelFor(0, size_t(g.dims.y), [&](size_t b, size_t e) {
        for (size_t j = b; j < e; ++j)
            for (int i = 0; i < nx; ++i) {
                const ShadowGrid::Column& col = g.columns[g.column(i, int(j))];
                const size_t base = size_t(col.base + col.lo), n = size_t(col.hi - col.lo + 1);
                float sum = 0.0f, last = 1.0f, dPrev = 0.0f;
                if (!S) {
                    for (size_t k = 0; k < n; ++k) {
                        const float d = D[base + k];
                        // Empty after empty: the same sum as the cell before, so the same T (bit for bit);
                        // most of a window's cells lie before or after the felt, and this skips their exp().
                        if (d != 0.0f || dPrev != 0.0f) {
                            const float tau = fds * (sum + 0.5f * d);  // Eq. 1 (corrected), half the own cell
                            last = tau > 0.0f ? std::exp(-tau) : 1.0f;
                        }
                        T[base + k] = last;
                        sum += d;
                        dPrev = d;
                    }
                    continue;
                }
                // With a core: its cells add their optical depth (kCoreDepth per full cell) to the fibres'.
                float core = 0.0f, cPrev = 0.0f;
                for (size_t k = 0; k < n; ++k) {
                    const float d = D[base + k], c = kCoreDepth / 255.0f * float(S[base + k]);
                    if (d != 0.0f || dPrev != 0.0f || c != 0.0f || cPrev != 0.0f) {
                        const float tau = fds * (sum + 0.5f * d) + (core + 0.5f * c);
                        last = tau > 0.0f ? std::exp(-tau) : 1.0f;
                    }
                    T[base + k] = last;
                    sum += d;
                    core += c;
                    dPrev = d;
                    cPrev = c;
                }
            }
    }, 4);
}

float sampleTransmittance(const ShadowGrid& grid, glm::vec3 world) {
    if (grid.transmittance.empty()) return 1.0f;
    return detail::TransmittanceLookup(grid)(world);
}

}  // namespace felt
