// The command line (cli.cpp): parse, help and the --verbose echo, all from the option table
// (settings.h).
#pragma once
#include "settings.h"

namespace felt {

// Throws Error(Usage) with one line on a bad option or value. Sets wantHelp / wantVersion and returns
// early when asked for them.
Settings parseArgs(int argc, char** argv, bool& wantHelp, bool& wantVersion);
std::string helpText();                       // generated from the default Settings
std::string commandLine(const Settings& s);   // a command line that reproduces the run

}  // namespace felt
