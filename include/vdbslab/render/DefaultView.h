// vdbslab: a sensible first view of an asset when the user gives no camera position, so that
// `vdbslab render`, the Python module's Asset.default_view() and host applications open on the
// same picture: inside the colon, looking along it.
#pragma once

#include <vdbslab/asset/Asset.h>

#include <openvdb/math/Vec3.h>

namespace vdbslab {

/// A camera pose in world mm (RAS), ready for Camera::eye, Camera::direction and Camera::up.
struct CameraView
{
    openvdb::Vec3d eye{0.0, 0.0, 0.0};
    openvdb::Vec3d direction{0.0, 0.0, 1.0}; ///< unit
    openvdb::Vec3d up{0.0, 0.0, 1.0};        ///< unit; may be parallel to direction
};

/// The middle of the first stored centerline path (looking along the path, its up) if the asset
/// has one, else the lumen voxel nearest the centroid of the largest segment's lumen, looking
/// along the principal axis of the lumen within 25 mm, up superior (+z) unless that is nearly
/// the view direction (then +y).
/// Throws EmptyResultError when the asset has no lumen ("asset has no lumen") or its largest
/// segment none ("asset's largest segment has no lumen voxels"): the caller must give a view.
CameraView defaultView(const Asset& asset);

} // namespace vdbslab
