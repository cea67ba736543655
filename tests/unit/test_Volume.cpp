#include <vdbslab/Volume.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace vdbslab;

TEST(Volume, IndexToWorldFromSpacingOriginAndDirections)
{
    CtVolume v;
    v.dims = openvdb::Coord(4, 5, 6);
    v.hu.assign(v.voxelCount(), 0.0f);
    v.indexToWorld = makeIndexToWorld({0.6, 0.7, 2.5}, {100, -50, 3}, {0, 1, 0}, {-1, 0, 0}, {0, 0, 1});
    EXPECT_NEAR(v.spacing()[0], 0.6, 1e-12);
    EXPECT_NEAR(v.spacing()[1], 0.7, 1e-12);
    EXPECT_NEAR(v.spacing()[2], 2.5, 1e-12);
    const openvdb::Vec3d p = v.indexToWorldPoint({1, 2, 3});
    EXPECT_NEAR(p[0], 100 - 2 * 0.7, 1e-9);
    EXPECT_NEAR(p[1], -50 + 0.6, 1e-9);
    EXPECT_NEAR(p[2], 3 + 3 * 2.5, 1e-9);
    // The OpenVDB transform agrees with the matrix.
    const openvdb::Vec3d q = v.transform()->indexToWorld(openvdb::Vec3d(1, 2, 3));
    EXPECT_NEAR((p - q).length(), 0.0, 1e-9);
    EXPECT_NO_THROW(validateVolume(v, "v"));
}

TEST(Volume, ValidateRejectsBadSpacingNaNAndSizeMismatch)
{
    CtVolume v;
    v.dims = openvdb::Coord(2, 2, 2);
    v.hu.assign(8, 0.0f);
    v.indexToWorld = makeIndexToWorld({1, 0, 1}, {0, 0, 0});
    EXPECT_THROW(validateVolume(v, "zero-spacing"), InputError);
    v.indexToWorld = makeIndexToWorld({1, std::numeric_limits<double>::quiet_NaN(), 1}, {0, 0, 0});
    EXPECT_THROW(validateVolume(v, "nan-spacing"), InputError);
    v.indexToWorld = makeIndexToWorld({1, 1, 1}, {0, 0, 0});
    v.hu[3] = std::numeric_limits<float>::quiet_NaN();
    try {
        validateVolume(v, "nan-voxel.nii");
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("nan-voxel.nii"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("NaN"), std::string::npos);
    }
    v.hu.assign(7, 0.0f);
    EXPECT_THROW(validateVolume(v, "size"), InputError);
    // Collinear axes are degenerate.
    v.hu.assign(8, 0.0f);
    v.indexToWorld = makeIndexToWorld({1, 1, 1}, {0, 0, 0}, {1, 0, 0}, {1, 0, 0}, {0, 0, 1});
    EXPECT_THROW(validateVolume(v, "degenerate"), InputError);
}
