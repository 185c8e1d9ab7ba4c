// Tiles: a flat piece cut into --tiles NxM, each tile its own run (--tile K), from one plan (docs/tiles.md).
//
// What a strand is depends on its own root and on the whole picture: its random streams are keyed by its
// root's pixel (Surface::rootKey), its start by the pixel's place in the whole image, its direction by the
// Sobel gradient there (a one-pixel ring), and beyond those by statistics of the whole picture: the edge
// gain's 90th percentile (ImagePlane::edgeGain), the palette's k-means clusters (woolPalette). Those are
// the plan's. The shadow and the preview look at more than a strand: the shadow grid's lattice is chosen
// on the whole piece's fibre box (the plan grows every tile's strands once to know it, keeping none), and
// a tile grows a halo of strands around its own so that the light columns and preview pixels over its
// own pixels see every strand the whole run has there. The preview is drawn in the whole preview's view.
#include "felt.h"

#include "settings.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>

namespace fs = std::filesystem;

namespace felt {

namespace {

constexpr int kPlanVersion = 1;

std::string hex(uint64_t v) {
    char b[20];
    std::snprintf(b, sizeof b, "%016llx", (unsigned long long)v);
    return b;
}

uint64_t fnv(uint64_t h, const void* data, size_t n) {
    const unsigned char* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 0x100000001b3ULL;
    return h;
}

// The halo, input pixels: how far from a tile's own pixels a strand can matter to them. Its reach (Eq. 2's
// segments and noise, as the memory estimate bounds it), the light's lateral travel through the felt's
// thickness (a light column over the tile crosses strands rooted that far away), the preview's parallax
// through the same thickness at the view's angle, the shadow grid's trilinear cells, and a pixel's margin.
int haloOf(const Settings& s) {
    const FiberSettings& f = s.fibers;
    const int layers = f.undirectedLayers + f.directedLayers + f.uprightLayers;
    const int segs = std::max(f.segments, f.uprightLayers > 0 ? f.uprightSegments : 0);
    float sigma = f.sigma;
    int mapSegs = segs;
    for (const MapSpec& spec : s.maps) {
        const MapSpec m = resolvedMap(spec, f);
        if (m.name == MapName::Segments) mapSegs = std::max(mapSegs, int(std::lround(std::max(m.lo, m.hi))));
        if (m.name == MapName::Sigma) sigma = std::max(sigma, std::max(m.lo, m.hi));
    }
    const float reach = f.segmentLength * (float(mapSegs) + 6.0f * sigma * std::sqrt(float(mapSegs)) +
                                           (f.uprightLayers > 0 ? float(f.uprightSegments) * f.curl : 0.0f));  // output pixels
    const float thick = float(std::max(layers - 1, 0)) * f.layerSpacing + 2.0f * reach;
    const glm::vec3 L = glm::normalize(s.shadow.lightDir);
    const float lightTan = std::sqrt(L.x * L.x + L.y * L.y) / std::max(std::fabs(L.z), 0.05f);
    const float view = glm::radians(std::max(std::fabs(s.preview.azimuth), std::fabs(s.preview.elevation)));
    const float viewTan = std::min(std::tan(view), 20.0f);
    const float out = reach + thick * (lightTan + viewTan) + 3.0f * s.shadow.voxelSize + 2.0f;
    return int(std::ceil(out / float(f.scale))) + 1;
}

nlohmann::json vec3(glm::vec3 v) { return {v.x, v.y, v.z}; }
glm::vec3 vec3(const nlohmann::json& j) { return {j.at(0).get<float>(), j.at(1).get<float>(), j.at(2).get<float>()}; }

// The settings a run resolves before it reads anything (resolveSettings, felt.cpp), for the plan's growth.
Settings resolved(const Settings& given) {
    Settings s = given;
    s.fibers.paletteResponse = paletteResponse(s.light);
    s.exporter.strandBase = true;  // tileSettings
    return s;
}

// A tiled piece's settings: its opaque base written as strands, never as the one-piece run's textured
// quad (planGlb draws that over the whole raster; a tile's would be cut from it, not built yet), so each
// tile's .glb holds its own strands of every layer.
Settings tileSettings(const Settings& given) {
    Settings s = given;
    s.exporter.strandBase = true;
    return s;
}

void checkTileable(const Settings& s) {
    if (isModelFile(s.input)) throw Error(Phase::Usage, "--tiles is for images (a flat piece); a model is felted whole");
    if (s.exporter.geometry == Geometry::Shells) throw Error(Phase::Usage, "--tiles writes strands (--geometry lines or ribbons), not shells");
    if (s.exporter.usd) throw Error(Phase::Usage, "--tiles does not write a .usda yet (--usd): a tile's would hold its halo's strands too");
    if (s.tiles.grid.x < 1 || s.tiles.grid.y < 1) throw Error(Phase::Usage, "--tiles must be NxM with N, M >= 1");
    if (s.light.sheen > 0.0f)
        throw Error(Phase::Usage, "--tiles does not take a sheen (--sheen, the silk and mohair styles) yet: its lobe is normalised over the whole piece's strands");
}

}  // namespace

std::string planPath(const std::string& dir) { return (fs::path(dir) / "plan.json").string(); }
std::string tileDir(const std::string& dir, int k) { return (fs::path(dir) / ("tile-" + std::to_string(k))).string(); }

glm::ivec4 PiecePlan::tile(int k) const {
    const int tx = k % tiles.x, ty = k / tiles.x;
    const int x0 = int(int64_t(tx) * width / tiles.x), x1 = int(int64_t(tx + 1) * width / tiles.x);
    const int y0 = int(int64_t(ty) * height / tiles.y), y1 = int(int64_t(ty + 1) * height / tiles.y);
    return {x0, y0, x1 - x0, y1 - y0};
}

glm::ivec4 PiecePlan::window(int k) const {
    const glm::ivec4 t = tile(k);
    const int x0 = std::max(0, t.x - halo), y0 = std::max(0, t.y - halo);
    const int x1 = std::min(width, t.x + t.z + halo), y1 = std::min(height, t.y + t.w + halo);
    return {x0, y0, x1 - x0, y1 - y0};
}

std::string PiecePlan::id() const { return hex(inputHash) + "-" + hex(optionsHash); }

uint64_t fileHash(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(Phase::Input, "cannot read '" + path + "'");
    uint64_t h = 0xcbf29ce484222325ULL;
    std::vector<char> buf(1 << 20);
    while (in) {
        in.read(buf.data(), std::streamsize(buf.size()));
        h = fnv(h, buf.data(), size_t(in.gcount()));
    }
    return h;
}

uint64_t optionsHash(const Settings& s) {
    uint64_t h = 0xcbf29ce484222325ULL;
    for (const auto& [name, value] : settingsList(s)) {
        if (name == "threads" || name == "max-memory") continue;  // how the run goes, not what it makes
        h = fnv(h, name.data(), name.size());
        h = fnv(h, "=", 1);
        h = fnv(h, value.data(), value.size());
        h = fnv(h, ";", 1);
    }
    for (const MapSpec& m : s.maps) {
        const std::string t = mapText(m) + ";" + hex(fileHash(m.file));
        h = fnv(h, t.data(), t.size());
    }
    if (!s.mask.empty()) {
        const std::string t = "mask;" + hex(fileHash(s.mask));
        h = fnv(h, t.data(), t.size());
    }
    return h;
}

PiecePlan makePlan(const Settings& given, const RunHooks& hooks) {
    if (std::string err = validate(given); !err.empty()) throw Error(Phase::Usage, err);
    checkTileable(given);
    const Settings s = resolved(given);
    const FiberSettings& f = s.fibers;
    const ImageInfo info = probeImage(s.input);
    PiecePlan p;
    p.input = fs::path(s.input).filename().string();
    p.width = info.width;
    p.height = info.height;
    p.tiles = s.tiles.grid;
    p.halo = haloOf(s);
    p.pitchIn = (f.size > 0.0f ? f.size : kImageSize) / float(std::max(p.width, p.height));
    // Tiles narrower than their halo grow more of their neighbours' strands than of their own; tiles of
    // under 8 pixels are not a piece's parts but its crumbs.
    const int minSide = std::max(8, p.halo);
    const int fitX = std::max(1, p.width / minSide), fitY = std::max(1, p.height / minSide);
    if (p.tiles.x > fitX || p.tiles.y > fitY) {
        char b[300];
        std::snprintf(b, sizeof b, "--tiles %dx%d: '%s' (%dx%d) cut that way makes tiles of %dx%d pixels, under their %d-pixel halo "
                      "(or 8); at most %dx%d", p.tiles.x, p.tiles.y, s.input.c_str(), p.width, p.height, p.width / p.tiles.x,
                      p.height / p.tiles.y, p.halo, fitX, fitY);
        throw Error(Phase::Usage, b);
    }
    checkMemory(info, s);
    p.inputHash = fileHash(s.input);
    p.optionsHash = optionsHash(s);

    if (hooks.started) hooks.started("plan");
    const auto t0 = std::chrono::steady_clock::now();
    const Image image = readImage(s.input);
    const std::vector<float> mask = s.mask.empty() ? std::vector<float>() : readMask(s.mask, image.width, image.height);
    std::vector<ParamMap> maps;
    for (const MapSpec& m : s.maps) maps.push_back(readParamMap(resolvedMap(m, f)));
    {
        // The whole picture's statistics: its edge gain and its wools.
        ImagePlane whole(image, mask, f);
        if (!(whole.coverageSum() > 0.0)) throw Error(Phase::Input, "nothing to grow: every pixel of '" + s.input + "' is transparent (alpha 0)");
        p.edgeGain = whole.edgeGain;
        p.palette = woolPalette(whole, f, s.seed);
    }
    // Every tile's own strands, grown once for the whole piece's box and framing: min and max are exact in
    // any order, so these are the whole run's bits.
    PieceBounds box{glm::vec3(INFINITY), glm::vec3(-INFINITY), INFINITY, 0.0f, 0.0f};
    int x0 = INT_MAX, y0 = INT_MAX, x1 = INT_MIN, y1 = INT_MIN;
    for (int k = 0; k < p.count(); ++k) {
        ImagePlane plane(image, mask, f, p.tile(k), p.edgeGain);
        plane.maps = maps;
        const StrandPlan sp = planStrands(plane, f, s.seed, &p.palette);
        if (sp.strands.empty()) continue;
        const FiberSet fibers = growFibers(plane, sp, f, s.seed);
        include(box, pieceBounds(fibers));
        p.strands += fibers.fiberCount();
        for (uint32_t r : fibers.root) {
            const glm::ivec2 q = plane.pixelOf(r);
            x0 = std::min(x0, q.x), x1 = std::max(x1, q.x), y0 = std::min(y0, q.y), y1 = std::max(y1, q.y);
        }
    }
    if (p.strands == 0) throw Error(Phase::Input, "nothing to grow: no strand of '" + s.input + "' grew");
    p.bounds = box;
    const glm::vec3 lo = box.lo, hi = box.hi;
    // The whole preview's framing (ImagePlane::framing over what grew).
    p.frame = ImagePlane(image, mask, f, {0, 0, 1, 1}, p.edgeGain).framingOf({x0, y0, x1, y1}, lo.z, hi.z);
    if (hooks.finished) hooks.finished({"plan", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()});
    return p;
}

void writePlan(const std::string& path, const PiecePlan& p) {
    nlohmann::json j;
    j["felt_plan"] = kPlanVersion;
    j["input"] = p.input;
    j["input_hash"] = hex(p.inputHash);
    j["options_hash"] = hex(p.optionsHash);
    j["width"] = p.width;
    j["height"] = p.height;
    j["tiles"] = {p.tiles.x, p.tiles.y};
    j["halo"] = p.halo;
    j["pitch_in"] = p.pitchIn;
    j["edge_gain"] = p.edgeGain;
    j["palette"] = nlohmann::json::array();
    for (glm::vec3 c : p.palette) j["palette"].push_back(vec3(c));
    j["bounds"] = {vec3(p.bounds.lo), vec3(p.bounds.hi)};
    j["bands"] = {p.bounds.firstY, p.bounds.reachDown, p.bounds.reachUp};
    const Framing& fr = p.frame;
    j["frame"] = {{"width", fr.width}, {"height", fr.height}, {"lo", vec3(fr.lo)}, {"hi", vec3(fr.hi)}, {"origin", {fr.origin.x, fr.origin.y}}};
    j["strands"] = p.strands;
    const std::string text = j.dump(1) + "\n";
    OutputSet out(fs::path(path).parent_path().string());
    out.write(fs::path(path).filename().string(), [&](const OutputPath& o) { writeFileBytes(o, text.data(), text.size()); });
    out.commit();
}

namespace {

PiecePlan parsePlan(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw Error(Phase::Input, "no plan '" + path + "' (felt INPUT --tiles NxM --plan-only -o DIR writes it)");
    PiecePlan p;
    try {
        const nlohmann::json j = nlohmann::json::parse(in);
        if (j.at("felt_plan").get<int>() != kPlanVersion) throw Error(Phase::Input, "'" + path + "' is a plan of another felt version");
        p.input = j.at("input").get<std::string>();
        p.inputHash = std::stoull(j.at("input_hash").get<std::string>(), nullptr, 16);
        p.optionsHash = std::stoull(j.at("options_hash").get<std::string>(), nullptr, 16);
        p.width = j.at("width").get<int>();
        p.height = j.at("height").get<int>();
        p.tiles = {j.at("tiles").at(0).get<int>(), j.at("tiles").at(1).get<int>()};
        p.halo = j.at("halo").get<int>();
        p.pitchIn = j.at("pitch_in").get<float>();
        p.edgeGain = j.at("edge_gain").get<float>();
        for (const auto& c : j.at("palette")) p.palette.push_back(vec3(c));
        p.bounds.lo = vec3(j.at("bounds").at(0));
        p.bounds.hi = vec3(j.at("bounds").at(1));
        p.bounds.firstY = j.at("bands").at(0).get<float>();
        p.bounds.reachDown = j.at("bands").at(1).get<float>();
        p.bounds.reachUp = j.at("bands").at(2).get<float>();
        const auto& fr = j.at("frame");
        p.frame.width = fr.at("width").get<int>();
        p.frame.height = fr.at("height").get<int>();
        p.frame.lo = vec3(fr.at("lo"));
        p.frame.hi = vec3(fr.at("hi"));
        p.frame.origin = {fr.at("origin").at(0).get<int>(), fr.at("origin").at(1).get<int>()};
        p.strands = j.at("strands").get<size_t>();
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw Error(Phase::Input, "'" + path + "' is not a felt plan: " + e.what());
    }
    if (p.tiles.x < 1 || p.tiles.y < 1 || p.width < p.tiles.x || p.height < p.tiles.y)
        throw Error(Phase::Input, "'" + path + "' is not a felt plan: its tiles do not fit its image");
    return p;
}

}  // namespace

PiecePlan readPlan(const std::string& path, const Settings& s) {
    PiecePlan p = parsePlan(path);
    if (p.inputHash != fileHash(s.input))
        throw Error(Phase::Input, "'" + path + "' is the plan of another input ('" + p.input + "' as it was), not of '" + s.input +
                                      "'; make the plan again (--plan-only) or use its own folder");
    if (p.optionsHash != optionsHash(resolved(s)))
        throw Error(Phase::Input, "'" + path + "' was planned with other options than these; give the plan's options, or make the plan again (--plan-only)");
    if (p.tiles != s.tiles.grid)
        throw Error(Phase::Input, "'" + path + "' cuts the piece into " + std::to_string(p.tiles.x) + "x" + std::to_string(p.tiles.y) +
                                      " tiles, not --tiles " + std::to_string(s.tiles.grid.x) + "x" + std::to_string(s.tiles.grid.y));
    return p;
}

PiecePlan readPlanForMerge(const std::string& path) { return parsePlan(path); }

std::string tileRecord(const RunState& run) {
    const PiecePlan& p = *run.piece;
    const glm::ivec4 t = p.tile(run.tile);
    nlohmann::json j;
    j["felt_tile"] = kPlanVersion;
    j["plan"] = p.id();
    j["tile"] = run.tile;
    j["tiles"] = {p.tiles.x, p.tiles.y};
    j["own"] = {t.x, t.y, t.z, t.w};
    j["window"] = {p.window(run.tile).x, p.window(run.tile).y, p.window(run.tile).z, p.window(run.tile).w};
    j["crop"] = {run.frame.crop.x, run.frame.crop.y, run.frame.crop.z, run.frame.crop.w};
    j["strands"] = run.ownStrands;
    j["grown"] = run.fibers.fiberCount();
    j["stem"] = run.stem;
    nlohmann::json files = nlohmann::json::array();
    for (const auto& [kind, path] : run.written) files.push_back(kind);
    j["files"] = files;
    return j.dump(1) + "\n";
}

RunReport runTile(const Settings& given, const PiecePlan& plan, int k, const RunHooks& hooks) {
    Settings s = given;
    s.outDir = tileDir(given.outDir, k);
    s.tiles.index = k;
    s.tiles.planOnly = false;
    RunState run(s, hooks);
    run.piece = &plan;
    run.tile = k;
    return runPhases(run);
}

RunReport runTiles(const Settings& given, const RunHooks& hooks) {
    const Settings s = tileSettings(given);
    if (std::string err = validate(s); !err.empty()) throw Error(Phase::Usage, err);
    checkTileable(s);
    const auto t0 = std::chrono::steady_clock::now();
    PiecePlan plan;
    RunReport all;
    const std::string path = planPath(s.outDir);
    if (s.tiles.index >= 0) {
        plan = readPlan(path, s);
        if (s.tiles.index >= plan.count())
            throw Error(Phase::Usage, "--tile " + std::to_string(s.tiles.index) + " is out of range: --tiles " + std::to_string(plan.tiles.x) +
                                          "x" + std::to_string(plan.tiles.y) + " has tiles 0.." + std::to_string(plan.count() - 1));
        return runTile(s, plan, s.tiles.index, hooks);
    }
    plan = makePlan(s, hooks);
    writePlan(path, plan);
    all.files.push_back({"plan", path, size_t(fs::file_size(path))});
    if (s.tiles.planOnly) return all;
    // Every tile in turn, in this process; on a terminal, done / total and the time left.
    const bool live = !s.quiet && isatty(2);
    for (int k = 0; k < plan.count(); ++k) {
        RunReport r = runTile(s, plan, k, hooks);
        all.strands += r.strands;
        all.vertices += r.vertices;
        for (OutputFile& f : r.files) all.files.push_back(std::move(f));
        const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (live) std::fprintf(stderr, "\r\033[Kfelt: tiles %d / %d done, %.0f s left", k + 1, plan.count(), el / (k + 1) * (plan.count() - k - 1));
    }
    if (live) std::fprintf(stderr, "\r\033[K");
    all.strands = plan.strands;  // the piece's own (the tiles' halos counted once)
    all.seconds.push_back({"total", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()});
    return all;
}

}  // namespace felt
