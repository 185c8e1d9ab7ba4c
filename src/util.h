// Utilities shared by the stages (util.cpp): storage for the big arrays, the one parallel loop, the
// counter-based random stream, sRGB transfer, all-or-nothing outputs (and their removal on a signal),
// checked file writes, progress and warning lines, library output captured from stderr, JSON strings.
// Nothing here knows about felt's model (felt.h).
#pragma once

#include <glm/glm.hpp>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace felt {

// Errors. A user error is one line `felt: error: <what>` and an exit code per phase.
enum class Phase : int { Usage = 2, Input = 3, Output = 4, Internal = 5 };

struct Error : std::runtime_error {
    Phase phase;
    Error(Phase p, const std::string& what) : std::runtime_error(what), phase(p) {}
};

// Storage for the big per-vertex arrays (hundreds of MB at the paper's size). Two things matter there:
// resize() must not zero-fill serially (elements are default-initialised, so the parallel stage that
// writes every element is also the one that first touches the pages), and large blocks ask for
// transparent huge pages (a 4 KiB page fault can cost more than the work per vertex: felt_touch,
// bench/touch.cpp, measures it on a machine).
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

// Parallel loop over [begin, end) in chunks; the result must never depend on the schedule.
void parallelFor(size_t begin, size_t end, const std::function<void(size_t, size_t)>& body, size_t grain = 1024);
// Sets the worker count for the rest of the process (0: all cores). The CLI's call, not a stage's.
void setThreadCount(int threads);
int threadCount();  // the workers a parallelFor may use now
// Keeps freed memory in the heap for the next allocation instead of handing it back to the kernel
// (glibc's mallopt). Process-wide, like setThreadCount: the CLI's call at start-up.
void keepFreedMemory();
// Hands the heap's free memory back to the kernel now (glibc's malloc_trim): after a stage whose many
// blocks (OpenVDB's trees, the glb's chunks) are gone, so their pages are not held resident while the
// next stage's big arrays, which may not fit in the holes they left, grow the heap past them.
void releaseFreedMemory();

// Counter-based random stream: the same (seed, a, b) always gives the same numbers, on any thread.
struct Rng {
    uint64_t state;
    Rng(uint64_t seed, uint64_t a, uint64_t b);
    uint64_t next();
    float uniform();          // [0, 1)
    float uniformSigned();    // [-1, 1)
    glm::vec2 normal2();      // two independent N(0, 1)
};

// The element at position i of a pseudo-random permutation of [0, n) chosen by seed (Kensler 2013,
// as in pbrt-v4): a bijection, so i = 0..n-1 visit every element once.
uint32_t permutationElement(uint32_t i, uint32_t n, uint32_t seed);

float srgbToLinear(float v);
float linearToSrgb(float v);
// CIE L*a*b* (D65 white) of a linear sRGB colour: where colour differences are judged (CIE76: distance).
glm::vec3 linearToLab(glm::vec3 c);

// s with every occurrence of from replaced by to.
std::string replaceAll(std::string s, const std::string& from, const std::string& to);

// Where a writer puts an output: path names it in errors (its extension picks the format), and fd, when
// it is an OutputSet's temporary, is the descriptor the file was made with. A writer opens it with
// openOutput and never reopens the name, so a file or link put at the name after it was made is not
// written through. A bare path (a test's, a tool's: fd -1) is created without following a link.
struct OutputPath {
    std::string path;
    int fd = -1;
    OutputPath(std::string p, int descriptor = -1) : path(std::move(p)), fd(descriptor) {}
    OutputPath(const char* p) : path(p) {}
};
// A new descriptor at the start of out's file, emptied, O_CLOEXEC: a duplicate of fd (read and write), or
// path opened write-only with O_CREAT | O_TRUNC | O_NOFOLLOW (0666 less the umask). The caller closes it.
// Throws Error(Output).
int openOutput(const OutputPath& out);
// For a library that takes only a file name: "/proc/self/fd/N" of out's descriptor, which reaches that
// inode whatever is at its name now (opening it with O_TRUNC empties the same file), when /proc shows
// that it does; else out.path.
std::string descriptorPath(const OutputPath& out);
// A scratch file in folder that has no name (O_TMPFILE; where the file system cannot, a random name made
// O_EXCL | O_NOFOLLOW and unlinked at once): gone however the process ends. Read and write, O_CLOEXEC;
// -1 and errno on failure.
int openScratchFile(const std::string& folder);

// Outputs go to a temporary file beside the target; commit() renames all of them at once on success,
// the destructor removes whatever was not committed: a failed run leaves no half file, and a failed
// commit leaves the files that were there before. The folder is made (mkdir -p) at the first add(), and
// removed again unless committed.
//
// A temporary is dir/.<stem>.tmp-<16 random hex digits><ext>, made by add() with O_CREAT | O_EXCL |
// O_NOFOLLOW (a new name is drawn while one is taken): nothing anyone put in the folder beforehand, a
// link or a file, is followed or emptied, and another run's names cannot be guessed. Writers are handed
// its descriptor (OutputPath); commit() checks that each name still holds the file made, and moves files
// of an earlier run aside under random names too.
//
// A signal (SIGINT, SIGTERM, SIGHUP, SIGXFSZ) removes the temporaries too, once the CLI has called
// removeOutputsOnSignal(); a signal during commit() waits for its renames to finish.
class OutputSet {
public:
    explicit OutputSet(std::string dir);
    ~OutputSet();
    OutputSet(const OutputSet&) = delete;
    OutputSet& operator=(const OutputSet&) = delete;
    std::string add(const std::string& name);   // makes the temporary; returns its name
    // add(name), then writer(the temporary as an OutputPath); an error it throws names the final file,
    // not the temporary.
    template <class Writer> auto write(const std::string& name, Writer&& writer) {
        const std::string temp = add(name);
        const size_t i = files_.size() - 1;  // a writer may add files of its own (the .usda's textures)
        try {
            return writer(OutputPath(temp, files_[i].fd));
        } catch (const Error& e) {
            throw Error(e.phase, replaceAll(e.what(), temp, files_[i].final));
        }
    }
    void commit();                              // renames temp -> final; throws Error(Output) with the cause
    struct File {
        std::string temp, final;
        int slot = -1;  // the signal handler's entry
        int fd = -1;    // the temporary's, open until the set is done
        uint64_t bytes() const;  // the temporary's size now (of the file made, whatever its name holds)
    };
    const std::vector<File>& files() const { return files_; }
private:
    void makeFolder();
    struct Made { std::string path; int slot = -1; };
    std::string dir_;
    std::vector<File> files_;
    std::vector<Made> made_;   // folders this set made, parents first
    bool committed_ = false;
};

// On SIGINT, SIGTERM, SIGHUP or SIGXFSZ: remove every uncommitted OutputSet's temporaries (async-signal-
// safe: unlink only), print one error line and exit with 128 + the signal (130 for SIGINT, 143 for
// SIGTERM). A signal ignored at start-up (nohup, trap '' XFSZ) stays ignored. The CLI's call at start-up.
void removeOutputsOnSignal();

// A progress line on stderr for long stages, only when stderr is a terminal and progress is on
// (setProgress, like setThreadCount, is process-wide: the CLI sets it, stages only report). Nothing is
// shown in a stage's first 2 seconds (a quick stage stays quiet); after that the line says done / total
// and the time left at the rate so far, at most 4 times a second.
void setProgress(bool enabled);
class Progress {
public:
    Progress(const char* what, size_t total, const char* unit = "");
    ~Progress();
    void add(size_t n);
private:
    const char* what_;
    const char* unit_;
    size_t total_;
    std::atomic<size_t> done_{0};
    std::atomic<int64_t> lastShownMs_{0};  // 0: nothing shown yet
    int64_t startMs_ = 0;
    bool enabled_;
};
// The line Progress shows: "glb 12/144 chunks 8% 41 s left" (without the time left until some is done).
std::string progressLine(const char* what, size_t done, size_t total, const char* unit, double seconds);

// While it lives, what is written to stderr (file descriptor 2) goes to a nameless scratch file in the
// temporary folder (openScratchFile in $TMPDIR, else /tmp) instead: a
// library that prints its own lines (libpng's "libpng error: ...") has them captured, so that felt's one
// line can carry them. The signal handler's line still reaches the real stderr.
class CaptureStderr {
public:
    CaptureStderr();
    ~CaptureStderr();
    CaptureStderr(const CaptureStderr&) = delete;
    CaptureStderr& operator=(const CaptureStderr&) = delete;
    std::string text();  // what was printed so far
private:
    int saved_ = -1;
    std::FILE* file_ = nullptr;
};

// One line `felt: warning: <what>` on stderr, each text once. Warnings never stop a run.
void warn(const std::string& what);
// Where warnings go instead (the fuzz driver counts them); an empty function restores stderr.
void setWarningSink(std::function<void(const std::string&)> sink);

// Writes bytes to out (openOutput), checking every write and the close; throws Error(Output) naming
// out.path and the system's reason.
void writeFileBytes(const OutputPath& out, const void* data, size_t n);

// JSON string literal: quotes, backslashes and control characters escaped; a byte that is not part of
// valid UTF-8 (a file name can hold any byte but '/' and NUL) becomes \ufffd, so the JSON is valid UTF-8.
std::string jsonQuote(const std::string& s);
// s for one line of text: control characters and bytes that are not valid UTF-8 written as escapes
// (\n, \t, \xff), so a file name with a newline cannot split an error line.
std::string printable(const std::string& s);

}  // namespace felt
