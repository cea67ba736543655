// Tests of defaultView (render/DefaultView.h): on a phantom converted in memory the view starts in
// the lumen and looks along a finite unit direction, with and without a stored centerline.
#include <vdbslab/asset/Asset.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/render/Camera.h>
#include <vdbslab/render/DefaultView.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <cmath>

using namespace vdbslab;
using openvdb::Vec3d;

namespace {

/// The 64^3 phantom as an asset (built once: the tests only read it).
const Asset& phantomAsset()
{
    static const Asset asset = [] {
        openvdb::initialize();
        PhantomOptions o;
        o.dims = openvdb::Coord(64, 64, 64);
        const Phantom phantom = makePhantom(o);
        const LumenSegmentation seg = segmentLumen(phantom.volume);
        return buildAsset(phantom.volume, seg);
    }();
    return asset;
}

bool finite(const Vec3d& v)
{
    return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

void expectUsable(const Asset& asset, const CameraView& view)
{
    ASSERT_TRUE(finite(view.eye)) << view.eye;
    ASSERT_TRUE(finite(view.direction)) << view.direction;
    ASSERT_TRUE(finite(view.up)) << view.up;
    EXPECT_NEAR(view.direction.length(), 1.0, 1e-9);
    EXPECT_NEAR(view.up.length(), 1.0, 1e-9);
    const openvdb::Coord ijk = openvdb::Coord::round(asset.lumen->transform().worldToIndex(view.eye));
    EXPECT_TRUE(asset.lumen->tree().isValueOn(ijk)) << "eye " << view.eye << " (voxel " << ijk << ")";
    Camera camera;
    camera.eye = view.eye;
    camera.direction = view.direction;
    camera.up = view.up;
    EXPECT_NO_THROW(camera.validate());
}

} // namespace

TEST(DefaultView, PhantomEyeInLumenWithoutCenterline)
{
    const Asset& asset = phantomAsset();
    ASSERT_FALSE(loadCenterline(asset));
    ASSERT_FALSE(asset.segments.empty());
    const CameraView view = defaultView(asset);
    expectUsable(asset, view);
    // In the largest segment.
    const openvdb::Coord ijk = openvdb::Coord::round(asset.lumen->transform().worldToIndex(view.eye));
    EXPECT_TRUE(asset.segments[0].bbox.isInside(ijk)) << ijk;
}

TEST(DefaultView, PhantomEyeOnStoredCenterline)
{
    Asset asset = phantomAsset();
    const Centerline cl = computeCenterline(*asset.lumen);
    ASSERT_FALSE(cl.paths.empty());
    ASSERT_FALSE(cl.paths[0].empty());
    storeCenterline(asset, cl);
    const CameraView view = defaultView(asset);
    expectUsable(asset, view);
    const CameraPathPoint& mid = cl.paths[0][cl.paths[0].size() / 2];
    EXPECT_LT((view.eye - mid.position).length(), 1e-3); // stored to 1e-4 mm
    EXPECT_GT(view.direction.dot(mid.direction), 0.999);
}

TEST(DefaultView, NoLumenThrowsEmptyResult)
{
    Asset asset;
    asset.density = openvdb::FloatGrid::create(0.0f);
    asset.lumen = openvdb::BoolGrid::create(false);
    EXPECT_THROW(defaultView(asset), EmptyResultError);
}
