// NanoVDB export (--nanovdb): <stem>.nvdb holds the .vdb's grids, `density` then `transmittance`,
// converted by NanoVDB's own nanovdb::openToNanoVDB (Debian's libnanovdb-dev, NanoVDB 32.4 of OpenVDB
// 10): the flat, pointer-free layout GPU renderers read directly. The source is the .vdb as written, so
// the values are the stored ones (half floats with --half) and the transform is the same affine lattice.
// NanoVDB has no grid metadata: density_scale, extinction_f and the rest stay in the .vdb.
//
// Uncompressed (Codec::NONE): a reader maps the grids straight into memory, and NanoVDB's ZIP/BLOSC codecs
// would add a link dependency for a file that is already sparse. Each grid carries NanoVDB's full checksum.
#include "felt.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/Stream.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <ext/stdio_filebuf.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <istream>
#include <mutex>
#include <ostream>
#include <vector>

namespace felt {

void writeNanoVdb(const OutputPath& out, const OutputPath& vdb) {
    const std::string& path = out.path;
    static std::once_flag once;
    try {
        std::call_once(once, [] { openvdb::initialize(); });
        // The .vdb read back through the descriptor it was written with (its temporary's name could hold
        // another file by now), as a stream: io::File wants a name. Not delay-loaded, which for a stream
        // would copy it to a temporary file first.
        const int in = vdb.fd >= 0 ? fcntl(vdb.fd, F_DUPFD_CLOEXEC, 0) : ::open(vdb.path.c_str(), O_RDONLY | O_CLOEXEC);
        if (in < 0 || lseek(in, 0, SEEK_SET) != 0) {
            const int err = errno;
            if (in >= 0) ::close(in);
            throw Error(Phase::Output, "cannot write '" + path + "': cannot read '" + vdb.path + "': " + std::strerror(err));
        }
        openvdb::GridPtrVecPtr grids;
        {
            __gnu_cxx::stdio_filebuf<char> buf(in, std::ios::in | std::ios::binary);  // closes in
            std::istream is(&buf);
            grids = openvdb::io::Stream(is, /*delayLoad=*/false).getGrids();  // in file order: density first
        }

        std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
        for (const openvdb::GridBase::Ptr& g : *grids) {
            const openvdb::FloatGrid::Ptr f = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
            if (!f) throw Error(Phase::Internal, "'" + vdb.path + "': grid '" + g->getName() + "' is not a float grid");
            // A full checksum (NanoVDB's default covers only the upper nodes): nanovdb_validate and a
            // reader's validation then catch a flipped byte anywhere in the voxels.
            handles.push_back(nanovdb::openToNanoVDB(*f, nanovdb::StatsMode::Default, nanovdb::ChecksumMode::Full));
        }
        // Streamed (writeGrids seeks back to write its header) through the temporary's own descriptor,
        // not into memory: the grids are already there once.
        __gnu_cxx::stdio_filebuf<char> buf(openOutput(out), std::ios::out | std::ios::binary);  // closes it
        std::ostream os(&buf);
        nanovdb::io::writeGrids(os, handles, nanovdb::io::Codec::NONE);
        os.flush();
        if (!os || !buf.close()) throw Error(Phase::Output, "cannot write '" + path + "'");
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {  // OpenVDB's and NanoVDB's exceptions too
        throw Error(Phase::Output, "cannot write '" + path + "': " + e.what());
    }
}

}  // namespace felt
