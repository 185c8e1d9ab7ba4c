// The utilities (src/util.cpp): all-or-nothing output sets, JSON strings.
#include "test_util.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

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
