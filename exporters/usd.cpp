// USD export (--usd): <stem>.usda, a text USD layer of the strands as linear BasisCurves, for the tools
// that draw strands as strands (Unreal's grooms, Houdini, Omniverse, Blender's hair curves), where glTF
// has only one-pixel lines. Written by hand (Debian has no USD library); read back by TinyUSDZ in the
// tests (tests/js/usd_check.mjs).
//
//   /felt                 Xform, the defaultPrim; metersPerUnit 1, upAxis Y: the .glb's frame and units
//     strands             Xform with GroomAPI applied, for Unreal's USD importer to make a groom of it,
//                         each BasisCurves child a group (issue 30's schema; no Unreal run here)
//       layerNN_KIND      BasisCurves per layer written, bottom first: type linear, curveVertexCounts,
//                         points, widths (constant: --ribbon-width output pixels, the .glb's ribbons'
//                         width), primvars:displayColor and primvars:displayOpacity per vertex
//     core                Mesh: a sculpture's model (or a flat piece's base quad), its UVs as primvars:st
//                         and its baked light as displayColor, bound to a UsdPreviewSurface per material
//     looks               the materials; a texture is a UsdUVTexture of a file beside the .usda
//     shadow              Volume: the .vdb's grids as OpenVDBAsset fields density and transmittance
//
// What is written of the strands is what the .glb's lines write (planGlb's selection: what no front view
// sees and the straight vertices of --simplify left out), so a curve is a run of joined written vertices
// and the two files hold the same points, colours and segments. Colours: the baked light (Eq. 5, as the
// .glb's COLOR_0, clamped to 0..1, linear) or the wool's own unlit colour (--usd-color wool).
//
// Numbers are the shortest decimal that reads back as the same 32-bit float (std::to_chars), so a reader
// gets the .glb's floats exactly. Layers are formatted in chunks in parallel and written in order: the
// bytes do not depend on --threads.
#include "felt.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cfloat>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace felt {

namespace {

// A buffered writer on the output's descriptor: the file is written as it is made, a megabyte at a time.
class UsdOut {
public:
    explicit UsdOut(const OutputPath& out) : path_(out.path), fd_(openOutput(out)) { buf_.reserve(kFlush + 65536); }
    ~UsdOut() {
        if (fd_ >= 0) ::close(fd_);
    }
    UsdOut& operator<<(const std::string& s) {
        buf_ += s;
        if (buf_.size() >= kFlush) flush();
        return *this;
    }
    UsdOut& operator<<(const char* s) { return *this << std::string(s); }
    size_t bytes() const { return written_ + buf_.size(); }
    void close() {
        flush();
        const int fd = fd_;
        fd_ = -1;
        if (::close(fd) != 0) fail(errno);
    }

private:
    static constexpr size_t kFlush = size_t(1) << 20;
    void flush() {
        for (size_t done = 0; done < buf_.size();) {
            const ssize_t w = ::write(fd_, buf_.data() + done, buf_.size() - done);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) fail(w < 0 ? errno : EIO);
            done += size_t(w);
        }
        written_ += buf_.size();
        buf_.clear();
    }
    [[noreturn]] void fail(int err) const { throw Error(Phase::Output, "cannot write '" + path_ + "': " + std::strerror(err)); }
    std::string path_, buf_;
    int fd_ = -1;
    size_t written_ = 0;
};

// The shortest decimal that reads back as v (to_chars' round trip). Non-finite values never reach a
// writer (the stages keep positions and colours finite).
void put(std::string& s, float v) {
    char b[32];
    const auto r = std::to_chars(b, b + sizeof b, v);
    s.append(b, r.ptr);
}
void put(std::string& s, uint32_t v) {
    char b[16];
    const auto r = std::to_chars(b, b + sizeof b, v);
    s.append(b, r.ptr);
}
void put(std::string& s, glm::vec3 v) {
    s += '(';
    put(s, v.x);
    s += ", ";
    put(s, v.y);
    s += ", ";
    put(s, v.z);
    s += ')';
}
void put(std::string& s, glm::vec2 v) {
    s += '(';
    put(s, v.x);
    s += ", ";
    put(s, v.y);
    s += ')';
}
std::string str(float v) {
    std::string s;
    put(s, v);
    return s;
}
std::string str(glm::vec3 v) {
    std::string s;
    put(s, v);
    return s;
}

// A string literal's contents: printable ASCII as is (quote and backslash escaped), anything else '_'
// (a file name may hold any byte; the doc string only names the source).
std::string quoted(const std::string& t) {
    std::string s = "\"";
    for (unsigned char c : t) {
        if (c == '"' || c == '\\') s += '\\';
        s += c >= 0x20 && c < 0x7f ? char(c) : '_';
    }
    return s + '"';
}

// An asset path @./name@: a name holding '@' or a control character cannot be one.
std::string assetPath(const std::string& path, const std::string& name) {
    for (unsigned char c : name)
        if (c == '@' || c < 0x20 || c == 0x7f)
            throw Error(Phase::Output, "cannot write '" + path + "': '" + name + "' cannot be named in a USD asset path (it holds '@' or a control character)");
    return "@./" + name + "@";
}

// An array attribute's values [0, n), formatted by `one(i, s)` in chunks in parallel and written in
// order, kPerLine values a line.
constexpr size_t kChunk = 32768, kPerLine = 8;
template <class One>
void putArray(UsdOut& o, size_t n, One&& one) {
    o << "[";
    const size_t chunks = (n + kChunk - 1) / kChunk;
    // A batch of chunks at a time: the text of at most a few chunks per worker is held.
    const size_t batch = std::max<size_t>(1, size_t(std::max(threadCount(), 1)) * 4);
    std::vector<std::string> text;
    for (size_t c0 = 0; c0 < chunks; c0 += batch) {
        const size_t c1 = std::min(chunks, c0 + batch);
        text.assign(c1 - c0, std::string());
        parallelFor(c0, c1, [&](size_t b, size_t e) {
            for (size_t c = b; c < e; ++c) {
                std::string& s = text[c - c0];
                const size_t i0 = c * kChunk, i1 = std::min(n, i0 + kChunk);
                s.reserve((i1 - i0) * 24);
                for (size_t i = i0; i < i1; ++i) {
                    if (i > 0) s += i % kPerLine == 0 ? ",\n                " : ", ";
                    one(i, s);
                }
            }
        }, 1);
        for (const std::string& s : text) o << s;
    }
    o << "]";
}

// A layer's curves: the written vertices in order, and per curve its vertex count and fiber.
struct LayerCurves {
    std::vector<uint32_t> vertex, count, fiberOf;  // fiberOf: per written vertex
    glm::vec3 lo{FLT_MAX}, hi{-FLT_MAX};
};

// Fibers [fb, fe): each fiber whole, or with a selection its runs of joined written vertices (a vertex
// flagged kJoined is joined to the fiber's next written one), each of two vertices or more.
LayerCurves layerCurves(const FiberSet& f, uint32_t fb, uint32_t fe, const GlbSelection* sel) {
    LayerCurves c;
    const bool all = !sel || sel->all();
    for (uint32_t fi = fb; fi < fe; ++fi) {
        const uint32_t a = f.fiberStart[fi], b = f.fiberStart[fi + 1];
        uint32_t run = 0;
        auto end = [&] {
            if (run == 1) {  // a lone vertex is no curve
                c.vertex.pop_back();
                c.fiberOf.pop_back();
            } else if (run > 1) {
                c.count.push_back(run);
            }
            run = 0;
        };
        for (uint32_t v = a; v < b; ++v) {
            if (!all && !(sel->flags[v] & GlbSelection::kWritten)) continue;
            c.vertex.push_back(v);
            c.fiberOf.push_back(fi);
            ++run;
            if (!all && !(sel->flags[v] & GlbSelection::kJoined)) end();
        }
        end();
    }
    for (uint32_t v : c.vertex) {
        c.lo = glm::min(c.lo, f.positions[v]);
        c.hi = glm::max(c.hi, f.positions[v]);
    }
    return c;
}

std::string layerPrim(size_t L, StrandKind k) {
    char b[64];
    std::snprintf(b, sizeof b, "layer%02zu_%s", L, kindName(k));
    return b;
}

void writeLayer(UsdOut& o, const FiberSet& f, const LitFibers& lit, size_t L, const LayerCurves& c, float width, UsdColor color,
                UsdStats& st) {
    const std::string in = "            ";
    o << "        def BasisCurves \"" << layerPrim(L, f.layerKind[L]) << "\"\n        {\n";
    o << in << "uniform token type = \"linear\"\n" << in << "uniform token wrap = \"nonperiodic\"\n";
    // The extent holds the curves' width (UsdGeomCurves: the points' box grown by half the widest).
    const glm::vec3 h(0.5f * width);
    o << in << "float3[] extent = [" << str(c.lo - h) << ", " << str(c.hi + h) << "]\n";
    o << in << "int[] curveVertexCounts = ";
    putArray(o, c.count.size(), [&](size_t i, std::string& s) { put(s, c.count[i]); });
    o << "\n" << in << "point3f[] points = ";
    putArray(o, c.vertex.size(), [&](size_t i, std::string& s) { put(s, f.positions[c.vertex[i]]); });
    o << "\n" << in << "float[] widths = [" << str(width) << "] (\n" << in << "    interpolation = \"constant\"\n" << in << ")\n";
    o << in << "color3f[] primvars:displayColor = ";
    putArray(o, c.vertex.size(), [&](size_t i, std::string& s) {
        const glm::vec3 rgb = color == UsdColor::Wool ? f.color[c.fiberOf[i]] : lit.colorOf(f, c.vertex[i], c.fiberOf[i]);
        put(s, glm::clamp(rgb, 0.0f, 1.0f));  // as the .glb's COLOR_0
    });
    o << " (\n" << in << "    interpolation = \"vertex\"\n" << in << ")\n";
    o << in << "float[] primvars:displayOpacity = ";
    putArray(o, c.vertex.size(), [&](size_t i, std::string& s) {
        put(s, std::clamp(lit.alpha.empty() ? lit.layerOpacity[L] : lit.alpha[c.vertex[i]], 0.0f, 1.0f));
    });
    o << " (\n" << in << "    interpolation = \"vertex\"\n" << in << ")\n        }\n";
    st.curves += c.count.size();
    st.points += c.vertex.size();
    st.segments += c.vertex.size() - c.count.size();
    ++st.layers;
}

const char* wrapName(Texture::Wrap w) { return w == Texture::Clamp ? "clamp" : w == Texture::Mirror ? "mirror" : "repeat"; }

// The core: one Mesh of every triangle, a GeomSubset per material (bound to its look), the baked light
// per vertex as displayColor (what a viewer without the material shows, as the .glb's COLOR_0 times the
// base colour), the UVs flipped to USD's st (origin at the bottom left; glTF's v runs down).
void writeCore(UsdOut& o, const std::string& path, const Model& m, const LitFibers& lit, const std::vector<std::string>& textureFiles) {
    const size_t nv = m.positions.size();
    const std::string in = "        ";
    o << "\n    def Mesh \"core\" (\n        prepend apiSchemas = [\"MaterialBindingAPI\"]\n    )\n    {\n";
    o << in << "uniform token subdivisionScheme = \"none\"\n" << in << "uniform token orientation = \"rightHanded\"\n";
    o << in << "uniform bool doubleSided = 1\n";
    o << in << "float3[] extent = [" << str(m.boundsMin) << ", " << str(m.boundsMax) << "]\n";
    o << in << "int[] faceVertexCounts = ";
    putArray(o, m.triangles.size(), [&](size_t, std::string& s) { s += '3'; });
    o << "\n" << in << "int[] faceVertexIndices = ";
    putArray(o, m.triangles.size(), [&](size_t t, std::string& s) {
        put(s, m.triangles[t].x);
        s += ", ";
        put(s, m.triangles[t].y);
        s += ", ";
        put(s, m.triangles[t].z);
    });
    o << "\n" << in << "point3f[] points = ";
    putArray(o, nv, [&](size_t v, std::string& s) { put(s, m.positions[v]); });
    if (m.normals.size() == nv) {
        o << "\n" << in << "normal3f[] normals = ";
        putArray(o, nv, [&](size_t v, std::string& s) { put(s, m.normals[v]); });
        o << " (\n" << in << "    interpolation = \"vertex\"\n" << in << ")";
    }
    if (m.uvs.size() == nv) {
        o << "\n" << in << "texCoord2f[] primvars:st = ";
        putArray(o, nv, [&](size_t v, std::string& s) { put(s, glm::vec2(m.uvs[v].x, 1.0f - m.uvs[v].y)); });
        o << " (\n" << in << "    interpolation = \"vertex\"\n" << in << ")";
    }
    o << "\n" << in << "color3f[] primvars:displayColor = ";
    putArray(o, nv, [&](size_t v, std::string& s) {
        const glm::vec3 vc = m.colors.size() == nv ? glm::vec3(m.colors[v]) : glm::vec3(1.0f);
        const glm::vec3 l = v < lit.coreLight.size() ? lit.coreLight[v] : glm::vec3(1.0f);
        put(s, glm::clamp(vc * l, 0.0f, 1.0f));
    });
    o << " (\n" << in << "    interpolation = \"vertex\"\n" << in << ")\n";
    const bool one = m.materials.size() == 1;
    if (one) o << in << "rel material:binding = </felt/looks/core0>\n";
    for (size_t k = 0; !one && k < m.materials.size(); ++k) {
        std::vector<uint32_t> faces;
        for (size_t t = 0; t < m.triangles.size(); ++t)
            if (m.triangleMaterial[t] == k) faces.push_back(uint32_t(t));
        if (faces.empty()) continue;
        o << "\n" << in << "def GeomSubset \"material" << std::to_string(k) << "\" (\n" << in << "    prepend apiSchemas = [\"MaterialBindingAPI\"]\n";
        o << in << ")\n" << in << "{\n" << in << "    uniform token elementType = \"face\"\n" << in << "    uniform token familyName = \"materialBind\"\n";
        o << in << "    int[] indices = ";
        putArray(o, faces.size(), [&](size_t i, std::string& s) { put(s, faces[i]); });
        o << "\n" << in << "    rel material:binding = </felt/looks/core" << std::to_string(k) << ">\n" << in << "}\n";
    }
    o << "    }\n";

    // The looks: UsdPreviewSurface, diffuse the base colour times the texture (UsdUVTexture's scale), lit
    // by the client (USD has no unlit surface; the baked light is the displayColor above). A masked
    // material (a flat piece's base quad) cuts at alpha 0.5, as the .glb's alphaMode MASK.
    o << "\n    def Scope \"looks\"\n    {\n";
    for (size_t k = 0; k < m.materials.size(); ++k) {
        const Material& mat = m.materials[k];
        const std::string look = "/felt/looks/core" + std::to_string(k), i2 = "            ", i3 = "                ";
        o << "        def Material \"core" << std::to_string(k) << "\"\n        {\n";
        o << i2 << "token outputs:surface.connect = <" << look << "/surface.outputs:surface>\n";
        o << "\n" << i2 << "def Shader \"surface\"\n" << i2 << "{\n" << i3 << "uniform token info:id = \"UsdPreviewSurface\"\n";
        const bool tex = mat.texture >= 0 && size_t(mat.texture) < textureFiles.size();
        if (tex) o << i3 << "color3f inputs:diffuseColor.connect = <" << look << "/texture.outputs:rgb>\n";
        else o << i3 << "color3f inputs:diffuseColor = " << str(glm::vec3(mat.baseColor)) << "\n";
        if (mat.mask) {
            if (tex) o << i3 << "float inputs:opacity.connect = <" << look << "/texture.outputs:a>\n";
            o << i3 << "float inputs:opacityThreshold = 0.5\n";
        }
        o << i3 << "float inputs:metallic = 0\n" << i3 << "float inputs:roughness = 1\n" << i3 << "token outputs:surface\n" << i2 << "}\n";
        if (tex) {
            const Texture& t = m.textures[size_t(mat.texture)];
            o << "\n" << i2 << "def Shader \"st\"\n" << i2 << "{\n" << i3 << "uniform token info:id = \"UsdPrimvarReader_float2\"\n";
            o << i3 << "string inputs:varname = \"st\"\n" << i3 << "float2 outputs:result\n" << i2 << "}\n";
            o << "\n" << i2 << "def Shader \"texture\"\n" << i2 << "{\n" << i3 << "uniform token info:id = \"UsdUVTexture\"\n";
            o << i3 << "asset inputs:file = " << assetPath(path, textureFiles[size_t(mat.texture)]) << "\n";
            o << i3 << "float2 inputs:st.connect = <" << look << "/st.outputs:result>\n";
            o << i3 << "token inputs:sourceColorSpace = \"sRGB\"\n";
            o << i3 << "token inputs:wrapS = \"" << wrapName(t.wrapU) << "\"\n" << i3 << "token inputs:wrapT = \"" << wrapName(t.wrapV) << "\"\n";
            const glm::vec4 b = mat.baseColor;
            o << i3 << "float4 inputs:scale = (" << str(b.r) << ", " << str(b.g) << ", " << str(b.b) << ", " << str(b.a) << ")\n";
            o << i3 << "float3 outputs:rgb\n" << i3 << "float outputs:a\n" << i2 << "}\n";
        }
        o << "        }\n";
    }
    o << "    }\n";
}

// The .vdb's two grids as fields of one Volume (UsdVol): density (the fibres' length per volume, a fog
// volume) and transmittance (Eq. 1's T), in the world frame the .vdb keeps.
void writeVolume(UsdOut& o, const std::string& path, const std::string& vdbFile) {
    const std::string file = assetPath(path, vdbFile);
    o << "\n    def Volume \"shadow\"\n    {\n";
    o << "        rel field:density = </felt/shadow/density>\n        rel field:transmittance = </felt/shadow/transmittance>\n";
    for (const char* name : {"density", "transmittance"}) {
        o << "\n        def OpenVDBAsset \"" << name << "\"\n        {\n";
        o << "            asset filePath = " << file << "\n            token fieldName = \"" << name << "\"\n        }\n";
    }
    o << "    }\n";
}

}  // namespace

UsdStats writeUsd(const OutputPath& out, const FiberSet& fibers, const LitFibers& lit, const ExportSettings& s,
                  const std::string& sourceName, const Model* core, const GlbSelection* sel,
                  const std::vector<std::string>& textureFiles, const std::string& vdbFile) {
    const std::string& path = out.path;
    if (lit.vertexCount() != fibers.vertexCount())
        throw Error(Phase::Internal, "cannot write '" + path + "': lighting has " + std::to_string(lit.vertexCount()) +
                                         " colours for " + std::to_string(fibers.vertexCount()) + " vertices");
    UsdStats st;
    UsdOut o(out);
    o << "#usda 1.0\n(\n    defaultPrim = \"felt\"\n";
    o << "    doc = " << quoted(std::string("felt ") + kVersion + " from " + sourceName) << "\n";
    o << "    metersPerUnit = 1\n    upAxis = \"Y\"\n)\n";
    o << "\ndef Xform \"felt\" (\n    kind = \"component\"\n)\n{\n";
    // The strand's width: the .glb's ribbons' (--ribbon-width output pixels), one for every curve.
    const float width = s.ribbonWidth * fibers.pitch;
    o << "    def Xform \"strands\" (\n        prepend apiSchemas = [\"GroomAPI\"]\n    )\n    {\n";
    for (size_t L = 0; L < fibers.layerCount(); ++L) {
        const LayerCurves c = layerCurves(fibers, fibers.layerStart[L], fibers.layerStart[L + 1], sel);
        if (!c.count.empty()) writeLayer(o, fibers, lit, L, c, width, s.usdColor, st);
    }
    o << "    }\n";
    if (core && !core->positions.empty()) writeCore(o, path, *core, lit, textureFiles);
    if (!vdbFile.empty()) writeVolume(o, path, vdbFile);
    o << "}\n";
    o.close();
    st.bytes = o.bytes();
    st.width = width;
    return st;
}

}  // namespace felt
