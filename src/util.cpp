// Shared utilities (util.h): the one parallel-loop wrapper, the counter-based RNG, sRGB transfer, atomic
// outputs, progress lines.
#include "util.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <fcntl.h>
#include <malloc.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>
#include <random>
#include <set>

namespace fs = std::filesystem;

#if defined(__SANITIZE_ADDRESS__)
// The sanitized build's defaults (FELT_SANITIZE), for every program and test without an environment
// variable: LeakSanitizer off, since libpng's longjmp out of OpenImageIO 2.4's PNG reader leaks its error
// strings and, without frame pointers in the system libraries, those stacks cannot be told from felt's.
extern "C" const char* __asan_default_options() { return "detect_leaks=0"; }
extern "C" const char* __ubsan_default_options() { return "print_stacktrace=1"; }
#endif

namespace felt {

void* bigAlloc(size_t bytes) {
    constexpr size_t kHuge = size_t(2) << 20;
    if (bytes < 4 * kHuge) {
        void* p = std::malloc(bytes ? bytes : 1);
        if (!p) throw std::bad_alloc();
        return p;
    }
    void* p = std::aligned_alloc(kHuge, (bytes + kHuge - 1) / kHuge * kHuge);
    if (!p) throw std::bad_alloc();
    madvise(p, bytes, MADV_HUGEPAGE);  // a hint: without THP it is simply ignored
    return p;
}

void bigFree(void* p) { std::free(p); }

static std::unique_ptr<tbb::global_control> gThreads;

void setThreadCount(int threads) {
    gThreads.reset();
    if (threads > 0)
        gThreads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
}

int threadCount() { return int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)); }

// The glb export's layers (and Draco inside them) allocate, zero-fill and free tens of MB each in plain
// vectors; glibc hands blocks that large back to the kernel on free, so every layer would fault its pages
// in afresh (a fault can cost more than the coding: felt_touch measures it). Keeping freed memory in the heap for
// the next layer cut Draco's CPU time by about a quarter. Past glibc's 32 MB ceiling on the threshold a
// block was still mapped apart and unmapped on free: a per-fibre array is under it at 512 x 512 and
// over it at 1024 x 1024, so the larger run faulted in afresh what the smaller one reused. With nothing
// mapped apart a 1024 run's page faults fell by 23% (488,894 to 378,361), for 2% more peak; its wall and
// system time moved within run-to-run noise (felt_bench --repeat shows it).
void keepFreedMemory() {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's ceiling on 64-bit
    mallopt(M_MMAP_MAX, 0);               // and none mapped apart: every block from the heap, kept for reuse
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

void releaseFreedMemory() { malloc_trim(0); }

void parallelFor(size_t begin, size_t end, const std::function<void(size_t, size_t)>& body, size_t grain) {
    if (end <= begin) return;
    tbb::parallel_for(tbb::blocked_range<size_t>(begin, end, grain),
                      [&](const tbb::blocked_range<size_t>& r) { body(r.begin(), r.end()); });
}

// SplitMix64 finaliser: a strong 64-bit mix, used to seed a stream from (seed, a, b) (pbrt-v4 style:
// randomness comes from the work item, never from the thread that happens to run it).
static uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

Rng::Rng(uint64_t seed, uint64_t a, uint64_t b)
    : state(mix64(mix64(mix64(seed + 0x9e3779b97f4a7c15ULL) ^ a) + b * 0x9e3779b97f4a7c15ULL)) {}

uint64_t Rng::next() {  // SplitMix64 stream
    state += 0x9e3779b97f4a7c15ULL;
    return mix64(state);
}

float Rng::uniform() { return float(next() >> 40) * (1.0f / 16777216.0f); }
float Rng::uniformSigned() { return uniform() * 2.0f - 1.0f; }

// Marsaglia and Tsang's ziggurat (2000), 128 layers: the common case is one table lookup and one
// multiply per normal, no log or sqrt (Eq. 2 draws three normals per segment, 23.6 million per felt).
// Rejections draw from this stream only, so the result is still a pure function of (seed, a, b).
namespace {
struct Ziggurat {
    uint32_t kn[128];
    float wn[128], fn[128];
    Ziggurat() {
        const double m1 = 2147483648.0, vn = 9.91256303526217e-3;
        double dn = 3.442619855899, tn = dn;
        const double q = vn / std::exp(-0.5 * dn * dn);
        kn[0] = uint32_t((dn / q) * m1);
        kn[1] = 0;
        wn[0] = float(q / m1);
        wn[127] = float(dn / m1);
        fn[0] = 1.0f;
        fn[127] = float(std::exp(-0.5 * dn * dn));
        for (int i = 126; i >= 1; --i) {
            dn = std::sqrt(-2.0 * std::log(vn / dn + std::exp(-0.5 * dn * dn)));
            kn[i + 1] = uint32_t((dn / tn) * m1);
            tn = dn;
            fn[i] = float(std::exp(-0.5 * dn * dn));
            wn[i] = float(dn / m1);
        }
    }
};
const Ziggurat kZig;

inline uint32_t absBits(int32_t h) { return h < 0 ? 0u - uint32_t(h) : uint32_t(h); }

float zigTail(Rng& rng, int32_t hz) {
    const Ziggurat& z = kZig;
    const float r = 3.442620f;
    for (;;) {
        const uint32_t iz = uint32_t(hz) & 127u;
        const float x = float(hz) * z.wn[iz];
        if (iz == 0) {  // the base strip: sample the tail beyond r
            float xt, y;
            do {
                xt = -std::log(1.0f - rng.uniform()) * (1.0f / r);
                y = -std::log(1.0f - rng.uniform());
            } while (y + y < xt * xt);
            return hz > 0 ? r + xt : -r - xt;
        }
        if (z.fn[iz] + rng.uniform() * (z.fn[iz - 1] - z.fn[iz]) < std::exp(-0.5f * x * x)) return x;
        hz = int32_t(uint32_t(rng.next() >> 32));
        const uint32_t jz = uint32_t(hz) & 127u;
        if (absBits(hz) < z.kn[jz]) return float(hz) * z.wn[jz];
    }
}

inline float zigNormal(Rng& rng, int32_t hz) {
    const uint32_t iz = uint32_t(hz) & 127u;
    if (absBits(hz) < kZig.kn[iz]) return float(hz) * kZig.wn[iz];
    return zigTail(rng, hz);
}
}  // namespace

glm::vec2 Rng::normal2() {
    const uint64_t bits = next();
    const int32_t h0 = int32_t(uint32_t(bits)), h1 = int32_t(uint32_t(bits >> 32));
    const float a = zigNormal(*this, h0);
    return {a, zigNormal(*this, h1)};
}

uint32_t permutationElement(uint32_t i, uint32_t l, uint32_t p) {
    // Kensler, "Correlated Multi-Jittered Sampling", 2013: cycle-walking hash permutation.
    uint32_t w = l - 1;
    w |= w >> 1; w |= w >> 2; w |= w >> 4; w |= w >> 8; w |= w >> 16;
    do {
        i ^= p; i *= 0xe170893d; i ^= p >> 16; i ^= (i & w) >> 4; i ^= p >> 8; i *= 0x0929eb3f;
        i ^= p >> 23; i ^= (i & w) >> 1; i *= 1 | p >> 27; i *= 0x6935fa69; i ^= (i & w) >> 11;
        i *= 0x74dcb303; i ^= (i & w) >> 2; i *= 0x9e501cc3; i ^= (i & w) >> 2; i *= 0xc860a3df;
        i &= w; i ^= i >> 5;
    } while (i >= l);
    return (i + p) % l;
}

float srgbToLinear(float v) {
    return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

float linearToSrgb(float v) {
    v = std::fmin(std::fmax(v, 0.0f), 1.0f);
    return v <= 0.0031308f ? v * 12.92f : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

glm::vec3 linearToLab(glm::vec3 c) {
    const float X = 0.4124f * c.r + 0.3576f * c.g + 0.1805f * c.b, Y = 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b,
                Z = 0.0193f * c.r + 0.1192f * c.g + 0.9505f * c.b;
    auto f = [](float t) { return t > 0.008856f ? std::cbrt(t) : 7.787f * t + 16.0f / 116.0f; };
    const float fx = f(X / 0.9505f), fy = f(Y), fz = f(Z / 1.089f);
    return {116.0f * fy - 16.0f, 500.0f * (fx - fy), 200.0f * (fy - fz)};
}

// ---------------------------------------------------------------------------------------------

namespace {

// What the signal handler removes: fixed slots written before the handler may read them (no allocation
// or locking in a handler). Slots are never reused, so a handler never reads a path being rewritten; a
// process with more temporaries than slots (the tests, not the CLI) leaves the rest to the destructor.
constexpr int kSignalSlots = 256;
struct SignalSlot {
    std::atomic<int> state{0};  // 0 free, 1 being written, 2 remove on a signal, 3 done with, 4 rmdir on a signal
    char path[4096];
};
SignalSlot gSlots[kSignalSlots];
std::atomic<int> gNextSlot{0};
std::atomic<int> gDeferSignals{0}, gPendingSignal{0};
std::atomic<int> gStderr{2};  // where the handler writes: stderr, or its saved copy while captured

int registerTemporary(const std::string& path, bool folder = false) {
    if (path.size() >= sizeof gSlots[0].path) return -1;
    const int i = gNextSlot.fetch_add(1);
    if (i >= kSignalSlots) return -1;
    gSlots[i].state.store(1);
    std::memcpy(gSlots[i].path, path.c_str(), path.size() + 1);
    gSlots[i].state.store(folder ? 4 : 2, std::memory_order_release);
    return i;
}

void releaseTemporary(int slot) {
    if (slot >= 0) gSlots[slot].state.store(3, std::memory_order_release);
}

const char* signalLine(int sig) {
    switch (sig) {
        case SIGINT: return "felt: error: interrupted (SIGINT); temporary files removed\n";
        case SIGTERM: return "felt: error: terminated (SIGTERM); temporary files removed\n";
        case SIGHUP: return "felt: error: hung up (SIGHUP); temporary files removed\n";
        case SIGXFSZ: return "felt: error: file size limit exceeded (SIGXFSZ); temporary files removed\n";
    }
    return "felt: error: stopped by a signal; temporary files removed\n";
}

// Async-signal-safe: atomics, unlink, write, _exit.
[[noreturn]] void removeTemporariesAndExit(int sig) {
    // Newest first: a made folder's files were registered after it, its subfolders too.
    for (int i = std::min(gNextSlot.load(), kSignalSlots) - 1; i >= 0; --i) {
        const int state = gSlots[i].state.load(std::memory_order_acquire);
        if (state == 2) unlink(gSlots[i].path);
        if (state == 4) rmdir(gSlots[i].path);
    }
    const char* line = signalLine(sig);
    [[maybe_unused]] const ssize_t w = write(gStderr.load(), line, std::strlen(line));
    _exit(128 + sig);
}

extern "C" void onOutputSignal(int sig) {
    if (gDeferSignals.load()) {  // the renames (or the temporary being made) finish first, then it exits
        gPendingSignal.store(sig);
        return;
    }
    removeTemporariesAndExit(sig);
}

// commit()'s renames run whole: a signal meanwhile is acted on after them (the run then ends as
// interrupted, with the new set complete, or the old one restored). add() makes and registers a
// temporary inside one too, so a signal never finds a temporary made but not yet in its slot. (A flag the
// handler reads, not a signal mask: the handler may run on any of TBB's threads.)
struct SignalsDeferred {
    SignalsDeferred() { gDeferSignals.store(1); }
    ~SignalsDeferred() {
        gDeferSignals.store(0);
        if (const int sig = gPendingSignal.exchange(0)) removeTemporariesAndExit(sig);
    }
};

// 64 random bits as 16 hex digits, from the kernel (getrandom), not from the pid or the clock: a name
// another user could compute beforehand would let them plant a link there.
std::string randomHex() {
    uint64_t r = 0;
    if (getrandom(&r, sizeof r, GRND_NONBLOCK) != ssize_t(sizeof r)) {  // very early at boot, or no getrandom
        std::random_device rd;
        r = uint64_t(rd()) << 32 ^ rd();
    }
    char b[20];
    std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(r));
    return b;
}

bool sameFile(const struct stat& a, const struct stat& b) { return a.st_dev == b.st_dev && a.st_ino == b.st_ino; }

}  // namespace

void removeOutputsOnSignal() {
    struct sigaction sa {};
    sa.sa_handler = onOutputSignal;
    sigemptyset(&sa.sa_mask);
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGXFSZ}) sigaddset(&sa.sa_mask, sig);
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGXFSZ}) {
        struct sigaction old {};
        if (sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
        sigaction(sig, &sa, nullptr);
    }
}

OutputSet::OutputSet(std::string dir) : dir_(std::move(dir)) {}

OutputSet::~OutputSet() {
    for (auto& f : files_) releaseTemporary(f.slot);
    for (auto& m : made_) releaseTemporary(m.slot);
    for (auto& f : files_)
        if (f.fd >= 0) ::close(f.fd);
    if (committed_) return;
    std::error_code ec;
    for (auto& f : files_) fs::remove(f.temp, ec);
    for (auto m = made_.rbegin(); m != made_.rend(); ++m) fs::remove(m->path, ec);  // empty by now
}

void OutputSet::makeFolder() {
    // Like mkdir -p, remembering each folder made, so that a failed run removes them again.
    std::vector<fs::path> missing;
    std::error_code ec;
    for (fs::path p = dir_; !p.empty() && !fs::exists(p, ec); p = p.parent_path()) missing.push_back(p);
    for (auto p = missing.rbegin(); p != missing.rend(); ++p) {
        if (!fs::create_directory(*p, ec) && ec)
            throw Error(Phase::Output, "cannot make output folder '" + p->string() + "': " + ec.message());
        made_.push_back({p->string(), registerTemporary(p->string(), true)});
    }
}

namespace {

// A hidden name beside final, keeping its real extension last (OIIO picks the format from it), drawn
// afresh at each call: dir/.<stem>.<tag>-<16 random hex digits><ext>. The stem is cut to 100 bytes, so
// the name fits NAME_MAX (255 bytes) whenever the final name does.
std::string hiddenBeside(const std::string& final, const char* tag) {
    const fs::path p(final);
    // (Built by append: GCC 12 warns falsely, -Wrestrict, about "literal" + std::string temporaries.)
    const std::string hidden = std::string(".").append(p.stem().string().substr(0, 100)).append(".").append(tag).append("-").append(
        randomHex());
    return (p.parent_path() / (hidden + p.extension().string())).string();
}

// Names drawn before giving up on EEXIST: 64 random bits do not collide by chance, so a second draw
// taken means someone fills the folder with names as fast as they see them.
constexpr int kNameTries = 64;

}  // namespace

std::string OutputSet::add(const std::string& name) {
    if (files_.empty()) makeFolder();
    std::string fin = (fs::path(dir_) / name).string();
    // O_EXCL: a new file or nothing (a link at the name is not followed, a file there is not emptied);
    // O_NOFOLLOW says the same for the last component. Read and write: the .nvdb reads the .vdb back.
    // 0666 less the umask, as fopen's files had.
    const SignalsDeferred deferred;
    for (int tries = 1;; ++tries) {
        std::string tmp = hiddenBeside(fin, "tmp");
        const int fd = ::open(tmp.c_str(), O_RDWR | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
        if (fd >= 0) {
            files_.push_back({tmp, fin, registerTemporary(tmp), fd});
            return tmp;
        }
        if (errno != EEXIST || tries == kNameTries) throw Error(Phase::Output, "cannot write '" + fin + "': " + std::strerror(errno));
    }
}

uint64_t OutputSet::File::bytes() const {
    struct stat st {};
    return fd >= 0 && fstat(fd, &st) == 0 ? uint64_t(st.st_size) : 0;
}

void OutputSet::commit() {
    // All or nothing, and a failure loses nothing: every final name that holds a file is first moved
    // aside; if a rename fails, the new files are removed and the old ones moved back, so a failed run
    // leaves the previous output set as it was. (A directory in the way is not moved: its rename fails.)
    const SignalsDeferred window;
    // Each temporary's name must still hold the file add() made: one removed or replaced meanwhile (by a
    // link, say, from someone who can write in the folder) is not committed in its place.
    for (const File& f : files_) {
        struct stat made {}, named {};
        if (fstat(f.fd, &made) != 0 || lstat(f.temp.c_str(), &named) != 0 || !sameFile(made, named))
            throw Error(Phase::Output, "cannot write '" + f.final + "': its temporary file '" + f.temp + "' was removed or replaced while felt ran");
    }
    std::vector<std::string> aside(files_.size());
    auto fail = [&](size_t movedIn, const std::string& name, const std::error_code& cause) {
        std::error_code ignored;
        for (size_t j = 0; j < movedIn; ++j) fs::remove(files_[j].final, ignored);
        for (size_t j = 0; j < files_.size(); ++j)
            if (!aside[j].empty()) fs::rename(aside[j], files_[j].final, ignored);
        throw Error(Phase::Output, "cannot write '" + name + "': " + cause.message());
    };
    std::error_code ec;
    for (size_t i = 0; i < files_.size(); ++i) {
        // symlink_status: a link at the final name is moved aside itself (rename never follows one),
        // and the new file takes the name; nothing is written through it.
        const fs::file_status st = fs::symlink_status(files_[i].final, ec);
        if (!fs::exists(st) || fs::is_directory(st)) continue;
        // Aside under a random name that nothing holds (RENAME_NOREPLACE): moving back later restores
        // this file, not one put at a guessable name meanwhile.
        for (int tries = 1;; ++tries) {
            aside[i] = hiddenBeside(files_[i].final, "old");
            int r = renameat2(AT_FDCWD, files_[i].final.c_str(), AT_FDCWD, aside[i].c_str(), RENAME_NOREPLACE);
            if (r != 0 && (errno == EINVAL || errno == ENOSYS))  // a file system without RENAME_NOREPLACE
                r = std::rename(files_[i].final.c_str(), aside[i].c_str());
            if (r == 0) break;
            if (errno != EEXIST || tries == kNameTries) {
                ec.assign(errno, std::generic_category());
                aside[i].clear();
                fail(0, files_[i].final, ec);
            }
        }
    }
    for (size_t i = 0; i < files_.size(); ++i) {
        fs::rename(files_[i].temp, files_[i].final, ec);
        if (ec) fail(i, files_[i].final, ec);
    }
    committed_ = true;
    for (File& f : files_) releaseTemporary(f.slot);
    for (Made& m : made_) releaseTemporary(m.slot);
    for (const std::string& a : aside)
        if (!a.empty()) fs::remove(a, ec);
}

std::string replaceAll(std::string s, const std::string& from, const std::string& to) {
    if (from.empty()) return s;
    for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) s.replace(at, from.size(), to);
    return s;
}

CaptureStderr::CaptureStderr() {
    std::fflush(stderr);
    // A nameless file in the temporary folder (openScratchFile), not one of a name another user could
    // plant a link at.
    std::error_code ec;
    const fs::path folder = fs::temp_directory_path(ec);
    const int fd = openScratchFile(ec ? std::string("/tmp") : folder.string());
    file_ = fd >= 0 ? fdopen(fd, "w+") : nullptr;
    if (fd >= 0 && !file_) close(fd);
    saved_ = file_ ? dup(2) : -1;
    if (saved_ < 0 || dup2(fileno(file_), 2) < 0) {  // no capture: the lines go where they went
        if (saved_ >= 0) close(saved_);
        if (file_) std::fclose(file_);
        saved_ = -1;
        file_ = nullptr;
        return;
    }
    gStderr.store(saved_);
}

CaptureStderr::~CaptureStderr() {
    if (!file_) return;
    std::fflush(stderr);
    dup2(saved_, 2);
    gStderr.store(2);
    close(saved_);
    std::fclose(file_);
}

std::string CaptureStderr::text() {
    if (!file_) return "";
    std::fflush(stderr);
    std::string t;
    char buf[4096];
    std::rewind(file_);
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, file_)) > 0;) t.append(buf, n);
    std::fseek(file_, 0, SEEK_END);
    return t;
}

static std::mutex gWarnMutex;
static std::function<void(const std::string&)> gWarningSink;

void setWarningSink(std::function<void(const std::string&)> sink) {
    const std::lock_guard<std::mutex> lock(gWarnMutex);
    gWarningSink = std::move(sink);
}

void warn(const std::string& what) {
    const std::lock_guard<std::mutex> lock(gWarnMutex);
    if (gWarningSink) return gWarningSink(what);
    // Each warning once: the input's header is read twice (probed, then read).
    static std::set<std::string> said;
    if (said.insert(what).second) std::fprintf(stderr, "felt: warning: %s\n", printable(what).c_str());
}

int openOutput(const OutputPath& out) {
    int fd;
    if (out.fd >= 0) {
        fd = fcntl(out.fd, F_DUPFD_CLOEXEC, 0);
        if (fd >= 0 && (ftruncate(fd, 0) != 0 || lseek(fd, 0, SEEK_SET) != 0)) {
            const int err = errno;
            ::close(fd);
            errno = err;
            fd = -1;
        }
    } else {
        fd = ::open(out.path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW | O_CLOEXEC, 0666);
    }
    if (fd < 0) throw Error(Phase::Output, "cannot write '" + out.path + "': " + std::strerror(errno));
    return fd;
}

std::string descriptorPath(const OutputPath& out) {
    if (out.fd < 0) return out.path;
    const std::string link = "/proc/self/fd/" + std::to_string(out.fd);
    struct stat made {}, reached {};
    if (fstat(out.fd, &made) == 0 && stat(link.c_str(), &reached) == 0 && sameFile(made, reached)) return link;
    return out.path;
}

int openScratchFile(const std::string& folder) {
    const std::string dir = folder.empty() ? "." : folder;
#ifdef O_TMPFILE
    const int nameless = ::open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
    if (nameless >= 0) return nameless;
    // EOPNOTSUPP: this file system has no O_TMPFILE; EISDIR: this kernel has none.
    if (errno != EOPNOTSUPP && errno != EISDIR && errno != EINVAL) return -1;
#endif
    for (int tries = 1;; ++tries) {
        const std::string name = (fs::path(dir) / std::string(".felt-scratch-").append(randomHex())).string();
        const int fd = ::open(name.c_str(), O_RDWR | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
        if (fd >= 0) {
            ::unlink(name.c_str());
            return fd;
        }
        if (errno != EEXIST || tries == kNameTries) return -1;
    }
}

void writeFileBytes(const OutputPath& out, const void* data, size_t n) {
    const int fd = openOutput(out);
    const char* p = static_cast<const char*>(data);
    int err = 0;
    for (size_t done = 0; done < n && !err;) {
        const ssize_t w = ::write(fd, p + done, n - done);
        if (w < 0 && errno == EINTR) continue;
        if (w < 0) err = errno;
        else if (w == 0) err = EIO;
        else done += size_t(w);
    }
    if (::close(fd) != 0 && !err) err = errno;
    if (err) throw Error(Phase::Output, "cannot write '" + out.path + "': " + std::strerror(err));
}

namespace {

// The length of the valid UTF-8 sequence starting at s[i] (RFC 3629: no overlong forms, no surrogates,
// nothing past U+10FFFF), or 0.
size_t utf8Sequence(const std::string& s, size_t i) {
    const auto at = [&](size_t k) { return i + k < s.size() ? static_cast<unsigned char>(s[i + k]) : 0u; };
    const unsigned c = at(0);
    const auto cont = [&](size_t k, unsigned lo = 0x80, unsigned hi = 0xBF) { return at(k) >= lo && at(k) <= hi; };
    if (c < 0x80) return 1;
    if (c >= 0xC2 && c <= 0xDF) return cont(1) ? 2 : 0;
    if (c == 0xE0) return cont(1, 0xA0) && cont(2) ? 3 : 0;
    if (c == 0xED) return cont(1, 0x80, 0x9F) && cont(2) ? 3 : 0;
    if (c >= 0xE1 && c <= 0xEF) return cont(1) && cont(2) ? 3 : 0;
    if (c == 0xF0) return cont(1, 0x90) && cont(2) && cont(3) ? 4 : 0;
    if (c >= 0xF1 && c <= 0xF3) return cont(1) && cont(2) && cont(3) ? 4 : 0;
    if (c == 0xF4) return cont(1, 0x80, 0x8F) && cont(2) && cont(3) ? 4 : 0;
    return 0;
}

}  // namespace

std::string jsonQuote(const std::string& s) {
    std::string o = "\"";
    for (size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        const size_t n = utf8Sequence(s, i);
        if (n == 0) { o += "\\ufffd"; ++i; continue; }
        if (c == '"' || c == '\\') { o += '\\'; o += char(c); }
        else if (c < 0x20) { char b[8]; std::snprintf(b, sizeof b, "\\u%04x", c); o += b; }
        else o.append(s, i, n);
        i += n;
    }
    return o + "\"";
}

std::string printable(const std::string& s) {
    std::string o;
    for (size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        const size_t n = utf8Sequence(s, i);
        if (c == '\n') o += "\\n";
        else if (c == '\t') o += "\\t";
        else if (n == 0 || c < 0x20 || c == 0x7f) { char b[8]; std::snprintf(b, sizeof b, "\\x%02x", c); o += b; }
        else o.append(s, i, n);
        i += n ? n : 1;
    }
    return o;
}

// ---------------------------------------------------------------------------------------------

static bool gProgress = false;
void setProgress(bool enabled) { gProgress = enabled; }

static int64_t nowMs() {
    return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string progressLine(const char* what, size_t done, size_t total, const char* unit, double seconds) {
    char b[160];
    const double f = total ? double(done) / double(total) : 0.0;
    int n = std::snprintf(b, sizeof b, "%s %zu/%zu%s%s %d%%", what, done, total, unit[0] ? " " : "", unit, int(100.0 * f));
    if (done > 0 && done < total && seconds > 0.0) {
        const double left = seconds * (1.0 - f) / f;
        if (left < 90.0) std::snprintf(b + n, sizeof b - size_t(n), " %.0f s left", left);
        else std::snprintf(b + n, sizeof b - size_t(n), " %.1f min left", left / 60.0);
    }
    return b;
}

Progress::Progress(const char* what, size_t total, const char* unit)
    : what_(what), unit_(unit), total_(total), startMs_(nowMs()), enabled_(gProgress && isatty(2)) {}

Progress::~Progress() {
    if (enabled_ && lastShownMs_.load() != 0) std::fprintf(stderr, "\r\033[K");  // the stage line is the CLI's
}

void Progress::add(size_t n) {
    if (!enabled_ || total_ == 0) return;
    const size_t d = done_.fetch_add(n) + n;
    const int64_t now = nowMs();
    int64_t last = lastShownMs_.load();
    if (now - startMs_ < 2000 || now - last < 250 || !lastShownMs_.compare_exchange_strong(last, now)) return;
    std::fprintf(stderr, "\r\033[Kfelt: %s", progressLine(what_, d, total_, unit_, 1e-3 * double(now - startMs_)).c_str());
}

}  // namespace felt
