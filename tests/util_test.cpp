// The utilities (src/util.cpp): all-or-nothing output sets, JSON strings and printable lines.
#include "test_util.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace felt;
using namespace felt::test;

namespace {

std::set<std::string> namesIn(const std::string& dir) {
    std::set<std::string> n;
    for (auto& e : fs::directory_iterator(dir)) n.insert(e.path().filename().string());
    return n;
}

void writeText(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

bool isLink(const std::string& path) { return fs::is_symlink(fs::symlink_status(path)); }

bool randomTemporaryName(const std::string& name, const std::string& stem, const std::string& ext) {
    const std::string head = "." + stem + ".tmp-";
    if (name.size() != head.size() + 16 + ext.size() || name.compare(0, head.size(), head) != 0 ||
        name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
        return false;
    return std::all_of(name.begin() + long(head.size()), name.end() - long(ext.size()),
                       [](char c) { return std::isdigit(static_cast<unsigned char>(c)) || (c >= 'a' && c <= 'f'); });
}

}  // namespace

TEST(OutputSet, CommitReplacesThePreviousFiles) {
    TempDir d;
    writeText(d.file("a.glb"), "old a");
    {
        OutputSet out(d.path);
        writeText(out.add("a.glb"), "new a");
        writeText(out.add("a.json"), "new json");
        out.commit();
    }
    EXPECT_EQ(readFile(d.file("a.glb")), "new a");
    EXPECT_EQ(readFile(d.file("a.json")), "new json");
    EXPECT_EQ(namesIn(d.path), (std::set<std::string>{"a.glb", "a.json"})) << "a temporary or a moved-aside file was left";
}

TEST(OutputSet, AFailedRenameRestoresThePreviousFilesAndNamesTheCause) {
    // The second rename fails (a directory holds the report's name) after the first output was already
    // moved into place: the previous file comes back, and the message gives the rename's own error.
    TempDir d;
    writeText(d.file("a.glb"), "old a");
    writeText(d.file("a.vdb"), "old vdb");
    fs::create_directory(d.file("a.json"));
    {
        OutputSet out(d.path);
        writeText(out.add("a.glb"), "new a");
        writeText(out.add("a.vdb"), "new vdb");
        writeText(out.add("a.json"), "new json");
        try {
            out.commit();
            FAIL() << "expected an error";
        } catch (const Error& e) {
            EXPECT_EQ(e.phase, Phase::Output);
            const std::string m = e.what();
            EXPECT_NE(m.find("a.json"), std::string::npos) << m;
            EXPECT_NE(m.find("Is a directory"), std::string::npos) << m;
            EXPECT_EQ(m.find("Success"), std::string::npos) << m;
        }
    }
    EXPECT_EQ(readFile(d.file("a.glb")), "old a");
    EXPECT_EQ(readFile(d.file("a.vdb")), "old vdb");
    EXPECT_TRUE(fs::is_directory(d.file("a.json")));
    EXPECT_EQ(namesIn(d.path), (std::set<std::string>{"a.glb", "a.vdb", "a.json"}));
}

TEST(OutputSet, UncommittedFilesAreRemoved) {
    TempDir d;
    {
        OutputSet out(d.path);
        writeText(out.add("a.glb"), "new a");
    }
    EXPECT_TRUE(namesIn(d.path).empty());
}

TEST(OutputSet, TemporariesHaveRandomNamesAndAreMadeAtAdd) {
    // dir/.<stem>.tmp-<16 hex digits><ext>, a regular file as soon as add() returns (before any writer),
    // and a new name each time: not the pid, which a second set in this process would share.
    TempDir d;
    std::set<std::string> seen;
    for (int i = 0; i < 8; ++i) {
        OutputSet out(d.path);
        const std::string temp = out.add("a.glb");
        const std::string name = fs::path(temp).filename().string();
        EXPECT_TRUE(randomTemporaryName(name, "a", ".glb")) << name;
        EXPECT_EQ(name.find(std::to_string(getpid())), std::string::npos) << name;
        EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(temp))) << temp;
        EXPECT_TRUE(seen.insert(name).second) << "a name came twice: " << name;
    }
    EXPECT_TRUE(namesIn(d.path).empty());
}

TEST(OutputSet, WritersWriteTheFileMadeNotWhatItsNameHoldsLater) {
    // Someone who can write in the folder replaces the temporary's name with a link to a file outside it
    // between add() and the writer: the writer's bytes still go to the file made (its descriptor), the
    // victim is untouched, and commit() refuses the replaced name rather than commit the link.
    TempDir d, elsewhere;
    const std::string victim = elsewhere.file("victim");
    writeText(victim, "precious");
    fs::create_directory(d.file("out"));
    {
        OutputSet out(d.file("out"));
        std::string temp;
        out.write("a.json", [&](const OutputPath& p) {
            temp = p.path;
            const std::string aside = d.file("kept");
            fs::rename(p.path, aside);  // the file made lives on under another name
            fs::create_symlink(victim, p.path);
            writeFileBytes(p, "new", 3);
            EXPECT_EQ(readFile(aside), "new") << "the writer did not write the file add() made";
        });
        EXPECT_EQ(readFile(victim), "precious");
        try {
            out.commit();
            FAIL() << "a replaced temporary was committed";
        } catch (const Error& e) {
            EXPECT_EQ(e.phase, Phase::Output);
            EXPECT_NE(std::string(e.what()).find("replaced"), std::string::npos) << e.what();
        }
        EXPECT_TRUE(isLink(temp));
    }
    EXPECT_EQ(readFile(victim), "precious");
    EXPECT_TRUE(namesIn(d.file("out")).empty()) << "something was committed, or the planted link kept";
}

TEST(OutputSet, ALinkAtTheFinalNameIsReplacedNotWrittenThrough) {
    TempDir d, elsewhere;
    const std::string victim = elsewhere.file("victim");
    writeText(victim, "precious");
    fs::create_symlink(victim, d.file("a.glb"));
    {
        OutputSet out(d.path);
        out.write("a.glb", [&](const OutputPath& p) { writeFileBytes(p, "new a", 5); });
        out.commit();
    }
    EXPECT_EQ(readFile(victim), "precious");
    EXPECT_FALSE(isLink(d.file("a.glb")));
    EXPECT_EQ(readFile(d.file("a.glb")), "new a");
    EXPECT_EQ(namesIn(d.path), (std::set<std::string>{"a.glb"}));
}

TEST(OutputSet, DescriptorPathReachesTheFileMade) {
    // What a library that takes only a name is handed: its /proc/self/fd link, which an ordinary
    // fopen("wb") or std::ofstream empties and writes in place, whatever the name holds by then.
    TempDir d, elsewhere;
    const std::string victim = elsewhere.file("victim");
    writeText(victim, "precious");
    OutputSet out(d.path);
    out.write("a.png", [&](const OutputPath& p) {
        const std::string link = descriptorPath(p);
        ASSERT_EQ(link.rfind("/proc/self/fd/", 0), 0u) << link << " (is /proc mounted?)";
        const std::string aside = d.file("kept");
        fs::rename(p.path, aside);
        fs::create_symlink(victim, p.path);
        writeText(link, "library bytes");
        EXPECT_EQ(readFile(aside), "library bytes");
    });
    EXPECT_EQ(readFile(victim), "precious");
}

TEST(OutputSet, ABarePathIsNotFollowed) {
    // A writer handed a plain path (a test's, a tool's) creates it without following a link there.
    TempDir d, elsewhere;
    const std::string victim = elsewhere.file("victim");
    writeText(victim, "precious");
    fs::create_symlink(victim, d.file("x.json"));
    EXPECT_THROW(writeFileBytes(d.file("x.json"), "new", 3), Error);
    EXPECT_EQ(readFile(victim), "precious");
    writeFileBytes(d.file("y.json"), "new", 3);
    EXPECT_EQ(readFile(d.file("y.json")), "new");
}

TEST(ScratchFile, HasNoNameInItsFolder) {
    TempDir d;
    const int fd = openScratchFile(d.path);
    ASSERT_GE(fd, 0) << std::strerror(errno);
    EXPECT_TRUE(namesIn(d.path).empty()) << "the scratch file has a name";
    ASSERT_EQ(pwrite(fd, "spool", 5, 0), 5);
    char b[8] = {};
    ASSERT_EQ(pread(fd, b, 5, 0), 5);
    EXPECT_EQ(std::string(b), "spool");
    close(fd);
    EXPECT_TRUE(namesIn(d.path).empty());
}

TEST(CaptureStderr, ItsFileHasNoNameInTheTemporaryFolder) {
    TempDir d;
    const char* was = std::getenv("TMPDIR");
    const std::string saved = was ? was : "";
    setenv("TMPDIR", d.path.c_str(), 1);
    {
        CaptureStderr capture;
        std::fprintf(stderr, "libpng error: test\n");
        EXPECT_EQ(capture.text(), "libpng error: test\n");
        EXPECT_TRUE(namesIn(d.path).empty()) << "the capture file has a name";
    }
    if (was) setenv("TMPDIR", saved.c_str(), 1);
    else unsetenv("TMPDIR");
}

// Valid UTF-8 (RFC 3629), checked independently of util.cpp's reader: decode each sequence and check its
// code point's range.
bool validUtf8(const std::string& s) {
    for (size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        const int n = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        if (n == 0 || i + size_t(n) > s.size()) return false;
        uint32_t cp = n == 1 ? c : c & (0x7f >> n);
        for (int k = 1; k < n; ++k) {
            const unsigned char d = static_cast<unsigned char>(s[i + size_t(k)]);
            if ((d >> 6) != 2) return false;
            cp = cp << 6 | (d & 0x3f);
        }
        const uint32_t least[5] = {0, 0, 0x80, 0x800, 0x10000};
        if (cp < least[n] || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return false;
        i += size_t(n);
    }
    return true;
}

TEST(Json, QuoteKeepsValidUtf8AndReplacesWhatIsNot) {
    EXPECT_EQ(jsonQuote("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\xa7\xb6"), "\"caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\xa7\xb6\"");
    EXPECT_EQ(jsonQuote("a\"b\\c\nd"), "\"a\\\"b\\\\c\\u000ad\"");
    EXPECT_EQ(jsonQuote("x\xffy"), "\"x\\ufffdy\"");
    // Overlong, surrogate, past U+10FFFF, cut short, a lone continuation byte: every byte of them replaced.
    for (const char* bad : {"\xc0\xaf", "\xed\xa0\x80", "\xf4\x90\x80\x80", "\xe2\x82", "\x80"}) {
        const std::string q = jsonQuote(bad);
        EXPECT_TRUE(validUtf8(q)) << q;
        std::string replaced;
        for (size_t i = 0; i < std::strlen(bad); ++i) replaced += "\\ufffd";
        EXPECT_EQ(q, "\"" + replaced + "\"");
    }
}

TEST(Json, PrintableIsOneLine) {
    EXPECT_EQ(printable("a\nb\tc\rd\xff\xc3\xa9"), "a\\nb\\tc\\x0dd\\xff\xc3\xa9");
    EXPECT_EQ(printable("plain/path.png"), "plain/path.png");
}

TEST(Tool, OddFileNamesGiveValidJsonAndOneErrorLine) {
    // A name with byte 0xFF made the report invalid UTF-8; a name with a newline split the error line.
    TempDir d;
    const std::string odd = d.file("odd\xff\nname.png");
    writePng(odd, photoLike(8, 8));
    fs::create_directory(d.file("out"));
    const pid_t ok = spawnTool({odd, "-o", d.file("out"), "-q", "--no-glb", "--no-vdb", "--no-preview"}, d.file("err.txt"));
    int status = 0;
    ASSERT_EQ(waitpid(ok, &status, 0), ok);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << readFile(d.file("err.txt"));
    const std::string json = readFile(d.file("out/odd\xff\nname.json"));
    ASSERT_FALSE(json.empty());
    EXPECT_TRUE(validUtf8(json)) << json;
    EXPECT_NE(json.find("odd\\ufffd\\u000aname.png"), std::string::npos) << json;

    const pid_t bad = spawnTool({d.file("missing\xff\nname.png"), "-o", d.file("out")}, d.file("err.txt"));
    ASSERT_EQ(waitpid(bad, &status, 0), bad);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 3);
    const std::string err = readFile(d.file("err.txt"));
    EXPECT_EQ(err.rfind("felt: error: ", 0), 0u) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("missing\\xff\\nname.png"), std::string::npos) << err;
}

TEST(Progress, TheLineSaysDoneOfTotalAndTheTimeLeftAtTheRateSoFar) {
    // A quarter done in 10 s: three quarters left at that rate, 30 s.
    EXPECT_EQ(progressLine("glb", 36, 144, "chunks", 10.0), "glb 36/144 chunks 25% 30 s left");
    // Long waits in minutes; nothing done yet, or all, says no time left.
    EXPECT_EQ(progressLine("glb", 10, 110, "chunks", 30.0), "glb 10/110 chunks 9% 5.0 min left");
    EXPECT_EQ(progressLine("preview", 0, 64, "", 3.0), "preview 0/64 0%");
    EXPECT_EQ(progressLine("preview", 64, 64, "", 3.0), "preview 64/64 100%");
}
