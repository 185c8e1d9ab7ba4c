// felt --merge DIR: the tiles of a plan (tiles.cpp) as one piece: one .vdb (mergeVdb), the whole preview
// stitched from the tiles' own pixels, and a 3D Tiles 1.1 tileset.json whose leaves are the tiles' .glb
// files and whose root is a coarser level: one quad textured with the preview (docs/tiles.md).
#include "felt.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace felt {

namespace {

// The parent level's texture: the preview at most this wide (its longer side).
constexpr int kParentTexture = 1024;

// A glTF box (y up, metres) as a 3D Tiles box (z up: glTF content is turned +90 degrees about x, so glTF
// (x, y, z) is tileset (x, -z, y)): centre, then the three half-axes.
nlohmann::json boxOf(glm::vec3 lo, glm::vec3 hi) {
    const glm::vec3 c = 0.5f * (lo + hi), h = glm::max(0.5f * (hi - lo), glm::vec3(1e-6f));
    return {c.x, -c.z, c.y, h.x, 0.0, 0.0, 0.0, h.z, 0.0, 0.0, 0.0, h.y};
}

struct TileFiles {
    nlohmann::json record;
    std::string dir, glb, vdb, preview;
};

// Tile k's record and files; one line naming the tile when it is missing, half-written or another plan's.
TileFiles readTile(const std::string& dir, const PiecePlan& plan, int k) {
    TileFiles t;
    t.dir = tileDir(dir, k);
    std::error_code ec;
    std::string rec;
    if (fs::is_directory(t.dir, ec))
        for (const auto& e : fs::directory_iterator(t.dir, ec)) {
            const std::string n = e.path().filename().string();
            if (n.size() > 10 && n.compare(n.size() - 10, 10, ".tile.json") == 0) rec = e.path().string();
        }
    const std::string again = " (felt INPUT --tiles " + std::to_string(plan.tiles.x) + "x" + std::to_string(plan.tiles.y) + " --tile " +
                              std::to_string(k) + " -o " + dir + " makes it)";
    if (rec.empty()) throw Error(Phase::Input, "tile " + std::to_string(k) + " is missing or half-written: no " + t.dir + "/<stem>.tile.json" + again);
    try {
        std::ifstream in(rec);
        t.record = nlohmann::json::parse(in);
        if (t.record.at("plan").get<std::string>() != plan.id() || t.record.at("tile").get<int>() != k)
            throw Error(Phase::Input, "tile " + std::to_string(k) + " ('" + rec + "') is of another plan than '" + planPath(dir) + "'" + again);
        const std::string stem = t.record.at("stem").get<std::string>();
        for (const auto& kind : t.record.at("files")) {
            const std::string kd = kind.get<std::string>();
            if (kd == "glb") t.glb = (fs::path(t.dir) / (stem + ".glb")).string();
            if (kd == "vdb") t.vdb = (fs::path(t.dir) / (stem + ".vdb")).string();
            if (kd == "preview")
                for (const char* ext : {".png", ".exr"})
                    if (fs::exists(fs::path(t.dir) / (stem + ext), ec)) t.preview = (fs::path(t.dir) / (stem + ext)).string();
        }
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw Error(Phase::Input, "tile " + std::to_string(k) + ": '" + rec + "' is not a tile record: " + e.what());
    }
    for (const std::string* f : {&t.glb, &t.vdb, &t.preview})
        if (!f->empty() && !fs::is_regular_file(*f, ec)) throw Error(Phase::Input, "tile " + std::to_string(k) + " is half-written: no '" + *f + "'" + again);
    return t;
}

// Box-filtered to w x h (straight alpha as it is: the preview is opaque over its background).
Picture shrink(const Picture& src, int w, int h) {
    Picture out;
    out.width = w;
    out.height = h;
    out.pixels.assign(size_t(w) * size_t(h), glm::vec4(0.0f));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const int x0 = int(int64_t(x) * src.width / w), x1 = std::max(x0 + 1, int(int64_t(x + 1) * src.width / w));
            const int y0 = int(int64_t(y) * src.height / h), y1 = std::max(y0 + 1, int(int64_t(y + 1) * src.height / h));
            glm::vec4 sum(0.0f);
            for (int v = y0; v < y1; ++v)
                for (int u = x0; u < x1; ++u) sum += src.at(u, v);
            out.at(x, y) = sum / float((x1 - x0) * (y1 - y0));
        }
    return out;
}

}  // namespace

RunReport mergeTiles(const Settings& s, const RunHooks& hooks) {
    const std::string dir = s.tiles.merge;
    const PiecePlan plan = readPlanForMerge(planPath(dir));
    std::vector<TileFiles> tiles;
    for (int k = 0; k < plan.count(); ++k) tiles.push_back(readTile(dir, plan, k));
    const std::string stem = tiles[0].record.at("stem").get<std::string>();
    const auto t0 = std::chrono::steady_clock::now();
    if (hooks.started) hooks.started("merge");
    RunReport r;
    r.strands = plan.strands;
    OutputSet out(dir);

    // One .vdb of every tile's own cells.
    std::vector<std::string> vdbs;
    for (const TileFiles& t : tiles)
        if (!t.vdb.empty()) vdbs.push_back(t.vdb);
    if (!vdbs.empty() && vdbs.size() != tiles.size()) throw Error(Phase::Input, "some tiles of '" + dir + "' have a .vdb and some not");
    if (!vdbs.empty()) out.write(stem + ".vdb", [&](const OutputPath& p) { mergeVdb(p, vdbs, int64_t(plan.strands)); });

    // The whole preview: each tile's own pixels at its place in the whole raster.
    Picture whole;
    bool havePreview = !tiles[0].preview.empty();
    if (havePreview) {
        whole.width = plan.frame.width;
        whole.height = plan.frame.height;
        whole.pixels.assign(size_t(whole.width) * size_t(whole.height), glm::vec4(0.0f));
        for (const TileFiles& t : tiles) {
            if (t.preview.empty()) throw Error(Phase::Input, "'" + t.dir + "' has no preview (the other tiles have)");
            const Image pic = readImage(t.preview);
            const auto& c = t.record.at("crop");
            const int cx = c.at(0).get<int>(), cy = c.at(1).get<int>();
            if (pic.width != c.at(2).get<int>() || pic.height != c.at(3).get<int>() || cx + pic.width > whole.width || cy + pic.height > whole.height)
                throw Error(Phase::Input, "'" + t.preview + "' is not its tile's part of the preview (its size)");
            for (int y = 0; y < pic.height; ++y)
                for (int x = 0; x < pic.width; ++x) whole.at(cx + x, cy + y) = pic.at(x, y);
        }
        out.write(stem + fs::path(tiles[0].preview).extension().string(), [&](const OutputPath& p) { writeImage(p, whole); });
    }

    // The tileset: the root a quad of the preview (the far view), the leaves the tiles' strands.
    const glm::vec3 lo = plan.bounds.lo, hi = plan.bounds.hi;
    const float side = std::max(plan.frame.hi.x - plan.frame.lo.x, plan.frame.hi.y - plan.frame.lo.y);
    nlohmann::json root;
    root["boundingVolume"] = {{"box", boxOf(glm::min(lo, plan.frame.lo), glm::max(hi, plan.frame.hi))}};
    root["refine"] = "REPLACE";
    if (havePreview && tiles[0].glb.size()) {
        const int longer = std::max(whole.width, whole.height);
        const int tw = std::max(1, int(int64_t(whole.width) * std::min(longer, kParentTexture) / longer));
        const int th = std::max(1, int(int64_t(whole.height) * std::min(longer, kParentTexture) / longer));
        const Framing& f = plan.frame;
        Texture tex;
        tex.image = shrink(whole, tw, th);
        tex.name = "preview";
        // At the felt's top: what the far view sees first.
        const Model quad = texturedQuad(glm::vec2(f.lo), glm::vec2(f.hi), hi.z, std::move(tex));
        out.write(stem + ".parent.glb", [&](const OutputPath& p) { writeModel(p.path, quad); });
        root["content"] = {{"uri", stem + ".parent.glb"}};
        // Its error: two of its texels (what the felt has finer than that, it lacks), so a client loads the
        // leaves only where a texel of it would cover more than its error target's pixels / 2.
        root["geometricError"] = 2.0 * double(side) / double(std::max(tw, th));
    } else {
        root["geometricError"] = double(side);
    }
    nlohmann::json children = nlohmann::json::array();
    for (int k = 0; k < plan.count(); ++k) {
        if (tiles[size_t(k)].glb.empty()) continue;
        // The tile's strands lie over its own pixels and reach into its halo.
        const glm::ivec4 w = plan.window(k);
        const float px = plan.pitchIn;
        const glm::vec3 tlo((float(w.x) - 0.5f * float(plan.width)) * px, (0.5f * float(plan.height) - float(w.y + w.w)) * px, lo.z);
        const glm::vec3 thi((float(w.x + w.z) - 0.5f * float(plan.width)) * px, (0.5f * float(plan.height) - float(w.y)) * px, hi.z);
        nlohmann::json c;
        c["boundingVolume"] = {{"box", boxOf(tlo, thi)}};
        c["geometricError"] = 0.0;
        c["content"] = {{"uri", "tile-" + std::to_string(k) + "/" + stem + ".glb"}};
        children.push_back(c);
    }
    root["children"] = children;
    nlohmann::json ts;
    ts["asset"] = {{"version", "1.1"}, {"generator", std::string("felt ") + kVersion}};
    ts["geometricError"] = double(side) * 4.0;
    ts["root"] = root;
    const std::string text = ts.dump(1) + "\n";
    out.write("tileset.json", [&](const OutputPath& p) { writeFileBytes(p, text.data(), text.size()); });
    for (const auto& f : out.files()) r.files.push_back({"merge", f.final, size_t(f.bytes())});
    out.commit();
    if (hooks.finished) hooks.finished({"merge", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()});
    r.seconds.push_back({"total", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()});
    return r;
}

}  // namespace felt
