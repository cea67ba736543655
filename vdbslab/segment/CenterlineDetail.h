// vdbslab (internal): the pieces of the centerline computation, shared by Centerline*.cpp and tests.
#pragma once

#include <vdbslab/segment/Centerline.h>

#include <openvdb/openvdb.h>

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

namespace vdbslab::centerline_detail {

/// Trilinear interpolation at index point `ijk` between the eight voxel centres around it, of
/// value(c) for voxels c inside `bounds` (0 outside). Points not near the bounds (also NaN and
/// huge ones, which would overflow an int) give 0.
template <class Value>
double trilinear(const openvdb::Vec3d& ijk, const openvdb::CoordBBox& bounds, const Value& value)
{
    for (int a = 0; a < 3; ++a)
        if (!(ijk[a] > bounds.min()[a] - 1.0 && ijk[a] < bounds.max()[a] + 1.0)) return 0.0;
    const openvdb::Coord c0 = openvdb::Coord::floor(ijk);
    const openvdb::Vec3d f = ijk - openvdb::Vec3d(c0.x(), c0.y(), c0.z());
    double r = 0.0;
    for (int n = 0; n < 8; ++n) {
        const openvdb::Coord c = c0 + openvdb::Coord(n & 1, (n >> 1) & 1, (n >> 2) & 1);
        if (!bounds.isInside(c)) continue;
        const double w = ((n & 1) ? f.x() : 1.0 - f.x()) * (((n >> 1) & 1) ? f.y() : 1.0 - f.y()) *
                         (((n >> 2) & 1) ? f.z() : 1.0 - f.z());
        r += w * double(value(c));
    }
    return r;
}

/// One lumen component as a graph: every lumen voxel is a node, 26-connected. A dense array of
/// node ids over the component's bounding box (padded by one voxel, so that the 26 neighbours of
/// a node never fall outside the array) makes neighbour lookup one addition.
struct ComponentGraph
{
    openvdb::CoordBBox paddedBox;          ///< the id array's index bounds (inclusive)
    openvdb::Coord dims;                   ///< paddedBox.dim()
    std::vector<std::int32_t> id;          ///< node id, or -1 off the component
    std::vector<std::uint32_t> nodeOffset; ///< node -> offset into id
    std::vector<float> radius;             ///< node -> distance to the wall, mm
    std::array<std::int64_t, 26> neighbourOffset{};
    std::array<double, 26> neighbourLength{}; ///< world length of each step, mm
    openvdb::math::Transform::ConstPtr transform;

    std::size_t size() const { return nodeOffset.size(); }
    std::size_t offsetOf(const openvdb::Coord& ijk) const
    {
        const openvdb::Coord p = ijk - paddedBox.min();
        return std::size_t(p.x()) +
               std::size_t(dims.x()) * (std::size_t(p.y()) + std::size_t(dims.y()) * std::size_t(p.z()));
    }
    openvdb::Coord coordOf(std::int32_t node) const
    {
        const std::size_t o = nodeOffset[std::size_t(node)];
        const std::size_t nx = std::size_t(dims.x()), ny = std::size_t(dims.y());
        return paddedBox.min() + openvdb::Coord(int(o % nx), int((o / nx) % ny), int(o / (nx * ny)));
    }
    /// Node at an index coordinate, or -1.
    std::int32_t nodeAt(const openvdb::Coord& ijk) const
    {
        if (!paddedBox.isInside(ijk)) return -1;
        return id[offsetOf(ijk)];
    }
    /// True when the voxel nearest to the world point is in the component.
    bool insideWorld(const openvdb::Vec3d& world) const;
    /// Distance to the wall at a world point, trilinear between voxel centres (0 off the lumen).
    double radiusAtWorld(const openvdb::Vec3d& world) const;
    openvdb::Vec3d worldOf(std::int32_t node) const { return transform->indexToWorld(coordOf(node)); }
};

/// Builds the graph and the distance-to-wall field of one component.
ComponentGraph buildGraph(const openvdb::BoolGrid& component, bool threaded, Interrupter* interrupter);

/// Dijkstra's shortest-path tree from `source` under cost = length x (refRadius / radius)^p.
struct PathTree
{
    std::vector<std::int32_t> parent; ///< -1 at the source and unreached nodes
    std::vector<float> length;        ///< world length (mm) of the tree path from the source
    std::int32_t farthest = -1;       ///< the node with the largest tree length
};
PathTree shortestPathTree(const ComponentGraph& graph, std::int32_t source, double centreWeight,
                          Interrupter* interrupter);

/// The voxel path source -> target, from a tree rooted at source.
std::vector<std::int32_t> tracePath(const PathTree& tree, std::int32_t target);

/// Points at a fixed arc-length step along the smoothed path, and their arc lengths (k x step,
/// the last one the whole length).
struct ResampledPath
{
    std::vector<openvdb::Vec3d> points;
    std::vector<double> arcLengthMm;
};

/// Smooths a polyline of lumen points (local linear Gaussian regression in arc length, sigma mm)
/// while keeping every point where `inside` holds, then resamples it at `stepMm`.
ResampledPath smoothAndResample(const std::vector<openvdb::Vec3d>& points, double sigmaMm, double stepMm,
                                const std::function<bool(const openvdb::Vec3d&)>& inside);

/// Camera frames along resampled points: direction = chord over +-lookAheadMm, up = rotation
/// minimising frame by double reflection, started from the world anterior (+y) direction.
std::vector<CameraPathPoint> cameraFrames(const ResampledPath& path, double lookAheadMm);

} // namespace vdbslab::centerline_detail
