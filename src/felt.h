// felt: an image becomes a 3D felt object (O'Donovan and Mould, "Felt-Based Rendering", NPAR 2006).
//
// Read this file first: it is the whole architecture. The pipeline, in runFelt() (felt.cpp):
//
//   Image      img    = readImage(path)                    image.cpp     colours to linear
//   FiberSet   fibers = growFibers(img, s.fibers, seed)    fibers.cpp    Section 3, Eq. 2-4
//   ShadowGrid grid   = buildShadowGrid(fibers, s.shadow)  shadow.cpp    Eq. 1 (corrected), Bertails 2005
//   LitFibers  lit    = bakeLighting(fibers, grid, s.light) lighting.cpp Eq. 5
//   writeGlb / writeVdb / renderPreview + writeImage      exporters/, preview.cpp
//   writeReport                                           report.cpp    <stem>.json
//
// Data flows one way: each stage takes the previous stage's plain struct by const& and returns a new one.
//
// World frame, shared by every exporter: metres, right-handed, +Y up (as glTF expects). The image lies in
// the XY plane facing +Z, centred on the origin, top of the image at +Y; layers stack toward +Z.
#pragma once

#include <glm/glm.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace felt {

inline constexpr const char* kVersion = "0.1.0";

// ---------------------------------------------------------------------------------------------
// Errors. A user error is one line `felt: error: <what>` and an exit code per phase.
enum class Phase : int { Usage = 2, Input = 3, Output = 4, Internal = 5 };

struct Error : std::runtime_error {
    Phase phase;
    Error(Phase p, const std::string& what) : std::runtime_error(what), phase(p) {}
};

// ---------------------------------------------------------------------------------------------
// Settings: one sub-struct per stage; the defaults here are the defaults the help text prints.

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
    // Physical size of the piece's longer side, in metres (a felt piece about 0.3 m across).
    float size = 0.3f;
};

struct ShadowSettings {
    bool enabled = true;       // --no-shadow: T = 1 everywhere (paper, Fig. 14 comparison)
    // Direction toward the light (normalised on use): a raking light from the upper left front.
    glm::vec3 lightDir = {-0.5f, 0.6f, 0.6f};
    // Shadow grid cell, in output pixels. 3 (0.9 mm at the paper's size; the felt is ~33 px thick with its
    // outlying strands, ~18 cells along the light): the baked shading looks the same as with 2 on the
    // preview, for 1/3.4 of the cells (3.9 M instead of 11.7 M at the paper's size; on this kind of VM
    // the page faults of fresh grid memory cost as much as the splat).
    float voxelSize = 3.0f;
    // f of Eq. 1, in output pixels: the absorbing width of one strand. 0.07 output pixels (20 um at the
    // paper's 0.3 m / 1024 px, a fine wool fibre's diameter) leaves the bottom layer of the paper's
    // 12-layer felt at a mean T of about 0.45 under the default light (the top layer at about 0.9): a
    // visible self-shadow, not a black one.
    float densityScale = 0.07f;
    double maxMemoryGiB = 4.0; // refuse a grid larger than this up front
};

struct LightSettings {
    // phi_Ambient and phi_Diffuse of Eq. 5. They sum to 1, so a fully lit strand (T = 1) shows exactly
    // its source pixel's colour and nothing clips; a fully shadowed one keeps 30% of it.
    glm::vec3 ambient = {0.3f, 0.3f, 0.3f};
    glm::vec3 diffuse = {0.7f, 0.7f, 0.7f};
};

enum class Compression : int { Draco, Meshopt, None };
enum class Geometry : int { Lines, Ribbons };

struct ExportSettings {
    bool glb = true;
    bool vdb = true;
    Compression compress = Compression::Draco;
    Geometry geometry = Geometry::Lines;
    int positionBits = 14;       // Draco / meshopt position quantisation
    float ribbonWidth = 0.5f;    // ribbons: width in output pixels
    bool halfFloat = false;      // VDB grids stored as half floats
};

struct PreviewSettings {
    bool enabled = true;
    std::string format = "png";  // png (sRGB 8-bit) or exr (linear half)
    glm::vec4 background = {0.0f, 0.0f, 0.0f, 1.0f};  // linear RGBA; alpha 0 allowed
    float azimuth = 0.0f;        // degrees; 0,0 is the front view
    float elevation = 0.0f;
};

struct Settings {
    std::string input;
    std::string outDir = ".";
    uint64_t seed = 1;
    int threads = 0;             // 0: all cores
    bool verbose = false;
    bool quiet = false;
    double maxMemoryGiB = 16.0;  // refuse runs estimated above this up front
    FiberSettings fibers;
    ShadowSettings shadow;
    LightSettings light;
    ExportSettings exporter;
    PreviewSettings preview;
};

// Returns "" when the settings are usable, else what is wrong (names the option). No heavy work.
std::string validate(const Settings& s);

// ---------------------------------------------------------------------------------------------
// Core data.

// Storage for the big per-vertex arrays (hundreds of MB at the paper's size). Two things matter there:
// resize() must not zero-fill serially (elements are default-initialised, so the parallel stage that
// writes every element is also the one that first touches the pages), and large blocks ask for
// transparent huge pages (on this kind of VM a 4 KiB page fault costs more than the work per vertex).
// Only for arrays whose every element the producing stage writes.
void* bigAlloc(size_t bytes);
void bigFree(void* p);
template <class T> struct BigAllocator {
    using value_type = T;
    BigAllocator() = default;
    template <class U> BigAllocator(const BigAllocator<U>&) {}
    T* allocate(size_t n) { return static_cast<T*>(bigAlloc(n * sizeof(T))); }
    void deallocate(T* p, size_t) { bigFree(p); }
    template <class U> void construct(U* p) { ::new (static_cast<void*>(p)) U; }  // default-init
    template <class U, class... A> void construct(U* p, A&&... a) { ::new (static_cast<void*>(p)) U(std::forward<A>(a)...); }
    template <class U> bool operator==(const BigAllocator<U>&) const { return true; }
};
template <class T> using BigArray = std::vector<T, BigAllocator<T>>;

// Linear-light float RGBA, row-major, row 0 at the top of the picture.
struct Image {
    int width = 0, height = 0;
    std::vector<glm::vec4> pixels;
    const glm::vec4& at(int x, int y) const { return pixels[size_t(y) * width + x]; }
    glm::vec4& at(int x, int y) { return pixels[size_t(y) * width + x]; }
};

// All strands. Fiber i owns vertices [fiberStart[i], fiberStart[i+1]). Layers are stored bottom to top,
// so array order is the painter's order seen from the front; layer L owns fibers
// [layerStart[L], layerStart[L+1]).
struct FiberSet {
    BigArray<glm::vec3> positions;      // world, metres
    std::vector<uint32_t> fiberStart;   // size fibers + 1
    std::vector<glm::vec3> color;       // per fiber, linear RGB of the source pixel
    std::vector<uint16_t> layer;        // per fiber
    std::vector<uint32_t> layerStart;   // size layers + 1
    std::vector<uint8_t> layerDirected; // per layer: 1 for an Eq. 4 directed layer
    std::vector<glm::ivec2> sourcePixel;// per fiber: the input pixel it grew from
    float opacity = 0.1f;               // strand alpha
    float outputPitch = 0.0f;           // metres per output pixel
    int outputWidth = 0, outputHeight = 0;
    glm::vec3 boundsMin{0.0f}, boundsMax{0.0f};

    size_t fiberCount() const { return color.size(); }
    size_t vertexCount() const { return positions.size(); }
    size_t segmentCount() const { return positions.size() - color.size(); }
    size_t layerCount() const { return layerDirected.size(); }
};

// Light-aligned voxel grid (Bertails et al. 2005) on a regular lattice (i, j, K): K runs along the light's
// travel. world = origin + (i+0.5)*axisU*voxel + (j+0.5)*axisV*voxel + (K+0.5)*axisW*voxel is the centre
// of lattice cell (i, j, K); see worldFromIndex(). The felt is a thin slab seen obliquely, so a dense
// light-aligned box would be ~93% empty: each row j of light columns stores only the dims.z cells
// K = rowOffset[j] + k, k in [0, dims.z), that hold fibers (plus one empty cell at each end). Lattice cells
// before a row's window have T = 1, cells after it the value of its last cell; storage (i, j, k) is at
// index(i, j, k), k = 0 the stored slice nearest the light; the index formula is written once, below.
struct ShadowGrid {
    glm::ivec3 dims{0};
    glm::vec3 origin{0.0f};             // world position of the corner of lattice cell (0,0,0)
    glm::vec3 axisU{1, 0, 0}, axisV{0, 1, 0}, axisW{0, 0, 1}; // orthonormal, right-handed; axisW = -lightDir
    float voxel = 0.0f;                 // cell width ds, metres
    float densityScale = 1.0f;          // f of Eq. 1, metres (an absorbing fiber width)
    std::vector<int32_t> rowOffset;     // per row j: lattice K of storage k = 0
    std::vector<uint32_t> fiberOrder;   // fibers in the splat's order: bands of world y, index order within
    BigArray<float> density;            // fiber length per cell volume, 1/m^2
    BigArray<float> transmittance;      // T of Eq. 1 (corrected), at cell centres
    // Storage order: k (along the light) fastest, then i, then j. A light column is contiguous, so the
    // sweep of Eq. 1 runs down it, and a splat or lookup touches two cache lines per row, not four.
    size_t strideI() const { return size_t(dims.z); }
    size_t strideJ() const { return size_t(dims.z) * size_t(dims.x); }
    size_t index(int i, int j, int k) const { return index(strideI(), strideJ(), i, j, k); }
    // The same with the strides held by the caller (hot loops keep them in registers).
    static size_t index(size_t sI, size_t sJ, int i, int j, int k) { return size_t(k) + sI * size_t(i) + sJ * size_t(j); }
    glm::mat4 worldFromIndex() const;   // maps lattice point (i,j,K) to world (cell centre at i+0.5 ...)
};

// Eq. 5 baked per vertex: linear RGB; alpha is the strand opacity, one value for all (the paper's strand
// "transparency"). 12 bytes per vertex: at the paper's size this array is 104 MB, written once.
struct LitFibers {
    BigArray<glm::vec3> color;          // per vertex
    float opacity = 1.0f;               // alpha of every vertex
    glm::vec4 rgba(size_t v) const { return glm::vec4(color[v], opacity); }
};

// Float RGBA picture, linear, row 0 at the top.
using Picture = Image;

// ---------------------------------------------------------------------------------------------
// Stages.

struct ImageInfo { int width = 0, height = 0, channels = 0; std::string format; };
ImageInfo probeImage(const std::string& path);             // header only; throws Error(Input)
Image readImage(const std::string& path);                  // throws Error(Input)

// Bytes a run will need at its peak, estimated from the input size alone (refuse absurd runs up front).
double estimateMemoryBytes(int width, int height, const Settings& s);

FiberSet growFibers(const Image& img, const FiberSettings& s, uint64_t seed);
// Min and max corner over all vertices (growFibers stores them in boundsMin / boundsMax).
void positionBounds(const FiberSet& f, glm::vec3& lo, glm::vec3& hi);

// Lattice and windows from the fibers' bounds, then splatDensity (shadow.cpp) and sweepTransmittance.
ShadowGrid buildShadowGrid(const FiberSet& fibers, const ShadowSettings& s);
void sweepTransmittance(ShadowGrid& grid);
float sampleTransmittance(const ShadowGrid& grid, glm::vec3 world);            // trilinear

LitFibers bakeLighting(const FiberSet& fibers, const ShadowGrid& grid, const ShadowSettings& shadow,
                       const LightSettings& light);

Picture renderPreview(const FiberSet& fibers, const LitFibers& lit, const PreviewSettings& s);

// Exporters (exporters/): each writes `path` directly; the caller hands them a temporary path.
struct GlbStats { size_t bytes = 0; size_t vertices = 0; size_t indices = 0; size_t primitives = 0; };
GlbStats writeGlb(const std::string& path, const FiberSet& fibers, const LitFibers& lit,
                  const ExportSettings& s, const std::string& sourceName);
void writeVdb(const std::string& path, const ShadowGrid& grid, const FiberSet& fibers, const Settings& s);
void writeImage(const std::string& path, const Picture& pic);    // png: sRGB 8-bit; exr: linear half

// ---------------------------------------------------------------------------------------------
// The whole run.

struct OutputFile { std::string kind, path; size_t bytes = 0; };
struct StageTime { std::string name; double seconds = 0.0; };

struct RunReport {
    ImageInfo input;
    size_t strands = 0, vertices = 0, segments = 0;
    int undirectedLayers = 0, directedLayers = 0;
    glm::ivec3 gridDims{0};
    GlbStats glb;
    std::vector<StageTime> seconds;
    std::vector<OutputFile> files;
};

RunReport runFelt(const Settings& s);                      // throws Error
std::string reportJson(const Settings& s, const RunReport& r);

// ---------------------------------------------------------------------------------------------
// Utilities shared by the stages (util.cpp).

// Parallel loop over [begin, end) in chunks; the result must never depend on the schedule.
void parallelFor(size_t begin, size_t end, const std::function<void(size_t, size_t)>& body, size_t grain = 1024);
// Sets the worker count for the rest of the process (0: all cores).
void setThreadCount(int threads);

// Counter-based random stream: the same (seed, a, b) always gives the same numbers, on any thread.
struct Rng {
    uint64_t state;
    Rng(uint64_t seed, uint64_t a, uint64_t b);
    uint64_t next();
    float uniform();          // [0, 1)
    float uniformSigned();    // [-1, 1)
    float normal();           // N(0, 1)
    glm::vec2 normal2();      // two independent N(0, 1) for the price of one Box-Muller
};

// The element at position i of a pseudo-random permutation of [0, n) chosen by seed (Kensler 2013,
// as in pbrt-v4): a bijection, so i = 0..n-1 visit every element once.
uint32_t permutationElement(uint32_t i, uint32_t n, uint32_t seed);

float srgbToLinear(float v);
float linearToSrgb(float v);

// Outputs go to a temporary file beside the target; commit() renames all of them at once on success,
// the destructor removes whatever was not committed: a failed run leaves no half file.
class OutputSet {
public:
    explicit OutputSet(std::string dir);
    ~OutputSet();
    OutputSet(const OutputSet&) = delete;
    OutputSet& operator=(const OutputSet&) = delete;
    std::string add(const std::string& name);   // returns the temporary path to write
    void commit();                              // renames temp -> final; throws Error(Output)
    struct File { std::string temp, final; };
    const std::vector<File>& files() const { return files_; }
private:
    std::string dir_;
    std::vector<File> files_;
    bool committed_ = false;
};

// A progress line on stderr for long stages, only when stderr is a terminal and progress is on
// (setProgress, like setThreadCount, is process-wide: it is the CLI's concern, not a stage's).
void setProgress(bool enabled);
class Progress {
public:
    Progress(const char* what, size_t total);
    ~Progress();
    void add(size_t n);
private:
    const char* what_;
    size_t total_;
    std::atomic<size_t> done_{0};
    std::atomic<int> lastPercent_{-1};
    bool enabled_;
};

}  // namespace felt
