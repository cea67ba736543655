// Lumen shapes built in code for the slab tests and benchmark: tubes swept along polylines
// (straight tube, torus, U-bend, helix, a colon-like loop), in index space.
#pragma once

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace vdbslab::test {

struct Shape
{
    openvdb::BoolGrid::Ptr lumen;
    std::vector<openvdb::Vec3d> path; ///< index-space centre line (empty for non-tubes)
    double radius = 0.0;
};

/// Marks every voxel within `radius` of the polyline (closed = joins last to first).
inline Shape sweepTube(const std::vector<openvdb::Vec3d>& pts, double radius, bool closed = false)
{
    Shape s;
    s.lumen = openvdb::BoolGrid::create(false);
    s.path = pts;
    s.radius = radius;
    auto acc = s.lumen->getAccessor();
    const std::size_t n = pts.size();
    const std::size_t segs = closed ? n : (n ? n - 1 : 0);
    for (std::size_t i = 0; i < segs || (n == 1 && i == 0); ++i) {
        const openvdb::Vec3d a = pts[i], b = n == 1 ? pts[0] : pts[(i + 1) % n];
        openvdb::Coord lo, hi;
        for (int k = 0; k < 3; ++k) {
            lo[k] = int(std::floor(std::min(a[k], b[k]) - radius));
            hi[k] = int(std::ceil(std::max(a[k], b[k]) + radius));
        }
        const openvdb::Vec3d ab = b - a;
        const double L2 = ab.lengthSqr();
        for (int x = lo[0]; x <= hi[0]; ++x)
            for (int y = lo[1]; y <= hi[1]; ++y)
                for (int z = lo[2]; z <= hi[2]; ++z) {
                    const openvdb::Vec3d p(x, y, z);
                    const double t = L2 > 0 ? std::clamp((p - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
                    if ((p - (a + ab * t)).lengthSqr() <= radius * radius)
                        acc.setValueOn(openvdb::Coord(x, y, z), true);
                }
        if (n == 1) break;
    }
    return s;
}

inline Shape straightTube(int axis, double length, double radius, openvdb::Vec3d start = {20, 20, 20})
{
    openvdb::Vec3d end = start;
    end[axis] += length;
    return sweepTube({start, end}, radius);
}

inline Shape torus(const openvdb::Vec3d& c, double R, double r, int normalAxis = 2, int samples = 96)
{
    std::vector<openvdb::Vec3d> pts;
    const int a = (normalAxis + 1) % 3, b = (normalAxis + 2) % 3;
    for (int i = 0; i < samples; ++i) {
        const double t = 2 * M_PI * i / samples;
        openvdb::Vec3d p = c;
        p[a] += R * std::cos(t), p[b] += R * std::sin(t);
        pts.push_back(p);
    }
    return sweepTube(pts, r, true);
}

/// Up along +z, a half turn, back down (the colon turning back on the slab axis z).
inline Shape uBend(double legLength = 40, double bendRadius = 12, double r = 5,
                   openvdb::Vec3d base = {30, 30, 10})
{
    std::vector<openvdb::Vec3d> pts{base};
    openvdb::Vec3d top = base + openvdb::Vec3d(0, 0, legLength);
    for (int i = 0; i <= 24; ++i) {
        const double t = M_PI * i / 24;
        pts.push_back(top + openvdb::Vec3d(bendRadius * (1 - std::cos(t)), 0, bendRadius * std::sin(t)));
    }
    pts.push_back(base + openvdb::Vec3d(2 * bendRadius, 0, 0));
    return sweepTube(pts, r);
}

inline Shape helix(double R = 18, double r = 5, double pitch = 20, double turns = 2.5,
                   openvdb::Vec3d c = {40, 40, 10})
{
    std::vector<openvdb::Vec3d> pts;
    const int n = int(turns * 48);
    for (int i = 0; i <= n; ++i) {
        const double t = 2 * M_PI * turns * i / n;
        pts.push_back(c + openvdb::Vec3d(R * std::cos(t), R * std::sin(t), pitch * t / (2 * M_PI)));
    }
    return sweepTube(pts, r);
}

/// A colon-like closed-ish loop in a cube of side `size`: rectum up, sigmoid wiggle, descending,
/// transverse (sagging), ascending, caecum; radius `r`, with haustral-like radius modulation.
inline Shape colonLike(int size, double r)
{
    const double s = size;
    std::vector<openvdb::Vec3d> key{
        {0.55 * s, 0.55 * s, 0.10 * s}, {0.50 * s, 0.60 * s, 0.25 * s}, {0.35 * s, 0.45 * s, 0.30 * s},
        {0.55 * s, 0.35 * s, 0.35 * s}, {0.78 * s, 0.50 * s, 0.35 * s}, {0.80 * s, 0.55 * s, 0.60 * s},
        {0.78 * s, 0.45 * s, 0.85 * s}, {0.60 * s, 0.30 * s, 0.75 * s}, {0.45 * s, 0.25 * s, 0.65 * s},
        {0.30 * s, 0.30 * s, 0.78 * s}, {0.20 * s, 0.45 * s, 0.85 * s}, {0.18 * s, 0.55 * s, 0.60 * s},
        {0.20 * s, 0.50 * s, 0.35 * s}, {0.25 * s, 0.60 * s, 0.22 * s}};
    // Catmull-Rom through the key points.
    std::vector<openvdb::Vec3d> pts;
    for (std::size_t i = 0; i + 1 < key.size(); ++i) {
        const auto& p0 = key[i ? i - 1 : 0];
        const auto& p1 = key[i];
        const auto& p2 = key[i + 1];
        const auto& p3 = key[std::min(i + 2, key.size() - 1)];
        for (int k = 0; k < 16; ++k) {
            const double t = k / 16.0, t2 = t * t, t3 = t2 * t;
            pts.push_back((p1 * 2.0 + (p2 - p0) * t + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * t2 +
                           (p1 * 3.0 - p0 - p2 * 3.0 + p3) * t3) *
                          0.5);
        }
    }
    pts.push_back(key.back());
    return sweepTube(pts, r);
}

/// Random sparse voxels plus blobs: many small regions, stresses the invariants.
inline openvdb::BoolGrid::Ptr randomVoxels(std::uint32_t seed, int n, int extent, double density = 0.25)
{
    auto g = openvdb::BoolGrid::create(false);
    auto acc = g->getAccessor();
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> c(-extent / 4, extent);
    std::uniform_real_distribution<double> u(0, 1);
    for (int i = 0; i < n; ++i) {
        const int bz = c(rng), by = c(rng), bx = c(rng); // sequenced (z, y, x as GCC drew them)
        const openvdb::Coord base(bx, by, bz);
        for (int x = 0; x < 4; ++x)
            for (int y = 0; y < 4; ++y)
                for (int z = 0; z < 4; ++z)
                    if (u(rng) < density) acc.setValueOn(base + openvdb::Coord(x, y, z), true);
    }
    return g;
}

} // namespace vdbslab::test
