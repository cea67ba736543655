// Portal-based visibility: conservative against brute-force rays through the lumen (the oracle),
// over random and path-following cameras, degenerate cameras, and anisotropic rotated grids.
#include "SlabShapes.h"
#include "TestSupport.h"

#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/slab/SlabSet.h>
#include <vdbslab/slab/Visibility.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cstdio>
#include <random>

using namespace vdbslab;
using openvdb::Vec3d;

namespace {

struct Init
{
    Init() { openvdb::initialize(); }
} gInit;

struct Tally
{
    std::size_t cameras = 0, culled = 0, reference = 0, fallbacks = 0;
    std::size_t lumenOnly = 0; ///< culled without wall slabs (wallMarginVoxels < 0), when measured
};

/// Checks reference(camera) is a subset of query(camera) for every axis; returns false on a miss.
/// With `lumenOnly` (the paper's culling, no wall slabs) also that it lists a subset of `vis`.
bool checkCamera(const SlabSets& sets, const openvdb::BoolGrid& lumen, SlabVisibility& vis,
                 const ViewFrustum& cam, Tally& tally, int rays = 20, SlabVisibility* lumenOnly = nullptr)
{
    bool ok = true;
    for (int a = 0; a < 3; ++a) {
        VisibleSet got;
        vis.query(cam, a, got);
        if (lumenOnly) {
            VisibleSet paper;
            lumenOnly->query(cam, a, paper);
            EXPECT_TRUE(
                std::includes(got.slabs.begin(), got.slabs.end(), paper.slabs.begin(), paper.slabs.end()));
            EXPECT_EQ(got.slabs.size(), paper.slabs.size() + got.wallSlabs);
            tally.lumenOnly += paper.slabs.size();
        }
        const auto ref = referenceVisibleSlabs(sets[a], lumen, cam, rays, rays);
        EXPECT_TRUE(std::is_sorted(got.slabs.begin(), got.slabs.end()));
        std::vector<std::uint32_t> missing;
        std::set_difference(ref.begin(), ref.end(), got.slabs.begin(), got.slabs.end(),
                            std::back_inserter(missing));
        if (!missing.empty()) {
            ok = false;
            ADD_FAILURE() << "axis " << a << ": " << missing.size() << " reachable slab(s) culled, e.g. "
                          << missing[0] << "; eye " << cam.eye << " dir " << cam.direction << " fov "
                          << cam.fovYDeg << " aspect " << cam.aspect;
        }
        ++tally.cameras;
        tally.culled += got.slabs.size();
        tally.reference += ref.size();
        tally.fallbacks += got.eyeInLumen ? 0 : 1;
    }
    return ok;
}

Vec3d randomUnit(std::mt19937& rng)
{
    std::normal_distribution<double> n;
    const double vz = n(rng), vy = n(rng), vx = n(rng); // sequenced (z, y, x as GCC drew them)
    Vec3d v(vx, vy, vz);
    return v / std::max(1e-12, v.length());
}

/// Random cameras inside the tube (eye within 0.7 radius of the path) and cameras following it.
void runShape(const test::Shape& shape, const openvdb::math::Transform::Ptr& xform, std::uint32_t seed,
              int randomCameras, Tally& tally, int thickness = 8)
{
    if (xform) shape.lumen->setTransform(xform);
    SlabOptions o;
    o.thickness = thickness;
    const SlabSets sets = buildSlabSets(*shape.lumen, o);
    SlabVisibility vis(sets, *shape.lumen);
    VisibilityOptions paperOptions;
    paperOptions.wallMarginVoxels = -1.0;
    SlabVisibility paper(sets, *shape.lumen, paperOptions);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u01(0, 1);
    const auto& t = shape.lumen->transform();
    auto acc = shape.lumen->getConstAccessor();
    int made = 0;
    for (int tries = 0; made < randomCameras && tries < 50 * randomCameras; ++tries) {
        const Vec3d c = shape.path[std::size_t(u01(rng) * (shape.path.size() - 1))];
        const Vec3d p = c + randomUnit(rng) * (0.7 * shape.radius * u01(rng));
        if (!acc.isValueOn(openvdb::Coord::round(p))) continue;
        ViewFrustum cam;
        cam.eye = t.indexToWorld(p);
        cam.direction = randomUnit(rng);
        cam.up = randomUnit(rng);
        cam.fovYDeg = 20 + 150 * u01(rng);
        cam.aspect = 0.5 + 1.5 * u01(rng);
        if (!checkCamera(sets, *shape.lumen, vis, cam, tally, 20, &paper)) return;
        ++made;
    }
    for (std::size_t i = 0; i + 1 < shape.path.size(); i += 3) { // navigation along the path
        ViewFrustum cam;
        cam.eye = t.indexToWorld(shape.path[i]);
        cam.direction = t.indexToWorld(shape.path[i + 1]) - cam.eye +
                        randomUnit(rng) * 0.2 * (cam.eye - t.indexToWorld(shape.path[i + 1])).length();
        cam.up = randomUnit(rng);
        cam.fovYDeg = 90;
        cam.aspect = 4.0 / 3.0;
        if (!checkCamera(sets, *shape.lumen, vis, cam, tally, 20, &paper)) return;
    }
}

void report(const char* name, const Tally& t)
{
    const double n = double(std::max<std::size_t>(1, t.cameras));
    std::printf("[ tightness ] %s: %zu queries (%zu fallback), culled/reference = %.2f (mean %.1f vs %.1f "
                "slabs); without wall slabs %.2f (mean %.1f)\n",
                name, t.cameras, t.fallbacks, t.reference ? double(t.culled) / t.reference : 0.0,
                t.culled / n, t.reference / n, t.reference ? double(t.lumenOnly) / t.reference : 0.0,
                t.lumenOnly / n);
}

} // namespace

TEST(Visibility, ConservativeOnTubesUBendHelixTorus)
{
    Tally tally;
    runShape(test::uBend(), nullptr, 1, 60, tally);
    runShape(test::helix(), nullptr, 2, 60, tally);
    runShape(test::torus({40, 40, 20}, 20, 6), nullptr, 3, 60, tally);
    runShape(test::straightTube(0, 60, 6), nullptr, 4, 30, tally, 4);
    runShape(test::colonLike(128, 6), nullptr, 5, 80, tally, 16);
    report("identity transform", tally);
    EXPECT_GT(tally.reference, 0u);
}

TEST(Visibility, ConservativeOnAnisotropicRotatedGrid)
{
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.preScale(Vec3d(0.7, 0.8, 2.5));
    m.postRotate(openvdb::math::X_AXIS, 0.3);
    m.postRotate(openvdb::math::Z_AXIS, -0.8);
    m.postTranslate(Vec3d(-120, 35, 400));
    auto xf = openvdb::math::Transform::createLinearTransform(m);
    Tally tally;
    runShape(test::helix(), xf, 11, 80, tally, 6);
    runShape(test::colonLike(128, 6), xf, 12, 80, tally, 16);
    report("anisotropic rotated", tally);
}

TEST(Visibility, DegenerateCameras)
{
    const auto shape = test::colonLike(128, 7);
    for (int d : {1, 8, 16}) {
        SlabOptions o;
        o.thickness = d;
        const SlabSets sets = buildSlabSets(*shape.lumen, o);
        SlabVisibility vis(sets, *shape.lumen);
        Tally tally;
        auto acc = shape.lumen->getConstAccessor();
        for (std::size_t i = 0; i < shape.path.size(); i += 15) {
            const Vec3d c = shape.path[i];
            for (int a = 0; a < 3; ++a) {
                // The eye on a slab plane (w = plane - 0.5) and on voxel faces / corners in u, v.
                Vec3d p = c;
                p[a] = std::floor(c[a] / d) * d - 0.5;
                for (double off : {0.0, 0.5}) {
                    Vec3d q = p;
                    q[(a + 1) % 3] = std::floor(q[(a + 1) % 3]) + off;
                    q[(a + 2) % 3] = std::floor(q[(a + 2) % 3]) + off;
                    if (!acc.isValueOn(openvdb::Coord::round(q))) continue;
                    // Directions exactly and nearly parallel to the portal planes, and along the axis.
                    for (double dw : {0.0, 1e-13, -1e-13, 1e-7, 1.0, -1.0}) {
                        for (double fov : {1e-3, 30.0, 120.0, 179.0}) {
                            ViewFrustum cam;
                            cam.eye = q;
                            Vec3d dir(0.0);
                            dir[(a + 1) % 3] = 1.0, dir[(a + 2) % 3] = 0.3, dir[a] = dw;
                            cam.direction = dir;
                            cam.up = Vec3d(0, 0, 1); // sometimes parallel to dir: any up is chosen
                            cam.fovYDeg = fov;
                            cam.aspect = fov > 170 ? 3.0 : 1.0;
                            ASSERT_TRUE(checkCamera(sets, *shape.lumen, vis, cam, tally, 12));
                        }
                    }
                }
            }
        }
        EXPECT_GT(tally.cameras, 100u);
    }
}

TEST(Visibility, EyeOutsideTheLumenFallsBackConservatively)
{
    const auto shape = test::uBend();
    const SlabSets sets = buildSlabSets(*shape.lumen);
    SlabVisibility vis(sets, *shape.lumen);
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> u(-20, 90);
    Tally tally;
    auto acc = shape.lumen->getConstAccessor();
    for (int i = 0; i < 60; ++i) {
        ViewFrustum cam;
        const double ez = u(rng), ey = u(rng), ex = u(rng); // sequenced (z, y, x as GCC drew them)
        cam.eye = Vec3d(ex, ey, ez);
        if (acc.isValueOn(openvdb::Coord::round(cam.eye))) continue;
        cam.direction = Vec3d(45, 30, 30) - cam.eye; // towards the bend
        cam.fovYDeg = 60;
        ASSERT_TRUE(checkCamera(sets, *shape.lumen, vis, cam, tally));
    }
    EXPECT_EQ(tally.fallbacks, tally.cameras);
    // Far away, and looking away from the lumen: nothing.
    ViewFrustum away;
    away.eye = Vec3d(1e7, 0, 0);
    away.direction = Vec3d(1, 0, 0);
    VisibleSet out;
    vis.query(away, 2, out);
    EXPECT_TRUE(out.slabs.empty());
}

TEST(Visibility, AxisChoiceWithHysteresis)
{
    const auto shape = test::straightTube(2, 30, 4);
    const SlabSets sets = buildSlabSets(*shape.lumen);
    VisibilityOptions opt;
    opt.hysteresisDeg = 8.0;
    SlabVisibility vis(sets, *shape.lumen, opt);
    ViewFrustum cam;
    cam.direction = Vec3d(0.1, 0.2, 1.0);
    EXPECT_EQ(vis.chooseAxis(cam), 2);
    cam.direction = Vec3d(-1.0, 0.1, 0.3);
    EXPECT_EQ(vis.chooseAxis(cam), 0);
    // Wobbling around 45 degrees between x and z: no flip within the margin.
    int axis = -1, flips = 0;
    for (int i = 0; i < 200; ++i) {
        const double ang = (45.0 + 3.0 * std::sin(i * 0.7)) * M_PI / 180.0;
        cam.direction = Vec3d(std::sin(ang), 0.0, std::cos(ang));
        const int next = vis.chooseAxis(cam, axis);
        if (axis >= 0 && next != axis) ++flips;
        axis = next;
    }
    EXPECT_EQ(flips, 0);
    // Beyond the margin it switches.
    cam.direction = Vec3d(std::sin(60 * M_PI / 180), 0, std::cos(60 * M_PI / 180));
    EXPECT_EQ(vis.chooseAxis(cam, 2), 0);
    cam.direction = Vec3d(std::sin(48 * M_PI / 180), 0, std::cos(48 * M_PI / 180)); // 6 < 8 degrees
    EXPECT_EQ(vis.chooseAxis(cam, 2), 2);
    EXPECT_EQ(vis.chooseAxis(cam, -1), 0);
}

TEST(Visibility, RejectsInvalidCameras)
{
    const auto shape = test::straightTube(2, 30, 4);
    const SlabSets sets = buildSlabSets(*shape.lumen);
    SlabVisibility vis(sets, *shape.lumen);
    VisibleSet out;
    ViewFrustum cam;
    cam.eye = Vec3d(20, 20, 30);
    cam.fovYDeg = 180;
    EXPECT_THROW(vis.query(cam, 2, out), Error);
    cam.fovYDeg = 60;
    cam.direction = Vec3d(0.0);
    EXPECT_THROW(vis.query(cam, 2, out), Error);
    cam.direction = Vec3d(0, 0, 1);
    cam.eye = Vec3d(std::nan(""), 0, 0);
    EXPECT_THROW(vis.query(cam, 2, out), Error);
    cam.eye = Vec3d(20, 20, 30);
    EXPECT_THROW(vis.query(cam, 3, out), Error);
    VisibilityOptions bad;
    bad.wallMarginVoxels = std::nan("");
    EXPECT_THROW(SlabVisibility(sets, *shape.lumen, bad), Error);
    bad.wallMarginVoxels = INFINITY;
    EXPECT_THROW(SlabVisibility(sets, *shape.lumen, bad), Error);
    vis.query(cam, 2, out);
    EXPECT_TRUE(out.eyeInLumen);
    EXPECT_FALSE(out.slabs.empty());
}

TEST(Visibility, ConservativeAlongThePhantomCenterline)
{
    PhantomOptions po;
    po.dims = openvdb::Coord(128, 128, 128);
    const Phantom ph = makePhantom(po);
    test::Shape shape;
    shape.lumen = segmentLumen(ph.volume).lumen;
    for (const Vec3d& w : ph.truth.centerlineWorld)
        shape.path.push_back(shape.lumen->transform().worldToIndex(w));
    shape.radius = 2.0; // voxels: stay near the centre line
    Tally tally;
    runShape(shape, nullptr, 21, 100, tally, defaultSlabThickness(*shape.lumen));
    report("phantom 128^3", tally);
    EXPECT_GT(tally.cameras, 300u);
}
