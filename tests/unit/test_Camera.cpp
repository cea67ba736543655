// Tests for vdbslab/render/Camera.h: ray generation conventions shared with the slab renderer.
#include <vdbslab/render/Camera.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace vdbslab;
using openvdb::math::Vec3d;

namespace {

Camera lookDownZ()
{
    Camera c = Camera::lookAt(Vec3d(1, 2, 3), Vec3d(1, 2, -10), Vec3d(0, 1, 0), 60.0, 64, 48);
    return c;
}

} // namespace

TEST(Camera, CentreRayIsTheViewDirection)
{
    const Camera c = lookDownZ();
    c.validate();
    const CameraRay r = c.generateRay(32.0, 24.0);
    EXPECT_NEAR((r.direction - Vec3d(0, 0, -1)).length(), 0.0, 1e-12);
    EXPECT_NEAR((r.origin - c.eye).length(), 0.0, 1e-12);
    EXPECT_DOUBLE_EQ(r.tMin, 0.0);
}

TEST(Camera, ImageAxesAndFieldOfView)
{
    const Camera c = lookDownZ();
    // Top edge centre: +y, at half the vertical fov from the axis.
    const CameraRay top = c.generateRay(32.0, 0.0);
    EXPECT_GT(top.direction.y(), 0.0);
    EXPECT_NEAR(std::acos(top.direction.dot(Vec3d(0, 0, -1))) * 180.0 / M_PI, 30.0, 1e-9);
    // Right edge centre: +x (right-handed look-at frame), horizontal fov from the aspect ratio.
    const CameraRay right = c.generateRay(64.0, 24.0);
    EXPECT_GT(right.direction.x(), 0.0);
    const double halfW = std::atan(std::tan(M_PI / 6.0) * 64.0 / 48.0);
    EXPECT_NEAR(std::acos(right.direction.dot(Vec3d(0, 0, -1))), halfW, 1e-9);
    // Pixel centres: pixelRay(x, y) == generateRay(x + 0.5, y + 0.5).
    const CameraRay a = c.pixelRay(3, 4), b = c.generateRay(3.5, 4.5);
    EXPECT_NEAR((a.direction - b.direction).length(), 0.0, 1e-15);
}

TEST(Camera, NearPlaneIsPerpendicularToTheAxis)
{
    Camera c = lookDownZ();
    c.nearMm = 2.5;
    for (double px : {0.0, 10.0, 64.0}) {
        const CameraRay r = c.generateRay(px, 3.0);
        const Vec3d p = r.origin + r.tMin * r.direction;
        EXPECT_NEAR((p - c.eye).dot(Vec3d(0, 0, -1)), 2.5, 1e-12);
    }
}

TEST(Camera, OrthographicRaysAreParallel)
{
    Camera c = lookDownZ();
    c.orthographic = true;
    c.orthoHeightMm = 10.0;
    c.nearMm = 1.0;
    const CameraRay top = c.generateRay(32.0, 0.0), bottom = c.generateRay(32.0, 48.0);
    EXPECT_NEAR((top.direction - Vec3d(0, 0, -1)).length(), 0.0, 1e-12);
    EXPECT_NEAR((bottom.direction - Vec3d(0, 0, -1)).length(), 0.0, 1e-12);
    EXPECT_NEAR((top.origin - bottom.origin).length(), 10.0, 1e-12);
    EXPECT_NEAR(top.origin.y() - c.eye.y(), 5.0, 1e-12);
    EXPECT_DOUBLE_EQ(top.tMin, 1.0);
}

TEST(Camera, RowsOfRaysAreTheSingleRaysBitForBit)
{
    // generateRow batches the arithmetic (the ray caster's packets); every field must keep the
    // bits of generate(), in both projections, for any start and for rows longer than its chunk.
    auto sameBits = [](double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; };
    for (const bool ortho : {false, true}) {
        Camera c =
            Camera::lookAt(Vec3d(-3.25, 7.5, 1e5), Vec3d(4, -2, 1e5 - 30), Vec3d(0.3, 1, 0.2), 73.0, 97, 61);
        c.orthographic = ortho, c.orthoHeightMm = 17.0, c.nearMm = 0.75;
        const RayGenerator gen(c);
        for (const double px0 : {0.5, 13.5, -2.25}) {
            CameraRay row[41];
            gen.generateRow(px0, 20.5, 41, row);
            for (int i = 0; i < 41; ++i) {
                const CameraRay one = gen.generate(px0 + i, 20.5);
                for (int a = 0; a < 3; ++a) {
                    EXPECT_TRUE(sameBits(row[i].origin[a], one.origin[a])) << ortho << " " << px0 << " " << i;
                    EXPECT_TRUE(sameBits(row[i].direction[a], one.direction[a]))
                        << ortho << " " << px0 << " " << i;
                }
                EXPECT_TRUE(sameBits(row[i].tMin, one.tMin));
                EXPECT_TRUE(sameBits(row[i].tMax, one.tMax));
                EXPECT_TRUE(std::isnan(row[i].tLattice) && std::isnan(one.tLattice));
            }
        }
    }
}

TEST(Camera, ValidateRejectsDegenerateCameras)
{
    Camera c = lookDownZ();
    c.up = Vec3d(0, 0, 2);
    EXPECT_THROW(c.validate(), Error);
    c = lookDownZ();
    c.direction = Vec3d(0, 0, 0);
    EXPECT_THROW(c.validate(), Error);
    c = lookDownZ();
    c.eye = Vec3d(NAN, 0, 0);
    EXPECT_THROW(c.validate(), Error);
    c = lookDownZ();
    c.fovYDegrees = 180.0;
    EXPECT_THROW(c.validate(), Error);
    c = lookDownZ();
    c.width = 0;
    EXPECT_THROW(c.validate(), Error);
    c = lookDownZ();
    c.nearMm = -1.0;
    EXPECT_THROW(c.validate(), Error);
}
