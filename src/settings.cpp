// The settings schema: one table of options bound to Settings fields (after OpenVDB's vdb_render). The
// CLI parses, prints help and echoes from it (cli.cpp); the report lists the effective settings from it
// (felt.cpp); validate() checks them. So help, echo and report cannot disagree with the code.
#include "settings.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

namespace felt {

namespace {

using Kind = OptionKind;

template <class T> T& field(Settings& s, const Option& o) { return *static_cast<T*>(o.ref(s)); }

#define FIELD(expr) [](Settings& s) -> void* { return &(expr); }

}  // namespace

// felt's default look; the hat, loose, silk, mohair, moss and fur styles start from it.
static void pictureStyle(Settings& s) {
    // Tuned with felt_look (bench/look.cpp) over ten photos and the synthetic inputs: the README's
    // "The look" table. The paper's strands cover 52% of a pixel over black and shadow by 0.78;
    // the base's 8 opaque layers give 99.5% cover and the shadowed depth between them and the
    // translucent top is the fibre texture.
    FiberSettings& f = s.fibers;
    f.denseLayers = 8;
    f.denseOpacity = 1.0f;
    f.crimp = 0.35f;
    f.crimpPeriod = 6.0f;
    f.isotropic = true;
    f.edgeContrast = true;
    f.edgeGainMax = 64.0f;
    f.variation = 0.55f;
    LightSettings& l = s.light;
    l.fiberShading = 0.7f;
    l.response = Response::Wool;
    l.exposure = 1.38f;
    // Its .glb: a strand's vertices where it is straight to within 0.25 output pixels (and 1/255 of
    // colour) dropped (visibility.cpp; docs/glb-size.md: 0.4 lost the look's per-pixel r >= 0.98).
    s.exporter.simplify = 0.25f;
    // Its opaque base is one textured quad in the .glb (visibility.cpp, planGlb; docs/glb-size.md: the
    // same front view from a fifth of the segments); --no-base-quad keeps it as strands.
    s.exporter.strandBase = false;
}

// The styles. Each starts from the paper's settings (Settings{}) and changes what makes it.
struct StyleDef { const char* name; const char* help; void (*set)(Settings&); };

const std::vector<StyleDef>& styles() {
    static const std::vector<StyleDef> t = {
        {"picture", "felt's default: the paper's felt on a dense, shadowed base of wool, crimped, isotropic, edges followed at the picture's own contrast, heathered, at the picture's lightness",
         pictureStyle},
        {"paper", "the paper's configuration exactly (O'Donovan and Mould 2006): 9 + 3 layers, 10 segments, sigma 0.2, opacity 0.1",
         [](Settings&) {}},
        // The paper's limitation: "only variations of a single, uniform felting style ... dense felt hats,
        // to long, loosely matted decorative pieces", and its future work, "shinier felted objects". Each
        // starts from the picture style.
        {"hat", "a pressed felt hat: short strands, many dense layers, nearly opaque",
         [](Settings& s) {
             pictureStyle(s);
             FiberSettings& f = s.fibers;
             f.undirectedLayers = 16;
             f.directedLayers = 4;
             f.denseLayers = 14;
             f.segments = 5;
             f.sigma = 0.15f;
             f.opacity = 0.35f;
             f.layerSpacing = 0.5f;
             f.crimp = 0.5f;
             f.crimpPeriod = 3.0f;
         }},
        {"loose", "a loosely matted decorative piece: long wavy strands in few layers, the base showing through in places",
         [](Settings& s) {
             pictureStyle(s);
             FiberSettings& f = s.fibers;
             f.undirectedLayers = 4;
             f.directedLayers = 2;
             f.denseLayers = 2;
             f.denseOpacity = 0.8f;
             f.segments = 28;
             f.sigma = 0.25f;
             f.opacity = 0.25f;
             f.layerSpacing = 1.5f;
             f.crimp = 0.3f;
             f.crimpPeriod = 10.0f;
         }},
        {"silk", "silk fibres: the picture style's felt with a narrow, bright Kajiya-Kay sheen along the strands",
         [](Settings& s) {
             pictureStyle(s);
             s.fibers.crimp = 0.15f;  // silk is smooth: less crimp than wool
             s.fibers.sigma = 0.1f;
             s.light.fiberShading = 0.5f;
             s.light.sheen = 0.5f;
             s.light.sheenExponent = 150.0f;
         }},
        {"mohair", "mohair: long fuzzy strands with a soft, wide sheen (a halo)",
         [](Settings& s) {
             pictureStyle(s);
             s.fibers.segments = 16;
             s.fibers.sigma = 0.35f;
             // A wider Kajiya-Kay lobe than silk's (its highlight moves 0.4 of the light, over 0.5 silk's).
             s.light.sheen = 0.4f;
             s.light.sheenExponent = 30.0f;
         }},
        {"moss", "the picture's felt with 4 upright layers on top (the paper's future work, Fig. 11): 24-segment strands rising out of it, curled",
         [](Settings& s) {
             pictureStyle(s);
             FiberSettings& f = s.fibers;
             f.uprightLayers = 4;
             f.uprightSegments = 24;
             f.uprightOpacity = 0.6f;
             f.rise = 0.75f;
             f.curl = 0.6f;
             f.curlPeriod = 8.0f;
             f.lean = 0.0f;
             // The upright layers shadow the felt under them: 1.38 left every channel at 0.94-0.97 of the
             // input's (felt_look --style moss, docs/look.md); 1.46 gives 0.98-0.99.
             s.light.exposure = 1.46f;
         }},
        {"fur", "the picture's felt with 4 upright layers of 30-segment strands leaning along its edges (a direction map combs them)",
         [](Settings& s) {
             pictureStyle(s);
             FiberSettings& f = s.fibers;
             f.uprightLayers = 4;
             f.uprightSegments = 30;
             f.uprightOpacity = 0.5f;
             f.rise = 0.45f;
             f.curl = 0.15f;
             f.curlPeriod = 10.0f;
             f.lean = 2.0f;
             s.light.exposure = 1.46f;  // as moss's: 0.94-0.98 at 1.38, 0.98-1.00 at 1.46
         }},
    };
    return t;
}

std::string applyStyle(Settings& s, const std::string& name) {
    for (const StyleDef& d : styles())
        if (name == d.name) {
            Settings preset;
            d.set(preset);
            s.fibers = preset.fibers;
            s.shadow.voxelSize = preset.shadow.voxelSize;
            s.shadow.extinction = preset.shadow.extinction;
            s.light = preset.light;
            s.exporter.simplify = preset.exporter.simplify;
            s.exporter.strandBase = preset.exporter.strandBase;
            s.style = name;
            return "";
        }
    std::string names;
    for (const StyleDef& d : styles()) names += (names.empty() ? "" : ", ") + std::string(d.name);
    return "unknown style '" + name + "' (expected one of " + names + ")";
}

const std::vector<std::string>& styleNames() {
    static const std::vector<std::string> n = [] {
        std::vector<std::string> v;
        for (const StyleDef& d : styles()) v.push_back(d.name);
        return v;
    }();
    return n;
}

std::string styleHelp(const std::string& name) {
    for (const StyleDef& d : styles())
        if (name == d.name) return d.help;
    return "";
}

void applyTarget(ExportSettings& e) {
    switch (e.target) {
    case Target::Any: break;
    case Target::Three:
    case Target::Web: e.geometry = Geometry::Lines; e.compress = Compression::Draco; e.colors = ColorFormat::Auto; break;
    case Target::Babylon:
    case Target::Godot:
    case Target::Engine:
    case Target::Unity:
    case Target::Unreal: e.geometry = Geometry::Shells; e.compress = Compression::None; e.colors = ColorFormat::Auto; break;
    case Target::Blender: e.geometry = Geometry::Ribbons; e.compress = Compression::None; e.colors = ColorFormat::Auto; break;
    case Target::Archive: e.geometry = Geometry::Lines; e.compress = Compression::None; e.colors = ColorFormat::Float; break;
    }
}

const std::vector<Option>& optionTable() {
    static const std::vector<Option> t = {
        {"style", "NAME", "a preset of every fibre, shadow and light setting (and --simplify); options after it change them", Kind::Style, FIELD(s.style)},
        {"seed", "N", "random seed; the same seed gives identical output at any thread count", Kind::UInt64, FIELD(s.seed)},
        {"threads", "N", "worker threads (0: all cores)", Kind::Int, FIELD(s.threads)},
        {"mask", "FILE", "grey image (any size, read as data): strands grow where it is white, fade where grey", Kind::Path, FIELD(s.mask)},
        {"allow-dir", "DIR", "a model may also read the files it names (buffers, images, textures) from DIR; by default only from its own folder", Kind::Path, FIELD(s.allowDir)},
        {"map", "NAME=FILE", "NAME=FILE[:LO:HI], repeatable: a parameter map, a grey image (any size, read as data) whose 0..1 becomes LO..HI of NAME at each root: segments, sigma, opacity, density, layers, height, direction (a flow map: R,G the direction, alpha or B its weight)", Kind::Maps, FIELD(s.maps)},
        {"undirected", "N", "undirected layers, Eq. 3 (the felt's fuzzy base)", Kind::Int, FIELD(s.fibers.undirectedLayers)},
        {"directed", "N", "directed layers on top, Eq. 4 (strands follow image edges)", Kind::Int, FIELD(s.fibers.directedLayers)},
        {"segments", "N", "segments per strand", Kind::Int, FIELD(s.fibers.segments)},
        {"sigma", "X", "Eq. 2 standard deviation of each segment from the strand direction", Kind::Float, FIELD(s.fibers.sigma)},
        {"opacity", "X", "strand opacity (the paper's \"transparency\"), 0..1", Kind::Float, FIELD(s.fibers.opacity)},
        {"alpha", "X", "Eq. 3/4 weight of the in-plane uniform term", Kind::Float, FIELD(s.fibers.alpha)},
        {"beta", "X", "Eq. 3/4 weight of the z uniform term", Kind::Float, FIELD(s.fibers.beta)},
        {"scale", "N", "output pixels per input pixel (4: 256x256 in -> 1024x1024 felt)", Kind::Int, FIELD(s.fibers.scale)},
        {"segment-length", "X", "segment length, in output pixels", Kind::Float, FIELD(s.fibers.segmentLength)},
        {"layer-spacing", "X", "distance between layers, in output pixels", Kind::Float, FIELD(s.fibers.layerSpacing)},
        {"size", "M", "the longer side, metres (0: 0.3 for an image; a model keeps its own size)", Kind::Float, FIELD(s.fibers.size)},
        {"roots", "N", "roots per layer on a model (0: 65536, a 256x256 image's, over the model's area whatever its units; lengths follow the model's size)", Kind::Int, FIELD(s.fibers.roots)},
        {"dense-layers", "N", "the bottom N layers take --dense-opacity: a denser base of wool", Kind::Int, FIELD(s.fibers.denseLayers)},
        {"dense-opacity", "X", "opacity of the dense base's strands, 0..1", Kind::Float, FIELD(s.fibers.denseOpacity)},
        {"crimp", "RAD", "wool crimp: how far each strand's direction waves, radians (0: straight, as the paper's)", Kind::Float, FIELD(s.fibers.crimp)},
        {"crimp-period", "N", "segments per crimp wave", Kind::Float, FIELD(s.fibers.crimpPeriod)},
        {"isotropic", "on|off", "undirected directions uniform on the circle (off: Eq. 3's square, which favours diagonals)", Kind::Bool, FIELD(s.fibers.isotropic)},
        {"edge-contrast", "on|off", "Eq. 4's edges at the picture's own contrast, so faint ones are followed", Kind::Bool, FIELD(s.fibers.edgeContrast)},
        {"edge-gain-max", "X", "the most --edge-contrast may scale the picture's gradient", Kind::Float, FIELD(s.fibers.edgeGainMax)},
        {"variation", "X", "natural variation of wool: each strand's lightness lognormal with this sigma, mean kept (0: the paper's)", Kind::Float, FIELD(s.fibers.variation)},
        {"palette", "N", "heathered colour: N wool colours from the picture, mixed per layer to each pixel's colour (0: off)", Kind::Int, FIELD(s.fibers.palette)},
        {"palette-spread", "X", "how far (linear RGB) from a pixel's colour --palette's mix reaches", Kind::Float, FIELD(s.fibers.paletteSpread)},
        {"palette-tuft", "X", "--palette's tufts: roots within about X input pixels are one tuft of one wool (0: each root its own)", Kind::Float, FIELD(s.fibers.paletteTuft)},
        {"upright", "N", "upright layers on top, strands that grow out of the surface (moss, fur)", Kind::Int, FIELD(s.fibers.uprightLayers)},
        {"upright-segments", "N", "segments per upright strand", Kind::Int, FIELD(s.fibers.uprightSegments)},
        {"upright-opacity", "X", "opacity of the upright strands, 0..1", Kind::Float, FIELD(s.fibers.uprightOpacity)},
        {"rise", "X", "upright strands' rise: the normal's share of their direction (0: in the surface, 1: straight up)", Kind::Float, FIELD(s.fibers.rise)},
        {"curl", "X", "upright strands' curl: each segment circles the strand's direction by X segment lengths", Kind::Float, FIELD(s.fibers.curl)},
        {"curl-period", "N", "segments per turn of --curl", Kind::Float, FIELD(s.fibers.curlPeriod)},
        {"lean", "X", "upright strands' lean along Eq. 4's edges (or a direction map's flow): fur's comb (0: every way)", Kind::Float, FIELD(s.fibers.lean)},
        {"light", "X,Y,Z", "direction toward the light (world: +Y up, +Z toward the viewer)", Kind::Vec3, FIELD(s.shadow.lightDir)},
        {"ambient", "R,G,B", "ambient light colour, Eq. 5", Kind::Vec3, FIELD(s.light.ambient)},
        {"diffuse", "R,G,B", "diffuse light colour, Eq. 5", Kind::Vec3, FIELD(s.light.diffuse)},
        {"sheen", "X", "silk's sheen, 0..1: the share of the direct light a Kajiya-Kay highlight moves onto the strands across the light and the preview's --view (0: off)", Kind::Float, FIELD(s.light.sheen)},
        {"sheen-exponent", "P", "the sheen's sharpness: large for a narrow highlight (silk), small for a halo (mohair)", Kind::Float, FIELD(s.light.sheenExponent)},
        {"fiber-shading", "X", "Kajiya-Kay fibre shading, 0..1: diffuse light times sin(strand, light) (0: the paper's)", Kind::Float, FIELD(s.light.fiberShading)},
        {"response", "KIND", "how Eq. 5's light acts on a colour c (wool: 1 - (1 - c)^light, never past white)", Kind::Choice, FIELD(s.light.response), {"linear", "wool"}},
        {"exposure", "X", "Eq. 5's light times X, to bring back the picture's lightness (1: the paper's); a colour past white keeps its hue", Kind::Float, FIELD(s.light.exposure)},
        {"voxel", "X", "shadow grid cell size, in output pixels", Kind::Float, FIELD(s.shadow.voxelSize)},
        {"extinction", "F", "f of Eq. 1: a strand's absorbing width, in output pixels (the .vdb's extinction_f, in metres)", Kind::Float, FIELD(s.shadow.extinction)},
        {"no-shadow", "", "no self-shadowing, T = 1 (the paper's Fig. 14 comparison)", Kind::Flag, FIELD(s.shadow.enabled), {}, false},
        {"target", "CLIENT", "a client's preset of --geometry, --compress and --colors (three, web: draco lines; babylon, godot, engine: shells, hashed; blender: none ribbons; archive: none lines, float colours; unity (glTFast), unreal (triangles only): shells, hashed, from their documentation, not tested here); options after it change them", Kind::Choice, FIELD(s.exporter.target), {"any", "three", "babylon", "godot", "blender", "web", "engine", "archive", "unity", "unreal"}},
        {"compress", "MODE", "glTF compression", Kind::Choice, FIELD(s.exporter.compress), {"draco", "meshopt", "none"}},
        {"geometry", "KIND", "glTF geometry (ribbons: flat triangle strips, for engines that draw no lines; shells: textured layers, for game engines)", Kind::Choice, FIELD(s.exporter.geometry), {"lines", "ribbons", "shells"}},
        {"colors", "KIND", "COLOR_0 encoding (auto: float for none, which Godot 3 reads right, u8 for meshopt; draco: always u8)", Kind::Choice, FIELD(s.exporter.colors), {"auto", "u8", "u16", "float"}},
        {"shells", "N", "--geometry shells: the layers in N groups, one texture each (0: one per layer)", Kind::Int, FIELD(s.exporter.shells)},
        {"shell-size", "PX", "--geometry shells: a texture's longer side in pixels (0: the output raster; a model's textures are square, in its UV space, 1024 at 0)", Kind::Int, FIELD(s.exporter.shellSize)},
        {"shell-uvs", "KIND", "--geometry shells on a model: its shells' UVs (model: the model's own; atlas: an atlas felt makes, no two parts on one texel; auto: the atlas where the model's UVs overlap)", Kind::Choice, FIELD(s.exporter.shellUVs), {"auto", "model", "atlas"}},
        {"shell-alpha", "KIND", "--geometry shells: blend (alphaMode BLEND, right when a client draws the shells bottom to top) or hashed (each texel kept or dropped by a hashed threshold, alphaMode MASK: any draw order gives the same picture); auto: hashed on a sculpture (no one order of its shells is right from every view) and under the engine targets (babylon, godot, engine, unity, unreal), else blend", Kind::Choice, FIELD(s.exporter.shellAlpha), {"auto", "blend", "hashed"}},
        {"material", "KIND", "--geometry shells: baked (the preview's light in the colours, unlit) or lit (the wool's own colour, lit by the client, KHR_materials_sheen from the style: for engines that relight)", Kind::Choice, FIELD(s.exporter.material), {"baked", "lit"}},
        {"position-bits", "N", "position quantisation bits (draco, meshopt)", Kind::Int, FIELD(s.exporter.positionBits)},
        {"ribbon-width", "X", "ribbon width, in output pixels", Kind::Float, FIELD(s.exporter.ribbonWidth)},
        {"keep-hidden", "", "write every strand to the .glb, also those no front view of a flat piece can see (under the picture style's opaque base)", Kind::Flag, FIELD(s.exporter.keepHidden), {}, true},
        {"base-quad", "", "write a flat piece's opaque bottom layers (the picture style's base) to the .glb as one textured quad under the other strands, drawn as a client draws them from the front, not as strands [default]", Kind::Flag, FIELD(s.exporter.strandBase), {}, false},
        {"no-base-quad", "", "write a flat piece's opaque base to the .glb as strands, as every other layer (a base with relief seen from off the front, at about 5x the segments)", Kind::Flag, FIELD(s.exporter.strandBase), {}, true},
        {"simplify", "X", ".glb lines and ribbons: drop a strand's vertices where it is straight to within X output pixels and X x 4/255 of colour (a translucent layer's: X / its opacity, at most 2X; 0: keep every vertex)", Kind::Float, FIELD(s.exporter.simplify)},
        {"half", "", "store the VDB grids as half floats", Kind::Flag, FIELD(s.exporter.halfFloat), {}, true},
        {"no-glb", "", "do not write <stem>.glb", Kind::Flag, FIELD(s.exporter.glb), {}, false},
        {"no-vdb", "", "do not write <stem>.vdb", Kind::Flag, FIELD(s.exporter.vdb), {}, false},
        {"nanovdb", "", "also write <stem>.nvdb: the .vdb's grids as NanoVDB, for GPU renderers", Kind::Flag, FIELD(s.exporter.nanovdb), {}, true},
        {"usd", "", "also write <stem>.usda: the strands as USD BasisCurves with Unreal's GroomAPI (what the .glb's lines hold, --ribbon-width wide), the core as a Mesh, the .vdb as a Volume; for Unreal grooms, Houdini, Omniverse, Blender", Kind::Flag, FIELD(s.exporter.usd), {}, true},
        {"usd-color", "KIND", "--usd: the curves' displayColor, baked (the preview's light, as the .glb's) or wool (the wool's own colour, unlit, for a renderer that lights them)", Kind::Choice, FIELD(s.exporter.usdColor), {"baked", "wool"}},
        {"no-preview", "", "do not write the preview image", Kind::Flag, FIELD(s.preview.enabled), {}, false},
        {"preview-format", "EXT", "preview file format", Kind::Choice, FIELD(s.preview.format), {"png", "exr"}},
        {"background", "R,G,B[,A]", "preview background, linear (alpha 0: transparent)", Kind::Color, FIELD(s.preview.background)},
        {"view", "AZ,EL", "preview view angles in degrees (auto: 0,0 for an image, 35,25 for a model)", Kind::Angles, nullptr},
        {"preview-size", "W[xH]", "preview size in pixels (0: the output raster of an image, 1024 for a model)", Kind::Size, FIELD(s.preview.size)},
        {"tiles", "NxM", "cut a flat piece into N columns x M rows of tiles with halos: the plan (DIR/plan.json), then every tile, each in DIR/tile-K (docs/tiles.md)", Kind::Size, FIELD(s.tiles.grid)},
        {"tile", "K", "with --tiles: only tile K (0..N*M-1, row-major), from the plan in DIR: one tile a process", Kind::Int, FIELD(s.tiles.index)},
        {"plan-only", "", "with --tiles: only the plan (DIR/plan.json), for --tile runs elsewhere", Kind::Flag, FIELD(s.tiles.planOnly), {}, true},
        {"merge", "DIR", "merge the tiles in DIR (no input): one .vdb, the whole preview and a 3D Tiles tileset.json", Kind::Path, FIELD(s.tiles.merge)},
        {"max-memory", "GIB", "refuse runs estimated to need more memory than this (0: 75% of this machine's memory, or of its cgroup's memory.max if less)", Kind::Double, FIELD(s.maxMemoryGiB)},
        {"verbose", "", "print the effective options as a reproducing command line", Kind::Flag, FIELD(s.verbose), {}, true},
        {"quiet", "", "no progress lines", Kind::Flag, FIELD(s.quiet), {}, true},
    };
    return t;
}
#undef FIELD

namespace {

std::string fmtFloat(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

bool parseDouble(const std::string& t, double& v) {
    if (t.empty()) return false;
    char* end = nullptr;
    v = std::strtod(t.c_str(), &end);
    return end == t.c_str() + t.size() && std::isfinite(v);
}

// Float settings hold 32-bit floats: a value past their range would become infinity.
constexpr double kFloatMax = 3.4028234663852886e38;

std::string pastFloat(const std::string& bad, const std::vector<double>& values) {
    for (double v : values)
        if (std::fabs(v) > kFloatMax) return bad + "values within +-3.4e38 (" + fmtFloat(v) + " is past a 32-bit float)";
    return "";
}

bool parseList(const std::string& t, int minN, int maxN, std::vector<double>& out) {
    out.clear();
    std::stringstream ss(t);
    std::string item;
    while (std::getline(ss, item, ',')) {
        double v;
        if (!parseDouble(item, v)) return false;
        out.push_back(v);
    }
    return int(out.size()) >= minN && int(out.size()) <= maxN && t.back() != ',';
}

}  // namespace

std::string optionValue(const Settings& cs, const Option& o) {
    Settings& s = const_cast<Settings&>(cs);
    switch (o.kind) {
    case Kind::Int: return std::to_string(field<int>(s, o));
    case Kind::UInt64: return std::to_string(field<uint64_t>(s, o));
    case Kind::Float: return fmtFloat(field<float>(s, o));
    case Kind::Double: return fmtFloat(field<double>(s, o));
    case Kind::Flag: return field<bool>(s, o) == o.flagValue ? "on" : "off";
    case Kind::Vec3: {
        glm::vec3 v = field<glm::vec3>(s, o);
        return fmtFloat(v.x) + "," + fmtFloat(v.y) + "," + fmtFloat(v.z);
    }
    case Kind::Color: {
        glm::vec4 v = field<glm::vec4>(s, o);
        return fmtFloat(v.x) + "," + fmtFloat(v.y) + "," + fmtFloat(v.z) + "," + fmtFloat(v.w);
    }
    case Kind::Choice:
        if (std::string(o.name) == "preview-format") return s.preview.format;
        return o.choices[size_t(field<int>(s, o))];  // enums are int-sized, first choice = 0
    case Kind::Path: return field<std::string>(s, o);
    case Kind::Style: return s.style;
    case Kind::Bool: return field<bool>(s, o) ? "on" : "off";
    case Kind::Maps: {
        std::string v;
        for (const MapSpec& m : s.maps) v.append(v.empty() ? "" : " ").append(mapText(m));  // append: GCC 12 -Wrestrict
        return v;
    }
    case Kind::Angles:  // --view
        return s.preview.autoView ? "auto" : fmtFloat(s.preview.azimuth) + "," + fmtFloat(s.preview.elevation);
    case Kind::Size: {
        const glm::ivec2 v = field<glm::ivec2>(s, o);
        return v.x == 0 && v.y == 0 ? "0" : v.x == v.y ? std::to_string(v.x) : std::to_string(v.x) + "x" + std::to_string(v.y);
    }
    }
    return "";
}

std::string setOption(Settings& s, const Option& o, const std::string& v) {
    const std::string bad = "bad value '" + v + "' for --" + o.name + ": expected ";
    double d;
    std::vector<double> list;
    switch (o.kind) {
    case Kind::Int: {
        int x;
        auto r = std::from_chars(v.data(), v.data() + v.size(), x);
        if (r.ec != std::errc() || r.ptr != v.data() + v.size()) return bad + "a whole number from -2147483648 to 2147483647";
        field<int>(s, o) = x;
        return "";
    }
    case Kind::UInt64: {
        uint64_t x;
        auto r = std::from_chars(v.data(), v.data() + v.size(), x);
        if (r.ec != std::errc() || r.ptr != v.data() + v.size()) return bad + "a whole number from 0 to 18446744073709551615";
        field<uint64_t>(s, o) = x;
        return "";
    }
    case Kind::Float:
        if (!parseDouble(v, d)) return bad + "a number";
        if (std::string e = pastFloat(bad, {d}); !e.empty()) return e;
        field<float>(s, o) = float(d);
        return "";
    case Kind::Double:
        if (!parseDouble(v, d)) return bad + "a number";
        field<double>(s, o) = d;
        return "";
    case Kind::Vec3:
        if (!parseList(v, 3, 3, list)) return bad + "three numbers x,y,z";
        if (std::string e = pastFloat(bad, list); !e.empty()) return e;
        field<glm::vec3>(s, o) = glm::vec3(list[0], list[1], list[2]);
        return "";
    case Kind::Color:
        if (!parseList(v, 3, 4, list)) return bad + "r,g,b or r,g,b,a";
        if (std::string e = pastFloat(bad, list); !e.empty()) return e;
        field<glm::vec4>(s, o) = glm::vec4(list[0], list[1], list[2], list.size() == 4 ? list[3] : 1.0);
        return "";
    case Kind::Choice:
        for (size_t i = 0; i < o.choices.size(); ++i)
            if (v == o.choices[i]) {
                if (std::string(o.name) == "preview-format") s.preview.format = v;
                else field<int>(s, o) = int(i);
                if (std::string(o.name) == "target") applyTarget(s.exporter);
                return "";
            }
        {
            std::string c;
            for (auto& ch : o.choices) c += (c.empty() ? "" : ", ") + ch;
            return bad + "one of " + c;
        }
    case Kind::Style: return applyStyle(s, v);
    case Kind::Bool:
        if (v == "on" || v == "true" || v == "1") { field<bool>(s, o) = true; return ""; }
        if (v == "off" || v == "false" || v == "0") { field<bool>(s, o) = false; return ""; }
        return bad + "on or off";
    case Kind::Maps: {
        // NAME=FILE[:LO:HI]: LO:HI only when both parse as numbers (a file name may hold a ':').
        const size_t eq = v.find('=');
        if (eq == std::string::npos || eq == 0) return bad + "NAME=FILE[:LO:HI]";
        const std::string name = v.substr(0, eq);
        MapSpec m;
        bool known = false;
        std::string names;
        for (size_t k = 0; k < std::size(kMapNames); ++k) {
            names += (k ? ", " : "") + std::string(kMapNames[k]);
            if (name == kMapNames[k]) m.name = MapName(k), known = true;
        }
        if (!known) return "--map: unknown map '" + name + "' (expected one of " + names + ")";
        m.file = v.substr(eq + 1);
        const size_t c2 = m.file.rfind(':');
        const size_t c1 = c2 == std::string::npos || c2 == 0 ? std::string::npos : m.file.rfind(':', c2 - 1);
        double lo, hi;
        // A range whose numbers parse but are not finite (nan, inf) is a bad range, not part of a file name.
        if (c1 != std::string::npos) {
            const std::string los = m.file.substr(c1 + 1, c2 - c1 - 1), his = m.file.substr(c2 + 1);
            auto number = [](const std::string& t) {
                char* end = nullptr;
                std::strtod(t.c_str(), &end);
                return !t.empty() && end == t.c_str() + t.size();
            };
            if (number(los) && number(his))
                for (const std::string& t : {los, his})
                    if (double num; !parseDouble(t, num))
                        return "--map " + name + ": '" + t + "' is not a finite number (expected NAME=FILE[:LO:HI])";
        }
        if (c1 != std::string::npos && parseDouble(m.file.substr(c1 + 1, c2 - c1 - 1), lo) && parseDouble(m.file.substr(c2 + 1), hi)) {
            if (std::string e = pastFloat(bad, {lo, hi}); !e.empty()) return e;
            if (lo > hi) return "--map " + name + ": LO " + fmtFloat(lo) + " is above HI " + fmtFloat(hi) + " (expected LO <= HI)";
            m.range = true;
            m.lo = float(lo);
            m.hi = float(hi);
            m.file = m.file.substr(0, c1);
        }
        if (m.file.empty()) return "--map " + name + " needs a file name (NAME=FILE[:LO:HI])";
        for (MapSpec& old : s.maps)
            if (old.name == m.name) { old = m; return ""; }  // a later map of a name replaces the earlier
        s.maps.push_back(m);
        return "";
    }
    case Kind::Path:
        if (v.empty()) return "--" + std::string(o.name) + " needs a file name";
        field<std::string>(s, o) = v;
        return "";
    case Kind::Angles:  // --view AZ,EL or auto
        if (v == "auto") {
            s.preview.autoView = true;
            s.preview.azimuth = s.preview.elevation = 0.0f;
            return "";
        }
        if (!parseList(v, 2, 2, list)) return bad + "two angles az,el in degrees, or auto";
        if (std::string e = pastFloat(bad, list); !e.empty()) return e;
        s.preview.autoView = false;
        s.preview.azimuth = float(list[0]);
        s.preview.elevation = float(list[1]);
        return "";
    case Kind::Size: {  // W or WxH
        int w = 0, h = 0;
        const size_t x = v.find('x');
        auto whole = [](const std::string& t, int& out) {
            auto r = std::from_chars(t.data(), t.data() + t.size(), out);
            return !t.empty() && r.ec == std::errc() && r.ptr == t.data() + t.size() && out >= 0;
        };
        if (!(x == std::string::npos ? whole(v, w) && (h = w, true) : whole(v.substr(0, x), w) && whole(v.substr(x + 1), h)))
            return bad + "W or WxH in pixels";
        field<glm::ivec2>(s, o) = {w, h};
        return "";
    }
    case Kind::Flag:  // the value is ignored: a flag sets its one value
        field<bool>(s, o) = o.flagValue;
        return "";
    }
    return "internal: unhandled option kind";
}

std::string validate(const Settings& s) {
    const FiberSettings& f = s.fibers;
    auto finite = [](float v) { return std::isfinite(v); };
    if (f.undirectedLayers < 0 || f.undirectedLayers > 1000) return "--undirected must be 0..1000";
    if (f.directedLayers < 0 || f.directedLayers > 1000) return "--directed must be 0..1000";
    if (f.undirectedLayers + f.directedLayers < 1) return "at least one layer is needed (--undirected + --directed >= 1)";
    if (f.segments < 1 || f.segments > 1000) return "--segments must be 1..1000";
    if (!finite(f.sigma) || f.sigma < 0) return "--sigma must be >= 0";
    if (!finite(f.opacity) || f.opacity <= 0 || f.opacity > 1) return "--opacity must be in (0, 1]";
    if (!finite(f.alpha) || f.alpha < 0) return "--alpha must be >= 0";
    if (!finite(f.beta) || f.beta < 0) return "--beta must be >= 0";
    if (f.scale < 1 || f.scale > 64) return "--scale must be 1..64";
    if (!finite(f.segmentLength) || f.segmentLength <= 0) return "--segment-length must be > 0";
    if (!finite(f.layerSpacing) || f.layerSpacing < 0) return "--layer-spacing must be >= 0";
    // 0 is automatic (an image's 0.3 m, a model's own units). Otherwise millimetres to a thousand
    // kilometres: below, the glb's quantisation grid and OpenVDB's transforms (checkGeometry: the .vdb
    // needs cells of 15 micrometres or more) fail on a felt's micrometre detail; above is a generous
    // ceiling that keeps squared lengths far inside float range.
    if (!finite(f.size) || (f.size != 0.0f && (f.size < 1e-3f || f.size > 1e6f)))
        return "--size must be 0 (automatic) or 0.001..1e6 metres (smaller pieces are below what the glb's "
               "quantisation and OpenVDB's cells can hold)";
    if (f.roots < 0) return "--roots must be >= 0 (0: 65536, a paper-size image's)";
    if (f.uprightLayers < 0 || f.uprightLayers > 1000) return "--upright must be 0..1000";
    if (f.uprightSegments < 1 || f.uprightSegments > 1000) return "--upright-segments must be 1..1000";
    if (!finite(f.uprightOpacity) || f.uprightOpacity <= 0 || f.uprightOpacity > 1) return "--upright-opacity must be in (0, 1]";
    if (!finite(f.rise) || f.rise < 0 || f.rise > 1) return "--rise must be 0..1";
    if (!finite(f.curl) || f.curl < 0 || f.curl > 2) return "--curl must be 0..2 segment lengths";
    if (!finite(f.curlPeriod) || f.curlPeriod < 2 || f.curlPeriod > 1000) return "--curl-period must be 2..1000 segments";
    if (!finite(f.lean) || f.lean < 0 || f.lean > 100) return "--lean must be 0..100";
    if (f.undirectedLayers + f.directedLayers + f.uprightLayers > 65535) return "at most 65535 layers in all";
    for (const MapSpec& m : s.maps) {
        if (m.file.empty()) return "--map " + std::string(kMapNames[size_t(m.name)]) + " needs a file name";
        if (m.range && !(m.lo <= m.hi)) return "--map " + std::string(kMapNames[size_t(m.name)]) + ": LO must be <= HI";
    }
    if (!finite(s.light.exposure) || s.light.exposure <= 0 || s.light.exposure > 100) return "--exposure must be in (0, 100]";
    if (!finite(f.variation) || f.variation < 0 || f.variation > 2) return "--variation must be 0..2";
    if (!finite(s.light.fiberShading) || s.light.fiberShading < 0 || s.light.fiberShading > 1) return "--fiber-shading must be 0..1";
    if (!finite(s.light.sheen) || s.light.sheen < 0 || s.light.sheen > 1) return "--sheen must be 0..1";
    if (!finite(s.light.sheenExponent) || s.light.sheenExponent < 1 || s.light.sheenExponent > 1000) return "--sheen-exponent must be 1..1000";
    if (f.palette < 0 || f.palette > 64) return "--palette must be 0..64 colours";
    if (!finite(f.paletteSpread) || f.paletteSpread < 0.01f || f.paletteSpread > 2.0f) return "--palette-spread must be 0.01..2";
    if (!finite(f.paletteTuft) || f.paletteTuft < 0 || f.paletteTuft > 64) return "--palette-tuft must be 0..64 input pixels";
    if (f.denseLayers < 0 || f.denseLayers > 2000) return "--dense-layers must be 0..2000";
    if (!finite(f.denseOpacity) || f.denseOpacity <= 0 || f.denseOpacity > 1) return "--dense-opacity must be in (0, 1]";
    if (!finite(f.crimp) || f.crimp < 0 || f.crimp > 0.6f) return "--crimp must be 0..0.6 radians (a wave, not a loop)";
    if (!finite(f.crimpPeriod) || f.crimpPeriod < 2 || f.crimpPeriod > 1000) return "--crimp-period must be 2..1000 segments";
    if (!finite(f.edgeGainMax) || f.edgeGainMax < 1 || f.edgeGainMax > 1000) return "--edge-gain-max must be 1..1000";
    if (s.preview.size.x < 0 || s.preview.size.y < 0 || s.preview.size.x > 16384 || s.preview.size.y > 16384)
        return "--preview-size must be 1..16384 pixels a side";
    if (s.threads < 0 || s.threads > 1024) return "--threads must be 0..1024";
    // A direction: only the ratios count. Components past 1e6 would overflow a float when squared on the
    // way to its length (1e20 made the shadow grid's frame NaN, and OpenVDB's transform singular).
    for (int k = 0; k < 3; ++k)
        if (!(std::fabs(s.shadow.lightDir[k]) <= 1e6f)) return "--light components must be within -1e6..1e6 (a direction: only their ratios count)";
    if (!(glm::length(s.shadow.lightDir) > 1e-6f)) return "--light must be a non-zero direction";
    for (int k = 0; k < 3; ++k) {
        if (!(s.light.ambient[k] >= 0)) return "--ambient components must be >= 0";
        if (!(s.light.diffuse[k] >= 0)) return "--diffuse components must be >= 0";
    }
    if (!finite(s.shadow.voxelSize) || s.shadow.voxelSize <= 0) return "--voxel must be > 0";
    if (!finite(s.shadow.extinction) || s.shadow.extinction < 0) return "--extinction must be >= 0";
    if (s.exporter.positionBits < 8 || s.exporter.positionBits > 16) return "--position-bits must be 8..16";
    if (!finite(s.exporter.ribbonWidth) || s.exporter.ribbonWidth <= 0) return "--ribbon-width must be > 0";
    if (!finite(s.exporter.simplify) || s.exporter.simplify < 0 || s.exporter.simplify > 4) return "--simplify must be in [0, 4] output pixels";
    if (s.exporter.shells < 0 || s.exporter.shells > 2000) return "--shells must be 0..2000 (0: one per layer)";
    if (s.exporter.shellSize != 0 && (s.exporter.shellSize < 16 || s.exporter.shellSize > 16384))
        return "--shell-size must be 0 (the output raster) or 16..16384 pixels";
    if (s.exporter.geometry != Geometry::Shells) {
        // Lines and ribbons have no texture to hash and no surface to light (a line has no normal).
        if (s.exporter.shellAlpha == ShellAlpha::Hashed) return "--shell-alpha hashed needs --geometry shells (lines and ribbons have no texture to hash)";
        if (s.exporter.material != MaterialKind::Baked) return "--material lit needs --geometry shells (lines and ribbons have no surface to light)";
    }
    if (s.exporter.nanovdb && !s.exporter.vdb) return "--nanovdb converts the .vdb: it cannot go with --no-vdb";
    if (!s.exporter.usd && s.exporter.usdColor != UsdColor::Baked) return "--usd-color is the .usda's: it needs --usd";
    for (int k = 0; k < 4; ++k)
        if (!(s.preview.background[k] >= 0)) return "--background components must be >= 0";
    if (s.preview.background.a > 1) return "--background alpha must be <= 1";
    // The EXR preview is half floats: a colour past the largest would be written as infinity.
    for (int k = 0; k < 3; ++k)
        if (s.preview.background[k] > 65504.0f) return "--background components must be <= 65504 (the largest half float, the EXR preview's)";
    if (!std::isfinite(s.preview.azimuth) || !std::isfinite(s.preview.elevation) || std::fabs(s.preview.elevation) > 90)
        return "--view elevation must be -90..90 degrees";
    if (!(s.maxMemoryGiB >= 0) || !std::isfinite(s.maxMemoryGiB)) return "--max-memory must be >= 0 (0: 75% of this machine's memory)";
    if (s.tiles.grid.x < 0 || s.tiles.grid.y < 0 || (s.tiles.grid.x == 0) != (s.tiles.grid.y == 0))
        return "--tiles must be NxM with N, M >= 1";
    if (s.tiles.grid.x > 4096 || s.tiles.grid.y > 4096) return "--tiles must be at most 4096x4096";
    if (s.tiles.index < -1) return "--tile must be >= 0";
    if (s.tiles.index >= 0 && s.tiles.grid.x == 0) return "--tile K needs --tiles NxM (and the plan in -o DIR)";
    if (s.tiles.planOnly && s.tiles.grid.x == 0) return "--plan-only needs --tiles NxM";
    if (s.tiles.planOnly && s.tiles.index >= 0) return "--plan-only and --tile K: give one (the plan, or one tile of it)";
    if (!s.tiles.merge.empty() && s.tiles.grid.x > 0) return "--merge DIR takes no --tiles: the plan in DIR says them";
    if (std::error_code ec; !s.allowDir.empty() && !std::filesystem::is_directory(s.allowDir, ec))
        return "--allow-dir: '" + s.allowDir + "' is not a folder";
    return "";
}

// How a run is cut into tiles, not what it makes: left out of the report's settings and the plan's hash.
bool isTileOption(const Option& o) {
    const std::string n = o.name;
    return n == "tiles" || n == "tile" || n == "plan-only" || n == "merge";
}

std::vector<std::pair<std::string, std::string>> settingsList(const Settings& s) {
    std::vector<std::pair<std::string, std::string>> out;
    // The maps are listed apart in the report (felt.cpp: "maps"), with their ranges resolved.
    for (const Option& o : optionTable())
        if (std::string(o.name) != "verbose" && std::string(o.name) != "quiet" && o.kind != Kind::Maps && !isTileOption(o))
            out.emplace_back(o.name, optionValue(s, o));
    return out;
}

std::string mapText(const MapSpec& m) {
    std::string t = kMapNames[size_t(m.name)];
    t.append("=").append(m.file);  // append: GCC 12 -Wrestrict
    if (m.range) t.append(":").append(fmtFloat(m.lo)).append(":").append(fmtFloat(m.hi));
    return t;
}

}  // namespace felt
