// felt-sample: writes a synthetic input image, so felt can be tried on a fresh machine without pictures.
//   felt-sample photo|checker|flat|cutout OUT.png [SIZE]
#include "samples.h"

#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
    if (argc < 3 || argc > 4) {
        std::fprintf(stderr, "usage: felt-sample photo|checker|flat|cutout OUT.png [SIZE=256]\n");
        return 2;
    }
    try {
        int n = argc == 4 ? std::atoi(argv[3]) : 256;
        if (n < 1 || n > 16384) throw felt::Error(felt::Phase::Usage, "SIZE must be 1..16384");
        felt::writeImage(argv[2], felt::samples::byName(argv[1], n, n));
        return 0;
    } catch (const felt::Error& e) {
        std::fprintf(stderr, "felt-sample: error: %s\n", e.what());
        return int(e.phase);
    }
}
