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
#include <openvdb/io/File.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <fstream>
#include <mutex>
#include <vector>

namespace felt {

void writeNanoVdb(const std::string& path, const std::string& vdbPath) {
    static std::once_flag once;
    try {
        std::call_once(once, [] { openvdb::initialize(); });
        openvdb::io::File file(vdbPath);
        file.open();
        openvdb::GridPtrVecPtr grids = file.getGrids();  // in file order: density first
        file.close();

        std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
        for (const openvdb::GridBase::Ptr& g : *grids) {
            const openvdb::FloatGrid::Ptr f = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
            if (!f) throw Error(Phase::Internal, "'" + vdbPath + "': grid '" + g->getName() + "' is not a float grid");
            // A full checksum (NanoVDB's default covers only the upper nodes): nanovdb_validate and a
            // reader's validation then catch a flipped byte anywhere in the voxels.
            handles.push_back(nanovdb::openToNanoVDB(*f, nanovdb::StatsMode::Default, nanovdb::ChecksumMode::Full));
        }
        std::ofstream os(path, std::ios::out | std::ios::binary | std::ios::trunc);
        if (!os) throw Error(Phase::Output, "cannot write '" + path + "'");
        nanovdb::io::writeGrids(os, handles, nanovdb::io::Codec::NONE);
        os.close();
        if (!os) throw Error(Phase::Output, "cannot write '" + path + "'");
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {  // OpenVDB's and NanoVDB's exceptions too
        throw Error(Phase::Output, "cannot write '" + path + "': " + e.what());
    }
}

}  // namespace felt
