// felt: an image becomes a 3D felt object (O'Donovan and Mould, "Felt-Based Rendering", NPAR 2006).
//
// Read this file first: it is the whole architecture. The pipeline, in runFelt() (felt.cpp):
//
//   Image      img    = readImage(path)                           image.cpp    colours to linear, straight alpha
//   ImagePlane plane(img, mask, s.fibers)                         surface.cpp  the Surface the felt grows on
//     or: Model model = readModel(path); MeshSurface(model, ...)  src/readers/, mesh.cpp: a sculpture
//   StrandPlan plan   = planStrands(plane, s.fibers, seed)        fibers.cpp   which strands grow where
//   FiberSet   fibers = growFibers(plane, plan, s.fibers, seed)   fibers.cpp   Section 3, Eq. 2-4
//   ShadowGrid grid   = buildShadowGrid(fibers, s.shadow, core)   shadow.cpp   Eq. 1 (corrected), Bertails 2005
//   LitFibers  lit    = bakeLighting(fibers, grid, s.light, core) lighting.cpp Eq. 5
//   writeGlb / writeVdb / renderPreview + writeImage              exporters/, preview.cpp
//   reportJson                                                    exporters/report.cpp  <stem>.json
//
// runFelt runs these as named phases over one RunState (the end of this file): prepare (read and check the
// input, build its Surface) -> grow -> shade -> emit(Shadow) -> light -> emit(Lighting) -> tally ->
// emit(Report) -> commit. emit writes the outputs of one table (outputKinds, outputs.cpp), a row each.
//
// Data flows one way: each stage takes the previous stage's plain struct by const& and returns a new one.
//
// World frame, shared by every exporter: metres, right-handed, +Y up (as glTF expects). An image lies in
// the XY plane facing +Z, centred on the origin, top of the image at +Y; layers stack toward +Z. A model
// keeps its own frame and units (glTF's are metres).
#pragma once

#include "util.h"

#include <glm/glm.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace felt {

inline constexpr const char* kVersion = "0.1.0";

// ---------------------------------------------------------------------------------------------
// Settings: one sub-struct per stage; the defaults here are the defaults the help text prints
// (the option table in settings.cpp is their schema).

struct FiberSettings {
    int undirectedLayers = 9;  // paper, Section 3: "nine undirected layers ... followed by three directed"
    int directedLayers = 3;
    int segments = 10;         // paper, Section 4: segment count 10 for all results but Fig. 4
    float sigma = 0.2f;        // Eq. 2 standard deviation; paper, Section 4: "a small variance of 0.2"
    float opacity = 0.1f;      // the paper's strand "transparency" 0.1 (Section 3), used as alpha
    // Eq. 3/4 weights. alpha weighs the in-plane uniform term, beta the z term; the paper only says z is
    // weighted "less" so strands lie "approximately along a plane" (carded wool): beta = alpha / 4 keeps a
    // strand within about +-15 degrees of the plane.
    float alpha = 1.0f;
    float beta = 0.25f;
    // Output scale: a 256x256 input becomes a 1024x1024 felt (paper, Section 3).
    int scale = 4;
    // Lengths are in output pixels, the unit the paper's renderer drew in: Eq. 2 perturbs a unit
    // direction, so one segment is about one output pixel long and a 10-segment strand spans ~10 output
    // pixels (2.5 input pixels), which gives the "small amount of crossover" colour spill of Fig. 8.
    float segmentLength = 1.0f;
    float layerSpacing = 1.0f; // "each layer a small distance above the previous one"
    // Physical size of the piece's longer side, in metres. 0: a felt piece about 0.3 m across for an
    // image; a model's own size (its bounding box's longest side) for a model.
    float size = 0.0f;
    // Roots per layer on a model. 0: a paper-size image's, 256 x 256 (kModelRoots), spread over the
    // model's area whatever its size and units; the lengths above (in output pixels) follow that density's
    // spacing (modelPitch), so the felt looks the same on the model at 1 cm, 1 m or 100 m.
    int roots = 0;

    // Beyond the paper (all off in its style; see --style, settings.cpp). The bottom denseLayers layers
    // take denseOpacity: a denser base of wool, so the felt covers what it lies on.
    int denseLayers = 0;
    float denseOpacity = 0.1f;
    // Wool crimp: each strand waves in its surface's plane, its direction turning by up to crimp radians
    // along a sine of crimpPeriod segments (a random phase per strand). 0: the paper's straight strands.
    float crimp = 0.0f;
    float crimpPeriod = 6.0f;
    // Undirected directions uniform on the circle: Eq. 3's uniform square favours the diagonals.
    bool isotropic = false;
    // Eq. 4's edge term scaled to the picture's own contrast: its 90th percentile gradient becomes that
    // of a full-contrast step (|G| = 4), by at most edgeGainMax, so faint edges are followed too.
    bool edgeContrast = false;
    float edgeGainMax = 8.0f;
    // Natural variation of wool: each strand's colour c becomes 1 - (1 - c')^V, V = exp(variation N(0, 1))
    // / its mean (lognormal, mean 1): V c' for dark wool, never past white. c' is the wool dyed for c,
    // whose fleece's mean is c (fibers.cpp, dyed): the map is concave in V, so light wool needs a lighter
    // dye (without it 0.9 showed 0.84 at 0.5). Neighbouring fibres differ as a fleece's do. 0: the paper's.
    float variation = 0.0f;
    // Heathered colour (the paper's future work: felters layer a few wool colours and the eye mixes
    // them): palette > 0 picks that many wool colours from the picture (k-means), and each root's
    // strands take palette colours, one per layer, in shares whose mean is the root's colour, spread over
    // the colours within about paletteSpread of it (fibers.cpp, paletteWeights). 0: off.
    int palette = 0;
    float paletteSpread = 0.15f;
    // Tufts: roots whose nearest jittered centre (one per paletteTuft x paletteTuft roots' spacing) is the
    // same take one quantile of their shares in every layer, so a tuft is of one wool where its roots'
    // shares agree, as a felter lays a tuft of one wool; the shares hold over many tufts. 0: each root
    // draws its own, stratified over its layers (each wool's count its share).
    float paletteTuft = 3.0f;
    // Not an option: the exponent k of the light's response 1 - (1 - c)^k where the felt is seen
    // (paletteResponse(LightSettings), set by runFelt). The palette's wools are paired and mixed in that
    // response's domain, so a lighter and a darker wool show their mean colour, not a darker one.
    float paletteResponse = 1.0f;

    // Upright strands (the paper's future work and its Fig. 11: "longer strands which grow up out of the
    // image. The resulting texture bears a resemblance to moss or fur"): uprightLayers extra layers on
    // top, StrandKind::Upright. Their direction is Eq. 3's in-plane term plus lean times Eq. 4's edge
    // term (which a direction map replaces: fur's comb), turned out of the surface so that rise is the
    // normal share of it (0: in the surface, 1: straight up); each segment circles that direction by curl
    // (a helix of curlPeriod segments a turn, a random phase per strand) besides Eq. 2's noise. 0: none.
    int uprightLayers = 0;
    int uprightSegments = 24;
    float uprightOpacity = 0.5f;
    float rise = 0.8f;
    float curl = 0.0f;
    float curlPeriod = 8.0f;
    float lean = 0.0f;
};

inline constexpr float kImageSize = 0.3f;            // an image's longer side when --size is 0
// A model's roots per layer when --roots is 0: the paper's 256 x 256 input's, so a sculpture grows about
// the paper's 786,432 strands (12 layers) on a model of any size, in any units.
inline constexpr double kModelRoots = 256.0 * 256.0;

struct ShadowSettings {
    bool enabled = true;       // --no-shadow: T = 1 everywhere (paper, Fig. 14 comparison)
    // Direction toward the light (normalised on use): a raking light from the upper left front.
    glm::vec3 lightDir = {-0.5f, 0.6f, 0.6f};
    // Shadow grid cell, in output pixels. 3 (0.9 mm at the paper's size; the felt is ~33 px thick with its
    // outlying strands, ~18 cells along the light): the baked shading looks the same as with 2 on the
    // preview, for 1/3.4 of the cells (3.9 M instead of 11.7 M at the paper's size; the page faults of
    // fresh grid memory can cost as much as the splat: bench/touch.cpp measures them on a machine).
    float voxelSize = 3.0f;
    // f of Eq. 1, in output pixels: the absorbing width of one strand. 0.07 output pixels (20 um at the
    // paper's 0.3 m / 1024 px, a fine wool fibre's diameter) leaves the bottom layer of the paper's
    // 12-layer felt at a mean T of about 0.45 under the default light (the top layer at about 0.9): a
    // visible self-shadow, not a black one. One name from option to file: --extinction, this, ShadowGrid::
    // extinction (in metres) and the .vdb's extinction_f.
    float extinction = 0.07f;
};

// How Eq. 5's light acts on a strand's colour c: Linear, the paper's c x light; Wool, 1 - (1 - c)^light,
// the same for dark wool (to first order) but never past white, so an exposed bright colour keeps its
// hue and its lightness instead of clipping, and its shadows stay.
enum class Response : int { Linear, Wool };

struct LightSettings {
    // phi_Ambient and phi_Diffuse of Eq. 5. They sum to 1, so a fully lit strand (T = 1) shows exactly
    // its source pixel's colour and nothing clips; a fully shadowed one keeps 30% of it.
    glm::vec3 ambient = {0.3f, 0.3f, 0.3f};
    glm::vec3 diffuse = {0.7f, 0.7f, 0.7f};
    // Beyond the paper (1 in its style): Eq. 5's light times exposure. The felt's gaps and its mean self-
    // shadow darken the picture (to about 0.41 of it in the paper's configuration); the picture style
    // brings its lightness back with this. A colour it pushes past 1 is scaled down whole, keeping its hue.
    float exposure = 1.0f;
    // Fibre shading (Kajiya and Kay 1989, the diffuse term of a thin cylinder): Eq. 5's diffuse light on
    // a strand times (1 - fiberShading) + fiberShading sin(tangent, light), so a fibre across the light
    // is lit fully and one along it dimly, and crimped strands shimmer along their length. 0: the paper's.
    float fiberShading = 0.0f;
    Response response = Response::Linear;
    // Sheen (silk, mohair): Kajiya and Kay's specular term of a thin cylinder, sin(tangent, H)^sheenExponent
    // with H the half vector of the light and the viewer, over its mean q on these strands: the lit colour
    // times 1 + sheen (q - 1) (LitFibers::sheenGain), so the highlight lies on strands across H, in the
    // fibre's own colour, and the mean light is the matte felt's (the colour and lightness kept). A narrow highlight for a large exponent (silk), a soft wide halo for a small
    // one (mohair). Baked for one viewer: toViewer, which runFelt sets from the preview's --view, so every
    // client shows the preview's highlight. 0: off; at most 1 moves all of the direct light.
    float sheen = 0.0f;
    float sheenExponent = 40.0f;
    glm::vec3 toViewer{0.0f, 0.0f, 1.0f};  // unit; not an option (the preview's view)
};
// FiberSettings::paletteResponse for this light: the wool response's exponent X (A + T D) (Eq. 5's light)
// at the felt's typical self-shadow, T about 0.8 where it is seen; 1 for the linear response, which mixes
// as it is.
inline float paletteResponse(const LightSettings& l) {
    const glm::vec3 k = l.exposure * (l.ambient + 0.8f * l.diffuse);
    return l.response == Response::Wool ? (k.r + k.g + k.b) / 3.0f : 1.0f;
}
// The unit direction toward the viewer of the preview's --view AZ,EL (preview.cpp's camera: the felt turned
// by the azimuth about +Y, then the elevation about +X, seen down -Z).
glm::vec3 viewerDirection(float azimuthDeg, float elevationDeg);

enum class Compression : int { Draco, Meshopt, None };
// COLOR_0's encoding (glTF allows these three): normalized unsigned bytes, normalized unsigned shorts, or
// floats. Draco's COLOR_0 stays bytes whatever is asked (its decoders were checked with bytes only). Auto:
// float for --compress none (Godot 3.2 reads normalized integers as 0 or 1, floats right; and 8-bit
// linear light bands in the darks), bytes for meshopt and Draco (their files stay small).
enum class ColorFormat : int { Auto, U8, U16, Float };
inline ColorFormat resolvedColors(ColorFormat f, Compression c) {
    if (c == Compression::Draco) return ColorFormat::U8;
    return f != ColorFormat::Auto ? f : c == Compression::None ? ColorFormat::Float : ColorFormat::U8;
}
// Shells: the felt as a stack of textured layers (Lengyel et al. 2001), drawn by felt's own rasteriser.
enum class Geometry : int { Lines, Ribbons, Shells };
enum class ShellUVs : int { Auto, Model, Atlas };
// How a shell's texture covers what lies under it. Blend: its alpha as drawn, alphaMode BLEND, right only
// when a client draws the shells bottom to top (each client's object sort decides). Hashed: each texel
// kept (alpha 1) where its alpha passes a threshold hashed from the texel and the shell, else dropped
// (alpha 0), alphaMode MASK: opaque fragments, depth-tested, so any draw order gives the same picture, and
// with independent thresholds per shell the expected colour of a pixel is the blended one (Enderton et
// al. 2010's stochastic transparency; Wyman and McGuire 2017's hashed alpha, here baked).
// Auto: hashed under the engine targets (--target babylon, godot, engine, unity, unreal: it holds the look,
// r >= 0.99 with the preview, docs/engines.md), blend elsewhere.
enum class ShellAlpha : int { Auto, Blend, Hashed };
// The shells' and the core's material. Baked: Eq. 5's light in the colours, unlit (KHR_materials_unlit),
// so every client shows the preview's light. Lit: the wool's own colour as base colour (no light baked),
// lit by the client's lights, with KHR_materials_sheen for the felt's velvet (its colour and roughness
// from the style's sheen: silk and mohair shinier), for engines that relight.
enum class MaterialKind : int { Baked, Lit };
// The .usda's strand colours: Baked, Eq. 5's light as the .glb's COLOR_0 has it; Wool, the wool's own
// colour (the strand's, FiberSet::color), unlit, for a renderer that lights the curves itself.
enum class UsdColor : int { Baked, Wool };

// --target: a client's preset of geometry, compression and COLOR_0 encoding, from what each was measured
// to draw (docs/clients.md): three.js Draco lines; Babylon.js and Godot 3 shells (Babylon
// draws Draco lines not at all, Godot no compressed file and no vertex colours); Blender plain ribbons.
// The family names of issue 12 are aliases: web = three, engine = shells (Babylon's and Godot's), archive
// = plain lines with float colours (positions and colours as 32-bit floats, nothing quantised to integers).
// Unity (glTFast) and Unreal (its glTF importer) take shells from what their documentation says, not tested
// here: glTFast draws lines too but sorts transparent objects per object, Unreal's importer takes
// triangles only (GLTFCore's FPrimitive::EMode: "Triangles: Initially supported").
enum class Target : int { Any, Three, Babylon, Godot, Blender, Web, Engine, Archive, Unity, Unreal };

struct ExportSettings {
    Target target = Target::Any;  // the preset last applied (applyTarget, settings.cpp)
    bool glb = true;
    bool vdb = true;
    Compression compress = Compression::Draco;
    Geometry geometry = Geometry::Lines;
    ColorFormat colors = ColorFormat::Auto;
    int positionBits = 14;       // Draco / meshopt position quantisation
    float ribbonWidth = 0.5f;    // ribbons: width in output pixels
    bool halfFloat = false;      // VDB grids stored as half floats
    bool nanovdb = false;        // also <stem>.nvdb: the .vdb's grids as NanoVDB
    bool usd = false;            // also <stem>.usda: the strands as USD BasisCurves (exporters/usd.cpp)
    UsdColor usdColor = UsdColor::Baked;
    // Not an option: a layer's glTF primitives hold at most this many fibre vertices each (cut between
    // fibers), so every encoder works on a bounded buffer and the file's bytes go to the spool chunk by
    // chunk. 2^17: Draco's encoder and its decode check take about 160 bytes a vertex (int32 copies of
    // every component), 21 MB a chunk per worker; at the paper's size a layer (720,896 vertices) is six
    // primitives. Measured at 256, 512 and 1024 inputs (glb sizes, peak RSS) against 2^18 and 2^20: the
    // smallest files but one and the least memory (docs/scaling.md, "Scaling: 256 to 1024").
    size_t chunkVertices = size_t(1) << 17;
    // Shells: the layers in this many groups, one texture each, bottom to top (0: one per layer). At the
    // paper's size four 768 x 768 textures take 12.6 MB of GPU memory with their mipmaps and 4-6 MB of
    // PNG (four of 1024 x 1024: 22.4 MB and 8-12 MB, past the 8 MB a .glb may take).
    int shells = 4;
    int shellSize = 768;         // a shell texture's longer side, pixels (0: the output raster; a model's: 1024, square)
    // A sculpture's shells: textured in the model's own UVs, or in an atlas felt makes (buildAtlas) that
    // maps no two parts of the surface to one texel. Auto: the atlas where the model's UVs overlap
    // (uvOverlap above kAtlasOverlap), the model's own layout elsewhere.
    ShellUVs shellUVs = ShellUVs::Auto;
    ShellAlpha shellAlpha = ShellAlpha::Auto;
    MaterialKind material = MaterialKind::Baked;
    // What the .glb's strands leave out (visibility.cpp; the preview, .vdb and shadow keep every strand):
    // keepHidden off, a flat piece's segments no front view can see (under the picture style's opaque
    // base); simplify > 0, a strand's vertices where it is straight to within that many output pixels.
    bool keepHidden = false;
    float simplify = 0.0f;
    // strandBase off (and keepHidden off): a flat piece's bottom run of opaque layers is one textured quad
    // (planGlb), not strands.
    bool strandBase = false;
};

inline ShellAlpha resolvedShellAlpha(const ExportSettings& e) {
    if (e.shellAlpha != ShellAlpha::Auto) return e.shellAlpha;
    const bool engine = e.target == Target::Babylon || e.target == Target::Godot || e.target == Target::Engine ||
                        e.target == Target::Unity || e.target == Target::Unreal;
    return engine ? ShellAlpha::Hashed : ShellAlpha::Blend;
}

struct PreviewSettings {
    bool enabled = true;
    std::string format = "png";  // png (sRGB 8-bit) or exr (linear half)
    glm::vec4 background = {0.0f, 0.0f, 0.0f, 1.0f};  // linear RGBA; alpha 0 allowed
    // The view: autoView is the front (0, 0) for an image, a three-quarter view for a model.
    bool autoView = true;
    float azimuth = 0.0f;        // degrees; 0,0 is the front view
    float elevation = 0.0f;
    glm::ivec2 size{0};          // pixels; 0: an image's output raster, 1024 x 1024 for a model
};
inline constexpr float kModelAzimuth = 35.0f, kModelElevation = 25.0f;  // the three-quarter view

// --map NAME=FILE[:LO:HI]: a grey image, read as data, whose 0..1 becomes LO..HI at each root, replacing
// that parameter there (fibers.cpp, mapValue). Direction is a flow map: R, G in [-1, 1] give the direction
// that replaces Eq. 4's edge direction, by the weight its alpha (or, without alpha, its B) times LO..HI says.
enum class MapName : uint8_t { Segments, Sigma, Opacity, Density, Layers, Height, Direction };
inline constexpr const char* kMapNames[] = {"segments", "sigma", "opacity", "density", "layers", "height", "direction"};
struct MapSpec {
    MapName name = MapName::Segments;
    std::string file;
    bool range = false;        // LO:HI given; else the name's default range (resolvedMap)
    float lo = 0.0f, hi = 1.0f;
};

struct Settings {
    std::string style = "paper";  // the preset last applied (applyStyle, settings.cpp)
    std::string input;
    std::string mask;            // grey image: where strands grow (multiplies the input's alpha)
    std::string allowDir;        // a model may also read the files it names from this folder (--allow-dir)
    std::vector<MapSpec> maps;   // --map, in the order given (a later map of a name replaces an earlier one)
    std::string outDir = ".";
    std::string outStem;         // the outputs' stem when -o names the glb (NAME.glb); else the input's
    uint64_t seed = 1;
    int threads = 0;             // 0: all cores
    bool verbose = false;
    bool quiet = false;
    double maxMemoryGiB = 0.0;   // refuse runs estimated above this up front; 0: memoryLimitGiB()'s share of the machine
    FiberSettings fibers;
    ShadowSettings shadow;
    LightSettings light;
    ExportSettings exporter;
    PreviewSettings preview;
    // --tiles NxM, --tile K, --plan-only, --merge DIR (tiles.cpp, docs/tiles.md): a flat piece cut into
    // tiles with halos, each its own run, and their outputs merged. Not settings of the felt: the report's
    // settings list and the plan's options hash leave them out.
    struct {
        glm::ivec2 grid{0};      // columns x rows; 0: one piece
        int index = -1;          // --tile K: only tile K (row-major); -1: the plan and every tile
        bool planOnly = false;   // --plan-only: only the plan
        std::string merge;       // --merge DIR: merge the tiles of DIR (no input)
    } tiles;
};

// Returns "" when the settings are usable, else what is wrong (names the option). No heavy work.
std::string validate(const Settings& s);

// ---------------------------------------------------------------------------------------------
// Images.

// Linear-light float RGBA with straight (unassociated) alpha, row-major, row 0 at the top.
struct Image {
    int width = 0, height = 0;
    std::vector<glm::vec4> pixels;
    const glm::vec4& at(int x, int y) const { return pixels[size_t(y) * width + x]; }
    glm::vec4& at(int x, int y) { return pixels[size_t(y) * width + x]; }
};
using Picture = Image;  // what the preview renders

struct ImageInfo { int width = 0, height = 0, channels = 0; std::string format; };
ImageInfo probeImage(const std::string& path);             // header only; throws Error(Input)
// Sizes declared in a header are checked before anything is allocated for them: every reader below
// calls checkDecodedSize between the header and the pixels, with limitBytes (--max-memory, in bytes,
// for a mask, a map or a texture; unlimited for the input, whose whole run checkMemory estimates).
// decodedBytes: what decoding takes at its peak (the file's channels as floats beside linear RGBA).
// Throws Error(Input) naming the file when that passes limitBytes, or when the header declares more
// pixels than fileBytes can hold in any encoding a real file uses (kMaxPixelsPerByte) and decoding
// would take more than kDecodeFloor: a cut or forged header, which would otherwise take minutes and
// gigabytes to fail. Below the floor such a file costs little and its reader says what is wrong.
inline constexpr double kMaxPixelsPerByte = 65536.0;       // PNG's deflate packs at most 8256 1-bit pixels a byte
inline constexpr double kDecodeFloor = 256.0 * 1048576.0;
inline constexpr double kNoLimit = 1e300;
double decodedBytes(const ImageInfo& info);
void checkDecodedSize(const ImageInfo& info, double fileBytes, double limitBytes, const std::string& name);
Image readImage(const std::string& path, double limitBytes = kNoLimit);  // colours to linear; throws Error(Input)
// The same from an encoded file in memory; name's extension (.png, .jpg, ...) picks the format.
Image decodeImage(const std::string& name, const std::string& bytes, double limitBytes = kNoLimit);
// A grey image read as data (no transfer curve): grey x alpha, resampled bilinearly to w x h.
std::vector<float> readMask(const std::string& path, int w, int h, double limitBytes = kNoLimit);

// A parameter map as loaded: its pixels as stored (no transfer curve undone, alpha not divided out),
// grey files as R = G = B; alpha 1 where the file has none.
struct ParamMap {
    MapSpec spec;              // resolved: lo, hi are the range used
    Image data;
    bool hasAlpha = false;
    // Bilinear at uv in [0, 1]^2 (v down the image, texel centres at (i + 0.5) / size), edges clamped: the
    // map resampled to the input as readMask resamples a mask.
    glm::vec4 sample(glm::vec2 uv) const;
    // LO..HI from the grey (Rec. 709 luma times alpha) at uv.
    float value(glm::vec2 uv) const;
};
ParamMap readParamMap(const MapSpec& spec, double limitBytes = kNoLimit);   // throws Error(Input) naming the file
// The spec with its range: LO:HI as given, else the name's default (docs/usage.md, "Parameter maps").
MapSpec resolvedMap(const MapSpec& m, const FiberSettings& s);

// ---------------------------------------------------------------------------------------------
// The surface the felt grows on (Section 3: "a single strand from each pixel of the image").

// What a strand needs of the surface at its root.
struct Root {
    glm::vec3 T{1, 0, 0}, B{0, 1, 0}, N{0, 0, 1};  // tangent frame: T, B span the surface, N its normal
    glm::vec3 color{0.0f};     // linear RGB, not premultiplied: the strand's colour (Section 3)
    glm::vec2 gradient{0.0f};  // Sobel gradient in (T, B) coordinates; Eq. 4 turns it 90 degrees
    float coverage = 1.0f;     // 0..1: each strand of this root grows with this probability (alpha x mask)
};

// A surface: roots, and where on it a strand of a root starts. Strands are grown in their root's frame
// (Eq. 3 and 4 in T, B, N) and the layers stack along N.
class Surface {
public:
    virtual ~Surface() = default;
    virtual size_t rootCount() const = 0;
    virtual Root root(size_t id) const = 0;
    // The point of root id's footprint at j in [0, 1)^2: the random start offset of Section 3, which
    // fills the gaps of an upscaled felt.
    virtual glm::vec3 start(size_t id, glm::vec2 j) const = 0;
    virtual bool flat() const { return false; }  // one plane: every root has the same frame
    // A curved surface bends a strand grown in its root's tangent plane (vertices v[0, n), as growFibers
    // made them) onto itself: each segment is re-based on the local frame, so that every vertex stays
    // above the surface. A flat one needs nothing.
    virtual void conform(size_t /*root*/, glm::vec3* /*v*/, size_t /*n*/) const {}
    // Where root id looks up a parameter map: (u, v) in [0, 1]^2, v down (an image's pixel centre, a
    // model's UV like its colour texture's, wrapped).
    virtual glm::vec2 mapUV(size_t id) const = 0;
    // Root id's stable key, kept apart from id (its index in this surface's arrays): a strand's random
    // streams are keyed by (seed, layer, key), so a strand does not depend on what else is in the run (a
    // tile of the piece, a mask). An image's key is its pixel's index y * W + x in the whole input (W its
    // width); a model's, the surface sample's id (its place in MeshSurface's stratified order). Both equal
    // id while a surface is the whole input, as every run's is: the streams are those keyed by id before.
    virtual uint64_t rootKey(size_t id) const { return id; }
    // The parameter maps of this run (--map), at most one per name; map(n): that name's, or null.
    std::vector<ParamMap> maps;
    const ParamMap* map(MapName n) const {
        for (const ParamMap& m : maps)
            if (m.spec.name == n) return &m;
        return nullptr;
    }
    float pitch = 0.0f;        // metres per output pixel: the unit of FiberSettings' lengths
    int footprint = 1;         // a root's footprint, in output pixels across (the image's --scale)
};

// What the preview shows: the world box to fit (the part of the surface that grew, over the fibres'
// depth), the picture's size, and how strands are ordered: along the normal the layers stack along (a
// flat piece's painter's order), or by their depth in the view (a sculpture, depth-tested against its
// core).
struct Framing {
    int width = 0, height = 0;
    glm::vec3 lo{0.0f}, hi{0.0f};
    glm::vec3 stackNormal{0, 0, 1};
    bool depthSort = false;
    glm::ivec2 origin{0};      // an image's: the picture's top-left pixel in the whole output raster
    // A tile's (tiles.cpp): the picture is the part x, y, width z, height w (pixels) of this framing's
    // raster, drawn in the whole raster's own view (the same projection to the bit, then shifted by whole
    // pixels); z == 0: the whole raster.
    glm::ivec4 crop{0};
};

struct FiberSet;

// An image on the XY plane, facing +Z, centred on the origin, its longer side FiberSettings::size long:
// root y * width + x is pixel (x, y), and its footprint is the pixel's square.
class ImagePlane final : public Surface {
public:
    // mask: empty, or one coverage factor per pixel (readMask). The Sobel gradient is computed only
    // when directed layers will use it.
    ImagePlane(const Image& img, const std::vector<float>& mask, const FiberSettings& s);
    // A tile's plane: the roots of the input pixels [x0, x1) x [y0, y1) of img (and of mask) alone, in
    // the whole image's frame and keys (start, mapUV and rootKey are the whole plane's for the same
    // pixel); the gradient is the whole image's there (a one-pixel ring is read around the window).
    // edgeGain: the whole picture's (the plan's; FiberSettings::edgeContrast), not this window's.
    ImagePlane(const Image& img, const std::vector<float>& mask, const FiberSettings& s, glm::ivec4 window, float edgeGain);
    size_t rootCount() const override { return color_.size(); }
    Root root(size_t id) const override;
    glm::vec3 start(size_t id, glm::vec2 j) const override;
    bool flat() const override { return true; }
    glm::vec2 mapUV(size_t id) const override {
        const glm::ivec2 p = pixelOf(id);
        return {(float(p.x) + 0.5f) / float(width), (float(p.y) + 0.5f) / float(height)};
    }
    glm::ivec2 pixelOf(size_t root) const {
        return {window.x + int(root % size_t(window.z)), window.y + int(root / size_t(window.z))};
    }
    uint64_t rootKey(size_t id) const override {  // the pixel's index in the whole input
        const glm::ivec2 p = pixelOf(id);
        return uint64_t(p.y) * uint64_t(width) + uint64_t(p.x);
    }
    // The output raster over the pixels whose roots grew strands.
    Framing framing(const FiberSet& fibers) const;
    // The same over the input pixels [x0, x1] x [y0, y1] (r: x0, y0, x1, y1), the fibres' depth z0..z1.
    Framing framingOf(glm::ivec4 r, float z0, float z1) const;
    double coverageSum() const;  // sum of the roots' coverage (the expected strands per layer)

    int width = 0, height = 0;  // input pixels, the whole image's
    float pitchIn = 0.0f;       // metres per input pixel
    glm::ivec4 window{0};       // the pixels whose roots this plane holds: x, y, width, height (all: the image)
    float edgeGain = 1.0f;      // the gain edgeContrast put on the gradient (1: none)
private:
    std::vector<glm::vec3> color_;
    std::vector<glm::vec2> gradient_;  // empty without directed layers
    std::vector<float> coverage_;
};

// A textured triangle model (the paper's future work: "create a felt sculpture from an arbitrary
// model"), in its world frame with every node's transform applied, in its own units (glTF: metres).
struct Texture {
    Image image;                   // linear RGBA, straight alpha, as readImage gives
    std::string name;              // where it came from, for messages
    std::string bytes, mimeType;   // the encoded file as read (PNG, JPEG), for the .glb's core
    enum Wrap : uint8_t { Repeat, Clamp, Mirror } wrapU = Repeat, wrapV = Repeat;
};
struct Material {
    glm::vec4 baseColor{1.0f};     // baseColorFactor, linear
    int texture = -1;              // baseColorTexture: index into Model::textures, or -1
    std::string name;
    bool mask = false;             // alphaMode MASK (cutoff 0.5): a flat piece's base (planGlb), open where no strand lies
};
struct Model {
    std::vector<glm::vec3> positions;
    std::vector<glm::vec3> normals;     // per vertex, as given or computed (smooth)
    std::vector<glm::vec2> uvs;         // TEXCOORD_0 with KHR_texture_transform applied; empty: none
    std::vector<glm::vec4> colors;      // COLOR_0, linear RGBA; empty: none
    std::vector<glm::uvec3> triangles;
    std::vector<uint32_t> triangleMaterial;
    std::vector<Material> materials;    // at least one
    std::vector<Texture> textures;
    std::vector<std::string> warnings;  // one line each: what was skipped or guessed
    glm::vec3 boundsMin{0.0f}, boundsMax{0.0f};
    double area = 0.0;                  // of all triangles
};
bool isModelFile(const std::string& path);             // by extension: glb, gltf, obj, fbx, dae, ply, stl
// Throws Error(Input); src/readers/model.cpp. A model reads the files it names (buffers, images, MTL
// textures) only from its own folder and allowDir (--allow-dir), and only regular files. limitBytes: each
// texture's decode (checkDecodedSize), --max-memory in bytes.
Model readModel(const std::string& path, const std::string& allowDir = "", double limitBytes = kNoLimit);
// Scales (uniformly, about the origin) so the bounding box's longest side is size metres.
void scaleModel(Model& m, float size);
// Bilinear lookup of a texture at (u, v), v down the image as glTF has it, with its wrap modes.
glm::vec4 sampleTexture(const Texture& t, glm::vec2 uv);
// A core vertex's colour without light: base colour x texture x vertex colour.
glm::vec4 coreColor(const Model& m, uint32_t material, glm::vec2 uv, glm::vec4 vertexColor);

// A model's surface: roots spread uniformly by area, stratified (every triangle gets its expected share
// of roots, placed by a low-discrepancy sequence inside it), frames with T along +U. Strands hug it.
class MeshSurface final : public Surface {
public:
    // roots: per layer (0: the default density); seed places them.
    MeshSurface(const Model& m, const FiberSettings& s, uint64_t seed);
    ~MeshSurface() override;
    size_t rootCount() const override;
    Root root(size_t id) const override;
    glm::vec3 start(size_t id, glm::vec2 j) const override;
    void conform(size_t root, glm::vec3* v, size_t n) const override;
    glm::vec2 mapUV(size_t id) const override;  // the root's UV (a model without UVs takes no maps)
    // The model's box over the fibres', seen from the view, at the preview's size.
    Framing framing(const FiberSet& fibers, const PreviewSettings& s) const;
    uint32_t rootTriangle(size_t id) const;     // the triangle root id lies on
    // Where the vertices v[0, n) of a strand of root id (as growFibers left them) stand on the surface:
    // each one's foot, found by conform's walk, as its triangle, its UV there (TEXCOORD_0, not wrapped)
    // and its height above it along the surface normal (and its barycentric place in the triangle). The
    // shells' coordinates (renderShells).
    struct SurfacePoint { glm::vec2 uv{0.0f}; float height = 0.0f; uint32_t tri = 0; glm::vec3 bary{0.0f}; };
    void locate(size_t id, const glm::vec3* v, size_t n, SurfacePoint* out) const;
    glm::vec2 uvStep(uint32_t tri, glm::vec3 d) const;  // the UV change of a step d on triangle tri
    float uvScale(uint32_t tri) const;          // metres per UV unit on tri (the square root of its area ratio)
    // The normal a shell moves model vertex `vertex` along: over welded positions, so that shells stay
    // closed across hard edges and UV seams (the strands' own, conform's).
    glm::vec3 offsetNormal(uint32_t vertex) const;
    float rootPitch() const;                    // metres between neighbouring roots of one layer
    bool directedEdges() const;                 // a texture and UVs give Eq. 4 its edges
    struct Impl;
private:
    std::unique_ptr<Impl> impl_;
};
// Roots per layer on a model (FiberSettings::roots, or kModelRoots: the model's area sets their spacing,
// not its units).
double modelRoots(const FiberSettings& s);
// Metres (the model's units) per output pixel on a model of this area: the default density's root
// spacing, sqrt(area / kModelRoots), over --scale, as an image's pitch is its pixel's over --scale. The
// unit of every length in FiberSettings and ShadowSettings, so the felt looks the same on the model at any
// size; --roots changes how many roots grow, not how long their strands are (as it did when the pitch was
// fixed in metres).
float modelPitch(double area, const FiberSettings& s);

// ---------------------------------------------------------------------------------------------
// Strands.

// Eq. 3, Eq. 4; Upright: strands that grow out of the surface (moss, fur; FiberSettings::uprightLayers).
enum class StrandKind : uint8_t { Undirected, Directed, Upright };
const char* kindName(StrandKind k);

// Which strands grow: one entry per strand, in the FiberSet's order (layers bottom to top, roots in
// order within a layer). The random stream of a strand is keyed by (seed, layer, its root's key:
// Surface::rootKey), never by thread, root index or position in this list, so a strand is the same
// whatever else grows.
struct PlannedStrand {
    uint32_t root = 0;
    uint16_t layer = 0;
    uint16_t segments = 0;
};
struct StrandPlan {
    BigArray<PlannedStrand> strands;
    std::vector<uint32_t> layerStart;     // size layers + 1
    std::vector<StrandKind> layerKind;    // per layer
    std::vector<float> layerHeight;       // per layer: metres above the surface where its strands start
    std::vector<float> layerOpacity;      // per layer: its strands' alpha
    std::vector<glm::vec3> palette;       // the wool colours (linear), when FiberSettings::palette > 0
    size_t candidates = 0;                // strands that could grow (layers x roots)
};
// Partial coverage c grows each of a root's strands with probability c, drawn from (seed, layer, root).
// palette: the wool palette to use (a tile's: the plan's, of the whole picture); null: made here (woolPalette).
StrandPlan planStrands(const Surface& surface, const FiberSettings& s, uint64_t seed,
                       const std::vector<glm::vec3>* palette = nullptr);
// The wool palette (FiberSettings::palette colours, k-means of the surface's root colours; empty when 0).
std::vector<glm::vec3> woolPalette(const Surface& surface, const FiberSettings& s, uint64_t seed);
// A root of colour c's shares of the palette P (FiberSettings::palette), as |P| cumulative weights;
// returns what the mix's mean lacks of c (outside the palette's hull). Colours farther than reach from c
// take no share (unless none is nearer): the mix is of the wools near c, the residual the rest.
glm::vec3 paletteShares(const std::vector<glm::vec3>& P, glm::vec3 c, float spread, float* cdf, float reach = INFINITY);

// All strands. Fiber i owns vertices [fiberStart[i], fiberStart[i+1]). Layers are stored bottom to top,
// so array order is the painter's order seen from the front; layer L owns fibers
// [layerStart[L], layerStart[L+1]).
struct FiberSet {
    BigArray<glm::vec3> positions;      // world, metres
    BigArray<uint32_t> fiberStart;      // size fibers + 1
    BigArray<glm::vec3> color;          // per fiber, linear RGB of its root (lit by LitFibers::colorOf)
    BigArray<uint32_t> root;            // per fiber: the surface root it grew from
    std::vector<uint32_t> layerStart;   // size layers + 1
    std::vector<StrandKind> layerKind;  // per layer
    std::vector<glm::vec3> normal;      // the surface normal at each fiber's root; one entry if all share it
    std::vector<float> layerOpacity;    // per layer: its strands' alpha (the paper's "transparency")
    BigArray<float> opacity;            // per fiber, from an opacity map; empty: its layer's
    std::vector<glm::vec3> palette;     // the plan's wool colours (empty: every strand its root's colour)
    std::vector<size_t> paletteCount;   // strands of each palette colour
    float pitch = 0.0f;                 // metres per output pixel (the settings' length unit)
    glm::vec3 boundsMin{0.0f}, boundsMax{0.0f};

    size_t fiberCount() const { return fiberStart.empty() ? 0 : fiberStart.size() - 1; }
    size_t vertexCount() const { return positions.size(); }
    size_t segmentCount() const { return positions.size() - fiberCount(); }
    size_t layerCount() const { return layerKind.size(); }
    glm::vec3 normalOf(size_t fiber) const { return normal.size() == 1 ? normal[0] : normal[fiber]; }
    size_t layerOf(size_t fiber) const;  // by a search of layerStart
};

FiberSet growFibers(const Surface& surface, const StrandPlan& plan, const FiberSettings& s, uint64_t seed);
// Min and max corner over all vertices (growFibers stores them in boundsMin / boundsMax).
void positionBounds(const FiberSet& f, glm::vec3& lo, glm::vec3& hi);

// ---------------------------------------------------------------------------------------------
// Self-shadowing and light.

// Light-aligned voxel grid (Bertails et al. 2005) on a regular lattice (i, j, K): K runs along the light's
// travel. world = origin + (i+0.5)*axisU*voxel + (j+0.5)*axisV*voxel + (K+0.5)*axisW*voxel is the centre
// of lattice cell (i, j, K); see worldFromIndex(). A dense light-aligned box would be mostly empty (the
// felt is a thin slab seen obliquely, or a thin shell on a sculpture's opaque core), so each light column
// (i, j) stores only its window of cells K = lo..hi, which holds every fiber deposit (plus one empty cell
// at each end). Before a window T = 1; after it, the value of its last cell: clamping K is exact. A flat
// piece's windows are one per row (every column of row j alike); a sculpture's end where its core has
// made the column opaque, since nothing after can be lit. The index formula is written once, below.
struct ShadowGrid {
    glm::ivec3 dims{0};                 // (nx, ny) light columns; dims.z: the longest window, in cells
    // A tile's grid is a window of the whole piece's lattice: its column (i, j) is the lattice's
    // (i + offset.x, j + offset.y), on the whole lattice's origin (0 for a whole piece). Lattice
    // coordinates are taken on that origin and offset subtracted after: whole cells, exact in float.
    glm::ivec2 offset{0};
    glm::vec3 origin{0.0f};             // world position of the corner of lattice cell (0,0,0)
    glm::vec3 axisU{1, 0, 0}, axisV{0, 1, 0}, axisW{0, 0, 1}; // orthonormal, right-handed; axisW = -lightDir
    float voxel = 0.0f;                 // cell width ds, metres
    float extinction = 0.0f;            // f of Eq. 1 in metres (an absorbing fibre width); 0: no shadow
    // Column c = i + nx j stores lattice cells K in [lo, hi] at array index base + K. Columns follow each
    // other in c order and a column is contiguous: the sweep of Eq. 1 runs down it, and a splat or a
    // lookup touches two cache lines per column pair.
    struct Column { int64_t base = 0; int32_t lo = 0, hi = -1; };
    std::vector<Column> columns;
    // Fibers in bands of the lattice's rows (fiber order within a band): the order in which a per-fiber
    // pass over the grid stays in cache. The splat deposits in it (the lighting sorts its own tiles).
    BigArray<uint32_t> fiberOrder;
    BigArray<float> density;            // fiber length per cell volume, 1/m^2
    // A sculpture's core: per cell the fraction inside the model (0..255), opaque to the light; empty
    // without a core. Kept apart from the density, which is the fibres' alone (the VDB shows it).
    BigArray<uint8_t> solid;
    BigArray<float> transmittance;      // T of Eq. 1 (corrected), at cell centres
    size_t column(int i, int j) const { return size_t(i) + size_t(dims.x) * size_t(j); }
    size_t index(int i, int j, int K) const { return size_t(columns[column(i, j)].base + K); }
    size_t cellCount() const { return density.size(); }
    glm::mat4 worldFromIndex() const;   // maps lattice point (i,j,K) to world (cell centre at i+0.5 ...)
};

// Lattice and windows from the fibers' bounds and the light, then splatDensity (shadow.cpp) and
// sweepTransmittance. Without self-shadowing the density is still splatted (the VDB shows it) and
// extinction is 0, so T = 1 everywhere.
// core: a sculpture's model, opaque to the light (its inside, or a layer under an open surface).
// piece: a tile's (tiles.cpp), the whole piece's fibre bounds: the lattice is the one a run of the whole
// piece builds (its frame, origin and cells), cut to the columns these fibers reach (ShadowGrid::offset).
// Its splat's bands (splatDensity: bands of world y, from the lowest first vertex, as tall as the fibres'
// reach) are the whole run's too, so a cell's deposits come in the whole run's order: the same float sums.
struct PieceBounds {
    glm::vec3 lo{0.0f}, hi{0.0f};
    float firstY = 0.0f, reachDown = 0.0f, reachUp = 0.0f;  // the lowest first vertex's y; how far fibres reach from it
};
// The fibres' box and their band measures (min and max: any order, any split into tiles gives the same).
PieceBounds pieceBounds(const FiberSet& fibers);
void include(PieceBounds& into, const PieceBounds& b);
ShadowGrid buildShadowGrid(const FiberSet& fibers, const ShadowSettings& s, const Model* core = nullptr,
                           const PieceBounds* piece = nullptr);
void sweepTransmittance(ShadowGrid& grid);
float sampleTransmittance(const ShadowGrid& grid, glm::vec3 world);            // trilinear
// Cells of the grid buildShadowGrid makes for fibers within the box [lo, hi] (no pass over any vertex).
double shadowGridCells(glm::vec3 lo, glm::vec3 hi, const ShadowSettings& s, float pitch);

// Eq. 5 baked per vertex: linear RGB; alpha is the strand opacity, one value per layer (the paper's strand
// "transparency"). What varies per vertex is the light, not the colour: a vertex keeps its T (4 bytes; 8
// with the sheen) and its colour is made on read from its strand's colour (FiberSet::color) by colorOf,
// the same arithmetic for every reader, so all see the same bits. 12 bytes a vertex of colours would be
// 1.66 GB at a 1024 x 1024 input, beside as much of positions.
struct LitFibers {
    BigArray<float> light;              // per vertex: Eq. 1's T, times the fibre shading's factor
    BigArray<float> highlight;          // per vertex, with the sheen: its Kajiya-Kay lobe over the lobe's mean
    BigArray<glm::vec3> logAbsorb;      // per fiber, the wool response only: log2 of what it absorbs, 1 - c
    LightSettings settings;             // what bakeLighting was given
    BigArray<glm::vec3> color;          // per vertex, given as is (hand-made sets, tests); empty: made from light
    std::vector<float> layerOpacity;    // alpha of every vertex of a layer
    BigArray<float> alpha;              // per vertex, from an opacity map; empty: its layer's
    // A sculpture's core: per model vertex the light of Eq. 5 (ambient + T x diffuse, T just outside the
    // surface), which multiplies its own colour.
    std::vector<glm::vec3> coreLight;
    // A sculpture's (bakeLighting was given its core): the wool response at the full light, times the
    // light's ratio to it (colorOf), so its faces show their light.
    bool sculpture = false;

    size_t vertexCount() const { return color.empty() ? light.size() : color.size(); }
    // Vertex v of fiber f of the fibers that were lit.
    glm::vec3 colorOf(const FiberSet& fibers, size_t v, size_t f) const {
        if (!color.empty()) return color[v];
        const LightSettings& L = settings;
        const glm::vec3 c = fibers.color[f];
        const float T = light[v];
        const bool wool = L.response == Response::Wool, sheen = L.sheen > 0.0f;
        if (L.exposure == 1.0f && L.fiberShading == 0.0f && !wool && !sheen)
            return c * L.ambient + T * (c * L.diffuse);  // Eq. 5: phi_P = phi_strand phi_Ambient + phi_strand Trans(P) phi_Diffuse
        // The sheen: the direct light T D, redistributed by Kajiya-Kay's lobe (bakeLighting), so the
        // highlight has the fibre's own colour (a dyed silk's) and the mean light is the matte felt's.
        if (wool && sculpture) {
            // A sculpture shows where its light is: the wool's response at the full light (T 1), times the
            // light's own ratio to it, A + T D over A + D, as light acts on a matte surface (never past
            // white, so a white face keeps its fibres' shading). A white face turned away keeps the ambient's share, not 0.7 of its white
            // (1 - (1 - c)^k flattens every light colour), and a yellow stays yellow in its shadow (per
            // channel the response turned it orange). Past white the colour is scaled down whole.
            const glm::vec3 k0 = L.exposure * (L.ambient + L.diffuse), a = logAbsorb[f];
            const glm::vec3 w0 = 1.0f - glm::vec3(std::exp2(k0.r * a.r), std::exp2(k0.g * a.g), std::exp2(k0.b * a.b));
            glm::vec3 o = w0 * (L.ambient + T * L.diffuse) / (L.ambient + L.diffuse);
            if (sheen) o *= sheenGain(highlight[v], std::max({o.r, o.g, o.b}));
            const float m = std::max({o.r, o.g, o.b});
            return m > 1.0f ? o / m : o;
        }
        if (wool) {
            // Eq. 5's light k = X (A + T D) as the wool's response: 1 - (1 - c)^k, per channel.
            const glm::vec3 k = L.exposure * (L.ambient + T * L.diffuse), a = logAbsorb[f];
            const glm::vec3 w = 1.0f - glm::vec3(std::exp2(k.r * a.r), std::exp2(k.g * a.g), std::exp2(k.b * a.b));
            return sheen ? glm::min(w * sheenGain(highlight[v], std::max({w.r, w.g, w.b})), 1.0f) : w;
        }
        glm::vec3 o = L.exposure * (c * L.ambient + T * (c * L.diffuse));  // Eq. 5 under the exposed light
        if (sheen) o *= sheenGain(highlight[v], std::max({o.r, o.g, o.b}));
        const float m = std::max({o.r, o.g, o.b});
        if (m > 1.0f) o /= m;  // past white: scaled down whole, its hue kept
        return o;
    }
    // The sheen's gain on a matte colour whose largest channel is m, for a vertex whose Kajiya-Kay lobe is
    // q times its mean: 1 + X (q - 1), mean 1 over the strands, so the highlight moves light along the
    // strands and adds none. X is the sheen, less where the colour has no room for a highlight kSheenRoom
    // times the mean below white (a light colour cannot shine brighter; clipped, its mean would fall).
    static constexpr float kSheenRoom = 3.0f;
    float sheenGain(float q, float m) const {
        const float room = m > 0.0f ? (1.0f - m) / (m * (kSheenRoom - 1.0f)) : 1.0f;
        const float X = settings.sheen * std::clamp(room, 0.0f, 1.0f);
        return std::max(0.0f, 1.0f + X * (q - 1.0f));
    }
    glm::vec4 rgba(const FiberSet& fibers, size_t v, size_t f, size_t layer) const {
        return glm::vec4(colorOf(fibers, v, f), alpha.empty() ? layerOpacity[layer] : alpha[v]);
    }
};

LitFibers bakeLighting(const FiberSet& fibers, const ShadowGrid& grid, const LightSettings& light, const Model* core = nullptr);

// ---------------------------------------------------------------------------------------------
// Outputs.

// core: a sculpture's model, drawn opaque under the fibres (which are depth-tested against it).
Picture renderPreview(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, const PreviewSettings& s,
                      const Model* core = nullptr);

// Shells (Lengyel et al. 2001): each group of layers drawn from the front by renderPreview's rasteriser
// into its own straight-alpha picture over nothing, to go on a quad at the group's height. "Over" is
// associative, so the shells composited bottom to top over the base (the preview's background) are the
// preview itself, up to the textures' resolution and 8-bit quantisation.
// A UV atlas of a model's surface (atlas.cpp): charts of adjacent triangles, each flattened on its seed's
// plane, packed apart into [0, 1]^2 with gutter texels of a size x size texture around each. A shared
// vertex is split per chart.
struct UvAtlas {
    std::vector<uint32_t> vertex;       // per atlas vertex: the model vertex it copies
    std::vector<glm::vec2> uv;          // per atlas vertex, in [0, 1]^2 (v down the texture, as glTF's)
    std::vector<glm::uvec3> triangles;  // per model triangle, in its order: its atlas vertices
    std::vector<uint32_t> chart;        // per model triangle
    size_t charts = 0;
    int size = 0, gutter = 0;           // texels
    float texelsPerMetre = 0.0f;        // the same on every chart (up to each triangle's slant to its chart)
    bool empty() const { return vertex.empty(); }
};
// Throws Error(Input) when the charts cannot fit the texture even without a gutter.
UvAtlas buildAtlas(const Model& m, int size, int gutter);
// Auto (ExportSettings::shellUVs) takes the atlas above this share of shared UV area: a 256 x 256 sampling
// of UVs that do not overlap reads 0 (every sample model's, to 1e-3), so this is any real overlap.
inline constexpr double kAtlasOverlap = 0.005;

// KHR_materials_sheen's factors for --material lit (sheenOf): wool's own fuzz, a dim sheen of broad lobe
// (kFeltSheen, kFeltSheenRoughness), plus the style's Kajiya-Kay sheen (--sheen, silk 0.5, mohair 0.15) in
// colour and its exponent P as roughness sqrt(2 / (P + 2)) (Walter et al. 2007's Phong-to-Beckmann
// match): silk's 150 gives 0.115 (narrow, bright), mohair's 4 gives 0.58 (a halo); both shinier than wool.
struct SheenFactors { glm::vec3 color{0.0f}; float roughness = 1.0f; };
inline constexpr float kFeltSheen = 0.15f, kFeltSheenRoughness = 0.8f;
inline SheenFactors sheenOf(const LightSettings& l) {
    SheenFactors f;
    f.color = glm::vec3(std::min(1.0f, kFeltSheen + l.sheen));
    f.roughness = l.sheen > 0.0f ? std::clamp(std::sqrt(2.0f / (l.sheenExponent + 2.0f)), 0.05f, 1.0f) : kFeltSheenRoughness;
    return f;
}

struct Shell {
    Picture image;               // linear RGBA, straight alpha, texture size
    // --material lit: the felt's relief as a tangent-space normal map, (n + 1) / 2 in RGB (reliefNormals,
    // src/preview.cpp), the texture's size; empty otherwise (a baked shell's light already has it).
    Picture normal;
    uint32_t firstLayer = 0, endLayer = 0;  // layers [firstLayer, endLayer)
    float height = 0.0f;         // metres along the stack normal: an image's the mean of the group's
                                 // vertices, a sculpture's their 99th percentile (its felt's top, which
                                 // an oblique view shows)
};
struct ShellSet {
    std::vector<Shell> shells;   // bottom to top
    glm::vec2 lo{0.0f}, hi{0.0f};  // the quads' extent in the image plane (what the textures cover)
    float baseHeight = 0.0f;     // the base quad's height, below every fibre
    glm::vec4 base{0, 0, 0, 1};  // the base's colour: the preview's background, linear RGBA (a = 0: none)
    // A sculpture's (Lengyel et al.'s own case): each shell is the model's surface with every vertex moved
    // by the shell's height along offsetNormals, its texture in the model's UV space (repeating); the
    // core, not a quad, is the base. Empty: an image's quads.
    std::vector<glm::vec3> offsetNormals;  // per model vertex
    // The shells' own UVs (ExportSettings::shellUVs): the textures lie in this atlas, not in the model's
    // UV space, and the shells' vertices are the atlas's. Empty: the model's UVs.
    UvAtlas atlas;
    // How the textures were baked (ExportSettings::shellAlpha, material), so the writer's materials say
    // the same: Hashed, every texel's alpha 0 or 1 (alphaMode MASK); Lit, the wool's own colours, and the
    // sheen its materials carry (sheenOf the style's light).
    ShellAlpha alpha = ShellAlpha::Blend;   // resolved: Blend or Hashed
    MaterialKind material = MaterialKind::Baked;
    SheenFactors sheen;
};
// Hashed shells: texel (x, y) of shell i is kept where its alpha is above this threshold in (0, 1), a hash
// of (x, y, i): uniform, and independent from texel to texel and shell to shell, so a texel is kept with
// the probability its alpha is, and the shells' expected "over" is the blended one.
float shellThreshold(uint32_t x, uint32_t y, uint32_t shell);
// --material lit: a tangent-space normal map of a shell's relief, from a picture of its strands' heights
// (r x hScale metres), metres per texel (g x mScale) and coverage (a). src/preview.cpp.
Picture reliefNormals(const Picture& hs, float hScale, float mScale);
// A straight-alpha texture's texels of alpha 0 given the colour around them (pull-push): a client's
// bilinear and mipmap filters average a texel's colour with its neighbours' whatever their alpha (the
// shells' textures, and an image's base quad, planGlb). Alpha and every other texel stay as they are.
void bleedColours(Picture& pic);
// An image's felt (a flat piece seen along its stack normal). s.shells groups, textures s.shellSize.
ShellSet renderShells(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, const ExportSettings& s,
                      glm::vec4 background);
// A sculpture's: each group's strands drawn at their feet's UV (MeshSurface::locate) into a square
// texture of s.shellSize (1024 when 0), a strand one output pixel wide (its alpha scaled to the texel's
// share of it), cut where it crosses a UV seam (each side drawn in its own chart) and repeated where it
// crosses the texture's edge. The model needs UVs. Where they overlap (s.shellUVs), the texture is an atlas
// of its own (ShellSet::atlas): each foot mapped into it through its triangle, cut at chart borders.
ShellSet renderShells(const FiberSet& fibers, const LitFibers& lit, const MeshSurface& surface, const Model& model,
                      const ExportSettings& s);
// The share of a model's UV area that more than one part of its surface maps to (mirrored, tiled or
// overlapping UVs: its shells show each other's felt there), sampled on a 256 x 256 grid over [0, 1)^2.
double uvOverlap(const Model& m);

// What writeGlb writes of the fibres (visibility.cpp). cullHidden: per fibre vertex v, 1 if the segment
// (v, v + 1) of its fiber can be seen from the front of a flat piece (under the layers drawn after it,
// the preview's painter's order, T >= 1/255 somewhere within its footprint and a parallax margin), else
// 0; empty (all seen) for a sculpture. simplifyStrands: of the seen segments' runs, the vertices a line
// within `tolerance` output pixels (and tolerance x 4/255 of colour) of each run needs; empty: everything.
struct GlbSelection {
    static constexpr uint8_t kWritten = 1, kJoined = 2;  // kJoined: a segment to the fiber's next written vertex
    BigArray<uint8_t> flags;            // per fibre vertex
    BigArray<uint32_t> fiberVertices;   // per fiber: its written vertices
    bool all() const { return flags.empty(); }
};
// margin: the parallax held, output pixels. The dense layers lie one output pixel apart
// (FiberSettings::layerSpacing), so a cover k layers up moves by k tan(angle) pixels against what it
// hides in a view at that angle from the front: 1 holds 45 degrees for the next layer's cover.
inline constexpr float kParallaxMargin = 1.0f;
BigArray<uint8_t> cullHidden(const FiberSet& fibers, const LitFibers& lit, float margin = kParallaxMargin);
GlbSelection simplifyStrands(const FiberSet& fibers, const LitFibers& lit, const BigArray<uint8_t>& seen, float tolerance,
                             float maxTranslucentScale = 1.0f);
// What writeGlb is given for a flat piece or a sculpture (visibility.cpp): the selection above, and for a
// flat piece whose bottom layers are all opaque (the picture style's dense base) those layers drawn once,
// as three.js draws lines (one pixel wide, aliased, in file order), into a texture over the frame at the
// output raster, written as one quad under the strands (`base`, a core mesh; no positions: none) and left
// out of the strands. A client that draws the strands as lines sees the same front picture from far
// fewer primitives; what it loses is the base's relief seen from off the front.
struct GlbPlan {
    GlbSelection sel;
    Model base;
    size_t baseLayers = 0;   // the bottom layers the base holds
};
GlbPlan planGlb(const FiberSet& fibers, const LitFibers& lit, const Framing& frame, const ExportSettings& s);
// One quad over [lo, hi] of the image plane at height z, facing +Z, UV (0, 0) at its top-left (as glTF
// has it), its one material named as its texture and textured by it: a flat piece's base quad (planGlb)
// and a tileset's parent level (merge.cpp).
Model texturedQuad(glm::vec2 lo, glm::vec2 hi, float z, Texture texture);

// Exporters (exporters/): each writes `path` directly; the caller hands them a temporary path.
struct GlbStats {
    size_t bytes = 0, vertices = 0, indices = 0, primitives = 0;  // the fibres'
    size_t segments = 0, layers = 0;    // lines' segments / ribbons' quads as written, and layers written
    struct { size_t vertices = 0, triangles = 0, primitives = 0; } core;  // a sculpture's core mesh
    // --geometry shells: the textures as written.
    struct {
        size_t textures = 0, width = 0, height = 0, imageBytes = 0;
        double gpuBytes = 0.0;   // RGBA8 with a full mip chain: what a client uploads
        std::vector<std::array<uint32_t, 2>> layers;  // per texture: [first, end) layers
        std::vector<float> heights;                   // per texture: metres
    } shells;
};
// The most a .glb written with --compress none can hold for this many fibre vertices, fibers and layers (its
// JSON and padding included, 32-bit indices throughout): what checkMemory holds against kGlbLimit.
double uncompressedGlbBytes(double vertices, double fibers, int layers, const ExportSettings& s);
inline constexpr double kGlbLimit = 4294967295.0;  // a GLB's length fields are 32 bits: 4 GiB - 1
// core: a sculpture's model, written as an opaque "core" mesh under the fibres.
// Each writer writes out through openOutput (its descriptor, or its path made without following a link).
// sel: the vertices and segments written (null or all(): every one).
GlbStats writeGlb(const OutputPath& out, const FiberSet& fibers, const LitFibers& lit,
                  const ExportSettings& s, const std::string& sourceName, const Model* core = nullptr,
                  const GlbSelection* sel = nullptr);
// The shells as a .glb: one quad per shell (a sculpture: one offset surface), textured (sRGB PNG),
// alpha-blended, unlit with a lit fallback, bottom to top in node order, over an opaque base quad (a
// sculpture: its core, lit as writeGlb's). exporters/shells.cpp.
GlbStats writeShellsGlb(const OutputPath& out, const ShellSet& shells, const std::string& sourceName,
                        const Model* core = nullptr, const LitFibers* lit = nullptr);
// own: a tile's (tiles.cpp), the world x, y box whose cells it writes (a cell by its centre); null: all.
struct CellBox { glm::vec2 lo{-INFINITY}, hi{INFINITY}; };
void writeVdb(const OutputPath& out, const ShadowGrid& grid, const FiberSet& fibers, const Settings& s,
              const CellBox* own = nullptr);
// The tiles' .vdb files as one (merge.cpp's): every voxel each holds, the density on the whole piece's scale.
void mergeVdb(const OutputPath& out, const std::vector<std::string>& tiles, int64_t strands);
// The strands as a text USD layer (exporters/usd.cpp): a linear BasisCurves per layer (what sel writes of
// it, as the .glb's lines: a curve per run of joined written vertices), under an Xform with Unreal's
// GroomAPI applied; core as a Mesh whose textures are the files textureFiles names (per Model::textures,
// beside the .usda); vdbFile (beside it; empty: none) as a Volume's OpenVDBAsset fields. Metres, +Y up.
struct UsdStats { size_t bytes = 0, curves = 0, points = 0, segments = 0, layers = 0; float width = 0.0f; };
UsdStats writeUsd(const OutputPath& out, const FiberSet& fibers, const LitFibers& lit, const ExportSettings& s,
                  const std::string& sourceName, const Model* core, const GlbSelection* sel,
                  const std::vector<std::string>& textureFiles, const std::string& vdbFile);
void writeNanoVdb(const OutputPath& out, const OutputPath& vdb);  // the .vdb written to vdb, read back, converted
void writeImage(const OutputPath& out, const Picture& pic);       // png: sRGB 8-bit; exr: linear half
std::string encodePng(const Picture& pic);                       // the same PNG, in memory
std::string encodeDataPng(const Picture& pic);                   // RGB 8-bit, values as they are (no sRGB): a normal map
// A model as a .glb (tinygltf): felt-sample's test models.
void writeModel(const std::string& path, const Model& m);

// ---------------------------------------------------------------------------------------------
// The whole run.

// Bytes a run will need at its peak, every stage included, from the input's size alone: checked before
// any heavy work against --max-memory.
struct MemoryEstimate {
    double total = 0.0, shadowGrid = 0.0;
    double vertices = 0.0;               // at most, if every root grows every strand
    double glbBytes = 0.0;               // --compress none: the .glb's size at most (uncompressedGlbBytes)
    // What is resident at each stage's peak (total is the largest): what the stage holds of the earlier
    // stages' data, and its own working memory. vdb, glb and preview are their outputs' entries of
    // `outputs`, by name.
    struct { double read = 0, surface = 0, fibers = 0, shadow = 0, vdb = 0, lighting = 0, glb = 0, preview = 0; } phases;
    // Per output with a memory term (OutputKind::memory), in the table's order: what is resident while it
    // is written (what the run holds after its stage, and its writer's own memory when it is wanted).
    std::vector<std::pair<std::string, double>> outputs;
};
MemoryEstimate estimateMemory(int width, int height, const Settings& s);   // an image of this size
MemoryEstimate estimateMemory(const Model& m, const Settings& s);          // a sculpture of this model
// Throws Error(Input) naming the input when the estimate passes --max-memory or 32-bit vertex indices, or
// an uncompressed .glb would pass the 4 GiB a GLB can hold.
void checkMemory(const ImageInfo& info, const Settings& s);
void checkMemory(const Model& m, const Settings& s);
// The limit checkMemory holds to, GiB: --max-memory, or when it is 0 kMemoryShare of this machine's
// physical memory (or of its cgroup's memory.max, when that is less).
inline constexpr double kMemoryShare = 0.75;
double memoryLimitGiB(const Settings& s);
// Throws Error(Input) when a model's size in its own units leaves no felt that 32-bit floats can hold (its
// pitch, modelPitch, outside 1e-7..1e7, or its box more than 1e6 pitches across: a vertex there would
// move by more than a sixteenth of a fibre's width), or the .vdb's cells below what OpenVDB takes.
void checkGeometry(const Model& m, const Settings& s);
// Throws Error(Usage) when the settings on this image's size would fail only at the end: a .vdb whose
// shadow-grid cells are below what OpenVDB's transforms take.
void checkGeometry(const ImageInfo& info, const Settings& s);

struct OutputFile { std::string kind, path; size_t bytes = 0; };
struct StageTime { std::string name; double seconds = 0.0; };

struct RunReport {
    ImageInfo input;
    bool sculpture = false;
    struct { size_t triangles = 0, vertices = 0, textures = 0; double area = 0.0; } model;  // a sculpture's
    double rootPitch = 0.0;                    // a sculpture's: metres between a layer's roots
    std::string density;                       // a sculpture's: what chose its roots per layer, and why
    double memoryEstimate = 0.0, memoryLimit = 0.0;  // bytes: the up-front estimate of the peak, and the limit held to
    size_t roots = 0, strands = 0, vertices = 0, segments = 0, candidates = 0;
    int undirectedLayers = 0, directedLayers = 0, uprightLayers = 0;
    int grownLayers = 0;  // layers that hold strands (a mask, alpha or a layers map can leave some empty)
    std::vector<MapSpec> maps;                 // the maps used, their ranges resolved
    std::vector<float> layerOpacity;           // each layer's strand alpha, bottom first
    std::vector<glm::vec3> palette;            // the wool palette (empty: none)
    std::vector<size_t> paletteCount;          // strands of each colour
    glm::ivec2 outputSize{0}, outputOrigin{0}; // the preview raster over what grew, and its top-left pixel
    glm::vec3 viewLo{0.0f}, viewHi{0.0f};      // the world box the preview fits to its raster (Framing)
    glm::vec2 view{0.0f};                      // the preview's azimuth, elevation
    std::vector<std::string> warnings;
    glm::ivec3 gridDims{0};
    GlbStats glb;
    UsdStats usd;
    std::vector<StageTime> seconds;
    std::vector<OutputFile> files;
};

// What the caller (the CLI) hears of a run while it happens: a stage starts, a stage ends.
struct RunHooks {
    std::function<void(const char* stage)> started;
    std::function<void(const StageTime&)> finished;
    std::function<void(const std::string&)> warning;   // one line, never stops the run
    std::function<void(const std::string&)> note;      // one line of what the run chose (--verbose prints it)
};

// runFelt(s) = prepare, grow, shade, emit(Shadow), light, emit(Lighting), tally, emit(Report), commit:
// each phase below reads what the ones before it left in the RunState. Image or model is prepare's
// question (it builds one Surface); later phases hand a sculpture's core on (RunState::core), and light
// picks its framing and keeps its roots for its shells. Throws Error.
RunReport runFelt(const Settings& s, const RunHooks& hooks = {});

// After which phase an output can be written: its data is complete there (and may be freed after it).
// Shadow: the fibers and the whole shadow grid (its density is freed next). Lighting: the fibers (their
// roots only for a sculpture's shells), the baked light, the framing. Report: the report's counts and
// the list of every file written before (tally).
enum class Stage : uint8_t { Shadow, Lighting, Report };

struct PiecePlan;
// The run as it passes the phases: the input, its surface, and what each phase made.
struct RunState {
    RunState(const Settings& given, const RunHooks& hooks);
    const Settings& given;       // as the caller gave them (the report echoes these)
    Settings s;                  // resolved for the input (a model's view, the palette's response)
    const RunHooks& hooks;
    RunReport report;
    bool sculpture = false;      // the input is a model
    std::string stem;            // the outputs' names: <outDir>/<stem>.<extension>
    double decodeLimit = 0.0;    // bytes a mask, a map or a texture may take decoded (--max-memory)
    Image image;                 // an image's pixels, and its mask (empty: none)
    std::vector<float> mask;
    Model model;                 // a model's (and the sculpture's core)
    std::unique_ptr<ImagePlane> plane;  // the surface: an image's plane, or a model's mesh
    std::unique_ptr<MeshSurface> mesh;
    FiberSet fibers;
    ShadowGrid grid;
    LitFibers lit;
    Framing frame;               // the preview's, and the shells' of an image
    // What the .glb's lines wrote of the strands (planGlb), kept by its write for the .usda's, which
    // holds the same strands, when that is wanted (it is written next, and frees it).
    std::unique_ptr<GlbPlan> glbPlan;
    OutputSet out;
    std::vector<std::pair<std::string, OutputPath>> written;  // per output kind written: its temporary
    std::chrono::steady_clock::time_point t0;
    // A tile of a piece (tiles.cpp; null: the whole input): the plan every tile reads, and this tile's.
    const PiecePlan* piece = nullptr;
    int tile = -1;
    size_t ownStrands = 0;       // strands whose root is this tile's
    const Surface& surface() const;
    const Model* core() const { return sculpture ? &model : nullptr; }
    const OutputPath* writtenAs(const std::string& kind) const;
};

// ---------------------------------------------------------------------------------------------
// Tiles (tiles.cpp, docs/tiles.md): a flat piece cut into --tiles NxM, each tile its own run. A tile grows
// its own roots' strands and a halo's around them (the strands whose shadow or preview pixels reach into
// it), with every statistic of the whole picture taken from the plan, so its strands are the whole run's
// strands (keyed by Surface::rootKey); its .glb holds its own strands, its preview its own pixels, its
// .vdb its own cells.
struct PiecePlan {
    std::string input;                  // the input's file name, for messages
    uint64_t inputHash = 0, optionsHash = 0;
    int width = 0, height = 0;          // the whole input
    glm::ivec2 tiles{0};                // columns, rows
    int halo = 0;                       // input pixels a tile grows around its own
    float pitchIn = 0.0f;               // metres per input pixel (ImagePlane::pitchIn)
    float edgeGain = 1.0f;              // ImagePlane::edgeGain of the whole picture
    std::vector<glm::vec3> palette;     // the whole picture's wools (woolPalette)
    PieceBounds bounds;                 // the whole piece's fibres (the shadow lattice's, the framing's)
    Framing frame;                      // the whole preview's
    size_t strands = 0;                 // the whole piece's
    int count() const { return tiles.x * tiles.y; }
    glm::ivec4 tile(int k) const;       // tile k's own pixels: x, y, width, height
    glm::ivec4 window(int k) const;     // with its halo, inside the image
    std::string id() const;             // the input's and options' hashes, as the tiles' files carry them
};
// The plan's file in a tiled run's folder, and tile k's folder.
std::string planPath(const std::string& dir);
std::string tileDir(const std::string& dir, int k);
// The plan of s.input cut into s.tiles.grid: reads the input, grows every tile's own strands once (their
// bounds and framing) and keeps none. Throws Error(Usage) when the counts do not divide the input sensibly.
PiecePlan makePlan(const Settings& s, const RunHooks& hooks = {});
void writePlan(const std::string& path, const PiecePlan& plan);
// Throws Error(Input) naming the file when it is not a plan, or is one of another input or other options
// than s's (the hashes), or of another tile count.
PiecePlan readPlan(const std::string& path, const Settings& s);
uint64_t optionsHash(const Settings& s);  // every setting of the felt (not the run's: threads, outputs, tiles)
uint64_t fileHash(const std::string& path);
// Tile k of the plan, written into tileDir(s.outDir, k): its .glb, .vdb, preview, report and <stem>.tile.json.
RunReport runTile(const Settings& s, const PiecePlan& plan, int k, const RunHooks& hooks = {});
// felt INPUT --tiles NxM [--tile K | --plan-only]: the plan (written, or read for --tile), then the tiles asked.
RunReport runTiles(const Settings& s, const RunHooks& hooks = {});
// felt --merge DIR: the tiles of DIR's plan into one .vdb, one preview and a 3D Tiles tileset.json (merge.cpp).
// Throws Error(Input) naming the tile that is missing, half-written or of another plan.
RunReport mergeTiles(const Settings& s, const RunHooks& hooks = {});
PiecePlan readPlanForMerge(const std::string& path);   // the plan as it is (the merge has no input to check)
std::string tileRecord(const RunState& run);           // <stem>.tile.json: the tile's plan id, pixels, strands

// The phases, in runFelt's order.
void prepare(RunState& run);  // validate; read the input and check it (memory, geometry, outputs); build its surface
void grow(RunState& run);     // the strand plan and the fibers (Section 3, Eq. 2-4)
void shade(RunState& run);    // the shadow grid (Eq. 1)
void light(RunState& run);    // the grid's density freed, the lighting baked (Eq. 5), the grid freed, the framing
void tally(RunState& run);    // the report's counts, and every file written so far
void emit(RunState& run, Stage after);  // each wanted output of that stage, in outputKinds()' order, timed
// Every phase in order on a set-up RunState, each stage's outputs written after it, then the commit: a
// whole run (runFelt) or one tile's (runTile, which sets the RunState's piece and tile first).
RunReport runPhases(RunState& run);

// What a run will grow, counted before it grows (estimateMemory): what an output's memory term reads.
struct RunSize {
    double vertices = 0.0, strands = 0.0;  // at most, if every root grows every strand
    double cells = 0.0;                    // the shadow grid's
    int layers = 0;
    double coreVertices = 0.0, coreTriangles = 0.0;  // a sculpture's core (0: an image)
    double previewPixels = 0.0;
    double area = 0.0;                     // a model's surface area (0: an image)
};

// The outputs, one row each (outputs.cpp): the overwrite check, the writes, the report's file kinds and
// the memory estimate all read this table. To add an output (as the .usda was):
//   1. its writer in a new file of exporters/ (`UsdStats writeUsd(const OutputPath&, ...)`), declared above
//      with the others, the file added to felt_core's sources in CMakeLists.txt;
//   2. one row in outputs.cpp's outputKinds(): its kind, extension, when it is wanted (an ExportSettings
//      flag, its option in settings.cpp's table, and in validate() what it cannot go with), the Stage after
//      which its data is complete, a write function (in outputs.cpp) that picks what the writer needs from
//      the RunState and calls it (and may fill run.report, which report.cpp prints), and its writer's
//      working memory (or null); its place in the table orders the writes within a stage (and the
//      overwrite check).
// Nothing else changes: it is checked against overwriting, written to a temporary, listed in the report
// under its kind, renamed with the rest, counted in the memory estimate, its time reported under `stage`.
// Files an output writes beside it (the .usda's textures) its write function makes itself, each through
// run.out.write and listed in run.written as it is made, and checks their names (the table checks only
// its own).
struct OutputKind {
    const char* kind;            // the report's file kind
    const char* extensions;      // the extensions it takes, space-separated; the first unless `extension` picks
    std::string (*extension)(const Settings&);  // null: the first of `extensions`
    bool (*wanted)(const Settings&);
    Stage after;
    const char* stage;           // its time's name in the report and the hooks; null: not timed
    // Writes the file at path (an OutputSet temporary), reading the RunState; may fill run.report.
    void (*write)(const OutputPath& path, RunState& run);
    // Bytes its writer takes at its peak beyond what the run holds after `after` (the estimate adds
    // that); null: none counted. Counted only when it is wanted.
    double (*memory)(const RunSize& x, const Settings& s);
};
const std::vector<OutputKind>& outputKinds();
std::string extensionOf(const OutputKind& o, const Settings& s);

std::string reportJson(const Settings& s, const RunReport& r);

}  // namespace felt
