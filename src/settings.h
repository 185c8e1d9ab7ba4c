// The settings schema (settings.cpp): every option of felt, bound to its Settings field. It sits below
// both the core (the report lists the effective settings) and the CLI (parse, help, echo).
#pragma once
#include "felt.h"

#include <string>
#include <utility>
#include <vector>

namespace felt {

enum class OptionKind { Int, UInt64, Float, Double, Flag, Vec3, Color, Path, Angles, Size, Choice, Style, Bool, Maps };

struct Option {
    const char* name;          // without the leading --
    const char* metavar;
    const char* help;
    OptionKind kind;
    void* (*ref)(Settings&);   // the bound field
    std::vector<std::string> choices = {};
    bool flagValue = false;    // Flag: the value the flag sets
};

const std::vector<Option>& optionTable();

// Styles: named presets of every fibre, shadow and light setting (not the input, outputs, preview or run
// options). "paper" is the paper's configuration exactly; "picture" felt's default look. applyStyle
// returns "" or what is wrong.
std::string applyStyle(Settings& s, const std::string& name);
// --target's preset: sets geometry, compression and COLOR_0 encoding for e.target (Any: nothing).
void applyTarget(ExportSettings& e);
const std::vector<std::string>& styleNames();
std::string styleHelp(const std::string& name);  // one line: what the style is
std::string optionValue(const Settings& s, const Option& o);                       // as the CLI takes it
std::string setOption(Settings& s, const Option& o, const std::string& value);     // "" or what is wrong
std::vector<std::pair<std::string, std::string>> settingsList(const Settings& s);  // option name -> value
bool isTileOption(const Option& o);  // --tiles, --tile, --plan-only, --merge
std::string mapText(const MapSpec& m);  // NAME=FILE[:LO:HI], as --map takes it

}  // namespace felt
