// Tests for vdbslab/render/ReferenceRenderer.h on analytic scenes: closed-form integrals,
// first-hit distances, convergence in the step, exact skipping, determinism and hard inputs.
#include <vdbslab/render/ReferenceRenderer.h>

#include "../../vdbslab/render/SkipStructure.h"    // internal
#include "../../vdbslab/render/TrilinearSampler.h" // internal, header-only

#include "TestSupport.h"

#include <openvdb/tools/Interpolation.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <random>

using namespace vdbslab;
using openvdb::math::Vec3d;

namespace {

/// A grid of `dims` voxels with index->world `xf`, value f(world) wherever it differs from bg.
openvdb::FloatGrid::Ptr makeGrid(const openvdb::Coord& dims, openvdb::math::Transform::Ptr xf, float bg,
                                 const std::function<float(const Vec3d&)>& f)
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

openvdb::math::Transform::Ptr anisotropicRotated(const Vec3d& spacing)
{
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.preScale(spacing);
    m.postRotate(openvdb::math::Z_AXIS, 0.3);
    m.postRotate(openvdb::math::X_AXIS, -0.2);
    return openvdb::math::Transform::createLinearTransform(m);
}

/// Linear ramp TF 0 HU -> 0, 1000 HU -> aMax, white: emission-absorption with sigma(HU).
TransferFunction rampTf(float aMax)
{
    return TransferFunction({{0.0f, 1, 1, 1, 0.0f}, {1000.0f, 1, 1, 1, aMax}}, "ramp");
}

/// Paraboloid ball: 1000 (1 - r^2/R^2) inside, 0 outside (continuous, smooth inside).
float ball(const Vec3d& p, const Vec3d& c, double R)
{
    const double q = 1.0 - (p - c).lengthSqr() / (R * R);
    return q > 0.0 ? float(1000.0 * q) : 0.0f;
}

/// 1 - exp(-integral of sigma) along the ray, by composite Simpson on 4000 intervals.
double referenceAlpha(const CameraRay& ray, const Vec3d& c, double R, float aMax, double refMm)
{
    const double b = ray.direction.dot(c - ray.origin);
    const double h2 = R * R - ((ray.origin + b * ray.direction) - c).lengthSqr();
    if (h2 <= 0.0) return 0.0;
    const double h = std::sqrt(h2), t0 = b - h, t1 = b + h;
    auto sigma = [&](double t) {
        const double a = aMax * ball(ray.origin + t * ray.direction, c, R) / 1000.0;
        return -std::log(1.0 - a) / refMm;
    };
    const int n = 4000;
    double s = sigma(t0) + sigma(t1);
    for (int i = 1; i < n; ++i) s += (i % 2 ? 4.0 : 2.0) * sigma(t0 + (t1 - t0) * i / n);
    return 1.0 - std::exp(-s * (t1 - t0) / (3.0 * n));
}

struct BallScene
{
    openvdb::FloatGrid::Ptr grid;
    Vec3d centre;
    double radius;
};

BallScene makeBall(const Vec3d& spacing)
{
    BallScene s;
    s.radius = 14.0;
    auto xf = anisotropicRotated(spacing);
    const openvdb::Coord dims(int(40.0 / spacing[0]), int(40.0 / spacing[1]), int(40.0 / spacing[2]));
    s.centre = xf->indexToWorld(Vec3d(dims[0] / 2.0, dims[1] / 2.0, dims[2] / 2.0));
    const Vec3d c = s.centre;
    const double R = s.radius;
    s.grid = makeGrid(dims, xf, 0.0f, [&](const Vec3d& p) { return ball(p, c, R); });
    return s;
}

Camera orthoAt(const Vec3d& centre, const Vec3d& dir, int res, double height)
{
    Camera cam = Camera::lookAt(centre - 40.0 * dir, centre, Vec3d(0, 0, 1), 60.0, res, res);
    if (std::abs(dir.unitSafe().z()) > 0.9) cam.up = Vec3d(0, 1, 0);
    cam.orthographic = true;
    cam.orthoHeightMm = height;
    return cam;
}

/// Mean |alpha - closed form| over the pixels whose ray meets the ball.
double ballError(const BallScene& s, const ReferenceRenderer& r, const Camera& cam, double step, float aMax)
{
    ReferenceRenderOptions opt;
    opt.stepVoxels = step;
    opt.shading = false;
    opt.terminationAlpha = 1.0f;
    const Image img = r.render(cam, opt);
    const RayGenerator gen(cam);
    double err = 0.0;
    int n = 0;
    for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
            const double ref =
                referenceAlpha(gen.generate(x + 0.5, y + 0.5), s.centre, s.radius, aMax, r.voxelSizeMm());
            if (ref <= 0.0) continue;
            err += std::abs(img.pixel(x, y)[3] - ref);
            ++n;
        }
    return err / n;
}

bool bitIdentical(const Image& a, const Image& b)
{
    return a.rgba.size() == b.rgba.size() &&
           std::memcmp(a.rgba.data(), b.rgba.data(), a.rgba.size() * sizeof(float)) == 0 &&
           std::memcmp(a.depth.data(), b.depth.data(), a.depth.size() * sizeof(float)) == 0;
}

/// A colon-like tube along world z: air inside radius R - 2, a 2 mm linear ramp to +40 HU
/// (the wall), optional Gaussian noise, then the asset's 0 HU background beyond a 4 mm band.
struct TubeScene
{
    openvdb::FloatGrid::Ptr grid;
    Vec3d axisPoint;      ///< a point on the axis (world)
    double surfaceRadius; ///< where the ramp crosses -700 HU (the ctc zero-opacity edge)
};

TubeScene makeTube(const Vec3d& spacing, double noiseHU, unsigned seed = 7)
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

} // namespace

TEST(ReferenceRenderer, SamplerMatchesBoxSampler)
{
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-1000.0f, 500.0f);
    auto grid = makeGrid(openvdb::Coord(30, 30, 30), openvdb::math::Transform::createLinearTransform(1.0),
                         0.0f, [&](const Vec3d&) { return u(rng); });
    render_detail::TrilinearSampler sampler(grid->tree());
    auto acc = grid->getConstAccessor();
    std::uniform_real_distribution<double> p(-3.0, 33.0);
    for (int n = 0; n < 20000; ++n) {
        const double xz = p(rng), xy = p(rng), xx = p(rng); // sequenced (z, y, x as GCC drew them)
        const Vec3d x(xx, xy, xz);
        const float ref = openvdb::tools::BoxSampler::sample(acc, x);
        EXPECT_NEAR(sampler.sample(x[0], x[1], x[2]), ref, 1e-3f) << x;
    }
}

TEST(ReferenceRenderer, BallMatchesClosedFormIntegral)
{
    // Isotropic and anisotropic + rotated spacing: the same world-space ball, the same answer.
    for (const Vec3d spacing : {Vec3d(1.0, 1.0, 1.0), Vec3d(0.7, 0.8, 1.5)}) {
        const BallScene s = makeBall(spacing);
        const float aMax = 0.05f;
        const ReferenceRenderer r(s.grid, rampTf(aMax));
        for (const Vec3d dir : {Vec3d(0, 0, 1), Vec3d(1, 1, 0.3)}) {
            const Camera cam = orthoAt(s.centre, dir.unitSafe(), 48, 32.0);
            const double err = ballError(s, r, cam, 0.5, aMax);
            EXPECT_LT(err, 0.004) << "spacing " << spacing << " dir " << dir;
        }
    }
}

TEST(ReferenceRenderer, ErrorFallsAsTheStepShrinks)
{
    // Against the closed form the error levels off at the (step-independent) trilinear
    // interpolation bias (see BallMatchesClosedFormIntegral), so the step discretisation error is
    // measured against a very fine step of the same interpolant; with shading (gradients) on.
    const BallScene s = makeBall(Vec3d(1.0, 1.0, 1.0));
    const ReferenceRenderer r(s.grid, rampTf(0.08f));
    const Camera cam = Camera::lookAt(s.centre - Vec3d(30, 12, 5), s.centre, Vec3d(0, 0, 1), 50.0, 40, 40);
    auto renderAt = [&](double step) {
        ReferenceRenderOptions opt;
        opt.stepVoxels = step;
        opt.terminationAlpha = 1.0f;
        return r.render(cam, opt);
    };
    const Image fine = renderAt(1.0 / 64.0);
    const double closedForm =
        ballError(s, r, orthoAt(s.centre, Vec3d(1, 0.5, 0.2).unitSafe(), 40, 32.0), 0.5, 0.08f);
    EXPECT_LT(closedForm, 0.004);
    double previous = INFINITY;
    std::vector<double> errors;
    for (double step : {2.0, 1.0, 0.5, 0.25, 0.125}) {
        const double e = meanRgbaDifference(renderAt(step), fine);
        errors.push_back(e);
        EXPECT_LT(e, previous) << "step " << step;
        previous = e;
    }
    EXPECT_LT(errors.back(), 0.1 * errors.front());
}

TEST(ReferenceRenderer, FirstHitInsideTubeWithinQuarterVoxel)
{
    for (const Vec3d spacing : {Vec3d(1.0, 1.0, 1.0), Vec3d(0.8, 0.8, 1.25)}) {
        const TubeScene s = makeTube(spacing, 0.0);
        const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
        // Perspective camera on the axis looking sideways and slightly along it.
        Camera cam = Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0.2, 0.4), Vec3d(0, 0, 1), 70.0, 48, 48);
        for (const bool exhaustive : {false, true}) {
            ReferenceRenderOptions opt;
            opt.exhaustive = exhaustive;
            const Image img = r.render(cam, opt);
            const RayGenerator gen(cam);
            double worst = 0.0;
            for (int y = 0; y < cam.height; ++y)
                for (int x = 0; x < cam.width; ++x) {
                    const CameraRay ray = gen.generate(x + 0.5, y + 0.5);
                    const double radial = std::hypot(ray.direction.x(), ray.direction.y());
                    const double t = s.surfaceRadius / radial;
                    const double z = t * ray.direction.z();
                    if (std::abs(z) > 20.0) continue; // beyond the tube's ends
                    worst = std::max(worst, std::abs(double(img.depth[img.index(x, y)]) - t));
                }
            EXPECT_LE(worst, 0.25 * r.voxelSizeMm()) << "spacing " << spacing << " exhaustive " << exhaustive;
        }
    }
}

TEST(ReferenceRenderer, SkippingEqualsExhaustive)
{
    const TubeScene tube = makeTube(Vec3d(0.8, 0.8, 1.1), 25.0);
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-1100.0f, 300.0f);
    std::bernoulli_distribution sparse(0.02);
    // Mostly air with scattered dense voxels: many bricks with partial support.
    auto speckle =
        makeGrid(openvdb::Coord(48, 48, 48), openvdb::math::Transform::createLinearTransform(0.9), -1000.0f,
                 [&](const Vec3d&) { return sparse(rng) ? u(rng) : -1000.0f + 20.0f * (u(rng) / 1400.0f); });
    struct Case
    {
        openvdb::FloatGrid::Ptr grid;
        std::string tf;
        Camera cam;
    };
    std::vector<Case> cases;
    cases.push_back({tube.grid, "ctc",
                     Camera::lookAt(Vec3d(0, 0, -15), Vec3d(0.3, 0.1, 10), Vec3d(0, 1, 0), 60, 64, 64)});
    cases.push_back({tube.grid, "soft-tissue",
                     Camera::lookAt(Vec3d(2, 1, 0), Vec3d(10, 3, 4), Vec3d(0, 0, 1), 90, 64, 64)});
    cases.push_back({speckle, "soft-tissue",
                     Camera::lookAt(Vec3d(-10, -5, -8), Vec3d(20, 21, 22), Vec3d(0, 0, 1), 50, 64, 64)});
    cases.push_back(
        {speckle, "ctc", Camera::lookAt(Vec3d(20, 20, 80), Vec3d(21, 22, 20), Vec3d(0, 1, 0), 40, 64, 64)});
    Camera ortho = Camera::lookAt(Vec3d(21.6, 21.6, -30), Vec3d(21.6, 21.6, 20), Vec3d(0, 1, 0), 60, 64, 64);
    ortho.orthographic = true; // axis-aligned rays: zero direction components in the DDA
    ortho.orthoHeightMm = 44.0;
    cases.push_back({speckle, "soft-tissue", ortho});
    for (const Case& c : cases) {
        const ReferenceRenderer r(c.grid, TransferFunction::preset(c.tf));
        ReferenceRenderOptions skipOpt, exOpt;
        exOpt.exhaustive = true;
        ReferenceRenderStats skipStats, exStats;
        const Image a = r.render(c.cam, skipOpt, &skipStats);
        const Image b = r.render(c.cam, exOpt, &exStats);
        EXPECT_LE(maxRgbaDifference(a, b), 1.0f / 255.0f) << c.tf;
        // Stronger than required: the same samples are composited, so the same bits.
        EXPECT_TRUE(bitIdentical(a, b)) << c.tf;
        EXPECT_EQ(skipStats.shadedSamples, exStats.shadedSamples);
        EXPECT_LE(skipStats.samples, exStats.samples);
    }
    // On the tube the skipping must actually skip most of the air.
    const ReferenceRenderer r(tube.grid, TransferFunction::preset("ctc"));
    ReferenceRenderOptions skipOpt, exOpt;
    exOpt.exhaustive = true;
    ReferenceRenderStats skipStats, exStats;
    r.render(cases[0].cam, skipOpt, &skipStats);
    r.render(cases[0].cam, exOpt, &exStats);
    EXPECT_LT(skipStats.samples * 2, exStats.samples);
    EXPECT_GT(skipStats.leaps, 0u);
}

TEST(ReferenceRenderer, DeterministicForAnyThreadingAndTiles)
{
    const TubeScene s = makeTube(Vec3d(1.0, 1.0, 1.0), 30.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    const Camera cam = Camera::lookAt(Vec3d(0, 0, -20), Vec3d(1, 1, 10), Vec3d(0, 1, 0), 60, 70, 50);
    ReferenceRenderOptions base;
    const Image ref = r.render(cam, base);
    for (int tile : {1, 7, 16, 64}) {
        for (bool threaded : {false, true}) {
            ReferenceRenderOptions o;
            o.tileSize = tile;
            o.threaded = threaded;
            EXPECT_TRUE(bitIdentical(ref, r.render(cam, o))) << tile << " " << threaded;
        }
    }
}

TEST(ReferenceRenderer, NeverProducesNaN)
{
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    std::mt19937 rng(5);
    std::uniform_int_distribution<int> pick(0, 9);
    auto grid = makeGrid(openvdb::Coord(24, 24, 24), openvdb::math::Transform::createLinearTransform(1.0),
                         0.0f, [&](const Vec3d&) {
                             switch (pick(rng)) {
                             case 0:
                                 return nan;
                             case 1:
                                 return inf;
                             case 2:
                                 return -inf;
                             case 3:
                                 return 3e38f;
                             case 4:
                                 return -3e38f;
                             case 5:
                                 return 40.0f;
                             default:
                                 return -1000.0f;
                             }
                         });
    for (const std::string& tf : TransferFunction::presetNames()) {
        const ReferenceRenderer r(grid, TransferFunction::preset(tf));
        for (const bool exhaustive : {false, true})
            for (const bool ortho : {false, true}) {
                Camera cam =
                    Camera::lookAt(Vec3d(12, 12, 12), Vec3d(30, 12.5, 13), Vec3d(0, 0, 1), 120, 32, 32);
                cam.orthographic = ortho;
                ReferenceRenderOptions o;
                o.exhaustive = exhaustive;
                EXPECT_FALSE(hasNaN(r.render(cam, o))) << tf;
            }
    }
    // An empty grid renders transparent with no hits.
    const ReferenceRenderer empty(openvdb::FloatGrid::create(-1000.0f), TransferFunction::preset("ctc"));
    const Image img = empty.render(Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0, 0), Vec3d(0, 0, 1), 60, 8, 8));
    for (float v : img.rgba) EXPECT_EQ(v, 0.0f);
    for (float d : img.depth) EXPECT_EQ(d, Image::kNoHit);
}

TEST(ReferenceRenderer, RejectsBadOptions)
{
    const ReferenceRenderer r(makeTube(Vec3d(2, 2, 2), 0).grid, TransferFunction::preset("ctc"));
    ReferenceRenderOptions o;
    o.stepVoxels = 0.0;
    const Camera cam = Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0, 0), Vec3d(0, 0, 1), 60, 8, 8);
    EXPECT_THROW(r.render(cam, o), Error);
    o.stepVoxels = NAN;
    EXPECT_THROW(r.render(cam, o), Error);
}

TEST(ReferenceRenderer, WritesPngAndExr)
{
    const TubeScene s = makeTube(Vec3d(1, 1, 1), 0.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    ReferenceRenderOptions o;
    o.terminationAlpha = 1.0f; // fully opaque pixels: 8-bit round trip within 1/255
    const Image img =
        r.render(Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0, 0.2), Vec3d(0, 0, 1), 60, 32, 24), o);
    const std::string png = test::outputPath("reference.png"), exr = test::outputPath("reference.exr");
    writeImage(img, png);
    writeImage(img, exr);
    writeDepth(img, test::outputPath("reference-depth.exr"));
    writeDepth(img, test::outputPath("reference-depth.png"));
    const Image back = readImage(png);
    ASSERT_EQ(back.width, 32);
    ASSERT_EQ(back.height, 24);
    EXPECT_LE(maxRgbaDifference(img, back), 1.01f / 255.0f);
    EXPECT_LE(maxRgbaDifference(img, readImage(exr)), 2e-3f); // half float
    EXPECT_THROW(writeImage(img, "/nonexistent-dir/x.png"), OutputError);
}

namespace {

/// Corner range of trilinear cell c (voxels c .. c + 1) transparent for `tf`, by brute force.
bool cellTransparent(openvdb::FloatGrid::ConstAccessor& acc, const openvdb::Coord& c,
                     const TransferFunction& tf)
{
    float lo = INFINITY, hi = -INFINITY;
    for (int n = 0; n < 8; ++n) {
        const float v = acc.getValue(c.offsetBy(n >> 2, (n >> 1) & 1, n & 1));
        if (v < lo) lo = v;
        if (v > hi) hi = v;
    }
    return tf.isTransparentRange(lo, hi);
}

} // namespace

TEST(ReferenceRenderer, BlockStoreHoldsValuesAndCentralDifferences)
{
    // The precomputed gradient is the definition: g_a(v) = (f(v + e_a) - f(v - e_a)) / 2 per
    // voxel, stored padded (9^3 per leaf) with the density; every stored value equals the tree's.
    const TubeScene s = makeTube(Vec3d(0.9, 0.9, 1.2), 25.0);
    const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
    const auto& sk = r.skipStructure();
    auto acc = s.grid->getConstAccessor();
    int slots = 0;
    for (auto leaf = s.grid->tree().cbeginLeaf(); leaf; ++leaf) {
        const openvdb::Coord o = leaf->origin();
        const long b = sk.blockIndex(o.x() >> 3, o.y() >> 3, o.z() >> 3);
        ASSERT_GE(b, 0);
        if (sk.mask(b) == 0) {
            EXPECT_EQ(sk.slot(b), -1);
            continue;
        }
        ASSERT_GE(sk.slot(b), 0) << o;
        ++slots;
        const auto* vox = sk.store().voxels(sk.slot(b));
        for (int x = 0; x < 9; ++x)
            for (int y = 0; y < 9; ++y)
                for (int z = 0; z < 9; ++z) {
                    const openvdb::Coord c = o.offsetBy(x, y, z);
                    auto f = [&](int dx, int dy, int dz) { return acc.getValue(c.offsetBy(dx, dy, dz)); };
                    const auto& v = vox[render_detail::BlockStore::voxelIndex(x, y, z)];
                    ASSERT_EQ(v[0], f(0, 0, 0)) << c;
                    ASSERT_EQ(v[1], 0.5f * (f(1, 0, 0) - f(-1, 0, 0))) << c;
                    ASSERT_EQ(v[2], 0.5f * (f(0, 1, 0) - f(0, -1, 0))) << c;
                    ASSERT_EQ(v[3], 0.5f * (f(0, 0, 1) - f(0, 0, -1))) << c;
                }
    }
    EXPECT_GT(slots, 10);
}

TEST(ReferenceRenderer, DistanceMapsAreConservative)
{
    // Block distance D: every block within D - 1 (Chebyshev) has mask 0. Cell distance D: every
    // trilinear cell within D - 1 has a transparent corner range. Brute force on a noisy tube
    // and on speckle (many partly occupied blocks).
    std::mt19937 rng(13);
    std::uniform_real_distribution<float> u(-1100.0f, 300.0f);
    std::bernoulli_distribution sparse(0.01);
    auto speckle =
        makeGrid(openvdb::Coord(40, 40, 40), openvdb::math::Transform::createLinearTransform(1.0), -1000.0f,
                 [&](const Vec3d&) { return sparse(rng) ? u(rng) : -1000.0f + 20.0f * (u(rng) / 1400.0f); });
    for (const openvdb::FloatGrid::Ptr& grid : {makeTube(Vec3d(1, 1, 1), 25.0).grid, speckle}) {
        const TransferFunction tf = TransferFunction::preset("ctc");
        const ReferenceRenderer r(grid, tf);
        const auto& sk = r.skipStructure();
        auto acc = grid->getConstAccessor();
        const openvdb::BBoxd box = r.indexBounds();
        const openvdb::Coord lo(int(std::floor(box.min().x())) >> 3, int(std::floor(box.min().y())) >> 3,
                                int(std::floor(box.min().z())) >> 3);
        const openvdb::Coord hi(int(std::floor(box.max().x())) >> 3, int(std::floor(box.max().y())) >> 3,
                                int(std::floor(box.max().z())) >> 3);
        int leapingBlocks = 0, leapingCells = 0;
        for (int bx = lo.x(); bx <= hi.x(); ++bx)
            for (int by = lo.y(); by <= hi.y(); ++by)
                for (int bz = lo.z(); bz <= hi.z(); ++bz) {
                    const long b = sk.blockIndex(bx, by, bz);
                    ASSERT_GE(b, 0);
                    const int d = sk.distance(b);
                    EXPECT_EQ(d == 0, sk.mask(b) != 0);
                    leapingBlocks += d > 1;
                    for (int x = bx - d + 1; x <= bx + d - 1; ++x)
                        for (int y = by - d + 1; y <= by + d - 1; ++y)
                            for (int z = bz - d + 1; z <= bz + d - 1; ++z)
                                ASSERT_EQ(sk.blockMask(x, y, z), 0u) << bx << " " << by << " " << bz;
                    if (sk.slot(b) < 0) continue;
                    const std::uint8_t* cd = sk.store().distances(sk.slot(b));
                    for (int n = 0; n < 512; ++n) {
                        const openvdb::Coord c(bx * 8 + (n >> 6), by * 8 + ((n >> 3) & 7), bz * 8 + (n & 7));
                        const int e = cd[n];
                        if (e == 0) continue;
                        leapingCells += e > 1;
                        for (int x = -e + 1; x < e; ++x)
                            for (int y = -e + 1; y < e; ++y)
                                for (int z = -e + 1; z < e; ++z)
                                    ASSERT_TRUE(cellTransparent(acc, c.offsetBy(x, y, z), tf))
                                        << c << " " << e;
                    }
                }
        EXPECT_GT(leapingCells, 100);
        (void)leapingBlocks;
    }
}
