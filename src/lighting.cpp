// Bake the paper's matte lighting into the vertex colours (Eq. 5).
#include "felt.h"

#include "shadow_lookup.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace felt {

glm::vec3 viewerDirection(float azimuthDeg, float elevationDeg) {
    const float az = glm::radians(azimuthDeg), el = glm::radians(elevationDeg);
    // The third row of R = Rx(el) Ry(az): the world direction that the view's +Z (toward the eye) is.
    return {-std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el)};
}

LitFibers bakeLighting(const FiberSet& fibers, const ShadowGrid& grid, const LightSettings& light, const Model* core) {
    LitFibers lit;
    const size_t nv = fibers.vertexCount();
    lit.settings = light;
    lit.sculpture = core != nullptr;
    lit.light.resize(nv);           // BigArray: left untouched here, first touched by the parallel loop
    const bool wool = light.response == Response::Wool, sheen = light.sheen > 0.0f;
    if (sheen) lit.highlight.resize(nv);
    if (wool) lit.logAbsorb.resize(fibers.fiberCount());  // per fiber, by the parallel loop below
    lit.layerOpacity = fibers.layerOpacity;
    if (!fibers.opacity.empty()) {
        // An opacity map's per-strand alpha on each of its vertices.
        lit.alpha.resize(nv);
        parallelFor(0, fibers.fiberCount(), [&](size_t b, size_t e) {
            for (size_t f = b; f < e; ++f)
                for (uint32_t v = fibers.fiberStart[f]; v < fibers.fiberStart[f + 1]; ++v) lit.alpha[v] = fibers.opacity[f];
        }, 4096);
    }
    // A grid without extinction (no self-shadowing) has T = 1 everywhere: no lookups needed.
    const bool useGrid = grid.extinction > 0.0f && !grid.transmittance.empty();
    const glm::vec3* P = fibers.positions.data();
    float* Tv = lit.light.data();
    float* Hv = lit.highlight.data();
    glm::vec3* logAbs = lit.logAbsorb.data();
    // The trilinear lookup is inlined here (not a call per vertex into shadow.cpp): 8.65 M vertices.
    // The fiber array runs layer by layer, each layer sweeping the whole grid, so plain index order would
    // miss the cache on most lookups.
    // Within a band, the grid's order runs layer after layer across the whole width of the lattice, so
    // on a large piece each layer's sweep of the band's columns falls out of the cache (at 1024 x 1024 a
    // band is 4x wider than at the paper's size). The lighting visits fibers by tiles of kTile x kTile
    // columns of their first vertex instead (a counting sort, stable: fiber order within a tile), a
    // working set that fits the cache for all of a tile's layers. Each vertex's light is its own, so the
    // order changes no value.
    const bool ordered = useGrid && fibers.fiberCount() > 0;
    BigArray<uint32_t> tileOrder;
    if (ordered) {
        constexpr int kTile = 32;
        const int tx = std::max(1, (grid.dims.x + kTile - 1) / kTile), ty = std::max(1, (grid.dims.y + kTile - 1) / kTile);
        const size_t nf = fibers.fiberCount();
        BigArray<uint32_t> tileOf(nf);
        parallelFor(0, nf, [&](size_t b, size_t e) {
            for (size_t f = b; f < e; ++f) {
                const glm::vec3 d = fibers.positions[fibers.fiberStart[f]] - grid.origin;
                const int i = std::clamp(int(std::floor(glm::dot(d, grid.axisU) / grid.voxel)) - grid.offset.x, 0, grid.dims.x - 1) / kTile;
                const int j = std::clamp(int(std::floor(glm::dot(d, grid.axisV) / grid.voxel)) - grid.offset.y, 0, grid.dims.y - 1) / kTile;
                tileOf[f] = uint32_t(j * tx + i);
            }
        }, 4096);
        std::vector<uint32_t> fill(size_t(tx) * ty + 1, 0);
        for (size_t f = 0; f < nf; ++f) ++fill[tileOf[f] + 1];
        for (size_t t = 1; t < fill.size(); ++t) fill[t] += fill[t - 1];
        tileOrder.resize(nf);
        for (size_t f = 0; f < nf; ++f) tileOrder[fill[tileOf[f]]++] = uint32_t(f);
    }
    const uint32_t* order = tileOrder.data();
    // The sheen (Kajiya and Kay 1989, the specular term of a thin cylinder): sin(tangent, H)^p, H the half
    // vector of the light and the viewer. A shiny fibre does not reflect more light than a matte one, it
    // sends more of it toward the viewer where its tangent lies across H and less elsewhere: the lobe is
    // normalised by its mean over these strands' own tangents (every stride-th strand, in order: the same
    // at any thread count), and the lit colour takes a gain 1 - X + X lobe / mean (LitFibers::sheenGain).
    // The mean light, so the picture's colour and lightness, stays the matte felt's; the highlight is where
    // the strands run across H, and follows them.
    const glm::vec3 toLightU = -grid.axisW;  // unit
    const glm::vec3 halfU = glm::normalize(toLightU + glm::normalize(light.toViewer));  // Kajiya-Kay's H
    auto lobeAt = [halfU, sheenExp = light.sheenExponent](const glm::vec3& t) {  // sin(t, H)^p; -1: no tangent
        const float tt = glm::dot(t, t);
        if (!(tt > 0.0f)) return -1.0f;
        const float th = glm::dot(t, halfU);
        return std::pow(std::max(0.0f, 1.0f - th * th / tt), 0.5f * sheenExp);
    };
    float lobeMean = 1.0f;
    if (sheen) {
        double sum = 0.0;
        size_t n = 0;
        const size_t nf = fibers.fiberCount(), stride = nf / 8192 + 1;
        for (size_t f = 0; f < nf; f += stride)
            for (uint32_t v = fibers.fiberStart[f], v0 = v, v1 = fibers.fiberStart[f + 1]; v < v1; ++v) {
                const float l = lobeAt(P[std::min(v + 1, v1 - 1)] - P[v > v0 ? v - 1 : v0]);
                if (l >= 0.0f) sum += l, ++n;
            }
        lobeMean = n && sum > 0.0 ? float(sum / double(n)) : 1.0f;
    }
    const detail::TransmittanceLookup lookup(grid);
    const uint32_t* start = fibers.fiberStart.data();
    parallelFor(0, fibers.fiberCount(), [&, useGrid, ordered, order, start, P, Tv, Hv, logAbs, lobeMean](size_t b, size_t e) {
        const detail::TransmittanceLookup L = lookup;  // by value, like the pointers: the stores cannot alias them
        const float kk = light.fiberShading, sheenK = light.sheen;
        const glm::vec3 toLight = toLightU;
        for (size_t o = b; o < e; ++o) {
            const size_t f = ordered ? order[o] : o;
            const uint32_t v0 = start[f], v1 = start[f + 1];
            if (logAbs) {
                // The wool response's log2 of what the strand absorbs, 1 - c. White absorbs nothing: 1e-30
                // keeps the log finite (-99.7), so no light (k = 0) is black.
                const glm::vec3 a = glm::max(1.0f - glm::clamp(fibers.color[f], 0.0f, 1.0f), 1e-30f);
                logAbs[f] = {std::log2(a.r), std::log2(a.g), std::log2(a.b)};
            }
            if (kk == 0.0f && sheenK == 0.0f) {
                for (uint32_t v = v0; v < v1; ++v) Tv[v] = useGrid ? L(P[v]) : 1.0f;
                continue;
            }
            for (uint32_t v = v0; v < v1; ++v) {
                float T = useGrid ? L(P[v]) : 1.0f;
                // The strand's tangent here (a central difference), for the fibre terms only.
                const glm::vec3 t = P[std::min(v + 1, v1 - 1)] - P[v > v0 ? v - 1 : v0];
                const float tt = glm::dot(t, t);
                if (kk > 0.0f && v1 - v0 > 1) {
                    // Kajiya-Kay diffuse: sin of the angle between the strand's tangent here and the light.
                    const float tl = glm::dot(t, toLight);
                    const float sin2 = tt > 0.0f ? std::max(0.0f, 1.0f - tl * tl / tt) : 1.0f;
                    T *= (1.0f - kk) + kk * std::sqrt(sin2);
                }
                Tv[v] = T;
                // Kajiya-Kay specular (the sheen): the lobe over its mean (LitFibers::sheenGain makes the gain).
                if (sheenK > 0.0f) {
                    const float l = lobeAt(t);
                    Hv[v] = l < 0.0f ? 1.0f : l / lobeMean;
                }
            }
        }
    }, 1024);
    if (core) {
        // The core under the felt: the same light, with T looked up just outside the surface (past the
        // core's one-cell bias and half a cell more), so the body does not shadow its own skin.
        lit.coreLight.resize(core->positions.size());
        const float out = 1.5f * grid.voxel;
        parallelFor(0, core->positions.size(), [&](size_t b, size_t e) {
            for (size_t v = b; v < e; ++v) {
                const float T = useGrid ? sampleTransmittance(grid, core->positions[v] + core->normals[v] * out) : 1.0f;
                lit.coreLight[v] = light.exposure * (light.ambient + T * light.diffuse);  // Eq. 5, without the colour
            }
        }, 4096);
    }
    return lit;
}

}  // namespace felt
