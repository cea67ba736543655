// vdbslab: defaultView, the view the renderers' front ends use when none is given.
#include <vdbslab/render/DefaultView.h>

#include <vdbslab/segment/Centerline.h>
#include <vdbslab/util/Error.h>

#include <cmath>
#include <optional>

namespace vdbslab {

CameraView defaultView(const Asset& asset)
{
    CameraView v;
    if (const std::optional<Centerline> cl = loadCenterline(asset);
        cl && !cl->paths.empty() && !cl->paths[0].empty()) {
        const CameraPathPoint& p = cl->paths[0][cl->paths[0].size() / 2];
        // Stored to 1e-6 (docs/centerline.md): made unit again.
        v.eye = p.position, v.direction = p.direction.unitSafe(), v.up = p.up.unitSafe();
        return v;
    }
    if (!asset.lumen || asset.lumen->activeVoxelCount() == 0) throw EmptyResultError("asset has no lumen");
    const openvdb::math::Transform& xf = asset.lumen->transform();
    const openvdb::CoordBBox box =
        asset.segments.empty() ? asset.lumen->evalActiveVoxelBoundingBox() : asset.segments[0].bbox;
    // Centroid of the segment's lumen, then the lumen voxel nearest to it (a curved colon's
    // centroid is usually outside the lumen).
    openvdb::Vec3d sum(0.0);
    double n = 0.0;
    for (auto it = asset.lumen->cbeginValueOn(); it; ++it)
        if (box.isInside(it.getCoord())) sum += it.getCoord().asVec3d(), n += 1.0;
    if (n == 0.0) throw EmptyResultError("asset's largest segment has no lumen voxels");
    const openvdb::Vec3d centroid = sum / n;
    openvdb::Coord best;
    double bestD = INFINITY;
    for (auto it = asset.lumen->cbeginValueOn(); it; ++it) {
        if (!box.isInside(it.getCoord())) continue;
        const double d = (xf.indexToWorld(it.getCoord()) - xf.indexToWorld(centroid)).lengthSqr();
        if (d < bestD) bestD = d, best = it.getCoord();
    }
    v.eye = xf.indexToWorld(best);
    // Principal axis (power iteration on the covariance) of the lumen within 25 mm.
    openvdb::math::Mat3d cov(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (auto it = asset.lumen->cbeginValueOn(); it; ++it) {
        const openvdb::Vec3d w = xf.indexToWorld(it.getCoord()) - v.eye;
        if (w.lengthSqr() > 25.0 * 25.0) continue;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) cov(r, c) += w[r] * w[c];
    }
    openvdb::Vec3d dir(0.3, 0.2, 1.0);
    for (int i = 0; i < 50; ++i) {
        const openvdb::Vec3d next = cov * dir;
        if (next.length() < 1e-12) break;
        dir = next.unitSafe();
    }
    v.direction = dir.unitSafe(); // the start vector when the lumen is a single voxel
    v.up = std::abs(v.direction.z()) < 0.9 ? openvdb::Vec3d(0, 0, 1) : openvdb::Vec3d(0, 1, 0);
    return v;
}

} // namespace vdbslab
