// felt_touch: what memory costs on this machine, apart from felt. For N million 12-byte vertices (felt's
// positions at the bench's sizes: 8.65, 34.6 and 138.4 at 256, 512 and 1024) it times three parallel
// passes, in ns a vertex: writing fresh memory (each page's first touch: the kernel's fault and zeroing,
// and on a VM the host's), reading it into a second fresh array, and the same pass again over pages
// already touched. If the machine scaled linearly the rows would agree; issue "cost that grows linearly"
// measured felt against them.
//   felt_touch [--no-thp] MILLIONS...
#include "util.h"

#include <sys/mman.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

using namespace felt;

namespace {

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

float* fresh(size_t bytes, bool thp) {
    constexpr size_t kHuge = size_t(2) << 20;
    float* p = static_cast<float*>(std::aligned_alloc(kHuge, (bytes + kHuge - 1) / kHuge * kHuge));
    if (!p) std::exit(1);
    if (thp) madvise(p, bytes, MADV_HUGEPAGE);  // as felt's BigArray does
    return p;
}

}  // namespace

int main(int argc, char** argv) {
    bool thp = true;
    std::vector<double> sizes;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--no-thp")) thp = false;
        else sizes.push_back(std::atof(argv[i]));
    }
    if (sizes.empty()) sizes = {8.65, 34.6, 138.4};
    std::printf("felt_touch: %s, ns a vertex (12 bytes)\n| vertices | write fresh | read into fresh | again, touched |\n|---|---|---|---|\n",
                thp ? "transparent huge pages asked for" : "4 KiB pages");
    for (double m : sizes) {
        const size_t n = size_t(m * 1e6);
        float* p = fresh(n * 12, thp);
        double t0 = now();
        parallelFor(0, n, [&](size_t b, size_t e) {
            for (size_t i = b; i < e; ++i) {
                const float x = std::sin(float(i) * 1e-3f);
                p[3 * i] = x, p[3 * i + 1] = x * x, p[3 * i + 2] = std::exp2(x);
            }
        }, 4096);
        double t1 = now();
        float* q = fresh(n * 4, thp);
        parallelFor(0, n, [&](size_t b, size_t e) {
            for (size_t i = b; i < e; ++i) q[i] = std::exp2(-p[3 * i] * p[3 * i + 1]) + p[3 * i + 2];
        }, 4096);
        double t2 = now();
        parallelFor(0, n, [&](size_t b, size_t e) {
            for (size_t i = b; i < e; ++i) q[i] += std::exp2(-p[3 * i] * p[3 * i + 1]);
        }, 4096);
        double t3 = now();
        double sum = 0;
        for (size_t i = 0; i < n; i += 4096) sum += q[i];
        std::printf("| %.2f M | %.2f | %.2f | %.2f |%s\n", m, (t1 - t0) / double(n) * 1e9, (t2 - t1) / double(n) * 1e9,
                    (t3 - t2) / double(n) * 1e9, sum == 12345.678 ? " " : "");
        std::free(p);
        std::free(q);
    }
    return 0;
}
