// The CLI: parse, validate, run, report. Every failure ends as one line `felt: error: ...`. Process-wide
// state (worker threads, progress lines, what is printed while stages run) is set here, not in the core.
#include "cli.h"
#include "felt.h"

#include <cstdio>
#include <exception>
#include <unistd.h>

int main(int argc, char** argv) {
    using namespace felt;
    removeOutputsOnSignal();
    try {
        bool help = false, version = false;
        Settings s = parseArgs(argc, argv, help, version);
        if (help) { std::fputs(helpText().c_str(), stdout); return 0; }
        if (version) { std::printf("felt %s\n", kVersion); return 0; }
        if (std::string err = validate(s); !err.empty()) throw Error(Phase::Usage, err);
        if (s.verbose) std::fprintf(stderr, "felt: %s\n", printable(commandLine(s)).c_str());
        setThreadCount(s.threads);
        keepFreedMemory();
        setProgress(!s.quiet);

        // On a terminal (and not --quiet) the running stage is shown while it runs; --verbose prints each
        // stage's seconds.
        const bool live = !s.quiet && isatty(2);
        RunHooks hooks;
        hooks.started = [&](const char* stage) {
            if (live) std::fprintf(stderr, "felt: %-8s ...", stage);
        };
        hooks.finished = [&](const StageTime& t) {
            if (live) std::fprintf(stderr, "\r\033[K");
            if (s.verbose) std::fprintf(stderr, "felt: %-8s %.3f s\n", t.name.c_str(), t.seconds);
        };
        // Warnings are shown even with --quiet (which silences progress): they say what was guessed.
        hooks.warning = [&](const std::string& w) {
            if (live) std::fprintf(stderr, "\r\033[K");
            std::fprintf(stderr, "felt: warning: %s\n", w.c_str());
        };
        hooks.note = [&](const std::string& n) {
            if (!s.verbose) return;
            if (live) std::fprintf(stderr, "\r\033[K");
            std::fprintf(stderr, "felt: %s\n", n.c_str());
        };
        // A piece in tiles (tiles.cpp), the tiles merged (merge.cpp), or the one piece.
        RunReport r = !s.tiles.merge.empty() ? mergeTiles(s, hooks) : s.tiles.grid.x > 0 ? runTiles(s, hooks) : runFelt(s, hooks);
        if (!s.quiet) {
            double total = r.seconds.empty() ? 0.0 : r.seconds.back().seconds;
            std::fprintf(stderr, "felt: %zu strands, %zu vertices in %.2f s\n", r.strands, r.vertices, total);
            for (const OutputFile& f : r.files) std::fprintf(stderr, "felt: wrote %s (%zu bytes)\n", printable(f.path).c_str(), f.bytes);
        }
        return 0;
    } catch (const Error& e) {
        std::fprintf(stderr, "felt: error: %s\n", printable(e.what()).c_str());
        return int(e.phase);
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "felt: error: out of memory\n");
        return int(Phase::Internal);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "felt: error: internal: %s\n", printable(e.what()).c_str());
        return int(Phase::Internal);
    }
}
