// The run's report, <stem>.json: what was read, what grew, what was written and how long each stage took,
// on JsonWriter (json.h), the exporters' one JSON writer. Spaced, one top-level key a line, lists of
// records one record a line: a person reads it, and scripts find "key": value in it.
#include "felt.h"
#include "json.h"
#include "settings.h"

#include <cstdlib>

namespace felt {

namespace {

// A settings value as JSON: a number as it is, anything else quoted.
std::string jsonValue(const std::string& v) {
    char* end = nullptr;
    std::strtod(v.c_str(), &end);
    bool number = !v.empty() && end == v.c_str() + v.size() && v.find_first_of("xXnN") == std::string::npos;
    return number ? v : jsonQuote(v);
}

void writeInput(JsonWriter& j, const Settings& s, const RunReport& r) {
    j.line(2).key("input").beginObject().field("path", s.input);
    if (r.sculpture)
        j.field("format", r.input.format).field("triangles", r.model.triangles).field("vertices", r.model.vertices)
            .field("textures", r.model.textures).key("area_m2").format("%.6g", r.model.area);
    else
        j.field("width", r.input.width).field("height", r.input.height).field("channels", r.input.channels).field("format", r.input.format);
    j.endObject();
}

// The parameter maps used, each with the range its 0..1 became.
void writeMaps(JsonWriter& j, const RunReport& r) {
    j.line(2).key("maps").beginArray();
    for (const MapSpec& m : r.maps)
        j.line(4).beginObject().field("name", kMapNames[size_t(m.name)]).field("file", m.file).key("lo").format("%g", double(m.lo))
            .key("hi").format("%g", double(m.hi)).endObject();
    j.line(2).endArray();
}

void writeLayers(JsonWriter& j, const RunReport& r) {
    j.line(2).key("layers").beginObject().field("undirected", r.undirectedLayers).field("directed", r.directedLayers)
        .field("upright", r.uprightLayers).field("total", r.undirectedLayers + r.directedLayers + r.uprightLayers)
        .field("grown", r.grownLayers).key("opacity").beginArray();
    for (float a : r.layerOpacity) j.format("%g", double(a));
    j.endArray().endObject();
}

// The wool palette (linear RGB and its sRGB hex, as a felter would pick it) and each colour's share of
// the strands.
void writePalette(JsonWriter& j, const RunReport& r) {
    size_t all = 0;
    for (size_t n : r.paletteCount) all += n;
    auto hex = [](float v) { return int(std::lround(255.0f * linearToSrgb(std::clamp(v, 0.0f, 1.0f)))); };
    j.line(2).key("palette").beginArray();
    for (size_t k = 0; k < r.palette.size(); ++k) {
        const glm::vec3 c = r.palette[k];
        char srgb[16];
        std::snprintf(srgb, sizeof srgb, "#%02x%02x%02x", hex(c.r), hex(c.g), hex(c.b));
        j.line(4).beginObject().key("linear").beginArray();
        for (int i = 0; i < 3; ++i) j.format("%.5f", double(c[i]));
        j.endArray().field("srgb", std::string(srgb)).key("share").format("%.5f", all ? double(r.paletteCount[k]) / double(all) : 0.0).endObject();
    }
    j.line(2).endArray();
}

// The preview covers what grew: output_size pixels from output_origin of the whole output raster (input
// size x --scale), fitting view_box, the world box a client must fit to draw the same picture.
void writeView(JsonWriter& j, const RunReport& r) {
    j.line(2).key("output_size").beginArray().number(r.outputSize.x).number(r.outputSize.y).endArray();
    j.line(2).key("output_origin").beginArray().number(r.outputOrigin.x).number(r.outputOrigin.y).endArray();
    j.line(2).key("view").beginArray().format("%g", double(r.view.x)).format("%g", double(r.view.y)).endArray();
    j.line(2).key("view_box").beginArray();
    for (const glm::vec3& p : {r.viewLo, r.viewHi}) {
        j.beginArray();
        for (int i = 0; i < 3; ++i) j.format("%.9g", double(p[i]));
        j.endArray();
    }
    j.endArray();
}

void writeGlbStats(JsonWriter& j, const Settings& s, const RunReport& r) {
    j.line(2).key("glb").beginObject().field("primitives", r.glb.primitives).field("vertices", r.glb.vertices)
        .field("indices", r.glb.indices).field("bytes", r.glb.bytes);
    if (s.exporter.geometry != Geometry::Shells)  // what the strands' primitives hold (visibility.cpp may leave some out)
        j.field("segments", r.glb.segments).field("layers", r.glb.layers);
    if (s.exporter.geometry == Geometry::Shells) {
        // What the shells hold: textures (sRGB PNG, straight alpha), their size, the GPU memory they take
        // with mipmaps, and each one's layers and height.
        const auto& sh = r.glb.shells;
        j.key("shells").beginObject().field("textures", sh.textures).field("width", sh.width).field("height", sh.height)
            .field("format", "image/png").field("image_bytes", sh.imageBytes).key("gpu_bytes").format("%.0f", sh.gpuBytes)
            .key("layers").beginArray();
        for (const auto& l : sh.layers) j.beginArray().number(size_t(l[0])).number(size_t(l[1])).endArray();
        j.endArray().key("heights_m").beginArray();
        for (float h : sh.heights) j.format("%.6g", double(h));
        j.endArray().endObject();
    }
    if (r.sculpture || r.glb.core.primitives > 0)  // an image's: its opaque base's quad (planGlb)
        j.key("core").beginObject().field("primitives", r.glb.core.primitives).field("vertices", r.glb.core.vertices)
            .field("triangles", r.glb.core.triangles).endObject();
    j.endObject();
}

void writeRun(JsonWriter& j, const Settings& s, const RunReport& r) {
    j.line(2).key("settings").beginObject();
    for (auto& [k, v] : settingsList(s)) j.line(4).key(k.c_str()).raw(jsonValue(v));
    j.line(2).endObject();
    j.line(2).key("seconds").beginObject();
    for (const StageTime& t : r.seconds) j.key(t.name.c_str()).format("%.4f", t.seconds);
    j.endObject();
    j.line(2).key("files").beginArray();
    for (const OutputFile& f : r.files) j.line(4).beginObject().field("kind", f.kind).field("path", f.path).field("bytes", f.bytes).endObject();
    j.line(2).endArray();
}

}  // namespace

std::string reportJson(const Settings& s, const RunReport& r) {
    JsonWriter j(JsonWriter::Spaced);
    j.beginObject().line(2).field("tool", "felt").line(2).field("version", kVersion);
    writeInput(j, s, r);
    if (!s.mask.empty()) j.line(2).field("mask", s.mask);
    if (!r.maps.empty()) writeMaps(j, r);
    j.line(2).field("seed", s.seed).line(2).field("kind", r.sculpture ? "sculpture" : "image").line(2).field("roots", r.roots);
    if (r.sculpture)  // what chose the roots per layer, and their spacing
        j.line(2).key("root_pitch_m").format("%.6g", r.rootPitch).line(2).field("density", r.density);
    j.line(2).field("strands", r.strands).line(2).field("vertices", r.vertices).line(2).field("segments", r.segments);
    // What grew of what could: alpha and the mask thin the strands out.
    j.line(2).key("grown").beginObject().field("strands", r.strands).field("of", r.candidates).key("fraction")
        .format("%.6f", r.candidates ? double(r.strands) / double(r.candidates) : 0.0).endObject();
    writeLayers(j, r);
    if (!r.palette.empty()) writePalette(j, r);
    writeView(j, r);
    if (!r.warnings.empty()) {
        j.line(2).key("warnings").beginArray();
        for (const std::string& w : r.warnings) j.string(w);
        j.endArray();
    }
    // The up-front estimate of the run's peak memory and the limit it was held to (--max-memory).
    j.line(2).key("memory").beginObject().key("estimate_bytes").format("%.0f", r.memoryEstimate).key("limit_bytes")
        .format("%.0f", r.memoryLimit).endObject();
    j.line(2).key("shadow_grid").beginArray().number(r.gridDims.x).number(r.gridDims.y).number(r.gridDims.z).endArray();
    if (s.exporter.glb) writeGlbStats(j, s, r);
    if (s.exporter.usd)  // the .usda's curves (exporters/usd.cpp); width_m: every curve's
        j.line(2).key("usd").beginObject().field("layers", r.usd.layers).field("curves", r.usd.curves).field("points", r.usd.points)
            .field("segments", r.usd.segments).key("width_m").format("%.9g", double(r.usd.width)).field("bytes", r.usd.bytes).endObject();
    writeRun(j, s, r);
    j.line(0).endObject();
    return j.str() + "\n";
}

}  // namespace felt
