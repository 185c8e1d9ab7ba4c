// Reading images (src/image.cpp): whatever a file holds, the stages get finite linear colours, and every
// problem the reader meets is one line.
#include "test_util.h"

#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <cmath>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

// An RGBA float EXR of w x h, flat colour c, with a NaN, +Inf and -Inf scattered over its channels.
void writeBadExr(const std::string& path, int w, int h, glm::vec4 c) {
    std::vector<float> px(size_t(w) * h * 4);
    for (size_t p = 0; p < size_t(w) * h; ++p)
        for (int k = 0; k < 4; ++k) px[p * 4 + k] = c[k];
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    for (size_t p = 0; p < px.size() / 4; p += 7) px[p * 4 + p % 4] = nan;
    px[4 * 3 + 0] = inf;
    px[4 * 5 + 1] = -inf;
    px[4 * 9 + 3] = inf;  // alpha
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(w, h, 4, OIIO::TypeDesc::FLOAT);
    spec.alpha_channel = 3;
    ASSERT_TRUE(out->open(path, spec) && out->write_image(OIIO::TypeDesc::FLOAT, px.data()) && out->close());
}

size_t nonFinite(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << path;
    if (!in) return 1;
    const OIIO::ImageSpec& spec = in->spec();
    std::vector<float> px(size_t(spec.width) * spec.height * spec.nchannels);
    EXPECT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data()));
    size_t n = 0;
    for (float v : px) n += !std::isfinite(v);
    return n;
}

}  // namespace

TEST(Image, NanAndInfinityAreReadAsFiniteValues) {
    TempDir d;
    writeBadExr(d.file("bad.exr"), 16, 12, {0.25f, 0.5f, 0.75f, 1.0f});
    ASSERT_GT(nonFinite(d.file("bad.exr")), 0u) << "the test file should hold NaN and infinities";
    const Image img = readImage(d.file("bad.exr"));
    for (const glm::vec4& p : img.pixels)
        for (int k = 0; k < 4; ++k) ASSERT_TRUE(std::isfinite(p[k]));
    // NaN is 0; an infinity the channel's largest or smallest finite value, here the flat colour.
    EXPECT_EQ(img.pixels[3].r, 0.25f);
    EXPECT_EQ(img.pixels[5].g, 0.5f);
    EXPECT_EQ(img.pixels[9].a, 1.0f);
    EXPECT_EQ(img.pixels[0].r, 0.0f);  // pixel 0 channel 0 was NaN
}

TEST(Image, ColoursStayFiniteThroughUnpremultiplying) {
    // A finite premultiplied colour over a tiny alpha overflowed to infinity when divided back (found by
    // the fuzz): colours are held within the largest half float, the EXR preview's type.
    TempDir d;
    writeBadExr(d.file("thin.exr"), 4, 4, {3e38f, 0.5f, 1e-3f, 1e-30f});
    const Image img = readImage(d.file("thin.exr"));
    for (const glm::vec4& p : img.pixels)
        for (int k = 0; k < 4; ++k) ASSERT_TRUE(std::isfinite(p[k])) << k;
    EXPECT_EQ(img.pixels[1].r, 65504.0f);
    EXPECT_EQ(img.pixels[1].a, 1e-30f);
}

TEST(Image, NanInputGivesFiniteOutputsAndOneWarning) {
    TempDir d;
    writeBadExr(d.file("bad.exr"), 16, 12, {0.25f, 0.5f, 0.75f, 1.0f});
    fs::create_directory(d.file("out"));
    std::string err;
    ASSERT_EQ(runTool(d.file("bad.exr") + " -o " + d.file("out") + " -q --preview-format exr --compress none", &err), 0) << err;
    EXPECT_EQ(err.rfind("felt: warning: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("bad.exr"), std::string::npos) << err;
    EXPECT_NE(err.find("NaN"), std::string::npos) << err;
    EXPECT_EQ(nonFinite(d.file("out/bad.exr")), 0u) << "the preview holds NaN or infinities";
}

TEST(Image, ATruncatedPngIsOneLineWithTheLibrarysReason) {
    // libpng printed its own line before felt's, and felt's said only "not a readable image".
    TempDir d;
    writePng(d.file("whole.png"), photoLike(64, 64));
    const std::string png = readFile(d.file("whole.png"));
    std::ofstream(d.file("cut.png"), std::ios::binary) << png.substr(0, png.size() / 3);
    fs::create_directory(d.file("out"));
    std::string err;
    EXPECT_EQ(runTool(d.file("cut.png") + " -o " + d.file("out"), &err), 3) << err;
    EXPECT_EQ(err.rfind("felt: error: cannot read '" + d.file("cut.png") + "': ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("end of file"), std::string::npos) << err;
    EXPECT_EQ(err.find("not a readable image"), std::string::npos) << err;
}

TEST(Image, AnOverWidePngIsOneLineWithTheLibrarysReason) {
    TempDir d;
    writePng(d.file("wide.png"), photoLike(8, 8));
    setPngSize(d.file("wide.png"), 0x80000000u, 1);
    fs::create_directory(d.file("out"));
    std::string err;
    EXPECT_EQ(runTool(d.file("wide.png") + " -o " + d.file("out"), &err), 3) << err;
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("out of range"), std::string::npos) << err;
}

TEST(Image, AJpegCutInHalfIsFeltedWithAWarning) {
    // libjpeg fills what is missing with grey and OpenImageIO reports success: felt says so.
    TempDir d;
    const Image img = photoLike(64, 64);
    {
        std::vector<uint8_t> px(size_t(64) * 64 * 3);
        for (size_t p = 0; p < img.pixels.size(); ++p)
            for (int k = 0; k < 3; ++k) px[p * 3 + k] = uint8_t(std::lround(linearToSrgb(img.pixels[p][k]) * 255.0f));
        auto out = OIIO::ImageOutput::create(d.file("whole.jpg"));
        ASSERT_TRUE(out);
        OIIO::ImageSpec spec(64, 64, 3, OIIO::TypeDesc::UINT8);
        ASSERT_TRUE(out->open(d.file("whole.jpg"), spec) && out->write_image(OIIO::TypeDesc::UINT8, px.data()) && out->close());
    }
    const std::string jpg = readFile(d.file("whole.jpg"));
    std::ofstream(d.file("half.jpg"), std::ios::binary) << jpg.substr(0, jpg.size() / 2);
    fs::create_directory(d.file("out"));
    std::string err;
    EXPECT_EQ(runTool(d.file("whole.jpg") + " -o " + d.file("out") + " -q --no-glb --no-vdb --no-preview", &err), 0) << err;
    EXPECT_EQ(err, "") << "an intact JPEG gives no warning";
    EXPECT_EQ(runTool(d.file("half.jpg") + " -o " + d.file("out") + " -q --no-glb --no-vdb --no-preview", &err), 0) << err;
    EXPECT_EQ(err.rfind("felt: warning: '" + d.file("half.jpg") + "'", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("Premature end of JPEG file"), std::string::npos) << err;
}

TEST(Image, AReaderThatThrowsIsAnInputError) {
    // A GIF whose screen claims 65535 x 65535: OpenImageIO's reader threw std::length_error, which ended
    // as "internal" (exit 5), or, where nothing caught it, in std::terminate (found by the fuzz).
    TempDir d;
    {
        auto out = OIIO::ImageOutput::create(d.file("s.gif"));
        ASSERT_TRUE(out);
        std::vector<uint8_t> px(8 * 8 * 3, 100);
        OIIO::ImageSpec spec(8, 8, 3, OIIO::TypeDesc::UINT8);
        ASSERT_TRUE(out->open(d.file("s.gif"), spec) && out->write_image(OIIO::TypeDesc::UINT8, px.data()) && out->close());
    }
    std::string gif = readFile(d.file("s.gif"));
    ASSERT_EQ(gif.substr(0, 6), "GIF89a");
    gif[6] = gif[7] = gif[8] = gif[9] = char(0xff);  // logical screen width and height, little-endian
    std::ofstream(d.file("huge.gif"), std::ios::binary) << gif;
    try {
        probeImage(d.file("huge.gif"));
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.phase, Phase::Input) << e.what();
        EXPECT_NE(std::string(e.what()).find("huge.gif"), std::string::npos) << e.what();
    }
    fs::create_directory(d.file("out"));
    std::string err;
    EXPECT_EQ(runTool(d.file("huge.gif") + " -o " + d.file("out"), &err), 3) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}
