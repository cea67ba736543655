// Analytic test scenes shared by the reference renderer's tests (test_ReferenceRenderer*.cpp,
// test_SkipStructure.cpp): a grid from a function of world position, and a colon-like tube.
#pragma once

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

namespace vdbslab::test_scenes {

using openvdb::math::Vec3d;

/// A grid of `dims` voxels with index->world `xf`, value f(world) wherever it differs from bg.
inline openvdb::FloatGrid::Ptr makeGrid(const openvdb::Coord& dims, openvdb::math::Transform::Ptr xf,
                                        float bg, const std::function<float(const Vec3d&)>& f)
{
    auto grid = openvdb::FloatGrid::create(bg);
    grid->setTransform(xf);
    auto acc = grid->getAccessor();
    for (int i = 0; i < dims[0]; ++i)
        for (int j = 0; j < dims[1]; ++j)
            for (int k = 0; k < dims[2]; ++k) {
                const float v = f(xf->indexToWorld(openvdb::Coord(i, j, k)));
                if (!(v == bg)) acc.setValue(openvdb::Coord(i, j, k), v);
            }
    return grid;
}

/// A colon-like tube along world z: air inside radius R - 2, a 2 mm linear ramp to +40 HU
/// (the wall), optional Gaussian noise, then the asset's 0 HU background beyond a 4 mm band.
struct TubeScene
{
    openvdb::FloatGrid::Ptr grid;
    Vec3d axisPoint;      ///< a point on the axis (world)
    double surfaceRadius; ///< where the ramp crosses -700 HU (the ctc zero-opacity edge)
};

inline TubeScene makeTube(const Vec3d& spacing, double noiseHU, unsigned seed = 7)
{
    TubeScene s;
    const double R = 12.0;
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.preScale(spacing);
    m.postTranslate(Vec3d(-20.0, -20.0, -30.0));
    auto xf = openvdb::math::Transform::createLinearTransform(m);
    const openvdb::Coord dims(int(40.0 / spacing[0]), int(40.0 / spacing[1]), int(60.0 / spacing[2]));
    s.axisPoint = Vec3d(0, 0, 0);
    s.surfaceRadius = R - 2.0 + 300.0 / 520.0;
    std::mt19937 rng(seed);
    std::normal_distribution<float> noise(0.0f, float(noiseHU));
    s.grid = makeGrid(dims, xf, 0.0f, [&](const Vec3d& p) {
        const double r = std::sqrt(p.x() * p.x() + p.y() * p.y());
        if (r > R + 4.0) return 0.0f;
        const double hu = std::clamp(-1000.0 + (r - (R - 2.0)) * 520.0, -1000.0, 40.0);
        return float(hu) + (noiseHU > 0 ? noise(rng) : 0.0f);
    });
    return s;
}

} // namespace vdbslab::test_scenes
