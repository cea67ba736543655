// vdbslab: exact Euclidean distance transform of a binary mask on an anisotropic grid.
//
// Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled Functions" (Theory of Computing 8,
// 2012): separable lower envelope of parabolas, O(N) per axis. Hand-written because OpenVDB's
// distance tools (FastSweeping, LevelSetRebuild) assume cubic voxels (they read voxelSize()[0])
// and build narrow bands, while CT spacing is anisotropic and we need exact interior distances.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace vdbslab {

/// A dense mask over a box of the index space, i fastest.
struct DenseMask
{
    openvdb::CoordBBox box;       ///< inclusive index bounds
    std::vector<std::uint8_t> on; ///< box.volume() flags

    openvdb::Coord dims() const { return box.dim(); }
    std::size_t offset(const openvdb::Coord& ijk) const
    {
        const openvdb::Coord d = box.dim(), p = ijk - box.min();
        return std::size_t(p.x()) +
               std::size_t(d.x()) * (std::size_t(p.y()) + std::size_t(d.y()) * std::size_t(p.z()));
    }
};

/// For every voxel of the box with `on` set, the distance in millimetres to the centre of the
/// nearest voxel that is off (voxels outside the box count as off); 0 for off voxels.
/// `spacingMm` is the distance between voxel centres along i, j, k.
std::vector<float> distanceToOff(const DenseMask& mask, const openvdb::Vec3d& spacingMm,
                                 bool threaded = true);

} // namespace vdbslab
