// glTF 2.0 (.glb) export of the fibers: one node and mesh per felt layer, bottom to top (the painter's
// order seen from the front), baked Eq. 5 lighting in COLOR_0, unlit blended material. A layer's mesh has
// one primitive per chunk: its fibers in order, cut (between fibers) into runs of at most
// ExportSettings::chunkVertices fibre vertices. Bounded chunks keep every encoder's working memory small
// (and in the heap it reuses: Draco's cost per vertex grew with the buffer's size, 51x at 16x the
// vertices), and give the encoders parallel work; the cut depends only on the layer, never on threads.
//
//   --compress draco    KHR_draco_mesh_compression. Lines go in Draco's *sequential triangular mesh* form:
//                       the LINES index list taken three at a time as "faces" (padded with zero-length
//                       segments). Outside the extension's letter (TRIANGLES/TRIANGLE_STRIP only) but the
//                       form that three.js, model-viewer and glTF-Transform decode (tests/js/*_check.mjs;
//                       Debian's Blender 3.4 decodes no Draco at all: its libextern_draco.so is missing,
//                       tests/cmake/clients.cmake); point clouds, the kd-tree
//                       method (reorders points) and edgebreaker (drops degenerate faces) all break.
//                       Babylon.js rejects Draco on non-triangle primitives. glTF-Validator does not decode
//                       Draco, so it cannot judge these buffers: every buffer is decoded once here and
//                       checked against the source before we return.
//   --compress meshopt  EXT_meshopt_compression + KHR_mesh_quantization (spec-conformant for lines); ribbons'
//                       indices in its TRIANGLES codec, lines' in INDICES.
//   --compress none     plain glTF.
//   --geometry ribbons  each fiber a flat triangle strip facing +Z (as an indexed TRIANGLES list).
//                       With Draco, a layer's strand alpha is its material's (baseColorFactor alpha, one
//                       material per distinct opacity) and COLOR_0 is RGB: Babylon.js (9.28) never sets
//                       hasVertexAlpha on a Draco-decoded mesh (its KHR_draco_mesh_compression loader
//                       replaces the path that sets it from a VEC4 COLOR_0), so a vertex alpha is lost
//                       there; a material's alpha every client reads. alphaInMaterial() (not with an
//                       opacity map: a strand's own alpha stays in COLOR_0).
//   --colors            COLOR_0 as normalized bytes, normalized shorts or floats (auto: floats for none,
//                       which Godot 3.2 reads right where it reads normalized integers as 0 or 1; bytes
//                       for meshopt; Draco always bytes). (--geometry shells: exporters/shells.cpp.)
//
// GlbStats, as written: primitives = one per chunk (at the paper's size six per layer); vertices = the sum of the POSITION
// accessors' counts (what a decoder hands the GPU: for Draco the decoded point count; ribbons have two
// per fiber vertex); indices = the sum of the index accessors' counts (Draco lines include the zero-length
// padding pairs, at most 4 per primitive); bytes = the file's size.
//
// The GLB is written by hand (gltfpack style): tinygltf cannot express meshopt's fallback buffer, and a
// hand-written writer gives byte-exact, deterministic output for every mode.
#include "felt.h"
#include "glb_internal.h"
#include "json.h"

#include <draco/compression/config/compression_shared.h>
#include <draco/compression/decode.h>
#include <draco/compression/expert_encode.h>
#include <draco/mesh/mesh.h>
#include <meshoptimizer.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <type_traits>

#include <fcntl.h>
#include <unistd.h>

namespace felt {

namespace {

constexpr int kModeLines = 1, kModeTriangles = 4;
constexpr int kUnsignedByte = 5121, kUnsignedShort = 5123, kUnsignedInt = 5125, kFloat = 5126;

// One chunk's geometry as written: vertices local to the chunk, indices into them. Built, encoded and
// freed chunk by chunk in plain (malloc) vectors, so that the next chunk on the same thread reuses the
// pages (the CLI keeps freed memory in the heap: keepFreedMemory, util.h): a first-touch page fault can
// cost more than the encoding work per vertex (felt_touch, bench/touch.cpp, measures both on a machine).
struct LayerGeom {
    int layer = 0;
    StrandKind kind = StrandKind::Undirected;
    int mode = kModeLines;
    const glm::vec3* pos = nullptr; // world metres: lines point into FiberSet.positions, ribbons at ownPos
    size_t n = 0;                   // vertices
    std::vector<glm::vec3> ownPos;
    std::vector<uint32_t> rgba;     // RGBA8, r in the low byte (memory order r, g, b, a)
    std::vector<uint8_t> wide;      // --colors u16 / float (not Draco): COLOR_0 as written, colorStride bytes each
    int colorStride = 4;
    std::vector<uint32_t> idx;
    glm::vec3 lo{FLT_MAX}, hi{-FLT_MAX};  // bounds of pos[0, n)
    size_t segments = 0;            // lines' segments, ribbons' quads
};

uint32_t packColor(glm::vec4 c) {
    // COLOR_0 is linear (glTF), so no transfer curve; Eq. 5 can exceed 1 under strong light: clamp.
    auto b = [](float v) { return uint32_t(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f); };
    return b(c.r) | b(c.g) << 8 | b(c.b) << 16 | b(c.a) << 24;
}

// Draco ribbons: the strand alpha in the layer's material and COLOR_0 as RGB (see the file comment).
// Draco lines keep the alpha in COLOR_0: Babylon.js refuses Draco lines whatever their colours, and the
// default output stays as it was.
// An opacity map gives every strand its own alpha, which a material cannot hold: then COLOR_0 keeps it
// (and Babylon.js draws those Draco ribbons opaque).
bool alphaInMaterial(const ExportSettings& s, const LitFibers& lit) {
    return s.compress == Compression::Draco && s.geometry == Geometry::Ribbons && lit.alpha.empty();
}

// COLOR_0 in the wider encodings, from the lit colour itself (not the byte): no 8-bit banding.
bool wideColors(const ExportSettings& s) { return resolvedColors(s.colors, s.compress) != ColorFormat::U8; }
int colorStrideOf(const ExportSettings& s) { return !wideColors(s) ? 4 : resolvedColors(s.colors, s.compress) == ColorFormat::U16 ? 8 : 16; }
void putWide(LayerGeom& g, size_t i, glm::vec4 c) {
    uint8_t* d = g.wide.data() + i * size_t(g.colorStride);
    for (int k = 0; k < 4; ++k) {
        const float v = std::clamp(c[k], 0.0f, 1.0f);
        if (g.colorStride == 8) {
            const uint16_t q = uint16_t(v * 65535.0f + 0.5f);
            std::memcpy(d + 2 * k, &q, 2);
        } else {
            std::memcpy(d + 4 * k, &v, 4);
        }
    }
}

// The two ribbon vertices of each vertex v of fiber fi: offset by +-h across the strand in the plane of
// its root's surface (side = N x tangent, central differences, the tangent projected onto that plane),
// so the strip faces N. A strand running along N keeps the previous side.
template <class Sink>
void ribbonFiber(const FiberSet& f, uint32_t fi, float h, Sink&& sink) {
    const uint32_t a = f.fiberStart[fi], b = f.fiberStart[fi + 1];
    const glm::vec3 N = f.normalOf(fi);
    glm::vec3 lastSide = glm::cross(N, glm::vec3(1, 0, 0));
    if (!(glm::dot(lastSide, lastSide) > 0.25f)) lastSide = glm::cross(N, glm::vec3(0, 1, 0));
    lastSide = glm::normalize(lastSide);
    for (uint32_t v = a; v < b; ++v) {
        const glm::vec3 t = f.positions[std::min(v + 1, b - 1)] - f.positions[v > a ? v - 1 : a];
        const glm::vec3 tp = t - N * glm::dot(N, t);
        const float len = std::sqrt(glm::dot(tp, tp));
        if (len > 1e-12f) lastSide = glm::cross(N, tp) / len;
        const glm::vec3 off = lastSide * h;
        sink(v, f.positions[v] - off, f.positions[v] + off);
    }
}

// Bounds of what layer L will write (the shared quantisation grid needs them before any layer encodes;
// buildLayer takes them as the layer's own).
// sel: only its written vertices (GlbSelection; null: all).
bool written(const GlbSelection* sel, uint32_t v) { return !sel || (sel->flags[v] & GlbSelection::kWritten); }

void layerBounds(const FiberSet& f, size_t L, const ExportSettings& s, glm::vec3& lo, glm::vec3& hi, const GlbSelection* sel) {
    const uint32_t fb = f.layerStart[L], fe = f.layerStart[L + 1];
    lo = glm::vec3(FLT_MAX);
    hi = glm::vec3(-FLT_MAX);
    if (s.geometry == Geometry::Lines) {
        for (uint32_t v = f.fiberStart[fb]; v < f.fiberStart[fe]; ++v) {
            if (!written(sel, v)) continue;
            lo = glm::min(lo, f.positions[v]);
            hi = glm::max(hi, f.positions[v]);
        }
        return;
    }
    const float h = 0.5f * s.ribbonWidth * f.pitch;
    for (uint32_t fi = fb; fi < fe; ++fi)
        ribbonFiber(f, fi, h, [&](uint32_t v, glm::vec3 r, glm::vec3 l) {
            if (!written(sel, v)) return;
            lo = glm::min(lo, glm::min(r, l));
            hi = glm::max(hi, glm::max(r, l));
        });
}

// buildChunk's lines and ribbons of a selection: its written vertices (positions, colours) in order, a
// kJoined vertex joined to the next one written (the same fiber's next).
void buildSelectedChunk(LayerGeom& g, const FiberSet& f, const LitFibers& lit, size_t L, uint32_t fb, uint32_t fe,
                        const ExportSettings& s, const GlbSelection& sel) {
    const bool lines = s.geometry == Geometry::Lines;
    const int per = lines ? 1 : 2;
    size_t nw = 0;
    for (uint32_t fi = fb; fi < fe; ++fi) nw += sel.fiberVertices[fi];
    g.mode = lines ? kModeLines : kModeTriangles;
    g.ownPos.resize(per * nw);
    g.pos = g.ownPos.data();
    g.n = per * nw;
    g.rgba.resize(per * nw);
    if (wideColors(s)) {
        g.colorStride = colorStrideOf(s);
        g.wide.resize(per * nw * size_t(g.colorStride));
    }
    size_t k = 0;
    auto put = [&](uint32_t v, uint32_t fi, glm::vec3 p) {
        g.ownPos[k] = p;
        g.lo = glm::min(g.lo, p);
        g.hi = glm::max(g.hi, p);
        const glm::vec4 c = lit.rgba(f, v, fi, L);
        g.rgba[k] = packColor(c);
        if (!g.wide.empty()) putWide(g, k, c);
        ++k;
    };
    const float h = 0.5f * s.ribbonWidth * f.pitch;
    for (uint32_t fi = fb; fi < fe; ++fi) {
        const size_t first = k / size_t(per);
        if (lines) {
            for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v)
                if (written(&sel, v)) put(v, fi, f.positions[v]);
        } else {
            ribbonFiber(f, fi, h, [&](uint32_t v, glm::vec3 right, glm::vec3 left) {
                if (!written(&sel, v)) return;
                put(v, fi, right);
                put(v, fi, left);
            });
        }
        uint32_t o = uint32_t(first);
        for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) {
            if (!written(&sel, v)) continue;
            if (sel.flags[v] & GlbSelection::kJoined) {
                if (lines) {
                    g.idx.push_back(o);
                    g.idx.push_back(o + 1);
                } else {
                    const uint32_t q = 2 * o;
                    for (uint32_t t : {q, q + 2, q + 1, q + 1, q + 2, q + 3}) g.idx.push_back(t);
                }
            }
            ++o;
        }
    }
}

// Builds fibers [fb, fe) of layer L, one chunk. Lines: a fiber of n vertices gives n-1 segments (v, v+1).
// Ribbons: each vertex becomes a pair offset by +-halfWidth across the strand in its surface's plane, so
// the strip faces the surface normal N; two counter-clockwise (seen from N) triangles per segment.
void buildChunk(LayerGeom& g, const FiberSet& f, const LitFibers& lit, size_t L, uint32_t fb, uint32_t fe, const ExportSettings& s,
                const GlbSelection* sel) {
    g.layer = int(L);
    g.kind = f.layerKind[L];
    const uint32_t v0 = f.fiberStart[fb], v1 = f.fiberStart[fe];
    const size_t nv = v1 - v0, segs = nv - (fe - fb);
    g.lo = glm::vec3(FLT_MAX);
    g.hi = glm::vec3(-FLT_MAX);
    if (sel) {
        buildSelectedChunk(g, f, lit, L, fb, fe, s, *sel);
    } else if (s.geometry == Geometry::Lines) {
        g.mode = kModeLines;
        g.pos = f.positions.data() + v0;
        g.n = nv;
        for (size_t v = 0; v < nv; ++v) {
            g.lo = glm::min(g.lo, g.pos[v]);
            g.hi = glm::max(g.hi, g.pos[v]);
        }
        g.rgba.resize(nv);
        if (wideColors(s)) {
            g.colorStride = colorStrideOf(s);
            g.wide.resize(nv * size_t(g.colorStride));
        }
        for (uint32_t fi = fb; fi < fe; ++fi)
            for (uint32_t v = f.fiberStart[fi]; v < f.fiberStart[fi + 1]; ++v) {
                const glm::vec4 c = lit.rgba(f, v, fi, L);
                g.rgba[v - v0] = packColor(c);
                if (!g.wide.empty()) putWide(g, v - v0, c);
            }
        g.idx.resize(2 * segs);
        size_t k = 0;
        for (uint32_t fi = fb; fi < fe; ++fi)
            for (uint32_t v = f.fiberStart[fi] - v0; v + 1 < f.fiberStart[fi + 1] - v0; ++v) {
                g.idx[k++] = v;
                g.idx[k++] = v + 1;
            }
    } else {
        g.mode = kModeTriangles;
        const float h = 0.5f * s.ribbonWidth * f.pitch;
        g.ownPos.resize(2 * nv);
        g.pos = g.ownPos.data();
        g.n = 2 * nv;
        g.rgba.resize(2 * nv);
        g.idx.resize(6 * segs);
        if (wideColors(s)) {
            g.colorStride = colorStrideOf(s);
            g.wide.resize(2 * nv * size_t(g.colorStride));
        }
        size_t k = 0;
        for (uint32_t fi = fb; fi < fe; ++fi) {
            const uint32_t a = f.fiberStart[fi], b = f.fiberStart[fi + 1];
            ribbonFiber(f, fi, h, [&](uint32_t v, glm::vec3 right, glm::vec3 left) {
                const size_t o = 2 * size_t(v - v0);
                g.ownPos[o] = right;
                g.ownPos[o + 1] = left;
                g.lo = glm::min(g.lo, glm::min(right, left));
                g.hi = glm::max(g.hi, glm::max(right, left));
                const glm::vec4 c = lit.rgba(f, v, fi, L);
                g.rgba[o] = g.rgba[o + 1] = packColor(c);
                if (!g.wide.empty()) {
                    putWide(g, o, c);
                    putWide(g, o + 1, c);
                }
            });
            for (uint32_t v = a; v + 1 < b; ++v) {
                const uint32_t o = 2 * (v - v0);
                const uint32_t tri[6] = {o, o + 2, o + 1, o + 1, o + 2, o + 3};
                for (uint32_t t : tri) g.idx[k++] = t;
            }
        }
    }
}

// A shared quantisation grid over the whole object: q = round((p - origin) / step), q in [0, 2^bits - 1]
// on every axis (one uniform step, so the dequantising node scale is uniform).
struct Grid {
    glm::vec3 origin{0.0f};
    float range = 1.0f;   // extent of the longest axis
    int bits = 14;
    double step() const { return double(range) / double((1 << bits) - 1); }
};

// ------------------------------------------------------------------------------------------------
// What one chunk (a primitive) contributes to the file: up to three byte runs in the BIN chunk (each padded to 4
// bytes when written) and the accessor facts.

constexpr uint64_t kNotSpooled = ~uint64_t(0);

struct LayerOut {
    // none: pos, col, idx. meshopt: the compressed pos, col, idx. draco: [0] is the Draco buffer.
    const uint8_t* data[3] = {nullptr, nullptr, nullptr};
    size_t length[3] = {0, 0, 0};
    int runs = 0;
    BigArray<uint8_t> own[3];        // storage for runs that are not views of the layer's geometry
    size_t vertices = 0, indices = 0;
    int indexType = kUnsignedInt;
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};  // POSITION min/max as stored (decoded, or quantised)
    size_t rawLength[3] = {0, 0, 0}; // meshopt: uncompressed view lengths in the fallback buffer
    int rawStride[3] = {0, 0, 0};
    uint32_t dracoPosId = 0, dracoColId = 0;
    uint64_t spoolAt[3] = {kNotSpooled, kNotSpooled, kNotSpooled};  // a run moved to the Spool: its offset there

    void run(const void* p, size_t n) { data[runs] = static_cast<const uint8_t*>(p); length[runs++] = n; }
    void ownRun(size_t n) { run(own[runs].data(), n); }   // own[runs] filled, then shrunk to n
};

size_t padded(size_t n) { return (n + 3) & ~size_t(3); }

// Where a chunk's encoded runs wait for the file, once the chunk is done: a scratch file beside the
// output (the output's own disk) without a name (openScratchFile: O_TMPFILE, or a random name unlinked
// as soon as it is open), so it is gone however the process ends, and no link planted at a name it
// could have had is followed. The GLB's JSON, which comes first in the file, needs every run's length, so the runs cannot go
// straight to the file; held in memory they were the whole file (449 MB at a 1024 x 1024 input, 0.45
// GB of the peak). Chunks append in any order; writeFile copies them back in the file's order.
class Spool {
public:
    explicit Spool(const std::string& path) : path_(path) {
        fd_ = openScratchFile(std::filesystem::path(path).parent_path().string());
        if (fd_ < 0) fail(errno);
    }
    ~Spool() { if (fd_ >= 0) ::close(fd_); }
    Spool(const Spool&) = delete;
    Spool& operator=(const Spool&) = delete;

    uint64_t append(const void* p, size_t n) {
        const std::lock_guard<std::mutex> lock(m_);
        const uint64_t at = size_;
        for (size_t done = 0; done < n;) {
            const ssize_t w = ::pwrite(fd_, static_cast<const char*>(p) + done, n - done, off_t(at + done));
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) fail(w < 0 ? errno : ENOSPC);
            done += size_t(w);
        }
        size_ += n;
        return at;
    }
    // Bytes [at, at + n) of the spool, to fp, through one 4 MiB buffer (one thread: the writer).
    bool copyTo(std::FILE* fp, uint64_t at, size_t n) {
        if (buf_.empty()) buf_.resize(kCopyBytes);
        for (size_t done = 0; done < n;) {
            const ssize_t r = ::pread(fd_, buf_.data(), std::min(buf_.size(), n - done), off_t(at + done));
            if (r < 0 && errno == EINTR) continue;
            if (r <= 0) { errno = r < 0 ? errno : EIO; return false; }
            if (std::fwrite(buf_.data(), 1, size_t(r), fp) != size_t(r)) return false;
            done += size_t(r);
        }
        return true;
    }

private:
    [[noreturn]] void fail(int err) const {
        throw Error(Phase::Output, "cannot write '" + path_ + "': its scratch file: " + std::strerror(err));
    }
    static constexpr size_t kCopyBytes = size_t(4) << 20;
    std::string path_;
    int fd_ = -1;
    std::mutex m_;
    uint64_t size_ = 0;
    std::vector<char> buf_;  // copyTo's
};

int indexTypeFor(size_t vertices) { return vertices <= 65535 ? kUnsignedShort : kUnsignedInt; }

void encodeNone(LayerOut& o, const LayerGeom& g) {
    o.vertices = g.n;
    o.indices = g.idx.size();
    o.indexType = indexTypeFor(o.vertices);
    for (int k = 0; k < 3; ++k) { o.lo[k] = g.lo[k]; o.hi[k] = g.hi[k]; }
    o.run(g.pos, g.n * 12);
    if (g.wide.empty()) o.run(g.rgba.data(), g.n * 4);
    else o.run(g.wide.data(), g.wide.size());
    if (o.indexType == kUnsignedShort) {
        o.own[2].resize(g.idx.size() * 2);
        uint16_t* d = reinterpret_cast<uint16_t*>(o.own[2].data());
        for (size_t i = 0; i < g.idx.size(); ++i) d[i] = uint16_t(g.idx[i]);
        o.ownRun(o.own[2].size());
    } else {
        o.run(g.idx.data(), g.idx.size() * 4);
    }
}

// Meshopt: positions as uint16 integers on the shared grid (KHR_mesh_quantization; the node's
// translation/scale maps them back to metres), padded to 8 bytes (attribute strides are multiples of 4,
// as the meshopt vertex codec also requires).
void encodeMeshopt(LayerOut& o, const LayerGeom& g, const Grid& grid) {
    const size_t n = g.n;
    o.vertices = n;
    o.indices = g.idx.size();
    o.indexType = indexTypeFor(n);
    const double inv = 1.0 / grid.step();
    const int qmax = (1 << grid.bits) - 1;
    std::vector<uint16_t> q(4 * n);
    int lo[3] = {qmax, qmax, qmax}, hi[3] = {0, 0, 0};
    for (size_t v = 0; v < n; ++v) {
        for (int k = 0; k < 3; ++k) {
            const int x = std::clamp(int((double(g.pos[v][k]) - double(grid.origin[k])) * inv + 0.5), 0, qmax);
            q[4 * v + k] = uint16_t(x);
            lo[k] = std::min(lo[k], x);
            hi[k] = std::max(hi[k], x);
        }
        q[4 * v + 3] = 0;
    }
    for (int k = 0; k < 3; ++k) { o.lo[k] = lo[k]; o.hi[k] = hi[k]; }

    o.own[0].resize(meshopt_encodeVertexBufferBound(n, 8));
    o.ownRun(meshopt_encodeVertexBuffer(o.own[0].data(), o.own[0].size(), q.data(), n, 8));
    o.rawLength[0] = n * 8;
    o.rawStride[0] = 8;

    const size_t cs = size_t(g.colorStride);
    o.own[1].resize(meshopt_encodeVertexBufferBound(n, cs));
    o.ownRun(meshopt_encodeVertexBuffer(o.own[1].data(), o.own[1].size(), g.wide.empty() ? static_cast<const void*>(g.rgba.data()) : g.wide.data(), n, cs));
    o.rawLength[1] = n * cs;
    o.rawStride[1] = int(cs);

    // Ribbons: mode TRIANGLES, meshoptimizer's triangle codec (its edge cache codes a strip's next
    // triangle, which shares an edge with the last, in about a byte; gltfpack's choice): at 128 px a third
    // of the index bytes of the INDICES codec. It may rotate a triangle's indices (winding kept). Lines:
    // mode INDICES, the codec for index data that is not a triangle list.
    const int isz = o.indexType == kUnsignedShort ? 2 : 4;
    const bool tri = g.mode == kModeTriangles;
    o.own[2].resize(tri ? meshopt_encodeIndexBufferBound(g.idx.size(), n) : meshopt_encodeIndexSequenceBound(g.idx.size(), n));
    const size_t len = tri ? meshopt_encodeIndexBuffer(o.own[2].data(), o.own[2].size(), g.idx.data(), g.idx.size())
                           : meshopt_encodeIndexSequence(o.own[2].data(), o.own[2].size(), g.idx.data(), g.idx.size());
    if (len == 0 && !g.idx.empty()) throw Error(Phase::Internal, "meshopt index encoding failed");
    o.ownRun(len);
    o.rawLength[2] = g.idx.size() * isz;
    o.rawStride[2] = isz;
}

// Draco: see the file comment for why this exact form. Colours stay lossless (uint8 attribute, no
// quantisation); positions use the shared grid through explicit quantisation.
// rgb: COLOR_0 as three bytes (alphaInMaterial), the alpha byte dropped.
void encodeDraco(LayerOut& o, const LayerGeom& g, const Grid& grid, const std::string& path, bool rgb) {
    auto fail = [&](const std::string& what) {
        return Error(Phase::Internal, "cannot write '" + path + "': layer " + std::to_string(g.layer) + ": " + what);
    };
    const size_t n = g.n;
    // The index list taken three at a time, padded with zero-length segments (0, 0) to a multiple of 3.
    const size_t nidx = g.idx.size() + 2 * (g.idx.size() % 3);
    auto index = [&](size_t i) { return i < g.idx.size() ? g.idx[i] : 0u; };
    const size_t faces = nidx / 3;

    // The Draco mesh, its encoder and their working copies live only in this block: gone before the
    // decode check builds its own, so a chunk's peak is one of them, not both.
    o.vertices = n;
    o.indices = nidx;
    o.indexType = indexTypeFor(n);
    const int cn = rgb ? 3 : 4;
    size_t len = 0;
    {
        draco::Mesh mesh;
        mesh.set_num_points(uint32_t(n));
        draco::GeometryAttribute pa;
        pa.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
        const int posId = mesh.AddAttribute(pa, true, uint32_t(n));
        draco::GeometryAttribute ca;
        ca.Init(draco::GeometryAttribute::COLOR, nullptr, int8_t(cn), draco::DT_UINT8, true, cn, 0);
        const int colId = mesh.AddAttribute(ca, true, uint32_t(n));
        if (posId < 0 || colId < 0) throw fail("Draco attribute setup failed");
        mesh.attribute(posId)->buffer()->Write(0, g.pos, n * 12);
        if (rgb) {
            std::vector<uint8_t> c3(3 * n);
            for (size_t v = 0; v < n; ++v) std::memcpy(&c3[3 * v], &g.rgba[v], 3);  // r, g, b: the low bytes
            mesh.attribute(colId)->buffer()->Write(0, c3.data(), 3 * n);
        } else {
            mesh.attribute(colId)->buffer()->Write(0, g.rgba.data(), n * 4);
        }
        mesh.SetNumFaces(faces);
        for (size_t t = 0; t < faces; ++t)
            mesh.SetFace(draco::FaceIndex(uint32_t(t)), {draco::PointIndex(index(3 * t)), draco::PointIndex(index(3 * t + 1)),
                                                         draco::PointIndex(index(3 * t + 2))});

        draco::ExpertEncoder enc(mesh);
        enc.SetEncodingMethod(draco::MESH_SEQUENTIAL_ENCODING);  // keeps point order and degenerate faces
        enc.options().SetGlobalBool("compress_connectivity", true);
        enc.SetAttributeExplicitQuantization(posId, grid.bits, 3, &grid.origin.x, grid.range);
        if (!enc.SetAttributePredictionScheme(posId, draco::PREDICTION_DIFFERENCE).ok() ||
            !enc.SetAttributePredictionScheme(colId, draco::PREDICTION_DIFFERENCE).ok())
            throw fail("Draco prediction setup failed");
        draco::EncoderBuffer eb;
        if (draco::Status st = enc.EncodeToBuffer(&eb); !st.ok()) throw fail(std::string("Draco encoding failed: ") + st.error_msg());

        o.dracoPosId = mesh.attribute(posId)->unique_id();
        o.dracoColId = mesh.attribute(colId)->unique_id();
        // Draco's sequential decoder refuses a buffer shorter than 3 bytes per face after the face count
        // (an "unreasonably high" face count), which well-compressed regular connectivity (ribbons, low
        // --position-bits) undercuts; trailing zero bytes satisfy it, and decoders ignore them.
        len = std::max(eb.size(), 3 * faces + 64);
        o.own[0].resize(len);
        std::memcpy(o.own[0].data(), eb.data(), eb.size());
        std::memset(o.own[0].data() + eb.size(), 0, len - eb.size());
    }
    o.ownRun(len);

    // Decode what we wrote and hold it against the source: the accessors must describe the decoded data.
    draco::DecoderBuffer db;
    db.Init(reinterpret_cast<const char*>(o.own[0].data()), len);
    draco::Decoder dec;
    auto res = dec.DecodeMeshFromBuffer(&db);
    if (!res.ok()) throw fail(std::string("Draco decode check failed: ") + res.status().error_msg());
    const std::unique_ptr<draco::Mesh> m = std::move(res).value();
    const draco::PointAttribute* dp = m->GetAttributeByUniqueId(o.dracoPosId);
    const draco::PointAttribute* dc = m->GetAttributeByUniqueId(o.dracoColId);
    if (m->num_points() != n || m->num_faces() != faces || !dp || !dc || dp->data_type() != draco::DT_FLOAT32 ||
        dp->num_components() != 3 || dc->data_type() != draco::DT_UINT8 || dc->num_components() != cn)
        throw fail("Draco decode check: decoded mesh has another shape than the source");
    for (size_t t = 0; t < faces; ++t) {
        const draco::Mesh::Face& fc = m->face(draco::FaceIndex(uint32_t(t)));
        for (int j = 0; j < 3; ++j)
            if (fc[j].value() != index(3 * t + j)) throw fail("Draco decode check: index " + std::to_string(3 * t + j) + " differs");
    }
    const double tol = 0.5 * grid.step() + 8.0 * FLT_EPSILON * (std::fabs(double(grid.origin.x)) + std::fabs(double(grid.origin.y)) +
                                                                std::fabs(double(grid.origin.z)) + grid.range);
    float lo[3] = {FLT_MAX, FLT_MAX, FLT_MAX}, hi[3] = {-FLT_MAX, -FLT_MAX, -FLT_MAX};
    for (size_t v = 0; v < n; ++v) {
        float p[3];
        uint32_t c = 0;
        std::memcpy(p, dp->GetAddressOfMappedIndex(draco::PointIndex(uint32_t(v))), 12);
        std::memcpy(&c, dc->GetAddressOfMappedIndex(draco::PointIndex(uint32_t(v))), size_t(cn));
        for (int k = 0; k < 3; ++k) {
            if (!(std::fabs(double(p[k]) - double(g.pos[v][k])) <= tol))
                throw fail("Draco decode check: vertex " + std::to_string(v) + " moved more than half a quantisation step");
            lo[k] = std::min(lo[k], p[k]);
            hi[k] = std::max(hi[k], p[k]);
        }
        if (c != (rgb ? g.rgba[v] & 0xFFFFFFu : g.rgba[v])) throw fail("Draco decode check: colour of vertex " + std::to_string(v) + " differs");
    }
    for (int k = 0; k < 3; ++k) { o.lo[k] = lo[k]; o.hi[k] = hi[k]; }
}

// ------------------------------------------------------------------------------------------------
// JSON: JsonWriter (json.h), shared with the shells' writer.

std::string layerName(const LayerGeom& g) {
    char b[64];
    std::snprintf(b, sizeof b, "layer %02d %s", g.layer, kindName(g.kind));
    return b;
}

// ------------------------------------------------------------------------------------------------
// The steps of writeGlb, in order.

// What writeGlb can refuse before any work.
void checkSource(const std::string& path, const FiberSet& fibers, const LitFibers& lit) {
    if (lit.vertexCount() != fibers.vertexCount())
        throw Error(Phase::Internal, "cannot write '" + path + "': lighting has " + std::to_string(lit.vertexCount()) +
                                         " colours for " + std::to_string(fibers.vertexCount()) + " vertices");
    if (fibers.vertexCount() >= 0xFFFFFFFFull / 2)
        throw Error(Phase::Output, "cannot write '" + path + "': too many vertices for 32-bit glTF indices");
}

// The layers that have strands, bottom to top, each with the bounds of what it will write.
struct LayerBox { size_t layer = 0; glm::vec3 lo{0.0f}, hi{0.0f}; };

std::vector<LayerBox> layersToWrite(const FiberSet& fibers, const ExportSettings& s, const GlbSelection* sel) {
    std::vector<LayerBox> boxes;
    for (size_t L = 0; L < fibers.layerCount(); ++L) {
        bool any = fibers.layerStart[L + 1] > fibers.layerStart[L];
        if (any && sel) {  // a layer the selection leaves no segment of is not written
            any = false;
            for (uint32_t fi = fibers.layerStart[L]; fi < fibers.layerStart[L + 1] && !any; ++fi) any = sel->fiberVertices[fi] > 1;
        }
        if (any) boxes.push_back({L});
    }
    parallelFor(0, boxes.size(), [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) layerBounds(fibers, boxes[i].layer, s, boxes[i].lo, boxes[i].hi, sel);
    }, 1);
    return boxes;
}

// The shared quantisation grid over every layer's bounds.
Grid quantisationGrid(const std::vector<LayerBox>& boxes, int bits) {
    Grid grid;
    grid.bits = bits;
    glm::vec3 lo(FLT_MAX), hi(-FLT_MAX);
    for (const LayerBox& b : boxes) { lo = glm::min(lo, b.lo); hi = glm::max(hi, b.hi); }
    if (boxes.empty()) lo = hi = glm::vec3(0.0f);
    grid.origin = lo;
    const glm::vec3 ext = hi - lo;
    // A hair over the extent so that float rounding in (p - origin) / step never lands past qmax.
    grid.range = std::max({ext.x, ext.y, ext.z}) * (1.0f + 4.0f * FLT_EPSILON);
    if (!(grid.range > 0.0f)) grid.range = 1.0f;
    return grid;
}

// A layer's fibers cut into chunks of at most maxVertices fibre vertices each (a fiber longer than that
// is a chunk of its own), greedily in fiber order: the cut depends on the layer alone.
struct Chunk { size_t layer = 0; uint32_t fb = 0, fe = 0; };

// sel: its written vertices count (fibers it leaves none of go in any chunk and write nothing).
std::vector<Chunk> chunksOf(const FiberSet& f, const std::vector<LayerBox>& boxes, size_t maxVertices, std::vector<size_t>& layerFirst,
                            const GlbSelection* sel) {
    std::vector<Chunk> chunks;
    layerFirst.assign(1, 0);
    maxVertices = std::max<size_t>(maxVertices, 1);
    auto count = [&](uint32_t fi) -> size_t { return sel ? sel->fiberVertices[fi] : f.fiberStart[fi + 1] - f.fiberStart[fi]; };
    for (const LayerBox& box : boxes) {
        const uint32_t fb = f.layerStart[box.layer], fe = f.layerStart[box.layer + 1];
        for (uint32_t a = fb; a < fe;) {
            uint32_t b = a + 1;
            size_t n = count(a);
            while (b < fe && (n == 0 || n + count(b) <= maxVertices)) n += count(b++);
            chunks.push_back({box.layer, a, b});
            a = b;
        }
        layerFirst.push_back(chunks.size());
    }
    return chunks;
}

// Every chunk built and encoded, in parallel. Layer i (of the written ones) owns chunks [layerFirst[i],
// layerFirst[i + 1]). geom keeps each chunk's layer, kind and mode (its name and the JSON's); the chunks'
// bytes are in the Spool, or for plain lines' positions in the FiberSet.
struct Encoded {
    std::vector<LayerOut> out;       // per chunk
    std::vector<LayerGeom> geom;     // per chunk
    std::vector<size_t> layerFirst;  // per written layer, + 1
    std::vector<float> alpha;        // per written layer: its strands' opacity
    bool rgb = false;                // alphaInMaterial: COLOR_0 RGB, the alpha in the materials
    size_t layers() const { return layerFirst.size() - 1; }
};

// The strands' materials: one ("felt strands", base colour 1) whose alpha COLOR_0 carries, or with
// alphaInMaterial one per distinct layer opacity, in the order the layers first use them, with that
// opacity as the base colour's alpha.
struct StrandMaterials {
    std::vector<float> alpha;      // per material: baseColorFactor's alpha
    std::vector<size_t> ofLayer;   // per written layer: its material
};

StrandMaterials strandMaterials(const Encoded& enc, const ExportSettings& s) {
    StrandMaterials m;
    (void)s;
    if (!enc.rgb) {
        m.alpha = {1.0f};
        m.ofLayer.assign(enc.layers(), 0);
        return m;
    }
    for (float a : enc.alpha) {
        const size_t k = size_t(std::find(m.alpha.begin(), m.alpha.end(), a) - m.alpha.begin());
        if (k == m.alpha.size()) m.alpha.push_back(a);
        m.ofLayer.push_back(k);
    }
    return m;
}

Encoded encodeLayers(const std::string& path, const FiberSet& fibers, const LitFibers& lit, const ExportSettings& s,
                     const std::vector<LayerBox>& boxes, const Grid& grid, Spool& spool, const GlbSelection* sel) {
    Encoded enc;
    const std::vector<Chunk> chunks = chunksOf(fibers, boxes, s.chunkVertices, enc.layerFirst, sel);
    for (const LayerBox& b : boxes) enc.alpha.push_back(lit.layerOpacity[b.layer]);
    enc.rgb = alphaInMaterial(s, lit);
    const size_t nc = chunks.size();
    enc.out.resize(nc);
    enc.geom.resize(nc);
    Progress progress("glb", nc, "chunks");
    const uint8_t* posLo = reinterpret_cast<const uint8_t*>(fibers.positions.data());
    const uint8_t* posHi = posLo + fibers.positions.size() * sizeof(glm::vec3);
    parallelFor(0, nc, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) {
            LayerGeom g;
            buildChunk(g, fibers, lit, chunks[i].layer, chunks[i].fb, chunks[i].fe, s, sel);
            enc.geom[i].segments = g.idx.size() / (g.mode == kModeLines ? 2 : 6);
            switch (s.compress) {
                case Compression::None: encodeNone(enc.out[i], g); break;
                case Compression::Meshopt: encodeMeshopt(enc.out[i], g, grid); break;
                case Compression::Draco: encodeDraco(enc.out[i], g, grid, path, enc.rgb); break;
            }
            // The chunk's runs to the spool, and its memory freed; a run that is a view of the fibers'
            // own positions (lines, --compress none) stays one.
            LayerOut& o = enc.out[i];
            for (int r = 0; r < o.runs; ++r) {
                if (o.data[r] >= posLo && o.data[r] < posHi) continue;
                o.spoolAt[r] = spool.append(o.data[r], o.length[r]);
                o.data[r] = nullptr;
            }
            for (BigArray<uint8_t>& own : o.own) own = BigArray<uint8_t>();
            enc.geom[i].layer = g.layer;
            enc.geom[i].kind = g.kind;
            enc.geom[i].mode = g.mode;
            progress.add(1);
        }
    }, 1);
    return enc;
}

// Where every run lies: its offset in the BIN chunk (buffer 0, runs padded to 4 bytes, layer after
// layer) and, for meshopt, the offset of its decoded view in the fallback buffer 1 (4-byte aligned).
struct Layout {
    std::vector<std::array<size_t, 3>> at, fallbackAt;
    size_t bin = 0, fallback = 0;
};

Layout layOut(const std::vector<LayerOut>& out, bool meshopt) {
    Layout lay;
    lay.at.resize(out.size());
    lay.fallbackAt.resize(out.size());
    for (size_t i = 0; i < out.size(); ++i) {
        const LayerOut& o = out[i];
        for (int r = 0; r < o.runs; ++r) {
            lay.at[i][r] = lay.bin;
            lay.bin += padded(o.length[r]);
        }
        if (meshopt)
            for (int k = 0; k < 3; ++k) {
                lay.fallback = (lay.fallback + 3) & ~size_t(3);
                lay.fallbackAt[i][k] = lay.fallback;
                lay.fallback += o.rawLength[k];
            }
    }
    return lay;
}

}  // namespace

namespace detail {

CoreOut encodeCore(const Model& m, const LitFibers& lit, bool baked) {
    CoreOut c;
    const size_t nv = m.positions.size();
    c.uvs = m.uvs.size() == nv;
    c.rgba.resize(nv);
    for (size_t v = 0; v < nv; ++v) {
        const glm::vec4 vc = m.colors.size() == nv ? m.colors[v] : glm::vec4(1.0f);
        const glm::vec3 l = baked && v < lit.coreLight.size() ? lit.coreLight[v] : glm::vec3(1.0f);
        c.rgba[v] = packColor(glm::vec4(glm::vec3(vc) * l, 1.0f));
    }
    c.indices.resize(m.materials.size());
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        std::vector<uint32_t>& idx = c.indices[m.triangleMaterial[t]];
        idx.insert(idx.end(), {m.triangles[t].x, m.triangles[t].y, m.triangles[t].z});
    }
    c.runs.push_back({m.positions.data(), nv * 12});
    c.runs.push_back({m.normals.data(), nv * 12});
    if (c.uvs) c.runs.push_back({m.uvs.data(), nv * 8});
    c.runs.push_back({c.rgba.data(), nv * 4});
    for (const std::vector<uint32_t>& idx : c.indices)
        if (!idx.empty()) c.runs.push_back({idx.data(), idx.size() * 4});
    c.png.reserve(m.textures.size());
    for (const Texture& t : m.textures) {
        if (t.bytes.empty() || (t.mimeType != "image/png" && t.mimeType != "image/jpeg")) {
            c.png.push_back(encodePng(t.image));  // made in memory, or a format glTF does not take
            c.runs.push_back({c.png.back().data(), c.png.back().size()});
            c.mime.push_back("image/png");
        } else {
            c.runs.push_back({t.bytes.data(), t.bytes.size()});
            c.mime.push_back(t.mimeType);
        }
        ++c.images;
    }
    return c;
}

void coreAccessors(JsonWriter& j, const Model& core, const CoreOut& co, size_t firstView) {
    const size_t nv = core.positions.size();
    size_t view = firstView;
    const double lo[3] = {core.boundsMin.x, core.boundsMin.y, core.boundsMin.z};
    const double hi[3] = {core.boundsMax.x, core.boundsMax.y, core.boundsMax.z};
    j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv).field("type", "VEC3");
    j.key("min").vec3(lo).key("max").vec3(hi).endObject();
    j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv).field("type", "VEC3").endObject();
    if (co.uvs) j.beginObject().field("bufferView", view++).field("componentType", kFloat).field("count", nv).field("type", "VEC2").endObject();
    j.beginObject().field("bufferView", view++).field("componentType", kUnsignedByte).field("normalized", true);
    j.field("count", nv).field("type", "VEC4").endObject();
    for (const std::vector<uint32_t>& idx : co.indices) {
        if (idx.empty()) continue;
        j.beginObject().field("bufferView", view++).field("componentType", kUnsignedInt).field("count", idx.size());
        j.field("type", "SCALAR").endObject();
    }
}

void coreSamplers(JsonWriter& j, const Model& core) {
    for (const Texture& t : core.textures) {
        auto wrap = [](Texture::Wrap w) { return w == Texture::Clamp ? 33071 : w == Texture::Mirror ? 33648 : 10497; };
        j.beginObject().field("magFilter", 9729).field("minFilter", 9987).field("wrapS", wrap(t.wrapU)).field("wrapT", wrap(t.wrapV)).endObject();
    }
}

void sheenExtension(JsonWriter& j, const SheenFactors& sheen, long colourTexture) {
    // The floats as their shortest decimal (0.15, not 0.15000000596...): what the style says.
    auto shortest = [](float v) {
        char b[32];
        std::snprintf(b, sizeof b, "%.7g", double(v));
        return std::strtod(b, nullptr);
    };
    const double c[3] = {shortest(sheen.color.r), shortest(sheen.color.g), shortest(sheen.color.b)};
    j.key("KHR_materials_sheen").beginObject().key("sheenColorFactor").vec3(c);
    // The sheen takes the fibre's own colour (the texture that holds it, sRGB RGB), as felt's baked sheen
    // does: a white sheen over yellow wool was a grey-blue haze on the duck (its blue channel against
    // felt's preview r -0.93 in three.js).
    if (colourTexture >= 0) j.key("sheenColorTexture").beginObject().field("index", size_t(colourTexture)).endObject();
    j.field("sheenRoughnessFactor", shortest(sheen.roughness)).endObject();
}

void coreMaterials(JsonWriter& j, const Model& core, size_t firstTexture, const SheenFactors* sheen) {
    for (const Material& m : core.materials) {
        // Opaque, unlit: the baked light is in COLOR_0, which glTF multiplies with the base colour. Lit:
        // the model's own colour, and the felt's sheen.
        j.beginObject().field("name", "core " + m.name).key("pbrMetallicRoughness").beginObject().key("baseColorFactor").beginArray();
        for (int k = 0; k < 4; ++k) j.number(double(m.baseColor[k]));
        j.endArray();
        if (m.texture >= 0) j.key("baseColorTexture").beginObject().field("index", firstTexture + size_t(m.texture)).endObject();
        j.field("metallicFactor", 0).field("roughnessFactor", 1).endObject();
        j.field("doubleSided", true);
        if (m.mask) j.field("alphaMode", "MASK").field("alphaCutoff", 0.5);  // an image's base quad (planGlb)
        j.key("extensions").beginObject();
        if (sheen) sheenExtension(j, *sheen, m.texture >= 0 ? long(firstTexture) + m.texture : -1);
        else j.key("KHR_materials_unlit").beginObject().endObject();
        j.endObject();
        j.endObject();
    }
}

}  // namespace detail

namespace {

using detail::CoreOut;

// The glTF document. Layer i has mesh i and node i; its mesh has a primitive per chunk c (numbered over
// all layers, bottom first) with accessors 3c (POSITION), 3c+1 (COLOR_0), 3c+2 (indices) and bufferView
// c (Draco) or 3c+k (run k); the root node, last, holds the layer nodes. A sculpture's core follows the
// layers: mesh and node nl (the root's first child), its accessors and bufferViews after the chunks',
// its materials after the strands' (one, or with alphaInMaterial one per distinct opacity). Written one
// glTF object at a time (GlbDoc's members), in the order glTF lists them.
struct GlbDoc {
    const Encoded& enc;
    const Layout& lay;
    const Grid& grid;
    const ExportSettings& s;
    const Model* core;
    const CoreOut* co;
    size_t coreAt;  // the core's runs' offset in the BIN
    size_t nl = enc.layers(), nc = enc.out.size();
    bool meshopt = s.compress == Compression::Meshopt, draco = s.compress == Compression::Draco;
    StrandMaterials sm = strandMaterials(enc, s);
    // The core's accessors and bufferViews are numbered after the layers'; its materials after the strands'.
    size_t layerViews = draco ? nc : 3 * nc, layerAccessors = 3 * nc, coreMaterial0 = sm.alpha.size();

    void header(JsonWriter& j, const std::string& sourceName) const;
    void nodes(JsonWriter& j) const;
    void meshes(JsonWriter& j) const;
    void accessors(JsonWriter& j) const;
    void bufferViews(JsonWriter& j) const;
    void coreTextures(JsonWriter& j) const;
    void materials(JsonWriter& j) const;
    void buffers(JsonWriter& j) const;
};

void GlbDoc::header(JsonWriter& j, const std::string& sourceName) const {
    j.key("asset").beginObject().field("version", "2.0").field("generator", std::string("felt ") + kVersion);
    j.key("extras").beginObject().field("source", sourceName).endObject().endObject();
    j.key("extensionsUsed").beginArray().string("KHR_materials_unlit");
    if (draco) j.string("KHR_draco_mesh_compression");
    if (meshopt) j.string("EXT_meshopt_compression").string("KHR_mesh_quantization");
    j.endArray();
    if (draco) j.key("extensionsRequired").beginArray().string("KHR_draco_mesh_compression").endArray();
    if (meshopt) j.key("extensionsRequired").beginArray().string("EXT_meshopt_compression").string("KHR_mesh_quantization").endArray();
    j.field("scene", 0);
    j.key("scenes").beginArray().beginObject().field("name", sourceName);
    j.key("nodes").beginArray().number(core ? nl + 1 : nl).endArray().endObject().endArray();
}

void GlbDoc::nodes(JsonWriter& j) const {
    j.key("nodes").beginArray();
    for (size_t i = 0; i < nl; ++i) {
        const LayerGeom& g = enc.geom[enc.layerFirst[i]];
        j.beginObject().field("name", layerName(g)).field("mesh", i);
        if (meshopt) {  // KHR_mesh_quantization: metres = origin + q * step
            const double t[3] = {grid.origin.x, grid.origin.y, grid.origin.z};
            const double sc = grid.step();
            const double scale[3] = {sc, sc, sc};
            j.key("translation").vec3(t).key("scale").vec3(scale);
        }
        j.key("extras").beginObject().field("layer", g.layer).field("directed", g.kind == StrandKind::Directed);
        if (g.kind == StrandKind::Upright) j.field("upright", true);  // only there: the flat layers' bytes stay as they were
        j.endObject();
        j.endObject();
    }
    if (core) j.beginObject().field("name", "core").field("mesh", nl).endObject();
    j.beginObject().field("name", "felt").key("children").beginArray();
    if (core) j.number(nl);
    for (size_t i = 0; i < nl; ++i) j.number(i);
    j.endArray().endObject().endArray();
}

void GlbDoc::meshes(JsonWriter& j) const {
    j.key("meshes").beginArray();
    for (size_t i = 0; i < nl; ++i) {
        j.beginObject().field("name", layerName(enc.geom[enc.layerFirst[i]])).key("primitives").beginArray();
        for (size_t c = enc.layerFirst[i]; c < enc.layerFirst[i + 1]; ++c) {
            const LayerOut& o = enc.out[c];
            j.beginObject();
            j.key("attributes").beginObject().field("POSITION", 3 * c).field("COLOR_0", 3 * c + 1).endObject();
            j.field("indices", 3 * c + 2).field("material", sm.ofLayer[i]).field("mode", enc.geom[c].mode);
            if (draco) {
                j.key("extensions").beginObject().key("KHR_draco_mesh_compression").beginObject().field("bufferView", c);
                j.key("attributes").beginObject().field("POSITION", size_t(o.dracoPosId)).field("COLOR_0", size_t(o.dracoColId));
                j.endObject().endObject().endObject();
            }
            j.endObject();
        }
        j.endArray().endObject();
    }
    if (core) {
        // Accessors: POSITION, NORMAL, TEXCOORD_0?, COLOR_0, then one index list per material used.
        const size_t a0 = layerAccessors, colorAcc = a0 + (co->uvs ? 3 : 2);
        j.beginObject().field("name", "core").key("primitives").beginArray();
        size_t idxAcc = colorAcc + 1;
        for (size_t mat = 0; mat < co->indices.size(); ++mat) {
            if (co->indices[mat].empty()) continue;
            j.beginObject().key("attributes").beginObject().field("POSITION", a0).field("NORMAL", a0 + 1);
            if (co->uvs) j.field("TEXCOORD_0", a0 + 2);
            j.field("COLOR_0", colorAcc).endObject();
            j.field("indices", idxAcc++).field("material", coreMaterial0 + mat).field("mode", kModeTriangles).endObject();
        }
        j.endArray().endObject();
    }
    j.endArray();
}

void GlbDoc::accessors(JsonWriter& j) const {
    j.key("accessors").beginArray();
    for (size_t i = 0; i < nc; ++i) {
        const LayerOut& o = enc.out[i];
        j.beginObject();
        if (!draco) j.field("bufferView", 3 * i);
        j.field("componentType", meshopt ? kUnsignedShort : kFloat).field("count", o.vertices).field("type", "VEC3");
        j.key("min").vec3(o.lo).key("max").vec3(o.hi).endObject();
        j.beginObject();
        if (!draco) j.field("bufferView", 3 * i + 1);
        if (!wideColors(s)) j.field("componentType", kUnsignedByte).field("normalized", true);
        else if (colorStrideOf(s) == 8) j.field("componentType", kUnsignedShort).field("normalized", true);
        else j.field("componentType", kFloat);
        j.field("count", o.vertices).field("type", enc.rgb ? "VEC3" : "VEC4");
        j.endObject();
        j.beginObject();
        if (!draco) j.field("bufferView", 3 * i + 2);
        j.field("componentType", o.indexType).field("count", o.indices).field("type", "SCALAR").endObject();
    }
    if (core) detail::coreAccessors(j, *core, *co, layerViews);
    j.endArray();
}

void GlbDoc::bufferViews(JsonWriter& j) const {
    j.key("bufferViews").beginArray();
    const int targets[3] = {34962, 34962, 34963};
    const int plainStride[2] = {12, 4};
    for (size_t i = 0; i < nc; ++i) {
        const LayerOut& o = enc.out[i];
        if (draco) {
            j.beginObject().field("buffer", 0).field("byteOffset", lay.at[i][0]).field("byteLength", o.length[0]).endObject();
            continue;
        }
        for (int k = 0; k < 3; ++k) {
            j.beginObject();
            if (meshopt) {
                j.field("buffer", 1).field("byteOffset", lay.fallbackAt[i][k]).field("byteLength", o.rawLength[k]);
                if (k < 2) j.field("byteStride", o.rawStride[k]);
                j.field("target", targets[k]);
                j.key("extensions").beginObject().key("EXT_meshopt_compression").beginObject();
                j.field("buffer", 0).field("byteOffset", lay.at[i][k]).field("byteLength", o.length[k]);
                j.field("byteStride", o.rawStride[k]).field("mode", k < 2 ? "ATTRIBUTES" : enc.geom[i].mode == kModeTriangles ? "TRIANGLES" : "INDICES");
                j.field("count", k < 2 ? o.vertices : o.indices).endObject().endObject();
            } else {
                j.field("buffer", 0).field("byteOffset", lay.at[i][k]).field("byteLength", o.length[k]);
                if (k < 2) j.field("byteStride", k == 1 ? colorStrideOf(s) : plainStride[k]);
                j.field("target", targets[k]);
            }
            j.endObject();
        }
    }
    if (core) {
        // Vertex runs (stride given), index runs, then the images; in the BIN after the layers'.
        size_t at = coreAt;
        const size_t vertexRuns = co->uvs ? 4 : 3;
        const int strides[4] = {12, 12, co->uvs ? 8 : 4, 4};
        for (size_t r = 0; r < co->runs.size(); ++r) {
            const bool vertex = r < vertexRuns, image = r >= co->runs.size() - co->images;
            j.beginObject().field("buffer", 0).field("byteOffset", at).field("byteLength", co->runs[r].n);
            if (vertex) j.field("byteStride", strides[r]).field("target", 34962);
            else if (!image) j.field("target", 34963);
            j.endObject();
            at += padded(co->runs[r].n);
        }
    }
    j.endArray();
}

void GlbDoc::coreTextures(JsonWriter& j) const {
    const size_t firstImageView = layerViews + co->runs.size() - co->images;
    j.key("images").beginArray();
    for (size_t i = 0; i < core->textures.size(); ++i)
        j.beginObject().field("bufferView", firstImageView + i).field("mimeType", co->mime[i]).endObject();
    j.endArray();
    j.key("samplers").beginArray();
    detail::coreSamplers(j, *core);
    j.endArray();
    j.key("textures").beginArray();
    for (size_t i = 0; i < core->textures.size(); ++i) j.beginObject().field("sampler", i).field("source", i).endObject();
    j.endArray();
}

void GlbDoc::materials(JsonWriter& j) const {
    j.key("materials").beginArray();
    for (float a : sm.alpha) {
        j.beginObject().field("name", "felt strands");
        j.key("pbrMetallicRoughness").beginObject().key("baseColorFactor").beginArray();
        for (int k = 0; k < 3; ++k) j.number(1);
        if (a == 1.0f) j.number(1);
        else j.shortest(a);
        j.endArray().field("metallicFactor", 0).field("roughnessFactor", 1).endObject();
        j.field("alphaMode", "BLEND").field("doubleSided", true);
        j.key("extensions").beginObject().key("KHR_materials_unlit").beginObject().endObject().endObject();
        j.endObject();
    }
    if (core) detail::coreMaterials(j, *core, 0);
    j.endArray();
}

void GlbDoc::buffers(JsonWriter& j) const {
    size_t binLength = lay.bin;
    if (core) {
        binLength = coreAt;
        for (const CoreOut::Run& r : co->runs) binLength += padded(r.n);
    }
    if (!binLength) return;
    j.key("buffers").beginArray().beginObject().field("byteLength", binLength).endObject();
    if (meshopt) {
        j.beginObject().field("byteLength", lay.fallback).key("extensions").beginObject();
        j.key("EXT_meshopt_compression").beginObject().field("fallback", true).endObject().endObject().endObject();
    }
    j.endArray();
}

std::string glbJson(const Encoded& enc, const Layout& lay, const Grid& grid, const ExportSettings& s,
                    const std::string& sourceName, const Model* core = nullptr, const CoreOut* co = nullptr, size_t coreAt = 0) {
    const GlbDoc doc{enc, lay, grid, s, core, co, coreAt};
    JsonWriter j;
    j.beginObject();
    doc.header(j, sourceName);
    doc.nodes(j);
    if (doc.nl || core) {
        doc.meshes(j);
        doc.accessors(j);
        doc.bufferViews(j);
    }
    if (core && co->images) doc.coreTextures(j);
    doc.materials(j);
    doc.buffers(j);
    j.endObject();
    return j.str();
}

// The GLB container: 12-byte header, JSON chunk padded with spaces, BIN chunk of the layers' runs, each
// padded with zeros to 4 bytes. Returns the file's size.
size_t writeFile(const OutputPath& target, const std::string& json, const std::vector<LayerOut>& out, Spool& spool,
                 size_t binLength, const CoreOut* core = nullptr) {
    const std::string& path = target.path;
    std::string j = json;
    while (j.size() % 4) j += ' ';
    const uint64_t total = 12 + 8 + j.size() + (binLength ? 8 + binLength : 0);
    if (total > 0xFFFFFFFFull)
        throw Error(Phase::Output, "cannot write '" + path + "': " + std::to_string(total) + " bytes is past the 4 GiB a GLB can hold");
    const int fd = openOutput(target);  // the temporary's own descriptor: its name is not reopened
    FILE* fp = fdopen(fd, "wb");
    if (!fp) {
        const int err = errno;
        ::close(fd);
        throw Error(Phase::Output, "cannot write '" + path + "': " + std::strerror(err));
    }
    const uint32_t header[3] = {0x46546C67u, 2u, uint32_t(total)};     // "glTF", version 2
    const uint32_t jsonChunk[2] = {uint32_t(j.size()), 0x4E4F534Au};  // "JSON"
    const uint32_t binChunk[2] = {uint32_t(binLength), 0x004E4942u};  // "BIN\0"
    bool ok = std::fwrite(header, 4, 3, fp) == 3 && std::fwrite(jsonChunk, 4, 2, fp) == 2 &&
              std::fwrite(j.data(), 1, j.size(), fp) == j.size() && (!binLength || std::fwrite(binChunk, 4, 2, fp) == 2);
    static const uint8_t zeros[4] = {0, 0, 0, 0};
    auto pad = [&](size_t n) { return std::fwrite(zeros, 1, padded(n) - n, fp) == padded(n) - n; };
    auto run = [&](const void* p, size_t n) { ok = ok && (n == 0 || std::fwrite(p, 1, n, fp) == n) && pad(n); };
    for (const LayerOut& o : out)
        for (int r = 0; r < o.runs && ok; ++r) {
            const size_t n = o.length[r];
            if (o.spoolAt[r] == kNotSpooled) run(o.data[r], n);
            else ok = ok && spool.copyTo(fp, o.spoolAt[r], n) && pad(n);
        }
    if (core)
        for (const CoreOut::Run& r : core->runs) run(r.p, r.n);
    const int err = errno;
    ok = (std::fclose(fp) == 0) && ok;
    if (!ok) throw Error(Phase::Output, "cannot write '" + path + "': " + std::strerror(err ? err : EIO));
    return size_t(total);
}

}  // namespace

double uncompressedGlbBytes(double vertices, double fibers, int layers, const ExportSettings& s) {
    const double segments = std::max(vertices - fibers, 0.0);
    // Per chunk a primitive, 3 accessors and 3 bufferViews of JSON (under 1 KiB) and 3 runs' padding; a
    // layer's last chunk can be short, so count one more per layer.
    const double chunks = vertices / double(std::max<size_t>(s.chunkVertices, 1)) + double(std::max(layers, 1));
    // COLOR_0 as resolved for the compression: RGBA8, RGBA16 or RGBA float (--colors).
    const ColorFormat c = resolvedColors(s.colors, s.compress);
    const double color = c == ColorFormat::Float ? 16 : c == ColorFormat::U16 ? 8 : 4;
    const double bin = s.geometry == Geometry::Lines ? vertices * (12 + color) + segments * 2 * 4   // pos, colour, LINES
                                                     : vertices * 2 * (12 + color) + segments * 6 * 4;  // two per vertex, 2 triangles
    return 12 + 16 + bin + chunks * (1024 + 12) + 4096;
}

GlbStats writeGlb(const OutputPath& target, const FiberSet& fibers, const LitFibers& lit, const ExportSettings& s,
                  const std::string& sourceName, const Model* core, const GlbSelection* sel) {
    const std::string& path = target.path;
    checkSource(path, fibers, lit);
    if (sel && sel->all()) sel = nullptr;
    if (sel && (sel->flags.size() != fibers.vertexCount() || sel->fiberVertices.size() != fibers.fiberCount()))
        throw Error(Phase::Internal, "cannot write '" + path + "': the selection is not of these fibers");
    const std::vector<LayerBox> boxes = layersToWrite(fibers, s, sel);
    const Grid grid = quantisationGrid(boxes, s.positionBits);
    // meshoptimizer's index codec version, a process-wide setting of the library, set here for every
    // write: 1, which EXT_meshopt_compression requires (header 0xe1 for ribbons' TRIANGLES, 0xd1 for
    // lines' INDICES; Debian's 0.18 defaults to 0, which wrote 0xd0 for lines). For ribbons it is also
    // smaller: its strip codes, last index +- 1, put a strip's triangle in one byte (8.45 MB of indices
    // with 0 on a 128 px felt, 4.92 MB with 1); for lines only that header byte differs.
    if (s.compress == Compression::Meshopt) meshopt_encodeIndexVersion(1);
    Spool spool(path);
    const Encoded enc = encodeLayers(path, fibers, lit, s, boxes, grid, spool, sel);
    const Layout lay = layOut(enc.out, s.compress == Compression::Meshopt);
    GlbStats st;
    if (core) {
        const CoreOut co = detail::encodeCore(*core, lit);
        const std::string json = glbJson(enc, lay, grid, s, sourceName, core, &co, lay.bin);
        size_t bin = lay.bin;
        for (const CoreOut::Run& r : co.runs) bin += padded(r.n);
        st.bytes = writeFile(target, json, enc.out, spool, bin, &co);
        st.core.vertices = core->positions.size();
        st.core.triangles = core->triangles.size();
        for (const std::vector<uint32_t>& idx : co.indices) st.core.primitives += !idx.empty();
    } else {
        st.bytes = writeFile(target, glbJson(enc, lay, grid, s, sourceName), enc.out, spool, lay.bin);
    }
    for (const LayerOut& o : enc.out) {
        st.vertices += o.vertices;
        st.indices += o.indices;
        st.primitives += 1;
    }
    for (const LayerGeom& g : enc.geom) st.segments += g.segments;
    st.layers = enc.layers();
    return st;
}

}  // namespace felt
