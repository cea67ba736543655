// Numerical stability of the slab renderer (issue 6): hard geometry and hard values on small
// synthetic tubes. Every case must give a valid frame (isValidFrame: finite, in [0, 1], alpha >=
// colour, depth >= 0), the same frame for 1 and many threads in every warp mode (and the mesh
// with deferred shading), and the reference frame exactly when every layer is cast exactly.
// Never loosen a check to make a change pass.
#include "SyntheticVolumes.h"
#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>

using namespace vdbslab;
using openvdb::Vec3d;

namespace {

struct Init
{
    Init() { openvdb::initialize(); }
} gInit;

/// The paper's method on the CPU compositor: what the tests of one feature start from.
SlabRenderOptions cpuOptions(WarpMode warp)
{
    SlabRenderOptions o = SlabRenderOptions{}.paperMethod();
    o.warp = warp;
    o.compositor = CompositorKind::Cpu;
    return o;
}

/// A small asset from the synthetic body with an air tube (tests/support/SyntheticVolumes.h).
Asset tubeAsset(const Vec3d& spacing, const Vec3d& origin)
{
    CtVolume v = test::bodyWithTube(40, 5.0, 0.0, spacing);
    v.indexToWorld = makeIndexToWorld(spacing, origin);
    return buildAsset(v, segmentLumen(v));
}

/// What a case asks of checkStable beyond the camera.
struct Case
{
    bool exactIsReference = true;  ///< false: the slabs cannot hold what the reference sees (say why)
    const Camera* first = nullptr; ///< rendered before the camera by every renderer (set choice)
    VisibilityOptions visibility;
    int expectAxis = -1; ///< the set the frame must use (-1: any)
};

/// Valid, the same for 1 and many threads, and equal to the reference when every layer is cast
/// exactly: the checks every hard case must pass. Prints the exact frame's distance to the
/// reference.
void checkStable(const Asset& asset, int thickness, const Camera& cam, const char* what, const Case& c = {})
{
    SlabOptions so;
    so.thickness = thickness;
    auto sets = std::make_shared<const SlabSets>(buildSlabSets(*asset.lumen, so));
    const TransferFunction tf = TransferFunction::preset("ctc");
    auto frame = [&](SlabRenderer& r, SlabFrameStats* st = nullptr) {
        if (c.first) r.render(*c.first);
        return r.render(cam, st);
    };
    // Every warp with the paper's method (lighting baked into the slab images), the mesh with
    // deferred shading, also with its holes cast exactly (hard cameras leave many: outside the
    // lumen, all of them), the renderer's defaults (those, the sets blended near a boundary), and
    // the defaults with an exact near field in front (at a coarse pitch: upsampled).
    struct Mode
    {
        WarpMode warp;
        bool deferred;
        float holes;
        double blend;
        double near = 0.0;
    };
    const double blend = SlabRenderOptions{}.switchBlendDegrees;
    const Mode modes[] = {{WarpMode::Plane, false, 0.0f, 0.0},
                          {WarpMode::Portal, false, 0.0f, 0.0},
                          {WarpMode::Mesh, false, 0.0f, 0.0},
                          {WarpMode::MipMesh, false, 0.0f, 0.0},
                          {WarpMode::Mesh, true, 0.0f, 0.0},
                          {WarpMode::Mesh, true, 0.5f, 0.0},
                          {WarpMode::Mesh, true, 0.5f, blend},
                          {WarpMode::Mesh, true, 0.5f, blend, SlabRenderOptions{}.nearFieldMm}};
    for (const auto& [mode, deferred, holes, band, near] : modes) {
        SlabRenderOptions o = cpuOptions(mode);
        o.visibility = c.visibility;
        o.deferredShading = deferred;
        o.holeFillAlpha = holes;
        o.switchBlendDegrees = band;
        o.nearFieldMm = near;
        SlabRenderer threaded(asset.density, asset.lumen, sets, tf, o);
        o.threaded = false;
        SlabRenderer serial(asset.density, asset.lumen, sets, tf, o);
        SlabFrameStats st;
        const Image a = frame(threaded, &st);
        Image b;
        {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
            b = frame(serial);
        }
        const std::string name = std::string(what) + " " + toString(mode) + (deferred ? " deferred" : "") +
                                 (holes > 0.0f ? " holes cast" : "") + (band > 0.0 ? " sets blended" : "") +
                                 (near > 0.0 ? " near field" : "");
        EXPECT_TRUE(isValidFrame(a)) << name;
        EXPECT_EQ(maxRgbaDifference(a, b), 0.0f) << name;
        // The set choice's hysteresis; blending by view angle has none, by design (the nearer
        // axis leads, the other is blended in by its angle).
        if (c.expectAxis >= 0 && band == 0.0) {
            EXPECT_EQ(st.axis, c.expectAxis) << name;
        }
    }
    SlabRenderOptions o = cpuOptions(WarpMode::Mesh);
    o.visibility = c.visibility;
    o.exactLayers = 1 << 20;
    SlabRenderer exact(asset.density, asset.lumen, sets, tf, o);
    SlabFrameStats st;
    const Image e = frame(exact, &st);
    const Image ref = ReferenceRenderer(asset.density, tf).render(cam);
    EXPECT_TRUE(isValidFrame(e)) << what << ": every layer exact";
    EXPECT_TRUE(isValidFrame(ref)) << what << ": reference";
    const float d = maxRgbaDifference(e, ref);
    std::printf("[ measured ] %-28s thickness %4d: every layer exact vs reference max |d| %.3g (%u slabs, "
                "axis %d)\n",
                what, thickness, double(d), st.slabsVisible, st.axis);
    if (c.exactIsReference) {
        EXPECT_LE(d, 1e-6f) << what << ": every layer exact must be the reference";
    }
}

/// A camera inside the tube (index position `ijk`) looking along `dir` (index space).
Camera tubeCamera(const Asset& a, const Vec3d& ijk, const Vec3d& dir = {0.3, 0.2, 4.0}, int w = 48,
                  int h = 40)
{
    const openvdb::math::Transform& xf = a.density->transform();
    const Vec3d eye = xf.indexToWorld(ijk), ahead = xf.indexToWorld(ijk + dir);
    Vec3d up(0, 1, 0);
    if (std::fabs(dir.unitSafe().y()) > 0.9) up = Vec3d(0, 0, 1);
    return Camera::lookAt(eye, ahead, xf.indexToWorld(ijk + up) - eye, 70, w, h);
}

Vec3d lumenCentre(const Asset& a)
{
    return a.lumen->evalActiveVoxelBoundingBox().getCenter();
}

} // namespace

TEST(SlabRendererStability, AnisotropicSpacingAndFarOrigin)
{
    const Asset a = tubeAsset({0.6, 0.6, 2.5}, {1e5, -1e5, 1e5});
    checkStable(a, 8, tubeCamera(a, lumenCentre(a)), "0.6 x 0.6 x 2.5 mm at 1e5 mm");
}

TEST(SlabRendererStability, CameraFarOutsideTheVolume)
{
    // 1e20 voxels away along the set's axis: the eye's layer (1.25e19 at thickness 8) is beyond
    // int64 (a plain conversion is undefined; UBSan's float-cast-overflow check sees it).
    const Asset a = tubeAsset({1, 1, 1}, {0, 0, 0});
    const openvdb::math::Transform& xf = a.density->transform();
    const Vec3d c = xf.indexToWorld(lumenCentre(a));
    // (A one-voxel step from there is lost in double precision: aim at the tube itself.)
    checkStable(a, 8, Camera::lookAt(c - Vec3d(0, 0, 1e20), c, Vec3d(0, 1, 0), 70, 48, 40),
                "eye 1e20 mm below");
    checkStable(a, 8, Camera::lookAt(c + Vec3d(1e20, 0, 0), c, Vec3d(0, 0, 1), 70, 48, 40),
                "eye 1e20 mm along x");
}

TEST(SlabRendererStability, ThicknessOneAndLargerThanTheVolume)
{
    // At thickness 1 most rays leave the lumen across a layer plane and the tube's closed ends lie
    // on planes: the wall slabs of the culling and the sub-volumes grown where no next-layer slab
    // holds the wall must cover what the rays gather (before the grown ends: max |d| 0.999 here,
    // the tube's far end missing).
    const Asset a = tubeAsset({1, 1, 1}, {0, 0, 0});
    checkStable(a, 1, tubeCamera(a, lumenCentre(a)), "thickness 1");
    checkStable(a, 1000, tubeCamera(a, lumenCentre(a)), "thickness 1000");
}

TEST(SlabRendererStability, CameraOnASlabPlane)
{
    const Asset a = tubeAsset({1, 1, 1}, {0, 0, 0});
    const Vec3d c = lumenCentre(a);
    // Layers of thickness 8 along k begin at k = 8 L: the plane between two layers is k = 8 L - 0.5.
    const double k = 8.0 * std::floor(c.z() / 8.0) - 0.5;
    checkStable(a, 8, tubeCamera(a, Vec3d(c.x(), c.y(), k)), "eye on a slab plane");
    checkStable(a, 8, tubeCamera(a, Vec3d(c.x(), c.y(), k + 0.5)), "eye on a voxel centre plane");
}

TEST(SlabRendererStability, CameraOnAPortalEdge)
{
    const Asset a = tubeAsset({1, 1, 1}, {0, 0, 0});
    SlabOptions so;
    so.thickness = 8;
    const SlabSet set = buildSlabSet(*a.lumen, 2, so);
    ASSERT_FALSE(set.portals.empty());
    const Portal& p = set.portals[set.portals.size() / 2];
    // The portal lies at k = plane - 0.5 over [u0 - 0.5, u1 + 0.5] x [v0 - 0.5, v1 + 0.5] (i, j).
    const double w = p.plane - 0.5, vMid = 0.5 * (p.v0 + p.v1);
    const Vec3d edge(p.u0 - 0.5, vMid, w), corner(p.u1 + 0.5, p.v1 + 0.5, w);
    checkStable(a, 8, tubeCamera(a, edge, {1.0, 0.1, 0.6}), "eye on a portal edge, across");
    checkStable(a, 8, tubeCamera(a, edge, {1.0, 0.0, 0.0}), "eye on a portal edge, along u");
    checkStable(a, 8, tubeCamera(a, edge, {0.2, 0.1, -1.0}), "eye on a portal edge, back");
    checkStable(a, 8, tubeCamera(a, corner, {-1.0, -0.7, 0.5}), "eye on a portal corner");
}

TEST(SlabRendererStability, WallATenthOfAVoxelAhead)
{
    const Asset a = tubeAsset({1, 1, 1}, {0, 0, 0});
    const Vec3d c = lumenCentre(a);
    // The tube's first lumen slice is k = 40 / 8 = 5: its closing wall begins at k = 4.5.
    const int kFirst = a.lumen->evalActiveVoxelBoundingBox().min().z();
    ASSERT_EQ(kFirst, 5);
    const Vec3d eye(c.x(), c.y(), kFirst - 0.5 + 0.1);
    for (int d : {1, 8, 16}) {
        checkStable(a, d, tubeCamera(a, eye, {0.0, 0.0, -1.0}), "closing wall 0.1 voxel ahead");
        checkStable(a, d, tubeCamera(a, eye, {0.3, 0.2, -1.0}), "closing wall 0.1 voxel, oblique");
    }
}

TEST(SlabRendererStability, LumenTouchingTheVolumeBorder)
{
    // The tube runs out of the data through the face k = n - 1; beyond it the density is the
    // asset's background (0 HU, opaque like tissue), which the reference shows as a wall.
    const int n = 40;
    CtVolume v = test::bodyWithTube(n, 5.0, 0.0, {1, 1, 1}, -1, -1, n - 1);
    const Asset a = buildAsset(v, segmentLumen(v));
    ASSERT_EQ(a.lumen->evalActiveVoxelBoundingBox().max().z(), n - 1);
    const Vec3d c = lumenCentre(a);
    for (int d : {1, 8, 16}) { // n - 1 ends a layer at 1 and 8, not at 16
        checkStable(a, d, tubeCamera(a, Vec3d(c.x(), c.y(), n - 4.0)), "lumen at the volume border");
        checkStable(a, d, tubeCamera(a, Vec3d(c.x(), c.y(), n - 1.0), {0.1, 0.0, 1.0}),
                    "eye in the border slice");
    }
}

TEST(SlabRendererStability, HounsfieldExtremes)
{
    // Air at the scanner's floor (-3024 HU), bone-like voxels at its ceiling (+3071 HU) in the wall,
    // and a metal streak (3e4 HU, beyond any scanner's range) through the wall and the lumen.
    const int n = 40;
    CtVolume v = test::bodyWithTube(n, 5.0, 0.0);
    const double c = (n - 1) / 2.0, ti = c - n * 0.18;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                float& h = v.hu[v.offset(i, j, k)];
                const double r = std::hypot(i - ti, j - c);
                if (h < -500.0f) h = -3024.0f;
                if (r > 6.0 && r < 8.0 && j > c) h = 3071.0f;                 // a bone-like arc of the wall
                if (k == n / 2 && j == int(c)) h = 3e4f;                      // the streak, across the tube
                if (k == n / 2 + 3 && j == int(c) + 2 && i > ti) h = 3071.0f; // a bright half-line
            }
    const Asset a = buildAsset(v, segmentLumen(v));
    const Vec3d ctr = lumenCentre(a);
    for (int d : {1, 8}) {
        checkStable(a, d, tubeCamera(a, Vec3d(ti, c - 2.0, n / 2.0 - 6.0)), "HU extremes, streak ahead");
        checkStable(a, d, tubeCamera(a, Vec3d(ctr.x(), ctr.y(), n / 2.0 - 6.0), {0.0, 1.0, 0.2}),
                    "HU extremes, looking at bone");
    }
}

TEST(SlabRendererStability, ViewParallelToThePortalPlanes)
{
    // The renderer picks the set whose axis is closest to the view, so a view exactly parallel to
    // its planes needs the set forced: full hysteresis keeps the k set of a first frame along k
    // when the view then turns exactly along i (dw = 0: every portal is edge-on).
    const Asset a = tubeAsset({1, 1, 1}, {0, 0, 0});
    const Vec3d c = lumenCentre(a);
    const Camera first = tubeCamera(a, c, {0.0, 0.0, 1.0});
    Case keep;
    keep.first = &first;
    keep.visibility.hysteresisDeg = 180.0;
    keep.expectAxis = 2;
    for (int d : {1, 8}) {
        checkStable(a, d, tubeCamera(a, c, {1.0, 0.0, 0.0}), "view along i, k set", keep);
        checkStable(a, d, tubeCamera(a, c, {0.0, -1.0, 0.0}), "view along -j, k set", keep);
        const double k = d * std::floor(c.z() / d) - 0.5; // and the eye on a plane
        checkStable(a, d, tubeCamera(a, Vec3d(c.x(), c.y(), k), {1.0, 0.0, 0.0}), "along i, eye on a plane",
                    keep);
    }
}

TEST(SlabRendererStability, EmptyAndOneVoxelLumen)
{
    Asset a = tubeAsset({1, 1, 1}, {0, 0, 0});
    const Camera cam = tubeCamera(a, lumenCentre(a));
    openvdb::BoolGrid::Ptr empty = openvdb::BoolGrid::create(false);
    empty->setTransform(a.lumen->transform().copy());
    auto none = std::make_shared<const SlabSets>(buildSlabSets(*empty));
    SlabRenderer r(a.density, empty, none, TransferFunction::preset("ctc"), cpuOptions(WarpMode::Mesh));
    SlabFrameStats st;
    const Image img = r.render(cam, &st);
    EXPECT_EQ(st.slabsVisible, 0u);
    EXPECT_TRUE(isValidFrame(img));
    for (float v : img.rgba) ASSERT_EQ(v, 0.0f); // nothing to draw: transparent

    openvdb::BoolGrid::Ptr one = openvdb::BoolGrid::create(false);
    one->setTransform(a.lumen->transform().copy());
    one->tree().setValueOn(openvdb::Coord::round(lumenCentre(a)), true);
    a.lumen = one;
    // Not the reference, and no culling can make it so: the lumen grid says the air is one voxel
    // while the density holds the whole tube, so the only slab's sub-volume (5 x 5 x 5 voxels)
    // holds a sliver of what the reference's rays cross (measured max |d| 0.999, the same before
    // and after the wall slabs). The renderer draws what the slabs of the given lumen cover.
    Case c;
    c.exactIsReference = false;
    checkStable(a, 8, cam, "one-voxel lumen", c);
}
