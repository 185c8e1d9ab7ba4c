// glTF 2.0 (.glb) export of the fibers: one primitive per felt layer, bottom to top (the painter's order
// seen from the front), baked Eq. 5 lighting in COLOR_0, unlit blended material.
//
//   --compress draco    KHR_draco_mesh_compression. Lines go in Draco's *sequential triangular mesh* form:
//                       the LINES index list taken three at a time as "faces" (padded with zero-length
//                       segments). Outside the extension's letter (TRIANGLES/TRIANGLE_STRIP only) but the
//                       form that three.js, model-viewer, glTF-Transform and Blender were found to decode
//                       (three.js is checked here by tests/js/three_check.mjs); point clouds, the kd-tree
//                       method (reorders points) and edgebreaker (drops degenerate faces) all break.
//                       Babylon.js rejects Draco on non-triangle primitives. glTF-Validator does not decode
//                       Draco, so it cannot judge these buffers: every buffer is decoded once here and
//                       checked against the source before we return.
//   --compress meshopt  EXT_meshopt_compression + KHR_mesh_quantization (spec-conformant for lines).
//   --compress none     plain glTF.
//   --geometry ribbons  each fiber a flat triangle strip facing +Z (as an indexed TRIANGLES list).
//
// GlbStats, as written: primitives = one per non-empty layer; vertices = the sum of the POSITION
// accessors' counts (what a decoder hands the GPU: for Draco the decoded point count; ribbons have two
// per fiber vertex); indices = the sum of the index accessors' counts (Draco lines include the zero-length
// padding pairs, at most 4 per layer); bytes = the file's size.
//
// The GLB is written by hand (gltfpack style): tinygltf cannot express meshopt's fallback buffer, and a
// hand-written writer gives byte-exact, deterministic output for every mode.
#include "felt.h"

#include <draco/compression/config/compression_shared.h>
#include <draco/compression/decode.h>
#include <draco/compression/expert_encode.h>
#include <draco/mesh/mesh.h>
#include <malloc.h>
#include <meshoptimizer.h>

#include <algorithm>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <mutex>

namespace felt {

namespace {

constexpr int kModeLines = 1, kModeTriangles = 4;
constexpr int kUnsignedByte = 5121, kUnsignedShort = 5123, kUnsignedInt = 5125, kFloat = 5126;

// One layer's geometry as written: vertices local to the layer, indices into them. Built, encoded and
// freed layer by layer in plain (malloc) vectors, so that the next layer on the same thread reuses the
// pages: on this kind of VM a first-touch page fault costs more than the encoding work per vertex.
struct LayerGeom {
    int layer = 0;
    StrandKind kind = StrandKind::Undirected;
    int mode = kModeLines;
    const glm::vec3* pos = nullptr; // world metres: lines point into FiberSet.positions, ribbons at ownPos
    size_t n = 0;                   // vertices
    std::vector<glm::vec3> ownPos;
    std::vector<uint32_t> rgba;     // RGBA8, r in the low byte (memory order r, g, b, a)
    std::vector<uint32_t> idx;
    glm::vec3 lo{FLT_MAX}, hi{-FLT_MAX};  // bounds of pos[0, n), from layerBounds
};

uint32_t packColor(glm::vec4 c) {
    // COLOR_0 is linear (glTF), so no transfer curve; Eq. 5 can exceed 1 under strong light: clamp.
    auto b = [](float v) { return uint32_t(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f); };
    return b(c.r) | b(c.g) << 8 | b(c.b) << 16 | b(c.a) << 24;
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
void layerBounds(const FiberSet& f, size_t L, const ExportSettings& s, glm::vec3& lo, glm::vec3& hi) {
    const uint32_t fb = f.layerStart[L], fe = f.layerStart[L + 1];
    lo = glm::vec3(FLT_MAX);
    hi = glm::vec3(-FLT_MAX);
    if (s.geometry == Geometry::Lines) {
        for (uint32_t v = f.fiberStart[fb]; v < f.fiberStart[fe]; ++v) {
            lo = glm::min(lo, f.positions[v]);
            hi = glm::max(hi, f.positions[v]);
        }
        return;
    }
    const float h = 0.5f * s.ribbonWidth * f.pitch;
    for (uint32_t fi = fb; fi < fe; ++fi)
        ribbonFiber(f, fi, h, [&](uint32_t, glm::vec3 r, glm::vec3 l) {
            lo = glm::min(lo, glm::min(r, l));
            hi = glm::max(hi, glm::max(r, l));
        });
}

// Builds layer L. Lines: a fiber of n vertices gives n-1 segments (v, v+1). Ribbons: each vertex becomes
// a pair offset by +-halfWidth across the strand in its surface's plane, so the strip faces the surface
// normal N; two counter-clockwise (seen from N) triangles per segment. lo / hi: layerBounds of the same
// layer.
void buildLayer(LayerGeom& g, const FiberSet& f, const LitFibers& lit, size_t L, const ExportSettings& s, glm::vec3 lo,
                glm::vec3 hi) {
    g.layer = int(L);
    g.lo = lo;
    g.hi = hi;
    g.kind = f.layerKind[L];
    const uint32_t fb = f.layerStart[L], fe = f.layerStart[L + 1];
    const uint32_t v0 = f.fiberStart[fb], v1 = f.fiberStart[fe];
    const size_t nv = v1 - v0, segs = nv - (fe - fb);
    if (s.geometry == Geometry::Lines) {
        g.mode = kModeLines;
        g.pos = f.positions.data() + v0;
        g.n = nv;
        g.rgba.resize(nv);
        for (size_t v = 0; v < nv; ++v) g.rgba[v] = packColor(lit.rgba(v0 + v));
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
        size_t k = 0;
        for (uint32_t fi = fb; fi < fe; ++fi) {
            const uint32_t a = f.fiberStart[fi], b = f.fiberStart[fi + 1];
            ribbonFiber(f, fi, h, [&](uint32_t v, glm::vec3 right, glm::vec3 left) {
                const size_t o = 2 * size_t(v - v0);
                g.ownPos[o] = right;
                g.ownPos[o + 1] = left;
                g.rgba[o] = g.rgba[o + 1] = packColor(lit.rgba(v));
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
// What one layer contributes to the file: up to three byte runs in the BIN chunk (each padded to 4
// bytes when written) and the accessor facts.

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

    void run(const void* p, size_t n) { data[runs] = static_cast<const uint8_t*>(p); length[runs++] = n; }
    void ownRun(size_t n) { run(own[runs].data(), n); }   // own[runs] filled, then shrunk to n
};

size_t padded(size_t n) { return (n + 3) & ~size_t(3); }

int indexTypeFor(size_t vertices) { return vertices <= 65535 ? kUnsignedShort : kUnsignedInt; }

void encodeNone(LayerOut& o, const LayerGeom& g) {
    o.vertices = g.n;
    o.indices = g.idx.size();
    o.indexType = indexTypeFor(o.vertices);
    for (int k = 0; k < 3; ++k) { o.lo[k] = g.lo[k]; o.hi[k] = g.hi[k]; }
    o.run(g.pos, g.n * 12);
    o.run(g.rgba.data(), g.n * 4);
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

    o.own[1].resize(meshopt_encodeVertexBufferBound(n, 4));
    o.ownRun(meshopt_encodeVertexBuffer(o.own[1].data(), o.own[1].size(), g.rgba.data(), n, 4));
    o.rawLength[1] = n * 4;
    o.rawStride[1] = 4;

    // Mode INDICES: the codec for index data that is not a triangle list (our LINES).
    const int isz = o.indexType == kUnsignedShort ? 2 : 4;
    o.own[2].resize(meshopt_encodeIndexSequenceBound(g.idx.size(), n));
    const size_t len = meshopt_encodeIndexSequence(o.own[2].data(), o.own[2].size(), g.idx.data(), g.idx.size());
    if (len == 0 && !g.idx.empty()) throw Error(Phase::Internal, "meshopt index encoding failed");
    o.ownRun(len);
    o.rawLength[2] = g.idx.size() * isz;
    o.rawStride[2] = isz;
}

// Draco: see the file comment for why this exact form. Colours stay lossless (uint8 attribute, no
// quantisation); positions use the shared grid through explicit quantisation.
void encodeDraco(LayerOut& o, const LayerGeom& g, const Grid& grid, const std::string& path) {
    auto fail = [&](const std::string& what) {
        return Error(Phase::Internal, "cannot write '" + path + "': layer " + std::to_string(g.layer) + ": " + what);
    };
    const size_t n = g.n;
    // The index list taken three at a time, padded with zero-length segments (0, 0) to a multiple of 3.
    const size_t nidx = g.idx.size() + 2 * (g.idx.size() % 3);
    auto index = [&](size_t i) { return i < g.idx.size() ? g.idx[i] : 0u; };
    const size_t faces = nidx / 3;

    draco::Mesh mesh;
    mesh.set_num_points(uint32_t(n));
    draco::GeometryAttribute pa;
    pa.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
    const int posId = mesh.AddAttribute(pa, true, uint32_t(n));
    draco::GeometryAttribute ca;
    ca.Init(draco::GeometryAttribute::COLOR, nullptr, 4, draco::DT_UINT8, true, 4, 0);
    const int colId = mesh.AddAttribute(ca, true, uint32_t(n));
    if (posId < 0 || colId < 0) throw fail("Draco attribute setup failed");
    mesh.attribute(posId)->buffer()->Write(0, g.pos, n * 12);
    mesh.attribute(colId)->buffer()->Write(0, g.rgba.data(), n * 4);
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

    o.vertices = n;
    o.indices = nidx;
    o.indexType = indexTypeFor(n);
    o.dracoPosId = mesh.attribute(posId)->unique_id();
    o.dracoColId = mesh.attribute(colId)->unique_id();
    // Draco's sequential decoder refuses a buffer shorter than 3 bytes per face after the face count
    // (an "unreasonably high" face count), which well-compressed regular connectivity (ribbons, low
    // --position-bits) undercuts; trailing zero bytes satisfy it, and decoders ignore them.
    const size_t len = std::max(eb.size(), 3 * faces + 64);
    o.own[0].resize(len);
    std::memcpy(o.own[0].data(), eb.data(), eb.size());
    std::memset(o.own[0].data() + eb.size(), 0, len - eb.size());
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
        dp->num_components() != 3 || dc->data_type() != draco::DT_UINT8 || dc->num_components() != 4)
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
        uint32_t c;
        std::memcpy(p, dp->GetAddressOfMappedIndex(draco::PointIndex(uint32_t(v))), 12);
        std::memcpy(&c, dc->GetAddressOfMappedIndex(draco::PointIndex(uint32_t(v))), 4);
        for (int k = 0; k < 3; ++k) {
            if (!(std::fabs(double(p[k]) - double(g.pos[v][k])) <= tol))
                throw fail("Draco decode check: vertex " + std::to_string(v) + " moved more than half a quantisation step");
            lo[k] = std::min(lo[k], p[k]);
            hi[k] = std::max(hi[k], p[k]);
        }
        if (c != g.rgba[v]) throw fail("Draco decode check: colour of vertex " + std::to_string(v) + " differs");
    }
    for (int k = 0; k < 3; ++k) { o.lo[k] = lo[k]; o.hi[k] = hi[k]; }
}

// ------------------------------------------------------------------------------------------------
// JSON, written by hand: compact, fixed key order, numbers that round-trip exactly.

std::string num(double v) {
    char b[32];
    if (v == std::floor(v) && std::fabs(v) < 1e15) std::snprintf(b, sizeof b, "%.0f", v);
    else std::snprintf(b, sizeof b, "%.17g", v);
    return b;
}
std::string num(size_t v) { return std::to_string(v); }
std::string num(int v) { return std::to_string(v); }

std::string vec3(const double* v) { return "[" + num(v[0]) + "," + num(v[1]) + "," + num(v[2]) + "]"; }

struct JsonList {
    std::vector<std::string> items;
    size_t add(std::string s) { items.push_back(std::move(s)); return items.size() - 1; }
    std::string str() const {
        std::string o = "[";
        for (size_t i = 0; i < items.size(); ++i) o += (i ? "," : "") + items[i];
        return o + "]";
    }
};

std::string layerName(const LayerGeom& g) {
    char b[64];
    std::snprintf(b, sizeof b, "layer %02d %s", g.layer, kindName(g.kind));
    return b;
}

// The GLB container: 12-byte header, JSON chunk padded with spaces, BIN chunk of the layers' runs, each
// padded with zeros to 4 bytes.
void writeFile(const std::string& path, const std::string& json, const std::vector<LayerOut>& out, size_t binLength) {
    std::string j = json;
    while (j.size() % 4) j += ' ';
    const uint64_t total = 12 + 8 + j.size() + (binLength ? 8 + binLength : 0);
    if (total > 0xFFFFFFFFull)
        throw Error(Phase::Output, "cannot write '" + path + "': " + std::to_string(total) + " bytes is past the 4 GiB a GLB can hold");
    FILE* fp = std::fopen(path.c_str(), "wb");
    if (!fp) throw Error(Phase::Output, "cannot write '" + path + "': " + std::strerror(errno));
    const uint32_t header[3] = {0x46546C67u, 2u, uint32_t(total)};     // "glTF", version 2
    const uint32_t jsonChunk[2] = {uint32_t(j.size()), 0x4E4F534Au};  // "JSON"
    const uint32_t binChunk[2] = {uint32_t(binLength), 0x004E4942u};  // "BIN\0"
    bool ok = std::fwrite(header, 4, 3, fp) == 3 && std::fwrite(jsonChunk, 4, 2, fp) == 2 &&
              std::fwrite(j.data(), 1, j.size(), fp) == j.size() && (!binLength || std::fwrite(binChunk, 4, 2, fp) == 2);
    static const uint8_t zeros[4] = {0, 0, 0, 0};
    for (const LayerOut& o : out)
        for (int r = 0; r < o.runs && ok; ++r)
            ok = (o.length[r] == 0 || std::fwrite(o.data[r], 1, o.length[r], fp) == o.length[r]) &&
                 std::fwrite(zeros, 1, padded(o.length[r]) - o.length[r], fp) == padded(o.length[r]) - o.length[r];
    const int err = errno;
    ok = (std::fclose(fp) == 0) && ok;
    if (!ok) throw Error(Phase::Output, "cannot write '" + path + "': " + std::strerror(err ? err : EIO));
}

}  // namespace

GlbStats writeGlb(const std::string& path, const FiberSet& fibers, const LitFibers& lit, const ExportSettings& s,
                  const std::string& sourceName, const Model* /*core: TODO*/) {
    if (lit.color.size() != fibers.vertexCount())
        throw Error(Phase::Internal, "cannot write '" + path + "': lighting has " + std::to_string(lit.color.size()) +
                                         " colours for " + std::to_string(fibers.vertexCount()) + " vertices");
    if (fibers.vertexCount() >= 0xFFFFFFFFull / 2)
        throw Error(Phase::Output, "cannot write '" + path + "': too many vertices for 32-bit glTF indices");

    // Layers with strands, bottom to top.
    std::vector<size_t> layers;
    for (size_t L = 0; L < fibers.layerCount(); ++L)
        if (fibers.layerStart[L + 1] > fibers.layerStart[L]) layers.push_back(L);
    const size_t nl = layers.size();

    std::vector<glm::vec3> layerLo(nl), layerHi(nl);
    parallelFor(0, nl, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) layerBounds(fibers, layers[i], s, layerLo[i], layerHi[i]);
    }, 1);

    Grid grid;
    grid.bits = s.positionBits;
    {
        glm::vec3 lo(FLT_MAX), hi(-FLT_MAX);
        for (size_t i = 0; i < nl; ++i) { lo = glm::min(lo, layerLo[i]); hi = glm::max(hi, layerHi[i]); }
        if (nl == 0) lo = hi = glm::vec3(0.0f);
        grid.origin = lo;
        const glm::vec3 ext = hi - lo;
        // A hair over the extent so that float rounding in (p - origin) / step never lands past qmax.
        grid.range = std::max({ext.x, ext.y, ext.z}) * (1.0f + 4.0f * FLT_EPSILON);
        if (!(grid.range > 0.0f)) grid.range = 1.0f;
    }

    {
        // Each layer (and Draco inside) allocates, zero-fills and frees tens of MB in plain vectors;
        // glibc hands blocks that large back to the kernel on free, so every layer would fault its pages
        // in afresh (on this kind of VM a fault costs more than the coding). Keeping freed memory in the
        // heap for the next layer cut Draco's CPU time by about a quarter. Process-wide, set once.
        static std::once_flag once;
        std::call_once(once, [] {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's ceiling on 64-bit
            mallopt(M_TRIM_THRESHOLD, 1 << 30);
        });
    }

    std::vector<LayerOut> out(nl);
    std::vector<LayerGeom> geom(nl);  // none writes straight from the geometry: kept until written
    parallelFor(0, nl, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) {
            LayerGeom g;
            buildLayer(g, fibers, lit, layers[i], s, layerLo[i], layerHi[i]);
            switch (s.compress) {
                case Compression::None: encodeNone(out[i], g); break;
                case Compression::Meshopt: encodeMeshopt(out[i], g, grid); break;
                case Compression::Draco: encodeDraco(out[i], g, grid, path); break;
            }
            geom[i].layer = g.layer;
            geom[i].kind = g.kind;
            geom[i].mode = g.mode;
            if (s.compress == Compression::None) geom[i] = std::move(g);
        }
    }, 1);

    // Assemble the JSON: bufferViews over the concatenated layer blobs in buffer 0.
    JsonList bufferViews, accessors, meshes, nodes;
    size_t bin = 0, fallback = 0;
    GlbStats st;
    JsonList children;  // the layer nodes' indices
    const bool meshopt = s.compress == Compression::Meshopt, draco = s.compress == Compression::Draco;
    for (size_t i = 0; i < nl; ++i) {
        LayerOut& o = out[i];
        const LayerGeom& g = geom[i];
        size_t at[3];
        for (int r = 0; r < o.runs; ++r) {
            at[r] = bin;
            bin += padded(o.length[r]);
        }
        const std::string posType = meshopt ? num(kUnsignedShort) : num(kFloat);
        const std::string minmax = ",\"min\":" + vec3(o.lo) + ",\"max\":" + vec3(o.hi);
        size_t posAcc, colAcc, idxAcc;
        std::string prim;
        if (draco) {
            const size_t bv = bufferViews.add("{\"buffer\":0,\"byteOffset\":" + num(at[0]) +
                                              ",\"byteLength\":" + num(o.length[0]) + "}");
            posAcc = accessors.add("{\"componentType\":" + posType + ",\"count\":" + num(o.vertices) + ",\"type\":\"VEC3\"" + minmax + "}");
            colAcc = accessors.add("{\"componentType\":" + num(kUnsignedByte) + ",\"normalized\":true,\"count\":" + num(o.vertices) + ",\"type\":\"VEC4\"}");
            idxAcc = accessors.add("{\"componentType\":" + num(o.indexType) + ",\"count\":" + num(o.indices) + ",\"type\":\"SCALAR\"}");
            prim = ",\"extensions\":{\"KHR_draco_mesh_compression\":{\"bufferView\":" + num(bv) +
                   ",\"attributes\":{\"POSITION\":" + num(size_t(o.dracoPosId)) + ",\"COLOR_0\":" + num(size_t(o.dracoColId)) + "}}}";
        } else {
            size_t bv[3];
            const int targets[3] = {34962, 34962, 34963};
            for (int k = 0; k < 3; ++k) {
                std::string v;
                if (meshopt) {
                    fallback = (fallback + 3) & ~size_t(3);
                    v = "{\"buffer\":1,\"byteOffset\":" + num(fallback) + ",\"byteLength\":" + num(o.rawLength[k]) +
                        (k < 2 ? ",\"byteStride\":" + num(o.rawStride[k]) : "") + ",\"target\":" + num(targets[k]) +
                        ",\"extensions\":{\"EXT_meshopt_compression\":{\"buffer\":0,\"byteOffset\":" + num(at[k]) +
                        ",\"byteLength\":" + num(o.length[k]) + ",\"byteStride\":" + num(o.rawStride[k]) +
                        ",\"mode\":\"" + (k < 2 ? "ATTRIBUTES" : "INDICES") + "\",\"count\":" + num(k < 2 ? o.vertices : o.indices) + "}}}";
                    fallback += o.rawLength[k];
                } else {
                    v = "{\"buffer\":0,\"byteOffset\":" + num(at[k]) + ",\"byteLength\":" + num(o.length[k]) +
                        (k == 0 ? ",\"byteStride\":12" : k == 1 ? ",\"byteStride\":4" : "") + ",\"target\":" + num(targets[k]) + "}";
                }
                bv[k] = bufferViews.add(v);
            }
            posAcc = accessors.add("{\"bufferView\":" + num(bv[0]) + ",\"componentType\":" + posType + ",\"count\":" +
                                   num(o.vertices) + ",\"type\":\"VEC3\"" + minmax + "}");
            colAcc = accessors.add("{\"bufferView\":" + num(bv[1]) + ",\"componentType\":" + num(kUnsignedByte) +
                                   ",\"normalized\":true,\"count\":" + num(o.vertices) + ",\"type\":\"VEC4\"}");
            idxAcc = accessors.add("{\"bufferView\":" + num(bv[2]) + ",\"componentType\":" + num(o.indexType) + ",\"count\":" +
                                   num(o.indices) + ",\"type\":\"SCALAR\"}");
        }
        const size_t mesh = meshes.add("{\"name\":" + jsonQuote(layerName(g)) + ",\"primitives\":[{\"attributes\":{\"POSITION\":" +
                                       num(posAcc) + ",\"COLOR_0\":" + num(colAcc) + "},\"indices\":" + num(idxAcc) +
                                       ",\"material\":0,\"mode\":" + num(g.mode) + prim + "}]}");
        std::string node = "{\"name\":" + jsonQuote(layerName(g)) + ",\"mesh\":" + num(mesh);
        if (meshopt) {  // KHR_mesh_quantization: metres = origin + q * step
            const double t[3] = {grid.origin.x, grid.origin.y, grid.origin.z};
            const double sc = grid.step();
            const double scale[3] = {sc, sc, sc};
            node += ",\"translation\":" + vec3(t) + ",\"scale\":" + vec3(scale);
        }
        node += ",\"extras\":{\"layer\":" + num(g.layer) + ",\"directed\":" + (g.kind == StrandKind::Directed ? "true" : "false") + "}}";
        children.add(num(nodes.add(node)));
        st.vertices += o.vertices;
        st.indices += o.indices;
        st.primitives += 1;
    }
    const size_t root = nodes.add("{\"name\":\"felt\",\"children\":" + children.str() + "}");

    std::string used = "\"KHR_materials_unlit\"", required;
    if (draco) { used += ",\"KHR_draco_mesh_compression\""; required = "\"KHR_draco_mesh_compression\""; }
    if (meshopt) {
        used += ",\"EXT_meshopt_compression\",\"KHR_mesh_quantization\"";
        required = "\"EXT_meshopt_compression\",\"KHR_mesh_quantization\"";
    }
    std::string buffers = "[{\"byteLength\":" + num(bin) + "}";
    if (meshopt) buffers += ",{\"byteLength\":" + num(fallback) + ",\"extensions\":{\"EXT_meshopt_compression\":{\"fallback\":true}}}";
    buffers += "]";

    std::string json = std::string("{\"asset\":{\"version\":\"2.0\",\"generator\":\"felt ") + kVersion +
                       "\",\"extras\":{\"source\":" + jsonQuote(sourceName) + "}}";
    json += ",\"extensionsUsed\":[" + used + "]";
    if (!required.empty()) json += ",\"extensionsRequired\":[" + required + "]";
    json += ",\"scene\":0,\"scenes\":[{\"name\":" + jsonQuote(sourceName) + ",\"nodes\":[" + num(root) + "]}]";
    json += ",\"nodes\":" + nodes.str();
    if (nl) json += ",\"meshes\":" + meshes.str() + ",\"accessors\":" + accessors.str() + ",\"bufferViews\":" + bufferViews.str();
    json += ",\"materials\":[{\"name\":\"felt strands\",\"pbrMetallicRoughness\":{\"baseColorFactor\":[1,1,1,1],"
            "\"metallicFactor\":0,\"roughnessFactor\":1},\"alphaMode\":\"BLEND\",\"doubleSided\":true,"
            "\"extensions\":{\"KHR_materials_unlit\":{}}}]";
    if (bin) json += ",\"buffers\":" + buffers;
    json += "}";

    writeFile(path, json, out, bin);
    st.bytes = 12 + 8 + ((json.size() + 3) & ~size_t(3)) + (bin ? 8 + bin : 0);
    return st;
}

}  // namespace felt
