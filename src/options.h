// The CLI's option table (options.cpp): parse, help, and echo, all from one table.
#pragma once
#include "felt.h"

#include <utility>

namespace felt {

// Throws Error(Usage) with one line on a bad option or value. Sets wantHelp / wantVersion and returns
// early when asked for them.
Settings parseArgs(int argc, char** argv, bool& wantHelp, bool& wantVersion);
std::string helpText();                       // generated from the default Settings
std::string commandLine(const Settings& s);   // a command line that reproduces the run
std::vector<std::pair<std::string, std::string>> settingsList(const Settings& s);  // option name -> value

}  // namespace felt
