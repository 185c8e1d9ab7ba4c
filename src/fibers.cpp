// Grow the felt: layers of strands, one strand per root (an input pixel) per layer (paper, Section 3).
#include "felt.h"

#include <algorithm>
#include <cmath>

#include <glm/gtc/constants.hpp>

namespace felt {

const char* kindName(StrandKind k) {
    switch (k) {
        case StrandKind::Undirected: return "undirected";
        case StrandKind::Directed: return "directed";
        case StrandKind::Upright: return "upright";
    }
    return "?";
}

MapSpec resolvedMap(const MapSpec& m, const FiberSettings& s) {
    MapSpec r = m;
    if (m.range) return r;
    // Without LO:HI a map's white is the option's own value (so a white map changes nothing) and its black
    // the least: 1 segment, sigma 0, opacity 0, no layer. Density, height and direction's weight: 0..1.
    r.lo = m.name == MapName::Segments ? 1.0f : 0.0f;
    switch (m.name) {
        case MapName::Segments: r.hi = float(s.segments); break;
        case MapName::Sigma: r.hi = s.sigma; break;
        case MapName::Opacity: r.hi = s.opacity; break;
        case MapName::Layers: r.hi = float(s.undirectedLayers + s.directedLayers + s.uprightLayers); break;
        case MapName::Density: case MapName::Height: case MapName::Direction: r.hi = 1.0f; break;
    }
    r.range = true;
    return r;
}

namespace {

// Random streams besides a strand's own (seed, layer, root key): the per-root permutation of its footprint's
// cells, and the per-strand draw against partial coverage. Keys above any layer index.
constexpr uint64_t kFootprintStream = 0xfe17;
constexpr uint64_t kCoverageStream = uint64_t(0xc0fe) << 32;
constexpr uint64_t kVariationStream = uint64_t(0x7a41) << 32;  // + layer: a strand's lightness
constexpr uint64_t kPaletteStream = uint64_t(0x9a1e) << 32;    // + layer: a strand's palette colour
constexpr uint64_t kPaletteOrder = 0x9a1f;                     // a root's order of its layers' draws
constexpr uint64_t kPaletteMeans = 0x9a20;                     // k-means' start
constexpr uint64_t kPaletteTufts = 0x9a21;                     // the tufts' jittered centres
constexpr uint64_t kPaletteNest = 0x9a30;                      // + 0..15: a tuft block's nested strata

bool byLightness(glm::vec3 a, glm::vec3 b) {
    const float la = glm::dot(a, glm::vec3(0.2126f, 0.7152f, 0.0722f)), lb = glm::dot(b, glm::vec3(0.2126f, 0.7152f, 0.0722f));
    return la != lb ? la < lb : (a.r != b.r ? a.r < b.r : (a.g != b.g ? a.g < b.g : a.b < b.b));
}

// How a wool of colour c is shown, on average, per channel: 1 - E[(1 - c)^(k V)], the light's response
// (k: FiberSettings::paletteResponse, the light on the felt's top about 1) after the natural variation
// (V lognormal with mean 1, FiberSettings::variation; 1 without). Monotone in c; tabulated, with its
// inverse, so the palette pairs and mixes wools where the felt shows them: there a lighter and a darker
// wool show their mean, which they would not in linear RGB (both maps are concave for light wool).
struct Shown {
    static constexpr int kN = 1024;
    std::array<float, kN> S{};  // S[i]: shown value of c = i / (kN - 1)
    bool identity = true;
    Shown(float k, float variation) {
        identity = k == 1.0f && variation == 0.0f;
        if (identity) return;  // no table: to and from clamp
        constexpr int kZ = 97;  // z over [-6, 6], Simpson's rule on the normal density
        double wz[kZ], vz[kZ], wsum = 0.0;
        for (int q = 0; q < kZ; ++q) {
            const double z = -6.0 + 12.0 * q / (kZ - 1);
            wz[q] = std::exp(-0.5 * z * z) * (q == 0 || q == kZ - 1 ? 1.0 : q % 2 ? 4.0 : 2.0);
            vz[q] = double(k) * std::exp(double(variation) * z - 0.5 * double(variation) * variation);
            wsum += wz[q];
        }
        for (int i = 0; i < kN; ++i) {
            const double a = 1.0 - double(i) / (kN - 1);
            double e = 0.0;
            for (int q = 0; q < kZ; ++q) e += wz[q] * (a > 0.0 ? std::pow(a, vz[q]) : 0.0);
            S[i] = float(1.0 - e / wsum);
        }
        S[0] = 0.0f, S[kN - 1] = 1.0f;
    }
    float to(float c) const {
        const float x = std::clamp(c, 0.0f, 1.0f) * (kN - 1);
        const int i = std::min(int(x), kN - 2);
        return S[i] + (x - float(i)) * (S[i + 1] - S[i]);
    }
    float from(float u) const {
        u = std::clamp(u, 0.0f, 1.0f);
        const int i = std::clamp(int(std::upper_bound(S.begin(), S.end(), u) - S.begin()) - 1, 0, kN - 2);
        const float d = S[i + 1] - S[i];
        return (float(i) + (d > 0.0f ? std::clamp((u - S[i]) / d, 0.0f, 1.0f) : 0.0f)) / (kN - 1);
    }
    glm::vec3 to(glm::vec3 c) const { return identity ? glm::clamp(c, 0.0f, 1.0f) : glm::vec3(to(c.r), to(c.g), to(c.b)); }
    glm::vec3 from(glm::vec3 u) const { return identity ? glm::clamp(u, 0.0f, 1.0f) : glm::vec3(from(u.r), from(u.g), from(u.b)); }
};

// The wool dyed for colour c under the natural variation: the colour whose fleece (c -> 1 - (1 - c)^V,
// V lognormal with mean 1) has mean c, dye = Shown(1, variation): dye.to is that mean, and it is concave
// for light wool (0.9 -> 0.84 at variation 0.5), so a light colour needs a lighter wool. Without
// variation the root's colour as it is (unclamped).
glm::vec3 dyed(const Shown& dye, glm::vec3 c) { return dye.identity ? c : dye.from(c); }

// A heathering pair around a cluster's centre u (a shown colour): u -/+ t d, symmetric, so an even mix of the
// two is u, and both inside the gamut [0, 1]^3. A felter heathers a colour with a lighter and a darker
// wool of its hue, or, where the colour has no room for that (a saturated red at R = 1 cannot be lighter
// in R and keep its mean), with two neighbouring hues (crimson and scarlet). Of the directions d, the
// cluster's own principal axis when it is spread (sd at least kHeather of |u|: the pair spans it); else
// lightness (d = u) when the gamut leaves it room for kPairDE; else the direction of the 13 axes of the
// cube's faces, edges and corners that reaches the widest pair. t: kPairDE (CIE76) between each wool and
// u, or as far as the gamut allows.
std::array<glm::vec3, 2> heatherPair(glm::vec3 u, glm::vec3 axis, float sd) {
    constexpr float kHeather = 0.5f, kPairDE = 12.0f;
    auto room = [&](glm::vec3 d) {  // largest t with u +- t d in the gamut
        float t = INFINITY;
        for (int i = 0; i < 3; ++i)
            if (std::fabs(d[i]) > 1e-6f) t = std::min(t, std::min(u[i], 1.0f - u[i]) / std::fabs(d[i]));
        return std::isfinite(t) ? std::max(t, 0.0f) : 0.0f;
    };
    const glm::vec3 L0 = linearToLab(u);
    auto spread = [&](glm::vec3 d, float t) {  // the pair's mean CIE76 difference from u
        return 0.5f * (glm::length(linearToLab(u + t * d) - L0) + glm::length(linearToLab(glm::max(u - t * d, 0.0f)) - L0));
    };
    auto reach = [&](glm::vec3 d) {  // t for kPairDE, at most the room (bisection: the spread grows with t)
        float hi = room(d);
        if (!(hi > 0.0f) || spread(d, hi) <= kPairDE) return hi;
        float lo = 0.0f;
        for (int it = 0; it < 24; ++it) {
            const float mid = 0.5f * (lo + hi);
            (spread(d, mid) < kPairDE ? lo : hi) = mid;
        }
        return lo;
    };
    glm::vec3 d(0.0f);
    float t = 0.0f;
    if (sd >= kHeather * glm::length(u)) {
        d = axis;
        t = std::min(sd, reach(axis));
    } else {
        d = u;
        t = reach(u);
        if (spread(u, t) < 0.8f * kPairDE) {
            float best = spread(d, t);
            for (int x = -1; x <= 1; ++x)
                for (int y = -1; y <= 1; ++y)
                    for (int z = 0; z <= 1; ++z) {
                        if (z == 0 && (y < 0 || (y == 0 && x <= 0))) continue;  // one of each +-d
                        const glm::vec3 e = glm::normalize(glm::vec3(x, y, z));
                        const float te = reach(e), se = spread(e, te);
                        if (se > best + 1e-3f) best = se, d = e, t = te;
                    }
        }
    }
    return {glm::clamp(u - t * d, 0.0f, 1.0f), glm::clamp(u + t * d, 0.0f, 1.0f)};
}

// The wool palette: k-means (Lloyd, k-means++ starts) of the root colours as shown (Shown), on at most
// 16384 roots spread evenly over the surface, n / 2 clusters, each giving a heathering pair (above);
// deterministic, and sorted dark to light. Returned as wool colours (linear RGB).
std::vector<glm::vec3> kMeansPalette(const Surface& surface, int n, const Shown& shown, const Shown& dye, uint64_t seed) {
    n = std::max(1, n / 2);
    const size_t roots = surface.rootCount();
    std::vector<glm::vec3> x;
    const size_t stride = std::max<size_t>(1, roots / 16384);
    for (size_t r = 0; r < roots; r += stride)
        if (surface.root(r).coverage > 0.0f) x.push_back(shown.to(dyed(dye, surface.root(r).color)));
    if (x.empty()) return {};
    auto d2 = [](glm::vec3 a, glm::vec3 b) { return glm::dot(a - b, a - b); };
    // Lloyd from kRestarts k-means++ starts (streams of their own), keeping the clustering of least
    // squared error: one start can seed a small far-off cluster (a few white pixels) and leave a large
    // colour without one of its own.
    constexpr int kRestarts = 8;
    std::vector<glm::vec3> c;
    std::vector<size_t> count, label(x.size());
    double bestErr = INFINITY;
    for (int start = 0; start < kRestarts; ++start) {
        const uint64_t key = uint64_t(start) << 32;
        std::vector<glm::vec3> ck{x[size_t(Rng(seed, kPaletteMeans, key).uniform() * float(x.size())) % x.size()]};
        std::vector<float> nearest(x.size());
        for (int k = 1; k < n; ++k) {
            double total = 0.0;
            for (size_t i = 0; i < x.size(); ++i) {
                float m = INFINITY;
                for (const glm::vec3& q : ck) m = std::min(m, d2(x[i], q));
                total += nearest[i] = m;
            }
            if (total <= 0.0) break;  // fewer distinct colours than asked
            double u = double(Rng(seed, kPaletteMeans, key | uint64_t(k)).uniform()) * total;
            size_t i = 0;
            for (; i + 1 < x.size() && (u -= nearest[i]) > 0.0; ++i) {}
            ck.push_back(x[i]);
        }
        std::vector<glm::dvec3> sum(ck.size());
        std::vector<size_t> cnt(ck.size()), lab(x.size());
        double err = 0.0;
        for (int it = 0; it <= 30; ++it) {
            std::fill(sum.begin(), sum.end(), glm::dvec3(0.0));
            std::fill(cnt.begin(), cnt.end(), 0);
            err = 0.0;
            for (size_t i = 0; i < x.size(); ++i) {
                size_t best = 0;
                for (size_t k = 1; k < ck.size(); ++k)
                    if (d2(x[i], ck[k]) < d2(x[i], ck[best])) best = k;
                sum[best] += glm::dvec3(x[i]);
                ++cnt[best];
                lab[i] = best;
                err += d2(x[i], ck[best]);
            }
            if (it == 30) break;  // the last pass only labels and scores
            for (size_t k = 0; k < ck.size(); ++k)
                if (cnt[k]) ck[k] = glm::vec3(sum[k] / double(cnt[k]));
        }
        if (err < bestErr) bestErr = err, c = ck, count = cnt, label = lab;
    }
    std::vector<glm::dmat3> cov(c.size(), glm::dmat3(0.0));
    for (size_t i = 0; i < x.size(); ++i) {
        const glm::dvec3 d = glm::dvec3(x[i]) - glm::dvec3(c[label[i]]);
        cov[label[i]] += glm::outerProduct(d, d);
    }
    std::vector<glm::vec3> out;
    for (size_t k = 0; k < c.size(); ++k) {
        const glm::dmat3 C = count[k] ? cov[k] / double(count[k]) : glm::dmat3(0.0);
        glm::dvec3 v(1.0, 1.0, 1.0);
        for (int it = 0; it < 20; ++it) {  // power iteration: the principal axis
            const glm::dvec3 w = C * v;
            if (glm::length(w) < 1e-12) break;
            v = glm::normalize(w);
        }
        const float sd = float(std::sqrt(std::max(0.0, glm::dot(v, C * v))));
        // Centred on the cluster's most common colour, not its mean, which its other colours pull
        // away: a flat area of one colour then mixes its pair evenly. The densest of the cluster's bins
        // (a 32^3 lattice), then mean shift (a flat kernel of kModeRadius) from its centre.
        constexpr float kModeRadius = 0.05f;
        glm::vec3 mode = c[k];
        {
            std::vector<uint32_t> keys;  // each colour's bin
            for (size_t i = 0; i < x.size(); ++i)
                if (label[i] == k) {
                    const glm::uvec3 b = glm::uvec3(glm::clamp(x[i] * 32.0f, 0.0f, 31.0f));
                    keys.push_back(b.x | b.y << 5 | b.z << 10);
                }
            std::sort(keys.begin(), keys.end());
            uint32_t best = 0, bestKey = 0;
            for (size_t i = 0; i < keys.size();) {
                size_t j = i;
                while (j < keys.size() && keys[j] == keys[i]) ++j;
                if (j - i > best) best = uint32_t(j - i), bestKey = keys[i];
                i = j;
            }
            if (best) mode = (glm::vec3(float(bestKey & 31), float(bestKey >> 5 & 31), float(bestKey >> 10)) + 0.5f) / 32.0f;
        }
        for (int it = 0; it < 16; ++it) {
            glm::dvec3 sum(0.0);
            size_t near = 0;
            for (size_t i = 0; i < x.size(); ++i)
                if (label[i] == k && d2(x[i], mode) <= kModeRadius * kModeRadius) sum += glm::dvec3(x[i]), ++near;
            if (!near) break;
            const glm::vec3 next = glm::vec3(sum / double(near));
            const bool still = d2(next, mode) < 1e-10f;
            mode = next;
            if (still) break;
        }
        for (const glm::vec3& u : heatherPair(mode, glm::vec3(v), sd)) out.push_back(shown.from(u));
    }
    std::sort(out.begin(), out.end(), byLightness);
    return out;
}

}  // namespace

// The shares of the palette's colours in one root's strands: the most spread-out mix whose mean is the
// root's colour c, within the colours near it. Of all weights w with sum w_i p_i = c, the one closest
// (least relative entropy) to the prior q_i = exp(-|c - p_i|^2 / (2 spread^2)) is w_i ~ q_i exp(l . p_i)
// (an exponential family), l found by Newton's method on log sum q_i exp(l . p_i) - l . c, whose
// gradient is mean(w) - c and Hessian the mix's covariance. A colour outside the palette's hull gets the
// mix of a soft mean constraint (below); colours farther than reach take no share. Writes n cumulative
// weights, the last 1; returns c minus the mix's mean (0 inside the hull), which the root's strands add to
// their palette colour so the mean is kept.
glm::vec3 paletteShares(const std::vector<glm::vec3>& P, glm::vec3 c, float spread, float* cdf, float reach) {
    const size_t n = P.size();
    std::vector<double> logq(n), w(n);
    std::vector<float> dist(n);
    // The two nearest wools always take part (a pair wider than the reach still heathers its centre).
    float nearest = INFINITY, second = INFINITY;
    for (size_t i = 0; i < n; ++i) {
        const float d = dist[i] = glm::length(c - P[i]);
        if (d < nearest) second = nearest, nearest = d;
        else second = std::min(second, d);
    }
    const float keep = std::max(reach, n > 1 ? second : nearest);
    for (size_t i = 0; i < n; ++i)
        logq[i] = dist[i] > keep ? -INFINITY : -double(dist[i]) * dist[i] / (2.0 * double(spread) * spread);
    // eps > 0: the mean is a soft constraint, penalised by |mean - c|^2 / (2 eps) (the dual gains
    // - eps |l|^2 / 2, strictly concave, so l stays bounded). Returns how far the mean is from c.
    auto solve = [&](double eps) {
        glm::dvec3 l(0.0);
        for (int it = 0; it < 20; ++it) {
            double top = -INFINITY;
            for (size_t i = 0; i < n; ++i) top = std::max(top, w[i] = logq[i] + glm::dot(l, glm::dvec3(P[i])));
            double total = 0.0;
            for (size_t i = 0; i < n; ++i) total += w[i] = std::exp(w[i] - top);
            glm::dvec3 m(0.0);
            for (size_t i = 0; i < n; ++i) m += (w[i] /= total) * glm::dvec3(P[i]);
            const glm::dvec3 g = m - glm::dvec3(c) + eps * l;
            if (glm::length(g) < 1e-5 || it == 19) return glm::length(m - glm::dvec3(c));
            glm::dmat3 C(1e-6 + eps);
            for (size_t i = 0; i < n; ++i) {
                const glm::dvec3 d = glm::dvec3(P[i]) - m;
                C += w[i] * glm::outerProduct(d, d);
            }
            glm::dvec3 step = glm::inverse(C) * g;
            const double len = glm::length(step);
            if (len > 50.0) step *= 50.0 / len;  // damped: far outside the hull the step would run away
            l -= step;
        }
        return 0.0;
    };
    // Outside the hull the exact constraint drives l to infinity toward c, and the mix onto the one
    // palette colour farthest that way; the soft one keeps the mix of the colours nearest c (the pair
    // of wools around it, when c lies just off their line), and the residual makes up the rest. A
    // colour a hair outside (black beside a wool of 1e-4) keeps the exact mix, which all but reached it.
    if (solve(0.0) > 1e-3) solve(1e-2);
    double acc = 0.0;
    glm::dvec3 m(0.0);
    for (size_t i = 0; i < n; ++i) {
        cdf[i] = float(acc += w[i]);
        m += w[i] * glm::dvec3(P[i]);
    }
    cdf[n - 1] = 1.0f;
    return c - glm::vec3(m / acc);
}

std::vector<glm::vec3> woolPalette(const Surface& surface, const FiberSettings& s, uint64_t seed) {
    if (s.palette <= 0) return {};
    return kMeansPalette(surface, s.palette, Shown(s.paletteResponse, s.variation), Shown(1.0f, s.variation), seed);
}

StrandPlan planStrands(const Surface& surface, const FiberSettings& s, uint64_t seed, const std::vector<glm::vec3>* palette) {
    const int flatLayers = s.undirectedLayers + s.directedLayers, layers = flatLayers + s.uprightLayers;
    const size_t roots = surface.rootCount();
    StrandPlan plan;
    plan.layerKind.resize(size_t(layers));
    plan.layerHeight.resize(size_t(layers));
    plan.layerOpacity.resize(size_t(layers));
    for (int L = 0; L < layers; ++L) {
        plan.layerKind[L] = L < s.undirectedLayers ? StrandKind::Undirected : L < flatLayers ? StrandKind::Directed : StrandKind::Upright;
        plan.layerHeight[L] = float(L) * s.layerSpacing * surface.pitch;  // "a small distance above the previous one"
        plan.layerOpacity[L] = L >= flatLayers ? s.uprightOpacity : L < s.denseLayers ? s.denseOpacity : s.opacity;
    }
    plan.candidates = roots * size_t(layers);

    // Maps of this stage: density thins the roots out as partial alpha does; segments sets every strand's
    // count at its root, layers how many layers (from the bottom) grow there.
    const ParamMap* densityMap = surface.map(MapName::Density);
    const ParamMap* segmentsMap = surface.map(MapName::Segments);
    const ParamMap* layersMap = surface.map(MapName::Layers);
    std::vector<float> coverage(roots);
    std::vector<uint16_t> segAt(segmentsMap ? roots : 0), layersAt(layersMap ? roots : 0);
    bool all = !layersMap;
    parallelFor(0, roots, [&](size_t b, size_t e) {
        for (size_t r = b; r < e; ++r) {
            coverage[r] = surface.root(r).coverage;
            if (densityMap) coverage[r] *= std::clamp(densityMap->value(surface.mapUV(r)), 0.0f, 1.0f);
            if (segmentsMap) segAt[r] = uint16_t(std::clamp(std::lround(segmentsMap->value(surface.mapUV(r))), 1L, 1000L));
            if (layersMap) layersAt[r] = uint16_t(std::clamp(std::lround(layersMap->value(surface.mapUV(r))), 0L, long(layers)));
        }
    }, 4096);
    for (float c : coverage) all &= c >= 1.0f;

    // A strand of root r in layer L grows when its coverage draw says so: always at coverage 1, never at
    // 0, else with probability c, from a stream of its own (so the strand's shape does not depend on it).
    auto grows = [&](int L, size_t r) {
        if (layersMap && L >= int(layersAt[r])) return false;
        const float c = coverage[r];
        return c >= 1.0f || (c > 0.0f && Rng(seed, kCoverageStream + uint64_t(L), surface.rootKey(r)).uniform() < c);
    };
    auto segmentsOf = [&](int L, size_t r) {
        return segmentsMap ? segAt[r] : uint16_t(L < flatLayers ? s.segments : s.uprightSegments);
    };
    // Counted, prefix-summed and filled in chunks of (layer, roots): the list's order is (layer, root)
    // whatever the schedule.
    constexpr size_t kChunk = 16384;
    const size_t chunksPerLayer = (roots + kChunk - 1) / kChunk, chunks = chunksPerLayer * size_t(layers);
    std::vector<size_t> count(chunks + 1, 0);
    auto chunkRange = [&](size_t c, int& L, size_t& r0, size_t& r1) {
        L = int(c / chunksPerLayer);
        r0 = (c % chunksPerLayer) * kChunk;
        r1 = std::min(roots, r0 + kChunk);
    };
    if (!all)
        parallelFor(0, chunks, [&](size_t b, size_t e) {
            for (size_t c = b; c < e; ++c) {
                int L; size_t r0, r1;
                chunkRange(c, L, r0, r1);
                size_t n = 0;
                for (size_t r = r0; r < r1; ++r) n += grows(L, r);
                count[c + 1] = n;
            }
        }, 1);
    else
        for (size_t c = 0; c < chunks; ++c) {
            int L; size_t r0, r1;
            chunkRange(c, L, r0, r1);
            count[c + 1] = r1 - r0;
        }
    for (size_t c = 0; c < chunks; ++c) count[c + 1] += count[c];
    plan.strands.resize(count[chunks]);
    parallelFor(0, chunks, [&](size_t b, size_t e) {
        for (size_t c = b; c < e; ++c) {
            int L; size_t r0, r1;
            chunkRange(c, L, r0, r1);
            PlannedStrand* out = plan.strands.data() + count[c];
            for (size_t r = r0; r < r1; ++r)
                if (all || grows(L, r)) *out++ = {uint32_t(r), uint16_t(L), segmentsOf(L, r)};
        }
    }, 1);
    plan.layerStart.resize(size_t(layers) + 1);
    for (int L = 0; L <= layers; ++L) plan.layerStart[L] = uint32_t(count[size_t(L) * chunksPerLayer]);
    plan.palette = palette ? *palette : woolPalette(surface, s, seed);
    return plan;
}

namespace {

// The counting pass: every strand's vertex range before any vertex exists. Returns the most segments a
// strand has.
int allocateStrands(FiberSet& f, const StrandPlan& plan) {
    const size_t strands = plan.strands.size();
    f.fiberStart.resize(strands + 1);
    size_t vertices = 0;
    int maxSegments = 0;
    for (size_t i = 0; i < strands; ++i) {
        f.fiberStart[i] = uint32_t(vertices);
        vertices += size_t(plan.strands[i].segments) + 1;
        maxSegments = std::max(maxSegments, int(plan.strands[i].segments));
    }
    f.fiberStart[strands] = uint32_t(vertices);
    f.positions.resize(vertices);
    f.color.resize(strands);
    f.root.resize(strands);
    return maxSegments;
}

// Tufts (paletteTuft > 0): a root's tuft is the nearest of one jittered centre per cell of a lattice with
// paletteTuft root spacings (a Worley partition, so tufts are irregular; in the plane of a flat surface,
// in 3D on a model). Each tuft draws one quantile of its roots' shares for all their layers, stratified
// over the 4 x 4 (x 4 on a model) cells of its block: every block's tufts then take its wools in their
// shares, to 1/16 (1/64), and the felt keeps its colour at the block's scale. Per root, its quantile.
std::vector<float> tuftQuantiles(const Surface& surface, const FiberSettings& s, uint64_t seed) {
    std::vector<float> tuftQuantile(surface.rootCount());
    const bool flat = surface.flat();
    const float cell = s.paletteTuft * float(surface.footprint) * surface.pitch;
    const int depth = flat ? 0 : 1;
    auto cellKey = [](glm::ivec3 c) {
        return uint64_t(uint32_t(c.x) & 0x1fffff) << 42 | uint64_t(uint32_t(c.y) & 0x1fffff) << 21 | uint64_t(uint32_t(c.z) & 0x1fffff);
    };
    // A flat surface's plane: its first root's tangents (ImagePlane: x, y).
    const Root r0 = surface.rootCount() ? surface.root(0) : Root{};
    auto coords = [&](glm::vec3 q) { return flat ? glm::vec3(glm::dot(q, r0.T), glm::dot(q, r0.B), 0.0f) : q; };
    auto centre = [&](glm::ivec3 c) {
        Rng r(seed, kPaletteTufts, cellKey(c));
        const float x = r.uniform(), y = r.uniform(), z = flat ? 0.0f : r.uniform();
        return (glm::vec3(c) + glm::vec3(x, y, z)) * cell;
    };
    parallelFor(0, surface.rootCount(), [&](size_t b, size_t e) {
        for (size_t r = b; r < e; ++r) {
            const glm::vec3 q = coords(surface.start(r, {0.5f, 0.5f}));
            const glm::ivec3 c0 = glm::ivec3(glm::floor(q / cell));
            float best = INFINITY;
            glm::ivec3 tuft = c0;
            for (int dz = -depth; dz <= depth; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const glm::ivec3 c = c0 + glm::ivec3(dx, dy, dz);
                        const glm::vec3 d = centre(c) - q;
                        const float d2 = glm::dot(d, d);
                        if (d2 < best) best = d2, tuft = c;
                    }
            // Nested strata (as Owen's scrambling nests them): in each 2 x 2 (x 2) sub-block of the
            // tufts' 4 x 4 (x 4) block, every tuft takes a different coarse stratum, in a random order
            // per sub-block; tufts of one coarse stratum take different fine strata, in a random order
            // per block and stratum. The block holds every one of its 16 (64) strata, and every sub-block
            // its 4 (8) coarse ones: the wools' shares hold at 2 tufts' scale, with no lattice pattern.
            const glm::ivec3 block(tuft.x >> 2, tuft.y >> 2, tuft.z >> 2), in = tuft & 3;
            const uint32_t m = flat ? 4 : 8;
            const uint32_t fine = uint32_t((in.x & 1) + 2 * (in.y & 1) + 4 * (in.z & 1)), sub = uint32_t((in.x >> 1) + 2 * (in.y >> 1) + 4 * (in.z >> 1));
            const uint64_t key = cellKey(block) | uint64_t(1) << 63;
            const uint32_t coarse = permutationElement(fine, m, uint32_t(Rng(seed, kPaletteNest + sub, key).next()));
            const uint32_t within = permutationElement(sub, m, uint32_t(Rng(seed, kPaletteNest + 8 + coarse, key).next()));
            tuftQuantile[r] = (float(coarse * m + within) + Rng(seed, kPaletteStream, cellKey(tuft) | uint64_t(1) << 63).uniform()) / float(m * m);
        }
    }, 1024);
    return tuftQuantile;
}

// The wool each strand's colour is drawn from: without a palette its root's colour, dyed (--variation's
// table inverted, once per root); heathered (--palette), each root's shares of the wools near it and
// what lies outside their hull, and with tufts its tuft's quantile.
struct WoolDraw {
    WoolDraw(const Surface& surface, const StrandPlan& plan, const FiberSettings& s, uint64_t seed);
    // Strand colour before --variation: root p's wool, or the wool drawn for its layer L (its index in *wool).
    glm::vec3 colour(const Root& root, size_t p, int L, uint64_t key, uint64_t seed, uint8_t* wool) const;

    const std::vector<glm::vec3>& palette;
    size_t n, layers;
    // Mixed as shown (Shown): the wools' mean is then the root's colour where the felt is seen.
    Shown shownBy, dye;
    std::vector<glm::vec3> woolOf, shown, residual;
    std::vector<float> shares, tuftQuantile;
};

WoolDraw::WoolDraw(const Surface& surface, const StrandPlan& plan, const FiberSettings& s, uint64_t seed)
    : palette(plan.palette), n(plan.palette.size()), layers(plan.layerStart.size() - 1),
      shownBy(n ? Shown(s.paletteResponse, s.variation) : Shown(1.0f, 0.0f)),  // no table without a palette
      dye(1.0f, s.variation) {
    const size_t nr = surface.rootCount();
    // A wool farther than kPaletteReach spreads takes no share: a purple mixed exactly from a blue, a white
    // and an orange would lay tufts of orange in it, which no felter would.
    constexpr float kPaletteReach = 2.5f;
    // Each root's dyed wool, once (a table inversion per channel; a root has a strand in every layer).
    if (!dye.identity && !n) {
        woolOf.resize(nr);
        parallelFor(0, nr, [&](size_t b, size_t e) {
            for (size_t r = b; r < e; ++r) woolOf[r] = dyed(dye, surface.root(r).color);
        }, 4096);
    }
    if (!n) return;
    shares.resize(nr * n);
    residual.resize(nr);
    shown.resize(n);
    for (size_t k = 0; k < n; ++k) shown[k] = shownBy.to(palette[k]);
    parallelFor(0, nr, [&](size_t b, size_t e) {
        for (size_t r = b; r < e; ++r)
            residual[r] = paletteShares(shown, shownBy.to(dyed(dye, surface.root(r).color)), s.paletteSpread, &shares[r * n], kPaletteReach * s.paletteSpread);
    }, 1024);
    if (s.paletteTuft > 0.0f) tuftQuantile = tuftQuantiles(surface, s, seed);
}

glm::vec3 WoolDraw::colour(const Root& root, size_t p, int L, uint64_t key, uint64_t seed, uint8_t* wool) const {
    if (!n) return woolOf.empty() ? root.color : woolOf[p];  // the strand keeps its root's colour along its length
    // The root's layers draw its shares stratified: layer L takes the (perm(L) + u) / layers quantile, so
    // over a root's layers each colour's count is its share, rounded. With tufts, every layer of a tuft's
    // roots takes the tuft's one quantile: a tuft of one wool where the shares agree, each wool's share kept
    // over the tufts.
    float u;
    if (tuftQuantile.empty()) {
        const uint32_t order = permutationElement(uint32_t(L), uint32_t(layers), uint32_t(Rng(seed, kPaletteOrder, key).next()));
        u = (float(order) + Rng(seed, kPaletteStream + uint64_t(L), key).uniform()) / float(layers);
    } else {
        u = tuftQuantile[p];
    }
    const float* cdf = &shares[p * n];
    const size_t k = std::min(n - 1, size_t(std::upper_bound(cdf, cdf + n, u) - cdf));
    *wool = uint8_t(k);
    return shownBy.from(shown[k] + residual[p]);
}

// Per-root values of the maps growFibers reads (sigma, height, direction, opacity); empty: none.
struct RootMaps {
    std::vector<float> sigma, rise, opacity;
    std::vector<glm::vec3> flow;  // (direction in T, B; weight)
};

RootMaps sampleRootMaps(const Surface& surface) {
    const ParamMap* sigmaMap = surface.map(MapName::Sigma);
    const ParamMap* heightMap = surface.map(MapName::Height);
    const ParamMap* flowMap = surface.map(MapName::Direction);
    const ParamMap* opacityMap = surface.map(MapName::Opacity);
    const size_t nr = surface.rootCount();
    RootMaps m;
    m.sigma.resize(sigmaMap ? nr : 0);
    m.rise.resize(heightMap ? nr : 0);
    m.opacity.resize(opacityMap ? nr : 0);
    m.flow.resize(flowMap ? nr : 0);
    if (sigmaMap || heightMap || flowMap || opacityMap)
        parallelFor(0, nr, [&](size_t b, size_t e) {
            for (size_t r = b; r < e; ++r) {
                const glm::vec2 uv = surface.mapUV(r);
                if (sigmaMap) m.sigma[r] = std::max(0.0f, sigmaMap->value(uv));
                if (heightMap) m.rise[r] = std::clamp(heightMap->value(uv), 0.0f, 1.0f);
                if (opacityMap) m.opacity[r] = std::clamp(opacityMap->value(uv), 0.0f, 1.0f);
                if (flowMap) {
                    // R, G in [-1, 1]: the flow's (T, B) direction; alpha, or B without one, its weight.
                    const glm::vec4 c = flowMap->sample(uv);
                    const float w = flowMap->hasAlpha ? c.a : c.b;
                    const MapSpec& spec = flowMap->spec;
                    m.flow[r] = {2.0f * c.r - 1.0f, 2.0f * c.g - 1.0f, std::clamp(spec.lo + (spec.hi - spec.lo) * w, 0.0f, 1.0f)};
                }
            }
        }, 4096);
    return m;
}

// The overall strand direction (Eq. 3, Eq. 4, upright strands' lean), lifted by the rise out of the
// surface, normalised so strand length does not depend on edge strength, in world axes.
glm::vec3 strandDirection(const Root& root, StrandKind kind, const FiberSettings& s, const RootMaps& maps, size_t p, Rng& rng) {
    // Eq. 4's edge term: the gradient rotated 90 degrees (along the edge) times |G|; a direction map
    // replaces it by its flow times 4 (a full-contrast step's |G|) by its weight.
    auto edgeTerm = [&] {
        const glm::vec2 g = root.gradient;
        const glm::vec2 t(-g.y, g.x);
        const glm::vec2 edge = t * glm::length(g);
        if (maps.flow.empty()) return edge;
        const glm::vec3 fl = maps.flow[p];
        return edge * (1.0f - fl.z) + glm::vec2(fl.x, fl.y) * (4.0f * fl.z);
    };
    // Eq. 3 and 4's in-plane uniform term: (alpha U, alpha U), or with isotropic, alpha times a direction
    // uniform on the circle (the square's corners favour the diagonals by 1.4x).
    auto uniformTerm = [&] {
        const float u0 = rng.uniformSigned(), u1 = rng.uniformSigned();
        if (!s.isotropic) return glm::vec2(s.alpha * u0, s.alpha * u1);
        const float th = glm::pi<float>() * u0;
        return glm::vec2(s.alpha * std::cos(th), s.alpha * std::sin(th));
    };
    glm::vec3 D;
    if (kind == StrandKind::Undirected) {
        const glm::vec2 u = uniformTerm();
        D = {u.x, u.y, s.beta * rng.uniformSigned()};  // Eq. 3
    } else if (kind == StrandKind::Upright) {
        // Eq. 3's terms plus lean times Eq. 4's edge term: fur lies along the edges, or as a direction map
        // combs it; moss (lean 0) every way.
        const glm::vec2 u = uniformTerm();
        const glm::vec2 comb = s.lean > 0.0f ? edgeTerm() * s.lean : glm::vec2(0.0f);
        D = {u.x + comb.x, u.y + comb.y, s.beta * rng.uniformSigned()};
    } else if (!maps.flow.empty()) {
        const glm::vec2 edge = edgeTerm(), u = uniformTerm();
        D = {edge.x + u.x, edge.y + u.y, s.beta * rng.uniformSigned()};  // Eq. 4, its edge from the map
    } else {
        const glm::vec2 g = root.gradient;
        const glm::vec2 t(-g.y, g.x);       // the gradient rotated 90 degrees: along the edge
        const float mag = glm::length(g);   // |G|
        const glm::vec2 u = uniformTerm();
        D = {t.x * mag + u.x, t.y * mag + u.y, s.beta * rng.uniformSigned()};  // Eq. 4
    }
    const float len = glm::length(D);
    D = len > 1e-12f ? D / len : glm::vec3(1, 0, 0);
    // Out of the surface: rise is the share of the normal in the direction (upright strands, or a height
    // map at any strand). 0 leaves the paper's direction as it is.
    const float rise = !maps.rise.empty() ? maps.rise[p] : kind == StrandKind::Upright ? s.rise : 0.0f;
    if (rise > 0.0f) {
        const glm::vec3 Dr = D * (1.0f - rise) + glm::vec3(0.0f, 0.0f, rise);
        const float lr = glm::length(Dr);
        D = lr > 1e-12f ? Dr / lr : glm::vec3(0, 0, 1);
    }
    // To the world. Eq. 2's noise is isotropic, so it is drawn in world axes: the same distribution as in
    // the root's frame, for no work per segment.
    return root.T * D.x + root.B * D.y + root.N * D.z;
}

// Eq. 2: each segment's direction is (N(Dx, sigma), N(Dy, sigma), N(Dz, sigma)) around the strand's mean
// direction, which curl (upright strands) or crimp (the others) turn segment by segment. out[0] = pos.
void walkSegments(glm::vec3 pos, glm::vec3 D, float sigma, int segs, StrandKind kind, const FiberSettings& s, const Root& root,
                  float segLen, Rng& rng, std::vector<glm::vec2>& noise, glm::vec3* out) {
    for (size_t k = 0; k < size_t(segs) * 3 / 2 + 1; ++k) noise[k] = rng.normal2();
    const float* n = &noise[0].x;
    out[0] = pos;
    if (kind == StrandKind::Upright && s.curl > 0.0f) {
        // Curl: segment i's mean direction circles D by curl, a helix of curlPeriod segments a turn from a
        // random phase, so an upright strand twists up as moss and fur do.
        const glm::vec3 ref = std::fabs(D.z) < 0.9f ? glm::vec3(0, 0, 1) : glm::vec3(1, 0, 0);
        const glm::vec3 P = glm::normalize(glm::cross(D, ref)), Q = glm::cross(D, P);
        const float phase = 2.0f * glm::pi<float>() * rng.uniform(), a = 2.0f * glm::pi<float>() / s.curlPeriod;
        for (int i = 0; i < segs; ++i) {
            const float th = phase + a * (float(i) + 0.5f);
            const glm::vec3 Di = D + s.curl * (std::cos(th) * P + std::sin(th) * Q);
            const glm::vec3 d(Di.x + sigma * n[3 * i], Di.y + sigma * n[3 * i + 1], Di.z + sigma * n[3 * i + 2]);
            pos += d * segLen;
            out[i + 1] = pos;
        }
    } else if (s.crimp > 0.0f && kind != StrandKind::Upright) {
        // Crimp: segment i's mean direction is D turned about the root's normal by
        // crimp sin(2 pi (i + 1/2) / period + phase); the sine by its recurrence, the small turn's cosine
        // and sine by their series (|angle| <= 0.6 rad: error under 1e-4).
        const float phase = 2.0f * glm::pi<float>() * rng.uniform(), a = 2.0f * glm::pi<float>() / s.crimpPeriod;
        const glm::vec3 N = root.N, ND = glm::cross(N, D), NN = N * glm::dot(N, D);
        float sPrev = std::sin(phase - 0.5f * a), sCur = std::sin(phase + 0.5f * a);
        const float twoCos = 2.0f * std::cos(a);
        for (int i = 0; i < segs; ++i) {
            const float x = s.crimp * sCur, x2 = x * x;
            const float c = 1.0f - x2 * (0.5f - x2 * (1.0f / 24.0f)), sn = x * (1.0f - x2 * (1.0f / 6.0f - x2 * (1.0f / 120.0f)));
            const glm::vec3 Di = D * c + ND * sn + NN * (1.0f - c);
            const glm::vec3 d(Di.x + sigma * n[3 * i], Di.y + sigma * n[3 * i + 1], Di.z + sigma * n[3 * i + 2]);
            pos += d * segLen;
            out[i + 1] = pos;
            const float sNext = twoCos * sCur - sPrev;
            sPrev = sCur;
            sCur = sNext;
        }
    } else {
        for (int i = 0; i < segs; ++i) {
            glm::vec3 d(D.x + sigma * n[3 * i], D.y + sigma * n[3 * i + 1], D.z + sigma * n[3 * i + 2]);
            pos += d * segLen;
            out[i + 1] = pos;
        }
    }
}

// --variation: V lognormal, mean 1: exp(v N - v^2 / 2); c -> 1 - (1 - c)^V. Its own stream: the shape does
// not depend on it.
glm::vec3 varied(glm::vec3 colour, float variation, int L, uint64_t key, uint64_t seed) {
    const float z = Rng(seed, kVariationStream + uint64_t(L), key).normal2().x;
    const float V = std::exp(variation * z - 0.5f * variation * variation);
    const glm::vec3 c = glm::clamp(colour, 0.0f, 1.0f);
    return 1.0f - glm::vec3(std::pow(1.0f - c.r, V), std::pow(1.0f - c.g, V), std::pow(1.0f - c.b, V));
}

}  // namespace

// Every planned strand, grown: its start (Section 3), its direction (Eq. 3, 4), its segments (Eq. 2), then
// the look's additions (the wool drawn, its variation), each step a function above.
FiberSet growFibers(const Surface& surface, const StrandPlan& plan, const FiberSettings& s, uint64_t seed) {
    const size_t strands = plan.strands.size();
    FiberSet f;
    f.layerOpacity = plan.layerOpacity;
    f.pitch = surface.pitch;
    f.layerStart = plan.layerStart;
    f.layerKind = plan.layerKind;
    const int maxSegments = allocateStrands(f, plan);
    // A flat surface has one normal for all; any other, one per fiber.
    const bool flat = surface.flat();
    f.normal.resize(flat ? 1 : strands, surface.rootCount() ? surface.root(0).N : glm::vec3(0, 0, 1));
    f.palette = plan.palette;
    const WoolDraw wool(surface, plan, s, seed);
    std::vector<uint8_t> colourOf(wool.n ? strands : 0);  // per strand, its wool's index
    const RootMaps maps = sampleRootMaps(surface);
    if (!maps.opacity.empty()) f.opacity.resize(strands);

    const float segLen = s.segmentLength * surface.pitch;
    const uint32_t side = uint32_t(surface.footprint), strata = side * side;
    // A curved surface is visited root by root (every layer of a root, then the next root), so conform's
    // walks over the model stay on the same few triangles; strands do not depend on the order.
    std::vector<uint32_t> visit;
    if (!flat) {
        std::vector<uint32_t> start(surface.rootCount() + 1, 0);
        for (const PlannedStrand& ps : plan.strands) ++start[ps.root + 1];
        for (size_t r = 0; r < surface.rootCount(); ++r) start[r + 1] += start[r];
        visit.resize(strands);
        for (size_t i = 0; i < strands; ++i) visit[start[plan.strands[i].root]++] = uint32_t(i);
    }

    parallelFor(0, strands, [&](size_t b, size_t e) {
        std::vector<glm::vec2> noise(size_t(maxSegments) * 3 / 2 + 1);
        for (size_t o = b; o < e; ++o) {
            const size_t fi = flat ? o : visit[o];
            const PlannedStrand& ps = plan.strands[fi];
            const int L = ps.layer;
            const size_t p = ps.root;
            const uint64_t key = surface.rootKey(p);  // the random streams' key; p indexes the arrays
            const Root root = surface.root(p);
            Rng rng(seed, uint64_t(L), key);

            // Start: a random offset within the root's footprint fills the upscaled plane (Section 3).
            // Offsets are stratified over the footprint's side x side output cells: each layer takes
            // another cell of a per-root permutation, jittered inside it, so the layers of one root spread
            // over its footprint instead of clumping.
            const uint32_t cell = permutationElement(uint32_t(L) % strata, strata,
                                                     uint32_t(Rng(seed, kFootprintStream, key).next()));
            const float sx = (float(cell % side) + rng.uniform()) / float(side);
            const float sy = (float(cell / side) + rng.uniform()) / float(side);
            const glm::vec3 pos = surface.start(p, {sx, sy}) + root.N * plan.layerHeight[L];
            const StrandKind kind = plan.layerKind[L];
            const glm::vec3 D = strandDirection(root, kind, s, maps, p, rng);
            const float sigma = maps.sigma.empty() ? s.sigma : maps.sigma[p];
            glm::vec3* out = &f.positions[f.fiberStart[fi]];
            walkSegments(pos, D, sigma, ps.segments, kind, s, root, segLen, rng, noise, out);
            if (!flat) surface.conform(p, out, size_t(ps.segments) + 1);  // onto a curved surface

            f.color[fi] = wool.colour(root, p, L, key, seed, wool.n ? &colourOf[fi] : nullptr);
            if (s.variation > 0.0f) f.color[fi] = varied(f.color[fi], s.variation, L, key, seed);
            f.root[fi] = uint32_t(p);
            if (!flat) f.normal[fi] = root.N;
            if (!maps.opacity.empty()) f.opacity[fi] = maps.opacity[p];
        }
    }, 256);
    f.paletteCount.assign(wool.n, 0);
    for (const uint8_t k : colourOf) ++f.paletteCount[k];

    positionBounds(f, f.boundsMin, f.boundsMax);
    return f;
}

size_t FiberSet::layerOf(size_t fiber) const {
    return size_t(std::upper_bound(layerStart.begin(), layerStart.end(), uint32_t(fiber)) - layerStart.begin()) - 1;
}

void positionBounds(const FiberSet& f, glm::vec3& lo, glm::vec3& hi) {
    // Blocks in parallel (a serial pass over 1.66 GB of positions at a 1024 input took most of a
    // second, memory-bound); min and max are exact in any order, so the bounds are the same bits.
    constexpr size_t kBlock = size_t(1) << 16;
    const size_t n = f.positions.size(), nb = (n + kBlock - 1) / kBlock;
    std::vector<glm::vec3> blo(nb, glm::vec3(INFINITY)), bhi(nb, glm::vec3(-INFINITY));
    parallelFor(0, nb, [&](size_t b, size_t e) {
        for (size_t k = b; k < e; ++k)
            for (size_t v = k * kBlock; v < std::min(n, (k + 1) * kBlock); ++v) {
                blo[k] = glm::min(blo[k], f.positions[v]);
                bhi[k] = glm::max(bhi[k], f.positions[v]);
            }
    }, 1);
    lo = glm::vec3(INFINITY);
    hi = glm::vec3(-INFINITY);
    for (size_t k = 0; k < nb; ++k) {
        lo = glm::min(lo, blo[k]);
        hi = glm::max(hi, bhi[k]);
    }
}

}  // namespace felt
