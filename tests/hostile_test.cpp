// Hostile and broken inputs (issue 26): files cut short, headers that declare more than their files
// hold, numbers past what their use can take. Each ends with one Error(Input) or Error(Usage) (exit 3
// or 2, one line), or with a correct result, within a few seconds: never a crash, a hang, an allocation
// the header asked for, or undefined behaviour (the sanitized build, FELT_SANITIZE, runs these too).
#include "cli.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

void writeBytes(const std::string& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
}

void expectOneErrorLine(const std::string& err) {
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

size_t filesIn(const std::string& dir) {
    size_t n = 0;
    for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++n;
    return n;
}

double secondsOf(const std::function<void()>& f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A quad of two triangles with normals and UVs: small, so a sweep can cut it at every byte.
Model quad() {
    Model m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    m.normals.assign(4, glm::vec3(0, 0, 1));
    m.uvs = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
    return m;
}

// readModel on every cut of a file: a Model or an Error(Input) with one line, each within a few seconds.
// Returns how many cuts read as a model; *full receives the whole file's triangle count.
struct Sweep { size_t cuts = 0, read = 0, refused = 0, wrongTriangles = 0; double slowest = 0.0; };
Sweep sweep(const TempDir& d, const std::string& name, const std::string& whole, size_t stride, size_t fullTriangles) {
    Sweep r;
    for (size_t n = 0; n < whole.size(); n += (n + 64 >= whole.size() ? 1 : stride)) {
        writeBytes(d.file(name), whole.substr(0, n));
        ++r.cuts;
        r.slowest = std::max(r.slowest, secondsOf([&] {
            try {
                const Model m = readModel(d.file(name));
                ++r.read;
                r.wrongTriangles += m.triangles.size() > fullTriangles;
            } catch (const Error& e) {
                ++r.refused;
                EXPECT_EQ(e.phase, Phase::Input) << name << " cut at " << n << ": " << e.what();
                EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << name << " cut at " << n << ": " << e.what();
            }
        }));
    }
    return r;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// PLY: Assimp's reader trusts its header (checkPly, model_assimp.cpp, checks it first).

TEST(Hostile, PlyCutAtEveryByteIsRefusedOrReadWhole) {
    TempDir d;
    const Model q = quad();
    for (const char* format : {"ply", "ply-le", "ply-be"}) {
        const std::string whole = samples::modelFile(q, format);
        writeBytes(d.file("whole.ply"), whole);
        const Model full = readModel(d.file("whole.ply"));
        ASSERT_EQ(full.triangles.size(), 2u) << format;
        ASSERT_EQ(full.uvs.size(), 4u) << format;
        EXPECT_NEAR(full.area, 1.0, 1e-6) << format;
        const Sweep s = sweep(d, "cut.ply", whole, 1, 2);
        EXPECT_EQ(s.cuts, whole.size()) << format;
        EXPECT_EQ(s.wrongTriangles, 0u) << format;
        EXPECT_LT(s.slowest, 3.0) << format;
        // Binary: the header's counts give the exact size, so every cut is refused. ASCII: a cut can end
        // only after the last face's last index (the trailing newline) and still be whole.
        if (std::string(format) != "ply") EXPECT_EQ(s.read, 0u) << format;
        else EXPECT_LE(s.read, 1u) << format;
    }
}

TEST(Hostile, PlyHeadersThatLieAreOneLine) {
    TempDir d;
    const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex ";
    const std::string props = "\nproperty float x\nproperty float y\nproperty float z\n";
    struct Case { std::string text, mention; };
    const Case cases[] = {
        // A count no file holds: refused by one multiplication, no loop over it.
        {head + "18446744073709551615" + props + "end_header\n", "a cut file"},
        {head + "99999999999999999999999" + props + "end_header\n", "bad count"},
        {head + "-3" + props + "end_header\n", "bad count"},
        {head + "3" + props + "element face 1000000000\nproperty list uchar int vertex_indices\nend_header\n" + std::string(36, '\0'), "'face' 0 of"},
        {head + "1\nproperty list int int x\nend_header\n\xff\xff\xff\xff", "negative list count"},
        {head + "1\nproperty list float int x\nend_header\n", "not an integer type"},
        {head + "1\nproperty quad x\nend_header\n", "not a PLY type"},
        {head + "5\nend_header\n", "without properties"},
        {"ply\nformat binary_middle_endian 1.0\nend_header\n", "binary_middle_endian"},
        {"ply\nformat ascii 1.0\nelement vertex 3" + props, "no end_header"},
        {"ply\nformat ascii 1.0\nelement vertex 2" + props + "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 1 1\n9999999999 0 1\n", "'face' 0 of"},
        {"ply\nformat ascii 1.0\nelement vertex 2" + props + "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 1 1\n-3 0 1\n", "list count"},
        // A NUL inside ASCII data put Assimp's reader out of step (felt_fuzz model --seed 2).
        {"ply\nformat ascii 1.0\nelement vertex 3" + props + "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0." +
             std::string(1, '\0') + "5 0\n1 1 0\n3 0 1 2\n", "not text"},
        // Assimp takes any first line beginning "ply" in either case: so does the check, for a .ply file.
        {"PLYx\nformat ascii 1.0\nelement vertex 3" + props + "end_header\n0 0 0\n", "unknown line"},
    };
    for (const Case& c : cases) {
        writeBytes(d.file("bad.ply"), c.text);
        try {
            readModel(d.file("bad.ply"));
            ADD_FAILURE() << c.text << ": no error";
        } catch (const Error& e) {
            EXPECT_EQ(e.phase, Phase::Input);
            EXPECT_NE(std::string(e.what()).find(c.mention), std::string::npos) << e.what();
            EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
        }
    }
    // PLY content under another model's name is checked too (Assimp picks its reader by content).
    writeBytes(d.file("disguised.stl"), head + "1000000" + props + "end_header\n");
    EXPECT_THROW(readModel(d.file("disguised.stl")), Error);
}

TEST(Hostile, CutPlyThroughTheToolIsExit3InSeconds) {
    TempDir d;
    fs::create_directory(d.file("out"));
    const Model m = samples::modelByName("sphere", 8);
    for (const char* format : {"ply", "ply-le", "ply-be"}) {
        const std::string whole = samples::modelFile(m, format);
        for (double share : {0.3, 0.97}) {
            writeBytes(d.file("cut.ply"), whole.substr(0, size_t(share * double(whole.size()))));
            std::string err;
            int rc = 0;
            const double t = secondsOf([&] { rc = runTool(d.file("cut.ply") + " -o " + d.file("out") + " --max-memory 4", &err); });
            EXPECT_EQ(rc, 3) << format << " " << share << ": " << err;
            expectOneErrorLine(err);
            EXPECT_LT(t, 20.0) << format << " " << share;  // the tool's start-up included (slow under the sanitizers)
            EXPECT_EQ(filesIn(d.file("out")), 0u);
        }
    }
}

TEST(Hostile, CutObjStlDaeEndCleanly) {
    // The other Assimp formats had no crash in issue 26's sweep: this keeps it so (every cut in the last
    // 64 bytes, every 7th before them), and their whole files read as the model they hold.
    TempDir d;
    const Model q = quad();
    struct Format { const char* format; const char* ext; };
    for (const Format f : {Format{"obj", "obj"}, Format{"stl", "stl"}, Format{"stl-binary", "stl"}, Format{"dae", "dae"}}) {
        const std::string whole = samples::modelFile(q, f.format), name = std::string("cut.") + f.ext;
        writeBytes(d.file(name), whole);
        const Model full = readModel(d.file(name));
        EXPECT_EQ(full.triangles.size(), 2u) << f.format;
        EXPECT_NEAR(full.area, 1.0, 1e-6) << f.format;
        const Sweep s = sweep(d, name, whole, 7, 2);
        EXPECT_GT(s.refused, 0u) << f.format;
        EXPECT_EQ(s.wrongTriangles, 0u) << f.format;
        EXPECT_LT(s.slowest, 3.0) << f.format;
    }
}

// Assimp 5.2's MTL reader dereferenced its null current material on a texture statement before the
// first newmtl (felt_fuzz model, tests/fuzz/regressions/model/obj-assimp-segv.b64): such a material file
// is refused before Assimp reads it (GuardedIO's MTL check, model_assimp.cpp), and a well-formed one
// with comments, blank lines, CRLF and indented lines before its newmtl still reads.
TEST(Hostile, MtlStatementsBeforeTheFirstNewmtlAreRefusedNotCrashed) {
    TempDir d;
    fs::create_directory(d.file("out"));
    const std::string obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                            "usemtl cube\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
    writeBytes(d.file("m.obj"), obj);
    const std::string nul("\0", 1);
    for (const std::string& mtl : {std::string("map_Kd t.png\n\nnewmtl cube\n"), std::string("map_dg\n\n"),
                                   std::string("# a comment") + nul + "map_Kd t.png\nnewmtl cube\n",
                                   std::string("  bump -bm 2 t.png\r\nnewmtl cube\n"), std::string("norm t.png\n"),
                                   std::string("Kd 1 0 0\nmap_Kd t.png\nnewmtl cube\n")}) {
        writeBytes(d.file("m.mtl"), mtl);
        std::string err;
        const int rc = runTool(d.file("m.obj") + " -o " + d.file("out") + " --max-memory 4", &err);
        EXPECT_EQ(rc, 3) << mtl << ": " << err;
        expectOneErrorLine(err);
        EXPECT_NE(err.find("before its first newmtl"), std::string::npos) << err;
        EXPECT_EQ(filesIn(d.file("out")), 0u);
    }
    writeBytes(d.file("m.mtl"), "# made by hand\r\n\r\n   # indented\n\tnewmtl cube\nKd 0.2 0.4 0.8\n");
    const Model m = readModel(d.file("m.obj"));
    EXPECT_EQ(m.triangles.size(), 2u);
    ASSERT_FALSE(m.materials.empty());
    const glm::vec4 c = m.materials[m.triangleMaterial[0]].baseColor;  // the newmtl's Kd reached the model
    EXPECT_GT(c.b, c.g);
    EXPECT_GT(c.g, c.r);
}

// ---------------------------------------------------------------------------------------------
// Sizes declared in image headers, checked before decoding (checkDecodedSize, image.cpp).

TEST(Hostile, DecodedSizeIsCheckedAgainstTheFileAndTheLimit) {
    const ImageInfo big{16000, 16000, 3, "png"};
    EXPECT_DOUBLE_EQ(decodedBytes(big), 16000.0 * 16000.0 * (3 * 4 + 16));
    // A header of 16000 x 16000 in 200 bytes: no encoding packs that; refused whatever the limit.
    EXPECT_THROW(checkDecodedSize(big, 200, kNoLimit, "t.png"), Error);
    // The same pixels in 10 MB are plausible (26 pixels a byte): only the limit refuses them.
    EXPECT_NO_THROW(checkDecodedSize(big, 1e7, kNoLimit, "t.png"));
    try {
        checkDecodedSize(big, 1e7, 1073741824.0, "t.png");
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Input);
        EXPECT_NE(std::string(e.what()).find("--max-memory"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("16000x16000"), std::string::npos) << e.what();
    }
    // Small images are never refused for their size on disk (their readers say what is wrong, cheaply).
    EXPECT_NO_THROW(checkDecodedSize({2000, 2000, 4, "png"}, 10, kNoLimit, "s.png"));
}

TEST(Hostile, HugeMaskMapAndTextureHeadersAreExit3InSeconds) {
    TempDir d;
    fs::create_directory(d.file("out"));
    writePng(d.file("in.png"), photoLike(8, 8));
    auto forged = [&](const std::string& name, uint32_t w, uint32_t h) {
        writePng(d.file(name), flatImage(4, 4, glm::vec3(0.5f)));
        setPngSize(d.file(name), w, h);
    };
    forged("mask.png", 12000, 12000);
    forged("map.png", 12000, 12000);
    forged("tex.png", 16000, 16000);
    Model cube = samples::cube(0.1f, flatImage(4, 4, glm::vec3(0.5f)));
    cube.textures[0].bytes = readFile(d.file("tex.png"));
    cube.textures[0].mimeType = "image/png";
    writeModel(d.file("cube.glb"), cube);
    struct Case { std::string args, mention; };
    const Case cases[] = {
        {d.file("in.png") + " --mask " + d.file("mask.png"), "12000x12000"},
        {d.file("in.png") + " --map density=" + d.file("map.png"), "12000x12000"},
        {d.file("cube.glb"), "16000x16000"},
    };
    for (const Case& c : cases) {
        std::string err;
        int rc = 0;
        const double t = secondsOf([&] { rc = runTool(c.args + " -o " + d.file("out"), &err); });
        EXPECT_EQ(rc, 3) << c.args << ": " << err;
        expectOneErrorLine(err);
        EXPECT_NE(err.find(c.mention), std::string::npos) << err;
        EXPECT_LT(t, 20.0) << c.args;  // minutes and gigabytes before
        EXPECT_EQ(filesIn(d.file("out")), 0u) << c.args;
    }
}

TEST(Hostile, MaskAndTextureDecodesAreHeldToMaxMemory) {
    // Real files, plausible for their bytes (a flat PNG compresses well), whose decode alone (a 3000 x 3000
    // mask: 252 MB or more) passes a --max-memory (0.2 GiB) the rest of the run fits in (about 0.1 GiB).
    TempDir d;
    fs::create_directory(d.file("out"));
    writePng(d.file("in.png"), photoLike(8, 8));
    writePng(d.file("mask.png"), flatImage(3000, 3000, glm::vec3(1.0f)));
    std::string err;
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " --max-memory 0.2 --no-vdb", &err), 0) << err;
    fs::remove_all(d.file("out"));
    fs::create_directory(d.file("out"));
    EXPECT_EQ(runTool(d.file("in.png") + " -o " + d.file("out") + " --max-memory 0.2 --no-vdb --mask " + d.file("mask.png"), &err), 3) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("--max-memory"), std::string::npos) << err;
    EXPECT_NE(err.find("mask.png"), std::string::npos) << err;
    // A texture: refused inside readModel, before its pixels are decoded.
    Model cube = samples::cube(0.1f, flatImage(1500, 1500, glm::vec3(0.5f)));
    writeModel(d.file("cube.glb"), cube);
    try {
        readModel(d.file("cube.glb"), "", 0.04 * 1073741824.0);
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Input);
        EXPECT_NE(std::string(e.what()).find("1500x1500"), std::string::npos) << e.what();
    }
    EXPECT_EQ(readModel(d.file("cube.glb")).textures.at(0).image.width, 1500);
}

// ---------------------------------------------------------------------------------------------
// Numbers past what their use takes.

TEST(Hostile, MapRangeAndBackgroundThatCannotBeUsedAreUsageErrors) {
    auto err = [](std::vector<std::string> a) {
        a.insert(a.begin(), "felt");
        std::vector<char*> argv;
        for (std::string& x : a) argv.push_back(x.data());
        bool h = false, v = false;
        try {
            const Settings s = parseArgs(int(argv.size()), argv.data(), h, v);
            return validate(s);
        } catch (const Error& e) {
            EXPECT_EQ(e.phase, Phase::Usage);
            return std::string(e.what());
        }
    };
    for (const char* range : {"nan:1", "0:nan", "inf:1", "-inf:0", "0:-nan"}) {
        const std::string m = err({"in.png", "--map", std::string("density=m.png:") + range});
        EXPECT_NE(m.find("--map density"), std::string::npos) << range << ": " << m;
        EXPECT_NE(m.find("not a finite number"), std::string::npos) << range << ": " << m;
        EXPECT_EQ(m.find("m.png"), std::string::npos) << range << ": " << m;  // not taken as a file name
    }
    // A file whose name only looks like a range is still a file.
    EXPECT_EQ(err({"in.png", "--map", "density=m:x:1.png"}), "");
    EXPECT_EQ(err({"in.png", "--map", "density=m.png:0:2"}), "");
    // The EXR preview's half floats end at 65504: past it the background would be infinity.
    EXPECT_NE(err({"in.png", "--background", "3e38,0,0"}).find("65504"), std::string::npos);
    EXPECT_NE(err({"in.png", "--background", "0,0,70000,1"}).find("--background"), std::string::npos);
    EXPECT_EQ(err({"in.png", "--background", "65504,1,0,1"}), "");
}

TEST(Hostile, NanAndHugeCoordinatesConvertToTexelsSafely) {
    // float -> int of NaN or past int's range is undefined (UBSan's float-cast-overflow): such a UV or
    // point looks up a texel of the texture (the wrap's, exactly, for a far integer coordinate).
    Image img = flatImage(4, 4, glm::vec3(0.0f));
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) img.at(x, y) = glm::vec4(float(x) / 4.0f, float(y) / 4.0f, 0.5f, 1.0f);
    for (Texture::Wrap w : {Texture::Repeat, Texture::Clamp, Texture::Mirror}) {
        Texture t;
        t.image = img;
        t.wrapU = t.wrapV = w;
        for (glm::vec2 uv : {glm::vec2(NAN, 0.3f), glm::vec2(0.3f, NAN), glm::vec2(INFINITY, -INFINITY), glm::vec2(1e30f, -1e30f),
                             glm::vec2(3e9f, 0.125f), glm::vec2(-3e9f, 1e10f)}) {
            const glm::vec4 c = sampleTexture(t, uv);
            for (int k = 0; k < 4; ++k) EXPECT_TRUE(std::isfinite(c[k])) << uv.x << "," << uv.y;
        }
        // x = 3e9 * 4 - 0.5 rounds to 1.2e10, a multiple of 8: texel 0 for Repeat and Mirror, the last for Clamp.
        EXPECT_EQ(sampleTexture(t, {3e9f, 0.125f}), w == Texture::Clamp ? img.at(3, 0) : img.at(0, 0));
    }
    // A model whose UVs are NaN and huge, with a texture: MeshSurface's mip lookups (mesh.cpp).
    Model m = samples::cube(0.1f, samples::checkerboard(16, 16, 4, glm::vec3(0.1f), glm::vec3(0.9f)));
    for (size_t v = 0; v < m.uvs.size(); ++v) m.uvs[v] = v % 3 == 0 ? glm::vec2(NAN) : v % 3 == 1 ? glm::vec2(1e30f, -3e9f) : m.uvs[v];
    Settings s = smallSettings();
    s.fibers.roots = 200;
    const MeshSurface surface(m, s.fibers, 1);
    const FiberSet f = growFibers(surface, planStrands(surface, s.fibers, 1), s.fibers, 1);
    EXPECT_GT(f.positions.size(), 0u);
    // The shadow grid's lookup of a NaN or far point: the lit border (T = 1), not int(NaN).
    const ShadowGrid g = buildShadowGrid(f, s.shadow, &m);
    for (glm::vec3 p : {glm::vec3(NAN), glm::vec3(1e30f, 0.0f, NAN), glm::vec3(-1e30f)}) {
        const float T = sampleTransmittance(g, p);
        EXPECT_TRUE(T >= 0.0f && T <= 1.0f) << T;
    }
}

// A GLB of another version (glTF 1.0's binary, version 1): one line naming the version and what felt
// reads, exit 3, nothing written; not "truncated".
TEST(Hostile, AGlbOfVersionOneSaysSoInOneLine) {
    TempDir d;
    fs::create_directory(d.file("out"));
    samples::writeModelAs(d.file("v2.glb"), samples::modelByName("cube", 4));
    std::ifstream in(d.file("v2.glb"), std::ios::binary);
    std::string glb((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GE(glb.size(), 12u);
    const uint32_t one = 1;
    std::memcpy(glb.data() + 4, &one, 4);
    writeBytes(d.file("v1.glb"), glb);
    std::string err;
    EXPECT_EQ(runTool(d.file("v1.glb") + " -o " + d.file("out") + " --max-memory 4", &err), 3) << err;
    expectOneErrorLine(err);
    EXPECT_NE(err.find("a GLB of version 1; felt reads glTF 2.0"), std::string::npos) << err;
    EXPECT_EQ(filesIn(d.file("out")), 0u);
}
