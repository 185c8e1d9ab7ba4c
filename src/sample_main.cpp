// felt-sample: writes a synthetic input, so felt can be tried on a fresh machine without pictures or
// models, and the repository ships no binaries.
//   felt-sample photo|checker|flat|cutout|halves|disc|swirl OUT.png [SIZE=256]
//   felt-sample sphere|torus|cube|mirrored|eyes OUT.glb|OUT.obj|OUT.ply [SEGMENTS=64]
#include "samples.h"

#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
    if (argc < 3 || argc > 4) {
        std::fprintf(stderr, "usage: felt-sample photo|checker|flat|cutout|halves|disc|swirl OUT.png [SIZE=256]\n"
                             "       felt-sample sphere|torus|cube|mirrored|eyes OUT.glb|OUT.obj|OUT.ply [SEGMENTS=64]\n");
        return 2;
    }
    try {
        using namespace felt;
        if (samples::isModelName(argv[1])) {
            const int n = argc == 4 ? std::atoi(argv[3]) : 64;
            if (n < 4 || n > 4096) throw Error(Phase::Usage, "SEGMENTS must be 4..4096");
            samples::writeModelAs(argv[2], samples::modelByName(argv[1], n));
            return 0;
        }
        const int n = argc == 4 ? std::atoi(argv[3]) : 256;
        if (n < 1 || n > 16384) throw Error(Phase::Usage, "SIZE must be 1..16384");
        writeImage(argv[2], samples::byName(argv[1], n, n));
        return 0;
    } catch (const felt::Error& e) {
        std::fprintf(stderr, "felt-sample: error: %s\n", e.what());
        return int(e.phase);
    }
}
