// A UV atlas of a model's surface that maps no two parts to one place: the shells' own TEXCOORD_0 where
// the model's UVs overlap (mirrored, shared or tiled parts), so a shell texel holds the felt of one spot
// of the surface (Lengyel et al. 2001 texture their shells over a parametrisation of their own, too).
//
// Charts are grown over triangles that share an edge (by welded positions, so a chart crosses the
// model's UV seams), breadth first from the lowest unassigned triangle, taking a neighbour whose face
// normal is within 60 degrees of the seed's and whose projection on the seed's tangent plane overlaps
// none of the chart's triangles. Every triangle so projects with its own orientation and at least half
// its area, and no two triangles of a chart share a point. Each chart is turned to its smallest box (16
// angles), and the boxes are packed in shelves, tallest first, at the largest common scale at which they
// fit the texture with `gutter` texels around each: the same texels per metre everywhere, as the felt's
// roots are spread uniformly by area (its detail is the same everywhere; weighting the charts by the
// model's own texel density, which gives the duck's eye 3x the texels, measured no better there).
#include "felt.h"

#include <cstring>
#include <unordered_map>

namespace felt {

namespace {

float cross2(glm::vec2 a, glm::vec2 b) { return a.x * b.y - a.y * b.x; }

// Whether two triangles' interiors overlap (separating axes: the six edges' normals), with eps of slack:
// triangles that only touch along an edge or at a corner do not.
bool interiorsOverlap(const glm::vec2* a, const glm::vec2* b, float eps) {
    for (int pass = 0; pass < 2; ++pass) {
        const glm::vec2* t = pass ? b : a;
        const glm::vec2* o = pass ? a : b;
        const float sgn = cross2(t[1] - t[0], t[2] - t[0]) >= 0.0f ? 1.0f : -1.0f;
        for (int k = 0; k < 3; ++k) {
            const glm::vec2 e0 = t[k], d = t[(k + 1) % 3] - t[k];
            const float slack = eps * glm::length(d);
            bool outside = true;
            for (int q = 0; q < 3 && outside; ++q) outside = sgn * cross2(d, o[q] - e0) <= slack;
            if (outside) return false;
        }
    }
    return true;
}

uint64_t pairKey(uint32_t a, uint32_t b) { return (uint64_t(std::min(a, b)) << 32) | uint64_t(std::max(a, b)); }

// Welded positions (exact bits): a chart crosses the vertices a UV seam or a hard edge doubled.
std::vector<uint32_t> weldPositions(const Model& m) {
    std::vector<uint32_t> weld(m.positions.size());
    std::unordered_map<std::string, uint32_t> ids;
    ids.reserve(m.positions.size());
    for (size_t v = 0; v < m.positions.size(); ++v) {
        std::string k(reinterpret_cast<const char*>(&m.positions[v]), sizeof(glm::vec3));
        weld[v] = ids.emplace(std::move(k), uint32_t(ids.size())).first->second;
    }
    return weld;
}

// Neighbours across each edge shared by exactly two triangles (-1: none).
std::vector<std::array<int32_t, 3>> edgeNeighbours(const Model& m, const std::vector<uint32_t>& weld) {
    const size_t nt = m.triangles.size();
    std::vector<std::array<int32_t, 3>> nb(nt, {-1, -1, -1});
    std::unordered_map<uint64_t, std::array<int64_t, 2>> edges;
    edges.reserve(nt * 2);
    for (size_t t = 0; t < nt; ++t)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = weld[m.triangles[t][k]], b = weld[m.triangles[t][(k + 1) % 3]];
            if (a == b) continue;
            auto [it, fresh] = edges.try_emplace(pairKey(a, b), std::array<int64_t, 2>{int64_t(t * 3 + k), -1});
            if (!fresh) it->second[1] = it->second[1] == -1 ? int64_t(t * 3 + k) : -2;  // -2: more than two
        }
    for (const auto& [key, e] : edges)
        if (e[1] >= 0) {
            nb[size_t(e[0] / 3)][size_t(e[0] % 3)] = int32_t(e[1] / 3);
            nb[size_t(e[1] / 3)][size_t(e[1] % 3)] = int32_t(e[0] / 3);
        }
    return nb;
}

// Per triangle its unit normal and whether it is a sliver (which would flatten to no area in float UVs);
// the mean edge length.
struct Faces {
    std::vector<glm::vec3> normal;
    std::vector<bool> degenerate;
    float edge = 0.0f;
};

Faces faces(const Model& m) {
    const size_t nt = m.triangles.size();
    Faces F;
    F.normal.resize(nt);
    F.degenerate.resize(nt);
    double edgeSum = 0.0;
    for (size_t t = 0; t < nt; ++t) {
        const glm::uvec3 T = m.triangles[t];
        const glm::vec3 p0 = m.positions[T.x], p1 = m.positions[T.y], p2 = m.positions[T.z];
        const glm::vec3 n = glm::cross(p1 - p0, p2 - p0);
        const float l = glm::length(n);
        edgeSum += double(glm::length(p1 - p0) + glm::length(p2 - p1) + glm::length(p0 - p2));
        F.degenerate[t] = !(l > 1e-6f * (glm::dot(p1 - p0, p1 - p0) + glm::dot(p2 - p0, p2 - p0)));
        F.normal[t] = F.degenerate[t] ? glm::vec3(0.0f) : n / l;
    }
    F.edge = std::max(float(edgeSum / double(3 * nt)), 1e-12f);  // the mean edge: the hash cell
    return F;
}

// The charts: per triangle its chart (A.chart) and its corners' 2D coordinates (metres, in the chart's
// plane).
class ChartGrower {
public:
    ChartGrower(const Model& m, const Faces& F, const std::vector<std::array<int32_t, 3>>& nb, UvAtlas& A)
        : m_(m), F_(F), nb_(nb), A_(A), q(m.triangles.size()), eps_(1e-4f * F.edge) {}
    void flatChart();
    void grow(uint32_t seed);

    std::vector<std::array<glm::vec2, 3>> q;
    std::vector<std::vector<uint32_t>> charts;

private:
    // A spatial hash of the growing chart's triangles, cells of the mean edge.
    static uint64_t cellKey(int64_t x, int64_t y) { return (uint64_t(uint32_t(int32_t(x))) << 32) | uint64_t(uint32_t(int32_t(y))); }
    bool range(const std::array<glm::vec2, 3>& r, int64_t& x0, int64_t& y0, int64_t& x1, int64_t& y1) const;
    void insert(uint32_t t);
    bool fits(const std::array<glm::vec2, 3>& r, uint32_t c) const;

    const Model& m_;
    const Faces& F_;
    const std::vector<std::array<int32_t, 3>>& nb_;
    UvAtlas& A_;
    const float eps_;
    std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
    std::vector<uint32_t> big_;  // a chart's triangles too large for the hash
    std::vector<uint32_t> queue_;
};

// Triangles of no area (or a sliver's: a sphere's pole, two corners 1e-9 apart) and no normal: one chart
// of small triangles side by side, so every triangle has a place of its own.
void ChartGrower::flatChart() {
    std::vector<uint32_t> flat;
    for (size_t t = 0; t < F_.degenerate.size(); ++t)
        if (F_.degenerate[t]) flat.push_back(uint32_t(t));
    const size_t side = size_t(std::ceil(std::sqrt(double(flat.size()))));
    const float cell = 0.25f * F_.edge;
    for (size_t i = 0; i < flat.size(); ++i) {
        const glm::vec2 o(float(i % side) * cell * 1.5f, float(i / side) * cell * 1.5f);
        q[flat[i]] = {o, o + glm::vec2(cell, 0.0f), o + glm::vec2(0.0f, cell)};
        A_.chart[flat[i]] = 0;
    }
    if (!flat.empty()) charts.push_back(std::move(flat));
}

bool ChartGrower::range(const std::array<glm::vec2, 3>& r, int64_t& x0, int64_t& y0, int64_t& x1, int64_t& y1) const {
    const float edge = F_.edge;
    const glm::vec2 lo = glm::min(r[0], glm::min(r[1], r[2])), hi = glm::max(r[0], glm::max(r[1], r[2]));
    x0 = int64_t(std::floor(lo.x / edge)), y0 = int64_t(std::floor(lo.y / edge));
    x1 = int64_t(std::floor(hi.x / edge)), y1 = int64_t(std::floor(hi.y / edge));
    return (x1 - x0 + 1) * (y1 - y0 + 1) <= 256;
}

void ChartGrower::insert(uint32_t t) {
    int64_t x0, y0, x1, y1;
    if (!range(q[t], x0, y0, x1, y1)) { big_.push_back(t); return; }
    for (int64_t y = y0; y <= y1; ++y)
        for (int64_t x = x0; x <= x1; ++x) cells_[cellKey(x, y)].push_back(t);
}

bool ChartGrower::fits(const std::array<glm::vec2, 3>& r, uint32_t c) const {
    for (uint32_t t : big_)
        if (interiorsOverlap(r.data(), q[t].data(), eps_)) return false;
    int64_t x0, y0, x1, y1;
    if (!range(r, x0, y0, x1, y1)) {  // against every triangle of the chart
        for (uint32_t t : charts[c])
            if (interiorsOverlap(r.data(), q[t].data(), eps_)) return false;
        return true;
    }
    for (int64_t y = y0; y <= y1; ++y)
        for (int64_t x = x0; x <= x1; ++x) {
            const auto it = cells_.find(cellKey(x, y));
            if (it == cells_.end()) continue;
            for (uint32_t t : it->second)
                if (interiorsOverlap(r.data(), q[t].data(), eps_)) return false;
        }
    return true;
}

// A chart grown breadth first from seed over shared edges: a neighbour within 60 degrees of the seed's
// normal, projected on the seed's plane with its own orientation, apart from the chart's triangles.
void ChartGrower::grow(uint32_t seed) {
    const uint32_t c = uint32_t(charts.size());
    charts.emplace_back();
    A_.chart[seed] = c;
    charts[c].push_back(seed);
    const glm::uvec3 S = m_.triangles[seed];
    const glm::vec3 n = F_.normal[seed];
    const glm::vec3 ax = glm::normalize(glm::cross(std::fabs(n.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0), n));
    const glm::vec3 ay = glm::cross(n, ax);
    const glm::vec3 o = m_.positions[S.x];
    auto project = [&](uint32_t t) {
        std::array<glm::vec2, 3> r;
        for (int k = 0; k < 3; ++k) {
            const glm::vec3 d = m_.positions[m_.triangles[t][k]] - o;
            r[size_t(k)] = glm::vec2(glm::dot(d, ax), glm::dot(d, ay));
        }
        return r;
    };
    cells_.clear();
    big_.clear();
    q[seed] = project(seed);
    insert(seed);
    queue_.assign(1, seed);
    for (size_t head = 0; head < queue_.size(); ++head) {
        const uint32_t t = queue_[head];
        for (int k = 0; k < 3; ++k) {
            const int32_t u = nb_[t][size_t(k)];
            if (u < 0 || A_.chart[size_t(u)] != UINT32_MAX || F_.degenerate[size_t(u)]) continue;
            if (!(glm::dot(F_.normal[size_t(u)], n) >= 0.5f)) continue;  // within 60 degrees
            const std::array<glm::vec2, 3> r = project(uint32_t(u));
            // Its own orientation (a normal within 60 degrees keeps it), and apart from the chart.
            if (!(cross2(r[1] - r[0], r[2] - r[0]) > 0.0f) || !fits(r, c)) continue;
            q[size_t(u)] = r;
            A_.chart[size_t(u)] = c;
            charts[c].push_back(uint32_t(u));
            insert(uint32_t(u));
            queue_.push_back(uint32_t(u));
        }
    }
}

// Each chart turned to its smallest box (16 angles), its corner at the origin, standing up (the shelves
// are rows); its box in metres.
std::vector<glm::vec2> turnCharts(const std::vector<std::vector<uint32_t>>& charts, std::vector<std::array<glm::vec2, 3>>& q) {
    const size_t nc = charts.size();
    std::vector<glm::vec2> box(nc);
    for (size_t c = 0; c < nc; ++c) {
        float best = INFINITY;
        glm::vec2 bestLo(0.0f), bestHi(0.0f);
        int bestK = 0;
        for (int k = 0; k < 16; ++k) {
            const float a = float(k) * 3.14159265f / 32.0f, cs = std::cos(a), sn = std::sin(a);
            glm::vec2 lo(INFINITY), hi(-INFINITY);
            for (uint32_t t : charts[c])
                for (const glm::vec2& p : q[t]) {
                    const glm::vec2 r(cs * p.x - sn * p.y, sn * p.x + cs * p.y);
                    lo = glm::min(lo, r);
                    hi = glm::max(hi, r);
                }
            const float area = (hi.x - lo.x) * (hi.y - lo.y);
            if (area < best) { best = area; bestLo = lo; bestHi = hi; bestK = k; }
        }
        const float a = float(bestK) * 3.14159265f / 32.0f, cs = std::cos(a), sn = std::sin(a);
        glm::vec2 ext = bestHi - bestLo;
        const bool turn = ext.y > ext.x;  // lying down: the shelves are rows
        for (uint32_t t : charts[c])
            for (glm::vec2& p : q[t]) {
                glm::vec2 r = glm::vec2(cs * p.x - sn * p.y, sn * p.x + cs * p.y) - bestLo;
                p = turn ? glm::vec2(r.y, ext.x - r.x) : r;
            }
        box[c] = turn ? glm::vec2(ext.y, ext.x) : ext;
    }
    return box;
}

// Shelves, tallest first (ties by chart), at the largest scale (texels per metre) at which every box fits
// the T-texel texture with a gutter (halved while none fits at all): each chart's corner in texels; the
// scale and gutter into A.
std::vector<glm::ivec2> packCharts(const std::vector<glm::vec2>& box, int T, int gutter, UvAtlas& A) {
    const size_t nc = box.size();
    std::vector<uint32_t> order(nc);
    for (size_t c = 0; c < nc; ++c) order[c] = uint32_t(c);
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return box[a].y > box[b].y; });
    std::vector<glm::ivec2> at(nc), best(nc);
    auto pack = [&](double s, int g) {
        int64_t x = 0, y = 0, row = 0;
        for (uint32_t c : order) {
            const int64_t w = int64_t(std::ceil(double(box[c].x) * s)) + 2 * g + 1, h = int64_t(std::ceil(double(box[c].y) * s)) + 2 * g + 1;
            if (w > T) return false;
            if (x + w > T) { y += row; x = 0; row = 0; }
            if (y + h > T) return false;
            at[c] = glm::ivec2(int(x), int(y));
            x += w;
            row = std::max(row, h);
        }
        return true;
    };
    double boxArea = 0.0;
    for (const glm::vec2& b : box) boxArea += double(b.x) * double(b.y);
    int g = gutter;
    while (!pack(1e-12, g)) {
        if (g == 0) throw Error(Phase::Input, "the shells' atlas: " + std::to_string(nc) + " charts do not fit a " + std::to_string(T) +
                                                  " texel texture (a larger --shell-size, or --shell-uvs model)");
        g /= 2;  // many small charts: a narrower gutter before none fits
    }
    A.gutter = g;
    double lo = 1e-12, hi = double(T) / std::sqrt(std::max(boxArea, 1e-300));
    best = at;
    for (int it = 0; it < 48; ++it) {
        const double mid = 0.5 * (lo + hi);
        if (pack(mid, g)) { lo = mid; best = at; }
        else hi = mid;
    }
    A.texelsPerMetre = float(lo);
    return best;
}

// Atlas vertices: one per (model vertex, chart), in triangle order; a flat triangle's corners its own.
void atlasVertices(const Model& m, const Faces& F, const std::vector<std::array<glm::vec2, 3>>& q, const std::vector<glm::ivec2>& corner,
                   UvAtlas& A) {
    const size_t nt = m.triangles.size();
    std::unordered_map<uint64_t, uint32_t> ids;
    ids.reserve(nt * 3 / 2);
    A.triangles.resize(nt);
    const float s = A.texelsPerMetre, inv = 1.0f / float(A.size);
    const int g = A.gutter;
    for (size_t t = 0; t < nt; ++t) {
        const uint32_t c = A.chart[t];
        for (int k = 0; k < 3; ++k) {
            const uint32_t v = m.triangles[t][k];
            // The flat triangles' chart: each triangle its own corners (they lie side by side, not joined).
            if (F.degenerate[t]) {
                A.triangles[t][k] = uint32_t(A.vertex.size());
                A.vertex.push_back(v);
                A.uv.push_back((glm::vec2(corner[c] + glm::ivec2(g)) + q[t][size_t(k)] * s) * inv);
                continue;
            }
            auto [it, fresh] = ids.try_emplace((uint64_t(c) << 32) | v, uint32_t(A.vertex.size()));
            if (fresh) {
                A.vertex.push_back(v);
                A.uv.push_back((glm::vec2(corner[c] + glm::ivec2(g)) + q[t][size_t(k)] * s) * inv);
            }
            A.triangles[t][k] = it->second;
        }
    }
}

}  // namespace

UvAtlas buildAtlas(const Model& m, int size, int gutter) {
    UvAtlas A;
    A.size = size;
    const size_t nt = m.triangles.size();
    if (!nt) return A;
    const std::vector<std::array<int32_t, 3>> nb = edgeNeighbours(m, weldPositions(m));
    const Faces F = faces(m);
    A.chart.assign(nt, UINT32_MAX);
    ChartGrower grower(m, F, nb, A);
    grower.flatChart();
    for (size_t seed = 0; seed < nt; ++seed)
        if (A.chart[seed] == UINT32_MAX) grower.grow(uint32_t(seed));
    A.charts = grower.charts.size();
    const std::vector<glm::vec2> box = turnCharts(grower.charts, grower.q);
    atlasVertices(m, F, grower.q, packCharts(box, size, gutter, A), A);
    return A;
}

}  // namespace felt
