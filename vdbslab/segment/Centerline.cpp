// Centerline of the colon lumen: penalised minimum-cost path between the two ends of each lumen
// component (TEASAR-style, Sato et al., "TEASAR: tree-structure extraction algorithm for accurate
// and robust skeletons", Pacific Graphics 2000), then smoothed, resampled and framed
// (CenterlinePath.cpp).
//
// Why hand-written parts: OpenVDB gives us the components (tools::segmentActiveVoxels) and the
// grid types, but has no graph shortest-path tool, and its distance tools assume cubic voxels
// (CT is anisotropic), so the wall distance comes from our exact anisotropic EDT over each
// component's bounding box. Dijkstra runs on a compact node numbering (an int32 id per voxel of
// the padded box) with a binary heap: a 512^3 colon (~10 M lumen voxels) takes a few seconds.
#include "segment/CenterlineDetail.h"

#include <vdbslab/segment/DistanceTransform.h>
#include <vdbslab/util/Error.h>

#include <openvdb/tools/LevelSetUtil.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <sstream>

namespace vdbslab {
namespace centerline_detail {

using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::Vec3d;

namespace {

/// Throws ResourceError when a dense array over `box` would not be indexable by int32.
void checkDenseBox(const CoordBBox& box, const char* what)
{
    const Coord d = box.dim();
    const std::uint64_t n = std::uint64_t(d.x()) * std::uint64_t(d.y()) * std::uint64_t(d.z());
    if (n >= std::uint64_t(std::numeric_limits<std::int32_t>::max()))
        throw ResourceError(std::string(what) + " bounding box too large (" + std::to_string(n) + " voxels)");
}

/// The grid's active voxels (tiles included) as a dense mask over `box`.
DenseMask denseMaskOf(const openvdb::BoolGrid& grid, const CoordBBox& box)
{
    DenseMask mask;
    mask.box = box;
    mask.on.assign(std::size_t(box.volume()), 0);
    for (auto it = grid.cbeginValueOn(); it; ++it) {
        CoordBBox b;
        it.getBoundingBox(b); // a single voxel or a whole tile
        b.intersect(box);
        for (auto c = b.begin(); c; ++c) mask.on[mask.offset(*c)] = 1;
    }
    return mask;
}

} // namespace

ComponentGraph buildGraph(const openvdb::BoolGrid& component, bool threaded, Interrupter* interrupter)
{
    ComponentGraph g;
    g.transform = component.transformPtr();
    const CoordBBox box = component.evalActiveVoxelBoundingBox();
    if (box.empty()) return g;
    g.paddedBox = box;
    g.paddedBox.expand(1);
    g.dims = g.paddedBox.dim();
    checkDenseBox(g.paddedBox, "centerline: lumen component");
    const std::uint64_t padded = std::uint64_t(g.paddedBox.volume());

    const DenseMask mask = denseMaskOf(component, box);
    checkInterrupt(interrupter);
    const std::vector<float> dist = distanceToOff(mask, component.voxelSize(), threaded);
    checkInterrupt(interrupter);

    g.id.assign(std::size_t(padded), -1);
    const Coord d = mask.dims();
    for (int k = 0; k < d.z(); ++k)
        for (int j = 0; j < d.y(); ++j)
            for (int i = 0; i < d.x(); ++i) {
                const std::size_t o =
                    std::size_t(i) + std::size_t(d.x()) * (std::size_t(j) + std::size_t(d.y()) * k);
                if (!mask.on[o]) continue;
                const std::size_t po = g.offsetOf(box.min() + Coord(i, j, k));
                g.id[po] = std::int32_t(g.nodeOffset.size());
                g.nodeOffset.push_back(std::uint32_t(po));
                g.radius.push_back(dist[o]);
            }

    const Vec3d origin = g.transform->indexToWorld(Vec3d(0.0));
    int n = 0;
    for (int dk = -1; dk <= 1; ++dk)
        for (int dj = -1; dj <= 1; ++dj)
            for (int di = -1; di <= 1; ++di) {
                if (di == 0 && dj == 0 && dk == 0) continue;
                g.neighbourOffset[n] = di + std::int64_t(g.dims.x()) * (dj + std::int64_t(g.dims.y()) * dk);
                g.neighbourLength[n] = (g.transform->indexToWorld(Vec3d(di, dj, dk)) - origin).length();
                ++n;
            }
    return g;
}

bool ComponentGraph::insideWorld(const Vec3d& world) const
{
    const Vec3d ijk = transform->worldToIndex(world);
    return nodeAt(Coord::round(ijk)) >= 0;
}

double ComponentGraph::radiusAtWorld(const Vec3d& world) const
{
    return trilinear(transform->worldToIndex(world), paddedBox, [&](const Coord& c) {
        const std::int32_t node = id[offsetOf(c)];
        return node < 0 ? 0.0f : radius[std::size_t(node)];
    });
}

PathTree shortestPathTree(const ComponentGraph& g, std::int32_t source, double centreWeight,
                          Interrupter* interrupter)
{
    const std::size_t n = g.size();
    // Penalty per node, normalised by the component's largest radius so that costs stay near the
    // path length in wide parts; the ratio between two radii is what keeps the path central.
    const float maxRadius = *std::max_element(g.radius.begin(), g.radius.end());
    std::vector<float> weight(n);
    for (std::size_t i = 0; i < n; ++i)
        weight[i] = float(std::pow(double(maxRadius) / std::max(double(g.radius[i]), 1e-6), centreWeight));

    PathTree tree;
    tree.parent.assign(n, -1);
    tree.length.assign(n, 0.0f);
    std::vector<double> cost(n, std::numeric_limits<double>::infinity());
    std::vector<std::uint8_t> done(n, 0);
    using Entry = std::pair<double, std::int32_t>;
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
    cost[std::size_t(source)] = 0.0;
    heap.push({0.0, source});
    std::size_t settled = 0;
    float best = -1.0f;
    while (!heap.empty()) {
        const auto [c, a] = heap.top();
        heap.pop();
        if (done[std::size_t(a)]) continue;
        done[std::size_t(a)] = 1;
        // Ties broken by the lower node id: deterministic, as the whole search is sequential.
        if (tree.length[std::size_t(a)] > best) {
            best = tree.length[std::size_t(a)];
            tree.farthest = a;
        }
        if ((++settled & 0xFFFF) == 0) checkInterrupt(interrupter, int(100 * settled / n));
        const std::int64_t oa = g.nodeOffset[std::size_t(a)];
        const double wa = weight[std::size_t(a)];
        for (int k = 0; k < 26; ++k) {
            const std::int32_t b = g.id[std::size_t(oa + g.neighbourOffset[k])];
            if (b < 0 || done[std::size_t(b)]) continue;
            const double nc = c + g.neighbourLength[k] * 0.5 * (wa + weight[std::size_t(b)]);
            if (nc < cost[std::size_t(b)]) {
                cost[std::size_t(b)] = nc;
                tree.parent[std::size_t(b)] = a;
                tree.length[std::size_t(b)] = tree.length[std::size_t(a)] + float(g.neighbourLength[k]);
                heap.push({nc, b});
            }
        }
    }
    return tree;
}

std::vector<std::int32_t> tracePath(const PathTree& tree, std::int32_t target)
{
    std::vector<std::int32_t> path;
    for (std::int32_t v = target; v >= 0; v = tree.parent[std::size_t(v)]) path.push_back(v);
    std::reverse(path.begin(), path.end());
    return path;
}

} // namespace centerline_detail

namespace {

using namespace centerline_detail;
using openvdb::Coord;
using openvdb::Vec3d;

/// The lumen component nearest to a world point (the voxel holding it, else the nearest lumen
/// voxel within 3 voxels), and that voxel's node.
std::pair<int, std::int32_t> locate(const std::vector<ComponentGraph>& graphs, const Vec3d& world,
                                    const char* name)
{
    int bestGraph = -1;
    std::int32_t bestNode = -1;
    double bestDist = std::numeric_limits<double>::infinity();
    for (int gi = 0; gi < int(graphs.size()); ++gi) {
        const ComponentGraph& g = graphs[std::size_t(gi)];
        const Vec3d ijk = g.transform->worldToIndex(world);
        if (!(std::abs(ijk.x()) < 1e9 && std::abs(ijk.y()) < 1e9 && std::abs(ijk.z()) < 1e9))
            continue; // far outside any grid (and beyond int: Coord::round would be undefined)
        const Coord c = Coord::round(ijk);
        for (int dk = -3; dk <= 3; ++dk)
            for (int dj = -3; dj <= 3; ++dj)
                for (int di = -3; di <= 3; ++di) {
                    const std::int32_t node = g.nodeAt(c + Coord(di, dj, dk));
                    if (node < 0) continue;
                    const double d = (g.worldOf(node) - world).length();
                    if (d < bestDist) {
                        bestDist = d;
                        bestGraph = gi;
                        bestNode = node;
                    }
                }
    }
    if (bestGraph < 0) {
        std::ostringstream s;
        s << "the " << name << " point (" << world.x() << ", " << world.y() << ", " << world.z()
          << ") mm is not inside the lumen";
        throw InputError("centerline endpoints", s.str());
    }
    return {bestGraph, bestNode};
}

/// Cuts the part of each end that runs from the last medial point to the wall. The farthest
/// voxel lies on the wall of the blind end; the path reaches it along the axis and then goes
/// straight to it from the centre of the end cap, where the remaining length equals the wall
/// distance. So we cut where the length to the end first exceeds the radius (plus a voxel for
/// the discretisation): the path then ends at the centre of the last inscribed sphere, the
/// end of the medial axis, instead of on the wall (where no camera could be).
std::vector<std::int32_t> trimEnds(const ComponentGraph& g, std::vector<std::int32_t> voxels)
{
    if (voxels.size() < 3) return voxels;
    const Vec3d vs = g.transform->voxelSize();
    const double slack = std::max({vs.x(), vs.y(), vs.z()});
    std::vector<double> s(voxels.size(), 0.0);
    for (std::size_t i = 1; i < voxels.size(); ++i)
        s[i] = s[i - 1] + (g.worldOf(voxels[i]) - g.worldOf(voxels[i - 1])).length();
    const double total = s.back();
    std::size_t first = 0, last = voxels.size() - 1;
    // Stop at the first point that fails: a wider part further in (the rectal ampulla after the
    // anal canal) must not be mistaken for the end cap.
    while (first + 1 < voxels.size() && s[first + 1] <= g.radius[std::size_t(voxels[first + 1])] + slack)
        ++first;
    while (last > 0 && total - s[last - 1] <= g.radius[std::size_t(voxels[last - 1])] + slack) --last;
    if (first >= last) { // a blob rather than a tube: keep the middle voxel twice
        const std::int32_t mid = voxels[voxels.size() / 2];
        return {mid, mid};
    }
    return std::vector<std::int32_t>(voxels.begin() + std::ptrdiff_t(first),
                                     voxels.begin() + std::ptrdiff_t(last) + 1);
}

std::vector<CameraPathPoint> finishPath(const ComponentGraph& g, const std::vector<std::int32_t>& voxels,
                                        const CenterlineOptions& options, bool orientUpward)
{
    std::vector<Vec3d> pts;
    pts.reserve(voxels.size());
    for (std::int32_t v : voxels) pts.push_back(g.worldOf(v));
    if (orientUpward && pts.size() > 1 && pts.front().z() > pts.back().z())
        std::reverse(pts.begin(), pts.end());

    const Vec3d vs = g.transform->voxelSize();
    const double sigma =
        options.smoothingMm > 0.0 ? options.smoothingMm : 2.0 * std::max({vs.x(), vs.y(), vs.z()});
    const ResampledPath resampled =
        smoothAndResample(pts, sigma, options.stepMm, [&](const Vec3d& p) { return g.insideWorld(p); });
    std::vector<CameraPathPoint> frames = cameraFrames(resampled, options.lookAheadMm);
    for (CameraPathPoint& p : frames) p.radiusMm = g.radiusAtWorld(p.position);
    return frames;
}

} // namespace

Centerline computeCenterline(const openvdb::BoolGrid& lumen, const CenterlineOptions& options)
{
    // Here, not only in the CLI, so that every caller gets them (CenterlineRange).
    const auto check = [](double v, const CenterlineRange& range, const char* what, const char* unit) {
        if (range.contains(v)) return;
        std::ostringstream s;
        s << what << " must be in [" << range.lo << ", " << range.hi << "]" << unit;
        throw InputError("centerline options", s.str());
    };
    check(options.stepMm, kCenterlineStepMm, "the step", " mm");
    check(options.smoothingMm, kCenterlineSmoothingMm, "the smoothing sigma", " mm");
    check(options.lookAheadMm, kCenterlineLookAheadMm, "the look-ahead", " mm");
    check(options.centreWeight, kCenterlineCentreWeight, "the centre weight", "");
    if (options.from.has_value() != options.to.has_value())
        throw InputError("centerline endpoints", "give both endpoints or neither");
    for (const std::optional<openvdb::Vec3d>& p : {options.from, options.to})
        if (p && !(std::isfinite(p->x()) && std::isfinite(p->y()) && std::isfinite(p->z())))
            throw InputError("centerline endpoints", "an endpoint is not a finite point");
    if (lumen.activeVoxelCount() == 0) throw EmptyResultError("centerline: the lumen is empty");

    // 6-connected components, largest first (ties by bounding-box corner, for determinism).
    std::vector<openvdb::BoolGrid::Ptr> parts;
    openvdb::tools::segmentActiveVoxels(lumen, parts);
    checkInterrupt(options.interrupter);
    std::vector<std::pair<openvdb::Index64, openvdb::BoolGrid::Ptr>> sized;
    for (auto& p : parts) {
        const openvdb::Index64 count = p->activeVoxelCount();
        if (count >= std::max<std::uint64_t>(options.minComponentVoxels, 2)) sized.emplace_back(count, p);
    }
    std::sort(sized.begin(), sized.end(), [](const auto& a, const auto& b) {
        if (a.first != b.first) return a.first > b.first;
        const Coord ma = a.second->evalActiveVoxelBoundingBox().min();
        const Coord mb = b.second->evalActiveVoxelBoundingBox().min();
        return ma < mb;
    });
    if (sized.empty()) throw EmptyResultError("centerline: every lumen component is too small for a path");

    Centerline out;
    out.stepMm = options.stepMm;
    if (options.from) {
        std::vector<ComponentGraph> graphs;
        for (auto& s : sized) graphs.push_back(buildGraph(*s.second, options.threaded, options.interrupter));
        const auto [ga, na] = locate(graphs, *options.from, "start");
        const auto [gb, nb] = locate(graphs, *options.to, "end");
        if (ga != gb)
            throw InputError("centerline endpoints",
                             "the start and end points are in different lumen segments");
        const ComponentGraph& g = graphs[std::size_t(ga)];
        const PathTree tree = shortestPathTree(g, na, options.centreWeight, options.interrupter);
        std::vector<std::int32_t> voxels = tracePath(tree, nb);
        if (voxels.size() < 2) voxels = {na, na};
        out.paths.push_back(finishPath(g, voxels, options, false));
        return out;
    }

    for (auto& s : sized) {
        const ComponentGraph g = buildGraph(*s.second, options.threaded, options.interrupter);
        // Double sweep: from the widest voxel, the farthest voxel along the lumen is one end; from
        // there, the farthest is the other end, and the same tree gives the path between them.
        const auto widest =
            std::int32_t(std::max_element(g.radius.begin(), g.radius.end()) - g.radius.begin());
        const PathTree first = shortestPathTree(g, widest, options.centreWeight, options.interrupter);
        const PathTree second =
            shortestPathTree(g, first.farthest, options.centreWeight, options.interrupter);
        std::vector<std::int32_t> voxels = trimEnds(g, tracePath(second, second.farthest));
        if (voxels.size() < 2) voxels = {first.farthest, first.farthest};
        out.paths.push_back(finishPath(g, voxels, options, true));
    }
    return out;
}

std::vector<double> wallClearanceMm(const openvdb::BoolGrid& lumen, const std::vector<Vec3d>& world,
                                    bool threaded)
{
    std::vector<double> out(world.size(), 0.0);
    const openvdb::CoordBBox box = lumen.evalActiveVoxelBoundingBox();
    if (box.empty() || world.empty()) return out;
    centerline_detail::checkDenseBox(box, "wall clearance: lumen");
    const DenseMask mask = centerline_detail::denseMaskOf(lumen, box);
    const std::vector<float> dist = distanceToOff(mask, lumen.voxelSize(), threaded);
    for (std::size_t k = 0; k < world.size(); ++k)
        out[k] = centerline_detail::trilinear(lumen.transform().worldToIndex(world[k]), box,
                                              [&](const Coord& c) { return dist[mask.offset(c)]; });
    return out;
}

} // namespace vdbslab
