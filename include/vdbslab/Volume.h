// vdbslab: a dense CT volume as read from a scanner file, before it becomes a sparse asset.
#pragma once

#include <openvdb/math/Coord.h>
#include <openvdb/math/Mat4.h>
#include <openvdb/math/Transform.h>
#include <openvdb/math/Vec3.h>

#include <cstdint>
#include <string>
#include <vector>

namespace vdbslab {

/// A dense scalar volume in Hounsfield units.
///
/// World coordinates everywhere in vdbslab are RAS millimetres (+x Right, +y Anterior,
/// +z Superior; the NIfTI and 3D Slicer convention). Readers of LPS formats (DICOM, MetaImage,
/// NRRD through ITK) negate x and y. The voxel (i, j, k) is the sample at the voxel centre; its
/// world position is `Vec3d(i, j, k) * indexToWorld` (OpenVDB's row-vector convention: rows 0-2
/// are the world steps of the three index axes, row 3 the world position of voxel (0, 0, 0)).
struct CtVolume
{
    openvdb::Coord dims{0, 0, 0}; ///< voxels along i, j, k
    std::vector<float> hu;        ///< i fastest, then j, then k
    openvdb::math::Mat4d indexToWorld = openvdb::math::Mat4d::identity();
    std::string source; ///< file or folder it was read from (or "phantom")

    std::uint64_t voxelCount() const
    {
        return std::uint64_t(dims.x()) * std::uint64_t(dims.y()) * std::uint64_t(dims.z());
    }
    std::size_t offset(int i, int j, int k) const
    {
        return std::size_t(i) +
               std::size_t(dims.x()) * (std::size_t(j) + std::size_t(dims.y()) * std::size_t(k));
    }
    float at(int i, int j, int k) const { return hu[offset(i, j, k)]; }

    /// Millimetres between voxel centres along i, j, k.
    openvdb::Vec3d spacing() const;
    /// World (RAS mm) position of the centre of voxel (i, j, k); fractional indices allowed.
    openvdb::Vec3d indexToWorldPoint(const openvdb::Vec3d& ijk) const { return indexToWorld.transform(ijk); }
    /// The same mapping as an OpenVDB transform, for the asset's grids.
    openvdb::math::Transform::Ptr transform() const;
};

/// Builds an index-to-world matrix from spacing, origin (world position of voxel 0) and the
/// unit world directions of the i, j, k axes (all RAS).
openvdb::math::Mat4d makeIndexToWorld(const openvdb::Vec3d& spacing, const openvdb::Vec3d& origin,
                                      const openvdb::Vec3d& dirI = {1, 0, 0},
                                      const openvdb::Vec3d& dirJ = {0, 1, 0},
                                      const openvdb::Vec3d& dirK = {0, 0, 1});

/// Checks the invariants every reader guarantees (positive finite spacing, invertible transform,
/// finite HU, matching sizes) and throws InputError naming `path` otherwise.
void validateVolume(const CtVolume& volume, const std::string& path);

} // namespace vdbslab
