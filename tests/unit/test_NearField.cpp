// Tests for vdbslab/render/NearField.h (internal): the camera's exact rays up to a distance, in
// front of the frame (the over operator); beyond the reach the frame keeps its bits.
#include "../../vdbslab/render/NearField.h" // internal

#include "ReferenceScenes.h"

#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <cmath>

using namespace vdbslab;

namespace {

struct NearFieldScene
{
    test_scenes::TubeScene tube = test_scenes::makeTube(openvdb::Vec3d(1.0), 0.0);
    ReferenceRenderer ref{tube.grid, TransferFunction::preset("ctc")};
    // Inside the tube, looking along it and a little aside: the rays meet the wall from 10 mm on,
    // or the volume's end 30 mm ahead.
    Camera cam = Camera::lookAt(tube.axisPoint, tube.axisPoint + openvdb::Vec3d(0.2, 0.1, 1.0), {0, 1, 0},
                                90.0, 41, 33);
};

/// A frame of the camera's size, half-covered in grey at depth 50 mm: what the slabs drew.
Image slabFrame(const Camera& cam)
{
    Image f(cam.width, cam.height);
    for (std::size_t i = 0; i < f.depth.size(); ++i) {
        for (int c = 0; c < 3; ++c) f.rgba[4 * i + c] = 0.25f;
        f.rgba[4 * i + 3] = 0.5f;
        f.depth[i] = 50.0f;
    }
    return f;
}

} // namespace

TEST(NearField, UnlimitedReachPutsTheReferenceOverTheFrame)
{
    openvdb::initialize();
    const NearFieldScene s;
    const ReferenceRenderOptions ro;
    const Image exact = s.ref.render(s.cam, ro);
    Image frame = slabFrame(s.cam);
    const Image before = frame;
    const std::size_t rays = render_detail::castNearField(s.ref, s.cam, ro, 1e6, 1, frame);
    EXPECT_EQ(rays, std::size_t(s.cam.width) * s.cam.height);
    std::size_t hits = 0, misses = 0;
    for (std::size_t i = 0; i < frame.depth.size(); ++i) {
        const float* ex = exact.rgba.data() + 4 * i;
        for (int c = 0; c < 4; ++c)
            ASSERT_EQ(frame.rgba[4 * i + c], ex[c] + (1.0f - ex[3]) * before.rgba[4 * i + c]) << i;
        if (exact.depth[i] != Image::kNoHit) {
            ++hits;
            EXPECT_EQ(frame.depth[i], exact.depth[i]) << i;
        } else {
            ++misses;
            EXPECT_EQ(frame.depth[i], 50.0f) << "the frame's depth where the near rays met nothing";
        }
    }
    EXPECT_EQ(hits + misses, frame.depth.size());
    EXPECT_GT(hits, frame.depth.size() / 4);
}

TEST(NearField, ReachCutsTheRaysWithoutMovingTheirSamples)
{
    openvdb::initialize();
    const NearFieldScene s;
    const ReferenceRenderOptions ro;
    const Image exact = s.ref.render(s.cam, ro);
    const double reach = 20.0, step = 0.5 * s.ref.voxelSizeMm();
    Image frame(s.cam.width, s.cam.height); // transparent, no depth: the near field alone
    render_detail::castNearField(s.ref, s.cam, ro, reach, 1, frame);
    std::size_t inside = 0, beyond = 0;
    for (std::size_t i = 0; i < frame.depth.size(); ++i) {
        const double d = exact.depth[i];
        if (d < reach - step) { // the first non-transparent sample is within the reach: the same one
            ++inside;
            EXPECT_EQ(frame.depth[i], exact.depth[i]) << i;
            EXPECT_GT(frame.rgba[4 * i + 3], 0.0f) << i;
        } else if (d > reach + step) { // nothing before the reach
            ++beyond;
            EXPECT_EQ(frame.depth[i], Image::kNoHit) << i;
            EXPECT_EQ(frame.rgba[4 * i + 3], 0.0f) << i;
        }
    }
    EXPECT_GT(inside, 0u);
    EXPECT_GT(beyond, 0u);

    // A reach short of every wall adds nothing: the frame keeps its bits.
    Image untouched = slabFrame(s.cam);
    const Image before = untouched;
    EXPECT_GT(render_detail::castNearField(s.ref, s.cam, ro, 5.0, 1, untouched), 0u);
    EXPECT_EQ(untouched.rgba, before.rgba);
    EXPECT_EQ(untouched.depth, before.depth);
    // None, or none beyond the near plane: no ray at all.
    Camera nearPlane = s.cam;
    nearPlane.nearMm = 8.0;
    EXPECT_EQ(render_detail::castNearField(s.ref, s.cam, ro, 0.0, 1, untouched), 0u);
    EXPECT_EQ(render_detail::castNearField(s.ref, nearPlane, ro, 8.0, 1, untouched), 0u);
    EXPECT_EQ(untouched.rgba, before.rgba);
}

TEST(NearField, CoarsePitchIsDeterministicAndClose)
{
    openvdb::initialize();
    const NearFieldScene s;
    ReferenceRenderOptions ro;
    Image fine = slabFrame(s.cam), coarse = slabFrame(s.cam), serial = slabFrame(s.cam);
    render_detail::castNearField(s.ref, s.cam, ro, 30.0, 1, fine);
    EXPECT_EQ(render_detail::castNearField(s.ref, s.cam, ro, 30.0, 4, coarse),
              std::size_t((s.cam.width + 3) / 4) * std::size_t((s.cam.height + 3) / 4));
    ro.threaded = false;
    render_detail::castNearField(s.ref, s.cam, ro, 30.0, 4, serial);
    EXPECT_EQ(serial.rgba, coarse.rgba) << "independent of the threads";
    EXPECT_EQ(serial.depth, coarse.depth);
    double sum = 0.0;
    for (std::size_t i = 0; i < fine.rgba.size(); ++i) {
        ASSERT_TRUE(std::isfinite(coarse.rgba[i]));
        sum += std::abs(double(coarse.rgba[i]) - fine.rgba[i]);
    }
    EXPECT_LT(sum / double(fine.rgba.size()), 0.03) << "the smooth near wall, upsampled";

    Image wrong(s.cam.width + 1, s.cam.height);
    EXPECT_THROW(render_detail::castNearField(s.ref, s.cam, ro, 30.0, 1, wrong), Error);
}
