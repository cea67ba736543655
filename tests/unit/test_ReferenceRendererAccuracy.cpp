// Accuracy of vdbslab/render/ReferenceRenderer.h on analytic scenes: closed-form integrals
// through a ball (isotropic and anisotropic rotated spacing), convergence as the step shrinks,
// and first-hit distances from inside a tube.
#include <vdbslab/render/ReferenceRenderer.h>

#include "ReferenceScenes.h"
#include "TestSupport.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

using namespace vdbslab;
using namespace vdbslab::test_scenes;
using openvdb::math::Vec3d;

namespace {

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

} // namespace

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

TEST(ReferenceRenderer, FirstHitDepthAgreesWithAFineLattice)
{
    // The first-hit refinement inside one 0.5-voxel step (a regula falsi step, then the secant)
    // against the same renderer at 1/64 voxel, whose bracket is 32x narrower: on a noisy tube
    // wall (partial volume and noise, so the density is not linear along the ray) the two agree
    // to a few thousandths of a voxel on average. The lattice depth without refinement (the
    // opaque sample's own t) is off by about half a step, 0.23-0.28 voxel here.
    for (const Vec3d spacing : {Vec3d(1.0, 1.0, 1.0), Vec3d(0.8, 0.8, 1.25)}) {
        const TubeScene s = makeTube(spacing, 30.0);
        const ReferenceRenderer r(s.grid, TransferFunction::preset("ctc"));
        const Camera cam = Camera::lookAt(Vec3d(0, 0, 0), Vec3d(1, 0.2, 0.4), Vec3d(0, 0, 1), 70.0, 48, 48);
        ReferenceRenderOptions coarse, fine;
        fine.stepVoxels = 1.0 / 64.0;
        const Image a = r.render(cam, coarse), b = r.render(cam, fine);
        double sum = 0.0;
        int n = 0;
        for (std::size_t i = 0; i < a.depth.size(); ++i) {
            if (a.depth[i] == Image::kNoHit || b.depth[i] == Image::kNoHit) continue;
            sum += std::abs(double(a.depth[i]) - double(b.depth[i]));
            ++n;
        }
        ASSERT_GT(n, int(a.depth.size()) / 2);
        const double meanVoxels = sum / n / r.voxelSizeMm();
        EXPECT_LT(meanVoxels, 0.002) << "spacing " << spacing;
        std::printf("[first hit] spacing %s: mean |depth - depth at 1/64 voxel| = %.5f voxel over %d rays\n",
                    spacing.str().c_str(), meanVoxels, n);
    }
}
