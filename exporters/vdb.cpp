// OpenVDB export of the shadow grid: `density` (fog volume) and `transmittance`, two float grids on one
// affine transform, in the fibers' world frame (metres, +Y up), so the volume overlays the glTF exactly.
#include "felt.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <openvdb/tools/Prune.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>
#include <filesystem>
#include <mutex>
#include <sstream>

namespace felt {

namespace {

// OpenVDB voxel (i, j, K) is centred on index point (i, j, K); our lattice cell (i, j, K) on (i+0.5, ...)
// of worldFromIndex(). OpenVDB multiplies row vectors (p' = p M), so the axes are the matrix rows and the
// translation its last row. A pure rotation x uniform scale + translation: an AffineMap, no frustum.
openvdb::math::Transform::Ptr latticeTransform(const ShadowGrid& g) {
    // Re-orthonormalised in double: the float axes are orthonormal to ~1e-7, and OpenVDB's ray tools
    // (vdb_render) insist on a uniform scale to ~1e-8. The change moves voxels by well under a micrometre.
    const glm::dvec3 W = glm::normalize(glm::dvec3(g.axisW));
    const glm::dvec3 V = glm::normalize(glm::dvec3(g.axisV) - glm::dot(glm::dvec3(g.axisV), W) * W);
    const glm::dvec3 U = glm::cross(V, W);
    const glm::dvec3 o = glm::dvec3(g.origin) + 0.5 * double(g.voxel) * (U + V + W);
    // AffineMap::hasUniformScale() normalises by cbrt(det) and then asks det == 1 within 1e-15: rounding
    // can miss that by an ulp or two. Nudging the voxel size in its last bits (1e-14 relative at most,
    // far below a float's resolution) until OpenVDB agrees is deterministic and invisible.
    double voxel = double(g.voxel);
    openvdb::math::Mat4d m;
    for (int attempt = 0; attempt < 64; ++attempt, voxel = std::nextafter(voxel, 1.0)) {
        const glm::dvec3 u = U * voxel, v = V * voxel, w = W * voxel;
        m = openvdb::math::Mat4d(u.x, u.y, u.z, 0.0,
                                 v.x, v.y, v.z, 0.0,
                                 w.x, w.y, w.z, 0.0,
                                 o.x, o.y, o.z, 1.0);
        if (openvdb::math::AffineMap(m).hasUniformScale()) break;
    }
    return openvdb::math::Transform::createLinearTransform(m);
}

openvdb::Vec3d vec3d(glm::vec3 v) { return {double(v.x), double(v.y), double(v.z)}; }

// OpenVDB stamps every file with a random UUID (36 ASCII characters at byte 21 of the header, after the
// magic, version numbers and grid-offsets flag), so two runs with the same seed would differ. Same seed
// must mean same bytes: the UUID is replaced by one hashed from the rest of the file (RFC 9562 version 8,
// "custom"), which still tells different files apart. Left alone if the header is not as expected.
void makeUuidDeterministic(std::string& bytes) {
    constexpr size_t kAt = 21, kLen = 36;
    const bool looksLikeUuid = bytes.size() > kAt + kLen && bytes[kAt + 8] == '-' && bytes[kAt + 13] == '-' &&
                               bytes[kAt + 18] == '-' && bytes[kAt + 23] == '-';
    if (!looksLikeUuid) return;
    uint64_t h1 = 0xcbf29ce484222325ULL, h2 = 0x84222325cbf29ce4ULL;  // two FNV-1a streams
    for (size_t i = 0; i < bytes.size(); ++i) {
        if (i >= kAt && i < kAt + kLen) continue;
        const unsigned char b = static_cast<unsigned char>(bytes[i]);
        h1 = (h1 ^ b) * 0x100000001b3ULL;
        h2 = (h2 ^ b) * 0x100000001b3ULL + 0x9e3779b97f4a7c15ULL;
    }
    h1 = (h1 & ~0xf000ULL) | 0x8000ULL;                        // version nibble: 8
    h2 = (h2 & 0x3fffffffffffffffULL) | 0x8000000000000000ULL;  // RFC variant
    char uuid[40];
    std::snprintf(uuid, sizeof uuid, "%08x-%04x-%04x-%04x-%012llx", unsigned(h1 >> 32), unsigned((h1 >> 16) & 0xffff),
                  unsigned(h1 & 0xffff), unsigned(h2 >> 48), (unsigned long long)(h2 & 0xffffffffffffULL));
    bytes.replace(kAt, kLen, uuid, kLen);
}

// io::File::write opens its own std::ofstream and never looks at its state again (OpenVDB 10): a failed
// write (a full disk, a file-size limit) left a truncated file and no error. The same Archive::write
// (protected, hence the subclass) into memory instead; writeFileBytes then checks every real write.
class VdbFile : public openvdb::io::File {
public:
    using File::File;
    std::string encode(const openvdb::GridCPtrVec& grids) const {
        std::ostringstream os(std::ios_base::out | std::ios_base::binary);
        Archive::write(os, grids, /*seekable=*/true, openvdb::MetaMap());
        if (!os) throw Error(Phase::Internal, "OpenVDB could not encode the grids");
        return std::move(os).str();
    }
};

}  // namespace

void writeVdb(const OutputPath& out, const ShadowGrid& grid, const FiberSet& fibers, const Settings& s, const CellBox* own) {
    const std::string& path = out.path;
    static std::once_flag once;
    try {
        std::call_once(once, [] { openvdb::initialize(); });

        const auto xform = latticeTransform(grid);
        openvdb::FloatGrid::Ptr density = openvdb::FloatGrid::create(0.0f);
        openvdb::FloatGrid::Ptr trans = openvdb::FloatGrid::create(1.0f);
        density->setTransform(xform);
        trans->setTransform(xform);  // the same transform object: one lattice for both grids
        density->setName("density");
        trans->setName("transmittance");
        density->setGridClass(openvdb::GRID_FOG_VOLUME);
        trans->setGridClass(openvdb::GRID_UNKNOWN);

        // Fog volumes hold values in [0, 1]: density is divided by its maximum, which the metadata keeps as
        // density_scale (density = stored value x density_scale).
        const size_t cells = grid.density.size();
        // A tile's (own): only the cells whose centres lie in its box, in the whole lattice's coordinates
        // (ShadowGrid::offset), so that the tiles' files together are the whole piece's cells.
        auto owned = [&](int i, int j, int K) {
            if (!own) return true;
            const glm::vec3 c = grid.origin + grid.voxel * ((float(i + grid.offset.x) + 0.5f) * grid.axisU +
                                                            (float(j + grid.offset.y) + 0.5f) * grid.axisV + (float(K) + 0.5f) * grid.axisW);
            return c.x >= own->lo.x && c.x < own->hi.x && c.y >= own->lo.y && c.y < own->hi.y;
        };
        float densityMax = 0.0f;
        if (!own)
            for (size_t c = 0; c < cells; ++c) densityMax = std::max(densityMax, grid.density[c]);
        else
            for (int j = 0; j < grid.dims.y; ++j)
                for (int i = 0; i < grid.dims.x; ++i) {
                    const ShadowGrid::Column& col = grid.columns[grid.column(i, j)];
                    for (int K = col.lo; K <= col.hi; ++K)
                        if (owned(i, j, K)) densityMax = std::max(densityMax, grid.density[size_t(col.base + K)]);
                }
        const float inv = densityMax > 0.0f ? 1.0f / densityMax : 0.0f;

        // Sparse: only cells that differ from the background become active voxels. Transmittance is stored
        // in each light column's window, i.e. where the felt is; the shadow the felt casts on empty space
        // below the window is not (it reads as background 1 there).
        constexpr float kTransTolerance = 1e-5f;
        {
            auto da = density->getAccessor();
            auto ta = trans->getAccessor();
            const bool withT = grid.transmittance.size() == cells;
            // In storage order (K fastest): the grid is read once, front to back.
            for (int j = 0; j < grid.dims.y; ++j)
                for (int i = 0; i < grid.dims.x; ++i) {
                    const ShadowGrid::Column& col = grid.columns[grid.column(i, j)];
                    for (int K = col.lo; K <= col.hi; ++K) {
                        if (own && !owned(i, j, K)) continue;
                        const openvdb::Coord ijk(i + grid.offset.x, j + grid.offset.y, K);
                        const size_t cell = size_t(col.base + K);
                        const float d = grid.density[cell];
                        // Below 1e-6 of the maximum is the trilinear kernel's rounding dust: background.
                        const float dn = std::min(d * inv, 1.0f);
                        if (dn > 1e-6f) da.setValue(ijk, dn);
                        if (withT) {
                            const float t = grid.transmittance[cell];
                            if (t < 1.0f - kTransTolerance) ta.setValue(ijk, std::clamp(t, 0.0f, 1.0f));
                        }
                    }
                }
        }
        // Tolerance pruning: uniform blocks (8^3 leaves and up) collapse to tiles.
        openvdb::tools::prune(density->tree(), 0.0f);
        openvdb::tools::prune(trans->tree(), kTransTolerance);

        for (openvdb::FloatGrid::Ptr g : {density, trans}) {
            g->setCreator(std::string("felt ") + kVersion);
            g->insertMeta("units", openvdb::StringMetadata("metres"));
            g->insertMeta("up_axis", openvdb::StringMetadata("+Y"));
            g->insertMeta("light_direction", openvdb::Vec3DMetadata(vec3d(glm::normalize(s.shadow.lightDir))));
            g->insertMeta("ambient", openvdb::Vec3DMetadata(vec3d(s.light.ambient)));
            g->insertMeta("diffuse", openvdb::Vec3DMetadata(vec3d(s.light.diffuse)));
            g->insertMeta("source_image", openvdb::StringMetadata(std::filesystem::path(s.input).filename().string()));
            g->insertMeta("strand_count", openvdb::Int64Metadata(int64_t(fibers.fiberCount())));
            g->insertMeta("self_shadow", openvdb::BoolMetadata(s.shadow.enabled));
            // density (1/m^2, fiber length per volume) = stored value * density_scale
            g->insertMeta("density_scale", openvdb::DoubleMetadata(double(densityMax)));
            g->insertMeta("density_units", openvdb::StringMetadata("fiber metres per cubic metre (1/m^2)"));
            // T = exp(-f * integral of density along the light): Eq. 1 (corrected) with f in metres
            g->insertMeta("extinction_f", openvdb::DoubleMetadata(double(grid.extinction)));
            g->insertMeta("voxel_size", openvdb::DoubleMetadata(double(grid.voxel)));
            if (s.exporter.halfFloat) g->setSaveFloatAsHalf(true);
        }

        VdbFile file(path);
        uint32_t compression = openvdb::io::COMPRESS_ACTIVE_MASK;
        compression |= openvdb::io::Archive::hasBloscCompression() ? openvdb::io::COMPRESS_BLOSC : openvdb::io::COMPRESS_ZIP;
        file.setCompression(compression);
        std::string bytes = file.encode({density, trans});  // density first
        makeUuidDeterministic(bytes);
        writeFileBytes(out, bytes.data(), bytes.size());  // through the descriptor; the name is not reopened
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {  // OpenVDB's exceptions too
        throw Error(Phase::Output, "cannot write '" + path + "': " + e.what());
    }
}

}  // namespace felt

namespace felt {

// The tiles' .vdb files (each its own cells of the whole lattice, on the whole lattice's transform) as one:
// their voxels copied, the density brought to the whole piece's maximum (each tile's is stored over its
// own, density_scale).
void mergeVdb(const OutputPath& out, const std::vector<std::string>& tiles, int64_t strands) {
    static std::once_flag once;
    try {
        std::call_once(once, [] { openvdb::initialize(); });
        struct Tile { openvdb::FloatGrid::Ptr density, trans; double scale = 0.0; };
        std::vector<Tile> in;
        double scale = 0.0;
        for (const std::string& path : tiles) {
            openvdb::io::File f(path);
            f.open(false);
            Tile t;
            t.density = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("density"));
            t.trans = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("transmittance"));
            f.close();
            if (!t.density || !t.trans) throw Error(Phase::Input, "'" + path + "' has no float density and transmittance grids");
            t.scale = t.density->metaValue<double>("density_scale");
            scale = std::max(scale, t.scale);
            in.push_back(std::move(t));
        }
        if (in.empty()) throw Error(Phase::Internal, "no tiles to merge");
        openvdb::FloatGrid::Ptr density = openvdb::FloatGrid::create(0.0f), trans = openvdb::FloatGrid::create(1.0f);
        density->setTransform(in[0].density->transformPtr());
        trans->setTransform(in[0].density->transformPtr());
        for (const Tile& t : in) {
            auto da = density->getAccessor();
            auto ta = trans->getAccessor();
            const float k = scale > 0.0 ? float(t.scale / scale) : 0.0f;
            // writeVdb's threshold, on the whole piece's scale: a tile's own maximum is below the whole's,
            // so its file keeps voxels the whole piece's leaves out.
            for (auto it = t.density->cbeginValueOn(); it; ++it)
                if (it.isVoxelValue())
                    if (const float v = std::min(*it * k, 1.0f); v > 1e-6f) da.setValue(it.getCoord(), v);
            for (auto it = t.trans->cbeginValueOn(); it; ++it)
                if (it.isVoxelValue()) ta.setValue(it.getCoord(), *it);
        }
        constexpr float kTransTolerance = 1e-5f;
        openvdb::tools::prune(density->tree(), 0.0f);
        openvdb::tools::prune(trans->tree(), kTransTolerance);
        // The tiles' metadata (the first's: every tile's light, units and source are the same), with the
        // whole piece's density scale and strands.
        for (auto [g, from] : {std::pair{density, in[0].density}, std::pair{trans, in[0].trans}}) {
            for (auto m = from->beginMeta(); m != from->endMeta(); ++m) g->insertMeta(m->first, *m->second);
            g->setName(from->getName());
            g->setGridClass(from->getGridClass());
            g->insertMeta("density_scale", openvdb::DoubleMetadata(scale));
            g->insertMeta("strand_count", openvdb::Int64Metadata(strands));
            g->setSaveFloatAsHalf(from->saveFloatAsHalf());
        }
        VdbFile file(out.path);
        uint32_t compression = openvdb::io::COMPRESS_ACTIVE_MASK;
        compression |= openvdb::io::Archive::hasBloscCompression() ? openvdb::io::COMPRESS_BLOSC : openvdb::io::COMPRESS_ZIP;
        file.setCompression(compression);
        std::string bytes = file.encode({density, trans});
        makeUuidDeterministic(bytes);
        writeFileBytes(out, bytes.data(), bytes.size());
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw Error(Phase::Input, "cannot merge the tiles' .vdb files: " + std::string(e.what()));
    }
}

}  // namespace felt
